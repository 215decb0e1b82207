"""The Stewart platform's workspace: how far the cabin can go from home, and what stops it.

A pose q (paper coordinates) is **feasible** when every leg's length lies in [L_min, L_max],
every universal joint's hinges and every spherical joint's tilt are within their limits, and
every pair of leg axes is at least a leg diameter apart (:mod:`.geometry`). The limits are
named (:data:`LIMIT_NAMES`): ``leg stroke min``, ``leg stroke max``, ``universal joint``,
``spherical joint``, ``leg clearance``.

**Ranges**: along each coordinate of q from home, the first exit: a scan outward on a grid of
0.05° / 1 mm (every grid pose is checked, so no infeasible sliver wider than a step is jumped),
then bisection of the bracket to 1/1024 of a step. Each end names the constraint that binds
there and the legs (or pairs of legs) it binds on. Ranges are signed excursions from home
(``lower`` ≤ 0 ≤ ``upper``), degrees and metres in the JSON, in the same 3-1-2 angles and the
same coordinates as the tensegrity's workspace report.

**Volume**: the poses at home's orientation connected to home through feasible cells of a
cubic grid (face neighbours), counted by their centres; the grid grows until the connected set
does not touch its edge. Its error is about the surface area times half a cell.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import ndimage

from ..errors import InfeasibleError
from ..loop.monitors import Domain
from .geometry import LEG_PAIRS, StewartGeometry

AXES = ("psi", "phi", "theta", "X", "Y", "Z")
LIMIT_NAMES = (
    "leg stroke min",
    "leg stroke max",
    "universal joint",
    "spherical joint",
    "leg clearance",
)
ANGLE_STEP = math.radians(0.05)  #: scan grid of the angles, rad
LENGTH_STEP = 1e-3  #: scan grid of the positions, m
BISECTIONS = 10  #: the bracket is bisected to step / 2^10
#: how far each coordinate is scanned from home: ψ all the way round, φ and θ short of ±90°
#: (where det Ω = 0), positions out to twice the longest leg (beyond, no leg reaches)
ANGLE_LIMITS = (math.pi, math.radians(89.0), math.radians(89.0))
VOLUME_CELL = 0.05  #: m, as the tensegrity's workspace
BLOCK = 256  #: grid steps per direction in the first scan round (doubling each round)


@dataclasses.dataclass(frozen=True)
class Margins:
    """Each constraint's margin at poses (..., k): ≥ 0 feasible; the units of each limit."""

    stroke_min: np.ndarray  #: (..., 6) L − L_min, m
    stroke_max: np.ndarray  #: (..., 6) L_max − L, m
    universal: np.ndarray  #: (..., 6) limit − largest |hinge angle|, rad
    spherical: np.ndarray  #: (..., 6) limit − tilt, rad
    clearance: np.ndarray  #: (..., 15) distance − leg diameter, m

    def groups(self) -> tuple:
        return self.stroke_min, self.stroke_max, self.universal, self.spherical, self.clearance


def margins(geometry: StewartGeometry, poses, *, clearance: bool = True) -> Margins:
    """:class:`Margins` of poses (..., 6); ``clearance=False`` leaves the distances out (+inf)."""
    poses = np.asarray(poses, dtype=float)
    s = geometry.legs_at(poses)
    hinge = np.abs(geometry.universal_angles(poses, s)).max(axis=-1)
    dist = (
        geometry.leg_distances(poses, s) - geometry.clearance
        if clearance
        else np.full(poses.shape[:-1] + (15,), np.inf)
    )
    return Margins(
        s.length - geometry.leg_length_min,
        geometry.leg_length_max - s.length,
        geometry.universal_limit - hinge,
        geometry.spherical_limit - geometry.spherical_angles(poses, s),
        dist,
    )


def feasible(geometry: StewartGeometry, poses) -> np.ndarray:
    """Whether each pose (..., 6) is feasible (...,): the stroke and joints first, then the
    clearance
    of the poses that pass them."""
    poses = np.asarray(poses, dtype=float)
    m = margins(geometry, poses, clearance=False)
    ok = np.all(np.concatenate([g for g in m.groups()[:4]], axis=-1) >= 0.0, axis=-1)
    if ok.any():
        flat, okf = poses.reshape(-1, 6), ok.reshape(-1)
        d = geometry.leg_distances(flat[okf])
        okf[np.nonzero(okf)[0]] = (d >= geometry.clearance).all(axis=-1)
        ok = okf.reshape(ok.shape)
    return ok


