"""The plant interface: what every engine offers the closed loop, the validation suite and users.

A plant simulates the cabin of one :class:`~tensegrity_mj.model.design.Design` with its own
rigid-body dynamics and integrator, and speaks the paper's coordinates
q = [ψ φ θ X Y Z] (3-1-2 Euler angles in rad, cabin mass centre in m; ``docs/conventions.md``)
whatever its internal state is (MuJoCo's free-joint quaternion, Drake's, Bullet's). Between
two calls of :meth:`Plant.step` the 12 tendons are springs with the rest lengths and spring
rates of the last :meth:`Plant.set_tendons` (zero-order hold): pull-only,
T = (k/l_r)(l − l_r) for l > l_r and 0 otherwise.

A user brings an engine by writing a class with these members (no base class needed) and
passing a factory to the loop or to ``tensegrity-mj validate --engine-factory``.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np


@dataclasses.dataclass
class PlantReadings:
    """What the controller and the monitors read at the current state (paper coordinates).

    For a batch of cabins every field gains a leading axis (one row per cabin).
    """

    q: np.ndarray  #: (6,) [ψ φ θ X Y Z], rad and m
    qd: np.ndarray  #: (6,) q̇, rad/s and m/s
    lengths: np.ndarray  #: (12,) tendon lengths, m (paper numbering 1..12 at index 0..11)
    jacobian: np.ndarray  #: (6, 12) A = ∂l/∂q (column n is tendon n+1)
    bars: np.ndarray  #: (6, 2, 3) bar end points in e (base bars 0–2, cabin bars 3–5), m


@runtime_checkable
class Plant(Protocol):
    """One simulated cabin behind the interface the loop drives.

    Attributes: ``name`` (engine, e.g. ``'mujoco'``), ``design``, ``dt`` (control period =
    integration period, s), ``integrator`` (the engine's name for it, e.g. ``'rk4'``),
    ``precision`` (``'float64'`` or ``'float32'``: the engine's floating-point type, part of
    what its results mean) and ``time`` (simulated seconds since the last reset).
    """

    name: str
    design: object
    dt: float
    integrator: str
    precision: str

    @property
    def time(self) -> float: ...

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the state (paper coordinates), time 0, tendons back to the prestress rest lengths."""

    def reset_equilibrium(self) -> None:
        """At rest in this plant's own equilibrium under gravity (prestress rest lengths),
        time 0."""

    def read(self) -> PlantReadings:
        """Readings at the current state."""

    def set_tendons(self, rest_lengths: np.ndarray, spring_rates: np.ndarray) -> None:
        """Write all 12 rest lengths (m) and spring rates k/l_r (N/m); held until the next call."""

    def step(self) -> None:
        """Advance one period dt; raises SimulationError on divergence or a non-finite state."""

    def acceleration(self) -> np.ndarray:
        """q̈ (paper coordinates) at the current state with the current tendons (the left limit
        at t_k after a step: the tendons of the period that just ended)."""

    def energy(self) -> float:
        """Total energy: kinetic + tendon springs (pull-only) + gravity M_t g Z (J)."""
