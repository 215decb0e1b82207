"""The paper's experiments, runnable on either plant, with their outputs (npz, summary JSON).

Experiments: ``elevator`` (δ_e^A = 2°, Figs 4–6), ``flap`` (Figs 7–8), ``throttle``
(Figs 9–10), and the robustness set (Fig. 11: δ_e^A = 5°) on the nominal cabin and on
cabins whose mass and inertia are +50 % / −50 %, with the controller designed for the
nominal one (u0, bounds and gains unchanged).

The simulator starts at rest in its own equilibrium (the one its plant finds for its actual
mass); the desired motion (eqs 48–50) starts there too.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .. import budget
from ..all_tendon_control import ALL_TENDONS, AllTendonController
from ..checks import positive
from ..compiled.closed_loop import run_closed_loop
from ..control import (
    ACTIVE_SADDLES,
    ControllerParams,
    ControllerSetup,
    DesiredState,
    RobustTracker,
    TrackingController,
)
from ..errors import ControllerError, TensegrityError, about
from ..flight import aircraft as ac
from ..flight.motion import DesiredMotion, sample_while_flyable
from ..loop.monitors import CHANNELS, SINGULAR_COND, Domain, first_violations
from ..loop.reference import guarantee_holds
from ..loop.stepper import RunResult
from ..model.design import Design
from ..model.tendons import spring_tensions

EXPERIMENTS = {
    "elevator": ("elevator", 1.0),
    "flap": ("flap", 1.0),
    "throttle": ("throttle", 1.0),
    "robust-nominal": ("robustness", 1.0),
    "robust-plus": ("robustness", 1.5),
    "robust-minus": ("robustness", 0.5),
}
DEFAULT_DURATION = 3.0  #: s: the onset (command at 0.5 s) and the first seconds after it
#: the all-tendon controller's name in summaries: eq 41 with a tension distribution
ALL_TENDON_LABEL = "all-tendons"
GUARANTEED = ("paper", ALL_TENDON_LABEL)  #: controllers that fly eq 41 and so claim eq 39


def experiment(name: str) -> tuple[str, float]:
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise TensegrityError(
            f"unknown scenario {name!r}: choose one of {', '.join(EXPERIMENTS)}"
        ) from None


def perturbed(design: Design, factor: float) -> Design:
    """The design with cabin mass and inertia scaled by ``factor``."""
    if factor == 1.0:
        return design
    return dataclasses.replace(
        design, mass=design.mass * factor, inertia=tuple(j * factor for j in design.inertia)
    )


def parse_active(text: str | None, *, allow_all: bool = False) -> tuple[int, ...]:
    """``--active``: six comma-separated tendon numbers (default the saddles), or with ``allow_all``
    the word ``all``: every tendon active
    (:class:`~tensegrity_mj.all_tendon_control.AllTendonController`)."""
    if text is None:
        return ACTIVE_SADDLES
    if allow_all and str(text).strip().lower() == "all":
        return ALL_TENDONS
    alternative = " (or all)" if allow_all else ""
    try:
        active = tuple(int(x) for x in str(text).split(","))
    except ValueError:
        raise about(
            ControllerError(
                "active must be six comma-separated tendon numbers 1..12"
                f"{alternative}, got {text!r}"
            ),
            "active",
        ) from None
    if len(active) != 6 or len(set(active)) != 6 or not all(1 <= a <= 12 for a in active):
        raise about(
            ControllerError(
                f"active must be six distinct tendon numbers in 1..12{alternative}, got {text!r}"
            ),
            "active",
        )
    return active


@dataclasses.dataclass
class Experiment:
    name: str
    backend: str
    variant: str
    design: Design  #: the plant's design (perturbed for robust-plus/minus)
    nominal: Design  #: what the controller was designed for
    params: ControllerParams
    active: tuple
    q_g: np.ndarray  #: the plant's equilibrium (start of the run)
    result: RunResult
    wall_s: float
    surge: str
    controller: str = "paper"  #: 'paper' (eqs 36-43) or the user's factory, module:name

    def summary(self) -> dict:
        return summarize(self)


def equilibrium_reading(plant):
    """Reset ``plant`` to its equilibrium under gravity (``plant.reset_equilibrium()``); returns its
    readings there.

    Public: the cued flights (:mod:`.cued_flight`) and the experiments start every run from it.
    """
    plant.reset_equilibrium()
    return plant.read()


def design_tracker(
    nominal_plant, nominal: Design, active, params: ControllerParams
) -> RobustTracker:
    """The controller designed on the nominal plant: u0 = A^a(q_g) T^a(q_g) at its equilibrium.

    Leaves ``nominal_plant`` at rest in that equilibrium. Refuses an active set that is singular
    there.
    """
    rn = equilibrium_reading(nominal_plant)
    k = np.full(12, nominal.stiffness)
    tension_g = spring_tensions(rn.lengths, nominal.prestress.rest_lengths, k)
    idx = np.array(active) - 1
    a_act = rn.jacobian[:, idx]
    cond = np.linalg.cond(a_act, 1)  # the 1-norm, as the loop's monitor (SINGULAR_COND)
    if cond > SINGULAR_COND:
        raise ControllerError(
            f"active set {list(active)} is singular at the equilibrium (cond(A^a) = {cond:.3g})"
        )
    return RobustTracker(params, tuple(active), a_act @ tension_g[idx], k[idx])


@dataclasses.dataclass
class RunSetup:
    """Everything a closed-loop run of one experiment needs before its first step (see
    :func:`prepare_run`)."""

    name: str
    backend: str
    variant: str
    design: Design  #: the plant's design (perturbed for robust-plus/minus)
    nominal: Design  #: what the controller was designed for
    params: ControllerParams
    active: tuple
    #: the paper's controller, designed on the nominal plant (None: all twelve active)
    tracker: RobustTracker | None
    plant: object  #: a Plant at rest in its own equilibrium
    q_g: np.ndarray  #: that equilibrium
    desired: tuple  #: (t, q^d, q̇^d, q̈^d) on the plant's step grid
    domain: Domain
    passive_rest_lengths: (
        np.ndarray
    )  #: (12,) prestress rest lengths (the passive tendons keep them)
    stiffness: np.ndarray  #: (12,) k, N
    duration: float
    surge: str
    equilibrium: object = None  #: the nominal plant's readings at rest in its equilibrium

    def controller_setup(self) -> ControllerSetup:
        """What a controller factory (``simulate --controller module:function``) is given."""
        return ControllerSetup(
            self.nominal, float(self.plant.dt), self.equilibrium, self.active, self.params
        )

    def paper_controller(self) -> TrackingController:
        """The paper's controller of this setup as a Controller: eq 41's u, T^a = A^a(q)⁻¹(u0 − u),
        eq 38's rest lengths for the active tendons, the prestress ones for the passive, spring
        rates k/l_r."""
        return TrackingController(self.tracker, self.passive_rest_lengths, self.stiffness)

    def desired_state(self, i: int) -> DesiredState:
        """The desired motion at step ``i`` of the setup's grid."""
        t, q, qd, qdd = self.desired
        return DesiredState(float(t[i]), q[i], qd[i], qdd[i])


