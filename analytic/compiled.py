"""Compiled fast path of the analytic model (numba, the optional ``perf`` extra).

The readable reference is :class:`analytic.dynamics.AnalyticModel` (Lagrange's equations with
the Christoffel symbols of M(q) = blockdiag(ΩᵀJΩ, M_t I)). This module computes the same
q̈ in the equivalent Newton–Euler form, written as scalar loops that numba compiles:

    ω = Ω q̇_rot,   J ω̇ = τ_b − ω × Jω,   q̈_rot = Ω⁻¹ (ω̇ − Ω̇ q̇_rot),
    M_t p̈ = Σ_n f_n − M_t g e3,        f_n = −T_n u_n,   τ_b = Σ_n s_n × (Rᵀ f_n),

with every cabin node at x_n = p + R s_n + o_n (``o_n`` = 0 for the rigid variant, the
Appendix A offsets fixed in e for the paper variant; only R s_n moves with a rotation, so
the generalised force Q_rot = Ωᵀ τ_b = −Σ T_n ∂l_n/∂q_rot either way). Since
Ωᵀ(Jω̇ + ω × Jω) is exactly the rotational block of M q̈ + C q̇ (kinetic energy ½ωᵀJω), the
two forms agree to round-off; ``tests/analytic/test_compiled.py`` pins them together on random
states. ``det Ω = cos φ``, so both are singular at φ = ±90° alike.

``rk4_steps`` advances y = [q, q̇] with the classical fixed-step Runge–Kutta method (the
same order as MuJoCo's RK4, so the analytic plant can be compared with it step for step).

Without numba (or with ``TENSEGRITY_MJ_NO_NUMBA=1``) :data:`AVAILABLE` is False and callers
use the numpy reference instead.
"""

from __future__ import annotations

import os

import numpy as np

from .kinematics import _BASE_IDX, _CAB_IDX, _NODE, BARS, base_nodes, cabin_body_points

try:
    if os.environ.get("TENSEGRITY_MJ_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by TENSEGRITY_MJ_NO_NUMBA")
    import numba
except ImportError:  # pragma: no cover - exercised where numba is missing
    numba = None  # type: ignore[assignment]

AVAILABLE = numba is not None  #: whether the compiled functions below exist

# Constants layout of ``pack`` (one float array): per tendon body point s (36), e-fixed
# offset o (36), base node b (36), then J1 J2 J3, M_t, g; then the bars (kinematics.BARS order):
# the base bars' end points (3 bars × 2 ends × 3), the cabin bars' body points s and offsets o
# (3 × 2 × 3 each).
_S, _O, _B, _J, _M, _G, _BASE_BARS, _BAR_S, _BAR_O, _N = (
    0,
    36,
    72,
    108,
    111,
    112,
    113,
    131,
    149,
    167,
)


def pack(design, variant: str = "rigid") -> np.ndarray:
    """The constants the kernels read for ``design`` and ``variant`` (a flat float64 array)."""
    s, o = cabin_body_points(design, variant)
    base = base_nodes(design)
    out = np.empty(_N)
    out[_S:_O] = s[_CAB_IDX].ravel()
    out[_O:_B] = o[_CAB_IDX].ravel()
    out[_B:_J] = base[_BASE_IDX].ravel()
    out[_J:_M] = design.inertia
    out[_M], out[_G] = design.mass, design.gravity
    ends = np.array(
        [[_NODE[a], _NODE[b]] for a, b in BARS]
    )  # node index of each bar's bottom and top
    out[_BASE_BARS:_BAR_S] = base[ends[:3]].ravel()
    out[_BAR_S:_BAR_O] = s[ends[3:] - 6].ravel()  # cabin nodes are 6..11 in NODE_NAMES
    out[_BAR_O:_N] = o[ends[3:] - 6].ravel()
    return out


