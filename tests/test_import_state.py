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
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def clean_env() -> dict:
    """This process's environment without the GL variables conftest or a user may have set."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "MPLBACKEND")}
    return env


@pytest.mark.parametrize("mujoco_gl", [None, "egl"])
def test_importing_every_module_changes_no_process_state(mujoco_gl):
    env = clean_env()
    if mujoco_gl:
        env["MUJOCO_GL"] = mujoco_gl
    out = run_child(f"PACKAGES = {PACKAGES!r}\n" + _CHILD, env)
    before, after = out["before"], out["after"]
    assert len(out["imported"]) > 40, out["imported"]  # the walk found the package, not an empty tree
    for key in before:
        assert after[key] == before[key], (key, {k: (before[key].get(k), after[key].get(k)) for k in
                                                 set(before[key]) | set(after[key])
                                                 if before[key].get(k) != after[key].get(k)}
                                           if isinstance(before[key], dict) else (before[key], after[key]))
    assert before["backend"] is None and not before["pyplot"]  # nothing chose a backend, nothing loaded pyplot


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


@pytest.mark.parametrize("module", ["analytic", "analytic.statics", "analytic.bounds", "analytic.dynamics",
                                    "analytic.integrate", "analytic.kinematics"])
def test_analytic_loads_no_engine_and_no_mjcf_generator(module):
    code = (f"import importlib, json, sys\nimportlib.import_module({module!r})\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'mujoco_warp', "
            "'pydrake', 'pybullet', 'warp') or m.startswith('tensegrity_mj.model.mjcf') or "
            "m.startswith('tensegrity_mj.plants'))))")
    assert run_child(code, clean_env()) == []


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere in its body (a function's lazy import counts: it
    is a cycle all the same, only deferred), read from the source with :mod:`ast`; edges to a module's own
    parent packages are left out (importing a submodule loads its package first: not a cycle of ours)."""
    import ast

    files = {}
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in files.items():
        base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                prefix = ".".join(base[:len(base) - node.level + 1] + [node.module or ""]).strip(".") \
                    if node.level else node.module
                targets.update([prefix] + [f"{prefix}.{a.name}" for a in node.names])
        graph[name] = {t for t in targets if t in files and t != name and not name.startswith(t + ".")}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm, iterative)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        x = stack.pop()
                        on_stack.discard(x)
                        comp.add(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(comp)
            elif w not in index:
                index[w] = low[w] = len(index)
                stack.append(w)
                on_stack.add(w)
                work.append((w, iter(sorted(graph[w]))))
            elif w in on_stack:
                low[v] = min(low[v], index[w])
    return out


#: cycles that predate this test, to be broken where their modules are reworked (the loop's move into new
#: folders, the validation report): the test fails on any other, so no new one comes in
KNOWN_CYCLES = ({"tensegrity_mj.loop.closed_loop", "tensegrity_mj.loop.fast_path"},
                {"validation.report", "validation.suite"})


def test_import_graph_finds_a_cycle():
    # the finder on a hand-made graph: a -> b -> c -> a is one cycle, d -> a is not part of it
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]


def test_no_new_module_import_cycles():
    graph = import_graph()
    assert "tensegrity_mj.flight.cueing_mpc" in graph["tensegrity_mj.flight.cueing"]  # the graph sees imports
    new = [c for c in import_cycles(graph) if c not in KNOWN_CYCLES]
    assert not new, f"modules that import each other (directly or through others): {new}"
