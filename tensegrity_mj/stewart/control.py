"""The Stewart platform's controller: inverse kinematics, a PD servo on each leg's length, and the
cabin's inverse dynamics as feedforward.

For the desired motion q^d, q̇^d, q̈^d (``tensegrity_mj.control.DesiredState``) each leg is
servoed to its inverse-kinematics length L^d = L(q^d) and rate L̇^d = A(q^d)ᵀ q̇^d:

    f = f_ff(q^d, q̇^d, q̈^d) + k_p (L^d − L) + k_d (L̇^d − L̇),   |f| ≤ F_max,

where f_ff is the leg forces that move the cabin along the desired motion with the legs'
weight carried (:func:`.statics.inverse_dynamics`) and L, L̇ are the legs' own measurements.

**Why this and not computed torque.** It needs only what a hexapod measures, its leg lengths:
no forward kinematics (for a Stewart platform an iterative solve) and no state estimate of the
cabin. The feedforward along the desired motion gives computed torque's accuracy where the
model is right; the feedback is a decoupled servo per leg, as commercial motion bases run, so
the leg's stroke, speed and force limits apply to the quantities the servo works on. What the
feedforward leaves out, the legs' own inertia, the servo takes up.

**Gains** (:class:`ServoGains`): the same for every leg (the legs are alike by symmetry). Near
home the servo's modes in leg space are those of M_L ë = −k_p e − k_d ė with the leg-space
inertia M_L = A⁻¹ M_q A⁻ᵀ (M_q = diag(Ωᵀ J Ω, M_t I), cabin only, at home) plus the rod's mass on
its diagonal. With μ_max its largest eigenvalue, k_p = ω_n² μ_max and k_d = 2 ζ ω_n μ_max put the
slowest mode at ω_n with damping ζ; the faster ones are stiffer and more damped. The default
ω_n = 2π · 5 Hz is an electric motion base's servo bandwidth and about the tensegrity
controller's Λ = 26 s⁻¹; its fastest pole, 2ζω_n μ_max/μ_min ≈ 6.4 ω_n, times the 1 ms period
is ≈ 0.2, well inside the explicit (zero-order hold) loop's stability limit of 2.

**The command.** The Controller protocol's ``TendonCommand`` (12 rest lengths and spring rates)
does not describe legs; :class:`LegCommand` is its counterpart: the six forces to apply and what
the controller knows (the request before the force limit, the desired leg lengths and rates).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

from ..checks import positive
from ..control import DesiredState
from ..errors import ControllerError
from ..model.rotations import omega_matrix
from .geometry import StewartGeometry
from .statics import LegLimits, inverse_dynamics

BANDWIDTH_HZ = 5.0  #: the servo's slowest mode, Hz
DAMPING_RATIO = 1.0  #: its damping ratio


@dataclasses.dataclass
class LegCommand:
    """What a leg controller returns each step: the six forces and what it knows about them."""

    forces: np.ndarray  #: (6,) N, positive extending, within ± the force limit
    requested: np.ndarray | None = None  #: (6,) N, the forces asked for before the limit
    lengths: np.ndarray | None = None  #: (6,) desired leg lengths, m
    rates: np.ndarray | None = None  #: (6,) desired leg rates, m/s


class LegController(Protocol):
    """A controller the Stewart loop can fly: leg readings and desired motion in, leg forces out."""

    def __call__(self, reading, desired: DesiredState) -> LegCommand: ...


def leg_space_inertia(geometry: StewartGeometry, q=None) -> np.ndarray:
    """M_L = A⁻¹ M_q A⁻ᵀ + m_rod I (6×6, kg) at q (home by default): see the module docstring."""
    q = geometry.home if q is None else np.asarray(q, dtype=float)
    d = geometry.design
    om = omega_matrix(q[1], q[2])
    mass = np.zeros((6, 6))
    mass[:3, :3] = om.T @ np.diag(d.inertia) @ om
    mass[3:, 3:] = d.mass * np.eye(3)
    inv = np.linalg.inv(geometry.leg_jacobian(q))
    return inv @ mass @ inv.T + geometry.legs.rod_mass * np.eye(6)


@dataclasses.dataclass(frozen=True)
class ServoGains:
    """The leg servo's gains and what they were made from (SI)."""

    stiffness: float  #: k_p, N/m
    damping: float  #: k_d, N s/m
    natural_frequency: float  #: ω_n of the slowest mode, rad/s
    damping_ratio: float  #: ζ of the slowest mode
    effective_mass: float  #: μ_max, kg

    @classmethod
    def for_geometry(
        cls,
        geometry: StewartGeometry,
        bandwidth_hz: float = BANDWIDTH_HZ,
        damping_ratio: float = DAMPING_RATIO,
    ) -> ServoGains:
        """k_p = ω_n² μ_max, k_d = 2 ζ ω_n μ_max with ω_n = 2π ``bandwidth_hz``."""
        w = 2.0 * math.pi * positive("bandwidth", bandwidth_hz, "Hz", error=ControllerError)
        zeta = positive("damping ratio", damping_ratio, error=ControllerError)
        mu = float(np.linalg.eigvalsh(leg_space_inertia(geometry))[-1])
        return cls(w * w * mu, 2.0 * zeta * w * mu, w, zeta, mu)


class LegServo:
    """Inverse kinematics and a PD servo on each leg with inverse-dynamics feedforward (module
    docstring)."""

    def __init__(
        self, geometry: StewartGeometry, limits: LegLimits, gains: ServoGains | None = None
    ):
        self.geometry = geometry
        self.limits = limits
        self.gains = gains or ServoGains.for_geometry(geometry)

    def references(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(L^d, L̇^d, f_ff) (..., 6) each for desired q, q̇, q̈ (..., 6): what the servo tracks.

        They depend on the desired motion only, so a loop may compute them for a whole track at
        once (:func:`~.loop.run_stewart` does); row by row they are what :meth:`__call__` uses."""
        g = self.geometry
        return g.leg_lengths(q), g.leg_rates(q, qd), inverse_dynamics(g, q, qd, qdd)

    def command(self, reading, lengths, rates, feedforward) -> LegCommand:
        """The servo law on one reading for the references of one step."""
        k = self.gains
        requested = (
            feedforward
            + k.stiffness * (lengths - reading.lengths)
            + k.damping * (rates - reading.rates)
        )
        forces = np.clip(requested, -self.limits.force, self.limits.force)
        return LegCommand(forces, requested, lengths, rates)

    def __call__(self, reading, desired: DesiredState) -> LegCommand:
        return self.command(reading, *self.references(desired.q, desired.qd, desired.qdd))
