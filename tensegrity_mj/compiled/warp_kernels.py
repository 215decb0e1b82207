"""Warp kernels of the batched closed loop on MuJoCo Warp: the controller of every world at once.

One thread per world (cabin). Per step the loop (:mod:`.warp_batch`) launches
:func:`control_step`, MuJoCo Warp's velocity and acceleration stages with the new tendons,
:func:`finish_row`, the integrator and the position stage at the new state, then
:func:`advance_step`. :func:`control_step` does for its world what the numba kernel's
``step_row`` does (:mod:`tensegrity_mj.compiled.kernels`, itself pinned to the numpy reference):

1. paper coordinates from the free joint (:mod:`tensegrity_mj.model.coordinates`): the 3-1-2
   angles from the quaternion, ψ on the branch nearest ψ0 then nearest the world's last ψ,
   q̇_rot = Ω⁻¹ω in closed form;
2. A^a(q), the active columns of A = [(J_rot Ω)ᵀ; J_transᵀ], from MuJoCo Warp's sparse ten_J
   (per world a row of nJten entries, indexed by the model's ten_J_rowadr / rownnz / colind,
   MuJoCo's own layout);
3. u of eq 41 (:meth:`~tensegrity_mj.control.RobustTracker.control`), [A^a | I] → [I | A^a⁻¹]
   by Gauss–Jordan with partial pivoting, T^a = A^a⁻¹(u0 − u), cond = ‖A^a‖₁‖A^a⁻¹‖₁, eq 38's
   rest lengths with T ≤ 0 clamped (:class:`~tensegrity_mj.control.TrackingController`);
4. the 12 rest lengths and spring rates k/l_r written into the world's rows of the model's
   batched ``tendon_lengthspring`` and ``tendon_stiffness``; one history row (the numba
   kernel's layout, columns × worlds); Σ_t J_tᵀ(T_t,old − T_t,new) for the row's q̈.

The row's q̈ is the left limit at t_k (the acceleration with the tendons of the period that
ended), as in the numba path: the step computes q̈_new with the new tendons anyway; only the
tendon forces changed, so q̈_old = q̈_new − M⁻¹ Σ_t J_tᵀ(T_t,old − T_t,new), with M⁻¹ applied by
MuJoCo Warp's ``solve_m`` on the factor the step just computed; :func:`finish_row` maps it to
paper coordinates (q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot)).

A world's status (running, done, diverged, singular A^a) and its recorded row count live on
the device: a world stops recording when its desired motion leaves D (its row count, set
before the run), when its state is non-finite or beyond MuJoCo's 1e10 (mjMAXVAL, the bound of
mj_checkPos/Vel/Acc) after a step, or at a singular A^a (its row NaN, as in the numba path).
Arithmetic is float32, MuJoCo Warp's precision. (Scalars that loops update are declared as
``wp.float32(0.0)``: Warp treats a bare literal as a constant.)
"""

from __future__ import annotations

import warp as wp

from . import layout as ly

#: loops stay loops: unrolling the 6×12 Gauss–Jordan triples the CPU compile (7 s → 20 s here); the
#: kernel is one of ~100 launches a step, so its speed is not what limits the loop's
wp.set_module_options({"max_unroll": 0})

vec6 = wp.types.vector(length=6, dtype=float)
mat6x12 = wp.types.matrix(shape=(6, 12), dtype=float)