def binding(geometry: StewartGeometry, pose) -> tuple[str, list]:
    """What an infeasible pose (6,) violates: the name of the most violated constraint (relative to
    the step that measures it, mm or 0.05°) and the legs (pairs of legs, 1-based) it is violated
    on."""
    m = margins(geometry, np.asarray(pose, dtype=float))
    scale = (LENGTH_STEP, LENGTH_STEP, ANGLE_STEP, ANGLE_STEP, LENGTH_STEP)
    worst = [float(np.min(g)) / s for g, s in zip(m.groups(), scale, strict=False)]
    k = int(np.argmin(worst))
    if worst[k] >= 0.0:
        raise InfeasibleError("the pose is feasible: nothing binds")
    which = np.nonzero(m.groups()[k] < 0.0)[0]
    legs = (
        [[LEG_PAIRS[i][0] + 1, LEG_PAIRS[i][1] + 1] for i in which]
        if k == 4
        else [int(i) + 1 for i in which]
    )
    return LIMIT_NAMES[k], legs


@dataclasses.dataclass(frozen=True)
class AxisRange:
    """First exit from home along one coordinate: signed excursions and what binds at each end."""

    lower: float  #: rad or m (≤ 0)
    upper: float  #: rad or m (≥ 0)
    lower_limit: str
    upper_limit: str
    lower_legs: list
    upper_legs: list

    def as_dict(self, axis: int) -> dict:
        scale = math.degrees(1.0) if axis < 3 else 1.0
        return {
            "lower": self.lower * scale,
            "upper": self.upper * scale,
            "lower_limit": self.lower_limit,
            "upper_limit": self.upper_limit,
            "lower_legs": self.lower_legs,
            "upper_legs": self.upper_legs,
        }


def scan_limits(geometry: StewartGeometry) -> np.ndarray:
    return np.array([*ANGLE_LIMITS, *(2.0 * geometry.leg_length_max,) * 3])


def axis_ranges(geometry: StewartGeometry) -> list[AxisRange]:
    """The first-exit range along each of ψ, φ, θ, X, Y, Z from home (module docstring)."""
    home = geometry.home
    if not feasible(geometry, home[None])[
        0
    ]:  # pragma: no cover (home is mid-stroke by construction)
        raise InfeasibleError(f"home is not feasible ({binding(geometry, home)[0]})")
    steps = np.array([ANGLE_STEP] * 3 + [LENGTH_STEP] * 3)
    limits = scan_limits(geometry)
    n_max = np.floor(limits / steps).astype(int)
    dirs = [(k, sgn) for k in range(6) for sgn in (-1.0, 1.0)]
    exit_step = dict.fromkeys(dirs)  # the first infeasible grid step
    start, block = 1, BLOCK
    while any(exit_step[d] is None and start <= n_max[d[0]] for d in dirs):
        todo = [d for d in dirs if exit_step[d] is None and start <= n_max[d[0]]]
        js = [np.arange(start, min(start + block, n_max[d[0]] + 1)) for d in todo]
        poses = np.concatenate(
            [_along(home, d, j * steps[d[0]]) for d, j in zip(todo, js, strict=False)]
        )
        ok = feasible(geometry, poses)
        at = 0
        for d, j in zip(todo, js, strict=False):
            bad = np.nonzero(~ok[at : at + len(j)])[0]
            at += len(j)
            if bad.size:
                exit_step[d] = int(j[bad[0]])
        start += block
        block *= 2
    return _refined(geometry, dirs, exit_step, steps, limits)


def _along(home, direction, excursions) -> np.ndarray:
    poses = np.tile(home, (len(excursions), 1))
    poses[:, direction[0]] += direction[1] * np.asarray(excursions)
    return poses


