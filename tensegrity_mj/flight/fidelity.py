"""What the pilot feels in the simulator, and how close it is to what the pilot of the aircraft feels.

Simulator side (:func:`head_motion`): from the cabin's q = [ψ, φ, θ, X, Y, Z] and its
derivatives (3-1-2 Euler angles, R = R3(ψ)R1(φ)R2(θ) from the cabin frame s to e, e3 up),

    ω = Ω(φ, θ) [ψ̇, φ̇, θ̇],   ω̇ = Ω [ψ̈, φ̈, θ̈] + Ω̇ [ψ̇, φ̇, θ̇]   (body axes s)
    f = Rᵀ (Ẍ + g e3) + ω̇ × r + ω × (ω × r)                    (specific force at the head r, axes s)

and the cabin frame s (forward s1, left s2, up s3) is the pilot's frame p.

Metrics per channel (:func:`channel_metrics`) between the aircraft-perceived signal a_k and
the simulator-perceived signal s_k (vestibular model of :mod:`.vestibular` applied to both):

* ``rmse`` = sqrt(mean (s − a)²);
* ``correlation``: Pearson's r of s and a (None when either is constant);
* ``delay_s``: the lag τ maximizing the cross-correlation Σ_k (s_k − s̄)(a_{k−τ} − ā) (k over the overlap) for
  |τ| ≤ ``max_lag`` (positive: the simulator lags), refined by a parabola through the peak
  and its neighbours; None, with ``delay_reason``, where a lag means nothing: a signal constant or
  never departing from trim by more than the perception threshold, the peak on the window's edge
  (a sustained signal), or no positive correlation in the window (:func:`estimate_delay`);
* ``false_cue_fraction``: fraction of samples where the simulator's perceived deviation from
  trim exceeds the perception threshold and has the opposite sign of the aircraft's.

Workspace use (:func:`workspace_use`): |q_i − q_g,i| / (half-width of D on that side) per
coordinate, its maximum over the run, and the maximum over coordinates.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.rotations import euler312_to_matrix, omega_matrix, omega_rate_matrix
from .vestibular import CHANNELS, VestibularModel


def head_motion(q, qd, qdd, head, gravity: float):
    """(specific force (N, 3), angular velocity (N, 3)) at the head, cabin axes, from cabin states (N, 6)."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    r = np.asarray(head, dtype=float)
    psi, phi, theta = q[:, 0], q[:, 1], q[:, 2]
    om = omega_matrix(phi, theta)
    om_rate = omega_rate_matrix(phi, theta, qd[:, 1], qd[:, 2])
    w = np.einsum("nij,nj->ni", om, qd[:, :3])
    wd = np.einsum("nij,nj->ni", om, qdd[:, :3]) + np.einsum("nij,nj->ni", om_rate, qd[:, :3])
    acc = qdd[:, 3:] + np.array([0.0, 0.0, gravity])
    rot = euler312_to_matrix(psi, phi, theta)
    f = np.einsum("nji,nj->ni", rot, acc) + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    return f, w


def _constant(x) -> bool:
    return float(np.ptp(x)) <= 1e-12 * max(1.0, float(np.max(np.abs(x))))