def _rotation(q, rot):
    """R = R3(ψ) R1(φ) R2(θ) into rot (3×3); returns (cφ, sφ, cθ, sθ)."""
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    c3, s3 = np.cos(q[2]), np.sin(q[2])
    rot[0, 0] = c1 * c3 - s1 * s2 * s3
    rot[0, 1] = -s1 * c2
    rot[0, 2] = c1 * s3 + s1 * s2 * c3
    rot[1, 0] = s1 * c3 + c1 * s2 * s3
    rot[1, 1] = c1 * c2
    rot[1, 2] = s1 * s3 - c1 * s2 * c3
    rot[2, 0] = -c2 * s3
    rot[2, 1] = s2
    rot[2, 2] = c2 * c3
    return c2, s2, c3, s3


def _tendon_geometry(q, consts, rot, node, u, lengths):
    """Cabin-node offsets R s_n (node), unit vectors u_n (cabin node − base node) and lengths."""
    for n in range(12):
        sx, sy, sz = consts[_S + 3 * n], consts[_S + 3 * n + 1], consts[_S + 3 * n + 2]
        for i in range(3):
            node[n, i] = rot[i, 0] * sx + rot[i, 1] * sy + rot[i, 2] * sz
        rx = q[3] + node[n, 0] + consts[_O + 3 * n] - consts[_B + 3 * n]
        ry = q[4] + node[n, 1] + consts[_O + 3 * n + 1] - consts[_B + 3 * n + 1]
        rz = q[5] + node[n, 2] + consts[_O + 3 * n + 2] - consts[_B + 3 * n + 2]
        ln = np.sqrt(rx * rx + ry * ry + rz * rz)
        lengths[n] = ln
        u[n, 0], u[n, 1], u[n, 2] = rx / ln, ry / ln, rz / ln


def _body_lever(consts, rot, u, n):
    """s_n × (Rᵀ u_n): ∂l_n/∂θ_b, the length's gradient in body-frame rotation."""
    ux = rot[0, 0] * u[n, 0] + rot[1, 0] * u[n, 1] + rot[2, 0] * u[n, 2]
    uy = rot[0, 1] * u[n, 0] + rot[1, 1] * u[n, 1] + rot[2, 1] * u[n, 2]
    uz = rot[0, 2] * u[n, 0] + rot[1, 2] * u[n, 1] + rot[2, 2] * u[n, 2]
    sx, sy, sz = consts[_S + 3 * n], consts[_S + 3 * n + 1], consts[_S + 3 * n + 2]
    return sy * uz - sz * uy, sz * ux - sx * uz, sx * uy - sy * ux


def _qdd(q, qd, rest, rate, consts, out):
    """q̈ (6,) into ``out`` at (q, q̇) with rest lengths and spring rates k/l_r held (pull-only)."""
    rot = np.empty((3, 3))
    node = np.empty((12, 3))
    u = np.empty((12, 3))
    lengths = np.empty(12)
    cp, sp, ct, st = _rotation(q, rot)
    _tendon_geometry(q, consts, rot, node, u, lengths)
    fx, fy, fz, tx, ty, tz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for n in range(12):
        stretch = lengths[n] - rest[n]
        if stretch > 0.0:
            t = rate[n] * stretch
            fx -= t * u[n, 0]
            fy -= t * u[n, 1]
            fz -= t * u[n, 2]
            a, b, c = _body_lever(consts, rot, u, n)
            tx -= t * a
            ty -= t * b
            tz -= t * c
    j1, j2, j3 = consts[_J], consts[_J + 1], consts[_J + 2]
    psid, phid, thd = qd[0], qd[1], qd[2]
    w1 = -cp * st * psid + ct * phid  # ω = Ω q̇_rot
    w2 = sp * psid + thd
    w3 = cp * ct * psid + st * phid
    a1 = (tx - (j3 - j2) * w2 * w3) / j1  # ω̇ = J⁻¹(τ_b − ω × Jω)
    a2 = (ty - (j1 - j3) * w3 * w1) / j2
    a3 = (tz - (j2 - j1) * w1 * w2) / j3
    b1 = a1 - ((sp * st * phid - cp * ct * thd) * psid - st * thd * phid)  # ω̇ − Ω̇ q̇_rot
    b2 = a2 - cp * phid * psid
    b3 = a3 - ((-sp * ct * phid - cp * st * thd) * psid + ct * thd * phid)
    x1 = (ct * b3 - st * b1) / cp  # Ω⁻¹ in closed form (det Ω = cos φ)
    out[0] = x1
    out[1] = st * b3 + ct * b1
    out[2] = b2 - sp * x1
    m = consts[_M]
    out[3], out[4], out[5] = fx / m, fy / m, fz / m - consts[_G]


