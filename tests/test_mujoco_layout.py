"""The binary layout of MuJoCo that the compiled loop (tensegrity_mj/compiled/kernels.py) assumes.

The kernels call libmujoco's C functions through raw addresses with signatures of their own
making, and read mjModel/mjData arrays through raw pointers with shapes and element types of
their own making; nothing checks either at run time. Each assumption is checked here against
the live ``mujoco`` module, so that a MuJoCo upgrade that changes one fails here, loudly and by
name, rather than corrupting memory in the fast path:

* the C functions named in ``MUJOCO_FUNCTIONS`` exist in the loaded libmujoco and, called with
  the kernels' argument lists (two pointers then 32-bit ints; mj_solveM: two pointers, two
  double pointers, an int), do what the Python binding's call does, bit for bit;
* the header shipped with the module declares those prototypes and is that library's version;
* ``MjModel._address`` / ``MjData._address`` are the mjModel* / mjData* those functions take;
* ``MujocoPlant.native()`` lists the arrays in the kernels' order (AM … ASTIFF), and raw memory
  at each address, read with the kernels' shapes and types, is the array (writes go through);
* mjWarningStat is {int lastinfo; int number} (the kernels read ``number`` at int 2c + 1);
* ten_J is compressed-row sparse with the model's rownnz / rowadr / colind, as the kernels read it;
* the enum values the kernels hard-code (mjSTAGE_POS, mjtIntegrator) are MuJoCo's.
"""

import copy
import ctypes
import glob
import os
import re

import mujoco
import numpy as np
import pytest

from tensegrity_mj.compiled import kernels
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants.mujoco_plant import DIVERGENCE_WARNINGS, MujocoPlant

HEADER = os.path.join(os.path.dirname(mujoco.__file__), "include", "mujoco", "mujoco.h")
#: the kernels' view of each function: the C types after (const mjModel*, mjData*)
KERNEL_SIGNATURES = {
    "mj_checkPos": (),
    "mj_checkVel": (),
    "mj_forwardSkip": ("int", "int"),
    "mj_checkAcc": (),
    "mj_Euler": (),
    "mj_RungeKutta": ("int",),
    "mj_implicit": (),
    "mj_fwdPosition": (),
    "mj_solveM": ("mjtNum*", "const mjtNum*", "int"),
}
_CTYPES = {"int": ctypes.c_int32, "mjtNum*": ctypes.c_void_p, "const mjtNum*": ctypes.c_void_p}


def _library() -> ctypes.CDLL:
    """The libmujoco the ``mujoco`` module loaded (where the fast path finds its functions)."""
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(
        glob.glob(os.path.join(folder, "libmujoco.so*"))
        + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
        + glob.glob(os.path.join(folder, "mujoco.dll"))
    )
    assert found, (
        f"no libmujoco beside {mujoco.__file__}: the fast path cannot find MuJoCo's functions"
    )
    return ctypes.CDLL(found[0])


def _function(lib, name):
    """``name`` as the kernels call it: void f(void* m, void* d, <KERNEL_SIGNATURES[name]>)."""
    f = getattr(lib, name)
    f.restype = None
    f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, *(_CTYPES[t] for t in KERNEL_SIGNATURES[name])]
    return f


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant(Design.paper())


def _twin(plant, seed: int = 0, model=None):
    """A second MjData of the plant's model (or ``model``) in the plant's state with a random
    velocity, after mj_forward, then moved by 1 mm without a forward: a call that skips the
    position stage (mj_forwardSkip from mjSTAGE_POS) and one that does not then differ."""
    rng = np.random.default_rng(seed)
    m = plant.model if model is None else model
    d = mujoco.MjData(m)
    d.qpos[:] = plant.data.qpos
    d.qvel[:] = 0.1 * rng.standard_normal(m.nv)
    mujoco.mj_forward(m, d)
    d.qpos[:3] += 1e-3
    return d


