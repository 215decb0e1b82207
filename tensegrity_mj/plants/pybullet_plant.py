"""The PyBullet plant: the cabin as a Bullet body in a DIRECT (headless) physics client.

What Bullet computes: the rigid-body dynamics of the cabin (a floating-base multibody with
no links, the Design's mass M_t and principal inertia J at its origin, the centre of
B12B22B32; gravity; no collision shapes, so no contacts; damping set to zero) and the time
integration, Bullet's own semi-implicit (symplectic) Euler step: velocities from the forces
at the start of the step, then positions from the new velocities. First order, like
MuJoCo's Euler.

What the project computes: Bullet has no spring API, so the 12 pull-only tendon forces are
evaluated from Bullet's pose of the cabin and the Design's geometry
(:class:`~.rigid_cabin.CabinTendons`) and applied with ``applyExternalForce`` (at the mass
centre) and ``applyExternalTorque`` (their moment about it), both in the world frame,
before every ``stepSimulation`` (Bullet clears external forces after each step). The
Jacobian A = ∂l/∂q comes from the Design geometry at Bullet's pose (Bullet offers no
Jacobian for a floating base), the accelerations from Newton–Euler with those forces
(Bullet does not report them), the energy from Bullet's state with the project's formula.

Bullet's base state: position of the mass centre, quaternion [x y z w], linear and
angular velocity both in the world frame. PyBullet is built in double precision.
"""

from __future__ import annotations

import numpy as np
import pybullet

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from . import rigid_cabin as rc
from .base import PlantReadings

DEFAULT_DT = 1e-3  #: s
INTEGRATORS = ("semi_implicit_euler",)
#: the root of the project's wrench (N, N m) stops at its rounding floor; accept below this
EQUILIBRIUM_TOL = 1e-7


