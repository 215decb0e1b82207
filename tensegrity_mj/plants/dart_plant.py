"""The DART plant: the cabin as a free-jointed body of a ``dartpy`` skeleton in a DART world.

What DART computes: the rigid-body dynamics of the cabin (one ``BodyNode`` on a ``FreeJoint``
to the world, the Design's mass M_t and principal inertia J at its origin, the centre of
B12B22B32; gravity −g e3; no shapes, so no collisions or contacts), its kinematics (pose,
the node Jacobian that gives A = ∂l/∂q), its forward dynamics (the accelerations), its
kinetic and gravitational energy, and the time integration: ``World.step``, DART's one
integrator, a semi-implicit (symplectic) Euler step — forward dynamics at the start of the
step, velocities advanced by dt, then the positions by the new velocities (on the free
joint, the pose is composed with the exponential of the new twist). First order.

What the project computes: the tendon force law. DART has no pull-only spring (its joint
springs act on joint coordinates, not between points), so the 12 pull-only tendon forces
are evaluated from DART's pose of the cabin and the Design's geometry
(:class:`~.rigid_cabin.CabinTendons`) and applied with ``setExtForce`` (at the mass centre)
and ``setExtTorque`` (their moment about it), both in the world frame, before every step
(``World.step`` clears external forces after each step). The tendons' elastic energy in
:meth:`DartPlant.energy` is the project's formula.

DART's free-joint velocities are the cabin's spatial velocity in the world frame,
[ω_e, v_e] (angular first), so ω_s = Rᵀ ω_e. DART computes in float64.
"""

from __future__ import annotations

import dartpy
import numpy as np

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from ..model.coordinates import paper_jacobian
from . import rigid_cabin as rc
from .base import PlantReadings

DEFAULT_DT = 1e-3  #: s, the generated MuJoCo model's control period for the paper's design
INTEGRATORS = ("semi_implicit_euler",)  #: World.step's, the only one dartpy offers
#: Newton on DART's accelerations stops at its rounding floor; accept ‖v̇‖∞ below this
#: (m/s², rad/s²)
EQUILIBRIUM_TOL = 1e-9


