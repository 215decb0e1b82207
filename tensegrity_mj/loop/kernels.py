"""Optional compiled kernels (numba) for the closed loop's work between MuJoCo calls.

One call does, for one simulation at one step (or for each live simulation of a batch), what
the numpy path of :func:`~tensegrity_mj.loop.closed_loop.run_closed_loop` and
:func:`~tensegrity_mj.loop.batch.run_batch` does between ``mj_forward`` and the next step:

1. paper coordinates from MuJoCo's state: q (3-1-2 Euler angles of the quaternion, ψ
   unwrapped next to the previous ψ), q̇_rot = Ω⁻¹ω, q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot) (the
   left-limit acceleration recorded at t_k);
2. A^a(q), the active columns of A = [(J_rot Ω)ᵀ; J_transᵀ], from MuJoCo's sparse ten_J;
3. u of eq 41, T^a = A^a⁻¹(u0 − u) and the 1-norm condition number of A^a (one inverse,
   Gauss–Jordan with partial pivoting);
4. eq 38's rest lengths with T ≤ 0 clamped (slack flags), written with the spring rates k/l_r
   straight into the model's ``tendon_lengthspring[:, 1]`` and ``tendon_stiffness``;
5. one history row (q, q̇, q̈, rest lengths, lengths, T^a, u, cond, slack flags, bar ends).

The maths is that of the numpy path in another operation order (closed-form Ω⁻¹, explicit
sums), so results agree to round-off, not bit for bit; the closed loop is contracting, so
q and q̇ stay within ~1e-14 of each other over the elevator onset (tests/test_batch.py bounds it).

numba is an optional dependency (``pip install tensegrity-mj[perf]``). Without it, or with
the environment variable ``TENSEGRITY_MJ_NO_NUMBA=1``, or with :data:`ENABLED` set False,
the callers use the numpy path, which stays bit-identical to the per-step reference loop.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:
    if os.environ.get("TENSEGRITY_MJ_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by TENSEGRITY_MJ_NO_NUMBA")
    import numba
except ImportError:  # pragma: no cover - exercised where numba is missing
    numba = None

#: whether the callers use the compiled kernels (False without numba; tests set it to force the numpy path)
ENABLED = numba is not None

# History row layout (one float row per step)
Q, QD, QDD, REST, LEN, REQ, U, COND, SLACK, BARS, WIDTH = 0, 6, 12, 18, 30, 42, 48, 54, 55, 61, 97
# fpar layout: Λ (36), Q (36), β1, β2, β3, ε, ψ0, u0 (6), k active (6), k all (12)
_FL, _FQ, _FB1, _FB2, _FB3, _FEPS, _FPSI0, _FU0, _FKA, _FK, _FN = 0, 36, 72, 73, 74, 75, 76, 77, 83, 89, 101
# ipar layout: active (6), bar-end sites (12), then ntendon and ten_J's sparsity: rownnz, rowadr, colind
_IACT, _ISITE, _IJ = 0, 6, 18
SCRATCH = 168  #: length of the kernels' work array


def enabled() -> bool:
    return ENABLED and numba is not None


def supports(model) -> bool:
    """The kernels assume the generated model's layout: one free joint (nq 7, nv 6), 12 tendons."""
    return model.nq == 7 and model.nv == 6 and model.ntendon == 12


def pack(tracker, stiffness, psi0: float, site_flat, model) -> tuple[np.ndarray, np.ndarray]:
    """(fpar, ipar): the controller's constants and the model's index maps, for the kernels."""
    fp = np.empty(_FN)
    fp[_FL:_FL + 36] = np.asarray(tracker._L, dtype=float).ravel()
    fp[_FQ:_FQ + 36] = np.asarray(tracker._Q, dtype=float).ravel()
    fp[_FB1], fp[_FB2], fp[_FB3], fp[_FEPS], fp[_FPSI0] = tracker._b1, tracker._b2, tracker._b3, tracker._eps, psi0
    fp[_FU0:_FU0 + 6] = tracker.u0
    fp[_FKA:_FKA + 6] = tracker.k
    fp[_FK:_FK + 12] = np.broadcast_to(np.asarray(stiffness, dtype=float), (12,))
    ip = np.concatenate([np.asarray(tracker.active_index), np.asarray(site_flat), [model.ntendon], model.ten_J_rownnz,
                         model.ten_J_rowadr, model.ten_J_colind]).astype(np.int64)
    return fp, ip


def desired_rows(q_des, qd_des, qdd_des) -> np.ndarray:
    """(…, n, 18): q^d, q̇^d, q̈^d side by side, one row per step."""
    return np.ascontiguousarray(np.concatenate([q_des, qd_des, qdd_des], axis=-1), dtype=float)