# history columns and parameter offsets: the numba kernels' layout (:mod:`.layout`; kernels.pack
# fills fp, ip)
H_Q, H_QD, H_QDD, H_REST, H_LEN = (
    wp.constant(ly.Q),
    wp.constant(ly.QD),
    wp.constant(ly.QDD),
    wp.constant(ly.REST),
    wp.constant(ly.LEN),
)
H_REQ, H_U, H_COND, H_SLACK, H_BARS = (
    wp.constant(ly.REQ),
    wp.constant(ly.U),
    wp.constant(ly.COND),
    wp.constant(ly.SLACK),
    wp.constant(ly.BARS),
)
F_L, F_Q, F_B1, F_B2, F_B3, F_EPS, F_PSI0, F_U0, F_KA, F_K = (
    wp.constant(v)
    for v in (ly.FL, ly.FQ, ly.FB1, ly.FB2, ly.FB3, ly.FEPS, ly.FPSI0, ly.FU0, ly.FKA, ly.FK)
)
I_ACT, I_SITE, I_J = wp.constant(ly.IACT), wp.constant(ly.ISITE), wp.constant(ly.IJ)
RUNNING, DONE, DIVERGED, SINGULAR = (
    wp.constant(v) for v in (ly.RUNNING, ly.DONE, ly.DIVERGED, ly.SINGULAR)
)
MAXVAL = wp.constant(1.0e10)  #: mjMAXVAL: MuJoCo's bound on a sane qpos, qvel, qacc entry
TWO_PI = wp.constant(6.283185307179586)
#: columns of the per-world scratch: q̇ (6), cos φ, sin φ, cos θ, sin θ
S_QD, S_TRIG = wp.constant(ly.WARP_S_QD), wp.constant(ly.WARP_S_TRIG)
SCRATCH = ly.WARP_SCRATCH


@wp.func
def _bad(x: float) -> bool:
    return not wp.isfinite(x) or wp.abs(x) > MAXVAL


@wp.func
def state_is_bad(
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    qacc: wp.array2d(dtype=float),
    w: int,
) -> bool:
    """A non-finite or huge (> mjMAXVAL) entry in the world's qpos, qvel or qacc."""
    bad = wp.bool(False)
    for j in range(7):
        bad = bad or _bad(qpos[w, j])
    for j in range(6):
        bad = bad or _bad(qvel[w, j]) or _bad(qacc[w, j])
    return bad


@wp.func
def nearest_branch(psi: float, ref: float) -> float:
    """ψ + 2πk nearest ``ref`` (coordinates.nearest_branch)."""
    return psi + TWO_PI * wp.rint((ref - psi) / TWO_PI)


@wp.func
def paper_angles(qw: float, qx: float, qy: float, qz: float) -> wp.vec3:
    """(ψ, φ, θ) of a unit-normalized quaternion (coordinates.paper_state), ψ in (−π, π]."""
    nrm = wp.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / nrm, qx / nrm, qy / nrm, qz / nrm
    phi = wp.asin(wp.clamp(2.0 * (y * z + x * w), -1.0, 1.0))
    psi = wp.atan2(-(2.0 * (x * y - z * w)), 1.0 - 2.0 * (x * x + z * z))
    theta = wp.atan2(-(2.0 * (x * z - y * w)), 1.0 - 2.0 * (x * x + y * y))
    return wp.vec3(psi, phi, theta)


@wp.func
def rate_from_omega(
    w0: float, w1: float, w2: float, cp: float, sp: float, ct: float, st: float
) -> wp.vec3:
    """q̇_rot = Ω⁻¹ω in closed form: ψ̇ = (cθ ω₃ − sθ ω₁)/cφ, φ̇ = cθ ω₁ + sθ ω₃, θ̇ = ω₂ − sφ ψ̇."""
    psid = (ct * w2 - st * w0) / cp
    return wp.vec3(psid, ct * w0 + st * w2, w1 - sp * psid)


@wp.func
def angular_acceleration(
    a0: float,
    a1: float,
    a2: float,
    psid: float,
    phid: float,
    thetad: float,
    cp: float,
    sp: float,
    ct: float,
    st: float,
) -> wp.vec3:
    """q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot) (coordinates.paper_acceleration)."""
    r0 = a0 - ((sp * st * phid - cp * ct * thetad) * psid - st * thetad * phid)
    r1 = a1 - cp * phid * psid
    r2 = a2 - ((-sp * ct * phid - cp * st * thetad) * psid + ct * thetad * phid)
    return rate_from_omega(r0, r1, r2, cp, sp, ct, st)


