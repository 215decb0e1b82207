"""Where each number lives in the flat arrays the compiled kernels share (numba and Warp).

The kernels take plain float and int arrays, so every field has an offset, named here once:

* a **history row** (one per cabin and step, :data:`WIDTH` floats; the Warp path appends the
  bar end points, :data:`WARP_WIDTH`): q, q̇, the left-limit q̈, the 12 rest lengths, the 12
  tendon lengths, the requested active tensions T^a, u, cond(A^a), the six active slack flags
  and the least base-bar/cabin-bar axis distance;
* **fpar**, the paper controller's constants (Λ, Q, β1..β3, ε, ψ0, u0, the active and all
  stiffnesses), and **ipar**, its index maps (active tendons, bar-end sites, ten_J's sparsity);
* the numba kernels' per-cabin **work array** (:data:`SCRATCH` floats): the state, [A^a | I]
  and the step's intermediate vectors;
* the Warp kernels' per-world **scratch** (:data:`WARP_SCRATCH` floats).

numba freezes these values into its cached machine code, and its cache only notices an edit
of the file it compiles (``kernels.py``): after changing this file, delete
``tensegrity_mj/compiled/__pycache__/kernels.*.nb*`` (``tests/test_fast_path.py`` fails loudly on
a stale layout, since every offset feeds a number it checks).
"""

from __future__ import annotations


def _offsets(**sizes: int) -> dict[str, int]:
    """Consecutive blocks of the given sizes: the offset of each, and ``"END"`` the total."""
    out, at = {}, 0
    for name, size in sizes.items():
        out[name] = at
        at += size
    out["END"] = at
    return out


# -- history row (one float row per step) -----------------------------------------------------
_ROW = _offsets(Q=6, QD=6, QDD=6, REST=12, LEN=12, REQ=6, U=6, COND=1, SLACK=6, DIST=1)
Q, QD, QDD, REST, LEN, REQ, U, COND, SLACK, DIST = (
    _ROW[k] for k in ("Q", "QD", "QDD", "REST", "LEN", "REQ", "U", "COND", "SLACK", "DIST")
)
WIDTH = _ROW["END"]  #: floats per row of the numba kernels
BARS = WIDTH  #: the Warp rows' 12 bar end points (36 floats), measured into DIST on the host
WARP_WIDTH = WIDTH + 36

# -- fpar: the paper controller's constants ---------------------------------------------------
_FPAR = _offsets(FL=36, FQ=36, FB1=1, FB2=1, FB3=1, FEPS=1, FPSI0=1, FU0=6, FKA=6, FK=12)
FL, FQ, FB1, FB2, FB3, FEPS, FPSI0, FU0, FKA, FK = (
    _FPAR[k] for k in ("FL", "FQ", "FB1", "FB2", "FB3", "FEPS", "FPSI0", "FU0", "FKA", "FK")
)
FN = _FPAR[
    "END"
]  #: Λ (6×6), Q (6×6), β1, β2, β3, ε, ψ0, u0 (6), k of the active (6), k of all (12)

# -- ipar: index maps (active (6), bar-end sites (12), then ntendon, ten_J's rownnz, rowadr, colind)
IACT, ISITE, IJ = 0, 6, 18

# -- numba: a cabin's work array ----------------------------------------------------------------
AUG = 72  #: floats of [A^a | I]
_WORK = _offsets(
    WK_Q=6,
    WK_QD=6,  # the state read this step (paper coordinates)
    WK_JT=6,  # one tendon's dense row of ten_J
    WK_AUG=72,  # [A^a | I] (6×12, row-major, AUG floats), inverted in place to [I | A^a⁻¹]
    WK_U=6,
    WK_ETA=6,  # eq 41's u and η
    WK_TRIG=4,  # cos φ, sin φ, cos θ, sin θ of the state
    WK_DF=6,
    WK_DQ=6,
    WK_ACC=6,  # Σ J_tᵀ ΔT_t, M⁻¹ of it, the corrected q̈ (MuJoCo back-end)
    WK_OLD=24,
    WK_NEW=24,  # the model's tendons before and after the command (rest lengths, rates)
    WK_LEN=12,  # the tendon lengths (analytic back-end)
    WK_SEG_U=3,
    WK_SEG_V=3,  # segment directions of the bar-distance search
    WK_KEPT=12,  # the rest lengths before the command (restored if it is not finite)
    WK_BARS=36,  # the row's bar end points, 6 bars × (bottom, top) × 3
)
WK_Q, WK_QD, WK_JT, WK_AUG, WK_U, WK_ETA, WK_TRIG = (
    _WORK[k] for k in ("WK_Q", "WK_QD", "WK_JT", "WK_AUG", "WK_U", "WK_ETA", "WK_TRIG")
)
WK_DF, WK_DQ, WK_ACC, WK_OLD, WK_NEW, WK_LEN = (
    _WORK[k] for k in ("WK_DF", "WK_DQ", "WK_ACC", "WK_OLD", "WK_NEW", "WK_LEN")
)
WK_SEG_U, WK_SEG_V, WK_KEPT, WK_BARS = (
    _WORK[k] for k in ("WK_SEG_U", "WK_SEG_V", "WK_KEPT", "WK_BARS")
)
SCRATCH = _WORK["END"]  #: floats of a cabin's work array

# -- Warp: a world's scratch --------------------------------------------------------------------
WARP_S_QD, WARP_S_TRIG = 0, 6  #: q̇ (6), then cos φ, sin φ, cos θ, sin θ
WARP_SCRATCH = 10

# -- per-cabin status after a run ---------------------------------------------------------------
RUNNING, DONE, DIVERGED, SINGULAR = 0, 1, 2, 3