def prepare_run(
    name: str,
    *,
    backend: str = "mujoco",
    variant: str = "rigid",
    design: Design | None = None,
    duration: float = DEFAULT_DURATION,
    active=None,
    params: ControllerParams | None = None,
    dt: float | None = None,
    surge: str = "cabin",
    integrator: str | None = None,
) -> RunSetup:
    """The plant at its equilibrium, the controller, the desired motion and D of experiment
    ``name``."""
    from ..plants import make_plant

    scenario_name, factor = experiment(name)
    duration = positive("duration", duration, "s")
    nominal = design or Design.paper()
    plant_design = perturbed(nominal, factor)
    active = parse_active(active, allow_all=True) if not isinstance(active, tuple) else active
    params = params or ControllerParams.paper()

    nominal_plant = make_plant(backend, nominal, variant=variant, dt=dt, integrator=integrator)
    if active == ALL_TENDONS:  # that controller is designed from the equilibrium's readings
        tracker, equilibrium = None, equilibrium_reading(nominal_plant)
    else:
        tracker = design_tracker(nominal_plant, nominal, active, params)
        equilibrium = nominal_plant.read()  # design_tracker leaves it at rest in its equilibrium
    if factor == 1.0:  # the nominal cabin flies: it is at rest in its equilibrium already
        plant, r0 = nominal_plant, equilibrium
    else:
        plant = make_plant(backend, plant_design, variant=variant, dt=dt, integrator=integrator)
        r0 = equilibrium_reading(plant)
    q_g = r0.q.copy()
    domain = Domain.paper(q_g, nominal.base_side)
    desired = flyable_desired(scenario_name, q_g, surge, plant.dt, duration, domain)
    return RunSetup(
        name,
        backend,
        variant,
        plant_design,
        nominal,
        params,
        active,
        tracker,
        plant,
        q_g,
        desired,
        domain,
        nominal.prestress.rest_lengths.copy(),
        np.full(12, nominal.stiffness),
        float(duration),
        surge,
        equilibrium,
    )


