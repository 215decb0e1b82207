"""Any aircraft the ``jsbsim`` package ships, flown in six degrees of freedom (optional extra
``flight``).

What the simulator needs from an aircraft is the specific force and the angular velocity at
the pilot's station, in the aircraft's body frame, at the control rate. JSBSim gives them as
properties; their meaning was established by ``tests/test_flight_aircraft.py`` (steady level
flight: 1 g "up"; steady coordinated 30° turn: g/cos φ along the body z axis; body rates equal
the kinematic rates of the Euler angles' finite differences):

==================================  ===========================================================
JSBSim property (units)             meaning, and what this module makes of it
==================================  ===========================================================
accelerations/a-pilot-{x,y,z}-ft    specific force (non-gravitational acceleration: aerodynamic,
_sec2 (ft/s²)                       propulsive and gear forces over mass) at the eye point, body
                                    axes x forward, y right, z down, with the ω̇×r and ω×(ω×r)
                                    terms of the eye point's offset from the centre of gravity.
                                    **Gravity is not included**: in level flight it reads
                                    (g sin θ, 0, −g cos θ). × 0.3048 → m/s².
velocities/{p,q,r}-rad_sec          body angular velocity (roll, pitch, yaw rates, x forward,
(rad/s)                             y right, z down) relative to the Earth; it differs from the
                                    inertial rate by the Earth's rotation (7.3e-5 rad/s), far below
                                    any perception threshold.
attitude/{phi,theta,psi}-rad        Euler angles 3-2-1 of the body relative to local NED.
velocities/{phi,theta,psi}dot-     Euler angle rates.
rad_sec
velocities/v-{north,east,down}-fps  velocity of the centre of gravity in local NED (× 0.3048).
position/h-sl-ft                    altitude above sea level (× 0.3048).
==================================  ===========================================================

The pilot's frame p used everywhere else (``docs/flight.md``) is x forward, y **left**, z
**up** (the simulator cabin's s1, s2, s3), so f_p = (f_x, −f_y, −f_z) and
ω_p = (p, −q, −r) of the JSBSim body values.

JSBSim runs at the period given (default 1/120 s, JSBSim's own); :func:`load` sets it. Some
shipped aircraft files open network sockets (``<input port=...>``, ``<output type="SOCKET">``):
they are loaded from a temporary copy without those top-level elements, so loading an aircraft
never listens on a port or writes files.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import InfeasibleError, TensegrityError

FOOT = 0.3048  #: m per ft
DEFAULT_DT = 1.0 / 120.0  #: JSBSim's default rate


def _jsbsim():
    try:
        import jsbsim
    except ImportError:
        raise TensegrityError(
            "JSBSim aircraft need the Python package 'jsbsim': pip install 'tensegrity-mj[flight]'"
        ) from None
    return jsbsim


def root_dir() -> str:
    """The folder of the installed jsbsim package's data (aircraft/, engine/, systems/)."""
    return _jsbsim().get_default_root_dir()


@functools.lru_cache(maxsize=1)
def available() -> tuple[str, ...]:
    """Names of the aircraft the installed jsbsim package ships (folders with a NAME/NAME.xml
    model)."""
    folder = os.path.join(root_dir(), "aircraft")
    names = []
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name, f"{name}.xml")
        if os.path.isfile(path):
            with contextlib.suppress(ET.ParseError, OSError):
                if ET.parse(path).getroot().tag == "fdm_config":
                    names.append(name)
    return tuple(names)


@contextlib.contextmanager
def quiet():
    """JSBSim prints (banner, mass tables, trim reports) unless its process-wide debug level is 0:
    set it, then restore it; and its warnings (an aircraft file's defaults, "No direction element
    ...") go to the process's stdout whatever the level: they are kept off it meanwhile
    (:func:`jsbsim_messages`), so a command's stdout holds only what the command prints
    (``fly --json`` stays one JSON object).

    Wrap every stretch of JSBSim calls in it (:meth:`JSBSimAircraft.trim_level` and friends do).
    Yields the list that receives JSBSim's messages when the block ends.
    """
    base = _jsbsim().FGJSBBase()
    old = base.debug_lvl
    base.debug_lvl = 0
    try:
        with jsbsim_messages() as messages:
            yield messages
    finally:
        base.debug_lvl = old


@contextlib.contextmanager
def jsbsim_messages():
    """Point file descriptor 1 (C++'s std::cout, where JSBSim writes) at a temporary file while
    inside; yields a list that gets the lines written there when the block ends. Python's own
    sys.stdout is flushed first."""
    import ctypes

    lines: list[str] = []
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield lines
        finally:
            with contextlib.suppress(OSError, AttributeError):
                ctypes.CDLL(None).fflush(
                    None
                )  # C stdio's buffer (std::cout writes through it) into the file
            os.dup2(saved, 1)
            os.close(saved)
            sink.seek(0)
            lines.extend(
                line for line in sink.read().decode(errors="replace").splitlines() if line.strip()
            )


