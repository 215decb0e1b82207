"""A linear feedback on rest lengths about the equilibrium: a controller you can fly with
tensegrity-mj.

    tensegrity-mj simulate elevator -o run.npz \
        --controller docs/examples/linear_feedback.py:make_controller

The law. Let q̃ = q − q^d and q̃̇ = q̇ − q̇^d. A PD law in generalized forces, Δu = −(K_p q̃ + K_d q̃̇),
is turned into tensions of the six active tendons and then into rest lengths, linearised at the
equilibrium (where the tendons hold the prestress rest lengths l_r0 at lengths l_0, and A^a is
the 6×6 matrix of the active columns of the Jacobian A = ∂l/∂q):

* the active tendons act on the cabin with the generalized force −A^a T^a, so the tension
  change that gives Δu is ΔT = −(A^a)⁻¹ Δu = (A^a)⁻¹ (K_p q̃ + K_d q̃̇);
* a tendon's tension T = (k/l_r)(l − l_r) changes with its rest length as ∂T/∂l_r = −k l/l_r²,
  so Δl_r = −(l_r0²/(k l_0)) ΔT.

Together: l_r = l_r0 − G (A^a)⁻¹ (K_p q̃ + K_d q̃̇), G = diag(l_r0²/(k l_0)): a constant 6×6 gain
on the tracking error, computed once. The passive tendons keep l_r0; every spring rate is k/l_r.
The gains place each coordinate at ω = 2π·4 Hz with damping ζ = 0.7 on the cabin's mass M_t
(translations) and principal inertia J (rotations, ψ about e3 taken with J3): K_p = m ω²,
K_d = 2ζω m. There is no feed-forward of q̈^d, so this tracks worse than the paper's robust
controller (eq 41), but it is a complete, stable controller in a dozen lines.
"""

import math

import numpy as np

from tensegrity_mj.control import TendonCommand


def make_controller(setup, *, frequency_hz: float = 4.0, damping: float = 0.7):
    """Controller factory: ``setup`` is a :class:`tensegrity_mj.control.ControllerSetup`."""
    design, eq = setup.design, setup.equilibrium
    k = design.stiffness
    rest0 = np.array(design.prestress.rest_lengths, dtype=float)
    active = np.array(setup.active) - 1
    a_act = eq.jacobian[:, active]
    j1, j2, j3 = design.inertia
    m = np.array([j3, j1, j2, design.mass, design.mass, design.mass])  # ψ (about e3), φ, θ, X, Y, Z
    w = 2 * math.pi * frequency_hz
    kp, kd = m * w**2, 2 * damping * w * m
    gain = (rest0[active] ** 2 / (k * eq.lengths[active]))[:, None] * np.linalg.inv(
        a_act
    )  # G (A^a)^-1

    def controller(reading, desired):
        rest = rest0.copy()
        rest[active] = rest0[active] - gain @ (
            kp * (reading.q - desired.q) + kd * (reading.qd - desired.qd)
        )
        rest = np.maximum(rest, 0.1 * rest0)  # a rest length stays positive whatever the error
        return TendonCommand(rest, k / rest)

    return controller
