"""The engines the validation matrix runs, with the integrators it runs on each and their ladders.

An :class:`EngineUnderTest` is a plant factory ``factory(design, dt, integrator) -> Plant``
plus, for each integrator to validate, a :class:`Method`: its *kind* (which one-step matrix
:mod:`.error_model` predicts its error with: ``rk4``, ``rk2``, ``rk5``, ``symplectic_euler``)
or its tolerance when it is error-controlled, and the ladder of steps it is run on. The
cases that need one integrator (modes, slack, closed loop) use the first method: the
engine's default integrator, except for the analytic plant, whose compiled RK4 is checked
there against its DOP853 reference.

``--engine-factory module:function`` adds a user's engine: ``function(design, dt, integrator)``
returns a plant; an optional attribute ``function.validation_methods``, a list of
``(integrator, kind)`` (kind as above, or ``"adaptive:TOL"``), says what to run; without it
the factory's default integrator is run and its kind guessed from the plant's
``integrator`` name (:data:`KIND_BY_NAME`), or left unknown (no error prediction).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable

from tensegrity_mj.errors import TensegrityError

#: Integrator names (any engine's spelling) → the kind of one-step method they are.
KIND_BY_NAME = {
    "rk4": "rk4",
    "runge_kutta4": "rk4",
    "rk2": "rk2",
    "runge_kutta2": "rk2",
    "rk5": "rk5",
    "euler": "symplectic_euler",
    "semi_implicit_euler": "symplectic_euler",
    "semi_explicit_euler": "symplectic_euler",
    "symplectic_euler": "symplectic_euler",
    # Newton's solvers: semi-implicit Euler steps (reduced and maximal coordinates; XPBD's free
    # body is the semi-implicit prediction, no constraint to project)
    "featherstone": "symplectic_euler",
    "semi_implicit": "symplectic_euler",
    "xpbd": "symplectic_euler",
    # MuJoCo's implicitfast treats velocity-dependent forces implicitly and drops the Coriolis
    # derivatives; with no damping it is the semi-implicit Euler step
    "implicitfast": "symplectic_euler",
}
ORDER = {"rk2": 2, "rk4": 4, "rk5": 5, "symplectic_euler": 1}
SAMPLE = 0.02  #: s, free-response sampling (a multiple of every step of the default ladders)


@dataclasses.dataclass(frozen=True)
class Method:
    """One integrator of an engine as the matrix runs it."""

    integrator: str | None  #: the engine's name for it (None: the factory's default)
    kind: str | None  #: one-step matrix of :mod:`.error_model` (None: error-controlled or unknown)
    full: tuple[float, ...]  #: dt ladder of the full run (s), coarsest first
    quick: tuple[float, ...]  #: dt ladder of --quick
    tolerance: float | None = None  #: local error target of an error-controlled integrator

    @property
    def order(self) -> int | None:
        return None if self.kind is None else ORDER.get(self.kind)

    @property
    def label(self) -> str:
        name = self.integrator or "default"
        if self.tolerance is not None:
            return f"{name} (error-controlled, tolerance {self.tolerance:g})"
        return f"{name} ({self.kind or 'unknown kind'}, order {self.order})" if self.order else name

    def ladder(self, quick: bool) -> tuple[float, ...]:
        return self.quick if quick else self.full


@dataclasses.dataclass(frozen=True)
class EngineUnderTest:
    name: str
    factory: Callable  #: (design, dt, integrator) -> Plant
    methods: tuple[Method, ...]
    sample: float = SAMPLE  #: free-response sampling period (s)
    duration: tuple[float, float] = (2.0, 1.0)  #: free-response duration (full, quick), s
    modes_dt: float = 1e-3  #: step of the small-oscillation run (s)
    modes_record: tuple[float, float] = (30.0, 15.0)  #: its length (full, quick), s
    slack_dts: tuple[tuple[float, ...], tuple[float, ...]] = (
        (2e-3, 1e-3, 5e-4, 2.5e-4),
        (2e-3, 1e-3, 5e-4),
    )
    stored_digits: int | None = (
        None  #: significant digits its equilibrium state is stored with (None: its float type)
    )
    one_step_stride: int = 1  #: closed loop: measure the one-step error every this many periods

    @property
    def primary(self) -> Method:
        return self.methods[0]


def _registered(name: str) -> Callable:
    def factory(design, dt, integrator=None):
        from tensegrity_mj.plants import make_plant

        return make_plant(name, design, dt=dt, integrator=integrator)

    factory.__name__ = f"make_plant_{name.replace('-', '_')}"
    return factory


_FOURTH = ((4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4), (4e-3, 2e-3, 1e-3, 5e-4))
_FIRST = ((4e-3, 2e-3, 1e-3, 5e-4), (2e-3, 1e-3, 5e-4))


def _known() -> dict[str, EngineUnderTest]:
    from tensegrity_mj.plants.analytic_plant import RTOL as ANALYTIC_RTOL
    from tensegrity_mj.plants.drake_plant import ACCURACY as DRAKE_ACCURACY

    return {
        "mujoco": EngineUnderTest(
            "mujoco",
            _registered("mujoco"),
            (
                Method("rk4", "rk4", *_FOURTH),
                Method("euler", "symplectic_euler", *_FIRST),
                Method("implicitfast", "symplectic_euler", *_FIRST),
            ),
            stored_digits=12,
        ),  # the keyframe's 12 digits
        # float32 and ~5 ms a step on Warp's CPU device: coarse ladders, where the truncation error
        # still stands above the float32 floor, and a 1 s run sampled every 40 ms
        "mujoco-warp": EngineUnderTest(
            "mujoco-warp",
            _registered("mujoco-warp"),
            (
                Method("rk4", "rk4", (4e-2, 2e-2, 1e-2, 5e-3), (4e-2, 2e-2, 1e-2)),
                Method("euler", "symplectic_euler", (2e-2, 1e-2, 5e-3), (2e-2, 1e-2)),
            ),
            sample=0.04,
            duration=(1.0, 1.0),
            modes_dt=2e-2,
            modes_record=(15.0, 10.0),
            slack_dts=((1e-2, 5e-3), (1e-2,)),
            one_step_stride=25,
        ),
        "drake": EngineUnderTest(
            "drake",
            _registered("drake"),
            (
                Method(
                    "runge_kutta3", None, (4e-3, 2e-3, 1e-3), (2e-3, 1e-3), tolerance=DRAKE_ACCURACY
                ),
                Method("runge_kutta2", "rk2", *_FIRST),
                Method("runge_kutta5", "rk5", (1e-2, 5e-3, 2.5e-3, 1.25e-3), (1e-2, 5e-3, 2.5e-3)),
                Method("semi_explicit_euler", "symplectic_euler", *_FIRST),
            ),
        ),
        "pybullet": EngineUnderTest(
            "pybullet",
            _registered("pybullet"),
            (Method("semi_implicit_euler", "symplectic_euler", *_FIRST),),
        ),
        "dart": EngineUnderTest(
            "dart",
            _registered("dart"),
            (Method("semi_implicit_euler", "symplectic_euler", *_FIRST),),
        ),
        # float32 and ms a step on Warp's CPU device, as MuJoCo Warp: coarse ladders, where the
        # truncation error still stands above the float32 floor, and a 1 s run sampled every 40 ms
        "newton": EngineUnderTest(
            "newton",
            _registered("newton"),
            (
                Method("featherstone", "symplectic_euler", (2e-2, 1e-2, 5e-3), (2e-2, 1e-2)),
                Method("semi_implicit", "symplectic_euler", (2e-2, 1e-2, 5e-3), (2e-2, 1e-2)),
                Method("xpbd", "symplectic_euler", (2e-2, 1e-2, 5e-3), (2e-2, 1e-2)),
            ),
            sample=0.04,
            duration=(1.0, 1.0),
            modes_dt=2e-2,
            modes_record=(15.0, 10.0),
            slack_dts=((1e-2, 5e-3), (1e-2,)),
            one_step_stride=25,
        ),
        # rk4 first: the compiled fixed-step path is what the single-integrator cases check against
        # the reference (DOP853 at 1e-13; the closed loop's reference is the dop853 plant)
        "analytic": EngineUnderTest(
            "analytic",
            _registered("analytic"),
            (
                Method("rk4", "rk4", *_FOURTH),
                Method("dop853", None, (4e-3, 2e-3, 1e-3), (2e-3, 1e-3), tolerance=ANALYTIC_RTOL),
            ),
        ),
    }


#: ``--engines all``
KNOWN = ("mujoco", "mujoco-warp", "drake", "pybullet", "dart", "newton", "analytic")


def engine(name: str) -> EngineUnderTest:
    """The validation set-up of a registered engine (checks that its packages are installed)."""
    from tensegrity_mj.plants import ENGINES, make_plant  # noqa: F401  (make_plant names the missing extra)

    known = _known()
    if name not in known:
        raise TensegrityError(
            f"unknown engine {name!r} for validate: choose from {', '.join(KNOWN)} or all"
        )
    _check_installed(name)
    return known[name]


def _check_installed(name: str) -> None:
    from tensegrity_mj.plants import require_packages

    require_packages(name)


def parse_engines(text: str) -> list[EngineUnderTest]:
    """``--engines`` (comma-separated names, or ``all``) → engines, in the order given."""
    names = (
        list(KNOWN) if text.strip() == "all" else [n.strip() for n in text.split(",") if n.strip()]
    )
    if not names:
        raise TensegrityError("--engines needs at least one engine name (or all)")
    if len(set(names)) != len(names):
        raise TensegrityError(f"--engines names an engine twice: {text!r}")
    return [engine(n) for n in names]


def from_factory(spec: str) -> EngineUnderTest:
    """An engine from ``module:function`` (``--engine-factory``)."""
    module_name, _, func_name = spec.partition(":")
    if not module_name or not func_name:
        raise TensegrityError(f"--engine-factory must be module:function, got {spec!r}")
    try:
        func = getattr(importlib.import_module(module_name), func_name)
    except (ImportError, AttributeError) as exc:
        raise TensegrityError(f"--engine-factory {spec!r}: cannot load it ({exc})") from None
    if not callable(func):
        raise TensegrityError(f"--engine-factory {spec!r} is not callable")
    declared = getattr(func, "validation_methods", None) or [(None, None)]
    methods = []
    for integrator, kind in declared:
        tolerance = None
        if isinstance(kind, str) and kind.startswith("adaptive:"):
            tolerance, kind = float(kind.split(":", 1)[1]), None
        elif kind is None and integrator is not None:
            kind = KIND_BY_NAME.get(integrator)
        if kind is not None and kind not in ORDER:
            raise TensegrityError(
                f"--engine-factory {spec!r}: unknown method kind {kind!r} "
                f"(choose from {', '.join(ORDER)} or adaptive:TOL)"
            )
        ladder = _FOURTH if (ORDER.get(kind) or 0) >= 3 or tolerance is not None else _FIRST
        methods.append(Method(integrator, kind, ladder[0], ladder[1], tolerance=tolerance))
    name = getattr(func, "engine_name", None) or spec
    return EngineUnderTest(name, func, tuple(methods))


def resolve_kind(method: Method, plant) -> Method:
    """``method`` with its kind guessed from the plant's integrator name when it was not
    declared."""
    if method.kind is not None or method.tolerance is not None:
        return method
    kind = KIND_BY_NAME.get(getattr(plant, "integrator", "") or "")
    return dataclasses.replace(
        method, kind=kind, integrator=method.integrator or getattr(plant, "integrator", None)
    )
