"""The Newton plant: the cabin as a free body of a ``newton`` model, stepped by a Newton solver.

Newton is NVIDIA's Warp-based physics engine. What it computes: the rigid-body dynamics of the
cabin (one body on a free joint to the world, the Design's mass M_t and principal inertia J
at its origin, the centre of B12B22B32; gravity −g e3; no shapes, so no contacts) and the time
integration, by the solver named ``integrator=``:

* ``featherstone`` (default): ``SolverFeatherstone``, reduced coordinates (the free joint's
  q, q̇), composite-rigid-body mass matrix, semi-implicit Euler on the joint coordinates;
* ``semi_implicit``: ``SolverSemiImplicit``, maximal coordinates (body pose and twist),
  Newton–Euler with an explicit gyroscopic term, semi-implicit Euler;
* ``xpbd``: ``SolverXPBD``, extended position-based dynamics: the same semi-implicit
  prediction of the body, then position projections of its constraints, of which a lone free
  body has none, so its trajectory is the semi-implicit solver's to float32 rounding.

All three are first order (velocities from the forces at the start of the step, then the pose
from the new velocities; the quaternion by r + ½ dt ω ⊗ r, normalised). Their angular
damping (Newton's default 0.05 for the first two) is set to zero. Newton's other rigid-body
solvers are left out: VBD/AVBD and Steel are experimental contact solvers, Kamino a beta that its
developers advise against depending on. Newton's MuJoCo solver is MuJoCo
Warp, which is the ``mujoco-warp`` plant.

What the project computes: Featherstone's and the semi-implicit solver have no tendons, and
Newton's routed tendons (XPBD, VBD) are constraints projected with the positions, not the
cross-check's linear pull-only spring with a dead band; so on all three solvers the 12
pull-only tendon forces are evaluated from Newton's pose of the cabin and the Design's
geometry (:class:`~.rigid_cabin.CabinTendons`) and written to ``State.body_f`` (force at the
mass centre and moment about it, world frame) before every step. A = ∂l/∂q comes from the
Design geometry at Newton's pose, the energy from Newton's state with the project's formula.
The accelerations are Newton's own: one probe step of the solver from the current state,
(q̇⁺ − q̇)/h, is exactly the solver's a(q, q̇) for a semi-implicit Euler step.

Arithmetic: Warp's float32, like MuJoCo Warp (:attr:`precision`). Newton's body state is
the pose [x y z qx qy qz qw] and the twist [v, ω], both in the world frame (v of the mass
centre). Device: a CUDA GPU when Warp finds one, else Warp's CPU device (``device=``
overrides). Newton's kernels compile on first use (minutes on two CPU cores: the
Featherstone module alone ~2 min) and are then cached by Warp under ``~/.cache/warp``.
"""

from __future__ import annotations

import numpy as np

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from . import rigid_cabin as rc
from .base import PlantReadings
from .warp_plant import FD_STEP, default_device, warp_scope

DEFAULT_DT = 1e-3  #: s, the generated MuJoCo model's control period for the paper's design
#: ``integrator=`` → Newton's solver class
SOLVERS = {
    "featherstone": "SolverFeatherstone",
    "semi_implicit": "SolverSemiImplicit",
    "xpbd": "SolverXPBD",
}
INTEGRATORS = tuple(SOLVERS)
#: accept a residual acceleration (m/s², rad/s²) at the float32 floor:
#: ε₃₂·(prestress force)/M_t ≈ 1e-4
EQUILIBRIUM_TOL = 1e-3
#: step (s) of the probe that reads each solver's accelerations. Its velocity update is linear in
#: h, so the length costs no truncation error, only rounding: Featherstone and the semi-implicit
#: solver advance q̇ itself, (q̇⁺ − q̇)/h rounds like ε₃₂|q̇|/h (1e-7 of the paper's accelerations
#: at h = 10 ms); XPBD takes q̇⁺ from the poses, (x⁺ − x)/h, which rounds like ε₃₂|x|/h², and ω⁺
#: from the quaternion step, short by (hω⁺)²/8: at h = 50 ms ε₃₂ · 4 m / h² ≈ 1e-4 m/s² and, at
#: the paper's speeds (ω⁺ ≈ 0.4 rad/s), ~3e-4 rad/s² (5e-5 of the accelerations)
PROBE_DT = {"featherstone": 1e-2, "semi_implicit": 1e-2, "xpbd": 5e-2}


def _newton():
    with warp_scope():
        import newton
    return newton


