"""Importing the package leaves the host process as it found it; analytic/ stays engine-free.

Each check runs in a fresh interpreter (subprocess), so nothing imported by the test session
(pytest plugins, conftest's MUJOCO_GL) can hide a change or cause one.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("tensegrity_mj", "analytic", "validation")

#: Runs in the child. MuJoCo, matplotlib, numpy and the optional engines' packages are imported
#: first and the state is snapshotted after them: what *they* do at import (``import mujoco``
#: with MUJOCO_GL=egl sets PYOPENGL_PLATFORM, docs/rendering.md; ``import gymnasium`` sets
#: PYGAME_HIDE_SUPPORT_PROMPT) is theirs, not ours.
_CHILD = r"""
import importlib, json, os, pkgutil, sys
import matplotlib, mujoco, numpy
for third_party in ("gymnasium", "warp", "mujoco_warp", "pydrake", "pybullet", "jsbsim", "osqp"):
    try:
        importlib.import_module(third_party)
    except ImportError:
        pass

def state():
    return {"env": dict(os.environ), "warning_handler": repr(mujoco.get_mju_user_warning()),
            "backend": matplotlib.rcParams._get_backend_or_none(),
            "pyplot": "matplotlib.pyplot" in sys.modules,
            "numpy_err": numpy.geterr(), "numpy_print": repr(numpy.get_printoptions())}

before = state()
imported, skipped = [], {}
for pkg in PACKAGES:
    root = importlib.import_module(pkg)
    names = [pkg] + [m.name for m in pkgutil.walk_packages(root.__path__, pkg + ".")]
    for name in names:
        if name.endswith("__main__"):  # runs the CLI: not a module to import
            continue
        try:
            importlib.import_module(name)
            imported.append(name)
        except ImportError as exc:  # an optional extra that is not installed (named in the report)
            if exc.name and exc.name.split(".")[0] in PACKAGES:
                raise
            skipped[name] = str(exc)
print(json.dumps({"before": before, "after": state(), "imported": imported, "skipped": skipped}))
"""


def run_child(code: str, env: dict) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def clean_env() -> dict:
    """This process's environment without the GL variables conftest or a user may have set."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "MPLBACKEND")
    }
    return env


@pytest.mark.slow
@pytest.mark.parametrize("mujoco_gl", [None, "egl"])
def test_importing_every_module_changes_no_process_state(mujoco_gl):
    env = clean_env()
    if mujoco_gl:
        env["MUJOCO_GL"] = mujoco_gl
    out = run_child(f"PACKAGES = {PACKAGES!r}\n" + _CHILD, env)
    before, after = out["before"], out["after"]
    assert len(out["imported"]) > 40, out[
        "imported"
    ]  # the walk found the package, not an empty tree
    for key in before:
        assert after[key] == before[key], (
            key,
            {
                k: (before[key].get(k), after[key].get(k))
                for k in set(before[key]) | set(after[key])
                if before[key].get(k) != after[key].get(k)
            }
            if isinstance(before[key], dict)
            else (before[key], after[key]),
        )
    assert (
        before["backend"] is None and not before["pyplot"]
    )  # nothing chose a backend, nothing loaded pyplot


@pytest.mark.slow
def test_rendering_leaves_the_environment_as_it_was():
    """A frame drawn with the GL backend chosen automatically (MUJOCO_GL unset) leaves os.environ
    unchanged: the probe runs in a child with its own environment, and the PYOPENGL_PLATFORM that
    mujoco.egl/osmesa set on import is restored."""
    code = r"""
import json, os
import mujoco
before = dict(os.environ)
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.model.mjcf import generate
from tensegrity_mj.outputs import render
try:
    fr = render.FrameRenderer(mujoco.MjModel.from_xml_string(generate().xml), 160, 120)
except TensegrityError as exc:
    print(json.dumps({"skip": str(exc)}))
    raise SystemExit(0)
data = mujoco.MjData(fr.model)
mujoco.mj_forward(fr.model, data)
img = fr.render(data)
fr.close()
after = dict(os.environ)
print(json.dumps({"changed": {k: (before.get(k), after.get(k)) for k in set(before) | set(after)
                              if before.get(k) != after.get(k)}, "std": float(img.std()),
                  "backend": render.gl_backend()}))
"""
    out = run_child(code, clean_env())
    if "skip" in out:  # pragma: no cover (machines with EGL or OSMesa do not get here)
        pytest.skip(out["skip"])
    assert out["changed"] == {} and out["std"] > 1.0, out


@pytest.mark.slow
@pytest.mark.parametrize(
    "module",
    [
        "analytic",
        "analytic.statics",
        "analytic.bounds",
        "analytic.dynamics",
        "analytic.integrate",
        "analytic.kinematics",
    ],
)
def test_analytic_loads_no_engine_and_no_mjcf_generator(module):
    code = (
        f"import importlib, json, sys\nimportlib.import_module({module!r})\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', "
        "'mujoco_warp', 'pydrake', 'pybullet', 'warp') or "
        "m.startswith('tensegrity_mj.model.mjcf') or m.startswith('tensegrity_mj.plants'))))"
    )
    assert run_child(code, clean_env()) == []
