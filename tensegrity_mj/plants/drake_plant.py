"""The Drake plant: the cabin as a free body of a continuous pydrake ``MultibodyPlant``.

What Drake computes: the rigid-body dynamics of the cabin (a free body with the Design's
mass M_t and principal inertia J at its origin, the centre of B12B22B32; gravity; the base is
the world, so its nodes are fixed points in e), its kinematics (poses, the node Jacobian
that gives A = ∂l/∂q), its kinetic and gravitational energy, and the time integration by
Drake's own integrators, one ``Simulator.AdvanceTo`` per control period.

What the project computes: the tendon force law. Drake's ``LinearSpringDamper`` pushes as
well as pulls (and refuses a zero free length), and Python cannot subclass ``ForceElement``,
so the 12 pull-only tendons with their dead band live in a ``LeafSystem``
(:class:`TendonForces`) that reads the plant's body poses and feeds one externally applied
spatial force (sum of the 12 tendon forces and their moment about the mass centre, in e) to
the plant's ``applied_spatial_force`` input port; Drake evaluates it at every stage of every
step. Rest lengths and spring rates are a numeric parameter of that system, so Drake's
caches see every change.

Integrators (``integrator=``, Drake's names): ``runge_kutta3`` (default; Drake's
error-controlled third-order Runge–Kutta, target accuracy :data:`ACCURACY`, steps no longer
than dt), ``runge_kutta2`` (fixed step, second order), ``runge_kutta5`` (Dormand–Prince in
fixed-step mode, fifth order) and ``semi_explicit_euler`` (fixed step, first order).

Drake's free-body state is q = [qw qx qy qz x y z] and v = [ω_W, v_W]: the angular velocity
in the *world* frame (MuJoCo's is in the body frame), so ω_b = Rᵀ ω_W.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, SpatialInertia, UnitInertia
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from ..model.coordinates import paper_jacobian
from . import rigid_cabin as rc
from .base import PlantReadings

DEFAULT_DT = 1e-3  #: s, the generated MuJoCo model's control period for the paper's design
INTEGRATORS = ("runge_kutta3", "runge_kutta2", "runge_kutta5", "semi_explicit_euler")
ACCURACY = (
    1e-8  #: target accuracy of the error-controlled runge_kutta3 (Drake's relative local error)
)
#: the root of Drake's accelerations stops at its rounding floor; accept ‖v̇‖∞ below this (m/s²,
#: rad/s²)
EQUILIBRIUM_TOL = 1e-9


class TendonForces(LeafSystem):
    """The 12 pull-only tendons as one spatial force on the cabin, from the plant's body poses."""

    def __init__(self, design, body_index):
        super().__init__()
        self.tendons = rc.CabinTendons(design)
        self._body = body_index
        rest = design.prestress.rest_lengths
        self.poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self.parameter = self.DeclareNumericParameter(
            BasicVector(np.concatenate([rest, design.stiffness / rest]))
        )
        self.DeclareAbstractOutputPort(
            "spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def _calc(self, context, output) -> None:
        pose = self.poses.Eval(context)[int(self._body)]
        values = context.get_numeric_parameter(self.parameter).value()
        force, torque, _ = self.tendons.wrench(
            pose.rotation().matrix(), pose.translation(), values[:12], values[12:]
        )
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body
        applied.p_BoBq_B = np.zeros(3)
        applied.F_Bq_W = SpatialForce(torque, force)
        output.set_value([applied])


class DrakePlant:
    """The cabin of ``design`` on pydrake's MultibodyPlant, integrated by a Drake integrator."""

    name = "drake"
    precision = "float64"

    def __init__(
        self,
        design,
        *,
        dt: float | None = None,
        integrator: str | None = None,
        accuracy: float = ACCURACY,
    ):
        self.design = design
        self.dt = DEFAULT_DT if dt is None else positive("timestep", dt, "s")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for "
                f"drake: choose one of {', '.join(INTEGRATORS)}"
            )
        self.accuracy = float(accuracy)
        self._build(design)
        self.tendons = self._forces.tendons
        self._psi_ref = float(design.prestress.q0[0])
        self._steps = 0
        self._equilibrium: np.ndarray | None = None
        self.reset(design.prestress.q0, np.zeros(6))

    def _build(self, design) -> None:
        builder = DiagramBuilder()
        plant = MultibodyPlant(0.0)  # time_step 0: a continuous plant
        builder.AddSystem(plant)
        inertia = SpatialInertia(
            design.mass, np.zeros(3), UnitInertia(*(np.asarray(design.inertia) / design.mass))
        )
        self._body = plant.AddRigidBody("cabin", inertia)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -design.gravity])
        plant.Finalize()
        forces = TendonForces(design, self._body.index())
        builder.AddSystem(forces)
        builder.Connect(plant.get_body_poses_output_port(), forces.poses)
        builder.Connect(forces.get_output_port(0), plant.get_applied_spatial_force_input_port())
        self._plant, self._forces = plant, forces
        self._diagram = builder.Build()
        self._simulator = Simulator(self._diagram)
        self._root = self._simulator.get_mutable_context()
        self._context = plant.GetMyMutableContextFromRoot(self._root)
        self._force_context = forces.GetMyMutableContextFromRoot(self._root)
        integ = ResetIntegratorFromFlags(self._simulator, self.integrator, self.dt)
        if self.integrator == "runge_kutta3":
            integ.set_target_accuracy(self.accuracy)
        elif self.integrator == "runge_kutta5":
            integ.set_fixed_step_mode(True)
        self._integ = integ

    # -- state ---------------------------------------------------------------------------
    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        rot, pos = rc.pose_from_q(q)
        velocity, omega_body = rc.velocities(q, qd)
        self._root.SetTime(0.0)
        self._plant.SetFreeBodyPose(
            self._context, self._body, RigidTransform(RotationMatrix(rot), pos)
        )
        self._plant.SetFreeBodySpatialVelocity(
            self._context, self._body, SpatialVelocity(rot @ omega_body, velocity)
        )
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)
        self._psi_ref = float(q[0])
        self._steps = 0
        self._simulator.Initialize()

    def reset_equilibrium(self) -> None:
        """At rest in Drake's own equilibrium: the root of its accelerations v̇(q, 0), from the
        analytic one."""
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
        pose = self._plant.GetFreeBodyPose(self._context, self._body)
        return pose.rotation().matrix(), pose.translation()

    def _state(self):
        pose = self._plant.GetFreeBodyPose(self._context, self._body)
        rot, pos = pose.rotation().matrix(), pose.translation()
        vel = self._plant.EvalBodySpatialVelocityInWorld(self._context, self._body)
        state = rc.state_of(
            pos,
            pose.rotation().ToQuaternion().wxyz(),
            vel.translational(),
            rot.T @ vel.rotational(),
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
        """A = ∂l/∂q from Drake's node Jacobian J_v (∂ẋ_n/∂v, v = [ω_e, v_e]): ∂l/∂v = u_nᵀ J_v,n,
        and ∂l/∂ω_s = (∂l/∂ω_e) R, mapped to q by the one conversion."""
        plant = self._plant
        jv = plant.CalcJacobianTranslationalVelocity(
            self._context,
            JacobianWrtVariable.kV,
            self._body.body_frame(),
            self.tendons.body_points.T,
            plant.world_frame(),
            plant.world_frame(),
        )
        _, r, lengths = self.tendons.geometry(rot, pos)
        u = r / lengths[:, None]
        dl_dv = np.einsum("ni,nij->nj", u, jv.reshape(12, 3, 6))  # (12, 6): [∂l/∂ω_e, ∂l/∂v_e]
        return paper_jacobian(np.hstack([dl_dv[:, 3:], dl_dv[:, :3] @ rot]), state)

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        values = np.concatenate(
            [np.asarray(rest_lengths, dtype=float), np.asarray(spring_rates, dtype=float)]
        )
        self._force_context.get_mutable_numeric_parameter(self._forces.parameter).SetFromVector(
            values
        )

    def step(self) -> None:
        t_end = (self._steps + 1) * self.dt
        try:
            self._simulator.AdvanceTo(t_end)
        except RuntimeError as exc:
            raise SimulationError(
                f"Drake failed in the step ending at t = {t_end:.6g} s ({exc})"
            ) from None
        x = self._context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            raise SimulationError(
                f"Drake diverged in the step ending at t = {t_end:.6g} s (non-finite state)"
            )
        self._steps += 1

    def _vdot(self) -> np.ndarray:
        """v̇ = [ω̇_W, a_W] of Drake's time derivatives at the current state and tendons."""
        return self._diagram.EvalTimeDerivatives(self._root).get_vector().CopyToVector()[-6:]

    def acceleration(self) -> np.ndarray:
        state, rot, _ = self._state()
        vdot = self._vdot()
        return rc.acceleration_of(state, vdot[3:], rot.T @ vdot[:3])

    def energy(self) -> float:
        """Drake's kinetic and gravitational energy plus the tendons' elastic energy (project's
        law)."""
        rot, pos = self._pose()
        _, _, lengths = self.tendons.geometry(rot, pos)
        values = self._force_context.get_numeric_parameter(self._forces.parameter).value()
        return float(
            self._plant.EvalKineticEnergy(self._context)
            + self._plant.EvalPotentialEnergy(self._context)
            + self.tendons.elastic_energy(lengths, values[:12], values[12:])
        )

    @property
    def time(self) -> float:
        return self._steps * self.dt

    @property
    def derivative_evaluations(self) -> int:
        """Drake's count of time-derivative evaluations since the last reset (the cost of error
        control)."""
        return int(self._integ.get_num_derivative_evaluations())
