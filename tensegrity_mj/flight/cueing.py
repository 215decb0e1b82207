"""Motion cueing: from the aircraft's motion to the cabin motion (q^d, q̇^d, q̈^d) the controller
tracks.

Algorithms (:data:`ALGORITHMS`): ``none`` (the paper's exact tracking of the motion relative
to the trim; it leaves the domain D within seconds), ``classical`` (Reid & Nahon classical
washout, :class:`ClassicalParams`) and ``mpc`` (model-predictive cueing with the vestibular
model in the prediction, :mod:`.cueing_mpc`).

Cueing coordinates c = [x, y, z, roll, pitch, yaw]: the cabin's displacement from its
equilibrium q_g along its own forward, left and up axes at q_g (s1, s2, s3 at rest), and its
rotation angles about those axes, all relative to q_g. They map linearly onto the paper's
q = [ψ, φ, θ, X, Y, Z] (:meth:`Workspace.paper_map`):

    ψ = ψ_g + yaw,  φ = φ_g + roll,  θ = θ_g + pitch,
    (X, Y) = (X_g, Y_g) + R3(ψ_g)(x, y),  Z = Z_g + z

(R = R3(ψ)R1(φ)R2(θ): φ rotates about the cabin's forward axis — positive lowers the right
side — and θ about its left axis — positive lowers the nose). In the pilot's frame p
(x forward, y left, z up) the cabin's specific force at small angles is

    f_x ≈ a_x − g·pitch + h θ̈,   f_y ≈ a_y + g·roll − h φ̈,   f_z ≈ g + a_z

for a head at height h above the cabin's mass centre; ω_p ≈ (roll rate, pitch rate, yaw rate).
So a sustained forward specific force is given by pitching the nose up (pitch < 0) and a
sustained leftward one by rolling right (roll > 0): tilt coordination.

Every algorithm produces **knots**: the cabin state (c, ċ, c̈) at its update instants
(:class:`CabinKnots`). Between knots the motion is the quintic that matches position,
velocity and acceleration at both ends (:func:`sample_knots`), so q^d is C² (q̈^d continuous
and bounded) and q̇^d, q̈^d are exactly the derivatives of q^d on the controller's grid.
A knot computed from the aircraft sample at t_k describes the cabin at t_k + h (one update
period later: the interval [t_k, t_k + h] is flown toward it), which makes ``none`` and
``classical`` causal; the MPC plans that interval itself, so its knots are not delayed.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from scipy import signal

from ..errors import TensegrityError
from .cueing_mpc import cue_mpc
from .knots import CabinKnots, CueingResult, delayed, sample_knots
from .vestibular import VestibularModel
from .workspace import Workspace, paper_map

__all__ = [
    "ALGORITHMS",
    "AXES",
    "CabinKnots",
    "ClassicalParams",
    "CueingResult",
    "Workspace",
    "cue",
    "cue_classical",
    "cue_none",
    "paper_map",
    "sample_knots",
]

ALGORITHMS = ("none", "classical", "mpc")
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


# ----------------------------------------------------------------------------------- none
def cue_none(motion, workspace: Workspace) -> CueingResult:
    """The paper's exact tracking: the cabin repeats the aircraft's motion relative to its trim.

    Translation = the aircraft's displacement from its trimmed uniform translation (trim-heading
    axes: forward, left, up); roll = φ − φ_0, pitch = −(θ − θ_0), yaw = −(ψ − ψ_0) (the cabin's
    angles are about its forward, left and up axes; aviation pitch is nose-up positive and yaw
    nose-right positive), one angle at a time (exact for rotations about one axis, as in the
    paper's longitudinal case).
    """
    sign = np.array([1.0, -1.0, -1.0])
    c = np.hstack([motion.position, (motion.attitude - motion.attitude[0]) * sign])
    cd = np.hstack([motion.velocity, motion.attitude_rate * sign])
    cdd = np.hstack([motion.acceleration, motion.attitude_acceleration * sign])
    return CueingResult("none", delayed(motion.t, c, cd, cdd, motion.dt))


# ----------------------------------------------------------------------------------- classical
@dataclasses.dataclass(frozen=True)
class ClassicalParams:
    """Classical washout (Reid & Nahon 1985, 1986; Nahon & Reid 1990). SI units, radians.

    Translation, each axis i of the pilot's frame: ũ_i = K_i L_i tanh(Δf_i / L_i) (scaled,
    smoothly limited deviation of the specific force from trim), then the third-order
    high-pass s³/((s² + 2ζω_n s + ω_n²)(s + ω_b)) gives the cabin acceleration, integrated
    twice into displacement. ω_n is not a free constant: it is the smallest value for which
    any input with |ũ| ≤ K L keeps the displacement inside the workspace,
    ω_n = sqrt(c K L / x_max) with c = ∫|h₁| the L1 norm of the position impulse response at
    ω_n = 1 (ω_b = ``break_ratio`` ω_n), x_max from the domain D (:meth:`Workspace.limits`).

    Tilt coordination (x, y): the target tilt β* = asin(ũ/g) (pitch −asin(ũ_x/g), roll
    +asin(ũ_y/g)), softly limited to ``tilt_fraction`` of the angle room, is followed by a
    critically damped second-order loop (natural frequency ``tilt_frequency``) whose commanded
    rate is smoothly saturated below ``tilt_rate_fraction`` of the pilot's rotation threshold
    (vestibular model): the pilot does not perceive the tilt as a rotation.

    Rotation, each axis: ω̃ = K_ω L_ω tanh(ω/L_ω) through the second-order high-pass
    s²/(s² + 2ω_r s + ω_r²) (ζ = 1), integrated into angle; ω_r is again the smallest value
    keeping the angle within the room left by the tilt: ∫|h| = 2/(e ω_r) for this filter.
    """

    scale: tuple[float, float, float] = (0.6, 0.6, 0.6)
    limit: tuple[float, float, float] = (2.0, 2.0, 3.0)  #: m/s², on the unscaled deviation
    damping: float = 1.0
    break_ratio: float = 0.1
    tilt_fraction: float = 0.5
    tilt_frequency: float = 1.0  #: rad/s
    tilt_rate_fraction: float = 0.8
    rotation_scale: tuple[float, float, float] = (0.6, 0.6, 0.6)
    rotation_limit: tuple[float, float, float] = (math.radians(20.0),) * 3  #: rad/s
    pose_share: float = (
        0.7  #: of each tendon's tension budget, for poses (the rest for accelerations)
    )
    simultaneity: float = 0.5  #: scale on single-axis pose limits (:meth:`Workspace.box`)


@functools.lru_cache(maxsize=16)
def position_gain(damping: float, break_ratio: float) -> float:
    """c = ∫|h₁(t)| dt for H₁(s) = s/((s² + 2ζs + 1)(s + r)): displacement per unit input of the
    washout at ω_n = 1."""
    den = np.polymul([1.0, 2 * damping, 1.0], [1.0, break_ratio])
    slowest = min(
        break_ratio, damping - math.sqrt(damping**2 - 1) if damping >= 1 else damping
    )  # decay rates
    t = np.linspace(0.0, 40.0 / slowest, 400001)  # e^-40: the tail is below round-off
    _, h = signal.impulse(([1.0, 0.0], den), T=t)
    return float(np.trapezoid(np.abs(h), t))


@functools.lru_cache(maxsize=16)
def acceleration_gain(damping: float, break_ratio: float) -> float:
    """∫|h| of the high-pass s³/((s² + 2ζs + 1)(s + r)) (its unit feedthrough included): peak |a|
    per unit |ũ|."""
    den = np.polymul([1.0, 2 * damping, 1.0], [1.0, break_ratio])
    num = np.trim_zeros(
        np.polysub([1.0, 0.0, 0.0, 0.0], den), "f"
    )  # strictly proper part: H = 1 + num/den
    slowest = min(break_ratio, damping - math.sqrt(damping**2 - 1) if damping >= 1 else damping)
    t = np.linspace(0.0, 40.0 / slowest, 400001)
    _, h = signal.impulse((num, den), T=t)
    return 1.0 + float(np.trapezoid(np.abs(h), t))


def _zoh(a, b, c, d, dt):
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), dt, method="zoh")
    return ad, bd, cd, dd


def translation_filter(omega_n: float, damping: float, break_ratio: float, dt: float):
    """Discrete (A, B, C, D): input ũ, state [high-pass (3), velocity, displacement], outputs [p, v,
    a]."""
    num = [1.0, 0.0, 0.0, 0.0]
    den = np.polymul([1.0, 2 * damping * omega_n, omega_n**2], [1.0, break_ratio * omega_n])
    ah, bh, ch, dh = signal.tf2ss(num, den)
    a = np.zeros((5, 5))
    a[:3, :3], a[3, :3], a[4, 3] = ah, ch[0], 1.0
    b = np.concatenate([bh[:, 0], dh[0], [0.0]])[:, None]
    c = np.zeros((3, 5))
    c[0, 4], c[1, 3], c[2, :3] = 1.0, 1.0, ch[0]
    d = np.array([[0.0], [0.0], [dh[0, 0]]])
    return _zoh(a, b, c, d, dt)


def rotation_filter(omega_r: float, dt: float):
    """Discrete (A, B, C, D): input ω̃, state [high-pass (2), angle], outputs [angle, rate,
    acceleration]."""
    ah, bh, ch, dh = signal.tf2ss([1.0, 0.0, 0.0], [1.0, 2 * omega_r, omega_r**2])
    a = np.zeros((3, 3))
    a[:2, :2], a[2, :2] = ah, ch[0]
    b = np.concatenate([bh[:, 0], dh[0]])[:, None]
    c = np.zeros((3, 3))
    c[0, 2], c[1, :2], c[2, :2] = (
        1.0,
        ch[0],
        ch[0] @ ah,
    )  # rate = C x + D u; its derivative for constant u
    d = np.array([[0.0], [dh[0, 0]], [ch[0] @ bh[:, 0]]])
    return _zoh(a, b, c, d, dt)


def _run_filter(ad, bd, cd, dd, u):
    """Outputs (N, m) of the discrete system for the scalar input sequence u (N,), from rest."""
    x = np.zeros(ad.shape[0])
    out = np.empty((len(u), cd.shape[0]))
    for k, uk in enumerate(u):
        out[k] = cd @ x + dd[:, 0] * uk
        x = ad @ x + bd[:, 0] * uk
    return out


def classical_design(params: ClassicalParams, workspace: Workspace, model: VestibularModel) -> dict:
    """Break frequencies, limits, tilt limits and rates derived from the workspace (see
    :class:`ClassicalParams`)."""
    lim, acc = workspace.box(params.pose_share, params.simultaneity)
    c = position_gain(params.damping, params.break_ratio)
    c_acc = acceleration_gain(params.damping, params.break_ratio)
    # the smooth limit K L: at most what the acceleration bound allows through the high-pass
    kl = np.minimum(np.array(params.scale) * np.array(params.limit), acc[:3] / c_acc)
    omega_n = np.sqrt(c * kl / lim[:3])
    tilt_max = params.tilt_fraction * lim[3:5]  # roll, pitch
    rot_room = lim[3:] - np.array([tilt_max[0], tilt_max[1], 0.0])
    klw = np.array(params.rotation_scale) * np.array(params.rotation_limit)
    omega_r = 2.0 * klw / (math.e * rot_room)
    rate_max = params.tilt_rate_fraction * np.array(model.thresholds[3:5])
    return {
        "omega_n": omega_n,
        "omega_r": omega_r,
        "tilt_max": tilt_max,
        "tilt_rate_max": rate_max,
        "limits": lim,
        "accel_limits": acc,
        "input_limit": kl,
        "position_gain": c,
        "acceleration_gain": c_acc,
    }


def _tilt(target, rate_max: float, omega: float, dt: float):
    """Rate-limited critically damped tilt: β̈ = (r* − β̇)/τ, r* = r_max tanh(k (β* − β)/r_max), k
    = 1/(4τ), τ = 1/(2ω).

    r* is held over each period and the first-order rate lag solved exactly, so |β̇| < r_max at every
    sample.
    """
    loop = _tilt_loop(rate_max, omega, dt)
    beta = rate = 0.0
    out = np.empty((len(target), 3))
    for i, tgt in enumerate(target):
        out[i], beta, rate = _tilt_step(beta, rate, tgt, *loop)
    return out


def _tilt_loop(rate_max: float, omega: float, dt: float) -> tuple:
    """The constants of :func:`_tilt`'s loop: (r_max, τ, k, e^(−dt/τ), dt)."""
    tau = 0.5 / omega
    return rate_max, tau, 0.25 / tau, math.exp(-dt / tau), dt


