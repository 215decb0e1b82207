"""What the pilot feels in the simulator, and how close it is to what the pilot of the aircraft
feels.

Simulator side (:func:`head_motion`): from the cabin's q = [ψ, φ, θ, X, Y, Z] and its
derivatives (3-1-2 Euler angles, R = R3(ψ)R1(φ)R2(θ) from the cabin frame s to e, e3 up),

    ω = Ω(φ, θ) [ψ̇, φ̇, θ̇],   ω̇ = Ω [ψ̈, φ̈, θ̈] + Ω̇ [ψ̇, φ̇, θ̇]   (body axes s)
    f = Rᵀ (Ẍ + g e3) + ω̇ × r + ω × (ω × r)      (specific force at the head r, axes s)

and the cabin frame s (forward s1, left s2, up s3) is the pilot's frame p.

Metrics per channel (:func:`channel_metrics`) between the aircraft-perceived signal a_k and
the simulator-perceived signal s_k (vestibular model of :mod:`.vestibular` applied to both):

* ``rmse`` = sqrt(mean (s − a)²);
* ``correlation``: Pearson's r of s and a (None when either is constant);
* ``delay_s``: the lag τ maximizing the cross-correlation Σ_k (s_k − s̄)(a_{k−τ} − ā) (k over the
  overlap) for |τ| ≤ ``max_lag`` (positive: the simulator lags), refined by a parabola through the
  peak and its neighbours; None, with ``delay_reason``, where a lag means nothing: a signal constant
  or never departing from trim by more than the perception threshold, the peak on the window's edge
  (a sustained signal), or no positive correlation in the window (:func:`estimate_delay`);
* ``false_cue_fraction``: fraction of samples where the simulator's perceived deviation from
  trim exceeds the perception threshold and has the opposite sign of the aircraft's.

Vibration (:func:`vibration_metrics`): per channel and per octave band above 2 Hz (2–4, 4–8, 8–16,
16–32 Hz), the RMS of the simulator's stimulus at the head and of the aircraft's, each band-passed
by the same zero-phase Butterworth filter (order 3, run forward and back: |H(f)|²); a band is within
the target when the simulator's RMS ≤ max(2 × the aircraft's, a floor of 0.01 m/s² or 0.2 °/s —
well below what the pilot perceives, so a smooth aircraft is not held to zero). The perception
metrics miss vibration: the vestibular model's own lags filter it out, while the pilot feels it.

Workspace use (:func:`workspace_use`): |q_i − q_g,i| / (half-width of D on that side) per
coordinate, its maximum over the run, and the maximum over coordinates.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import signal

from ..model.rotations import euler312_to_matrix, omega_matrix, omega_rate_matrix
from .vestibular import CHANNELS, VestibularModel


def head_motion(q, qd, qdd, head, gravity: float):
    """(specific force (N, 3), angular velocity (N, 3)) at the head, cabin axes, from cabin states
    (N, 6)."""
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


def estimate_delay(
    sim, ref, dt: float, max_lag: float = 2.0, threshold: float = 0.0
) -> tuple[float | None, str | None]:
    """(lag (s) of ``sim`` behind ``ref`` at the cross-correlation peak, parabola-refined; None) —
    or (None, reason).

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
            return (
                None,
                f"the {name} perceived cue stays below the "
                f"perception threshold ({peak:.3g} < {threshold:.3g})",
            )
    s, a = s - s.mean(), a - a.mean()
    n = len(s)
    m = min(n - 1, int(round(max_lag / dt)))
    lags = np.arange(-m, m + 1)
    xc = np.array(
        [
            np.dot(s[lag:], a[: n - lag]) if lag >= 0 else np.dot(s[: n + lag], a[-lag:])
            for lag in lags
        ]
    )
    k = int(np.argmax(xc))
    if xc[k] <= 0.0:
        return None, f"no positive correlation within ±{max_lag:g} s"
    if k in (0, len(lags) - 1):
        return (
            None,
            "the cross-correlation peaks at the window's "
            f"edge ({lags[k] * dt:+.3g} s): no lag resolved",
        )
    y0, y1, y2 = xc[k - 1], xc[k], xc[k + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float((lags[k] + shift) * dt), None


def channel_metrics(sim, ref, dt: float, threshold: float, max_lag: float = 2.0) -> dict:
    """rmse, correlation, delay_s (and delay_reason when it is None), false_cue_fraction of one
    channel (module docstring)."""
    s, a = np.asarray(sim, float), np.asarray(ref, float)
    corr = None if _constant(s) or _constant(a) else float(np.corrcoef(s, a)[0, 1])
    ds, da = s - s[0], a - a[0]
    false = (np.abs(ds) > threshold) & (ds * da < 0)
    delay, why = estimate_delay(s, a, dt, max_lag, threshold)
    return {
        "rmse": float(np.sqrt(np.mean((s - a) ** 2))),
        "correlation": corr,
        "delay_s": delay,
        "delay_reason": why,
        "false_cue_fraction": float(np.mean(false)),
    }


def perceived_metrics(
    sim_stimulus,
    air_stimulus,
    dt: float,
    model: VestibularModel | None = None,
    max_lag: float = 2.0,
) -> tuple[dict, np.ndarray, np.ndarray]:
    """Metrics per channel, and the perceived signals (simulator, aircraft), from stimuli (N, 6)
    sampled every dt.

    Both stimuli start at the same trim value (0, 0, g, 0, 0, 0) (the simulator at rest at q_g), so
    the vestibular model starts both at that steady state.
    """
    model = model or VestibularModel()
    vest = model.discrete(dt)
    air, _ = vest.simulate(air_stimulus)
    sim, _ = vest.simulate(sim_stimulus, x0=vest.steady_state(air_stimulus[0]))
    out = {
        name: channel_metrics(sim[:, i], air[:, i], dt, model.thresholds[i], max_lag)
        for i, name in enumerate(CHANNELS)
    }
    return out, sim, air


OCTAVE_BANDS = ((2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 32.0))  #: Hz
#: the vibration target's floor per channel: specific force m/s², angular velocity rad/s (0.2 °/s)
VIBRATION_FLOOR = (0.01, 0.01, 0.01) + (math.radians(0.2),) * 3
VIBRATION_RATIO = 2.0  #: the simulator may carry up to this many times the aircraft's band RMS
BAND_ORDER = 3  #: Butterworth order of each band-pass (applied twice: zero phase)


def band_label(band) -> str:
    lo, hi = band
    return f"{lo:g}-{hi:g} Hz"


def band_rms(x, dt: float, band) -> np.ndarray | None:
    """RMS per column of ``x`` (N, m) sampled every ``dt``, band-passed to ``band`` = (lo, hi) Hz by
    a zero-phase Butterworth filter (:data:`BAND_ORDER`, forward and back, the record extended by
    its odd reflection over three periods of the low edge); None where the band reaches the Nyquist
    frequency or the record is shorter than that padding."""
    lo, hi = band
    x = np.asarray(x, dtype=float)
    if hi >= 0.5 / dt:
        return None
    sos = signal.butter(BAND_ORDER, [lo, hi], btype="bandpass", fs=1.0 / dt, output="sos")
    pad = int(
        math.ceil(3.0 / (lo * dt))
    )  # three periods of the low edge: the filter's transient settles there
    if len(x) <= pad:
        return None
    y = signal.sosfiltfilt(sos, x - x.mean(axis=0), axis=0, padlen=pad)
    return np.sqrt(np.mean(y**2, axis=0))


def vibration_metrics(sim_stimulus, air_stimulus, dt: float, bands=OCTAVE_BANDS) -> dict:
    """Per channel and band: the simulator's and the aircraft's band RMS, the limit, and whether it
    holds.

    Returns
    ``{"channels": {channel: {band: {"simulator", "aircraft", "limit", "within"}}}, "within_target",
    "worst": {"channel", "band", "ratio_to_limit"}}`` (stimuli (N, 6) sampled every dt, SI units; a
    band the sampling cannot resolve is left out)."""
    channels: dict[str, dict] = {name: {} for name in CHANNELS}
    worst: dict[str, Any] = {"channel": None, "band": None, "ratio_to_limit": 0.0}
    for band in bands:
        sim, air = band_rms(sim_stimulus, dt, band), band_rms(air_stimulus, dt, band)
        if sim is None or air is None:
            continue
        for i, name in enumerate(CHANNELS):
            limit = max(VIBRATION_RATIO * air[i], VIBRATION_FLOOR[i])
            channels[name][band_label(band)] = {
                "simulator": float(sim[i]),
                "aircraft": float(air[i]),
                "limit": float(limit),
                "within": bool(sim[i] <= limit),
            }
            if sim[i] / limit > worst["ratio_to_limit"]:
                worst = {
                    "channel": name,
                    "band": band_label(band),
                    "ratio_to_limit": float(sim[i] / limit),
                }
    within = all(b["within"] for bands_ in channels.values() for b in bands_.values())
    return {"channels": channels, "within_target": within, "worst": worst}


def workspace_use(q, q_g, lower, upper, names=("psi", "phi", "theta", "X", "Y", "Z")):
    """(per-coordinate maximum use dict with 'max', use over time (N,)) of cabin states q (N, 6)
    in D."""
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