@wp.func
def active_matrix(
    ten_J: wp.array2d(dtype=float),
    w: int,
    ip: wp.array(dtype=int),
    cp: float,
    sp: float,
    ct: float,
    st: float,
) -> mat6x12:
    """[A^a | I] from the world's sparse ten_J: column c is tendon active[c]'s ∂l/∂q
    (kernels.active_matrix)."""
    aug = mat6x12()
    nt = ip[I_J]
    for c in range(6):
        t = ip[I_ACT + c]
        jt = vec6()
        adr = ip[I_J + 1 + nt + t]
        for e in range(adr, adr + ip[I_J + 1 + t]):
            jt[ip[I_J + 1 + 2 * nt + e]] = ten_J[w, e]
        aug[0, c] = jt[3] * (-cp * st) + jt[4] * sp + jt[5] * (cp * ct)
        aug[1, c] = jt[3] * ct + jt[5] * st
        aug[2, c] = jt[4]
        for m in range(3):
            aug[3 + m, c] = jt[m]
        aug[c, 6 + c] = 1.0
    return aug


@wp.func
def control_law(
    q: vec6, qd: vec6, des: wp.array3d(dtype=float), k: int, i: int, fp: wp.array(dtype=float)
) -> vec6:
    """u of eq 41 (RobustTracker.control); ``des[k, i]`` = [q^d, q̇^d, q̈^d]."""
    rho_nd = wp.float32(0.0)
    rho_qd = wp.float32(0.0)
    rho_nu = wp.float32(0.0)
    eta_n = wp.float32(0.0)
    eta = vec6()
    for r in range(6):
        lq = wp.float32(0.0)
        lqd = wp.float32(0.0)
        for c in range(6):
            lq += fp[F_L + r * 6 + c] * (q[c] - des[k, i, c])
            lqd += fp[F_L + r * 6 + c] * (qd[c] - des[k, i, 6 + c])
        nu = des[k, i, 6 + r] - lq
        nu_dot = des[k, i, 12 + r] - lqd
        e = (qd[r] - des[k, i, 6 + r]) + lq
        eta[r] = e
        rho_nd += nu_dot * nu_dot
        rho_qd += qd[r] * qd[r]
        rho_nu += nu * nu
        eta_n += e * e
    rho = fp[F_B1] * wp.sqrt(rho_nd) + fp[F_B2] * wp.sqrt(rho_qd) * wp.sqrt(rho_nu) + fp[F_B3]
    gain = rho * rho / (rho * wp.sqrt(eta_n) + fp[F_EPS])
    u = vec6()
    for r in range(6):
        qe = wp.float32(0.0)
        for c in range(6):
            qe += fp[F_Q + r * 6 + c] * eta[c]
        u[r] = -qe - gain * eta[r]
    return u


@wp.func
def norm1(aug: mat6x12, col0: int) -> float:
    """1-norm (largest column sum) of the 6×6 block of ``aug`` starting at column ``col0``."""
    out = wp.float32(0.0)
    for c in range(6):
        s = wp.float32(0.0)
        for r in range(6):
            s += wp.abs(aug[r, col0 + c])
        out = wp.max(out, s)
    return out


@wp.func
def gauss_jordan(aug: mat6x12) -> mat6x12:
    """[A | I] → [I | A⁻¹] with partial pivoting (kernels.invert); a NaN in [0, 0] marks a
    singular A."""
    singular = wp.bool(False)
    for c in range(6):
        if not singular:
            p = int(c)
            best = float(wp.abs(aug[c, c]))
            for r in range(c + 1, 6):
                v = wp.abs(aug[r, c])
                if v > best:
                    best = v
                    p = r
            if best == 0.0 or not wp.isfinite(best):
                singular = True
            else:
                if p != c:
                    for j in range(12):
                        tmp = aug[c, j]
                        aug[c, j] = aug[p, j]
                        aug[p, j] = tmp
                rpiv = 1.0 / aug[c, c]
                for j in range(c, 12):  # left of c the pivot row is zero already
                    aug[c, j] = aug[c, j] * rpiv
                for r in range(6):
                    if r != c:
                        f = aug[r, c]
                        if f != 0.0:
                            for j in range(c, 12):
                                aug[r, j] = aug[r, j] - f * aug[c, j]
    if singular:
        aug[0, 0] = wp.nan
    return aug


