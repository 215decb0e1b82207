"""Memory a run will need, estimated before it starts, against what this machine can give it.

A closed-loop run keeps every step's history (:class:`~tensegrity_mj.loop.stepper.RunResult`:
604 bytes per plant step, ``tests/test_budget.py`` checks the figure against a run) and its desired
motion (t, q^d, q̇^d, q̈^d: 152 bytes per step); the loop's own buffers and the summaries' temporaries
about double that (measured: a flight's peak resident memory grows by 1.37 MB per simulated second
at 1 ms steps, against 1.51 MB estimated here). A flight adds, per aircraft sample (1/120 s), the
aircraft's motion, both stimuli and perceived signals and the MPC's reference state (≤ 600 bytes).

:func:`require_fits` refuses a run whose estimate exceeds the memory available (the smallest of the
kernel's ``MemAvailable``, the cgroup's limit and the address-space limit) with a one-line error
that says how long a run fits. Nothing is measured on import.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from .errors import TensegrityError

RECORD_BYTES_PER_STEP = 604  #: RunResult's histories per plant step
DESIRED_BYTES_PER_STEP = 8 * (1 + 3 * 6)  #: t, q^d, q̇^d, q̈^d
WORKING_FACTOR = 2.0  #: the loop's buffers and the summaries' temporaries, on top of what is kept
FLIGHT_BYTES_PER_SAMPLE = (
    600  #: per aircraft sample: its motion, stimuli, perceived signals, MPC reference
)


def bytes_per_step() -> float:
    """Estimated peak bytes per plant step of a closed-loop run (histories, desired motion, working
    copies)."""
    return WORKING_FACTOR * (RECORD_BYTES_PER_STEP + DESIRED_BYTES_PER_STEP)


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room() -> int | None:
    """What the cgroup (v2, else v1) still allows this process's group, or None without a limit."""
    for limit, used in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
        ),
    ):
        try:
            text = Path(limit).read_text().strip()
            if text == "max" or int(text) >= 1 << 60:
                return None
            return max(0, int(text) - int(Path(used).read_text().strip()))
        except (OSError, ValueError):
            continue
    return None


def available_memory() -> int | None:
    """Bytes a new run may use here: the least of MemAvailable, the cgroup's room and RLIMIT_AS
    (None: unknown)."""
    candidates = [_meminfo_available(), _cgroup_room()]
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            candidates.append(soft)
    except (ImportError, OSError, ValueError):  # no such limit on this platform
        pass
    if all(c is None for c in candidates):
        with_pages = getattr(os, "sysconf_names", {})
        if "SC_AVPHYS_PAGES" in with_pages and "SC_PAGE_SIZE" in with_pages:
            candidates.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    known = [c for c in candidates if c is not None]
    return min(known) if known else None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def require_fits(
    what: str,
    seconds: float,
    bytes_per_second: float,
    way_out: str,
    *,
    available: int | None = None,
) -> None:
    """Raise a one-line :class:`TensegrityError` if ``seconds`` of ``what`` at ``bytes_per_second``
    would not fit.

    ``way_out`` completes the sentence "... at most N s fits: ``way_out``" (e.g. "fly a
    shorter --duration"). ``available`` defaults to :func:`available_memory`; unknown memory is not
    refused.
    """
    room = available_memory() if available is None else available
    need = seconds * bytes_per_second
    if room is None or need <= room:
        return
    fits = math.floor(room / bytes_per_second)
    raise TensegrityError(
        f"{what} of {seconds:.3g} s would need about {_gb(need)} ({bytes_per_second / 1e6:.3g} MB "
        f"per simulated second) and {_gb(room)} are available: at most about {fits:.3g} s fits; "
        f"{way_out}"
    )
