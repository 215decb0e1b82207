"""The closed loop's compiled fast path (numba): the whole run in one call, the plant advanced from
it.

One loop body with two plant back-ends. Each step of each cabin (cabins in parallel, each
with its own plant memory) does what the reference loop (the
:class:`~tensegrity_mj.loop.stepper.Stepper`) does through the Python interfaces:

1. **read** the plant — the only step that differs per back-end:

   * MuJoCo (:func:`step_row`): paper coordinates from MuJoCo's state
     (:mod:`tensegrity_mj.model.coordinates`: q with ψ unwrapped next to the previous ψ,
     q̇_rot = Ω⁻¹ω), A^a(q), the active columns of A = [(J_rot Ω)ᵀ; J_transᵀ], from MuJoCo's
     sparse ten_J, the bar end points from its sites;
   * analytic (:func:`analytic_row`): the state is q, q̇ itself; lengths, A and the bar end
     points from ``analytic.compiled.kinematics`` (what ``AnalyticPlant.read`` calls);

2. **control** (:func:`command_row`, shared): u of eq 41, T^a = A^a⁻¹(u0 − u) and
   ‖A^a‖₁‖A^a⁻¹‖₁ (one Gauss–Jordan inverse with partial pivoting), eq 38's rest lengths with
   T ≤ 0 clamped — :class:`~tensegrity_mj.control.RobustTracker` and
   :class:`~tensegrity_mj.control.TrackingController` — and one history row (q, q̇, q̈, rest
   lengths, lengths, T^a, u, cond, slack flags, bar ends, the least base-bar/cabin-bar axis
   distance);
3. **write** the 12 rest lengths and spring rates k/l_r and **advance** one period:

   * MuJoCo (:func:`fly_one`): into the model's ``tendon_lengthspring`` and
     ``tendon_stiffness``, then the step ``mj_step`` takes — mj_checkPos, mj_checkVel, then
     mj_forwardSkip from the position stage (the position stage only reads qpos and the
     model's geometry, which did not change since the last position stage; the velocity and
     acceleration stages compute the tendon forces with the new rest lengths), mj_checkAcc,
     the model's integrator — a divergence check on MuJoCo's own warning counters and the
     state, and mj_fwdPosition at the new state (the readings of the next row). So MuJoCo
     does per step exactly the work of one mj_step;
   * analytic (:func:`fly_analytic_one`): one ``analytic.compiled.rk4_steps`` step with them
     held (``AnalyticPlant.step`` with integrator "rk4"), a non-finite state a divergence.

The row's left-limit q̈ (the acceleration with the tendons of the period that just ended,
which the reference loop gets from ``Plant.acceleration()`` after each step):

* MuJoCo: from the acceleration with the new tendons, which the step computes anyway: only
  the tendon forces changed, so q̈_old = q̈_new − M⁻¹ Σ_t J_tᵀ (T_t,old − T_t,new)
  (mj_solveM on MuJoCo's factorized mass matrix), exact up to round-off;
* analytic: the model's q̈ (``analytic.compiled.qdd``) at the row's state with the old
  tendons, what ``AnalyticPlant.acceleration`` computes — the same function, so the same numbers.

MuJoCo's functions are called through their addresses in the loaded libmujoco (passed in at
run time, so the compiled code caches across processes); arrays are views of MuJoCo's memory
made from their addresses. The controller's arithmetic is that of the numpy reference in
another order (closed-form Ω⁻¹, explicit sums, Gauss–Jordan instead of LAPACK), so the two
agree to round-off; ``tests/test_fast_path.py`` and ``tests/test_fast_path_analytic.py`` pin
each piece to its numpy counterpart and whole runs to the reference loop.

numba caches the compiled functions per source file: the analytic back-end compiles
``analytic/compiled.py``'s functions into this file's cache, and numba does not notice an edit
there (nor one of :mod:`.layout`). After changing ``analytic/compiled.py`` or ``layout.py``, delete
this folder's ``__pycache__/kernels.*.nb*``.

numba is optional (``pip install 'tensegrity-mj[perf]'``); without it, or with the
environment variable ``TENSEGRITY_MJ_NO_NUMBA=1`` (read at import), :func:`enabled` is False
and the loop takes the reference path.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:
    if os.environ.get("TENSEGRITY_MJ_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by TENSEGRITY_MJ_NO_NUMBA")
    import numba
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    from analytic import compiled as analytic_compiled
except ImportError:  # pragma: no cover - exercised where numba is missing
    numba = None

from . import layout as ly

# the offsets of the flat arrays (:mod:`.layout`), as the kernels name them (numba freezes them)
Q, QD, QDD, REST, LEN, REQ, U, COND, SLACK, DIST = (
    ly.Q,
    ly.QD,
    ly.QDD,
    ly.REST,
    ly.LEN,
    ly.REQ,
    ly.U,
    ly.COND,
    ly.SLACK,
    ly.DIST,
)
FL, FQ, FB1, FB2, FB3, FEPS, FPSI0, FU0, FKA, FK, FN = (
    ly.FL,
    ly.FQ,
    ly.FB1,
    ly.FB2,
    ly.FB3,
    ly.FEPS,
    ly.FPSI0,
    ly.FU0,
    ly.FKA,
    ly.FK,
    ly.FN,
)
IACT, ISITE, IJ, AUG, SCRATCH = ly.IACT, ly.ISITE, ly.IJ, ly.AUG, ly.SCRATCH
WK_Q, WK_QD, WK_JT, WK_AUG, WK_U, WK_ETA, WK_TRIG = (
    ly.WK_Q,
    ly.WK_QD,
    ly.WK_JT,
    ly.WK_AUG,
    ly.WK_U,
    ly.WK_ETA,
    ly.WK_TRIG,
)
WK_DF, WK_DQ, WK_ACC, WK_OLD, WK_NEW, WK_LEN = (
    ly.WK_DF,
    ly.WK_DQ,
    ly.WK_ACC,
    ly.WK_OLD,
    ly.WK_NEW,
    ly.WK_LEN,
)
WK_SEG_U, WK_SEG_V, WK_KEPT, WK_BARS = ly.WK_SEG_U, ly.WK_SEG_V, ly.WK_KEPT, ly.WK_BARS
DONE, DIVERGED, SINGULAR = ly.DONE, ly.DIVERGED, ly.SINGULAR


#: whether callers may use the kernels (tests set it False to force the reference path)
ENABLED = numba is not None

# per-cabin addresses: model, data, then arrays of the data and the model
AM, AD, AQPOS, AQVEL, AQACC, ATENJ, ATENLEN, AXPOS, AWARN, ASPRING, ASTIFF, NADDR = range(12)
# MuJoCo functions by address: mj_checkPos, mj_checkVel, mj_forwardSkip, mj_checkAcc, mj_Euler,
# mj_RungeKutta, mj_implicit, mj_fwdPosition, mj_solveM
MUJOCO_FUNCTIONS = (
    "mj_checkPos",
    "mj_checkVel",
    "mj_forwardSkip",
    "mj_checkAcc",
    "mj_Euler",
    "mj_RungeKutta",
    "mj_implicit",
    "mj_fwdPosition",
    "mj_solveM",
)
(
    FN_CHECKPOS,
    FN_CHECKVEL,
    FN_FORWARDSKIP,
    FN_CHECKACC,
    FN_EULER,
    FN_RK4,
    FN_IMPLICIT,
    FN_FWDPOSITION,
    FN_SOLVEM,
    NFN,
) = range(10)
STAGE_POS = 1  #: mjtStage.mjSTAGE_POS
INT_EULER, INT_RK4, INT_IMPLICIT, INT_IMPLICITFAST = (
    0,
    1,
    2,
    3,
)  #: mjtIntegrator (tests/test_fast_path.py checks)
INTEGRATORS_STEPPED = (
    INT_EULER,
    INT_RK4,
    INT_IMPLICIT,
    INT_IMPLICITFAST,
)  #: those _integrate takes as mj_step does


def enabled() -> bool:
    return ENABLED and numba is not None


def pack_controller(controller, psi0: float) -> np.ndarray:
    """fpar: the paper controller's constants (and the MuJoCo back-end's ψ0), for the kernels."""
    trk = controller.tracker
    fp = np.empty(FN)
    fp[FL : FL + 36] = np.asarray(trk.Lambda, dtype=float).ravel()
    fp[FQ : FQ + 36] = np.asarray(trk.Q, dtype=float).ravel()
    fp[FB1], fp[FB2], fp[FB3], fp[FEPS], fp[FPSI0] = (
        trk.beta1,
        trk.beta2,
        trk.beta3,
        trk.epsilon,
        psi0,
    )
    fp[FU0 : FU0 + 6] = trk.u0
    fp[FKA : FKA + 6] = trk.k
    fp[FK : FK + 12] = controller.stiffness
    return fp


def pack_active(controller) -> np.ndarray:
    """ipar of the analytic back-end: the active tendons only (it reads no sites or sparse
    Jacobian)."""
    return np.asarray(controller.tracker.active_index).astype(np.int64)


def pack(controller, psi0: float, sites, model) -> tuple[np.ndarray, np.ndarray]:
    """(fpar, ipar) of the MuJoCo back-end: the controller's constants and the model's index
    maps."""
    ip = np.concatenate(
        [
            pack_active(controller),
            np.asarray(sites).ravel(),
            [model.ntendon],
            model.ten_J_rownnz,
            model.ten_J_rowadr,
            model.ten_J_colind,
        ]
    ).astype(np.int64)
    return pack_controller(controller, psi0), ip


if numba is not None:
    _jit = numba.njit(cache=True, nogil=True)

    # -- raw memory and MuJoCo calls by address ----------------------------------------------
    def _pointer_to(nbtype):
        """An intrinsic turning a run-time address (uint64) into a pointer to ``nbtype`` (for
        numba.carray)."""

        def typer(typingctx, addr):
            sig = types.CPointer(nbtype)(types.uint64)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(types.CPointer(nbtype)))

            return sig, codegen

        return intrinsic(typer)

    _f64_ptr, _i32_ptr = _pointer_to(types.float64), _pointer_to(types.int32)

    def _caller(n_int: int):
        """An intrinsic calling ``void f(const mjModel*, mjData*, int × n_int)`` at a run-time
        address."""

        def typer(typingctx, fn, m, d, *ints):
            sig = types.void(types.uint64, types.uint64, types.uint64, *([types.int64] * n_int))

            def codegen(context, builder, signature, args):
                vp = ir.IntType(8).as_pointer()
                i32 = ir.IntType(32)
                fnty = ir.FunctionType(ir.VoidType(), [vp, vp] + [i32] * n_int)
                f = builder.inttoptr(args[0], fnty.as_pointer())
                rest = [builder.trunc(a, i32) for a in args[3:]]
                builder.call(
                    f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp), *rest]
                )
                return context.get_dummy_value()

            return sig, codegen

        return typer

    def _md(typingctx, fn, m, d):
        return _caller(0)(typingctx, fn, m, d)

    def _mdi(typingctx, fn, m, d, a):
        return _caller(1)(typingctx, fn, m, d, a)

    def _mdii(typingctx, fn, m, d, a, b):
        return _caller(2)(typingctx, fn, m, d, a, b)

    _call_md, _call_mdi, _call_mdii = intrinsic(_md), intrinsic(_mdi), intrinsic(_mdii)

    @intrinsic
    def _call_solve(typingctx, fn, m, d, x, y, n):
        """mj_solveM(m, d, x, y, n): x = M⁻¹y for n vectors, at run-time addresses."""
        sig = types.void(
            types.uint64, types.uint64, types.uint64, types.uint64, types.uint64, types.int64
        )

        def codegen(context, builder, signature, args):
            vp, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
            dp = ir.DoubleType().as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [vp, vp, dp, dp, i32])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(
                f,
                [
                    builder.inttoptr(args[1], vp),
                    builder.inttoptr(args[2], vp),
                    builder.inttoptr(args[3], dp),
                    builder.inttoptr(args[4], dp),
                    builder.trunc(args[5], i32),
                ],
            )
            return context.get_dummy_value()

        return sig, codegen

    # -- the maths of one step (each mirrors a numpy function; tests pin them together) ------
    @_jit
    def paper_state(qpos, qvel, psi0, psi_ref, q, qd):
        """coordinates.paper_state: q, q̇ into ``q``, ``qd``; returns (cos φ, sin φ, cos θ, sin
        θ)."""
        twopi = 2.0 * math.pi
        w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
        nrm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / nrm, x / nrm, y / nrm, z / nrm
        phi = math.asin(min(max(2.0 * (y * z + x * w), -1.0), 1.0))
        psi = math.atan2(-(2.0 * (x * y - z * w)), 1.0 - 2.0 * (x * x + z * z))
        theta = math.atan2(-(2.0 * (x * z - y * w)), 1.0 - 2.0 * (x * x + y * y))
        psi += twopi * np.rint((psi0 - psi) / twopi)
        psi += twopi * np.rint((psi_ref - psi) / twopi)
        cp, ct, sp, st = math.cos(phi), math.cos(theta), math.sin(phi), math.sin(theta)
        w0, w1, w2 = qvel[3], qvel[4], qvel[5]
        psid = (ct * w2 - st * w0) / cp
        q[0], q[1], q[2] = psi, phi, theta
        qd[0], qd[1], qd[2] = psid, ct * w0 + st * w2, w1 - sp * psid
        for j in range(3):
            q[3 + j] = qpos[j]
            qd[3 + j] = qvel[j]
        return cp, sp, ct, st

    @_jit
    def paper_acceleration(qacc, qd, cp, sp, ct, st, out):
        """coordinates.paper_acceleration: q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot) into ``out``."""
        psid, phid, thetad = qd[0], qd[1], qd[2]
        r0 = qacc[3] - ((sp * st * phid - cp * ct * thetad) * psid - st * thetad * phid)
        r1 = qacc[4] - cp * phid * psid
        r2 = qacc[5] - ((-sp * ct * phid - cp * st * thetad) * psid + ct * thetad * phid)
        psidd = (ct * r2 - st * r0) / cp
        out[0], out[1], out[2] = psidd, ct * r0 + st * r2, r1 - sp * psidd
        for j in range(3):
            out[3 + j] = qacc[j]

    @_jit
    def active_matrix(tenj, ip, cp, sp, ct, st, aug, jt):
        """[A^a | I] (6×12 row-major) from MuJoCo's sparse ten_J (coordinates.paper_jacobian)."""
        aug[:] = 0.0
        nt = ip[IJ]
        for c in range(6):
            t = ip[IACT + c]
            jt[:] = 0.0
            adr = ip[IJ + 1 + nt + t]
            for e in range(adr, adr + ip[IJ + 1 + t]):
                jt[ip[IJ + 1 + 2 * nt + e]] = tenj[e]
            aug[0 * 12 + c] = jt[3] * (-cp * st) + jt[4] * sp + jt[5] * (cp * ct)
            aug[1 * 12 + c] = jt[3] * ct + jt[5] * st
            aug[2 * 12 + c] = jt[4]
            for m in range(3):
                aug[(3 + m) * 12 + c] = jt[m]
            aug[c * 12 + 6 + c] = 1.0

    @_jit
    def control_law(q, qd, des, fp, u, eta):
        """RobustTracker.control: u of eq 41 into ``u`` (``des`` = [q^d, q̇^d, q̈^d])."""
        rho_nd = rho_qd = rho_nu = eta_n = 0.0
        for r in range(6):
            lq = 0.0
            lqd = 0.0
            for c in range(6):
                lq += fp[FL + r * 6 + c] * (q[c] - des[c])
                lqd += fp[FL + r * 6 + c] * (qd[c] - des[6 + c])
            nu = des[6 + r] - lq
            nu_dot = des[12 + r] - lqd
            e = (qd[r] - des[6 + r]) + lq
            eta[r] = e
            rho_nd += nu_dot * nu_dot
            rho_qd += qd[r] * qd[r]
            rho_nu += nu * nu
            eta_n += e * e
        rho = (
            fp[FB1] * math.sqrt(rho_nd) + fp[FB2] * math.sqrt(rho_qd) * math.sqrt(rho_nu) + fp[FB3]
        )
        gain = rho * rho / (rho * math.sqrt(eta_n) + fp[FEPS])
        for r in range(6):
            qe = 0.0
            for c in range(6):
                qe += fp[FQ + r * 6 + c] * eta[c]
            u[r] = -qe - gain * eta[r]

    @_jit
    def norm1(aug, col0):
        """1-norm (largest column sum) of the 6×6 block of ``aug`` starting at column ``col0``."""
        out = 0.0
        for c in range(6):
            s = 0.0
            for r in range(6):
                s += abs(aug[r * 12 + col0 + c])
            out = max(out, s)
        return out

    @_jit
    def invert(aug):
        """Gauss–Jordan with partial pivoting on [A | I] → [I | A⁻¹]; False if A is singular."""
        for c in range(6):
            p = c
            best = abs(aug[c * 12 + c])
            for r in range(c + 1, 6):
                v = abs(aug[r * 12 + c])
                if v > best:
                    best, p = v, r
            if best == 0.0 or not math.isfinite(best):
                return False
            if p != c:
                for j in range(12):
                    aug[c * 12 + j], aug[p * 12 + j] = aug[p * 12 + j], aug[c * 12 + j]
            rpiv = 1.0 / aug[c * 12 + c]
            for j in range(c, 12):  # left of c the pivot row is zero already
                aug[c * 12 + j] *= rpiv
            for r in range(6):
                if r != c:
                    f = aug[r * 12 + c]
                    if f != 0.0:
                        for j in range(c, 12):
                            aug[r * 12 + j] -= f * aug[c * 12 + j]
        return True

    @_jit
    def _segment_point_distance(p0, u, q0, v, s, t):
        d2 = 0.0
        for c in range(3):
            x = (p0[c] + s * u[c]) - (q0[c] + t * v[c])
            d2 += x * x
        return math.sqrt(d2)

    @_jit
    def segment_distance(p0, p1, q0, q1, u, v):
        """geometry.segment_distances for one pair: min over the box 0 ≤ s, t ≤ 1 of ‖p0 + s u − q0
        − t v‖.

        The unconstrained stationary point clipped to the box, then each edge's best point (the
        optimum of a convex quadratic on a box is its interior stationary point or on an edge).
        """
        a = b = c_ = d = e = 0.0
        for k in range(3):
            u[k] = p1[k] - p0[k]
            v[k] = q1[k] - q0[k]
            w = p0[k] - q0[k]
            a += u[k] * u[k]
            b += u[k] * v[k]
            c_ += v[k] * v[k]
            d += u[k] * w
            e += v[k] * w
        den = a * c_ - b * b
        s_int = (b * e - c_ * d) / den if den > 1e-14 * a * c_ else 0.0
        t_int = (a * e - b * d) / den if den > 1e-14 * a * c_ else 0.0
        best = _segment_point_distance(
            p0, u, q0, v, min(max(s_int, 0.0), 1.0), min(max(t_int, 0.0), 1.0)
        )
        for s in (0.0, 1.0):  # edges s = 0, 1: optimal t = (e + s b)/c clipped
            best = min(
                best, _segment_point_distance(p0, u, q0, v, s, min(max((e + s * b) / c_, 0.0), 1.0))
            )
        for tt in (0.0, 1.0):  # edges t = 0, 1: optimal s = (t b − d)/a clipped
            best = min(
                best,
                _segment_point_distance(p0, u, q0, v, min(max((tt * b - d) / a, 0.0), 1.0), tt),
            )
        return best

    @_jit
    def min_cross_distance(bars, u, v):
        """monitors.min_cross_bar_distances: least axis distance of a base bar (0–2) and a cabin bar
        (3–5).

        ``bars`` is a row's bar block (6 bars × (bottom, top) × 3, flat).
        """
        best = np.inf
        for i in range(3):
            for j in range(3, 6):
                best = min(
                    best,
                    segment_distance(
                        bars[6 * i : 6 * i + 3],
                        bars[6 * i + 3 : 6 * i + 6],
                        bars[6 * j : 6 * j + 3],
                        bars[6 * j + 3 : 6 * j + 6],
                        u,
                        v,
                    ),
                )
        return best

    @_jit
    def tendon_command(aug, u, fp, ip, tenlen, rest, h):
        """TrackingController.commands from [I | A^a⁻¹]: T^a, eq 38's active rest lengths, slack
        flags."""
        for r in range(6):
            t_req = 0.0
            for c in range(6):
                t_req += aug[r * 12 + 6 + c] * (fp[FU0 + c] - u[c])
            h[REQ + r] = t_req
            h[U + r] = u[r]
            slack = t_req <= 0.0
            h[SLACK + r] = 1.0 if slack else 0.0
            a = ip[IACT + r]
            rest[a] = fp[FKA + r] * tenlen[a] / (fp[FKA + r] + (0.0 if slack else t_req))

    @_jit
    def command_row(q, qd, tenlen, des, fp, ip, st, h, wk):
        """The row after the plant's reading, whatever the plant: TrackingController.commands and
        the monitors' inputs.

        On entry: q, q̇, the tendon lengths, [A^a | I] at wk[WK_AUG] and the bar end points at
        wk[WK_BARS] (:mod:`.layout`). Writes the history row ``h`` (all but q̈) and the command's
        12 rest lengths into st[:12]. Returns False (the row's command NaN, st unchanged) if A^a is
        singular.
        """
        aug, u, eta = wk[WK_AUG : WK_AUG + AUG], wk[WK_U : WK_U + 6], wk[WK_ETA : WK_ETA + 6]
        norm_a = norm1(aug, 0)
        control_law(q, qd, des, fp, u, eta)
        for j in range(6):
            h[Q + j] = q[j]
            h[QD + j] = qd[j]
        for t in range(12):
            h[LEN + t] = tenlen[t]
        h[DIST] = min_cross_distance(
            wk[WK_BARS : WK_BARS + 36], wk[WK_SEG_U : WK_SEG_U + 3], wk[WK_SEG_V : WK_SEG_V + 3]
        )
        if not invert(aug):
            for j in range(REST, SLACK + 6):
                h[j] = np.nan
            return False
        h[COND] = norm_a * norm1(aug, 6)
        kept = wk[WK_KEPT : WK_KEPT + 12]
        kept[:] = st[:12]
        tendon_command(aug, u, fp, ip, tenlen, st, h)
        for t in range(12):
            if not math.isfinite(
                st[t]
            ):  # an invertible A^a, a non-finite command (a state beyond round-off):
                st[:12] = kept  # the reference loop stops it as singular, and so does this one
                for j in range(REST, SLACK + 6):
                    h[j] = np.nan
                return False
        for t in range(12):
            h[REST + t] = st[t]
        return True

    # -- plant back-end 1: MuJoCo (its memory by address) ---------------------------------
    @_jit
    def step_row(qpos, qvel, tenj, tenlen, xpos, spring, stiff, des, fp, ip, st, h, wk):
        """One MuJoCo cabin, one step: history row ``h`` (all but q̈), tendon writes; st = [rest
        lengths (12), ψ_ref].

        Leaves q, q̇ at wk[WK_Q], wk[WK_QD] and (cos φ, sin φ, cos θ, sin θ) at wk[WK_TRIG]. Returns
        False (the row's command NaN, nothing written) if A^a is singular.
        """
        q, qd, jt, aug = (
            wk[WK_Q : WK_Q + 6],
            wk[WK_QD : WK_QD + 6],
            wk[WK_JT : WK_JT + 6],
            wk[WK_AUG : WK_AUG + AUG],
        )
        cp, sp, ct, st_ = paper_state(qpos, qvel, fp[FPSI0], st[12], q, qd)
        wk[WK_TRIG], wk[WK_TRIG + 1], wk[WK_TRIG + 2], wk[WK_TRIG + 3] = cp, sp, ct, st_
        st[12] = q[0]
        active_matrix(tenj, ip, cp, sp, ct, st_, aug, jt)
        for t in range(12):
            sid = ip[ISITE + t]
            for c in range(3):
                wk[WK_BARS + 3 * t + c] = xpos[sid, c]
        if not command_row(q, qd, tenlen, des, fp, ip, st, h, wk):
            return False
        for t in range(12):
            spring[t, 1] = st[t]
            stiff[t] = fp[FK + t] / st[t]
        return True

    @_jit
    def tension_change(tenj, ip, tenlen, old, new, out):
        """Σ_t J_tᵀ (T_t,old − T_t,new) into ``out`` (6): old/new = [rest lengths (12), spring rates
        (12)]."""
        out[:] = 0.0
        nt = ip[IJ]
        for t in range(nt):
            t_old = max(old[12 + t] * (tenlen[t] - old[t]), 0.0)
            t_new = max(new[12 + t] * (tenlen[t] - new[t]), 0.0)
            adr = ip[IJ + 1 + nt + t]
            for e in range(adr, adr + ip[IJ + 1 + t]):
                out[ip[IJ + 1 + 2 * nt + e]] += tenj[e] * (t_old - t_new)

    @_jit
    def left_limit_acceleration(fns, m, d, qacc, tenj, tenlen, ip, old, new, wk, out):
        """q̈ with the ``old`` tendons from MuJoCo's qacc with the ``new`` ones: q̈_old = q̈_new −
        M⁻¹Δf."""
        df, dq, acc = wk[WK_DF : WK_DF + 6], wk[WK_DQ : WK_DQ + 6], wk[WK_ACC : WK_ACC + 6]
        tension_change(tenj, ip, tenlen, old, new, df)
        _call_solve(fns[FN_SOLVEM], m, d, dq.ctypes.data, df.ctypes.data, 1)
        for j in range(6):
            acc[j] = qacc[j] - dq[j]
        paper_acceleration(
            acc,
            wk[WK_QD : WK_QD + 6],
            wk[WK_TRIG],
            wk[WK_TRIG + 1],
            wk[WK_TRIG + 2],
            wk[WK_TRIG + 3],
            out,
        )

    @_jit
    def settings(spring, stiff, out):
        """The model's tendon settings now: [rest lengths (12), spring rates (12)] into ``out``."""
        for t in range(12):
            out[t] = spring[t, 1]
            out[12 + t] = stiff[t]

    # -- the run ------------------------------------------------------------------------------
    @_jit
    def _diverged(qpos, qvel, warn, warn_cols):
        for c in warn_cols:
            if warn[2 * c + 1] != 0:  # mjWarningStat {int lastinfo; int number}
                return True
        for j in range(qpos.size):
            if not math.isfinite(qpos[j]):
                return True
        for j in range(qvel.size):
            if not math.isfinite(qvel[j]):
                return True
        return False

    @_jit
    def _integrate(fns, m, d, integrator):
        """The model's integrator, as mj_step calls it."""
        if integrator == INT_RK4:
            _call_mdi(fns[FN_RK4], m, d, 4)
        elif integrator == INT_EULER:
            _call_md(fns[FN_EULER], m, d)
        else:
            _call_md(fns[FN_IMPLICIT], m, d)

    @_jit
    def fly_one(
        s, n_steps, record, addr, dims, integrator, fns, warn_cols, des, fp, ip, st, hist, status
    ):
        """Cabin ``s``: ``n_steps`` rows (the last one not stepped); status and rows recorded."""
        a = addr[s]
        m, d = a[AM], a[AD]
        nsite, nnz = dims[0], dims[1]
        qpos = numba.carray(_f64_ptr(a[AQPOS]), (7,))
        qvel = numba.carray(_f64_ptr(a[AQVEL]), (6,))
        qacc = numba.carray(_f64_ptr(a[AQACC]), (6,))
        tenj = numba.carray(_f64_ptr(a[ATENJ]), (nnz,))
        tenlen = numba.carray(_f64_ptr(a[ATENLEN]), (12,))
        xpos = numba.carray(_f64_ptr(a[AXPOS]), (nsite, 3))
        warn = numba.carray(_i32_ptr(a[AWARN]), (2 * dims[2],))
        spring = numba.carray(_f64_ptr(a[ASPRING]), (12, 2))
        stiff = numba.carray(_f64_ptr(a[ASTIFF]), (12,))
        wk = np.zeros(SCRATCH)
        old, new = wk[WK_OLD : WK_OLD + 24], wk[WK_NEW : WK_NEW + 24]
        for i in range(n_steps):
            h = hist[s, i if record else 0]
            settings(spring, stiff, old)
            ok = step_row(
                qpos, qvel, tenj, tenlen, xpos, spring, stiff, des[i], fp, ip, st[s], h, wk
            )
            settings(spring, stiff, new)
            # mj_step's sequence, its position stage done at the end of the previous step
            _call_md(fns[FN_CHECKPOS], m, d)
            _call_md(fns[FN_CHECKVEL], m, d)
            _call_mdii(fns[FN_FORWARDSKIP], m, d, STAGE_POS, 0)
            left_limit_acceleration(
                fns, m, d, qacc, tenj, tenlen, ip, old, new, wk, h[QDD : QDD + 6]
            )
            if not ok:
                status[s] = SINGULAR
                return i + 1
            if i == n_steps - 1:
                break
            _call_md(fns[FN_CHECKACC], m, d)
            _integrate(fns, m, d, integrator[s])
            if _diverged(qpos, qvel, warn, warn_cols):
                status[s] = DIVERGED
                return i + 1
            _call_md(fns[FN_FWDPOSITION], m, d)
        status[s] = DONE
        return n_steps

    @numba.njit(cache=True, nogil=True, parallel=True)
    def fly(
        n_run,
        record,
        addr,
        dims,
        integrator,
        fns,
        warn_cols,
        des,
        des_index,
        fp,
        ip,
        st,
        hist,
        status,
        last,
    ):
        """Every cabin in parallel: ``last[s]`` rows recorded, ``status[s]`` why it ended."""
        for s in numba.prange(n_run.size):
            last[s] = fly_one(
                s,
                n_run[s],
                record,
                addr,
                dims,
                integrator,
                fns,
                warn_cols,
                des[des_index[s]],
                fp,
                ip,
                st,
                hist,
                status,
            )

    # -- plant back-end 2: the analytic model (analytic/compiled.py) ----------------------
    @_jit
    def active_columns(jac, ip, aug):
        """[A^a | I] (6×12 row-major) from the dense A = ∂l/∂q (6×12) of the analytic kinematics."""
        aug[:] = 0.0
        for c in range(6):
            for r in range(6):
                aug[r * 12 + c] = jac[r, ip[IACT + c]]
            aug[c * 12 + 6 + c] = 1.0

    @_jit
    def analytic_row(y, consts, des, fp, ip, st, h, wk, jac, bars):
        """One analytic cabin, one step: history row ``h`` (all but q̈); st[:12] = the command's rest
        lengths.

        The state y = [q, q̇] is the paper's coordinates already; lengths, A and the bar end
        points come from ``analytic.compiled.kinematics``. Returns False if A^a is singular.
        """
        q, qd, tenlen = wk[WK_Q : WK_Q + 6], wk[WK_QD : WK_QD + 6], wk[WK_LEN : WK_LEN + 12]
        for j in range(6):
            q[j] = y[j]
            qd[j] = y[6 + j]
        analytic_compiled.kinematics(q, consts, tenlen, jac, bars)
        active_columns(jac, ip, wk[WK_AUG : WK_AUG + AUG])
        for k in range(36):
            wk[WK_BARS + k] = bars[k // 6, (k // 3) % 2, k % 3]
        return command_row(q, qd, tenlen, des, fp, ip, st, h, wk)

    @_jit
    def fly_analytic_one(s, n_steps, record, y, dt, consts, tendons, des, fp, ip, st, hist, status):
        """Analytic cabin ``s``: ``n_steps`` rows (the last one not stepped); status and rows
        recorded.

        ``tendons[s]`` = [rest lengths (12), spring rates k/l_r (12)] held by the plant: on
        entry its current ones, on return the last command's. Each period is one compiled RK4
        step of y[s] with them held (AnalyticPlant.step); the row's left-limit q̈ is the model's
        q̈ at the row's state with the tendons of the period that just ended
        (AnalyticPlant.acceleration).
        """
        wk = np.zeros(SCRATCH)
        jac, bars = np.empty((6, 12)), np.empty((6, 2, 3))
        ys, ten, cs = y[s], tendons[s], consts[s]
        for i in range(n_steps):
            h = hist[s, i if record else 0]
            analytic_compiled.qdd(ys[:6], ys[6:], ten[:12], ten[12:], cs, h[QDD : QDD + 6])
            if not analytic_row(ys, cs, des[i], fp, ip, st[s], h, wk, jac, bars):
                status[s] = SINGULAR
                return i + 1
            for t in range(12):
                ten[t] = st[s, t]
                ten[12 + t] = fp[FK + t] / st[s, t]
            if i == n_steps - 1:
                break
            analytic_compiled.rk4_steps(ys, dt, 1, ten[:12], ten[12:], cs)
            for j in range(12):
                if not math.isfinite(ys[j]):
                    status[s] = DIVERGED
                    return i + 1
        status[s] = DONE
        return n_steps

    @numba.njit(cache=True, nogil=True, parallel=True)
    def fly_analytic(
        n_run, record, y, dt, consts, tendons, des, des_index, fp, ip, st, hist, status, last
    ):
        """Every analytic cabin in parallel: ``last[s]`` rows recorded, ``status[s]`` why it
        ended."""
        for s in numba.prange(n_run.size):
            last[s] = fly_analytic_one(
                s,
                n_run[s],
                record,
                y,
                dt,
                consts,
                tendons,
                des[des_index[s]],
                fp,
                ip,
                st,
                hist,
                status,
            )
