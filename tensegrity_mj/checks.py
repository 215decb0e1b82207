"""Checks of numbers given to the API and the CLI: one implementation, one wording of each message.

Each check returns the value as a float (or int) or raises ``error`` (a
:class:`~tensegrity_mj.errors.TensegrityError` subclass, :class:`DesignError` for a design)
with a one-line message that names the parameter, what it must be, its unit and what it got::

    positive("bar_length", -1, "m", error=DesignError)
    # DesignError: bar_length must be positive and finite (m), got -1

:func:`cli_number` wraps :func:`finite` as an argparse ``type`` (argparse then prefixes the
option's name: ``argument --mass: expected a number (kg), got 'heavy'``).
"""

from __future__ import annotations

import math

from .errors import TensegrityError


def _unit(unit: str | None) -> str:
    return f" ({unit})" if unit else ""


def number(name: str, value, unit: str | None = None, *, error=TensegrityError) -> float:
    """``value`` as a float (a bool is not a number here)."""
    if isinstance(value, bool):
        raise error(f"{name} must be a number{_unit(unit)}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number{_unit(unit)}, got {value!r}") from None


def finite(name: str, value, unit: str | None = None, *, error=TensegrityError) -> float:
    """A finite float."""
    v = number(name, value, unit, error=error)
    if not math.isfinite(v):
        raise error(f"{name} must be a finite number{_unit(unit)}, got {value!r}")
    return v


def positive(name: str, value, unit: str | None = None, *, error=TensegrityError) -> float:
    """A finite float > 0."""
    v = number(name, value, unit, error=error)
    if not (math.isfinite(v) and v > 0.0):
        raise error(f"{name} must be positive and finite{_unit(unit)}, got {value!r}")
    return v


def nonnegative(name: str, value, unit: str | None = None, *, error=TensegrityError) -> float:
    """A finite float >= 0."""
    v = number(name, value, unit, error=error)
    if not (math.isfinite(v) and v >= 0.0):
        raise error(f"{name} must be finite and >= 0{_unit(unit)}, got {value!r}")
    return v


def whole(name: str, value, minimum: int | None = None, *, error=TensegrityError) -> int:
    """An int (not a bool, not a float) >= ``minimum``."""
    if isinstance(value, bool) or not hasattr(
        value, "__index__"
    ):  # int and numpy integers have __index__
        raise error(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    return v


def cli_number(unit: str):
    """An argparse ``type`` for a finite number in ``unit``: 'expected a (finite) number (unit), got
    ...'."""
    import argparse

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number ({unit}), got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number ({unit}), got {text!r}")
        return v

    parse.__name__ = f"number in {unit}"  # argparse names the type in some messages
    return parse