def _tilt_step(beta: float, rate: float, target: float, rate_max, tau, k, e, dt):
    """One sample of :func:`_tilt`: ((β, β̇, β̈) now, β and β̇ one sample later)."""
    r_cmd = rate_max * math.tanh(k * (target - beta) / rate_max)
    now = (beta, rate, (r_cmd - rate) / tau)
    beta += r_cmd * dt + (rate - r_cmd) * tau * (1.0 - e)
    rate = r_cmd + (rate - r_cmd) * e
    return now, beta, rate


def cue_classical(
    motion,
    workspace: Workspace,
    params: ClassicalParams | None = None,
    model: VestibularModel | None = None,
) -> CueingResult:
    """Classical washout of the aircraft's trim-relative specific force and angular velocity."""
    params = params or ClassicalParams()
    model = model or VestibularModel()
    des = classical_design(params, workspace, model)
    g, dt = workspace.gravity, motion.dt
    u, w, targets = classical_inputs(motion.stimulus(g), input_limits(des, params, g))
    n = len(motion.t)
    c, cd, cdd = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
    for i in range(3):
        out = _run_filter(
            *translation_filter(des["omega_n"][i], params.damping, params.break_ratio, dt), u[:, i]
        )
        c[:, i], cd[:, i], cdd[:, i] = out.T
    for i in range(3):
        out = _run_filter(*rotation_filter(des["omega_r"][i], dt), w[:, i])
        c[:, 3 + i], cd[:, 3 + i], cdd[:, 3 + i] = out.T
    for j, axis in enumerate(TILT_AXES):
        tilt = _tilt(targets[..., j], des["tilt_rate_max"][j], params.tilt_frequency, dt)
        c[:, axis] += tilt[:, 0]
        cd[:, axis] += tilt[:, 1]
        cdd[:, axis] += tilt[:, 2]
    info = {k: np.asarray(v).tolist() if isinstance(v, np.ndarray) else v for k, v in des.items()}
    return CueingResult("classical", delayed(motion.t, c, cd, cdd, dt), info=info)