def _socket_free_copy(name: str, tmp: str) -> str | None:
    """Copy aircraft NAME into ``tmp`` without top-level <input>/<output> elements; None when it has
    none."""
    src = os.path.join(root_dir(), "aircraft", name)
    tree = ET.parse(os.path.join(src, f"{name}.xml"))
    root = tree.getroot()
    io_elements = [el for el in root if el.tag in ("input", "output")]
    if not io_elements:
        return None
    for el in io_elements:
        root.remove(el)
    dst = os.path.join(tmp, name)
    shutil.copytree(src, dst)
    tree.write(os.path.join(dst, f"{name}.xml"), xml_declaration=True, encoding="utf-8")
    return tmp


def load(name: str, dt: float = DEFAULT_DT):
    """A ``jsbsim.FGFDMExec`` with aircraft ``name`` loaded, running at period ``dt`` (s)."""
    jsbsim = _jsbsim()
    if name not in available():
        raise TensegrityError(
            f"unknown aircraft {name!r}: choose one of paper, {', '.join(available())}"
        )
    with quiet() as messages:
        fdm = jsbsim.FGFDMExec(root_dir())
        fdm.set_debug_level(0)
        with tempfile.TemporaryDirectory(prefix="tensegrity-mj-jsbsim-") as tmp:
            path = _socket_free_copy(name, tmp)
            ok = (
                fdm.load_model(name)
                if path is None
                else fdm.load_model_with_paths(
                    name,
                    path,
                    os.path.join(root_dir(), "engine"),
                    os.path.join(root_dir(), "systems"),
                )
            )
    if not ok:
        said = f" (JSBSim: {messages[-1].strip()})" if messages else ""
        raise TensegrityError(f"JSBSim could not load aircraft {name!r}{said}")
    fdm.set_dt(float(dt))
    return fdm


@dataclasses.dataclass(frozen=True)
class PilotReading:
    """One sample of the aircraft, SI units; vectors in the pilot's frame p (x forward, y left, z
    up)."""

    t: float
    specific_force: np.ndarray  #: (3,) m/s² at the pilot's eye point
    angular_velocity: np.ndarray  #: (3,) rad/s
    attitude: np.ndarray  #: (3,) roll φ, pitch θ, yaw ψ (aviation Euler 3-2-1 w.r.t. NED), rad
    attitude_rate: np.ndarray  #: (3,) φ̇, θ̇, ψ̇, rad/s
    velocity_ned: np.ndarray  #: (3,) m/s of the centre of gravity
    altitude: float  #: m above sea level
    airspeed: float  #: true airspeed, m/s
    sideslip: float  #: β, rad (positive: wind from the right)
    body_rates_frd: np.ndarray  #: (3,) p, q, r as JSBSim gives them (x forward, y right, z down)
    on_ground: bool


