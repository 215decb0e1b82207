"""Manoeuvres by name, for the paper's aircraft and for JSBSim's: scripted pilot inputs and simple
autopilot loops.

Every manoeuvre starts from a trim (t = 0) and lasts as long as asked (``duration``); its
events are placed at fractions of the duration (at least a second in), so a short run
shows the onset and a long one the whole manoeuvre.

=============  ==============================================================================
name           what the pilot does (JSBSim aircraft)
=============  ==============================================================================
elevator       hands off in pitch (wings held level, sideslip held zero); at 0.5 s the elevator
               steps by +0.1 (normalized, nose down, ≈ 2–3°) through a first-order lag
               τ = 0.2 s (the paper's eq 55)
flap           as elevator; at 0.5 s the flaps go to the first notch (0.33), τ = 0.5 s (eq 57)
throttle       as elevator; at 0.5 s the throttle opens by +0.25, τ = 0.5 s (eq 58)
turn           altitude, speed and sideslip held; bank commanded to 30° at 5°/s from
               t1 = max(1 s, 0.1 T), rolled out to 0 from t2 = 0.6 T (coordinated turn and roll-out)
climb          speed held on the throttle; at t1 the target altitude rises by v_c·0.45 T; the
               vertical speed is limited to v_c (2.5 m/s light aircraft, 7.5 m/s airliner), so the
               aircraft climbs and then captures the new altitude (level-off)
approach       at t1 flaps to 0.66 and the target speed drops to the approach speed (0.72 of
               the trim speed: throttle back); at t2 = 0.35 T a 3° descent (vertical speed
               −V sin 3°) starts and continues to the end
takeoff        at rest on the runway, brakes released at 0.5 s, full throttle; heading held with
               the rudder; at the rotation speed V_r the pitch target rises to 8° at 3°/s; the
               aircraft lifts off and climbs out at that attitude
turbulence     level flight (altitude, speed, wings level, sideslip held) in JSBSim's moderate
               MIL-F-8785C turbulence (30 kt at 20 ft, severity 4, fixed seed)
=============  ==============================================================================

The paper's aircraft is longitudinal only: it flies ``elevator``, ``flap`` and ``throttle``
with the paper's amplitudes (δ_e 2°, δ_f 5°, T_r +500 N; eqs 55, 57, 58).

Autopilot loops (proportional–integral with rate damping), all in SI units and radians:
elevator δ_e = K_θ (θ − θ_c) + K_q q + K_iθ ∫(θ − θ_c); θ_c = θ_0 + K_v (v̇_c − v̇) + K_iv ∫(...)
with the vertical speed command v̇_c = clip(K_h (h_c − h), ±v_c); aileron
δ_a = K_φ (φ_c − φ) − K_p (p − φ̇_c) + K_iφ ∫(φ_c − φ) (the integral held while φ_c ramps);
rudder δ_r = −K_β β; throttle δ_t = δ_t0 + K_V (V_c − V) + K_iV ∫(...).
Gains are set for two classes (light aircraft and airliners, told apart by the empty
weight) and were checked on c172p and 737/A320.
"""

from __future__ import annotations

import dataclasses
import math

from ..errors import TensegrityError

NAMES = ("elevator", "flap", "throttle", "turn", "climb", "approach", "takeoff", "turbulence")
PAPER_NAMES = ("elevator", "flap", "throttle")

#: Trim conditions (altitude m, true airspeed m/s) by aircraft; others need --altitude/--speed.
TRIMS = {
    "c172p": (1000.0, 50.0),
    "c172r": (1000.0, 50.0),
    "c172x": (1000.0, 50.0),
    "c182": (1000.0, 55.0),
    "pa28": (1000.0, 50.0),
    "c310": (1500.0, 80.0),
    "J3Cub": (500.0, 35.0),
    "DHC6": (1500.0, 70.0),
    "737": (3000.0, 130.0),
    "A320": (3000.0, 130.0),
    "787-8": (3000.0, 140.0),
    "MD11": (3000.0, 140.0),
    "B747": (3000.0, 150.0),
    "fokker100": (3000.0, 120.0),
    "global5000": (3000.0, 130.0),
}
#: the paper's trims (m, m/s): elevator at 3000 m, 86.4 m/s; flap and throttle at 100 m, 74.8 m/s
PAPER_TRIMS = {"elevator": (3000.0, 86.4), "flap": (100.0, 74.8), "throttle": (100.0, 74.8)}


def check(name: str, aircraft: str) -> str:
    if name not in NAMES:
        raise TensegrityError(f"unknown manoeuvre {name!r}: choose one of {', '.join(NAMES)}")
    if aircraft == "paper" and name not in PAPER_NAMES:
        raise TensegrityError(
            "the paper's aircraft is longitudinal only: it "
            f"flies {', '.join(PAPER_NAMES)}, not {name!r}"
        )
    return name