def flyable_desired(
    scenario_name: str, q_g, surge: str, dt: float, duration: float, domain: Domain
):
    """The scenario's desired motion on the step grid, built only as far as the run can fly (it
    stops where the motion leaves D: the paper's leave it within seconds, whatever the duration
    asked), and refused with a one-line error where that much would not fit in memory
    (:mod:`tensegrity_mj.budget`)."""

    def motion_to(seconds):
        return DesiredMotion(ac.run_scenario(scenario_name, t_end=seconds + dt), q_g, surge=surge)

    def leaves(q):
        hit = np.nonzero(first_violations(domain, q) >= 0)[0]
        return int(hit[0]) if hit.size else None

    def check(seconds):
        budget.require_fits(
            f"a run whose desired motion stays inside D for {seconds:.3g} s",
            seconds,
            budget.bytes_per_step() / dt,
            "give a shorter --duration",
        )

    return sample_while_flyable(motion_to, dt, duration, leaves, check=check)


def run_experiment(
    name: str,
    *,
    backend: str = "mujoco",
    variant: str = "rigid",
    design: Design | None = None,
    duration: float = DEFAULT_DURATION,
    active=None,
    params: ControllerParams | None = None,
    dt: float | None = None,
    surge: str = "cabin",
    on_fault: str = "record",
    integrator: str | None = None,
    controller_factory=None,
) -> Experiment:
    """Run one experiment end to end and return its histories.

    ``backend`` names the engine (:data:`tensegrity_mj.plants.ENGINES`), ``integrator`` one of its
    integrators. ``controller_factory`` (``factory(setup: ControllerSetup) -> Controller``)
    replaces the paper's controller by the one it returns (docs/controllers.md); it is designed
    on the nominal plant, like the paper's.
    """
    s = prepare_run(
        name,
        backend=backend,
        variant=variant,
        design=design,
        duration=duration,
        active=active,
        params=params,
        dt=dt,
        surge=surge,
        integrator=integrator,
    )
    if controller_factory is not None:
        controller = _user_controller(controller_factory, s.controller_setup())
    elif s.tracker is None:
        controller = AllTendonController.designed(s.controller_setup())
    else:
        controller = s.paper_controller()
    start = time.perf_counter()
    result = run_closed_loop(
        s.plant,
        controller,
        s.desired,
        s.domain,
        bar_diameter=2 * s.nominal.bar_radius,
        t_end=duration,
        on_fault=on_fault,
    )
    wall = time.perf_counter() - start
    label = (
        _qualified_name(controller_factory)
        if controller_factory is not None
        else "paper"
        if s.tracker is not None
        else ALL_TENDON_LABEL
    )
    return Experiment(
        name,
        backend,
        variant,
        s.design,
        s.nominal,
        s.params,
        s.active,
        s.q_g,
        result,
        wall,
        surge,
        label,
    )


