"""Aircraft behind one interface: what the simulator needs from a flight, sampled at the control
rate.

:func:`fly_aircraft` trims an aircraft (``paper`` — the paper's longitudinal model of
:mod:`.aircraft` — or any JSBSim aircraft, :mod:`.jsbsim_aircraft`), flies a manoeuvre
(:mod:`.manoeuvres`) and returns an :class:`AircraftMotion`: the specific force and angular
velocity at the pilot's station in the pilot's frame p (x forward, y left, z up), plus the
attitude and the motion of the aircraft relative to its trimmed uniform translation (what the
``none`` cueing reproduces exactly).

For the paper's aircraft the pilot sits at ``pilot_offset`` from the mass centre (the paper
assumes the pilot's head sits where it sits in the simulator's cabin) and, from
q_a = [0, 0, θ_a, X_a, 0, Z_a] and its derivatives (eq 45, f1 forward, f3 up, θ_a nose up):

    a = (Ẍ_a, 0, Z̈_a),  f_cg = a + (0, 0, g) in f;  body axes: forward (cos θ_a, 0, sin θ_a),
    left (0, 1, 0), up (−sin θ_a, 0, cos θ_a);  ω_p = (0, −θ̇_a, 0), ω̇_p = (0, −θ̈_a, 0);
    f_p = [f_cg]_body + ω̇_p × r + ω_p × (ω_p × r).
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from ..errors import TensegrityError
from . import manoeuvres as mv


@dataclasses.dataclass
class AircraftMotion:
    """A flown manoeuvre, sampled every ``dt`` from the trim (t = 0). Vectors in the pilot's
    frame p."""

    aircraft: str
    manoeuvre: str
    dt: float
    t: np.ndarray  #: (N,) s
    specific_force: (
        np.ndarray
    )  #: (N, 3) m/s² at the pilot's station (gravity reaction included: 1 g up in level flight)
    angular_velocity: np.ndarray  #: (N, 3) rad/s, body axes
    attitude: np.ndarray  #: (N, 3) roll φ, pitch θ (nose up), yaw ψ (nose right, unwrapped), rad
    attitude_rate: np.ndarray  #: (N, 3) φ̇, θ̇, ψ̇ (rad/s)
    attitude_acceleration: np.ndarray  #: (N, 3) rad/s²
    position: (
        np.ndarray
    )  #: (N, 3) displacement from the trimmed uniform translation, trim-heading axes fwd/left/up, m
    velocity: np.ndarray  #: (N, 3) its rate, m/s
    acceleration: np.ndarray  #: (N, 3) m/s²
    controls: dict  #: name -> (N,) control settings
    trim: dict  #: trim condition

    def stimulus(self, gravity: float) -> np.ndarray:
        """(N, 6) trim-relative stimulus (f − f(0) + (0, 0, g), ω): what a pilot at rest in a level
        cabin feels in trim is (0, 0, g); the simulator reproduces the manoeuvre relative to the
        trim."""
        f = self.specific_force - self.specific_force[0] + np.array([0.0, 0.0, gravity])
        return np.hstack([f, self.angular_velocity])


def available_aircraft() -> tuple[str, ...]:
    """``paper`` and, when the flight extra is installed, every aircraft the jsbsim package
    ships."""
    from .jsbsim_aircraft import available

    try:
        return ("paper", *available())
    except TensegrityError:
        return ("paper",)


def check_aircraft(name: str) -> str:
    if name == "paper":
        return name
    from .jsbsim_aircraft import available

    if name not in available():
        raise TensegrityError(
            f"unknown aircraft {name!r}: choose one of paper, {', '.join(available())}"
        )
    return name


def fly_aircraft(
    aircraft: str,
    manoeuvre: str,
    duration: float,
    dt: float,
    *,
    altitude: float | None = None,
    speed: float | None = None,
    pilot_offset=(0.0, 0.0, 1.0),
    seed: int = 1,
) -> AircraftMotion:
    """Trim ``aircraft`` and fly ``manoeuvre`` for ``duration`` s, sampled every ``dt`` s."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise TensegrityError(f"duration must be positive and finite (s), got {duration!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= duration):
        raise TensegrityError(
            f"sample period must be positive and at most the duration, got {dt!r}"
        )
    check_aircraft(aircraft)
    mv.check(manoeuvre, aircraft)
    if aircraft == "paper":
        return _fly_paper(
            manoeuvre, duration, dt, altitude, speed, np.asarray(pilot_offset, dtype=float)
        )
    return _fly_jsbsim(aircraft, manoeuvre, duration, dt, altitude, speed, seed)