def _same_state(a, b):
    for name in ("qpos", "qvel", "qacc", "ten_length", "ten_J", "site_xpos", "qfrc_passive"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.time == b.time


def test_kernel_constants_name_mujocos_enums_and_functions():
    assert kernels.STAGE_POS == int(mujoco.mjtStage.mjSTAGE_POS)
    ints = (kernels.INT_EULER, kernels.INT_RK4, kernels.INT_IMPLICIT, kernels.INT_IMPLICITFAST)
    assert ints == tuple(
        int(getattr(mujoco.mjtIntegrator, f"mjINT_{n}"))
        for n in ("EULER", "RK4", "IMPLICIT", "IMPLICITFAST")
    )
    names = dict(
        zip(
            (
                "CHECKPOS",
                "CHECKVEL",
                "FORWARDSKIP",
                "CHECKACC",
                "EULER",
                "RK4",
                "IMPLICIT",
                "FWDPOSITION",
                "SOLVEM",
            ),
            kernels.MUJOCO_FUNCTIONS,
            strict=False,
        )
    )
    for key, name in names.items():
        assert kernels.MUJOCO_FUNCTIONS[getattr(kernels, f"FN_{key}")] == name
    assert kernels.NFN == len(kernels.MUJOCO_FUNCTIONS) == len(KERNEL_SIGNATURES)
    assert set(kernels.MUJOCO_FUNCTIONS) == set(KERNEL_SIGNATURES)
    assert (
        np.dtype(np.float64).itemsize == 8 and ctypes.sizeof(ctypes.c_int) == 4
    )  # mjtNum double, int 32-bit


@pytest.mark.skipif(not os.path.exists(HEADER), reason="this mujoco wheel ships no C headers")
def test_the_shipped_header_declares_the_kernels_prototypes_for_this_library():
    text = open(HEADER, encoding="utf-8").read()
    version = int(re.search(r"#define mjVERSION_HEADER (\d+)", text).group(1))
    assert version == mujoco.mj_version(), "mujoco.h and libmujoco differ in version"
    for name, extra in KERNEL_SIGNATURES.items():
        found = re.search(rf"MJAPI void {name}\(([^)]*)\);", text)
        assert found, f"{name}: no 'MJAPI void {name}(...)' in mujoco.h"
        params = [
            " ".join(p.split()[:-1]) for p in found.group(1).split(",")
        ]  # the types, names dropped
        assert params == ["const mjModel*", "mjData*", *extra], f"{name}({found.group(1)})"


def test_each_function_called_as_the_kernels_call_it_is_the_bindings_call(plant):
    lib, m = _library(), plant.model
    implicit = copy.copy(m)  # mj_implicit refuses (mju_error: exits) a model of another integrator
    implicit.opt.integrator = kernels.INT_IMPLICITFAST
    calls = {
        "mj_checkPos": (m, ()),
        "mj_checkVel": (m, ()),
        "mj_checkAcc": (m, ()),
        "mj_Euler": (m, ()),
        "mj_implicit": (implicit, ()),
        "mj_fwdPosition": (m, ()),
        "mj_RungeKutta": (m, (4,)),
        "mj_forwardSkip": (m, (kernels.STAGE_POS, 0)),
    }
    for name, (model, args) in calls.items():
        raw, bound = _twin(plant, model=model), _twin(plant, model=model)
        _function(lib, name)(ctypes.c_void_p(model._address), ctypes.c_void_p(raw._address), *args)
        getattr(mujoco, name)(model, bound, *args)
        _same_state(raw, bound)
    ma = ctypes.c_void_p(m._address)
    d = _twin(plant)
    y = np.arange(1.0, m.nv + 1.0)
    x_raw, x_bound = np.zeros(m.nv), np.zeros((1, m.nv))
    _function(lib, "mj_solveM")(
        ma, ctypes.c_void_p(d._address), x_raw.ctypes.data, y.ctypes.data, 1
    )
    mujoco.mj_solveM(m, d, x_bound, y[None])
    assert np.array_equal(x_raw, x_bound[0]) and np.abs(x_raw).max() > 0


def test_check_functions_use_the_warning_counters_the_kernels_read(plant):
    """mj_checkPos on a bad qpos resets the data and counts mjWARN_BADQPOS in the int the kernels
    read."""
    lib, m = _library(), plant.model
    d = _twin(plant)
    d.qpos[2] = np.nan
    with_handler = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _message: None)
    try:
        _function(lib, "mj_checkPos")(ctypes.c_void_p(m._address), ctypes.c_void_p(d._address))
    finally:
        mujoco.set_mju_user_warning(with_handler)
    warn = np.ctypeslib.as_array(
        (ctypes.c_int32 * (2 * int(mujoco.mjtWarning.mjNWARNING))).from_address(
            d.warning.lastinfo.ctypes.data
        )
    )
    bad = int(mujoco.mjtWarning.mjWARN_BADQPOS)
    assert bad in DIVERGENCE_WARNINGS and warn[2 * bad + 1] == d.warning.number[bad] == 1
    assert np.all(np.isfinite(d.qpos))