def _rk4_steps(y, dt, n_steps, rest, rate, consts):
    """Advance y = [q, q̇] (12,) in place by ``n_steps`` classical RK4 steps of ``dt``."""
    k = np.empty((4, 12))
    tmp = np.empty(12)
    acc = np.empty(6)
    for _ in range(n_steps):
        for stage in range(4):
            if stage == 0:
                for i in range(12):
                    tmp[i] = y[i]
            else:
                h = dt if stage == 3 else 0.5 * dt
                for i in range(12):
                    tmp[i] = y[i] + h * k[stage - 1, i]
            _qdd(tmp[:6], tmp[6:], rest, rate, consts, acc)
            for i in range(6):
                k[stage, i] = tmp[6 + i]
                k[stage, 6 + i] = acc[i]
        for i in range(12):
            y[i] += dt / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return y


def _kinematics(q, consts, lengths, jac, bars):
    """Tendon lengths (12), A = ∂l/∂q (6×12) and the bar end points (6 bars × (bottom, top) × 3)
    in e.

    Rotation rows A[:3, n] = Ωᵀ (s_n × Rᵀ u_n) (δx = R(δθ_b × s), δθ_b = Ω δq_rot),
    translation rows A[3:, n] = u_n. Bars in :data:`analytic.kinematics.BARS` order: the
    base bars fixed, the cabin bars' ends at p + R s + o.
    """
    rot = np.empty((3, 3))
    node = np.empty((12, 3))
    u = np.empty((12, 3))
    cp, sp, ct, st = _rotation(q, rot)
    _tendon_geometry(q, consts, rot, node, u, lengths)
    for n in range(12):
        a, b, c = _body_lever(consts, rot, u, n)
        jac[0, n] = -cp * st * a + sp * b + cp * ct * c
        jac[1, n] = ct * a + st * c
        jac[2, n] = b
        for i in range(3):
            jac[3 + i, n] = u[n, i]
    for k in range(18):
        bars[k // 6, (k // 3) % 2, k % 3] = consts[_BASE_BARS + k]
    for k in range(6):  # cabin bar 3 + k // 2, end k % 2
        sx, sy, sz = consts[_BAR_S + 3 * k], consts[_BAR_S + 3 * k + 1], consts[_BAR_S + 3 * k + 2]
        for i in range(3):
            rs = rot[i, 0] * sx + rot[i, 1] * sy + rot[i, 2] * sz
            bars[3 + k // 2, k % 2, i] = q[3 + i] + rs + consts[_BAR_O + 3 * k + i]


def _lengths(q, consts, lengths):
    """Tendon lengths (12,) into ``lengths`` and returned (the slack events of the reference)."""
    rot = np.empty((3, 3))
    node = np.empty((12, 3))
    u = np.empty((12, 3))
    _rotation(q, rot)
    _tendon_geometry(q, consts, rot, node, u, lengths)
    return lengths


if numba is not None:
    _jit = numba.njit(cache=True, error_model="numpy")
    _rotation = _jit(_rotation)
    _tendon_geometry = _jit(_tendon_geometry)
    _body_lever = _jit(_body_lever)
    _qdd = _jit(_qdd)
    _rk4_steps = _jit(_rk4_steps)
    _kinematics = _jit(_kinematics)
    _lengths = _jit(_lengths)

    @_jit
    def _rhs(y, rest, rate, consts, out):
        for i in range(6):
            out[i] = y[6 + i]
        _qdd(y[:6], y[6:], rest, rate, consts, out[6:])
        return out

    #: public names of the compiled functions (see their docstrings above)
    qdd, rk4_steps, kinematics, lengths, rhs = _qdd, _rk4_steps, _kinematics, _lengths, _rhs
