"""Units and frames of FlightGear's interface, and the aircraft's Euler kinematics.

FlightGear (and JSBSim's FlightGear output) gives vectors in the aircraft's body axes x forward,
y right, z down (FRD), lengths in feet, and angular rates as the rates of the 3-2-1 Euler angles
(φ roll, θ pitch, ψ heading of the body relative to local north-east-down). The project's pilot
frame p is x forward, y left, z up (the cabin's s1, s2, s3), so a body vector v_FRD becomes
(v_x, −v_y, −v_z) there.

Euler kinematics (aircraft convention: the body is reached from NED by the heading ψ about z,
then the pitch θ about the new y, then the roll φ about the new x): with body rates ω = (p, q, r)

    p = φ̇ − ψ̇ sin θ
    q = θ̇ cos φ + ψ̇ sin φ cos θ
    r = −θ̇ sin φ + ψ̇ cos φ cos θ

and its inverse, defined where cos θ ≠ 0,

    θ̇ = q cos φ − r sin φ,   ψ̇ = (q sin φ + r cos φ)/cos θ,   φ̇ = p + ψ̇ sin θ.

The inverse is exactly what JSBSim computes for its ``velocities/{phi,theta,psi}dot-rad_sec``
(``FGAuxiliary::Run``) from ``velocities/{p,q,r}-rad_sec``, so :func:`body_rates_321` recovers
JSBSim's body rates up to the packet's float32 rounding.
"""

from __future__ import annotations

import math

import numpy as np

from ..flight.jsbsim_aircraft import FOOT

KNOT = 1852.0 / 3600.0  #: m/s per knot (international nautical mile per hour)
STANDARD_GRAVITY = 9.80665  #: m/s², g0 (the unit of the specific-force bound)
#: signs taking a body-axis (FRD) vector to the pilot's frame p (forward, left, up)
FRD_TO_PILOT = np.array([1.0, -1.0, -1.0])

__all__ = ["FOOT", "KNOT", "STANDARD_GRAVITY", "FRD_TO_PILOT", "body_rates_321", "euler_rates_321"]


def body_rates_321(
    phi: float, theta: float, phidot: float, thetadot: float, psidot: float
) -> tuple[float, float, float]:
    """Body rates (p, q, r) in rad/s, FRD axes, from the 3-2-1 Euler angles φ, θ and their rates."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (
        phidot - psidot * st,
        thetadot * cp + psidot * sp * ct,
        -thetadot * sp + psidot * cp * ct,
    )


def euler_rates_321(
    phi: float, theta: float, p: float, q: float, r: float
) -> tuple[float, float, float]:
    """(φ̇, θ̇, ψ̇) from body rates (p, q, r): JSBSim's formula (φ̇, ψ̇ undefined at cos θ = 0)."""
    sp, cp = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if ct == 0.0:
        raise ZeroDivisionError("Euler angle rates are undefined at theta = +-90 deg")
    psidot = (q * sp + r * cp) / ct
    return (p + psidot * math.sin(theta), q * cp - r * sp, psidot)