class JSBSimAircraft:
    """A JSBSim aircraft: trim, fly with named controls, read the pilot-station motion.

    Controls (normalized as JSBSim's FCS takes them): ``elevator``, ``aileron``, ``rudder`` in
    [−1, 1] (positive elevator noses down, positive aileron rolls right, positive rudder yaws
    left), ``throttle`` in [0, 1] (all engines), ``flaps`` in [0, 1], ``brakes`` in [0, 1].
    """

    CONTROLS = {
        "elevator": "fcs/elevator-cmd-norm",
        "aileron": "fcs/aileron-cmd-norm",
        "rudder": "fcs/rudder-cmd-norm",
        "flaps": "fcs/flap-cmd-norm",
    }

    def __init__(self, name: str, dt: float = DEFAULT_DT):
        self.name = name
        self.dt = float(dt)
        self.fdm = load(name, self.dt)
        self.n_engines = int(self.fdm.get_propulsion().get_num_engines())

    # ------------------------------------------------------------------ trims
    def _initial(self, altitude: float, speed: float, heading: float):
        with quiet():
            self._set_initial(altitude, speed, heading)

    def _set_initial(self, altitude: float, speed: float, heading: float):
        f = self.fdm
        f["ic/h-sl-ft"] = altitude / FOOT
        f["ic/vt-fps"] = speed / FOOT
        f["ic/gamma-deg"] = 0.0
        f["ic/psi-true-deg"] = math.degrees(heading)
        f["ic/phi-deg"] = 0.0
        f.run_ic()
        f["propulsion/set-running"] = -1

    def trim_level(self, altitude: float, speed: float, heading: float = 0.0) -> dict:
        """Trim in straight, level flight at ``altitude`` (m) and true airspeed ``speed`` (m/s)."""
        for name, v in (("altitude", altitude), ("speed", speed)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise TensegrityError(f"{name} must be positive and finite, got {v!r}")
        self._initial(altitude, speed, heading)
        self._trim(1, f"level flight at {altitude:g} m, {speed:g} m/s")
        return self.trim_state()

    def trim_ground(self, heading: float = 0.0) -> dict:
        """At rest on the ground (gear on the runway at sea level), engines running, brakes
        released."""
        with quiet():
            self._set_initial(0.0, 0.0, heading)
            self.fdm["ic/h-agl-ft"] = 0.0
            self.fdm.run_ic()
            self.fdm["propulsion/set-running"] = -1
        self.set_controls(brakes=1.0, throttle=0.0)
        self._trim(2, "on the ground")
        return self.trim_state()

    def _trim(self, mode: int, what: str) -> None:
        jsbsim = _jsbsim()
        try:
            with quiet():
                self.fdm["simulation/do_simple_trim"] = mode
        except jsbsim.TrimFailureError:
            raise InfeasibleError(f"JSBSim could not trim the {self.name} {what}") from None

    def trim_state(self) -> dict:
        f = self.fdm
        return {
            "altitude": f["position/h-sl-ft"] * FOOT,
            "speed": f["velocities/vt-fps"] * FOOT,
            "alpha_deg": f["aero/alpha-deg"],
            "theta_deg": f["attitude/theta-deg"],
            "throttle": self.throttle,
            "elevator": f["fcs/elevator-cmd-norm"],
            "pitch_trim": f["fcs/pitch-trim-cmd-norm"],
            "flaps": f["fcs/flap-cmd-norm"],
            "heading_deg": f["attitude/psi-deg"],
        }

    # ------------------------------------------------------------------ controls
    @property
    def throttle(self) -> float:
        return float(self.fdm["fcs/throttle-cmd-norm"])

    def set_controls(self, **controls) -> None:
        f = self.fdm
        for name, value in controls.items():
            if name == "throttle":
                v = min(max(float(value), 0.0), 1.0)
                for i in range(self.n_engines):
                    f[f"fcs/throttle-cmd-norm[{i}]"] = v
            elif name == "brakes":
                f["fcs/left-brake-cmd-norm"] = f["fcs/right-brake-cmd-norm"] = float(value)
            elif name in self.CONTROLS:
                lo = 0.0 if name == "flaps" else -1.0
                f[self.CONTROLS[name]] = min(max(float(value), lo), 1.0)
            else:
                known = ", ".join([*self.CONTROLS, "throttle", "brakes"])
                raise TensegrityError(f"unknown control {name!r}: choose one of {known}")

    def set_turbulence(
        self, severity: int = 4, windspeed_20ft: float = 30 * 0.514444, seed: int = 1
    ) -> None:
        """JSBSim's MIL-F-8785C (Dryden) turbulence: severity 3 light, 4 moderate, 6 severe; wind at
        20 ft in m/s.

        Moderate per JSBSim's documentation table: 30 kt at 20 ft, severity 4. The seed makes runs
        repeatable.
        """
        f = self.fdm
        f["atmosphere/randomseed"] = int(seed)
        f["atmosphere/turb-type"] = (
            3  # ttMilspec (enum ttNone, ttStandard, ttCulp, ttMilspec, ttTustin)
        )
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = windspeed_20ft / FOOT
        f["atmosphere/turbulence/milspec/severity"] = int(severity)

    # ------------------------------------------------------------------ run
    def step(self) -> None:
        """Advance one period (call it inside :func:`quiet`: JSBSim reports gear contacts and the
        like)."""
        if not self.fdm.run():
            raise TensegrityError(f"JSBSim stopped flying the {self.name}")

    def read(self) -> PilotReading:
        f = self.fdm
        a = (
            np.array(
                [
                    f["accelerations/a-pilot-x-ft_sec2"],
                    f["accelerations/a-pilot-y-ft_sec2"],
                    f["accelerations/a-pilot-z-ft_sec2"],
                ]
            )
            * FOOT
        )
        pqr = np.array(
            [f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"]]
        )
        flip = np.array([1.0, -1.0, -1.0])
        return PilotReading(
            t=float(f["simulation/sim-time-sec"]),
            specific_force=a * flip,
            angular_velocity=pqr * flip,
            attitude=np.array(
                [f["attitude/phi-rad"], f["attitude/theta-rad"], f["attitude/psi-rad"]]
            ),
            attitude_rate=np.array(
                [
                    f["velocities/phidot-rad_sec"],
                    f["velocities/thetadot-rad_sec"],
                    f["velocities/psidot-rad_sec"],
                ]
            ),
            velocity_ned=np.array(
                [
                    f["velocities/v-north-fps"],
                    f["velocities/v-east-fps"],
                    f["velocities/v-down-fps"],
                ]
            )
            * FOOT,
            altitude=float(f["position/h-sl-ft"]) * FOOT,
            airspeed=float(f["velocities/vt-fps"]) * FOOT,
            sideslip=float(f["aero/beta-rad"]),
            body_rates_frd=pqr,
            on_ground=bool(f["gear/wow"] > 0.5),
        )
