"""The analytic plant: the independent Lagrangian model (``analytic/``) as a plant.

Integrators (``integrator=``):

* ``dop853`` (default): each control period integrated by scipy's DOP853 at tight tolerance
  (rtol 1e-10, atol 1e-12) with the rest lengths held, so the plant is exact to the
  integrator's tolerance and a cross-check against an engine measures the engine's
  discretisation, not this one's.
* ``rk4``: one classical Runge–Kutta step of dt per period, the same order as MuJoCo's RK4,
  for runs where speed matters (the compiled path runs ~100× faster than real time with
  a reading every step; :func:`realtime_factor` measures it). Flown by the paper's controller,
  the closed loop on it takes the compiled fast path (:mod:`tensegrity_mj.compiled.fast_path`:
  :meth:`AnalyticPlant.native` hands it the state, :meth:`AnalyticPlant.adopt` takes it back).

With numba (the ``perf`` extra) the right-hand side, the RK4 steps and the readings use the
compiled kernels of :mod:`analytic.compiled`; without it, the numpy reference
(:class:`analytic.dynamics.AnalyticModel`). Tests pin the two together.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from analytic import compiled
from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium

from ..errors import SimulationError, TensegrityError
from .base import PlantReadings
from .rigid_cabin import solve_equilibrium

RTOL, ATOL = 1e-10, 1e-12
DEFAULT_DT = 1e-3  #: same control period as the generated MuJoCo model
INTEGRATORS = ("dop853", "rk4")
EQUILIBRIUM_TOL = 1e-9  #: accept a residual acceleration (m/s², rad/s²) below this


class AnalyticPlant:
    name = "analytic"
    precision = "float64"

    def __init__(
        self,
        design,
        *,
        variant: str = "rigid",
        dt: float | None = None,
        integrator: str | None = None,
        rtol: float = RTOL,
        atol: float = ATOL,
        use_compiled: bool | None = None,
    ):
        self.design = design
        self.variant = variant
        self.model = AnalyticModel(design, variant)
        self.dt = float(DEFAULT_DT if dt is None else dt)
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise TensegrityError(f"timestep must be positive and finite (s), got {dt!r}")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for "
                f"analytic: choose one of {', '.join(INTEGRATORS)}"
            )
        self.compiled = (
            compiled.AVAILABLE
            if use_compiled is None
            else bool(use_compiled and compiled.AVAILABLE)
        )
        self._consts = compiled.pack(design, variant)
        self.rtol, self.atol = rtol, atol
        self._eq: np.ndarray | None = None
        self.reset(design.prestress.q0, np.zeros(6))

    def reset(self, q, qd) -> None:
        self._y = np.concatenate([np.asarray(q, dtype=float), np.asarray(qd, dtype=float)])
        self._steps = 0
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)

    def reset_equilibrium(self) -> None:
        """At rest in the model's equilibrium: the analytic statics' solution, polished (a root) on
        this plant's own accelerations to their rounding floor."""
        if self._eq is None:
            start = equilibrium(self.design, variant=self.variant).q
            rest = self.design.prestress.rest_lengths

            def rest_acceleration(q):
                self.reset(q, np.zeros(6))
                return self.acceleration()

            self._eq = solve_equilibrium(rest_acceleration, start, tol=EQUILIBRIUM_TOL)
            self.set_tendons(rest, self.design.stiffness / rest)
        self.reset(self._eq, np.zeros(6))

    @property
    def q(self) -> np.ndarray:
        return self._y[:6].copy()

    @property
    def qd(self) -> np.ndarray:
        return self._y[6:].copy()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def read(self) -> PlantReadings:
        q = self._y[:6].copy()
        if not self.compiled:
            lengths, jac = self.model.kin.lengths_and_jacobian(q)
            a, b = self.model.kin.bar_endpoints(q)
            return PlantReadings(q, self._y[6:].copy(), lengths, jac, np.stack([a, b], axis=1))
        lengths, jac, bars = np.empty(12), np.empty((6, 12)), np.empty((6, 2, 3))
        compiled.kinematics(q, self._consts, lengths, jac, bars)
        return PlantReadings(q, self._y[6:].copy(), lengths, jac, bars)

    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self.rest = np.array(rest_lengths, dtype=float)
        self.rate = np.array(spring_rates, dtype=float)
        self.k = self.rate * self.rest  # spring rate k/l_r → k, the numpy model's parameter

    def _rhs(self, _t, y):
        if self.compiled:
            return compiled.rhs(y, self.rest, self.rate, self._consts, np.empty(12))
        return np.concatenate(
            [y[6:], self.model.qdd(y[:6], y[6:], rest_lengths=self.rest, stiffness=self.k)]
        )

    def step(self) -> None:
        t0 = self.time
        if self.integrator == "rk4":
            if self.compiled:
                compiled.rk4_steps(self._y, self.dt, 1, self.rest, self.rate, self._consts)
            else:
                self._y = _rk4_numpy(self._rhs, self._y, self.dt)
            ok, message = bool(np.all(np.isfinite(self._y))), NON_FINITE
        else:
            sol = solve_ivp(
                self._rhs,
                (t0, t0 + self.dt),
                self._y,
                method="DOP853",
                rtol=self.rtol,
                atol=self.atol,
            )
            ok, message = sol.success and bool(np.all(np.isfinite(sol.y[:, -1]))), sol.message
            if ok:
                self._y = sol.y[:, -1].copy()
        if not ok:
            raise integration_failure(t0, message)
        self._steps += 1

    def native(self) -> CompiledState:
        """What the compiled closed loop (:mod:`tensegrity_mj.compiled.fast_path`) flies: a copy of
        the state, the kernels' constants and the tendons held now (needs ``compiled``)."""
        if not self.compiled:
            raise TensegrityError(
                "the analytic plant's compiled state needs "
                "numba (pip install 'tensegrity-mj[perf]')"
            )
        return CompiledState(self._y.copy(), self._consts, np.concatenate([self.rest, self.rate]))

    def adopt(self, y, steps: int, rest_lengths, spring_rates) -> None:
        """Take over a state the compiled loop computed from this plant's: ``y`` = [q, q̇] after
        ``steps`` more periods, with these tendons held (as :meth:`step` and :meth:`set_tendons`
        would have left it)."""
        self._y = np.array(y, dtype=float)
        self._steps += int(steps)
        self.set_tendons(rest_lengths, spring_rates)

    def acceleration(self) -> np.ndarray:
        return self._rhs(0.0, self._y)[6:].copy()

    def energy(self) -> float:
        return float(
            self.model.energy(self._y[:6], self._y[6:], rest_lengths=self.rest, stiffness=self.k)
        )


