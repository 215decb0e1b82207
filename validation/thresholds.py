"""Every threshold of the validation suite, derived here and nowhere else.

The cases, the tests and the report read their thresholds from these functions; each
``metrics.json`` entry records the threshold beside the measured value. A threshold is an
error model's prediction for the engine at hand (its integrator's kind and step, its
floating-point type, the run's length), times :data:`MARGIN`, never a number tuned to pass.
An engine that misses one is reported as missing it.

The ingredients:

* the **linear error model** (:mod:`.error_model`): the linearised structure integrated by
  the method's own one-step matrix, which reproduces MuJoCo's measured free-response errors
  and energy errors to a few per cent (measured/predicted is in the report for every run);
* **rounding**: unit roundoff u = 2⁻⁵³ (float64) or 2⁻²⁴ (float32); a state of size S
  rounded once per step drifts like a random walk, u·S·√N after N steps (MuJoCo Warp's
  float32 runs sit at 0.3–0.6 of that);
* the **reference**: the analytic model integrated by DOP853 at rtol = atol = 1e-13, whose
  own error is below REF_TOL·S.
"""

from __future__ import annotations

import math

from tensegrity_mj.errors import TensegrityError

#: factor between an error model's prediction and the threshold: room for the nonlinear terms
#: of the perturbations and for each engine's own coordinates (quaternions vs Euler angles),
#: which the linear model leaves out (measured/predicted stays within 1 ± 0.1 on the paper's
#: design), and small enough that a regression doubling an error fails
MARGIN = 2.0
UNIT_ROUNDOFF = {"float64": 2.0**-53, "float32": 2.0**-24}
REF_TOL = 1e-13  #: DOP853 rtol = atol of the analytic reference


def unit_roundoff(precision: str) -> float:
    try:
        return UNIT_ROUNDOFF[precision]
    except KeyError:
        raise TensegrityError(
            f"unknown floating-point type {precision!r}: float64 or float32"
        ) from None


def rounding_floor(precision: str, scale: float, steps: int) -> float:
    """u·S·√N: the random walk of one rounding of a state of size S per step, plus the reference's
    REF_TOL·S."""
    return unit_roundoff(precision) * scale * math.sqrt(max(steps, 1)) + REF_TOL * scale


# ------------------------------------------------------------------------------ 1 equilibrium
def equilibrium(residual_engine: float, residual_reference: float, stiffness_min: float) -> float:
    """Distance allowed between the engine's and the analytic equilibrium (m or rad).

    Each is the zero of its own force balance F(q) = A T + Ĝ to within its residual r
    (engine: ‖M q̈‖ at rest at its equilibrium, from the plant's own accelerations, so it
    includes how its state is stored — 12-digit keyframes, float32 — and its solver's
    stopping point; reference: the analytic Newton residual). To first order
    ‖δq‖ ≤ ‖K⁻¹‖ r = r / λ_min(K), so the two agree within (r_e + r_a)/λ_min(K) if their
    force laws are the same; × MARGIN for the first-order step.
    """
    return MARGIN * (residual_engine + residual_reference) / stiffness_min


def equilibrium_residual(
    precision: str,
    force_scale: float,
    stiffness_max: float,
    q_scale: float,
    storage_digits: int | None = None,
) -> float:
    """Largest residual force (N, N m) an engine's equilibrium may keep: its rounding floor.

    A force balance of tensions summing to ``force_scale`` rounds to u·force_scale; a state
    stored to d significant digits (MuJoCo's keyframe: 12) or in float32 moves q by
    ½·10^(1−d)·S or u·S, which costs λ_max(K)·δq of force. × MARGIN × 10: the 12 tension
    terms and the 6 equations each round (a solver stopped 100× above its floor fails).
    """
    u = unit_roundoff(precision)
    stored = 0.5 * 10.0 ** (1 - storage_digits) if storage_digits else u
    return MARGIN * 10.0 * (u * force_scale + stiffness_max * stored * q_scale)


# ------------------------------------------------------------------------------ 2 free response
def free_response(
    predicted: float, precision: str, scale: float, steps: int, offset: float = 0.0
) -> float:
    """Max error allowed (m or rad) for a fixed-step method whose linear-model error is
    ``predicted``.

    ``offset`` is the engine's own equilibrium's distance from the analytic one (case 1): an
    engine whose model differs by rounding (MuJoCo reads 12-digit MJCF numbers) oscillates about
    its own equilibrium, which the response carries as an error of that size.
    """
    return MARGIN * (predicted + rounding_floor(precision, scale, steps) + offset)


