"""The MuJoCo plant: the generated MJCF model stepped by MuJoCo, read in the paper's coordinates.

MuJoCo's free joint has qpos = [x y z qw qx qy qz] and qvel = [v (world), ω (body)]; the
conversion to q = [ψ φ θ X Y Z] and q̇ is :mod:`tensegrity_mj.model.coordinates` (the same
functions every path uses). A(q) is built from MuJoCo's own tendon Jacobian (ten_J), not
from the analytic model.

MuJoCo reports divergence through each MjData's warning counters; the plant reads those
(no process-wide warning handler) and raises :class:`~tensegrity_mj.errors.SimulationError`
with the cause. MuJoCo itself prints its warning text (and appends it to MUJOCO_LOG.TXT in
the working folder) unless a handler is set: :meth:`MujocoPlant.step` and the compiled loop
set a silent one for the duration of their MuJoCo calls (:func:`quiet_warnings`) and restore
the caller's.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math

import mujoco
import numpy as np

from ..checks import positive
from ..errors import SimulationError, TensegrityError
from ..model.coordinates import (
    PaperState,
    paper_acceleration,
    paper_jacobian,
    paper_state,
    qpos_from_q,
    qvel_from_qd,
)
from ..model.geometry import BARS
from ..model.mjcf import GeneratedModel, generate
from ..model.prestress import PSI0
from .base import PlantReadings

_DIVERGENCE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
_BADQACC, _BADQPOS, _BADQVEL = (int(w) for w in _DIVERGENCE)
DIVERGENCE_WARNINGS = (_BADQACC, _BADQPOS, _BADQVEL)  #: indices into mjData.warning
_STAGE_POS = mujoco.mjtStage.mjSTAGE_POS
INTEGRATORS = (
    "euler",
    "rk4",
    "implicit",
    "implicitfast",
)  #: the ones make_plant offers, in mjtIntegrator order


@dataclasses.dataclass(frozen=True)
class NativeHandles:
    """Raw addresses of a plant's MuJoCo model and data and of the arrays a compiled loop uses."""

    #: (11,) uint64: model, data, qpos, qvel, qacc, ten_J, ten_length, site_xpos, warning,
    #: lengthspring, stiffness
    addresses: np.ndarray
    sites: np.ndarray  #: (12,) site ids of the bar end points (bars × (bottom, top))
    integrator: int  #: mjtIntegrator
    nsite: int
    ten_j_nnz: int
    nwarning: int


#: arena + stack of each cabin's MjData in a batch (bytes). One step of the 1-body, 12-tendon,
#: contact-free model uses ~2.6 kB (maxuse_arena + maxuse_stack); MuJoCo's default sizes ~13 MB
#: per MjData, which thousands of cabins cannot afford. 100× margin, checked in
#: tests/test_fast_path.py.
PHYSICS_MEMORY = 256 * 1024


def physics_model(generated: GeneratedModel) -> mujoco.MjModel:
    """The model without its visual meshes and with a small arena (for many cabins at once).

    The mesh geoms are visual only (density 0, no contacts; the cabin's inertia is given
    explicitly), so the dynamics are the full model's bit for bit (tests/test_fast_path.py).
    """
    spec = mujoco.MjSpec.from_string(generated.xml)
    spec.memory = PHYSICS_MEMORY
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec.compile()