def event_times(duration: float) -> tuple[float, float]:
    """(t1, t2): the manoeuvre's first event at max(1 s, 0.1 T), the second at 0.6 T."""
    return max(1.0, 0.1 * duration), 0.6 * duration


def lag(t: float, t0: float, tau: float) -> float:
    """1 − exp(−(t − t0)/τ) after t0, 0 before (the paper's first-order command)."""
    return 0.0 if t < t0 else -math.expm1(-(t - t0) / tau)


def ramp(t: float, t0: float, rate: float, target: float) -> float:
    """From 0 at t0 toward ``target`` at ``rate`` per second, then held."""
    if t < t0:
        return 0.0
    return math.copysign(min(abs(target), rate * (t - t0)), target)


@dataclasses.dataclass(frozen=True)
class Gains:
    """Autopilot gains (normalized control per SI unit); see the module docstring for the loops."""

    pitch_p: float
    pitch_d: float
    pitch_i: float
    vs_p: float  #: rad of pitch per m/s of vertical-speed error
    vs_i: float
    alt_p: float  #: m/s of vertical speed per m of altitude error
    bank_p: float
    bank_d: float
    #: aileron per rad·s of bank error: trims out the propeller's torque and the roll asymmetries
    bank_i: float
    beta_p: float
    speed_p: float
    speed_i: float
    heading_p: float  #: rudder per rad of heading error on the ground
    climb_rate: float  #: m/s
    rotation_speed: float  #: V_r, m/s


LIGHT = Gains(
    pitch_p=2.0,
    pitch_d=0.8,
    pitch_i=0.5,
    vs_p=0.02,
    vs_i=0.004,
    alt_p=0.15,
    bank_p=1.5,
    bank_d=0.4,
    bank_i=0.3,
    beta_p=2.0,
    speed_p=0.05,
    speed_i=0.01,
    heading_p=3.0,
    climb_rate=2.5,
    rotation_speed=28.0,
)
AIRLINER = Gains(
    pitch_p=4.0,
    pitch_d=3.0,
    pitch_i=1.0,
    vs_p=0.01,
    vs_i=0.002,
    alt_p=0.1,
    bank_p=2.0,
    bank_d=1.5,
    bank_i=0.4,
    beta_p=3.0,
    speed_p=0.05,
    speed_i=0.01,
    heading_p=3.0,
    climb_rate=7.5,
    rotation_speed=75.0,
)