#: the tilt-coordinated axes (roll, pitch), the specific-force component each answers and its sign:
#: roll from the leftward force, pitch (nose down positive) from the forward force
TILT_AXES = (3, 4)
_TILT_FORCE, _TILT_SIGN = [1, 0], np.array([1.0, -1.0])


def input_limits(design: dict, params: ClassicalParams, gravity: float) -> tuple:
    """The constants of :func:`classical_inputs`: (trim force, K L, L, K_ω L_ω, L_ω, tilt limits,
    g)."""
    lim_w = np.array(params.rotation_limit)
    return (
        np.array([0.0, 0.0, gravity]),
        design["input_limit"],
        design["input_limit"]
        / np.array(params.scale),  # L, reduced where the acceleration bound asks
        np.array(params.rotation_scale) * lim_w,
        lim_w,
        design["tilt_max"],
        gravity,
    )


def classical_inputs(stimulus, limits: tuple):
    """What the washout filters take from stimulus rows (…, 6) = (f, ω): the scaled, smoothly
    limited specific-force deviation ũ = K L tanh(Δf/L) (…, 3), angular velocity
    ω̃ = K_ω L_ω tanh(ω/L_ω) (…, 3), and the softly limited tilt targets (roll, pitch) (…, 2)
    (see :class:`ClassicalParams`); ``limits`` from :func:`input_limits`."""
    trim, kl, lim_f, klw, lim_w, tmax, gravity = limits
    stim = np.asarray(stimulus, dtype=float)
    u = kl * np.tanh((stim[..., :3] - trim) / lim_f)
    w = klw * np.tanh(stim[..., 3:] / lim_w)
    target = _TILT_SIGN * np.arcsin(np.clip(u[..., _TILT_FORCE] / gravity, -1.0, 1.0))
    return u, w, tmax * np.tanh(target / tmax)