def _qualified_name(obj) -> str:
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', type(obj).__name__)}"


def _user_controller(factory, setup: ControllerSetup):
    """The Controller a user's factory makes for ``setup`` (a factory's error is the user's: typed,
    one line)."""
    if not callable(factory):
        raise ControllerError(
            f"the controller factory must be callable (setup) -> Controller, got {factory!r}"
        )
    controller = factory(setup)
    if not callable(controller):
        raise ControllerError(
            f"the controller factory returned {type(controller).__name__}, not a callable "
            "controller(reading, desired)"
        )
    return controller


def _f(x):
    return None if x is None or not np.isfinite(x) else float(x)


def max_rest_length_rates(r: RunResult) -> list:
    """Per tendon, the largest |Δl_r|/dt between control periods (m/s); None if < 2 rows."""
    if len(r.t) < 2:
        return [None] * 12
    return [_f(x) for x in np.nanmax(np.abs(np.diff(r.rest_lengths, axis=0)), axis=0) / r.dt]


def summarize(exp: Experiment) -> dict:
    """The run's summary (deterministic: identical inputs give an identical dict; wall time is kept
    on :attr:`Experiment.wall_s`, not here)."""
    r = exp.result
    err_norm = np.linalg.norm(r.q - r.q_des, axis=1)
    accel_err = r.qdd - r.qdd_des
    rms = {c: _f(np.sqrt(np.nanmean(accel_err[:, i] ** 2))) for i, c in enumerate(CHANNELS)}
    peak = {c: _f(np.nanmax(np.abs(r.qdd_des[:, i]))) for i, c in enumerate(CHANNELS)}
    left = next((f.time for f in r.faults if f.kind == "desired_left_domain"), None)
    slack_events = [f.as_dict() for f in r.faults if f.kind == "slack"]
    return {
        "experiment": exp.name,
        "backend": exp.backend,
        "variant": exp.variant,
        "surge": exp.surge,
        "active_tendons": list(exp.active),
        "duration": float(r.t[-1] - r.t[0]) if len(r.t) else 0.0,
        "dt": r.dt,
        "steps": int(len(r.t)),
        "max_tracking_error": _f(err_norm.max()),
        # eq 39 is the robust law's guarantee (six active or all twelve); other controllers: None
        "guarantee_holds": guarantee_holds(r, exp.params) if exp.controller in GUARANTEED else None,
        "guarantee_r": exp.params.r,
        "rms_accel_error": rms,
        "peak_desired_accel": peak,
        "rms_accel_error_relative": {c: (rms[c] / peak[c] if peak[c] else None) for c in CHANNELS},
        "min_tension": _f(np.nanmin(r.tensions)),
        "max_tension": _f(np.nanmax(r.tensions)),
        # what a winch must do: its largest pull and rest-length speed, per tendon
        "max_tension_per_tendon": (
            [_f(x) for x in np.nanmax(r.tensions, axis=0)] if len(r.t) else [None] * 12
        ),
        "max_rest_length_rate": max_rest_length_rates(r),
        "slack_events": slack_events,
        "min_bar_distance": _f(np.nanmin(r.min_bar_distance)),
        "left_domain_at": left,
        "stop_reason": r.stop_reason,
        "faults": [f.as_dict() for f in r.faults],
        "q_g": {"psi_deg": math.degrees(exp.q_g[0]), "z": float(exp.q_g[5])},
        "design": exp.design.as_dict(),
        "design_hash": exp.design.digest(),
        "controller_name": exp.controller,
        "controller": {
            "gamma": exp.params.gamma,
            "r": exp.params.r,
            "beta": list(exp.params.beta),
            "epsilon": exp.params.epsilon,
            "c1": exp.params.c1,
            "c2": exp.params.c2,
        },
    }