def _refined(geometry: StewartGeometry, dirs, exit_step, steps, limits) -> list[AxisRange]:
    """Bisect each bracket [last feasible, first infeasible] to step/2^10; name what binds."""
    live = [d for d in dirs if exit_step[d] is not None]
    lo = {d: (exit_step[d] - 1) * steps[d[0]] for d in live}
    hi = {d: exit_step[d] * steps[d[0]] for d in live}
    for _ in range(BISECTIONS if live else 0):
        mid = {d: 0.5 * (lo[d] + hi[d]) for d in live}
        ok = feasible(geometry, np.concatenate([_along(geometry.home, d, [mid[d]]) for d in live]))
        for flag, d in zip(ok, live, strict=False):
            (lo if flag else hi)[d] = mid[d]
    ends = {}
    for d in dirs:
        if exit_step[d] is None:
            ends[d] = (d[1] * limits[d[0]], "none within the scan", [])
        else:
            name, legs = binding(geometry, _along(geometry.home, d, [hi[d]])[0])
            ends[d] = (d[1] * lo[d], name, legs)
    return [
        AxisRange(
            ends[(k, -1.0)][0],
            ends[(k, 1.0)][0],
            ends[(k, -1.0)][1],
            ends[(k, 1.0)][1],
            ends[(k, -1.0)][2],
            ends[(k, 1.0)][2],
        )
        for k in range(6)
    ]


@dataclasses.dataclass(frozen=True)
class Volume:
    volume_m3: float
    cell: float  #: m
    cells: int  #: feasible cells connected to home's
    box: tuple  #: half-widths (X, Y, Z) of the final grid around home, m


def reachable_volume(
    geometry: StewartGeometry, ranges: list[AxisRange], cell: float = VOLUME_CELL
) -> Volume:
    """Volume of the poses at home's orientation connected to home (module docstring)."""
    half = np.array([1.5 * max(-r.lower, r.upper, 4 * cell) for r in ranges[3:]])
    while True:
        n = np.ceil(half / cell).astype(int)
        axes = [np.arange(-k, k + 1) * cell for k in n]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        poses = np.tile(geometry.home, (len(grid), 1))
        poses[:, 3:] += grid
        ok = feasible(geometry, poses).reshape(tuple(2 * n + 1))
        labels, _ = ndimage.label(ok)  # face connectivity
        mine = labels == labels[tuple(n)]
        if not (mine[[0, -1]].any() or mine[:, [0, -1]].any() or mine[:, :, [0, -1]].any()):
            cells = int(mine.sum())
            return Volume(cells * cell**3, cell, cells, tuple(float(h) for h in n * cell))
        half = 1.5 * half


def domain_of(geometry: StewartGeometry, ranges: list[AxisRange]) -> Domain:
    """The box of the single-axis ranges around home, as the tensegrity loop's Domain (rad, m)."""
    lower = geometry.home + np.array([r.lower for r in ranges])
    upper = geometry.home + np.array([r.upper for r in ranges])
    return Domain(lower, upper)


@dataclasses.dataclass
class StewartWorkspace:
    """What the Stewart's workspace measures; :meth:`as_json` is the report."""

    geometry: StewartGeometry
    ranges: list
    volume: Volume

    def as_json(self, command=None) -> dict:
        from ..provenance import provenance
        from .statics import leg_limits

        g = self.geometry
        scan = scan_limits(g)
        return {
            "base": "stewart",
            "ranges": {
                a: r.as_dict(k) for k, (a, r) in enumerate(zip(AXES, self.ranges, strict=False))
            },
            "geometry": g.as_dict(),
            "volume_m3": self.volume.volume_m3,
            "volume": dataclasses.asdict(self.volume),
            "limits": leg_limits(g).as_dict(),
            "settings": {
                "angle_step_deg": math.degrees(ANGLE_STEP),
                "length_step_m": LENGTH_STEP,
                "bisections": BISECTIONS,
                "volume_cell_m": self.volume.cell,
                "scan_limits": {
                    a: (math.degrees(v) if k < 3 else float(v))
                    for k, (a, v) in enumerate(zip(AXES, scan, strict=False))
                },
                "constraints": list(LIMIT_NAMES),
            },
            "design": g.design.as_dict(),
            "design_hash": g.design.digest(),
            "provenance": provenance(g.design, command),
        }


def stewart_workspace(design=None, *, cell: float = VOLUME_CELL) -> StewartWorkspace:
    """Ranges and volume of the Stewart platform of ``design``'s footprint (the paper's by
    default)."""
    g = StewartGeometry.of(design)
    ranges = axis_ranges(g)
    return StewartWorkspace(g, ranges, reachable_volume(g, ranges, cell))
