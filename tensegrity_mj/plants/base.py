"""The plant interface."""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


@dataclasses.dataclass
class PlantReadings:
    """What the controller and the monitors read at the current state (paper coordinates)."""

    q: np.ndarray  #: (6,) [ψ φ θ X Y Z]
    qd: np.ndarray  #: (6,)
    lengths: np.ndarray  #: (12,) tendon lengths, m
    jacobian: np.ndarray  #: (6, 12) A = ∂l/∂q
    bars: np.ndarray  #: (6, 2, 3) bar end points (base bars 0–2, cabin bars 3–5), m


class Plant(Protocol):
    design: object
    dt: float  #: control period = integration period, s
    name: str

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None: ...

    def read(self) -> PlantReadings: ...

    def set_tendons(self, rest_lengths: np.ndarray, spring_rates: np.ndarray) -> None:
        """Write all 12 rest lengths (m) and spring rates k/l_r (N/m); held until the next call."""

    def step(self) -> None:
        """Advance one period dt; raises SimulationError on divergence or a non-finite state."""

    def acceleration(self) -> np.ndarray:
        """q̈ (paper coordinates) at the current state with the current tendons."""
