"""The design of a two-stage tensegrity simulator: one validated, immutable object.

Symbols follow the paper (Sultan, Corless, Skelton, *Tensegrity Flight Simulator*):

=============  ======  ==================================================  =========
field          paper   meaning                                             unit
=============  ======  ==================================================  =========
``alpha``      α       azimuth of the bar projections (Fig. 2)             rad
``delta``      δ       bar inclination from the triangle normal (Fig. 2)    rad
``bar_length`` l       length of every bar                                 m
``base_side``  b       side of the base and cabin triangles                m
``stiffness``  k       tendon stiffness; a tendon's spring rate is k/l_r    N
``pretension`` P       pretension coefficient (eq 22)                      —
``mass``       M_t     mass of the second stage (cabin)                    kg
``inertia``    J1..3   principal inertia of the cabin in its frame s       kg m²
``gravity``    g       gravitational acceleration                          m s⁻²
``bar_radius``         radius of a bar; bars *touch* when their axes come  m
                       closer than one diameter
=============  ======  ==================================================  =========

Angles are radians here; the CLI takes degrees. :meth:`Design.paper` gives the paper's
values (eqs 33 and 51).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from functools import cached_property

from ..checks import finite, nonnegative, number, positive
from ..errors import DesignError

#: α ranges (rad) that admit a prestressable configuration: eqs 20–21 give 0 < h0 < l cos δ
#: exactly for 30° < α < 90° or 210° < α < 270° (α taken modulo 360°).
ALPHA_RANGES_DEG = ((30.0, 90.0), (210.0, 270.0))


@dataclasses.dataclass(frozen=True)
class Design:
    """Geometric, elastic and inertial parameters of the simulator (SI units, radians).

    Construction validates every field and refuses designs that have no prestressable
    configuration or whose bars would touch there; the messages name the parameter and
    the valid range. Use :func:`dataclasses.replace` to derive a variant (it re-validates).
    """

    alpha: float = math.radians(60.0)
    delta: float = math.radians(60.0)
    bar_length: float = 5.0
    base_side: float = 3.33
    stiffness: float = 5000.0
    pretension: float = 2000.0
    mass: float = 140.0
    inertia: tuple[float, float, float] = (300.0, 400.0, 500.0)
    gravity: float = 9.81
    bar_radius: float = 0.05

    @classmethod
    def paper(cls) -> Design:
        """The paper's design: eqs 33 (geometry, elasticity) and 51 (cabin inertia)."""
        return cls()

    @classmethod
    def from_degrees(cls, alpha_deg: float = 60.0, delta_deg: float = 60.0, **kwargs) -> Design:
        """Like the constructor but with α and δ in degrees."""
        alpha = number("alpha", alpha_deg, "deg", error=DesignError)
        delta = number("delta", delta_deg, "deg", error=DesignError)
        return cls(alpha=math.radians(alpha), delta=math.radians(delta), **kwargs)

    def __post_init__(self) -> None:
        self._check_numbers()
        self._check_inertia()
        self._check_angles()
        self._check_prestressable_configuration()

    def _set(self, name: str, value) -> None:
        object.__setattr__(
            self, name, value
        )  # frozen dataclass: validated values replace the given ones

    def _check_numbers(self) -> None:
        for name, unit in (
            ("bar_length", "m"),
            ("base_side", "m"),
            ("stiffness", "N"),
            ("pretension", "dimensionless"),
            ("mass", "kg"),
            ("bar_radius", "m"),
        ):
            self._set(name, positive(name, getattr(self, name), unit, error=DesignError))
        self._set("gravity", nonnegative("gravity", self.gravity, "m/s^2", error=DesignError))

    def _check_inertia(self) -> None:
        try:
            inertia = tuple(self.inertia)
        except TypeError:
            raise DesignError(
                f"inertia must be three numbers J1 J2 J3 (kg m^2), got {self.inertia!r}"
            ) from None
        if len(inertia) != 3:
            raise DesignError(
                f"inertia must be three numbers J1 J2 J3 (kg m^2), got {len(inertia)}"
            )
        inertia = tuple(
            positive(f"inertia J{i + 1}", j, "kg m^2", error=DesignError)
            for i, j in enumerate(inertia)
        )
        j1, j2, j3 = inertia
        # A rigid body's principal moments obey the triangle inequality; MuJoCo refuses others.
        for a, b, c, names in (
            (j1, j2, j3, "J1 + J2 >= J3"),
            (j1, j3, j2, "J1 + J3 >= J2"),
            (j2, j3, j1, "J2 + J3 >= J1"),
        ):
            if a + b < c * (1.0 - 1e-12):
                raise DesignError(f"inertia {inertia} is not a rigid body's: it needs {names}")
        self._set("inertia", inertia)

    def _check_angles(self) -> None:
        for name in ("alpha", "delta"):
            self._set(name, finite(name, getattr(self, name), "rad", error=DesignError))
        delta_deg = math.degrees(self.delta)
        if not 0.0 < delta_deg < 90.0:
            raise DesignError(f"delta must satisfy 0 < delta < 90 deg, got {delta_deg:.6g} deg")
        alpha_deg = math.degrees(self.alpha) % 360.0
        if not any(lo < alpha_deg < hi for lo, hi in ALPHA_RANGES_DEG):
            raise DesignError(
                f"alpha must lie in (30, 90) or (210, 270) deg for a prestressable configuration "
                f"(eqs 20-21), got {math.degrees(self.alpha):.6g} deg"
            )

    def _check_prestressable_configuration(self) -> None:
        """q0 exists (eqs 16–25: computing it raises DesignError if not) and its bars do not
        touch."""
        from .geometry import closest_bar_pair_at

        pair, dist = closest_bar_pair_at(self, self.prestress.q0)
        if dist < 2.0 * self.bar_radius:
            raise DesignError(
                f"bars {pair[0]} and {pair[1]} touch at the prestressable configuration: axis "
                f"distance {dist:.4g} m < bar diameter {2 * self.bar_radius:.4g} m (change alpha, "
                "delta, bar_length, base_side or bar_radius)"
            )

    # ----------------------------------------------------------------------------------
    @cached_property
    def prestress(self):
        """The prestressable configuration q0 and the rest lengths (eqs 16–25), see
        :mod:`.prestress`."""
        from .prestress import compute_prestress

        return compute_prestress(self)

    @property
    def tendon_spring_rates(self):
        """Spring rate k/l_r (N/m) of each tendon, paper numbering 1..12, at the prestress rest
        lengths."""
        return self.stiffness / self.prestress.rest_lengths

    def as_dict(self) -> dict:
        """Plain JSON-ready dict (angles in degrees, marked by the ``_deg`` suffix)."""
        return {
            "alpha_deg": math.degrees(self.alpha),
            "delta_deg": math.degrees(self.delta),
            "bar_length": self.bar_length,
            "base_side": self.base_side,
            "stiffness": self.stiffness,
            "pretension": self.pretension,
            "mass": self.mass,
            "inertia": list(self.inertia),
            "gravity": self.gravity,
            "bar_radius": self.bar_radius,
        }

    def digest(self) -> str:
        """A short stable hash of the design (for provenance in outputs)."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def __str__(self) -> str:
        return (
            f"Design(alpha={math.degrees(self.alpha):g} deg, delta={math.degrees(self.delta):g} "
            f"deg, l={self.bar_length:g} m, b={self.base_side:g} m, k={self.stiffness:g} N, "
            f"P={self.pretension:g}, M_t={self.mass:g} kg, J={self.inertia} kg m^2, "
            f"g={self.gravity:g})"
        )