class DartPlant:
    """The cabin of ``design`` as a DART skeleton, stepped by ``World.step``."""

    name = "dart"
    precision = "float64"

    def __init__(self, design, *, dt: float | None = None, integrator: str | None = None):
        self.design = design
        self.dt = DEFAULT_DT if dt is None else positive("timestep", dt, "s")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for dart: "
                f"choose one of {', '.join(INTEGRATORS)}"
            )
        self.tendons = rc.CabinTendons(design)
        self._world_frame = dartpy.dynamics.Frame.World()
        self._world = dartpy.simulation.World()
        self._world.setGravity([0.0, 0.0, -design.gravity])
        self._world.setTimeStep(self.dt)
        self._skeleton = dartpy.dynamics.Skeleton("cabin")
        self._joint, self._body = self._skeleton.createFreeJointAndBodyNodePair()
        self._body.setInertia(
            dartpy.dynamics.Inertia(design.mass, np.zeros(3), np.diag(design.inertia))
        )
        self._world.addSkeleton(self._skeleton)
        self._psi_ref = float(design.prestress.q0[0])
        self._steps = 0
        self._equilibrium: np.ndarray | None = None
        self.reset(design.prestress.q0, np.zeros(6))

    # -- state ---------------------------------------------------------------------------
    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        rot, pos = rc.pose_from_q(q)
        velocity, omega_body = rc.velocities(q, qd)
        pose = dartpy.math.Isometry3()
        pose.set_rotation(rot)
        pose.set_translation(pos)
        world = self._world_frame
        self._joint.setTransform(pose)
        self._joint.setLinearVelocity(velocity, world, world)
        self._joint.setAngularVelocity(rot @ omega_body, world, world)
        self._world.setTime(0.0)
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)
        self._psi_ref = float(q[0])
        self._steps = 0

    def reset_equilibrium(self) -> None:
        """At rest in DART's own equilibrium: Newton on DART's accelerations v̇(q, 0), started
        at the analytic one."""
        if self._equilibrium is None:
            from analytic.statics import equilibrium

            self._equilibrium = rc.solve_equilibrium(
                self._rest_acceleration, equilibrium(self.design).q, tol=EQUILIBRIUM_TOL
            )
        self.reset(self._equilibrium, np.zeros(6))

    def _rest_acceleration(self, q) -> np.ndarray:
        self.reset(q, np.zeros(6))
        return self._vdot()

    def _pose(self):
        pose = self._body.getWorldTransform()
        return pose.rotation(), pose.translation()

    def _state(self):
        pose = self._body.getWorldTransform()
        rot, pos = pose.rotation(), pose.translation()
        omega_world = self._body.getAngularVelocity()
        state = rc.state_of(
            pos,
            np.array(pose.quaternion().wxyz()),
            self._body.getLinearVelocity(),
            rot.T @ omega_world,
            self._psi_ref,
        )
        self._psi_ref = float(state.q[0])
        return state, rot, pos

    def read(self) -> PlantReadings:
        state, rot, pos = self._state()
        _, _, lengths = self.tendons.geometry(rot, pos)
        return PlantReadings(
            state.q.copy(),
            state.qd.copy(),
            lengths,
            self.jacobian(state, rot, pos),
            self.tendons.bars(rot, pos),
        )

    def jacobian(self, state, rot, pos) -> np.ndarray:
        """A = ∂l/∂q from DART's node Jacobians J_n = ∂ẋ_n/∂v (v = [ω_e, v_e], world coordinates):
        ∂l_n/∂v = u_nᵀ J_n and ∂l/∂ω_s = (∂l/∂ω_e) R, mapped to q by the one conversion."""
        _, r, lengths = self.tendons.geometry(rot, pos)
        u = r / lengths[:, None]
        world = self._world_frame
        dl_dv = np.array(
            [
                u[n] @ self._body.getLinearJacobian(point, world)
                for n, point in enumerate(self.tendons.body_points)
            ]
        )  # (12, 6): [∂l/∂ω_e, ∂l/∂v_e]
        return paper_jacobian(np.hstack([dl_dv[:, 3:], dl_dv[:, :3] @ rot]), state)

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self._rest = np.array(rest_lengths, dtype=float)
        self._rates = np.array(spring_rates, dtype=float)

    def _apply_tendons(self) -> None:
        rot, pos = self._pose()
        force, torque, _ = self.tendons.wrench(rot, pos, self._rest, self._rates)
        self._body.setExtForce(
            force, np.zeros(3), False, True
        )  # world-frame force at the mass centre
        self._body.setExtTorque(torque, False)

    def step(self) -> None:
        self._apply_tendons()
        self._world.step(True)  # clears the external forces afterwards
        self._steps += 1
        if not (
            np.all(np.isfinite(self._skeleton.getPositions()))
            and np.all(np.isfinite(self._skeleton.getVelocities()))
        ):
            raise SimulationError(
                f"DART diverged in the step ending at t = {self.time:.6g} s (non-finite state)"
            )

    def _vdot(self) -> np.ndarray:
        """[ω̇_e, a_e] of DART's forward dynamics at the current state and tendons (the external
        forces cleared afterwards)."""
        self._apply_tendons()
        self._skeleton.computeForwardDynamics()
        self._skeleton.clearExternalForces()
        return np.concatenate(
            [self._body.getAngularAcceleration(), self._body.getLinearAcceleration()]
        )

    def acceleration(self) -> np.ndarray:
        state, rot, _ = self._state()
        vdot = self._vdot()
        return rc.acceleration_of(state, vdot[3:], rot.T @ vdot[:3])

    def energy(self) -> float:
        """DART's kinetic and gravitational energy plus the tendons' elastic energy (the project's
        law)."""
        rot, pos = self._pose()
        _, _, lengths = self.tendons.geometry(rot, pos)
        return float(
            self._skeleton.computeKineticEnergy()
            + self._skeleton.computePotentialEnergy()
            + self.tendons.elastic_energy(lengths, self._rest, self._rates)
        )

    @property
    def time(self) -> float:
        return self._steps * self.dt