def _fly_paper(name, duration, dt, altitude, speed, r) -> AircraftMotion:
    from . import aircraft as ac

    sc = ac.scenario(name)
    alt0, v0 = mv.PAPER_TRIMS[name]
    plane = ac.Aircraft()
    trim = plane.trim(
        altitude if altitude is not None else alt0, speed if speed is not None else v0
    )
    n = int(math.floor(duration / dt * (1 + 1e-12))) + 1
    t = dt * np.arange(n)
    traj = ac.simulate(plane, trim, sc.command, t[-1] + dt)
    q, qd, qdd = traj.evaluate(t)
    th, thd, thdd = q[:, 2], qd[:, 2], qdd[:, 2]
    fw = np.stack(
        [qdd[:, 3], np.zeros(n), qdd[:, 5] + plane.gravity], axis=1
    )  # f in the Earth frame (fwd, left, up)
    c, s = np.cos(th), np.sin(th)
    f_body = np.stack([c * fw[:, 0] + s * fw[:, 2], fw[:, 1], -s * fw[:, 0] + c * fw[:, 2]], axis=1)
    w = np.stack([np.zeros(n), -thd, np.zeros(n)], axis=1)
    wd = np.stack([np.zeros(n), -thdd, np.zeros(n)], axis=1)
    f_p = f_body + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    v_rel = np.stack([qd[:, 3] - qd[0, 3], np.zeros(n), qd[:, 5] - qd[0, 5]], axis=1)
    p_rel = np.stack(
        [q[:, 3] - q[0, 3] - qd[0, 3] * t, np.zeros(n), q[:, 5] - q[0, 5] - qd[0, 5] * t], axis=1
    )
    a_rel = np.stack([qdd[:, 3], np.zeros(n), qdd[:, 5]], axis=1)
    zero = np.zeros(n)
    att = np.stack([zero, th, zero], axis=1)
    de, df, thr = traj.controls(t)
    return AircraftMotion(
        "paper",
        name,
        dt,
        t,
        f_p,
        w,
        att,
        np.stack([zero, thd, zero], axis=1),
        np.stack([zero, thdd, zero], axis=1),
        p_rel,
        v_rel,
        a_rel,
        {"elevator_rad": de, "flap_rad": df, "thrust_N": thr},
        {
            "altitude": trim.altitude,
            "speed": trim.speed,
            "alpha_deg": math.degrees(trim.alpha),
            "theta_deg": math.degrees(trim.alpha),
            "delta_e_deg": math.degrees(trim.delta_e),
            "thrust": trim.thrust,
        },
    )


def trim_for(
    plane, manoeuvre: str, altitude: float | None = None, speed: float | None = None
) -> dict:
    """Trim a :class:`~.jsbsim_aircraft.JSBSimAircraft` where ``manoeuvre`` starts: on the ground
    for ``takeoff``, else in level flight at the altitude and speed given (defaults per aircraft in
    :data:`.manoeuvres.TRIMS`)."""
    if manoeuvre == "takeoff":
        return plane.trim_ground()
    default = mv.TRIMS.get(plane.name)
    if default is None and (altitude is None or speed is None):
        raise TensegrityError(
            f"no default trim for aircraft {plane.name!r}: give the altitude and speed"
        )
    alt0, v0 = default if default is not None else (altitude, speed)
    return plane.trim_level(
        altitude if altitude is not None else alt0, speed if speed is not None else v0
    )


def _fly_jsbsim(name, manoeuvre, duration, dt, altitude, speed, seed) -> AircraftMotion:
    from .jsbsim_aircraft import JSBSimAircraft, quiet

    plane = JSBSimAircraft(name, dt=dt)
    trim = trim_for(plane, manoeuvre, altitude, speed)
    pilot = mv.Pilot(manoeuvre, duration, trim, mv.gains_for(plane), dt)
    n = int(math.floor(duration / dt * (1 + 1e-12))) + 1
    rec = {k: np.empty((n, 3)) for k in ("f", "w", "att", "rate", "vel")}
    ctrl: dict[str, np.ndarray] = {}
    alt = np.empty(n)
    with quiet():
        r = plane.read()
        if manoeuvre == "turbulence":
            plane.set_turbulence(seed=seed)
        for i in range(n):
            t = i * dt
            rec["f"][i], rec["w"][i], rec["att"][i], rec["rate"][i], rec["vel"][i], alt[i] = (
                r.specific_force,
                r.angular_velocity,
                r.attitude,
                r.attitude_rate,
                r.velocity_ned,
                r.altitude,
            )
            if r.on_ground and manoeuvre != "takeoff":
                raise TensegrityError(
                    f"the {name} hit the ground at t = {t:.3g} s during the {manoeuvre}"
                )
            if i == n - 1:
                break
            controls = pilot.controls(t, r)
            for k, v in controls.items():
                ctrl.setdefault(k, np.full(n, np.nan))[i] = v
            plane.set_controls(**controls)
            plane.step()
            r = plane.read()
    att = rec["att"].copy()
    att[:, 2] = np.unwrap(att[:, 2])
    psi0 = att[0, 2]
    # NED velocity -> trim-heading axes (forward, left, up), relative to the trimmed velocity
    c, s = math.cos(psi0), math.sin(psi0)
    vn, ve, vd = rec["vel"].T
    v_h = np.stack([c * vn + s * ve, s * vn - c * ve, -vd], axis=1)
    v_rel = v_h - v_h[0]
    p_rel = np.concatenate(
        [np.zeros((1, 3)), np.cumsum(0.5 * (v_rel[1:] + v_rel[:-1]) * dt, axis=0)]
    )
    t = dt * np.arange(n)
    # accelerations by second-order differences (JSBSim gives no NED acceleration of the centre of
    # gravity)
    return AircraftMotion(
        name,
        manoeuvre,
        dt,
        t,
        rec["f"],
        rec["w"],
        att,
        rec["rate"],
        _rate_of(rec["rate"], dt),
        p_rel,
        v_rel,
        _rate_of(v_rel, dt),
        ctrl,
        trim,
    )


def _rate_of(x: np.ndarray, dt: float) -> np.ndarray:
    """d/dt of samples (N, k) at spacing ``dt``: second-order central differences (one-sided at the
    ends)."""
    return cast(np.ndarray, np.gradient(x, dt, axis=0))
