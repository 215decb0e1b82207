"""The Stewart platform as a plant: the generated MJCF stepped by MuJoCo, read in the paper's
coordinates.

The members are those of :class:`tensegrity_mj.plants.base.Plant` (``name``, ``design``,
``dt``, ``integrator``, ``precision``, ``time``, ``reset``, ``reset_equilibrium``, ``read``,
``step``, ``acceleration``, ``energy``) with the tendons' ``set_tendons(rest_lengths,
spring_rates)`` replaced by the legs' :meth:`StewartPlant.set_legs` (six actuator forces, N,
held over the period): a leg is a force, not a spring. :meth:`~StewartPlant.read` returns
:class:`LegReadings`, the legs' counterpart of ``PlantReadings``: q, q̇ of the cabin and, in
place of 12 tendon lengths and their Jacobian, the 6 leg lengths, their rates and A = ∂L/∂q.

The cabin's free joint is read by the tensegrity's own conversion
(:mod:`tensegrity_mj.model.coordinates`), ψ on the branch nearest home (0) and then the last
value read. Leg lengths and rates are the prismatic joints' (what a leg's encoder measures);
the universal joints' angles are their hinges'; the spherical joints' tilt is the angle
between each rod's axis, seen from the cabin, and its direction at home. Divergence raises
:class:`~tensegrity_mj.errors.SimulationError` (MuJoCo's own warning counters, as the
tensegrity's plant reads them).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from ..model.coordinates import TWO_PI, qpos_from_q, qvel_from_qd
from ..plants.mujoco_plant import (
    INTEGRATORS,
    diverged,
    divergence_cause,
    quiet_warnings,
)
from .geometry import StewartGeometry
from .mjcf import GeneratedStewart, generate
from .statics import leg_limits

_STAGE_POS = mujoco.mjtStage.mjSTAGE_POS


def cabin_state(qpos, qvel, psi_ref: float) -> tuple[np.ndarray, np.ndarray]:
    """q, q̇ of the cabin's free joint (qpos (7,), qvel (6,)), ψ on the branch nearest ``psi_ref``.

    :func:`tensegrity_mj.model.coordinates.paper_state` for one state, in scalar arithmetic (the
    per-step cost of the loop; ``tests/test_stewart_model.py`` checks the two agree)."""
    x, y, z = float(qpos[0]), float(qpos[1]), float(qpos[2])
    w, a, b, c = (float(v) for v in qpos[3:7])
    n = math.sqrt(w * w + a * a + b * b + c * c)
    w, a, b, c = w / n, a / n, b / n, c / n
    phi = math.asin(max(-1.0, min(1.0, 2 * (b * c + a * w))))
    psi = math.atan2(-(2 * (a * b - c * w)), 1 - 2 * (a * a + c * c))
    theta = math.atan2(-(2 * (a * c - b * w)), 1 - 2 * (a * a + b * b))
    psi += TWO_PI * round((psi_ref - psi) / TWO_PI)
    cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    w0, w1, w2 = float(qvel[3]), float(qvel[4]), float(qvel[5])
    psid = (ct * w2 - st * w0) / cp
    q = np.array([psi, phi, theta, x, y, z])
    qd = np.array([psid, ct * w0 + st * w2, w1 - sp * psid, qvel[0], qvel[1], qvel[2]])
    return q, qd


def cabin_acceleration(qacc, q, qd) -> np.ndarray:
    """q̈ from the free joint's qacc (6,) at q, q̇:
    :func:`~tensegrity_mj.model.coordinates.paper_acceleration`
    for one state, in scalar arithmetic (checked against it in ``tests/test_stewart_model.py``)."""
    cp, sp, ct, st = math.cos(q[1]), math.sin(q[1]), math.cos(q[2]), math.sin(q[2])
    psid, phid, thetad = qd[0], qd[1], qd[2]
    r0 = qacc[3] - ((sp * st * phid - cp * ct * thetad) * psid - st * thetad * phid)
    r1 = qacc[4] - cp * phid * psid
    r2 = qacc[5] - ((-sp * ct * phid - cp * st * thetad) * psid + ct * thetad * phid)
    psidd = (ct * r2 - st * r0) / cp
    return np.array([psidd, ct * r0 + st * r2, r1 - sp * psidd, qacc[0], qacc[1], qacc[2]])


@dataclasses.dataclass
class LegReadings:
    """What the leg controller and the monitors read at the current state (paper coordinates).

    ``jacobian``, A = ∂L/∂q (6, 6) at q (column i: leg i + 1), is computed when first asked for
    (the leg servo does not need it)."""

    q: np.ndarray  #: (6,) [ψ φ θ X Y Z], rad and m
    qd: np.ndarray  #: (6,) q̇
    lengths: np.ndarray  #: (6,) leg lengths L, m
    rates: np.ndarray  #: (6,) L̇, m/s
    legs: np.ndarray  #: (6, 2, 3) base joint and platform joint of each leg, in e, m
    universal: np.ndarray  #: (6, 2) hinge angles of the universal joints, rad
    spherical: np.ndarray  #: (6,) tilt in the spherical joints, rad
    forces: np.ndarray  #: (6,) the leg forces in effect (held since the last set_legs), N
    geometry: StewartGeometry = dataclasses.field(repr=False, compare=False, default=None)

    @functools.cached_property
    def jacobian(self) -> np.ndarray:
        return self.geometry.leg_jacobian(self.q)


def _angles_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angles between the rows of u and v (n, 3) as atan2(|u × v|, u·v) (the cross product written
    out: np.cross costs more than the rest of a reading)."""
    ux, uy, uz, vx, vy, vz = u[:, 0], u[:, 1], u[:, 2], v[:, 0], v[:, 1], v[:, 2]
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    return np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * vx + uy * vy + uz * vz)


