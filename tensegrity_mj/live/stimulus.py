"""From accepted FGNetFDM packets to what the cueing consumes: the aircraft's motion at the pilot.

``fly`` feeds the cueing an :class:`~tensegrity_mj.flight.sources.AircraftMotion`, whose
:meth:`~tensegrity_mj.flight.sources.AircraftMotion.stimulus` row is (f − f(0) + (0, 0, g), ω):
the specific force at the pilot's station relative to the trim's, plus 1 g up, and the body
angular velocity, both in the pilot's frame p (x forward, y left, z up). A packet gives the same
quantities in JSBSim's frames (the same JSBSim calls the project's JSBSim source reads):

* specific force: (A_X, A_Y, A_Z)_pilot, ft/s², body axes forward/right/down, gravity excluded
  (≈ (g sin θ, 0, −g cos θ) in level flight): × 0.3048, then (x, −y, −z) into p;
* angular velocity: the packet carries the **Euler angle rates** (φ̇, θ̇, ψ̇), not (p, q, r):
  :func:`.frames.body_rates_321` gives the body rates, then (p, −q, −r) into p;
* attitude: (φ, θ, ψ) as sent (3-2-1 Euler angles w.r.t. local NED), ψ unwrapped over the stream.

Between packets the stimulus is **held** (zero-order hold of the latest accepted packet). Why hold:

* it is causal and adds no delay beyond the packet's own age: interpolating between two packets
  means waiting for the second, one input period (16.7 ms at 60 Hz) of added latency before the
  first tendon command can use a packet, more than the whole latency budget of classical cueing;
* extrapolating (first-order hold on the last two) would overshoot at every step of the specific
  force (gear contact, gusts, control steps) and amplify the packets' float32 noise by 1/dt;
* the cueing already assumes it: the vestibular model and the washout filters are discretized
  for a zero-order-hold input (:mod:`tensegrity_mj.flight.vestibular`), and the MPC (by default)
  predicts with its current stimulus held over the horizon.

The hold's cost is the packet's age: on average half an input period of effective delay.
Before the first packet, and during a stream gap, the caller asks for :meth:`StimulusHold.vector`
with ``neutral=True``: the trimmed pilot's (0, 0, g, 0, 0, 0), toward which the washout returns
the cabin smoothly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..checks import positive
from .frames import FRD_TO_PILOT
from .net_fdm import FdmPacket
from .receiver import Received


@dataclasses.dataclass(frozen=True)
class Stimulus:
    """One packet's aircraft motion, SI; vectors in the pilot's frame p (forward, left, up)."""

    arrival_ns: int  #: time.monotonic_ns of the packet's arrival
    specific_force: np.ndarray  #: (3,) m/s² at the pilot's station (1 g up in level flight)
    angular_velocity: np.ndarray  #: (3,) rad/s, body axes
    attitude: np.ndarray  #: (3,) roll φ, pitch θ (nose up), heading ψ (nose right), rad
    attitude_rate: np.ndarray  #: (3,) φ̇, θ̇, ψ̇ as sent, rad/s
    velocity_ned: np.ndarray  #: (3,) m/s, local north, east, down
    altitude: float  #: m above sea level
    on_ground: bool  #: weight on any wheel the packet reports


def stimulus_of(packet: FdmPacket, arrival_ns: int = 0) -> Stimulus:
    """The :class:`Stimulus` of one packet (ψ as sent, in [0, 2π) from JSBSim)."""
    return Stimulus(
        arrival_ns=int(arrival_ns),
        specific_force=np.array(packet.specific_force_frd()) * FRD_TO_PILOT,
        angular_velocity=np.array(packet.body_rates_frd()) * FRD_TO_PILOT,
        attitude=np.array([packet.phi, packet.theta, packet.psi]),
        attitude_rate=np.array([packet.phidot, packet.thetadot, packet.psidot]),
        velocity_ned=np.array([packet.v_north, packet.v_east, packet.v_down]),
        altitude=float(packet.altitude),
        on_ground=any(packet.wow[: packet.num_wheels]),
    )


class StimulusHold:
    """Zero-order hold of the latest accepted packet, as :meth:`AircraftMotion.stimulus` rows.

    ``reference_force`` is the specific force of the first packet after construction or
    :meth:`reset_reference` (in ``fly``, f(0) is the trim's; a stream starts from the simulator's
    current state, so its first packet plays that role).
    """

    def __init__(self, gravity: float = 9.81):
        self.gravity = positive("gravity", gravity, "m/s^2")
        self.latest: Stimulus | None = None
        self.reference_force: np.ndarray | None = None
        self.updates = 0
        self._fresh = False
        self._psi_raw: float | None = None
        self._psi: float = 0.0

    def update(self, received: Received | list[Received] | tuple) -> bool:
        """Hold the newest of ``received`` (a :class:`Received` or a drained list); True if any."""
        if isinstance(received, Received):
            received = (received,)
        if not received:
            return False
        for r in received:  # every packet, so the heading unwraps across all of them
            s = stimulus_of(r.packet, r.arrival_ns)
            psi = self._unwrap(float(s.attitude[2]))
            s.attitude[2] = psi
            self.latest = s
        self.updates += len(received)
        if self.reference_force is None:
            self.reference_force = self.latest.specific_force.copy()
        self._fresh = True
        return True

    def _unwrap(self, psi: float) -> float:
        if self._psi_raw is not None:
            self._psi += math.remainder(psi - self._psi_raw, 2 * math.pi)
        else:
            self._psi = psi
        self._psi_raw = psi
        return self._psi

    def reset_reference(self) -> None:
        """Take the next packet's specific force as the reference (e.g. after a simulator reset)."""
        self.reference_force = None

    def vector(self, *, neutral: bool = False) -> np.ndarray:
        """(6,) [f − f_ref + (0, 0, g), ω] of the held packet; (0, 0, g, 0, 0, 0) when ``neutral``
        or before the first packet."""
        out = np.zeros(6)
        out[2] = self.gravity
        if neutral or self.latest is None:
            return out
        out[:3] += self.latest.specific_force - self.reference_force
        out[3:] = self.latest.angular_velocity
        return out

    def take_fresh(self) -> int | None:
        """The held packet's arrival (monotonic ns) the first time it is asked after an update, else
        None: call it when a tendon command that uses the held stimulus goes out (its latency)."""
        if not self._fresh or self.latest is None:
            return None
        self._fresh = False
        return self.latest.arrival_ns
