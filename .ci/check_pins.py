"""Fail when the installed packages are not the ones pinned in .ci/constraints.txt.

Walks the requirement closure of tensegrity-mj with the extras that `make test` installs
(every dependency, direct or not, whose marker applies here) and compares each installed
version with its pin. A package in the closure without a pin, a pin that differs from what is
installed, and a pin that nothing needs are all errors: each one means a fresh machine would not
get what this one has. Exit status 1 with one line per problem, 0 when all agree.

    python .ci/check_pins.py .ci/constraints.txt test,dask,perf,gym,engines,flight
"""

from __future__ import annotations

import sys
from importlib import metadata

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name


def read_pins(path: str) -> dict[str, str]:
    pins = {}
    for line in open(path, encoding="utf-8"):
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            if not version:
                raise SystemExit(f"{path}: '{line}' is not an exact pin (NAME==VERSION)")
            pins[canonicalize_name(name)] = version.strip()
    return pins


def closure(root: str, extras: set[str]) -> set[str]:
    """Canonical names of every installed distribution that ``root[extras]`` needs."""
    seen: set[str] = set()
    todo = [(root, frozenset(extras))]
    while todo:
        name, wanted = todo.pop()
        key = (canonicalize_name(name), wanted)
        if key in seen:
            continue
        seen.add(key)
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue  # reported by the caller as missing
        for text in dist.requires or []:
            req = Requirement(text)
            envs = [{"extra": e} for e in wanted] or [{"extra": ""}]
            if req.marker is None or any(req.marker.evaluate(env) for env in envs):
                todo.append((req.name, frozenset(req.extras)))
    return {name for name, _ in seen} - {canonicalize_name(root)}


def main(argv: list[str]) -> int:
    path, extras = argv[0], set(filter(None, argv[1].split(","))) if len(argv) > 1 else set()
    pins = read_pins(path)
    needed = closure("tensegrity-mj", extras)
    problems = []
    for name in sorted(needed):
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            problems.append(f"{name} is needed but not installed")
            continue
        if name not in pins:
            problems.append(f"{name} {installed} is installed but not pinned")
        elif pins[name] != installed:
            problems.append(f"{name} is {installed} here but {path} pins {pins[name]}")
    problems += [
        f"{name}=={pins[name]} is pinned but nothing installed needs it"
        for name in sorted(set(pins) - needed)
    ]
    for p in problems:
        print(f"check_pins: {p}", file=sys.stderr)
    if problems:
        print(
            f"check_pins: the environment differs from {path}: reinstall with `make venv` "
            "(a fresh .venv: `make clean venv`), or, for a deliberate upgrade, `make lock`, "
            "regenerate the models and re-run the validation",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