class Pilot:
    """The scripted pilot and its autopilot loops for one manoeuvre on a JSBSim aircraft.

    :meth:`controls` maps the time and the aircraft's reading to the control settings of the
    next period. ``trim`` is :meth:`JSBSimAircraft.trim_state`'s dict; ``dt`` the period.
    """

    def __init__(self, name: str, duration: float, trim: dict, gains: Gains, dt: float):
        self.name, self.duration, self.trim, self.g, self.dt = (
            name,
            float(duration),
            trim,
            gains,
            float(dt),
        )
        self.t1, self.t2 = event_times(self.duration)
        self.h0, self.v0 = trim["altitude"], trim["speed"]
        self.theta0 = math.radians(trim["theta_deg"])
        self.heading0 = math.radians(trim["heading_deg"])
        self.throttle0 = trim["throttle"]
        self._int = {"pitch": 0.0, "vs": 0.0, "speed": 0.0, "bank": 0.0}
        self._rotating_since: float | None = None

    # ---------------------------------------------------------------- schedules
    def targets(self, t: float) -> dict:
        """Commanded bank (rad), altitude (m) or vertical speed (m/s), speed (m/s), flaps, pitch
        (rad)."""
        g, t1, t2 = self.g, self.t1, self.t2
        out = {
            "bank": 0.0,
            "altitude": self.h0,
            "vs": None,
            "speed": self.v0,
            "flaps": self.trim["flaps"],
        }
        if self.name == "turn":
            rate = math.radians(5.0)
            out["bank"] = ramp(t, t1, rate, math.radians(30.0)) - (
                ramp(t, t2, rate, math.radians(30.0))
            )
        elif self.name == "climb":
            out["altitude"] = self.h0 + (g.climb_rate * 0.45 * self.duration if t >= t1 else 0.0)
        elif self.name == "approach":
            if t >= t1:
                out["flaps"], out["speed"] = 0.66, 0.72 * self.v0
            if t >= max(t2 * 0.35 / 0.6, t1):
                out["vs"] = -out["speed"] * math.sin(math.radians(3.0))
        return out

    # ---------------------------------------------------------------- loops
    def _pi(self, key: str, err: float, limit: float) -> float:
        self._int[key] = min(max(self._int[key] + err * self.dt, -limit), limit)
        return self._int[key]

    def _elevator(self, r, theta_cmd: float) -> float:
        g = self.g
        err = r.attitude[1] - theta_cmd
        return (
            g.pitch_p * err
            + g.pitch_d * r.body_rates_frd[1]
            + g.pitch_i * self._pi("pitch", err, 0.5 / g.pitch_i)
        )

    def _pitch_for(self, r, tg: dict) -> float:
        g = self.g
        vs = -r.velocity_ned[2]
        capture = max(-g.climb_rate, min(g.climb_rate, g.alt_p * (tg["altitude"] - r.altitude)))
        vs_cmd = tg["vs"] if tg["vs"] is not None else capture
        err = vs_cmd - vs
        return (
            self.theta0 + g.vs_p * err + g.vs_i * self._pi("vs", err, math.radians(10.0) / g.vs_i)
        )

    def _throttle(self, r, speed_cmd: float) -> float:
        g = self.g
        err = speed_cmd - r.airspeed
        return (
            self.throttle0 + g.speed_p * err + g.speed_i * self._pi("speed", err, 1.0 / g.speed_i)
        )

    def _lateral(self, r, bank_cmd: float, bank_rate_cmd: float = 0.0) -> dict:
        """Aileron: PI on the bank error, damping on the roll rate's excess over the commanded bank
        rate; rudder: sideslip to zero. The integral holds while the command moves (no wind-up on
        the roll-in's lag): it trims out the steady rolling moments (propeller torque and
        slipstream, the turn's overbanking tendency)."""
        g = self.g
        err = bank_cmd - r.attitude[0]
        integral = self._pi("bank", err if bank_rate_cmd == 0.0 else 0.0, 0.2 / g.bank_i)
        return {
            "aileron": g.bank_p * err
            - g.bank_d * (r.body_rates_frd[0] - bank_rate_cmd)
            + g.bank_i * integral,
            "rudder": -g.beta_p * r.sideslip,
        }

    def controls(self, t: float, r) -> dict:
        """Control settings (normalized, see :class:`~.jsbsim_aircraft.JSBSimAircraft`) for
        time t."""
        n = self.name
        if n in ("elevator", "flap", "throttle"):
            amp = {"elevator": (0.1, 0.2), "flap": (0.33, 0.5), "throttle": (0.25, 0.5)}[n]
            x = amp[0] * lag(t, 0.5, amp[1])
            out = self._lateral(r, 0.0)  # wings level, no sideslip: the longitudinal response alone
            out.update(
                {
                    "elevator": {"elevator": x},
                    "flap": {"flaps": self.trim["flaps"] + x},
                    "throttle": {"throttle": self.throttle0 + x},
                }[n]
            )
            return out
        if n == "takeoff":
            return self._takeoff(t, r)
        tg = self.targets(t)
        out = {
            "elevator": self._elevator(r, self._pitch_for(r, tg)),
            "throttle": self._throttle(r, tg["speed"]),
            "flaps": tg["flaps"],
        }
        bank_rate = (
            self.targets(t + self.dt)["bank"] - tg["bank"]
        ) / self.dt  # the schedule is piecewise linear
        out.update(self._lateral(r, tg["bank"], bank_rate))
        return out

    def _takeoff(self, t: float, r) -> dict:
        g = self.g
        out = {"brakes": 0.0 if t >= 0.5 else 1.0, "throttle": 1.0 if t >= 0.5 else 0.0}
        heading_err = math.remainder(r.attitude[2] - self.heading0, 2 * math.pi)
        if r.on_ground:
            out["rudder"] = g.heading_p * heading_err  # positive rudder yaws left
            out["aileron"] = -g.bank_d * r.body_rates_frd[0]
        else:
            out.update(self._lateral(r, 0.0))
        if self._rotating_since is None and r.airspeed >= g.rotation_speed:
            self._rotating_since = t
        if self._rotating_since is None:
            out["elevator"] = 0.0
        else:
            theta_cmd = self.theta0 + ramp(
                t, self._rotating_since, math.radians(3.0), math.radians(8.0)
            )
            out["elevator"] = self._elevator(r, theta_cmd)
        return out


def gains_for(aircraft) -> Gains:
    """LIGHT below 5 t empty weight, AIRLINER above (JSBSim's inertia/empty-weight-lbs)."""
    empty_kg = float(aircraft.fdm["inertia/empty-weight-lbs"]) * 0.45359237
    return LIGHT if empty_kg < 5000.0 else AIRLINER
