"""Node positions, tendon lengths and their first and second derivatives, in closed form.

Coordinates (paper eq 1): ``q = [ψ, φ, θ, X, Y, Z]`` (rad, m). ``ψ, φ, θ`` are 3-1-2 Euler
angles of the cabin frame s relative to the inertial frame e, ``R = R3(ψ) R1(φ) R2(θ)``
(active rotations, ``x_e = p + R x_s``), and ``p = [X, Y, Z]`` is the cabin mass centre
(the centre of triangle B12 B22 B32) in e.

Geometry (docs/conventions.md; reproduces Appendix A):

* e: origin at the centre of the base triangle A11 A21 A31, e3 up, e1 ∥ A11→A31.
  ``ρ = b/√3``, ``φ_i = (210°, 90°, 330°)``, ``A_i1 = ρ(cos φ_i, sin φ_i, 0)``.
* base bars: ``B_i1 = A_i1 + l(sinδ cos β_i, sinδ sin β_i, cosδ)``, ``β_i = φ_i + 150° + α``.
* cabin frame s: ``B_i2 = ρ(cos φ_i, sin φ_i, 0)`` in s.
* ``variant='rigid'`` (a rigid cabin, what MuJoCo simulates):
  ``A_i2 = B_i2 + l(sinδ cos β_i, sinδ sin β_i, −cosδ)`` in s, so it rotates with the cabin.
* ``variant='paper'`` (Appendix A exactly):
  ``A_i2 = p + R B_i2 + l(sinδ cos γ_i, sinδ sin γ_i, −cosδ)`` with the offset expressed in e,
  ``γ_i = φ_i + 90° + α``, whatever the rotation. At ψ = 300°, φ = θ = 0 the two variants coincide
  (β_i − 60° = γ_i).

Tendons (paper numbering, index n−1 here): 1 A12B21, 2 A12B11, 3 A22B21, 4 A22B31,
5 A32B11, 6 A32B31 (saddles); 7 A11A32, 8 A21A12, 9 A31A22, 10 B11B12, 11 B21B22,
12 B31B32 (diagonals). Every tendon joins one cabin node to one base node; the tendon
vector is ``r_n = (cabin node) − (base node)``.

Everything here is vectorised: ``q`` may have any leading shape ``(..., 6)``; outputs get
the same leading shape. Pure numpy (no trig-table shortcuts), so complex ``q`` works for
:func:`tendon_lengths` (complex-step differentiation in the tests).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import AnalyticError

VARIANTS = ("rigid", "paper")

#: Node names, index order used by :func:`node_positions`.
NODE_NAMES = ("A11", "A21", "A31", "B11", "B21", "B31", "A12", "A22", "A32", "B12", "B22", "B32")
_NODE = {name: i for i, name in enumerate(NODE_NAMES)}

#: Tendons 1..12 as (cabin node, base node), paper numbering (Appendix A).
TENDONS = (
    ("A12", "B21"),
    ("A12", "B11"),
    ("A22", "B21"),
    ("A22", "B31"),
    ("A32", "B11"),
    ("A32", "B31"),
    ("A32", "A11"),
    ("A12", "A21"),
    ("A22", "A31"),
    ("B12", "B11"),
    ("B22", "B21"),
    ("B32", "B31"),
)
#: Human-readable labels in the paper's order of the two end points.
TENDON_LABELS = (
    "A12B21",
    "A12B11",
    "A22B21",
    "A22B31",
    "A32B11",
    "A32B31",
    "A11A32",
    "A21A12",
    "A31A22",
    "B11B12",
    "B21B22",
    "B31B32",
)
SADDLES = tuple(range(6))  #: 0-based indices of tendons 1–6
DIAGONALS = tuple(range(6, 12))  #: 0-based indices of tendons 7–12

#: Bars as (bottom node, top node): base A_i1B_i1 then cabin A_i2B_i2.
BARS = (
    ("A11", "B11"),
    ("A21", "B21"),
    ("A31", "B31"),
    ("A12", "B12"),
    ("A22", "B22"),
    ("A32", "B32"),
)
BAR_LABELS = tuple(a + b for a, b in BARS)

_PHI = np.radians([210.0, 90.0, 330.0])

_CAB_IDX = np.array([_NODE[c] - 6 for c, _ in TENDONS])  # index into the 6 cabin nodes
_BASE_IDX = np.array([_NODE[b] for _, b in TENDONS])  # index into the 6 base nodes (0..5)


def check_variant(variant: str) -> str:
    if variant not in VARIANTS:
        raise AnalyticError(f"variant must be one of {VARIANTS}, got {variant!r}")
    return variant


def check_q(q, name: str = "q") -> np.ndarray:
    """``q`` as a float array of shape (..., 6); raises AnalyticError on bad shape or non-finite."""
    arr = np.asarray(q)
    if arr.dtype.kind not in "fiuc":
        raise AnalyticError(f"{name} must be numeric, got dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[-1] != 6:
        raise AnalyticError(
            f"{name} must have shape (..., 6) = [psi, phi, theta, X, Y, Z], got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise AnalyticError(f"{name} must be finite, got non-finite entries")
    return arr if arr.dtype.kind in "fc" else arr.astype(float)


# ---------------------------------------------------------------------------- geometry
def base_nodes(design) -> np.ndarray:
    """(6, 3): A11, A21, A31, B11, B21, B31 in e (m)."""
    rho = design.base_side / math.sqrt(3.0)
    l, a, d = design.bar_length, design.alpha, design.delta
    A = rho * np.stack([np.cos(_PHI), np.sin(_PHI), np.zeros(3)], axis=1)
    beta = _PHI + math.radians(150.0) + a
    B = A + l * np.stack(
        [math.sin(d) * np.cos(beta), math.sin(d) * np.sin(beta), np.full(3, math.cos(d))], axis=1
    )
    return np.concatenate([A, B], axis=0)


def cabin_body_points(design, variant: str) -> tuple[np.ndarray, np.ndarray]:
    """Cabin nodes A12, A22, A32, B12, B22, B32 as ``x_e = p + R s + o``.

    Returns ``(s, o)``, both (6, 3): ``s`` are body-fixed points (in s), ``o`` offsets fixed in e
    (zero for the rigid variant; the Appendix A bar offsets of A_i2 for the paper variant).
    """
    check_variant(variant)
    rho = design.base_side / math.sqrt(3.0)
    l, a, d = design.bar_length, design.alpha, design.delta
    Bs = rho * np.stack([np.cos(_PHI), np.sin(_PHI), np.zeros(3)], axis=1)
    o = np.zeros((6, 3))
    if variant == "rigid":
        beta = _PHI + math.radians(150.0) + a
        off = l * np.stack(
            [math.sin(d) * np.cos(beta), math.sin(d) * np.sin(beta), np.full(3, -math.cos(d))],
            axis=1,
        )
        s = np.concatenate([Bs + off, Bs], axis=0)
    else:
        gamma = _PHI + math.radians(90.0) + a
        o[:3] = l * np.stack(
            [math.sin(d) * np.cos(gamma), math.sin(d) * np.sin(gamma), np.full(3, -math.cos(d))],
            axis=1,
        )
        s = np.concatenate([Bs, Bs], axis=0)
    return s, o


# ---------------------------------------------------------------------------- rotations
def _mat(c, s, one, idx):
    """3×3 matrices (..., 3, 3) for an elementary rotation pattern; ``idx`` = positions of
    (c, −s, s, c) and of the axis entry (value ``one``)."""
    out = np.zeros(np.shape(c) + (3, 3), dtype=np.result_type(c, s))
    (i0, j0), (i1, j1), (i2, j2), (i3, j3), (ia, ja) = idx
    out[..., i0, j0] = c
    out[..., i1, j1] = -s
    out[..., i2, j2] = s
    out[..., i3, j3] = c
    if one:
        out[..., ia, ja] = one
    return out


_IDX = (  # R3 (about e3), R1 (about e1), R2 (about e2): positions of c, −s, s, c, axis
    ((0, 0), (0, 1), (1, 0), (1, 1), (2, 2)),
    ((1, 1), (1, 2), (2, 1), (2, 2), (0, 0)),
    ((0, 0), (2, 0), (0, 2), (2, 2), (1, 1)),
)


def _factors(q, order: int):
    """Factor matrices of R = R3(ψ) R1(φ) R2(θ) and their derivatives up to ``order``.

    Entry k is [F, F', F''] for angle k. With c = cos x, s = sin x: F' has the pattern of F
    with (c, s) → (−s, c) and the axis entry 0; F'' = −(F with the axis entry 0).
    """
    out = []
    for k in range(3):
        x = q[..., k]
        c, s = np.cos(x), np.sin(x)
        F = [_mat(c, s, 1.0, _IDX[k])]
        if order >= 1:
            F.append(_mat(-s, c, 0.0, _IDX[k]))
        if order >= 2:
            F.append(_mat(-c, -s, 0.0, _IDX[k]))
        out.append(F)
    return out


def rotation(q, order: int = 0):
    """R(q) and, for order ≥ 1, dR/dq_k (k = ψ, φ, θ), for order 2 also d²R/dq_k dq_m.

    Shapes: R (..., 3, 3); dR (..., 3, 3, 3) with the derivative index first after the
    leading axes; d2R (..., 3, 3, 3, 3).
    """
    f = _factors(q, order)
    R = f[0][0] @ f[1][0] @ f[2][0]
    if order == 0:
        return R
    lead = q.shape[:-1]
    dR = np.empty(lead + (3, 3, 3), dtype=R.dtype)
    for k in range(3):
        mats = [f[j][1 if j == k else 0] for j in range(3)]
        dR[..., k, :, :] = mats[0] @ mats[1] @ mats[2]
    if order == 1:
        return R, dR
    d2R = np.empty(lead + (3, 3, 3, 3), dtype=R.dtype)
    for k in range(3):
        for m in range(3):
            mats = [f[j][(j == k) + (j == m)] for j in range(3)]
            d2R[..., k, m, :, :] = mats[0] @ mats[1] @ mats[2]
    return R, dR, d2R


# ---------------------------------------------------------------------------- kinematics
class Kinematics:
    """Closed-form kinematics of one design and variant (vectorised over q)."""

    def __init__(self, design, variant: str = "rigid"):
        self.design = design
        self.variant = check_variant(variant)
        self.base = base_nodes(design)  # (6, 3)
        self.s, self.o = cabin_body_points(design, variant)  # (6, 3) each
        # per tendon: body point, e-fixed offset, base point
        self._ts = self.s[_CAB_IDX]  # (12, 3)
        self._to = self.o[_CAB_IDX]
        self._tb = self.base[_BASE_IDX]

    # positions ------------------------------------------------------------------------
    def cabin_nodes(self, q) -> np.ndarray:
        """(..., 6, 3): A12, A22, A32, B12, B22, B32 in e."""
        q = check_q(q)
        R = rotation(q)
        return q[..., None, 3:] + np.einsum("...ij,nj->...ni", R, self.s) + self.o

    def node_positions(self, q) -> np.ndarray:
        """(..., 12, 3) in :data:`NODE_NAMES` order."""
        q = check_q(q)
        cab = self.cabin_nodes(q)
        base = np.broadcast_to(self.base, cab.shape).astype(cab.dtype)
        return np.concatenate([base, cab], axis=-2)

    def tendon_vectors(self, q) -> np.ndarray:
        """(..., 12, 3): r_n = cabin node − base node."""
        q = check_q(q)
        R = rotation(q)
        return q[..., None, 3:] + np.einsum("...ij,nj->...ni", R, self._ts) + self._to - self._tb

    def tendon_lengths(self, q) -> np.ndarray:
        """(..., 12) tendon lengths l_n(q) (m). Works for complex q (complex step)."""
        r = self.tendon_vectors(q)
        return np.sqrt(np.sum(r * r, axis=-1))

    def bar_endpoints(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Bottom (A) and top (B) end points of the 6 bars (..., 6, 3), :data:`BARS` order."""
        nodes = self.node_positions(q)
        a_idx = [_NODE[a] for a, _ in BARS]
        b_idx = [_NODE[b] for _, b in BARS]
        return nodes[..., a_idx, :], nodes[..., b_idx, :]

    # derivatives ----------------------------------------------------------------------
    def _dr(self, q, order: int):
        """r (..., 12, 3), dr/dq (..., 6, 12, 3) and optionally d²r/dq_rot² (..., 3, 3, 12, 3)."""
        rot = rotation(q, order=order)
        R, dR = rot[0], rot[1]
        r = q[..., None, 3:] + np.einsum("...ij,nj->...ni", R, self._ts) + self._to - self._tb
        lead = q.shape[:-1]
        dr = np.zeros(lead + (6, 12, 3), dtype=r.dtype)
        dr[..., :3, :, :] = np.einsum("...kij,nj->...kni", dR, self._ts)
        for m in range(3):
            dr[..., 3 + m, :, m] = 1.0
        if order == 1:
            return r, dr
        d2r = np.einsum("...kmij,nj->...kmni", rot[2], self._ts)
        return r, dr, d2r

    def jacobian(self, q) -> np.ndarray:
        """A(q) (..., 6, 12) with A_mn = ∂l_n/∂q_m (chain rule: A_mn = (r_n/l_n)·∂r_n/∂q_m)."""
        return self.lengths_and_jacobian(q)[1]

    def lengths_and_jacobian(self, q):
        """(l (..., 12), A (..., 6, 12)). Rotation rows: u_n·(∂R/∂q_k s_n); translation rows:
        u_n."""
        q = check_q(q)
        R, dR = rotation(q, order=1)
        r = q[..., None, 3:] + np.einsum("...ij,nj->...ni", R, self._ts) + self._to - self._tb
        ln = np.sqrt(np.sum(r * r, axis=-1))
        u = r / ln[..., None]
        A = np.empty(q.shape[:-1] + (6, 12), dtype=u.dtype)
        dRs = dR @ self._ts.T  # (..., 3, 3, 12): ∂R/∂q_k s_n
        A[..., :3, :] = np.einsum("...ni,...kin->...kn", u, dRs)
        A[..., 3:, :] = np.swapaxes(u, -1, -2)
        return ln, A

    def length_hessians(self, q):
        """l (..., 12), A (..., 6, 12) and H (..., 12, 6, 6) with H_n = ∂²l_n/∂q∂q.

        ∂²l = (∂rᵀ∂r + rᵀ∂²r − ∂l ∂lᵀ)/l; ∂²r is non-zero only in the rotation block.
        """
        q = check_q(q)
        r, dr, d2r = self._dr(q, 2)
        ln = np.sqrt(np.sum(r * r, axis=-1))
        u = r / ln[..., None]
        A = np.einsum("...ni,...mni->...mn", u, dr)
        H = np.einsum("...mni,...kni->...nmk", dr, dr)
        H[..., :, :3, :3] += np.einsum("...ni,...kmni->...nkm", r, d2r)
        H -= np.einsum("...mn,...kn->...nmk", A, A)
        H /= ln[..., None, None]
        return ln, A, H