@contextlib.contextmanager
def quiet_warnings():
    """MuJoCo's warning text silenced for the block (the caller's handler restored after).

    Divergence is still detected: from each MjData's own warning counters.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_ignore)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _ignore(_message: str) -> None:
    return None


class MujocoPlant:
    """A compiled model of ``design`` (or a given :class:`GeneratedModel`) stepped by MuJoCo.

    ``model`` may pass an already compiled model of ``generated`` (e.g. a copy of
    :func:`physics_model`), which the plant then owns: the closed loop writes rest lengths
    into it.
    """

    name = "mujoco"
    precision = "float64"

    def __init__(
        self,
        design,
        *,
        dt: float | None = None,
        generated: GeneratedModel | None = None,
        integrator: str | None = None,
        model: mujoco.MjModel | None = None,
    ):
        self.design = design
        self.generated = generated or generate(design)
        self.model = (
            model if model is not None else mujoco.MjModel.from_xml_string(self.generated.xml)
        )
        if dt is not None:
            self.model.opt.timestep = positive("timestep", dt, "s")
        if integrator is not None:
            if integrator not in INTEGRATORS:
                raise TensegrityError(
                    f"unknown integrator {integrator!r}: choose one of {', '.join(INTEGRATORS)}"
                )
            self.model.opt.integrator = INTEGRATORS.index(integrator)
        self.dt = float(self.model.opt.timestep)
        #: the generated model's tendons (the prestress rest lengths and rates k/l_r): reset
        #: restores them
        self._prestress_tendons = (
            self.model.tendon_lengthspring[:, 1].copy(),
            self.model.tendon_stiffness.copy(),
        )
        self._tendons_changed = (
            False  # set_tendons since the last forward: acceleration() must recompute
        )
        self.data = mujoco.MjData(self.model)
        self._site = np.array([[self.model.site(n).id for n in bar] for bar in BARS])
        self._jac = np.zeros((self.model.ntendon, self.model.nv))
        #: ψ is read on the branch nearest this value (the last ψ read): trajectories stay
        #: continuous
        self.psi_branch = PSI0
        self._state: PaperState | None = (
            None  # of the current MuJoCo state, cleared whenever it changes
        )
        self.reset_keyframe("equilibrium")

    @classmethod
    def copies(
        cls,
        design,
        n: int,
        *,
        generated: GeneratedModel | None = None,
        dt: float | None = None,
        integrator: str | None = None,
    ) -> list[MujocoPlant]:
        """``n`` plants of one design on copies of one compiled :func:`physics_model` (each owns its
        model)."""
        generated = generated or generate(design)
        template = physics_model(generated)
        return [
            cls(
                design, dt=dt, generated=generated, integrator=integrator, model=copy.copy(template)
            )
            for _ in range(n)
        ]

    # -- state ---------------------------------------------------------------------------
    def reset_keyframe(self, name: str) -> None:
        """At rest in keyframe ``name``, the prestress tendons restored, time 0."""
        self.set_tendons(*self._prestress_tendons)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(name).id)
        self._forwarded(PSI0)
        self.psi_branch = float(self._paper().q[0])

    def reset_equilibrium(self) -> None:
        """At rest in the generated model's equilibrium keyframe (prestress rest lengths)."""
        self.reset_keyframe("equilibrium")

    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        self.set_tendons(*self._prestress_tendons)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos_from_q(q)
        self.data.qvel[:] = qvel_from_qd(q, qd)
        self._forwarded(float(q[0]))

    def _forwarded(self, psi_branch: float) -> None:
        """mj_forward at the current state; bookkeeping follows."""
        mujoco.mj_forward(self.model, self.data)
        self.adopt(psi_branch)

    def adopt(self, psi_branch: float) -> None:
        """Take over a state someone else computed on this plant's MjData (the compiled loop):
        mj_forward has run at it; ψ continues from ``psi_branch``."""
        self._state = None
        self._tendons_changed = False
        self.psi_branch = float(psi_branch)

    def _paper(self):
        if self._state is None:
            self._state = paper_state(self.data.qpos, self.data.qvel, self.psi_branch)
            self.psi_branch = float(self._state.q[0])
        return self._state

    def read(self) -> PlantReadings:
        """Readings at the current state (mj_forward has run: after reset or step)."""
        st = self._paper()
        mujoco.mju_sparse2dense(
            self._jac,
            self.data.ten_J,
            self.model.ten_J_rownnz,
            self.model.ten_J_rowadr,
            self.model.ten_J_colind,
        )
        bars = self.data.site_xpos[self._site]
        return PlantReadings(
            st.q.copy(),
            st.qd.copy(),
            self.data.ten_length.copy(),
            paper_jacobian(self._jac, st),
            bars.copy(),
        )

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        # column 1 of the whole live array (the per-tendon accessor model.tendon(i) misindexes
        # lengthspring)
        self.model.tendon_lengthspring[:, 1] = rest_lengths
        self.model.tendon_stiffness[:] = spring_rates
        self._tendons_changed = True

    def step(self) -> None:
        """One period: ``mj_step`` (the model's integrator), then mj_forward at the new state.

        The readings after a step need mj_forward at the new state, so mj_step's own
        mj_forward at the start of the next step redoes a position stage (kinematics, tendon
        lengths and Jacobian, mass matrix) already computed for that qpos. Skipping it
        (mj_forwardSkip from mjSTAGE_POS, then the integrator) is bit-identical but saves little
        here: 11 k of 252 k instructions per RK4 step of this plant (4 %) and 17 k of 171 k per
        Euler step (10 %), counted with callgrind over 1000 steps of the paper's design, where the
        Python around the calls dominates. So the plain plant calls MuJoCo's mj_step; the compiled
        loop (:mod:`tensegrity_mj.compiled.kernels`), whose step is MuJoCo's work alone, skips it
        and is pinned against this plant (tests/test_fast_path.py).
        """
        m, d = self.model, self.data
        t_end = d.time + m.opt.timestep  # MuJoCo resets data (time included) when it diverges
        with quiet_warnings():  # MuJoCo's own print and log file, for the step
            mujoco.mj_step(m, d)
        if diverged(d):
            raise SimulationError(
                f"MuJoCo diverged in the step ending at t = {t_end:.6g} s ({divergence_cause(d)})"
            )
        self._forwarded(self.psi_branch)

    def acceleration(self) -> np.ndarray:
        """q̈ at the current state with the current tendons (recomputed if set_tendons came after the
        last forward)."""
        if (
            self._tendons_changed
        ):  # the velocity and acceleration stages with the new tendons; qpos is unchanged
            mujoco.mj_forwardSkip(self.model, self.data, _STAGE_POS, 0)
            self._tendons_changed = False
        return paper_acceleration(self.data.qacc, self._paper())

    def energy(self) -> float:
        """Kinetic + tendon-spring + gravity energy, computed by MuJoCo (mj_energyPos,
        mj_energyVel)."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def integrator(self) -> str:
        """The model's integrator (rk4, euler, implicit, implicitfast, or the model's own), read
        from the model."""
        return mujoco.mjtIntegrator(int(self.model.opt.integrator)).name[len("mjINT_") :].lower()

    # -- the compiled loop's view ------------------------------------------------------------
    def native(self) -> NativeHandles:
        """Addresses of this plant's MuJoCo memory for the compiled loop
        (:mod:`tensegrity_mj.compiled.fast_path`)."""
        m, d = self.model, self.data
        arrays = (
            d.qpos,
            d.qvel,
            d.qacc,
            d.ten_J,
            d.ten_length,
            d.site_xpos,
            d.warning.lastinfo,
            m.tendon_lengthspring,
            m.tendon_stiffness,
        )
        for a in arrays[:6] + arrays[7:]:
            if not a.flags.c_contiguous:  # pragma: no cover (MuJoCo's arrays are contiguous)
                raise SimulationError(
                    "MuJoCo array not contiguous: the compiled loop cannot drive this plant"
                )
        addr = np.array([m._address, d._address, *(a.ctypes.data for a in arrays)], dtype=np.uint64)
        return NativeHandles(
            addr,
            self._site.ravel().astype(np.int64),
            int(m.opt.integrator),
            int(m.nsite),
            int(d.ten_J.size),
            int(mujoco.mjtWarning.mjNWARNING),
        )


def diverged(data) -> bool:
    """A divergence warning on ``data`` or a non-finite state."""
    num = data.warning.number
    if num[_BADQACC] or num[_BADQPOS] or num[_BADQVEL]:
        return True
    qpos, qvel = data.qpos, data.qvel
    # finite state ⇔ finite sum of squares, unless a huge (> 1e154) entry overflows it: then check
    # exactly
    return not math.isfinite(qpos.dot(qpos) + qvel.dot(qvel)) and not (
        np.isfinite(qpos).all() and np.isfinite(qvel).all()
    )


_WARNING_TEXT = {
    _BADQACC: "Nan, Inf or huge value in QACC",
    _BADQPOS: "Nan, Inf or huge value in QPOS",
    _BADQVEL: "Nan, Inf or huge value in QVEL",
}


def divergence_cause(data) -> str:
    """MuJoCo's divergence warnings raised on ``data`` (its own counters, no global handler), in
    words."""
    said = [
        f"{_WARNING_TEXT[int(w)]} at DOF {int(data.warning[int(w)].lastinfo)} ({w.name})"
        for w in _DIVERGENCE
        if data.warning[int(w)].number
    ]
    return "; ".join(said) or "non-finite state"
