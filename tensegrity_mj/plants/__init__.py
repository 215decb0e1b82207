"""Plants the controller can fly, behind one interface (:class:`~.base.Plant`).

``make_plant(name, design, dt=..., integrator=...)`` builds one by engine name. Each engine
integrates the cabin with its own rigid-body dynamics; the engines are registered in
:data:`ENGINES` with the optional extra that installs them, and a missing package is a
one-line :class:`~tensegrity_mj.errors.TensegrityError` naming that extra.
"""

from __future__ import annotations

import dataclasses
import importlib

from .base import Plant, PlantReadings

__all__ = ["ENGINES", "Engine", "Plant", "PlantReadings", "make_plant", "require_packages"]


@dataclasses.dataclass(frozen=True)
class Engine:
    """A registered engine: where its plant class lives and what it needs."""

    module: str  #: module under tensegrity_mj.plants
    cls: str  #: plant class in that module
    integrators: tuple[str, ...]  #: accepted ``integrator`` names, the default first
    packages: tuple[str, ...] = ()  #: importable packages it needs beyond the core
    extra: str | None = None  #: the pip extra that installs them
    variants: tuple[str, ...] = ("rigid",)  #: structures it can simulate


#: Engines by name (``make_plant``'s first argument); docs/engines.md says what each computes.
ENGINES: dict[str, Engine] = {
    "mujoco": Engine("mujoco_plant", "MujocoPlant", ("rk4", "euler", "implicit", "implicitfast")),
    "mujoco-warp": Engine(
        "warp_plant",
        "WarpPlant",
        ("rk4", "euler", "implicitfast"),
        packages=("warp", "mujoco_warp"),
        extra="engines",
    ),
    "drake": Engine(
        "drake_plant",
        "DrakePlant",
        ("runge_kutta3", "runge_kutta2", "runge_kutta5", "semi_explicit_euler"),
        packages=("pydrake",),
        extra="engines",
    ),
    "pybullet": Engine(
        "pybullet_plant",
        "PybulletPlant",
        ("semi_implicit_euler",),
        packages=("pybullet",),
        extra="engines",
    ),
    "dart": Engine(
        "dart_plant", "DartPlant", ("semi_implicit_euler",), packages=("dartpy",), extra="engines"
    ),
    "newton": Engine(
        "newton_plant",
        "NewtonPlant",
        ("featherstone", "semi_implicit", "xpbd"),
        packages=("warp", "newton"),
        extra="engines",
    ),
    "analytic": Engine(
        "analytic_plant", "AnalyticPlant", ("dop853", "rk4"), variants=("rigid", "paper")
    ),
}


def require_packages(name: str) -> None:
    """A one-line TensegrityError naming the extra to install if engine ``name``'s packages are
    missing."""
    from ..errors import TensegrityError

    engine = ENGINES[name]
    for package in engine.packages:
        try:
            importlib.import_module(package)
        except ImportError:
            raise TensegrityError(
                f"the {name} engine needs the Python package {package!r}: "
                f"pip install 'tensegrity-mj[{engine.extra}]'"
            ) from None


def make_plant(
    name: str,
    design,
    *,
    dt: float | None = None,
    integrator: str | None = None,
    variant: str = "rigid",
):
    """A plant of ``design`` on engine ``name`` (see :data:`ENGINES`).

    ``dt`` is the control period (the engine's default when None); ``integrator`` one of
    the engine's (its default when None); ``variant`` 'rigid' (every engine) or 'paper'
    (the analytic model only: Appendix A as printed).
    """
    from ..errors import TensegrityError

    try:
        engine = ENGINES[name]
    except KeyError:
        raise TensegrityError(
            f"unknown engine {name!r}: choose one of {', '.join(ENGINES)}"
        ) from None
    if variant not in engine.variants:
        raise TensegrityError(
            f"the {name} engine simulates the {' or '.join(engine.variants)} structure only, "
            f"not {variant!r} (--model)"
        )
    if integrator is not None and integrator not in engine.integrators:
        raise TensegrityError(
            f"unknown integrator {integrator!r} for {name}: "
            f"choose one of {', '.join(engine.integrators)}"
        )
    require_packages(name)
    cls = getattr(importlib.import_module(f".{engine.module}", __name__), engine.cls)
    kwargs = {"dt": dt, "integrator": integrator}
    if len(engine.variants) > 1:
        kwargs["variant"] = variant
    return cls(design, **kwargs)
