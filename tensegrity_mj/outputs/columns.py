"""Names and units of every number a run writes: one table for the npz, the CSV and ``inspect``.

A run's histories (:class:`~tensegrity_mj.loop.reference.RunResult`) are arrays whose first
axis is time. Each array's columns get a name with its unit in brackets, e.g. ``"psi [rad]"``,
``"rest_length_3 [m]"``, ``"slack_12"`` (a flag, no unit). The npz file stores the names of
array ``X`` beside it as the string array ``columns_X``; the CSV has one column per name, in
the order of :data:`RUN_COLUMNS`.

Coordinates are the paper's q = [ψ φ θ X Y Z]: 3-1-2 Euler angles in rad, cabin mass centre
in m; the generalized force u has N m for the angles and N for the positions. Tendons are
numbered 1..12 as in the paper (1–6 saddles, 7–12 diagonals).
"""

from __future__ import annotations

#: the coordinates of q, in order, with their units
COORDINATES = (("psi", "rad"), ("phi", "rad"), ("theta", "rad"), ("X", "m"), ("Y", "m"), ("Z", "m"))
_FORCE_UNIT = {"rad": "N m", "m": "N"}  #: generalized force per coordinate unit


def _coords(suffix: str = "", per: str = "") -> list[str]:
    return [f"{name}{suffix} [{unit}{per}]" for name, unit in COORDINATES]


def _tendons(stem: str, unit: str | None, numbers=range(1, 13)) -> list[str]:
    return [f"{stem}_{n}" + (f" [{unit}]" if unit else "") for n in numbers]


def run_columns(active=(1, 2, 3, 4, 5, 6)) -> dict[str, list[str]]:
    """Column names of each per-step array of a run, in the CSV's order.

    ``active`` (the run's active tendons, six or twelve) names the columns of ``requested_tensions``
    (one per active tendon, by its paper number).
    """
    return {
        "t": ["t [s]"],
        "q": _coords(),
        "qd": _coords("_dot", "/s"),
        "qdd": _coords("_ddot", "/s^2"),
        "q_des": _coords("_des"),
        "qd_des": _coords("_dot_des", "/s"),
        "qdd_des": _coords("_ddot_des", "/s^2"),
        "rest_lengths": _tendons("rest_length", "m"),
        "tensions": _tendons("tension", "N"),
        "slack": _tendons("slack", None),
        "requested_tensions": _tendons("requested_tension", "N", active),
        "min_bar_distance": ["min_bar_distance [m]"],
        "control": [f"u_{name} [{_FORCE_UNIT[unit]}]" for name, unit in COORDINATES],
    }


#: what each per-step array is (for ``inspect`` and the docs)
RUN_ARRAY_MEANING = {
    "t": "time since the start of the run",
    "q": "cabin pose [psi phi theta X Y Z] (3-1-2 Euler angles, mass centre)",
    "qd": "its rate of change",
    "qdd": "its second derivative (left limit at t_k)",
    "q_des": "desired cabin pose q^d",
    "qd_des": "desired rate",
    "qdd_des": "desired acceleration",
    "rest_lengths": "rest length of each tendon held over [t_k, t_k+1)",
    "tensions": "tension of each tendon at t_k (pull-only spring (k/l_r)(l - l_r))",
    "slack": "1 where a tendon is slack (tension <= 0 or the controller asked for none)",
    "requested_tensions": "tensions the controller asked of the active tendons, before clamping",
    "min_bar_distance": "least axis distance between a base bar and a cabin bar",
    "control": "generalized force u of the controller",
}

#: the run file's other arrays: name -> (one name per entry, meaning)
RUN_EXTRAS = {
    "active": (
        [f"active_{i}" for i in range(1, 7)],
        "the active tendons (paper numbers 1..12): six, or all twelve",
    ),
    "q_g": (_coords(), "the plant's equilibrium under gravity, where the run starts"),
}

#: units of the numbers in a run's summary (simulate --summary-json and the npz's summary_json);
#: keys ending in _deg are degrees, dimensionless numbers are marked "1"
SUMMARY_UNITS = {
    "duration": "s",
    "dt": "s",
    "steps": "1",
    "max_tracking_error": "norm of q - q^d over rad and m mixed, as the paper's r",
    "guarantee_r": "same as max_tracking_error",
    "rms_accel_error": "per coordinate: rad/s^2 (psi, phi, theta), m/s^2 (X, Y, Z)",
    "peak_desired_accel": "per coordinate: rad/s^2 (psi, phi, theta), m/s^2 (X, Y, Z)",
    "rms_accel_error_relative": "1 (rms error / peak desired acceleration)",
    "min_tension": "N",
    "max_tension": "N",
    "min_bar_distance": "m",
    "max_tension_per_tendon": "N (tendons 1..12)",
    "max_rest_length_rate": "m/s (tendons 1..12; |change| / dt)",
    "left_domain_at": "s",
    "slack_events.time": "s",
    "faults.time": "s",
    "q_g.psi_deg": "deg",
    "q_g.z": "m",
    "design": "SI (alpha_deg, delta_deg in deg; inertia kg m^2; stiffness N; pretension 1)",
    "controller.gamma": "1/s",
    "controller.r": "as max_tracking_error",
    "controller.beta": (
        "beta0, beta1: kg or kg m^2 (bounds on M); beta2: kg or kg m "
        "(|C| <= beta2 |qd|); beta3: N or N m (bound on F); mixed like q"
    ),
    "controller.epsilon": "N m/s (rho |eta|: force times velocity), mixed like q",
    "controller.c1": "1",
    "controller.c2": "s",
}

#: units of the numbers in a flight's summary (fly --summary-json, the npz's summary_json, the
#: results table's JSON): SI throughout, angular rates in rad/s (the Markdown results table shows
#: them in deg/s and says so)
FLIGHT_SUMMARY_UNITS = {
    "duration": "s",
    "duration_flown": "s",
    "dt": "s",
    "steps": "1",
    "min_tension": "N",
    "min_bar_distance": "m",
    "slack_events.time": "s",
    "faults.time": "s",
    "head": "m (cabin frame s)",
    "workspace_use": "1 (|q_i - q_g,i| / D's half-width on that side)",
    "perceived.specific_force_*.rmse": "m/s^2",
    "perceived.angular_velocity_*.rmse": "rad/s",
    "perceived.*.correlation": "1",
    "perceived.*.delay_s": "s",
    "perceived.*.false_cue_fraction": "1",
    "vibration.channels.specific_force_*": "m/s^2 (RMS in the band)",
    "vibration.channels.angular_velocity_*": "rad/s (RMS in the band)",
    "vibration.worst.ratio_to_limit": "1",
    "solve_time_max_s": "s",
    "cueing_info.*_s": "s",
    "cueing_info.iterations_*": "1",
    "trim": (
        "altitude m, speed m/s, *_deg deg, thrust N; throttle, "
        "elevator, pitch_trim, flaps: commands in [-1, 1]"
    ),
    "q_g.psi_deg": "deg",
    "q_g.z": "m",
    "design": "SI (alpha_deg, delta_deg in deg; inertia kg m^2; stiffness N; pretension 1)",
}


def unit_of(column: str) -> str:
    """The unit written in a column name (``"psi [rad]"`` -> ``"rad"``), or ``""`` for a flag or
    count."""
    return (
        column[column.index("[") + 1 : column.rindex("]")]
        if column.endswith("]") and "[" in column
        else ""
    )


def csv_header(active=(1, 2, 3, 4, 5, 6)) -> list[str]:
    """All CSV columns of a run, in order."""
    return [name for names in run_columns(active).values() for name in names]