class ClassicalWashout:
    """Classical washout one stimulus sample at a time: :func:`cue_classical`'s filters, stepped.

    Causal and streaming: :meth:`update` takes the stimulus row (f, ω) (6,) held over the sample
    period ``dt`` from now and returns the cabin state (c, ċ, c̈) (6,) each at the sample's instant:
    the filters' outputs C x + D u, which :func:`cue_classical` computes for the same sample (and
    then places on the knot one period later, for its interpolation). The same design, filters,
    input limits and tilt loop (:func:`classical_design`, :func:`translation_filter`,
    :func:`rotation_filter`, :func:`classical_inputs`, ``_tilt_step``); the six filters are
    stacked into one block-diagonal system, x_{k+1} = [A B][x; u], y_k = [C D][x; u], so a sample
    costs two small products instead of twelve (the same sums; only their rounding order may
    differ from the per-axis recursion).
    """

    def __init__(
        self,
        workspace: Workspace,
        dt: float,
        params: ClassicalParams | None = None,
        model: VestibularModel | None = None,
    ):
        self.params = params or ClassicalParams()
        self.gravity, self.dt = workspace.gravity, float(dt)
        self.design = des = classical_design(self.params, workspace, model or VestibularModel())
        p = self.params
        filters = [
            translation_filter(des["omega_n"][i], p.damping, p.break_ratio, self.dt)
            for i in range(3)
        ] + [rotation_filter(des["omega_r"][i], self.dt) for i in range(3)]
        n = sum(f[0].shape[0] for f in filters)
        self._next, self._out = np.zeros((n, n + 6)), np.zeros((18, n + 6))
        i = 0
        for axis, (ad, bd, cd, dd) in enumerate(filters):
            k = ad.shape[0]
            self._next[i : i + k, i : i + k], self._next[i : i + k, n + axis] = ad, bd[:, 0]
            (
                self._out[3 * axis : 3 * axis + 3, i : i + k],
                self._out[3 * axis : 3 * axis + 3, n + axis],
            ) = cd, dd[:, 0]
            i += k
        self._tilt_loops = [
            _tilt_loop(des["tilt_rate_max"][j], p.tilt_frequency, self.dt) for j in range(2)
        ]
        self._limits = input_limits(des, p, self.gravity)
        self.reset()

    def reset(self) -> None:
        """Back to rest at q_g (every filter state zero)."""
        self._x = np.zeros(self._next.shape[0])
        self._tilt_state = [(0.0, 0.0), (0.0, 0.0)]

    def update(self, stimulus) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, ċ, c̈) (6,) each, now, for the stimulus row (f, ω) (6,) held from now on."""
        u, w, targets = classical_inputs(stimulus, self._limits)
        v = np.concatenate([self._x, u, w])
        out = (self._out @ v).reshape(6, 3)  # (axis, [position, rate, acceleration])
        self._x = self._next @ v
        for j, axis in enumerate(TILT_AXES):
            now, beta, rate = _tilt_step(
                *self._tilt_state[j], float(targets[j]), *self._tilt_loops[j]
            )
            self._tilt_state[j] = (beta, rate)
            out[axis] += now
        return out[:, 0], out[:, 1], out[:, 2]

    def info(self) -> dict:
        """The design (break frequencies, limits), JSON-ready."""
        return {
            k: np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
            for k, v in self.design.items()
        }


# ----------------------------------------------------------------------------------- dispatch
def cue(
    algorithm: str,
    motion,
    workspace: Workspace,
    params=None,
    model: VestibularModel | None = None,
    *,
    realtime: bool = False,
) -> CueingResult:
    """Run cueing ``algorithm`` (one of :data:`ALGORITHMS`) on an :class:`~.sources.AircraftMotion`.

    ``realtime``: the MPC's updates get their wall-clock budget (:func:`.cueing_mpc.cue_mpc`); the
    other algorithms' cost does not depend on it."""
    if algorithm == "none":
        return cue_none(motion, workspace)
    if algorithm == "classical":
        return cue_classical(motion, workspace, params, model)
    if algorithm == "mpc":
        return cue_mpc(motion, workspace, params, model, realtime=realtime)
    raise TensegrityError(f"unknown cueing {algorithm!r}: choose one of {', '.join(ALGORITHMS)}")