def test_native_handles_are_the_arrays_in_the_kernels_order_and_shapes(plant):
    m, d = plant.model, plant.data
    h = plant.native()
    assert h.addresses.shape == (kernels.NADDR,) and h.addresses.dtype == np.uint64
    expected = {
        kernels.AM: m._address,
        kernels.AD: d._address,
        kernels.AQPOS: d.qpos.ctypes.data,
        kernels.AQVEL: d.qvel.ctypes.data,
        kernels.AQACC: d.qacc.ctypes.data,
        kernels.ATENJ: d.ten_J.ctypes.data,
        kernels.ATENLEN: d.ten_length.ctypes.data,
        kernels.AXPOS: d.site_xpos.ctypes.data,
        kernels.AWARN: d.warning.lastinfo.ctypes.data,
        kernels.ASPRING: m.tendon_lengthspring.ctypes.data,
        kernels.ASTIFF: m.tendon_stiffness.ctypes.data,
    }
    assert {k: int(h.addresses[k]) for k in expected} == expected
    # the shapes fly_one gives numba.carray, with float64 (mjtNum) elements, C order
    shapes = {
        "qpos": (7,),
        "qvel": (6,),
        "qacc": (6,),
        "ten_J": (h.ten_j_nnz,),
        "ten_length": (12,),
        "site_xpos": (h.nsite, 3),
    }
    for name, shape in shapes.items():
        a = getattr(d, name)
        assert a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous, name
    for a, shape in ((m.tendon_lengthspring, (12, 2)), (m.tendon_stiffness, (12,))):
        assert a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous
    assert (m.nq, m.nv, m.ntendon, h.nwarning) == (7, 6, 12, int(mujoco.mjtWarning.mjNWARNING))


def test_raw_memory_at_the_addresses_is_the_arrays_and_writes_go_through(plant):
    m, d = plant.model, plant.data
    h = plant.native()

    def raw(key, n, ctype=ctypes.c_double):
        return np.ctypeslib.as_array((ctype * n).from_address(int(h.addresses[key])))

    assert np.array_equal(raw(kernels.AQPOS, 7), d.qpos) and np.array_equal(
        raw(kernels.AQVEL, 6), d.qvel
    )
    assert np.array_equal(raw(kernels.AQACC, 6), d.qacc) and np.array_equal(
        raw(kernels.ATENLEN, 12), d.ten_length
    )
    assert np.array_equal(raw(kernels.ATENJ, h.ten_j_nnz), d.ten_J)
    assert np.array_equal(raw(kernels.AXPOS, 3 * h.nsite).reshape(h.nsite, 3), d.site_xpos)
    spring = raw(kernels.ASPRING, 24).reshape(12, 2)
    stiff = raw(kernels.ASTIFF, 12)
    before = (m.tendon_lengthspring.copy(), m.tendon_stiffness.copy())
    try:
        spring[3, 1], stiff[5] = 1.25, 777.0  # what the kernels write each step
        assert (
            m.tendon_lengthspring[3, 1] == 1.25 and m.tendon_lengthspring[3, 0] == before[0][3, 0]
        )
        assert m.tendon_stiffness[5] == 777.0
    finally:
        m.tendon_lengthspring[:], m.tendon_stiffness[:] = before
    # mjWarningStat {int lastinfo; int number}, one per mjtWarning
    warn = raw(kernels.AWARN, 2 * h.nwarning, ctypes.c_int32)
    saved = (d.warning.lastinfo.copy(), d.warning.number.copy())
    try:
        d.warning.lastinfo[:] = np.arange(h.nwarning)
        d.warning.number[:] = 100 + np.arange(h.nwarning)
        assert np.array_equal(warn[0::2], np.arange(h.nwarning)) and np.array_equal(
            warn[1::2], 100 + np.arange(h.nwarning)
        )
    finally:
        d.warning.lastinfo[:], d.warning.number[:] = saved


def test_ten_j_is_compressed_rows_as_the_kernels_index_it(plant):
    """active_matrix and tension_change read tendon t's entries e in [rowadr_t, rowadr_t + rownnz_t)
    of ten_J at columns colind_e (the model's sparsity, packed by kernels.pack): MuJoCo's own
    densification (mju_sparse2dense) reads the same. That dense matrix is ∂l/∂(v, ω):
    tests/test_coordinates.py checks it against finite differences of the tendon lengths."""
    m, d = plant.model, plant.data
    dense = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(dense, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    assert np.abs(dense).max() > 0 and d.ten_J.size == int(m.ten_J_rownnz.sum())
    ours = np.zeros_like(dense)
    for t in range(m.ntendon):
        adr = int(m.ten_J_rowadr[t])
        for e in range(adr, adr + int(m.ten_J_rownnz[t])):
            ours[t, m.ten_J_colind[e]] = d.ten_J[e]
    assert np.array_equal(ours, dense)