@dataclasses.dataclass
class CompiledState:
    """An analytic plant as the compiled loop takes it over (see :meth:`AnalyticPlant.native`)."""

    y: np.ndarray  #: (12,) [q, q̇], a copy
    consts: np.ndarray  #: analytic.compiled.pack(design, variant)
    tendons: np.ndarray  #: (24,) rest lengths and spring rates k/l_r held now


def integration_failure(t0: float, message: str) -> SimulationError:
    """The error of a step from ``t0`` that failed (one wording for the plant and the compiled
    loop)."""
    return SimulationError(
        f"analytic integration failed in the step from t = {t0:.6g} s: {message}"
    )


#: why a compiled RK4 step fails: the state left the floating-point numbers
NON_FINITE = "non-finite state"


def _rk4_numpy(rhs, y, dt):
    """One classical RK4 step of ``rhs`` (the numpy fallback of
    :func:`analytic.compiled.rk4_steps`)."""
    k1 = rhs(0.0, y)
    k2 = rhs(0.0, y + 0.5 * dt * k1)
    k3 = rhs(0.0, y + 0.5 * dt * k2)
    k4 = rhs(0.0, y + dt * k3)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def realtime_factor(
    design=None,
    *,
    integrator: str = "rk4",
    duration: float = 2.0,
    dt: float = DEFAULT_DT,
    read: bool = True,
) -> dict:
    """Simulated seconds per wall-clock second of the analytic plant (the figure for
    ``make bench``).

    Steps the free response from the equilibrium with a small kick (what the validation cases
    do), reading the plant every step when ``read`` (what the closed loop does). The first
    step runs before the clock starts, so numba's compilation (or cache load) is not counted.
    Returns ``{"analytic_realtime_factor", "integrator", "compiled", "dt", "steps", "wall_s"}``.
    """
    from ..model.design import Design

    plant = AnalyticPlant(design or Design.paper(), dt=dt, integrator=integrator)
    plant.reset_equilibrium()
    q0 = plant.q
    plant.reset(q0, np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06]))
    plant.step()
    plant.read()
    steps = max(1, int(math.ceil(duration / dt)))
    start = time.perf_counter()
    for _ in range(steps):
        plant.step()
        if read:
            plant.read()
    wall = time.perf_counter() - start
    return {
        "analytic_realtime_factor": steps * dt / wall,
        "integrator": integrator,
        "compiled": plant.compiled,
        "dt": dt,
        "steps": steps,
        "wall_s": wall,
    }