class PybulletPlant:
    """The cabin of ``design`` as a Bullet multibody, stepped by ``stepSimulation``."""

    name = "pybullet"
    precision = "float64"

    def __init__(self, design, *, dt: float | None = None, integrator: str | None = None):
        self.design = design
        self.dt = DEFAULT_DT if dt is None else positive("timestep", dt, "s")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for "
                f"pybullet: choose one of {', '.join(INTEGRATORS)}"
            )
        self.tendons = rc.CabinTendons(design)
        self._inertia = np.asarray(design.inertia, dtype=float)
        self._weight = np.array([0.0, 0.0, -design.mass * design.gravity])
        self._client = pybullet.connect(pybullet.DIRECT)
        cid = self._client
        pybullet.setGravity(0.0, 0.0, -design.gravity, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.dt, numSubSteps=0, physicsClientId=cid
        )
        self._body = pybullet.createMultiBody(
            baseMass=design.mass,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            physicsClientId=cid,
        )
        pybullet.changeDynamics(
            self._body,
            -1,
            localInertiaDiagonal=self._inertia.tolist(),
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=cid,
        )
        self._psi_ref = float(design.prestress.q0[0])
        self._steps = 0
        self._equilibrium: np.ndarray | None = None
        self.reset(design.prestress.q0, np.zeros(6))

    def close(self) -> None:
        """Disconnect the physics client (also done when the plant is garbage-collected)."""
        if self._client is not None and pybullet.isConnected(self._client):
            pybullet.disconnect(self._client)
        self._client = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass

    # -- state ---------------------------------------------------------------------------
    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        rot, _ = rc.pose_from_q(q)
        w, x, y, z = rc.quat_from_q(q)
        velocity, omega_body = rc.velocities(q, qd)
        pybullet.resetBasePositionAndOrientation(
            self._body, q[3:6].tolist(), [x, y, z, w], physicsClientId=self._client
        )
        pybullet.resetBaseVelocity(
            self._body, velocity.tolist(), (rot @ omega_body).tolist(), physicsClientId=self._client
        )
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)
        self._psi_ref = float(q[0])
        self._steps = 0

    def reset_equilibrium(self) -> None:
        """At rest where the project's tendon wrench balances Bullet's gravity (a root, from the
        analytic one).

        Bullet contributes only the weight M_t g to the statics, so this equilibrium is the
        Design geometry's; it is what Bullet's dynamics start from.
        """
        if self._equilibrium is None:
            from analytic.statics import equilibrium

            self._equilibrium = rc.solve_equilibrium(
                self._net_wrench, equilibrium(self.design).q, tol=EQUILIBRIUM_TOL
            )
        self.reset(self._equilibrium, np.zeros(6))

    def _net_wrench(self, q) -> np.ndarray:
        rot, pos = rc.pose_from_q(q)
        force, torque, _ = self.tendons.wrench(rot, pos, self._rest, self._rates)
        return np.concatenate([torque, force + self._weight])

    def _pose(self):
        """(R, p, quaternion [w x y z]) of Bullet's base (R by Bullet's own
        getMatrixFromQuaternion)."""
        pos, orn = pybullet.getBasePositionAndOrientation(self._body, physicsClientId=self._client)
        rot = np.array(pybullet.getMatrixFromQuaternion(orn, physicsClientId=self._client)).reshape(
            3, 3
        )
        x, y, z, w = orn
        return rot, np.array(pos), np.array([w, x, y, z])

    def _state(self):
        rot, pos, quat = self._pose()
        lin, ang = pybullet.getBaseVelocity(self._body, physicsClientId=self._client)
        omega_body = rot.T @ np.array(ang)
        state = rc.state_of(pos, quat, np.array(lin), omega_body, self._psi_ref)
        self._psi_ref = float(state.q[0])
        return state, rot, pos, omega_body

    def read(self) -> PlantReadings:
        state, rot, pos, _ = self._state()
        _, _, lengths = self.tendons.geometry(rot, pos)
        return PlantReadings(
            state.q.copy(),
            state.qd.copy(),
            lengths,
            self.tendons.jacobian(state, rot, pos),
            self.tendons.bars(rot, pos),
        )

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self._rest = np.array(rest_lengths, dtype=float)
        self._rates = np.array(spring_rates, dtype=float)

    def step(self) -> None:
        cid = self._client
        rot, pos, _ = self._pose()
        force, torque, _ = self.tendons.wrench(rot, pos, self._rest, self._rates)
        pybullet.applyExternalForce(
            self._body, -1, force.tolist(), pos.tolist(), pybullet.WORLD_FRAME, physicsClientId=cid
        )
        pybullet.applyExternalTorque(
            self._body, -1, torque.tolist(), pybullet.WORLD_FRAME, physicsClientId=cid
        )
        pybullet.stepSimulation(physicsClientId=cid)
        self._steps += 1
        pos, orn = pybullet.getBasePositionAndOrientation(self._body, physicsClientId=cid)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(orn))):
            raise SimulationError(
                f"Bullet diverged in the step ending at t = {self.time:.6g} s (non-finite state)"
            )

    def acceleration(self) -> np.ndarray:
        """q̈ by Newton–Euler with the project's wrench: a = F/M_t + g, J ω̇_b = τ_b − ω_b × Jω_b."""
        state, rot, pos, omega = self._state()
        force, torque, _ = self.tendons.wrench(rot, pos, self._rest, self._rates)
        jw = self._inertia * omega
        omega_dot = (rot.T @ torque - np.cross(omega, jw)) / self._inertia
        return rc.acceleration_of(state, (force + self._weight) / self.design.mass, omega_dot)

    def energy(self) -> float:
        """½M_t v² + ½ω_bᵀJω_b + tendon springs + M_t g Z, from Bullet's state (the project's
        formula)."""
        state, rot, pos, omega = self._state()
        _, _, lengths = self.tendons.geometry(rot, pos)
        v = state.qd[3:]
        kinetic = 0.5 * self.design.mass * float(v @ v) + 0.5 * float(
            omega @ (self._inertia * omega)
        )
        return (
            kinetic
            + self.tendons.elastic_energy(lengths, self._rest, self._rates)
            - float(self._weight[2]) * pos[2]
        )

    @property
    def time(self) -> float:
        return self._steps * self.dt