if numba is not None:
    _njit = numba.njit(cache=True, nogil=True)

    @_njit
    def _core(qpos, qvel, qacc, tenj, tenlen, xpos, spring, stiff, des, fp, ip, st, h, wk):
        """One simulation, one step; st = [rest lengths (12), ψ_ref]; returns 1 if A^a is singular."""
        twopi = 2.0 * math.pi
        # -- paper coordinates (MujocoPlant._q_qd) --
        w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
        nrm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / nrm, x / nrm, y / nrm, z / nrm
        r21 = 2.0 * (y * z + x * w)
        phi = math.asin(min(max(r21, -1.0), 1.0))
        psi = math.atan2(-(2.0 * (x * y - z * w)), 1.0 - 2.0 * (x * x + z * z))
        theta = math.atan2(-(2.0 * (x * z - y * w)), 1.0 - 2.0 * (x * x + y * y))
        psi += twopi * np.rint((fp[_FPSI0] - psi) / twopi)
        psi += twopi * np.rint((st[12] - psi) / twopi)
        st[12] = psi
        cp, ct, sp, s_t = math.cos(phi), math.cos(theta), math.sin(phi), math.sin(theta)
        # Ω = [[-cφ sθ, cθ, 0], [sφ, 0, 1], [cφ cθ, sθ, 0]], det Ω = cφ: ω = Ω q̇ solved in closed form
        w0, w1, w2 = qvel[3], qvel[4], qvel[5]
        psid = (ct * w2 - s_t * w0) / cp
        phid = ct * w0 + s_t * w2
        thetad = w1 - sp * psid
        q = wk[0:6]
        qd = wk[6:12]
        q[0], q[1], q[2] = psi, phi, theta
        qd[0], qd[1], qd[2] = psid, phid, thetad
        for j in range(3):
            q[3 + j] = qpos[j]
            qd[3 + j] = qvel[j]
        # q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot) (MujocoPlant.acceleration)
        r0 = qacc[3] - ((sp * s_t * phid - cp * ct * thetad) * psid - s_t * thetad * phid)
        r1 = qacc[4] - cp * phid * psid
        r2 = qacc[5] - ((-sp * ct * phid - cp * s_t * thetad) * psid + ct * thetad * phid)
        psidd = (ct * r2 - s_t * r0) / cp
        h[QDD] = psidd
        h[QDD + 1] = ct * r0 + s_t * r2
        h[QDD + 2] = r1 - sp * psidd
        for j in range(3):
            h[QDD + 3 + j] = qacc[j]
        # -- A^a: active columns of A = [(J_rot Ω)ᵀ; J_transᵀ] --
        # row t of the dense ten_J (MuJoCo's sparse row: ten_J[adr:adr+nnz] at columns colind[adr:adr+nnz])
        jt = wk[12:18]
        aug = wk[84:156]  # [A^a | I], 6×12 row-major
        aug[:] = 0.0
        nt = ip[_IJ]
        for c in range(6):
            t = ip[_IACT + c]
            jt[:] = 0.0
            adr = ip[_IJ + 1 + nt + t]
            for e in range(adr, adr + ip[_IJ + 1 + t]):
                jt[ip[_IJ + 1 + 2 * nt + e]] = tenj[e]
            aug[0 * 12 + c] = jt[3] * (-cp * s_t) + jt[4] * sp + jt[5] * (cp * ct)
            aug[1 * 12 + c] = jt[3] * ct + jt[5] * s_t
            aug[2 * 12 + c] = jt[4]
            for m in range(3):
                aug[(3 + m) * 12 + c] = jt[m]
            aug[c * 12 + 6 + c] = 1.0
        norm_a = 0.0
        for c in range(6):
            s = 0.0
            for r in range(6):
                s += abs(aug[r * 12 + c])
            norm_a = max(norm_a, s)
        # -- u of eq 41 --
        u = wk[156:162]
        eta = wk[162:168]
        rho_nd = 0.0
        rho_qd = 0.0
        rho_nu = 0.0
        eta_n = 0.0
        for r in range(6):
            lq = 0.0
            lqd = 0.0
            for c in range(6):
                lq += fp[_FL + r * 6 + c] * (q[c] - des[c])
                lqd += fp[_FL + r * 6 + c] * (qd[c] - des[6 + c])
            nu = des[6 + r] - lq
            nu_dot = des[12 + r] - lqd
            e = (qd[r] - des[6 + r]) + lq
            eta[r] = e
            rho_nd += nu_dot * nu_dot
            rho_qd += qd[r] * qd[r]
            rho_nu += nu * nu
            eta_n += e * e
        rho = fp[_FB1] * math.sqrt(rho_nd) + fp[_FB2] * math.sqrt(rho_qd) * math.sqrt(rho_nu) + fp[_FB3]
        gain = rho * rho / (rho * math.sqrt(eta_n) + fp[_FEPS])
        for r in range(6):
            qe = 0.0
            for c in range(6):
                qe += fp[_FQ + r * 6 + c] * eta[c]
            u[r] = -qe - gain * eta[r]
        # -- inverse of A^a by Gauss–Jordan with partial pivoting --
        for c in range(6):
            p = c
            best = abs(aug[c * 12 + c])
            for r in range(c + 1, 6):
                v = abs(aug[r * 12 + c])
                if v > best:
                    best, p = v, r
            if best == 0.0:
                return 1
            if p != c:
                for j in range(12):
                    tmp = aug[c * 12 + j]
                    aug[c * 12 + j] = aug[p * 12 + j]
                    aug[p * 12 + j] = tmp
            rpiv = 1.0 / aug[c * 12 + c]
            for j in range(c, 12):  # left of c the pivot row is zero already
                aug[c * 12 + j] *= rpiv
            for r in range(6):
                if r != c:
                    f = aug[r * 12 + c]
                    if f != 0.0:
                        for j in range(c, 12):
                            aug[r * 12 + j] -= f * aug[c * 12 + j]
        norm_i = 0.0
        for c in range(6):
            s = 0.0
            for r in range(6):
                s += abs(aug[r * 12 + 6 + c])
            norm_i = max(norm_i, s)
        h[COND] = norm_a * norm_i
        # -- T^a = A^a⁻¹(u0 − u), eq 38's rest lengths, the tendon writes --
        for r in range(6):
            t_req = 0.0
            for c in range(6):
                t_req += aug[r * 12 + 6 + c] * (fp[_FU0 + c] - u[c])
            h[REQ + r] = t_req
            h[U + r] = u[r]
            slack = t_req <= 0.0
            h[SLACK + r] = 1.0 if slack else 0.0
            tt = 0.0 if slack else t_req
            a = ip[_IACT + r]
            st[a] = fp[_FKA + r] * tenlen[a] / (fp[_FKA + r] + tt)
        for t in range(12):
            spring[t, 1] = st[t]
            stiff[t] = fp[_FK + t] / st[t]
            h[REST + t] = st[t]
            h[LEN + t] = tenlen[t]
        for j in range(6):
            h[Q + j] = q[j]
            h[QD + j] = qd[j]
        for j in range(12):
            sid = ip[_ISITE + j]
            for c in range(3):
                h[BARS + 3 * j + c] = xpos[sid, c]
        return 0

    @_njit
    def step_one(i, qpos, qvel, qacc, tenj, tenlen, xpos, spring, stiff, des, fp, ip, st, hist, wk):
        """The kernel for one simulation (MujocoPlant) at step ``i``: history row i, tendon writes."""
        return _core(qpos, qvel, qacc, tenj, tenlen, xpos, spring, stiff, des[i], fp, ip, st, hist[i], wk)

    @_njit
    def step_batch(i, row, n, alive, stepped, n_run, qpos, qvel, qacc, tenj, tenlen, xpos, warn, warn_cols, spring,
                   stiff, des, fp, ip, st, hist, wk, bad_out, go_out):
        """Every live simulation of a batch at step ``i`` (history row ``row``).

        First the simulations stepped in the previous call (``stepped`` 1, or 2 where Batch.step
        raised for them) are checked for divergence (a divergence warning or a non-finite
        state): those stop and are listed in ``bad_out``. Then each live one gets its control
        and tendon writes; those whose run goes on past step i are listed in ``go_out``.
        Returns (number bad, number to step, first simulation with a singular A^a or −1).
        """
        nsim = alive.size
        nbad = 0
        ngo = 0
        singular = -1
        for s in range(nsim):
            if stepped[s]:
                bad = stepped[s] == 2
                for c in warn_cols:
                    if warn[s, c, 1] != 0:
                        bad = True
                for j in range(qpos.shape[1]):
                    if not math.isfinite(qpos[s, j]):
                        bad = True
                for j in range(qvel.shape[1]):
                    if not math.isfinite(qvel[s, j]):
                        bad = True
                stepped[s] = 0
                if bad:
                    alive[s] = 0
                    bad_out[nbad] = s
                    nbad += 1
            if not alive[s]:
                continue
            if _core(qpos[s], qvel[s], qacc[s], tenj[s], tenlen[s], xpos[s], spring[s], stiff[s], des[s, i], fp, ip,
                     st[s], hist[s, row], wk) and singular < 0:
                singular = s
            if i < n - 1 and n_run[s] > i + 1:
                go_out[ngo] = s
                ngo += 1
                stepped[s] = 1
            else:
                alive[s] = 0
        return nbad, ngo, singular
