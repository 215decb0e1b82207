"""The compiled back-ends of the closed loop: the same maths as the reference stepper, faster.

:mod:`.closed_loop` (``run_closed_loop`` / ``run_cabins``: the fast path where it applies, the
reference otherwise), :mod:`.fast_path` and :mod:`.kernels` (numba: every cabin's whole run in
one compiled call, MuJoCo or analytic plants), :mod:`.warp_batch` and :mod:`.warp_kernels`
(MuJoCo Warp: the cabins as the worlds of one device model, float32), :mod:`.layout` (the
offsets into the flat arrays both kernels read).
"""