class NewtonPlant:
    """The cabin of ``design`` as a Newton model (float32) on ``device``, one Newton solver."""

    name = "newton"
    precision = "float32"

    def __init__(
        self,
        design,
        *,
        dt: float | None = None,
        integrator: str | None = None,
        device: str | None = None,
    ):
        newton = _newton()
        self.design = design
        self.dt = DEFAULT_DT if dt is None else positive("timestep", dt, "s")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for newton: "
                f"choose one of {', '.join(INTEGRATORS)}"
            )
        self.device = device or default_device()
        self.tendons = rc.CabinTendons(design)
        self._inertia = np.asarray(design.inertia, dtype=float)
        builder = newton.ModelBuilder(gravity=(0.0, 0.0, -design.gravity))
        builder.add_body(mass=design.mass, inertia=np.diag(self._inertia).astype(np.float32))
        with warp_scope(self.device):
            self._model = builder.finalize(device=self.device)
            solver = getattr(newton.solvers, SOLVERS[self.integrator])
            self._solver = solver(self._model, angular_damping=0.0)
            self._state, self._next, self._probe = (self._model.state() for _ in range(3))
            self._control = self._model.control()
        self._psi_ref = float(design.prestress.q0[0])
        self._steps = 0
        self._equilibrium: np.ndarray | None = None
        self.reset(design.prestress.q0, np.zeros(6))

    # -- state ---------------------------------------------------------------------------
    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        rot, _ = rc.pose_from_q(q)
        w, x, y, z = rc.quat_from_q(q)
        velocity, omega_body = rc.velocities(q, qd)
        pose = np.array([*q[3:6], x, y, z, w], dtype=np.float32)
        twist = np.concatenate([velocity, rot @ omega_body]).astype(np.float32)
        # the free joint to the world has identity frames: its coordinates are the body's pose
        # and twist (Featherstone steps those, the semi-implicit solver the body's)
        with warp_scope(self.device):
            for array, value in (
                (self._state.joint_q, pose),
                (self._state.joint_qd, twist),
                (self._state.body_q, pose[None]),
                (self._state.body_qd, twist[None]),
            ):
                array.assign(value)
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)
        self._psi_ref = float(q[0])
        self._steps = 0

    def reset_equilibrium(self) -> None:
        """At rest in Newton's own equilibrium: Newton's method on the solver's float32
        accelerations from the analytic equilibrium (central differences with h = 1e-4, suited
        to float32)."""
        if self._equilibrium is None:
            from analytic.statics import equilibrium

            self._equilibrium = rc.solve_equilibrium(
                self._rest_acceleration,
                equilibrium(self.design).q,
                fd_step=FD_STEP,
                tol=EQUILIBRIUM_TOL,
            )
        self.reset(self._equilibrium, np.zeros(6))

    def _rest_acceleration(self, q) -> np.ndarray:
        self.reset(q, np.zeros(6))
        return self.acceleration()

    def _body(self, state):
        """(R, p, quaternion [w x y z], v_e, ω_e) of a Newton state, in float64."""
        pose = state.body_q.numpy()[0].astype(float)
        twist = state.body_qd.numpy()[0].astype(float)
        quat = np.array([pose[6], pose[3], pose[4], pose[5]])
        return rc.matrix_of_quat(quat), pose[:3], quat, twist[:3], twist[3:]

    def _paper_state(self):
        rot, pos, quat, velocity, omega = self._body(self._state)
        state = rc.state_of(pos, quat, velocity, rot.T @ omega, self._psi_ref)
        self._psi_ref = float(state.q[0])
        return state, rot, pos

    def read(self) -> PlantReadings:
        state, rot, pos = self._paper_state()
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

    def _advance(self, state_in, state_out, dt: float) -> None:
        """One solver step from ``state_in`` to ``state_out``, tendon wrench at ``state_in``."""
        rot, pos, *_ = self._body(state_in)
        force, torque, _ = self.tendons.wrench(rot, pos, self._rest, self._rates)
        with warp_scope(self.device):
            state_in.body_f.assign(np.concatenate([force, torque]).astype(np.float32)[None])
            self._solver.step(state_in, state_out, self._control, None, dt)

    def step(self) -> None:
        self._advance(self._state, self._next, self.dt)
        self._state, self._next = self._next, self._state
        self._steps += 1
        if not (
            np.all(np.isfinite(self._state.body_q.numpy()))
            and np.all(np.isfinite(self._state.body_qd.numpy()))
        ):
            raise SimulationError(
                f"Newton diverged in the step ending at t = {self.time:.6g} s (non-finite state)"
            )

    def acceleration(self) -> np.ndarray:
        """q̈ from one probe step of Newton's solver (the state is left as it was):
        a = (v⁺ − v)/h and ω̇_e = (ω⁺ − ω)/h, which a semi-implicit Euler step makes exact."""
        state, rot, _ = self._paper_state()
        *_, velocity, omega = self._body(self._state)
        with warp_scope(self.device):
            self._probe.assign(self._state)
        h = PROBE_DT[self.integrator]
        self._advance(self._probe, self._next, h)
        *_, velocity_new, omega_new = self._body(self._next)
        return rc.acceleration_of(
            state, (velocity_new - velocity) / h, rot.T @ (omega_new - omega) / h
        )

    def energy(self) -> float:
        """½M_t v² + ½ω_sᵀJω_s + tendon springs + M_t g Z from Newton's state (the project's
        formula)."""
        rot, pos, _, velocity, omega = self._body(self._state)
        omega_body = rot.T @ omega
        _, _, lengths = self.tendons.geometry(rot, pos)
        kinetic = 0.5 * self.design.mass * float(velocity @ velocity) + 0.5 * float(
            omega_body @ (self._inertia * omega_body)
        )
        gravity = self.design.mass * self.design.gravity * float(pos[2])
        return kinetic + self.tendons.elastic_energy(lengths, self._rest, self._rates) + gravity

    @property
    def time(self) -> float:
        return self._steps * self.dt