def estimate_delay(sim, ref, dt: float, max_lag: float = 2.0, threshold: float = 0.0) -> tuple[float | None, str | None]:
    """(lag (s) of ``sim`` behind ``ref`` at the cross-correlation peak, parabola-refined; None) — or (None, reason).

    The lag is reported only where it means something; otherwise it is None with the reason:

    * either signal is constant, or never departs from its initial (trim) value by more than
      ``threshold`` (the channel's perception threshold): there is no perceivable cue to be late
      (a standard deviation would miss a brief cue in a long record);
    * the peak lies on the window's edge (|τ| = ``max_lag``): no lag is resolved within the
      window — the cross-correlation of a sustained signal (a held load factor, a washed-out cue)
      keeps growing toward a long lag;
    * the peak is not positive: the signals do not correlate at any lag in the window.
    """
    s, a = np.asarray(sim, float), np.asarray(ref, float)
    if len(s) < 3 or _constant(s) or _constant(a):
        return None, "a signal is constant"
    for name, x in (("aircraft's", a), ("simulator's", s)):
        peak = float(np.max(np.abs(x - x[0])))
        if peak < threshold:
            return None, f"the {name} perceived cue stays below the perception threshold ({peak:.3g} < {threshold:.3g})"
    s, a = s - s.mean(), a - a.mean()
    n = len(s)
    m = min(n - 1, int(round(max_lag / dt)))
    lags = np.arange(-m, m + 1)
    xc = np.array([np.dot(s[lag:], a[:n - lag]) if lag >= 0 else np.dot(s[:n + lag], a[-lag:]) for lag in lags])
    k = int(np.argmax(xc))
    if xc[k] <= 0.0:
        return None, f"no positive correlation within ±{max_lag:g} s"
    if k in (0, len(lags) - 1):
        return None, f"the cross-correlation peaks at the window's edge ({lags[k] * dt:+.3g} s): no lag resolved"
    y0, y1, y2 = xc[k - 1], xc[k], xc[k + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float((lags[k] + shift) * dt), None


def channel_metrics(sim, ref, dt: float, threshold: float, max_lag: float = 2.0) -> dict:
    """rmse, correlation, delay_s (and delay_reason when it is None), false_cue_fraction of one channel (module docstring)."""
    s, a = np.asarray(sim, float), np.asarray(ref, float)
    corr = None if _constant(s) or _constant(a) else float(np.corrcoef(s, a)[0, 1])
    ds, da = s - s[0], a - a[0]
    false = (np.abs(ds) > threshold) & (ds * da < 0)
    delay, why = estimate_delay(s, a, dt, max_lag, threshold)
    return {"rmse": float(np.sqrt(np.mean((s - a) ** 2))), "correlation": corr, "delay_s": delay,
            "delay_reason": why, "false_cue_fraction": float(np.mean(false))}


def perceived_metrics(sim_stimulus, air_stimulus, dt: float, model: VestibularModel | None = None,
                      max_lag: float = 2.0) -> tuple[dict, np.ndarray, np.ndarray]:
    """Metrics per channel, and the perceived signals (simulator, aircraft), from stimuli (N, 6) sampled every dt.

    Both stimuli start at the same trim value (0, 0, g, 0, 0, 0) (the simulator at rest at q_g), so the
    vestibular model starts both at that steady state.
    """
    model = model or VestibularModel()
    vest = model.discrete(dt)
    air, _ = vest.simulate(air_stimulus)
    sim, _ = vest.simulate(sim_stimulus, x0=vest.steady_state(air_stimulus[0]))
    out = {name: channel_metrics(sim[:, i], air[:, i], dt, model.thresholds[i], max_lag) for i, name in enumerate(CHANNELS)}
    return out, sim, air


def workspace_use(q, q_g, lower, upper, names=("psi", "phi", "theta", "X", "Y", "Z")):
    """(per-coordinate maximum use dict with 'max', use over time (N,)) of cabin states q (N, 6) in D."""
    q = np.asarray(q, float)
    dev = q - np.asarray(q_g, float)
    room = np.where(dev >= 0, np.asarray(upper) - q_g, np.asarray(q_g) - np.asarray(lower))
    use = np.abs(dev) / room
    per = {n: float(np.nanmax(use[:, i])) if len(use) else 0.0 for i, n in enumerate(names)}
    per["max"] = max(per.values()) if per else 0.0
    return per, np.nanmax(use, axis=1) if len(use) else np.zeros(0)


def degrees_per_channel(values: np.ndarray) -> np.ndarray:
    """Angular-velocity channels (columns 3..5) in °/s for reports; specific force unchanged."""
    out = np.array(values, dtype=float, copy=True)
    out[..., 3:] *= 180.0 / math.pi
    return out
