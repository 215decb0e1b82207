"""The analytic plant: the independent Lagrangian model (``analytic/``) integrated by scipy.

Each control period is integrated with DOP853 at tight tolerance (rtol 1e-10, atol 1e-12)
with the rest lengths held, so the plant is exact to the integrator's tolerance and a
cross-check against MuJoCo measures MuJoCo's discretisation, not this one's.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium

from ..errors import SimulationError, TensegrityError
from .base import PlantReadings

RTOL, ATOL = 1e-10, 1e-12
DEFAULT_DT = 1e-3  #: same control period as the generated MuJoCo model


class AnalyticPlant:
    name = "analytic"
    precision = "float64"
    integrator = "dop853"

    def __init__(self, design, *, variant: str = "rigid", dt: float | None = None, integrator: str | None = None,
                 rtol: float = RTOL, atol: float = ATOL):
        self.design = design
        self.variant = variant
        self.model = AnalyticModel(design, variant)
        self.dt = float(DEFAULT_DT if dt is None else dt)
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise TensegrityError(f"timestep must be positive and finite (s), got {dt!r}")
        self.rtol, self.atol = rtol, atol
        self.rest = design.prestress.rest_lengths.copy()
        self.k = np.full(12, float(design.stiffness))
        self.time = 0.0
        self.q = design.prestress.q0.copy()
        self.qd = np.zeros(6)
        self._eq = None

    def reset(self, q, qd) -> None:
        self.q = np.array(q, dtype=float)
        self.qd = np.array(qd, dtype=float)
        self.time = 0.0
        self.rest = self.design.prestress.rest_lengths.copy()
        self.k = np.full(12, float(self.design.stiffness))

    def reset_equilibrium(self) -> None:
        if self._eq is None:
            self._eq = equilibrium(self.design, variant=self.variant).q
        self.reset(self._eq, np.zeros(6))

    def read(self) -> PlantReadings:
        lengths, jac = self.model.kin.lengths_and_jacobian(self.q)
        a, b = self.model.kin.bar_endpoints(self.q)
        return PlantReadings(self.q.copy(), self.qd.copy(), lengths, jac, np.stack([a, b], axis=1))

    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self.rest = np.array(rest_lengths, dtype=float)
        self.k = np.asarray(spring_rates, dtype=float) * self.rest  # spring rate k/l_r → k

    def _rhs(self, _t, x):
        return np.concatenate([x[6:], self.model.qdd(x[:6], x[6:], rest_lengths=self.rest, stiffness=self.k)])

    def step(self) -> None:
        sol = solve_ivp(self._rhs, (self.time, self.time + self.dt), np.concatenate([self.q, self.qd]),
                        method="DOP853", rtol=self.rtol, atol=self.atol)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise SimulationError(f"analytic integration failed at t = {self.time:.6g} s: {sol.message}")
        self.q, self.qd = sol.y[:6, -1].copy(), sol.y[6:, -1].copy()
        self.time += self.dt

    def acceleration(self) -> np.ndarray:
        return self.model.qdd(self.q, self.qd, rest_lengths=self.rest, stiffness=self.k)

    def energy(self) -> float:
        return float(self.model.energy(self.q, self.qd, rest_lengths=self.rest, stiffness=self.k))