def adaptive(
    tolerance: float, precision: str, scale: float, steps: int, offset: float = 0.0
) -> float:
    """Max error allowed for an error-controlled integrator of relative local tolerance
    ``tolerance``.

    Error control holds each step's local error near tolerance·S; a global error above
    tolerance·S means the errors accumulated coherently (or the control failed). This is a
    bound, not a prediction: such integrators are usually far below it.
    """
    return MARGIN * (tolerance * scale + rounding_floor(precision, scale, steps) + offset)


def order_tolerance(order: int) -> float:
    """How far the observed order may sit from the expected one.

    Both are least-squares slopes over the steps whose predicted error stands 3× above the
    rounding floor: observed through the measured errors, expected through the linear model's
    predictions (on a fine ladder the nominal order p: RK4 3.99–4.00 over 4–0.25 ms, Euler 1.00;
    on MuJoCo Warp's coarse float32 ladder up to 1.4 for Euler, where ω·dt reaches 0.5). The
    nonlinear terms and the floor tilt the measured slope: ±0.3 for p = 1, ±0.5 above, so a
    method one order short fails.
    """
    return 0.3 if order == 1 else 0.5


def energy(predicted_relative: float, precision: str, steps: int) -> float:
    """Relative energy drift allowed: MARGIN × (linear-model drift + u·√N of the energy's own
    rounding)."""
    return MARGIN * (predicted_relative + unit_roundoff(precision) * math.sqrt(max(steps, 1)))


def energy_adaptive(tolerance: float, precision: str, steps: int) -> float:
    """Relative energy drift allowed for an error-controlled integrator: its tolerance (see
    :func:`adaptive`)."""
    return MARGIN * (tolerance + unit_roundoff(precision) * math.sqrt(max(steps, 1)))


# ------------------------------------------------------------------------------ 4 modes
def mode_frequency(
    estimator_bins: float, record: float, frequency: float, method_error: float
) -> float:
    """Relative error allowed on one eigenfrequency measured from a record of ``record`` seconds.

    The spectral-peak estimator (Hann window, log-parabola through the top three bins)
    errs by at most ``estimator_bins`` bins (1/record Hz) on a pure sinusoid — measured on
    synthetic sinusoids over the same record (:func:`.error_model.estimator_bias`) — plus the
    integrator's own frequency error (linear model), × MARGIN. The 1e-4 amplitude keeps
    the nonlinear frequency shift ~1e-8.
    """
    return MARGIN * (estimator_bins / (record * frequency) + method_error)


# ------------------------------------------------------------------------------ 5 slack
def slack_time(dt: float, position_error: float, length_rate: float) -> float:
    """How late (s) an engine may see the first slack tendon: within the step that crosses
    the event (dt), plus the time its position error moves the crossing, err/|l̇|, × MARGIN."""
    return dt + MARGIN * position_error / max(abs(length_rate), 1e-12)


# ------------------------------------------------------------------------------ 6 closed loop
def closed_loop(
    offset: float,
    step_q: float,
    step_qd: float,
    precision: str,
    scale: float,
    gamma: float,
    dt: float,
) -> float:
    """Largest difference allowed between the engine's and the analytic closed loop (m or rad).

    Each loop starts at rest in its own plant's equilibrium and tracks the desired motion
    laid out from there, so the two stay apart by the equilibria's ``offset`` (case 1's
    difference; it is not a tracking error and does not decay). On top of it: both plants fly
    the same controller, whose tracking error decays like e^(−γt) (eqs 39–42).
    The difference between the two loops is fed at every period by the engine's one-step
    error (δq, δq̇) — measured by stepping the engine once from the reference state with the
    reference's tendons, so it includes the engine's rounding — and decays at rate γ, so it
    stays within Σ_k (δq + δq̇ dt) e^(−γ k dt) = (δq + δq̇ dt)/(1 − e^(−γ dt)); × MARGIN. (A velocity
    error δq̇ moves the position by δq̇ dt over a period. The guarantee's transient constants
    c1, c2 are worst-case Lyapunov constants, ~1e5 here, and are not used: unit gain is the
    model, and the measured/threshold ratio in the report shows how it holds.)
    """
    per_step = step_q + step_qd * dt + unit_roundoff(precision) * scale
    return MARGIN * (offset + per_step / (1.0 - math.exp(-gamma * dt)))