@wp.func
def record_readings(
    hist: wp.array3d(dtype=float),
    s: int,
    w: int,
    q: vec6,
    qd: vec6,
    ten_length: wp.array2d(dtype=float),
    site_xpos: wp.array2d(dtype=wp.vec3),
    ip: wp.array(dtype=int),
):
    """q, q̇, tendon lengths and bar end points into history row ``s`` of world ``w``."""
    for j in range(6):
        hist[s, H_Q + j, w] = q[j]
        hist[s, H_QD + j, w] = qd[j]
    for t in range(12):
        hist[s, H_LEN + t, w] = ten_length[w, t]
        x = site_xpos[w, ip[I_SITE + t]]
        for c in range(3):
            hist[s, H_BARS + 3 * t + c, w] = x[c]


@wp.func
def spring_tension(rate: float, length: float, rest: float) -> float:
    """Pull-only tendon law T = (k/l_r)(l − l_r) for l > l_r, else 0 (control.spring_tensions)."""
    return wp.max(rate * (length - rest), 0.0)


@wp.func
def tendon_command(
    aug: mat6x12,
    u: vec6,
    fp: wp.array(dtype=float),
    ip: wp.array(dtype=int),
    ten_length: wp.array2d(dtype=float),
    rest: wp.array2d(dtype=float),
    hist: wp.array3d(dtype=float),
    s: int,
    w: int,
):
    """T^a = A^a⁻¹(u0 − u) from [I | A^a⁻¹], eq 38's active rest lengths, slack flags
    (kernels.tendon_command)."""
    for r in range(6):
        t_req = wp.float32(0.0)
        for c in range(6):
            t_req += aug[r, 6 + c] * (fp[F_U0 + c] - u[c])
        hist[s, H_REQ + r, w] = t_req
        hist[s, H_U + r, w] = u[r]
        slack = t_req <= 0.0
        hist[s, H_SLACK + r, w] = wp.where(slack, 1.0, 0.0)
        a = ip[I_ACT + r]
        length = ten_length[w, a]
        rest[w, a] = fp[F_KA + r] * length / (fp[F_KA + r] + wp.where(slack, 0.0, t_req))


@wp.func
def write_tendons(
    fp: wp.array(dtype=float),
    ip: wp.array(dtype=int),
    ten_length: wp.array2d(dtype=float),
    ten_J: wp.array2d(dtype=float),
    lengthspring: wp.array2d(dtype=wp.vec2),
    stiffness: wp.array2d(dtype=float),
    rest: wp.array2d(dtype=float),
    hist: wp.array3d(dtype=float),
    dforce: wp.array2d(dtype=float),
    s: int,
    w: int,
):
    """The 12 rest lengths and rates k/l_r into the world's model, and Σ J_tᵀ(T_old − T_new) for the
    row's q̈."""
    nt = ip[I_J]
    for t in range(12):
        length = ten_length[w, t]
        old = lengthspring[w, t]
        t_old = spring_tension(stiffness[w, t], length, old[1])
        rate_new = fp[F_K + t] / rest[w, t]
        t_new = spring_tension(rate_new, length, rest[w, t])
        lengthspring[w, t] = wp.vec2(old[0], rest[w, t])
        stiffness[w, t] = rate_new
        hist[s, H_REST + t, w] = rest[w, t]
        adr = ip[I_J + 1 + nt + t]
        for e in range(adr, adr + ip[I_J + 1 + t]):
            dof = ip[I_J + 1 + 2 * nt + e]
            dforce[w, dof] = dforce[w, dof] + ten_J[w, e] * (t_old - t_new)


