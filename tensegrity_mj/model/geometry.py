"""Geometry of the rigid two-stage structure (what MuJoCo simulates).

Conventions (docs/conventions.md): inertial frame e at the centre of the base triangle A11A21A31,
e3 up, e1 ∥ A11→A31. With R = b/√3 and φ_i = (210°, 90°, 330°), A_i1 = R(cos φ_i, sin φ_i, 0)
and B_i1 = A_i1 + l u_i, u_i = (sin δ cos β_i, sin δ sin β_i, cos δ), β_i = φ_i + 150° + α
(α, α+240°, α+120°). The cabin frame s sits at the centre of B12B22B32 with s1 ∥ B12→B32:
B_i2 = R(cos φ_i, sin φ_i, 0) and A_i2 = B_i2 + l (sin δ cos β_i, sin δ sin β_i, −cos δ), in s.

The analytic model (``analytic/``) computes all of this again in its own code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .rotations import euler312_to_matrix

STAGE_ANGLES = np.radians([210.0, 90.0, 330.0])  #: φ_i of the triangle vertices
BASE_NODES = ("A11", "A21", "A31", "B11", "B21", "B31")  #: nodes fixed to the base (frame e)
CABIN_NODES = ("B12", "B22", "B32", "A12", "A22", "A32")  #: nodes fixed to the cabin (frame s)
BARS = (
    ("A11", "B11"),
    ("A21", "B21"),
    ("A31", "B31"),
    ("A12", "B12"),
    ("A22", "B22"),
    ("A32", "B32"),
)
BAR_NAMES = tuple(f"A{n[0][1:]}B{n[1][1:]}" for n in BARS)  #: 'A11B11', … as the paper writes bars
#: the pilot's head in the cabin frame s (m): 1 m above the cabin's mass centre, where the flights
#: measure what the pilot feels and where the model's site ``pilot_head`` carries MuJoCo's
#: accelerometer and gyro
PILOT_HEAD = (0.0, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Tendon:
    number: int  #: paper numbering 1..12 (Appendix A)
    nodes: tuple[str, str]  #: (first node, second node) as the paper writes it
    kind: str  #: 'saddle' or 'diagonal'
    group: str  #: 'S1' (B_i1A_i2), 'S2' (B11A32, B21A12, B31A22), 'D1' (A_i1A_j2), 'D2' (B_i1B_j2)

    @property
    def name(self) -> str:
        return f"t{self.number}"


#: The 12 tendons in the paper's numbering (Appendix A).
TENDONS = (
    Tendon(1, ("A12", "B21"), "saddle", "S2"),
    Tendon(2, ("A12", "B11"), "saddle", "S1"),
    Tendon(3, ("A22", "B21"), "saddle", "S1"),
    Tendon(4, ("A22", "B31"), "saddle", "S2"),
    Tendon(5, ("A32", "B11"), "saddle", "S2"),
    Tendon(6, ("A32", "B31"), "saddle", "S1"),
    Tendon(7, ("A11", "A32"), "diagonal", "D1"),
    Tendon(8, ("A21", "A12"), "diagonal", "D1"),
    Tendon(9, ("A31", "A22"), "diagonal", "D1"),
    Tendon(10, ("B11", "B12"), "diagonal", "D2"),
    Tendon(11, ("B21", "B22"), "diagonal", "D2"),
    Tendon(12, ("B31", "B32"), "diagonal", "D2"),
)
SADDLES = tuple(t.number for t in TENDONS if t.kind == "saddle")


def _bar_direction(design, i: int, up: bool) -> np.ndarray:
    beta = STAGE_ANGLES[i] + math.radians(150.0) + design.alpha
    sd = math.sin(design.delta)
    return np.array(
        [sd * math.cos(beta), sd * math.sin(beta), (1.0 if up else -1.0) * math.cos(design.delta)]
    )


def _triangle(design) -> np.ndarray:
    r = design.base_side / math.sqrt(3.0)
    return np.column_stack([r * np.cos(STAGE_ANGLES), r * np.sin(STAGE_ANGLES), np.zeros(3)])


def base_nodes(design) -> dict[str, np.ndarray]:
    """Nodes of the base stage in the inertial frame e (m)."""
    tri = _triangle(design)
    out = {f"A{i + 1}1": tri[i] for i in range(3)}
    out.update(
        {
            f"B{i + 1}1": tri[i] + design.bar_length * _bar_direction(design, i, up=True)
            for i in range(3)
        }
    )
    return out


def cabin_nodes(design) -> dict[str, np.ndarray]:
    """Nodes of the cabin stage in the cabin frame s (m)."""
    tri = _triangle(design)
    out = {f"B{i + 1}2": tri[i] for i in range(3)}
    out.update(
        {
            f"A{i + 1}2": tri[i] + design.bar_length * _bar_direction(design, i, up=False)
            for i in range(3)
        }
    )
    return out


def world_nodes(design, q) -> dict[str, np.ndarray]:
    """All 12 nodes in e for the cabin at q = [ψ, φ, θ, X, Y, Z]."""
    rot = euler312_to_matrix(q[0], q[1], q[2])
    pos = np.asarray(q[3:6], dtype=float)
    out = base_nodes(design)
    out.update({name: pos + rot @ p for name, p in cabin_nodes(design).items()})
    return out


def tendon_lengths(design, q) -> np.ndarray:
    """Lengths of tendons 1..12 at q (rigid structure), m."""
    nodes = world_nodes(design, q)
    return np.array([np.linalg.norm(nodes[t.nodes[0]] - nodes[t.nodes[1]]) for t in TENDONS])


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Exact minimum distance between segments p0p1 and q0q1, batched over the leading axis.

    Minimises ‖p0 + s u − q0 − t v‖ over the box 0 ≤ s, t ≤ 1: the unconstrained stationary
    point clipped to the box, then each edge's best point (the optimum of a convex quadratic
    on a box lies at its interior stationary point or on an edge).
    """
    p0, p1, q0, q1 = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (p0, p1, q0, q1))
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", u, u)
    b = np.einsum("ij,ij->i", u, v)
    c = np.einsum("ij,ij->i", v, v)
    d = np.einsum("ij,ij->i", u, w)
    e = np.einsum("ij,ij->i", v, w)

    def dist(s, t):
        return np.linalg.norm(w + s[:, None] * u - t[:, None] * v, axis=1)

    den = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s_int = np.where(den > 1e-14 * a * c, (b * e - c * d) / den, 0.0)
        t_int = np.where(den > 1e-14 * a * c, (a * e - b * d) / den, 0.0)
    best = dist(np.clip(s_int, 0, 1), np.clip(t_int, 0, 1))
    for s_fixed in (0.0, 1.0):  # edges s = 0, 1: optimal t = (e + s b)/c clipped
        s = np.full_like(a, s_fixed)
        best = np.minimum(best, dist(s, np.clip((e + s * b) / c, 0, 1)))
    for t_fixed in (0.0, 1.0):  # edges t = 0, 1: optimal s = (t b − d)/a clipped
        t = np.full_like(a, t_fixed)
        best = np.minimum(best, dist(np.clip((t * b - d) / a, 0, 1), t))
    return best


def bar_distances(design, q) -> dict[tuple[str, str], float]:
    """Axis distance of every pair of bars (15 pairs) at q, m."""
    nodes = world_nodes(design, q)
    pairs = [(i, j) for i in range(6) for j in range(i + 1, 6)]
    seg = lambda idx, end: np.array([nodes[BARS[k][end]] for k in idx])  # noqa: E731
    d = segment_distances(
        seg([i for i, _ in pairs], 0),
        seg([i for i, _ in pairs], 1),
        seg([j for _, j in pairs], 0),
        seg([j for _, j in pairs], 1),
    )
    return {(BAR_NAMES[i], BAR_NAMES[j]): float(x) for (i, j), x in zip(pairs, d, strict=False)}


def closest_bar_pair_at(design, q) -> tuple[tuple[str, str], float]:
    """The closest pair of bars and its axis distance at q (or ``'prestress'`` for q0)."""
    if isinstance(q, str) and q == "prestress":
        q = design.prestress.q0
    dists = bar_distances(design, q)
    pair = min(dists, key=lambda p: dists[p])
    return pair, dists[pair]