class StewartPlant:
    """The generated Stewart model of ``design``'s footprint, stepped by MuJoCo."""

    name = "mujoco"
    precision = "float64"

    def __init__(
        self,
        design=None,
        *,
        dt: float | None = None,
        generated: GeneratedStewart | None = None,
        integrator: str | None = None,
    ):
        self.generated = generated or generate(design)
        self.design = self.generated.design
        self.geometry: StewartGeometry = self.generated.geometry
        self.limits = leg_limits(self.geometry)
        self.model = mujoco.MjModel.from_xml_string(self.generated.xml)
        if dt is not None:
            self.model.opt.timestep = positive("timestep", dt, "s")
        if integrator is not None:
            if integrator not in INTEGRATORS:
                raise TensegrityError(
                    f"unknown integrator {integrator!r}: choose one of {', '.join(INTEGRATORS)}"
                )
            self.model.opt.integrator = INTEGRATORS.index(integrator)
        self.dt = float(self.model.opt.timestep)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._hinge = np.array(
            [[m.joint(f"leg{n}_u{k}").qposadr[0] for k in (1, 2)] for n in range(1, 7)]
        )
        self._slide = np.array([m.joint(f"leg{n}").qposadr[0] for n in range(1, 7)])
        self._slide_v = np.array([m.joint(f"leg{n}").dofadr[0] for n in range(1, 7)])
        self._leg_dofs = np.setdiff1d(np.arange(m.nv), np.arange(6))  # every dof but the cabin's
        self._base_site = np.array([m.site(f"base_joint_{n}").id for n in range(1, 7)])
        self._tip_site = np.array([m.site(f"leg{n}_tip").id for n in range(1, 7)])
        self._platform_site = np.array([m.site(f"platform_joint_{n}").id for n in range(1, 7)])
        self._rod_body = np.array([m.body(f"leg{n}_rod").id for n in range(1, 7)])
        self._cabin_body = m.body("cabin").id
        self.psi_branch = float(self.geometry.home[0])
        self._state = None
        self._forces_changed = False
        self.reset_equilibrium()

    # -- state -------------------------------------------------------------------------------
    def reset_equilibrium(self) -> None:
        """At rest at home with the static leg forces that hold it (keyframe ``home``), time 0."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        self._forwarded(float(self.geometry.home[0]))

    def reset(self, q, qd) -> None:
        """The cabin at q, q̇ (paper coordinates) and the legs where the closure puts them, time 0;
        the leg forces are the static ones at home."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        if (
            q.shape != (6,)
            or qd.shape != (6,)
            or not (np.isfinite(q).all() and np.isfinite(qd).all())
        ):
            raise SimulationError(
                f"q and qd must be 6 finite numbers each (rad, m), got shapes {q.shape}, {qd.shape}"
            )
        g = self.geometry
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        d = self.data
        d.qpos[:7] = qpos_from_q(q)
        d.qpos[self._hinge] = g.universal_angles(q)
        d.qpos[self._slide] = g.leg_lengths(q) - g.leg_length_home
        d.qvel[:6] = qvel_from_qd(q, qd)
        mujoco.mj_forward(self.model, d)
        d.qvel[self._leg_dofs] = self._leg_velocities(d.qvel[:6])
        self._forwarded(float(q[0]))

    def _leg_velocities(self, cabin_qvel) -> np.ndarray:
        """The legs' joint velocities that keep each tip moving with its platform joint (the
        connects' velocity constraints, 18 equations in 18 unknowns, from MuJoCo's site
        Jacobians)."""
        m, d = self.model, self.data
        jac = np.zeros((18, m.nv))
        jp, jr, jq = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for i in range(6):
            mujoco.mj_jacSite(m, d, jp, jr, self._tip_site[i])
            mujoco.mj_jacSite(m, d, jq, jr, self._platform_site[i])
            jac[3 * i : 3 * i + 3] = jp - jq
        return np.linalg.solve(jac[:, self._leg_dofs], -jac[:, :6] @ cabin_qvel)

    def _forwarded(self, psi_branch: float) -> None:
        mujoco.mj_forward(self.model, self.data)
        self._qpos_forwarded = self.data.qpos.tolist()
        self._state = None
        self._forces_changed = False
        self.psi_branch = psi_branch

    def _paper(self) -> tuple[np.ndarray, np.ndarray]:
        if self._state is None:
            self._state = cabin_state(self.data.qpos, self.data.qvel, self.psi_branch)
            self.psi_branch = float(self._state[0][0])
        return self._state

    def read(self) -> LegReadings:
        """Readings at the current state (mj_forward has run: after a reset or a step)."""
        q, qd = self._paper()
        d = self.data
        legs = np.empty((6, 2, 3))
        legs[:, 0], legs[:, 1] = d.site_xpos[self._base_site], d.site_xpos[self._tip_site]
        rod_axis = d.xmat[self._rod_body][
            :, 2::3
        ]  # each rod's z axis in e (column 2 of its rotation)
        in_cabin = rod_axis @ d.xmat[self._cabin_body].reshape(3, 3)  # rows: Rᵀ u_i
        tilt = _angles_between(in_cabin, self.geometry.home_directions)
        return LegReadings(
            q.copy(),
            qd.copy(),
            d.qpos[self._slide] + self.geometry.leg_length_home,
            d.qvel[self._slide_v],
            legs,
            d.qpos[self._hinge],
            tilt,
            d.ctrl.copy(),
            self.geometry,
        )

    # -- actuation and stepping ----------------------------------------------------------------
    def set_legs(self, forces) -> None:
        """The six leg forces (N, positive extending), held until the next call. MuJoCo clamps
        each to the actuators' ctrlrange, ± the force limit."""
        self.data.ctrl[:] = forces
        self._forces_changed = True

    def step(self) -> None:
        """One period: ``mj_step`` (the model's integrator), then mj_forward at the new state,
        as the tensegrity's plant does (its docstring gives the measured reason for calling
        MuJoCo's step rather than skipping the position stage that mj_forward already did)."""
        m, d = self.model, self.data
        t_end = d.time + m.opt.timestep
        with quiet_warnings():
            mujoco.mj_step(m, d)
        if diverged(d):
            raise SimulationError(
                f"MuJoCo diverged in the step ending at t = {t_end:.6g} s ({divergence_cause(d)})"
            )
        self._forwarded(self.psi_branch)

    def acceleration(self) -> np.ndarray:
        """q̈ of the cabin at the current state with the leg forces in effect (recomputed if
        set_legs came after the last forward)."""
        if self._forces_changed:
            mujoco.mj_forwardSkip(self.model, self.data, _STAGE_POS, 0)
            self._forces_changed = False
        q, qd = self._paper()
        return cabin_acceleration(self.data.qacc, q, qd)

    def energy(self) -> float:
        """Kinetic + gravitational energy of cabin and legs (mj_energyPos, mj_energyVel), J."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def integrator(self) -> str:
        return mujoco.mjtIntegrator(int(self.model.opt.integrator)).name[len("mjINT_") :].lower()
