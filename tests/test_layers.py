"""The package's layers, read from its source: no import cycles, ``analytic`` alone, stage order.

The graph is built from the import statements of every module of ``tensegrity_mj``,
``analytic`` and ``validation`` (ast: nothing is imported or run), those inside functions
included, since a deferred import is still a dependency. ``from pkg import name`` counts as an
edge to the submodule ``pkg.name`` when there is one, else to ``pkg``; a package's
``__init__`` is not imported by its submodules' edges (Python runs it first, whatever the
direction of the dependency).
"""

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("tensegrity_mj", "analytic", "validation")
#: what ``analytic`` may import from outside itself: the standard library and its numerical stack
ANALYTIC_MAY_IMPORT = {"numpy", "scipy", "numba"}
#: the stages, first to last: a module imports only from its own stage or earlier ones
#: (``cli`` and the ``gym`` front end are last; the top-level utilities come before every stage)
LAYERS = (
    ("analytic",),
    (
        "tensegrity_mj.errors",
        "tensegrity_mj.checks",
        "tensegrity_mj.io",
        "tensegrity_mj.provenance",
        "tensegrity_mj",
    ),
    ("tensegrity_mj.model",),
    ("tensegrity_mj.flight",),
    (
        "tensegrity_mj.control",
        "tensegrity_mj.tension_distribution",
        "tensegrity_mj.all_tendon_control",
    ),
    ("tensegrity_mj.plants",),
    ("tensegrity_mj.loop",),
    ("tensegrity_mj.compiled",),
    ("tensegrity_mj.studies", "tensegrity_mj.stewart", "tensegrity_mj.workspace"),
    ("validation", "tensegrity_mj.live"),
    ("tensegrity_mj.outputs",),
    (
        "tensegrity_mj.cli",
        "tensegrity_mj.gym",
        "tensegrity_mj.__main__",
        "tensegrity_mj.live.server",
        "tensegrity_mj.live.view",
    ),
)


def modules() -> dict[str, tuple[Path, bool]]:
    """Every module of the packages: dotted name → (file, whether it is a package's __init__)."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((REPO / pkg).rglob("*.py")):
            parts = list(f.relative_to(REPO).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    return out


def _absolute(module: str | None, level: int, current: str, is_pkg: bool) -> str:
    if not level:
        return module or ""
    base = current.split(".")[: (len(current.split(".")) if is_pkg else -1) or None]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def imports(mods) -> dict[str, set[str]]:
    """Module → the names it imports (ours as module names, others as their top-level package)."""
    graph = {}
    for name, (path, is_pkg) in mods.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(node.module, node.level, name, is_pkg)
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                found.update(subs if len(subs) == len(node.names) else [*subs, base])
        graph[name] = {_ours(t, mods) for t in found} - {name}
    return graph


def _ours(target: str, mods) -> str:
    """The module of ours that ``target`` names (its longest prefix), or its top-level package."""
    parts = target.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in mods:
            return ".".join(parts[:n])
    return parts[0]


def cycles(graph) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next((w for w in it if w in graph), None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def layer(module: str) -> int:
    """The stage of ``module``: the layer with the longest matching prefix."""
    best, rank = -1, None
    for i, names in enumerate(LAYERS):
        for prefix in names:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), i
    assert rank is not None, f"{module} is in no layer: add it to LAYERS"
    return rank


@pytest.fixture(scope="module")
def graph():
    return imports(modules())


def test_the_graph_sees_the_imports_it_should():
    # a cycle and an upward import the checks below must catch, in a graph of three modules
    fake = {"a.x": {"a.y"}, "a.y": {"a.x", "numpy"}, "a.z": set()}
    assert cycles(fake) == [["a.x", "a.y"]] and cycles({"a.x": {"a.y"}, "a.y": set()}) == []
    mods = modules()
    g = imports(mods)
    # deferred imports count; `from . import name` is the submodule, not the package
    assert "tensegrity_mj.compiled.fast_path" in g["tensegrity_mj.compiled.closed_loop"]
    assert "tensegrity_mj.compiled.kernels" in g["tensegrity_mj.compiled.fast_path"]
    assert "analytic" not in g["analytic.integrate"]


#: the one cycle left on this branch, the classical and MPC cueing importing each other: it is
#: being taken apart elsewhere; delete this entry once that lands (any other cycle fails now)
PENDING: list[list[str]] = []  # cycles known and not yet broken: none


def test_no_module_import_cycles(graph):
    assert [c for c in cycles(graph) if c not in PENDING] == []


def test_analytic_imports_nothing_outside_itself(graph):
    stdlib = set(sys.stdlib_module_names)
    for name, targets in graph.items():
        if name == "analytic" or name.startswith("analytic."):
            outside = {t for t in targets if not (t == "analytic" or t.startswith("analytic."))}
            assert outside <= stdlib | ANALYTIC_MAY_IMPORT, (
                f"{name} imports {sorted(outside - stdlib)}"
            )


def test_every_import_goes_to_the_same_stage_or_an_earlier_one(graph):
    ours = set(graph)
    upward = sorted(
        f"{m} (stage {layer(m)}) imports {t} (stage {layer(t)})"
        for m, targets in graph.items()
        for t in targets
        if t in ours and layer(t) > layer(m)
    )
    assert upward == []