@wp.kernel
def control_step(
    step: wp.array(dtype=int),
    chunk: int,
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    qacc: wp.array2d(dtype=float),
    ten_J: wp.array2d(dtype=float),
    ten_length: wp.array2d(dtype=float),
    site_xpos: wp.array2d(dtype=wp.vec3),
    des: wp.array3d(dtype=float),
    des_index: wp.array(dtype=int),
    fp: wp.array(dtype=float),
    ip: wp.array(dtype=int),
    lengthspring: wp.array2d(dtype=wp.vec2),
    stiffness: wp.array2d(dtype=float),
    rest: wp.array2d(dtype=float),
    psi_ref: wp.array(dtype=float),
    status: wp.array(dtype=int),
    last: wp.array(dtype=int),
    hist: wp.array3d(dtype=float),
    slot: wp.array(dtype=int),
    scratch: wp.array2d(dtype=float),
    dforce: wp.array2d(dtype=float),
):
    """Step ``step[0]`` of world ``w``: status, history row ``step[0] % chunk``, tendon writes
    (module docstring)."""
    w = wp.tid()
    i = step[0]
    slot[w] = -1
    for j in range(6):
        dforce[w, j] = 0.0
    if status[w] == RUNNING and i >= last[w]:
        status[w] = DONE
    if status[w] == RUNNING and i > 0 and state_is_bad(qpos, qvel, qacc, w):
        status[w] = DIVERGED  # in the step that ended at row i: rows 0..i-1 stand
        last[w] = i
    if status[w] != RUNNING:
        return
    s = i % chunk
    slot[w] = s
    # 1. paper coordinates
    ang = paper_angles(qpos[w, 3], qpos[w, 4], qpos[w, 5], qpos[w, 6])
    psi = nearest_branch(nearest_branch(ang[0], fp[F_PSI0]), psi_ref[w])
    psi_ref[w] = psi
    cp, sp, ct, st = wp.cos(ang[1]), wp.sin(ang[1]), wp.cos(ang[2]), wp.sin(ang[2])
    rate = rate_from_omega(qvel[w, 3], qvel[w, 4], qvel[w, 5], cp, sp, ct, st)
    q = vec6(psi, ang[1], ang[2], qpos[w, 0], qpos[w, 1], qpos[w, 2])
    qd = vec6(rate[0], rate[1], rate[2], qvel[w, 0], qvel[w, 1], qvel[w, 2])
    for j in range(6):
        scratch[w, S_QD + j] = qd[j]
    scratch[w, S_TRIG + 0] = cp
    scratch[w, S_TRIG + 1] = sp
    scratch[w, S_TRIG + 2] = ct
    scratch[w, S_TRIG + 3] = st
    record_readings(hist, s, w, q, qd, ten_length, site_xpos, ip)
    # 2.-3. A^a, u, T^a
    aug = active_matrix(ten_J, w, ip, cp, sp, ct, st)
    norm_a = norm1(aug, 0)
    u = control_law(q, qd, des, des_index[w], i, fp)
    aug = gauss_jordan(aug)
    if wp.isnan(aug[0, 0]):
        for j in range(H_REST, H_SLACK + 6):
            hist[s, j, w] = wp.nan
        status[w] = SINGULAR
        last[w] = i + 1
        return
    hist[s, H_COND, w] = norm_a * norm1(aug, 6)
    tendon_command(aug, u, fp, ip, ten_length, rest, hist, s, w)
    write_tendons(fp, ip, ten_length, ten_J, lengthspring, stiffness, rest, hist, dforce, s, w)


@wp.kernel
def finish_row(
    qacc: wp.array2d(dtype=float),
    correction: wp.array2d(dtype=float),
    scratch: wp.array2d(dtype=float),
    slot: wp.array(dtype=int),
    hist: wp.array3d(dtype=float),
):
    """The row's left-limit q̈ = paper(q̈_new − M⁻¹ Σ J_tᵀ(T_t,old − T_t,new)) into its history
    row."""
    w = wp.tid()
    s = slot[w]
    if s < 0:
        return
    qd0, qd1, qd2 = scratch[w, S_QD + 0], scratch[w, S_QD + 1], scratch[w, S_QD + 2]
    cp, sp = scratch[w, S_TRIG + 0], scratch[w, S_TRIG + 1]
    ct, st = scratch[w, S_TRIG + 2], scratch[w, S_TRIG + 3]
    rot = angular_acceleration(
        qacc[w, 3] - correction[w, 3],
        qacc[w, 4] - correction[w, 4],
        qacc[w, 5] - correction[w, 5],
        qd0,
        qd1,
        qd2,
        cp,
        sp,
        ct,
        st,
    )
    for j in range(3):
        hist[s, H_QDD + j, w] = rot[j]
        hist[s, H_QDD + 3 + j, w] = qacc[w, j] - correction[w, j]


@wp.kernel
def advance_step(step: wp.array(dtype=int)):
    """The step counter on the device (so one captured graph serves every step)."""
    step[0] = step[0] + 1
