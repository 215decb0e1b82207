"""The wrench-feasible workspace of a design: the poses its tendons can hold, and why others fail.

A pose q (paper coordinates, rigid structure) is **feasible** when

* every pair of bar axes is at least ``clearance`` apart (the 15 pairs, exact segment
  distances), and
* at rest with the cabin accelerating anywhere in the envelope (below), tensions exist with
  T_min ≤ T ≤ T_max for *every* tendon and A(q) T = w(q), the force the cabin needs:

      w = −Ĝ − [Ωᵀ J α; M_t a],

  from M q̈ + A T + Ĝ = 0 (``docs/conventions.md``; A = ∂l/∂q, Ω the map of eq 3) with the
  body angular acceleration α (rad/s², in the cabin frame) and the linear acceleration a
  (m/s², in e). The envelope is the box |α_i| ≤ ``ang_accel``, |a_i| ≤ ``accel``; the set of
  forces A·[T_min, T_max]¹² is convex, so the box is covered when its 2⁶ corners are (each
  corner is one more tension problem).

Which tendons the controller commands decides the question. With all twelve active it is the
tension distribution's: :func:`~tensegrity_mj.tension_distribution.distribute` (feasible
exactly where an LP is). With an active subset (the paper's six saddles), the others keep
their prestress rest lengths, so their tensions follow from the pose by the tendon law; they
must lie within the bounds themselves, and the active ones carry w − A^p T^p.

Each infeasible pose is given the constraint that binds: ``bar clearance``, ``tension
floor`` (no tensions even without the ceiling), ``tension ceiling`` (none even without the
floor), ``tension floor and ceiling`` (each alone could be met, not both), or ``no
equilibrium`` (A, or A^a, of rank < 6).

**Ranges**: along each coordinate from q_g, the first exit: a scan outward on a grid of
0.05° / 1 mm (every grid pose is checked, so no infeasible sliver wider than a step is
jumped), then bisection of the bracket to 1/1000 of a step. **Slices** are grids of poses;
the **reachable volume** at q_g's orientation is the grid cells connected to q_g's.
Poses are checked in chunks, vectorised, on the sweep's executor (a process pool or Dask).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from .checks import nonnegative, positive
from .errors import InfeasibleError, TensegrityError
from .tension_distribution import SINGULAR, distribute

FEASIBLE, FLOOR, CEILING, FLOOR_AND_CEILING, CLEARANCE, NO_EQUILIBRIUM, TENSION = range(7)
#: the binding constraints' names by code; TENSION: a tension bound, not yet told which
BINDING_NAMES = (
    "feasible",
    "tension floor",
    "tension ceiling",
    "tension floor and ceiling",
    "bar clearance",
    "no equilibrium",
    "tension bounds",
)
AXES = ("psi", "phi", "theta", "X", "Y", "Z")
ANGLE_STEP = math.radians(0.05)  #: scan grid of the angles, rad
LENGTH_STEP = 1e-3  #: scan grid of the positions, m
#: scan limits from q_g: the Euler angles' own range (φ, θ short of ±90°, where det Ω = 0)
#: and, for positions, twice the bar length (farther, the bars cannot reach)
ANGLE_LIMITS = (math.pi, math.radians(89.0), math.radians(89.0))
CHUNK = 4000  #: poses per vectorised call (× the envelope's corners rows of tension problems)
SLICE_POINTS = 101  #: grid points per side of a slice
VOLUME_CELL = 0.05  #: cell of the reachable-volume grid, m
_BAR_PAIRS = np.array(list(itertools.combinations(range(6), 2)))
ALL_TENDONS = tuple(range(1, 13))
PAPER_SIX = (1, 2, 3, 4, 5, 6)


@dataclasses.dataclass(frozen=True)
class WorkspaceSettings:
    """What a feasible pose must satisfy (SI: N, m, m/s², rad/s²)."""

    active: tuple = ALL_TENDONS  #: tendons the controller commands (paper numbers); ≥ 6
    t_min: float = 50.0
    t_max: float = 10000.0
    clearance: float = 0.2  #: least distance between bar axes
    accel: float = 0.0  #: linear acceleration envelope, per axis of e
    ang_accel: float = 0.0  #: angular acceleration envelope, per axis of the cabin frame

    def __post_init__(self):
        active = tuple(sorted(int(a) for a in self.active))
        distinct = len(set(active)) == len(active) and all(1 <= a <= 12 for a in active)
        if len(active) < 6 or not distinct:
            raise TensegrityError(
                "the active tendons must be six or more distinct numbers in "
                f"1..12, got {list(self.active)}"
            )
        object.__setattr__(self, "active", active)
        lo = nonnegative("--t-min", self.t_min, "N")
        hi = positive("--t-max", self.t_max, "N")
        if not hi > lo:
            raise TensegrityError(f"--t-max must exceed --t-min = {lo:g} N, got {hi:g}")
        object.__setattr__(self, "t_min", lo)
        object.__setattr__(self, "t_max", hi)
        object.__setattr__(self, "clearance", nonnegative("--clearance", self.clearance, "m"))
        object.__setattr__(self, "accel", nonnegative("--accel", self.accel, "m/s^2"))
        object.__setattr__(self, "ang_accel", nonnegative("--ang-accel", self.ang_accel, "rad/s^2"))

    def with_active(self, active) -> WorkspaceSettings:
        return dataclasses.replace(self, active=tuple(active))

    def as_dict(self) -> dict:
        return {
            "active": list(self.active),
            "t_min": self.t_min,
            "t_max": self.t_max,
            "clearance": self.clearance,
            "accel": self.accel,
            "ang_accel_deg": math.degrees(self.ang_accel),
        }


def acceleration_corners(settings: WorkspaceSettings) -> np.ndarray:
    """The envelope's corners (C, 6): [α (3, cabin frame), a (3, e)]; one zero row without one."""
    b, a = settings.ang_accel, settings.accel
    ang = [(-b, b)] * 3 if b > 0 else [(0.0,)] * 3
    lin = [(-a, a)] * 3 if a > 0 else [(0.0,)] * 3
    return np.array(list(itertools.product(*ang, *lin)), dtype=float)


class PoseChecker:
    """Feasibility and the binding constraint of poses, for one design and settings."""

    def __init__(self, design, settings: WorkspaceSettings):
        from analytic.kinematics import Kinematics

        self.design = design
        self.settings = settings
        self.kin = Kinematics(design, "rigid")
        self.active = np.array(settings.active) - 1
        self.passive = np.setdiff1d(np.arange(12), self.active)
        self.rest = np.asarray(design.prestress.rest_lengths, dtype=float)
        self.corners = acceleration_corners(settings)
        self.inertia = np.diag(np.asarray(design.inertia, dtype=float))

    def required_forces(self, poses) -> np.ndarray:
        """w (N, C, 6) for each pose and envelope corner: −Ĝ − [Ωᵀ J α; M_t a]."""
        from analytic.dynamics import omega_matrix

        d = self.design
        alpha, accel = self.corners[:, :3], self.corners[:, 3:]
        torque = np.einsum("nji,jk,ck->nci", omega_matrix(poses), self.inertia, alpha)  # Ωᵀ J α
        w = np.zeros((len(poses), len(self.corners), 6))
        w[..., :3] = -torque
        w[..., 3:] = -d.mass * accel
        w[..., 5] -= d.mass * d.gravity
        return w

    def clearances(self, poses) -> np.ndarray:
        """Least distance between any two bar axes (N,), m."""
        from .model.geometry import segment_distances

        bottom, top = self.kin.bar_endpoints(poses)  # (N, 6, 3) each
        i, j = _BAR_PAIRS[:, 0], _BAR_PAIRS[:, 1]
        d = segment_distances(
            bottom[:, i].reshape(-1, 3),
            top[:, i].reshape(-1, 3),
            bottom[:, j].reshape(-1, 3),
            top[:, j].reshape(-1, 3),
        )
        return d.reshape(len(poses), len(_BAR_PAIRS)).min(axis=1)

    def classify(self, poses, *, name: bool = True) -> np.ndarray:
        """The binding constraint's code per pose (N,): FEASIBLE, FLOOR, … (:data:`BINDING_NAMES`).

        ``name=False`` leaves infeasible tensions as TENSION, without telling which bound
        binds (two more tension problems per such pose): enough for a yes or no.
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        out = np.empty(len(poses), dtype=np.int8)
        for lo in range(0, len(poses), CHUNK):
            out[lo : lo + CHUNK] = self._classify_chunk(poses[lo : lo + CHUNK], name)
        return out

    def _classify_chunk(self, poses, name: bool) -> np.ndarray:
        code = np.full(len(poses), CLEARANCE, dtype=np.int8)
        clear = np.nonzero(self.clearances(poses) >= self.settings.clearance)[0]
        if clear.size:  # the tensions only where the bars clear
            code[clear] = self._tension_chunk(poses[clear], name)
        return code

    def _tension_chunk(self, poses, name: bool) -> np.ndarray:
        s = self.settings
        code = np.full(len(poses), FEASIBLE, dtype=np.int8)
        lengths, jac = self.kin.lengths_and_jacobian(poses)
        w = self.required_forces(poses)  # (N, C, 6)
        if self.passive.size:
            lr = self.rest[self.passive]
            t_pas = np.maximum(self.design.stiffness / lr * (lengths[:, self.passive] - lr), 0.0)
            code[(t_pas > s.t_max).any(axis=1)] = CEILING
            code[(t_pas < s.t_min).any(axis=1)] = FLOOR
            w = w - np.einsum("nmp,np->nm", jac[:, :, self.passive], t_pas)[:, None, :]
        a_act = np.broadcast_to(jac[:, None][..., self.active], w.shape + (self.active.size,))
        tension = tension_codes(a_act, w, s.t_min, s.t_max, name=name)  # (N, C)
        failing = tension != FEASIBLE
        rows = np.arange(len(poses))
        first = np.where(failing.any(axis=1), tension[rows, np.argmax(failing, axis=1)], FEASIBLE)
        return np.where(code == FEASIBLE, first, code)


def tension_codes(A, f, t_min, t_max, *, name: bool = True) -> np.ndarray:
    """Per row (...,) of A T = f: FEASIBLE, or which bound binds (each tested with the other open;
    TENSION without ``name``)."""
    d = distribute(A, f, t_min, t_max)
    code = np.where(d.feasible, FEASIBLE, NO_EQUILIBRIUM).astype(np.int8)
    bad = ~d.feasible & (d.status != SINGULAR)
    if not name:
        code[bad] = TENSION
    elif bad.any():
        floor_alone = ~distribute(A[bad], f[bad], t_min, np.inf).feasible
        ceiling_alone = ~distribute(A[bad], f[bad], -np.inf, t_max).feasible
        code[bad] = np.where(
            floor_alone & ~ceiling_alone,
            FLOOR,
            np.where(ceiling_alone & ~floor_alone, CEILING, FLOOR_AND_CEILING),
        )
    return code


# ----------------------------------------------------------------------------- parallel chunks
@dataclasses.dataclass(frozen=True)
class _Task:
    design: object
    settings: WorkspaceSettings
    poses: np.ndarray
    name: bool = True


def _classify_task(task: _Task) -> np.ndarray:
    """One chunk of poses in a worker (module level: it travels to a pool or Dask by name)."""
    return PoseChecker(task.design, task.settings).classify(task.poses, name=task.name)


@dataclasses.dataclass(frozen=True)
class Executor:
    """Where chunks of poses are checked: the sweep's executors ('local' pool, 'dask')."""

    name: str = "local"
    workers: int | None = 1
    scheduler: str | None = None
    chunk: int = 20000  #: poses per task

    def classify(
        self, design, settings: WorkspaceSettings, poses, *, name: bool = True
    ) -> np.ndarray:
        from .studies.sweep import map_ordered

        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        tasks = [
            _Task(design, settings, poses[lo : lo + self.chunk], name)
            for lo in range(0, len(poses), self.chunk)
        ]
        if len(tasks) == 1 and self.name == "local":
            return _classify_task(tasks[0])
        parts = map_ordered(
            _classify_task, tasks, self.name, workers=self.workers, scheduler=self.scheduler
        )
        return np.concatenate(parts) if parts else np.zeros(0, np.int8)


# ----------------------------------------------------------------------------------- ranges
@dataclasses.dataclass(frozen=True)
class AxisRange:
    """First exit from q_g along one coordinate: signed excursions and what binds at each end."""

    lower: float  #: rad or m (≤ 0)
    upper: float  #: rad or m (≥ 0)
    lower_limit: str
    upper_limit: str

    def as_dict(self, axis: int) -> dict:
        scale = math.degrees(1.0) if axis < 3 else 1.0
        return {
            "lower": self.lower * scale,
            "upper": self.upper * scale,
            "lower_limit": self.lower_limit,
            "upper_limit": self.upper_limit,
        }


def scan_limits(design) -> np.ndarray:
    """How far each coordinate is scanned from q_g (rad, m)."""
    return np.array([*ANGLE_LIMITS, *(2.0 * design.bar_length,) * 3])


def axis_ranges(
    design, settings: WorkspaceSettings, q_g, executor: Executor | None = None, block: int = 128
) -> list[AxisRange]:
    """The first-exit range along each of ψ, φ, θ, X, Y, Z from ``q_g``.

    Every direction scans its grid outward in blocks, ``block`` steps first and twice as many
    each round (all open directions in one call per round), until it finds an infeasible
    pose; the last bracket is then bisected.
    """
    executor = executor or Executor()
    checker = PoseChecker(design, settings)
    code0 = int(checker.classify(np.asarray(q_g)[None])[0])
    if code0 != FEASIBLE:
        raise InfeasibleError(
            f"the equilibrium q_g is not feasible with these settings ({BINDING_NAMES[code0]})"
        )
    steps = np.array([ANGLE_STEP] * 3 + [LENGTH_STEP] * 3)
    limits = scan_limits(design)
    n_max = np.floor(limits / steps).astype(int)
    dirs = [(k, sgn) for k in range(6) for sgn in (-1.0, 1.0)]
    exit_step = {d: None for d in dirs}  # first infeasible grid step, and its code
    start = 1
    while any(exit_step[d] is None and start <= n_max[d[0]] for d in dirs):
        todo = [d for d in dirs if exit_step[d] is None and start <= n_max[d[0]]]
        js = np.arange(start, start + block)
        poses, owner = [], []
        for d in todo:
            j = js[js <= n_max[d[0]]]
            p = np.tile(q_g, (len(j), 1))
            p[:, d[0]] += d[1] * j * steps[d[0]]
            poses.append(p)
            owner.append(j)
        codes = executor.classify(design, settings, np.concatenate(poses), name=False)
        at = 0
        for d, j in zip(todo, owner, strict=False):
            c = codes[at : at + len(j)]
            at += len(j)
            bad = np.nonzero(c != FEASIBLE)[0]
            if bad.size:
                exit_step[d] = (int(j[bad[0]]), int(c[bad[0]]))
        start += block
        block *= 2
    return _refined(checker, q_g, dirs, exit_step, steps, limits)


def _refined(
    checker: PoseChecker, q_g, dirs, exit_step, steps, limits, iterations: int = 10
) -> list[AxisRange]:
    """Bisect each direction's bracket [last feasible, first infeasible] to step/2^10."""
    live = [d for d in dirs if exit_step[d] is not None]
    lo = {d: (exit_step[d][0] - 1) * steps[d[0]] for d in live}  # feasible
    hi = {d: exit_step[d][0] * steps[d[0]] for d in live}  # infeasible
    code = {}
    for _ in range(iterations if live else 0):
        mid = {d: 0.5 * (lo[d] + hi[d]) for d in live}
        poses = np.tile(q_g, (len(live), 1))
        for i, d in enumerate(live):
            poses[i, d[0]] += d[1] * mid[d]
        codes = checker.classify(poses, name=False)
        for i, d in enumerate(live):
            if codes[i] == FEASIBLE:
                lo[d] = mid[d]
            else:
                hi[d] = mid[d]
    if live:  # name what binds at the first infeasible end of each bracket
        poses = np.tile(q_g, (len(live), 1))
        for i, d in enumerate(live):
            poses[i, d[0]] += d[1] * hi[d]
        code = dict(zip(live, (int(c) for c in checker.classify(poses)), strict=False))
    out = []
    for k in range(6):
        ends = []
        for sgn in (-1.0, 1.0):
            d = (k, sgn)
            if exit_step[d] is None:
                ends.append((sgn * limits[k], f"none within the scan ({_scan_text(k, limits[k])})"))
            else:
                ends.append((sgn * lo[d], BINDING_NAMES[code[d]]))
        out.append(AxisRange(ends[0][0], ends[1][0], ends[0][1], ends[1][1]))
    return out


def _scan_text(axis: int, limit: float) -> str:
    return f"±{math.degrees(limit):g} deg" if axis < 3 else f"±{limit:g} m"


# ----------------------------------------------------------------------------------- slices
@dataclasses.dataclass(frozen=True)
class Slice:
    """A 2-D grid of poses through q_g: binding codes (n_b, n_a) over axes ``a`` and ``b``."""

    name: str
    axis_a: int
    axis_b: int
    values_a: np.ndarray  #: excursions from q_g (rad or m)
    values_b: np.ndarray
    fixed: np.ndarray  #: the pose the slice passes through (6,)
    codes: np.ndarray  #: (len(values_b), len(values_a))


def slice_specs(design, q_g) -> list[tuple]:
    """(name, axis a, axis b, the pose through which) of the pictures: X–Y at three heights (Z_g
    and ±b/3, D's extent), roll–pitch at q_g's position, X–pitch (the tilt-coordination pair)."""
    specs = []
    third = design.base_side / 3
    for dz, label in ((-third, "Z_g - b/3"), (0.0, "Z_g"), (third, "Z_g + b/3")):
        through = np.array(q_g, dtype=float)
        through[5] += dz
        specs.append((f"X-Y at {label}", 3, 4, through))
    specs.append(("roll-pitch at q_g's position", 1, 2, np.array(q_g, dtype=float)))
    specs.append(("X-pitch", 3, 2, np.array(q_g, dtype=float)))
    return specs


def compute_slice(
    design, settings, name, axis_a, axis_b, through, half_a, half_b, n: int, executor: Executor
) -> Slice:
    va, vb = np.linspace(-half_a, half_a, n), np.linspace(-half_b, half_b, n)
    grid_b, grid_a = np.meshgrid(vb, va, indexing="ij")
    poses = np.tile(through, (grid_a.size, 1))
    poses[:, axis_a] += grid_a.ravel()
    poses[:, axis_b] += grid_b.ravel()
    codes = executor.classify(design, settings, poses).reshape(n, n)
    return Slice(name, axis_a, axis_b, va, vb, np.array(through), codes)


# ----------------------------------------------------------------------------------- volume
@dataclasses.dataclass(frozen=True)
class Volume:
    volume_m3: float
    cell: float  #: grid spacing, m
    cells: int  #: feasible cells connected to q_g's
    box: tuple  #: half-widths (X, Y, Z) of the grid around q_g, m
    touches_box: bool  #: the connected set reaches the grid's edge (then a lower bound)


def reachable_volume(
    design, settings, q_g, ranges: list[AxisRange], executor: Executor, cell: float = 0.05
) -> Volume:
    """Volume of the poses at q_g's orientation connected to q_g through feasible grid cells.

    A flood fill from q_g's cell over face neighbours: each round checks, in one call, the
    unvisited neighbours of the cells found feasible in the last, so only the reachable cells
    and their rim are ever checked. The grid starts at 1.5 × the largest translational
    excursion each way and grows by half whenever the fill reaches its edge (up to the scan
    limits, where ``touches_box`` then says the volume is a lower bound). A cell counts when its
    centre is feasible: the volume's error is of the order of the surface times cell/2 at worst,
    and far less where the errors of opposite sides cancel (paper's design: 0.1 m and 0.05 m
    cells differ by 1 % for all twelve, 3 % for the six).
    """
    half = np.array([1.5 * max(-r.lower, r.upper, 4 * cell) for r in ranges[3:]])
    cap = np.ceil(scan_limits(design)[3:] / cell).astype(int)
    n = np.minimum(np.ceil(half / cell).astype(int), cap)
    state = np.zeros(tuple(2 * n + 1), dtype=np.int8)  # 0 unseen, 1 feasible, 2 infeasible
    state[tuple(n)] = 1
    frontier = n[None].copy()
    faces = np.vstack([np.eye(3, dtype=int), -np.eye(3, dtype=int)])
    while len(frontier):
        cand = np.unique((frontier[:, None, :] + faces).reshape(-1, 3), axis=0)
        beyond = ((cand < 0) | (cand >= np.array(state.shape))).any(axis=0)  # per axis
        grow = np.where(beyond, np.minimum(np.ceil(n * 1.5).astype(int), cap) - n, 0)
        if grow.any():
            state = np.pad(state, [(g, g) for g in grow])
            n, frontier, cand = n + grow, frontier + grow, cand + grow
        outside = (cand < 0).any(axis=1) | (cand >= np.array(state.shape)).any(axis=1)
        cand = cand[~outside]
        cand = cand[state[tuple(cand.T)] == 0]
        if not len(cand):
            break
        poses = np.tile(q_g, (len(cand), 1))
        poses[:, 3:] += (cand - n) * cell
        ok = executor.classify(design, settings, poses, name=False) == FEASIBLE
        state[tuple(cand.T)] = np.where(ok, 1, 2)
        frontier = cand[ok]
    mine = state == 1
    touches = bool(mine[[0, -1]].any() or mine[:, [0, -1]].any() or mine[:, :, [0, -1]].any())
    cells = int(mine.sum())
    return Volume(cells * cell**3, cell, cells, tuple(float(h) for h in n * cell), touches)


# ----------------------------------------------------------------------------------- report
@dataclasses.dataclass
class SchemeResult:
    """Ranges and reachable volume of one active set."""

    settings: WorkspaceSettings
    ranges: list  #: AxisRange per coordinate of q
    volume: Volume | None

    def as_dict(self) -> dict:
        out = {
            "active": list(self.settings.active),
            "ranges": {
                a: r.as_dict(k) for k, (a, r) in enumerate(zip(AXES, self.ranges, strict=False))
            },
        }
        if self.volume is not None:
            out["volume_m3"] = self.volume.volume_m3
            out["volume"] = dataclasses.asdict(self.volume)
        return out


@dataclasses.dataclass
class WorkspaceReport:
    """What ``tensegrity-mj workspace`` measures: the chosen scheme, the one pictured beside it."""

    design: object
    q_g: np.ndarray
    chosen: SchemeResult
    compared: SchemeResult  #: the other column of the pictures (six beside twelve)
    slices: list  #: (six-active Slice, all-twelve Slice) per picture
    domain_half_widths: np.ndarray  #: D around q_g (rad, m)
    poses_checked: int
    seconds: float
    executor: str

    def as_json(self, command=None) -> dict:
        from .provenance import provenance

        q = self.q_g
        return {
            "ranges": self.chosen.as_dict()["ranges"],
            "volume_m3": None if self.chosen.volume is None else self.chosen.volume.volume_m3,
            "settings": {
                **self.chosen.settings.as_dict(),
                "angle_step_deg": math.degrees(ANGLE_STEP),
                "length_step_m": LENGTH_STEP,
                "scan_limits": _scan_dict(self.design),
                "variant": "rigid",
                "executor": self.executor,
            },
            "q_g": {
                "psi_deg": math.degrees(q[0]),
                "phi_deg": math.degrees(q[1]),
                "theta_deg": math.degrees(q[2]),
                "X": float(q[3]),
                "Y": float(q[4]),
                "Z": float(q[5]),
            },
            "volume": (
                None if self.chosen.volume is None else dataclasses.asdict(self.chosen.volume)
            ),
            "compared": self.compared.as_dict(),
            "domain_D": {
                a: (math.degrees(h) if k < 3 else float(h))
                for k, (a, h) in enumerate(zip(AXES, self.domain_half_widths, strict=False))
            },
            "poses_checked": self.poses_checked,
            "design": self.design.as_dict(),
            "design_hash": self.design.digest(),
            "provenance": provenance(self.design, command),
        }


def _scan_dict(design) -> dict:
    lim = scan_limits(design)
    return {
        a: (math.degrees(v) if k < 3 else float(v))
        for k, (a, v) in enumerate(zip(AXES, lim, strict=False))
    }


def compared_active(active) -> tuple:
    """The scheme pictured beside ``active``: the paper's six beside others, twelve beside six."""
    return ALL_TENDONS if tuple(active) == PAPER_SIX else PAPER_SIX


def slice_half_widths(design, results: list[SchemeResult]) -> np.ndarray:
    """Each coordinate's half-width in the pictures: 1.2 × the largest excursion of either scheme,
    at least D's (rad, m)."""
    from .loop.monitors import ANGLE_HALF_WIDTH

    domain = np.array([ANGLE_HALF_WIDTH] * 3 + [design.base_side / 3] * 3)
    reach = np.array(
        [max(max(-res.ranges[k].lower, res.ranges[k].upper) for res in results) for k in range(6)]
    )
    return np.minimum(np.maximum(domain, 1.2 * reach), scan_limits(design))


def measure(
    design,
    settings: WorkspaceSettings,
    executor: Executor | None = None,
    *,
    slices: bool = True,
    slice_points: int | None = None,
    volume_cell: float | None = VOLUME_CELL,
    q_g=None,
) -> WorkspaceReport:
    """Ranges and reachable volume of ``settings.active`` and of the scheme compared with it; the
    slices (:data:`SLICE_POINTS` a side unless given). ``volume_cell=None`` skips the volume."""
    import time

    from analytic.statics import equilibrium

    from .loop.monitors import ANGLE_HALF_WIDTH

    start = time.perf_counter()
    executor = executor or Executor()
    slice_points = slice_points or SLICE_POINTS
    q_g = equilibrium(design).q if q_g is None else np.asarray(q_g, dtype=float)
    counted = _PoseCount(executor)
    results = [
        _scheme(design, settings, q_g, counted, volume_cell, required=True),
        _scheme(
            design,
            settings.with_active(compared_active(settings.active)),
            q_g,
            counted,
            volume_cell,
            required=False,
        ),
    ]
    pictured = []
    if slices:
        half = slice_half_widths(design, results)
        six_first = results if tuple(settings.active) == PAPER_SIX else results[::-1]
        for name, a, b, through in slice_specs(design, q_g):
            pictured.append(
                tuple(
                    compute_slice(
                        design,
                        r.settings,
                        name,
                        a,
                        b,
                        through,
                        half[a],
                        half[b],
                        slice_points,
                        counted,
                    )
                    for r in six_first
                )
            )
    domain = np.array([ANGLE_HALF_WIDTH] * 3 + [design.base_side / 3] * 3)
    return WorkspaceReport(
        design,
        q_g,
        results[0],
        results[1],
        pictured,
        domain,
        counted.poses,
        time.perf_counter() - start,
        executor.name,
    )


def _scheme(design, settings, q_g, executor, volume_cell, *, required: bool) -> SchemeResult:
    """Ranges and volume of one scheme; one that cannot hold q_g itself raises if ``required``,
    else gets empty ranges naming what binds at q_g (the comparison still shows)."""
    try:
        ranges = axis_ranges(design, settings, q_g, executor)
    except InfeasibleError:
        if required:
            raise
        code = int(PoseChecker(design, settings).classify(np.asarray(q_g)[None])[0])
        why = f"q_g infeasible ({BINDING_NAMES[code]})"
        empty = [AxisRange(0.0, 0.0, why, why) for _ in range(6)]
        none = None if volume_cell is None else Volume(0.0, volume_cell, 0, (0.0,) * 3, False)
        return SchemeResult(settings, empty, none)
    if volume_cell is None:
        return SchemeResult(settings, ranges, None)
    return SchemeResult(
        settings, ranges, reachable_volume(design, settings, q_g, ranges, executor, volume_cell)
    )


class _PoseCount:
    """An executor that counts the poses it checks (for the report's poses/s)."""

    def __init__(self, executor: Executor):
        self.executor, self.poses = executor, 0

    def classify(self, design, settings, poses, *, name: bool = True) -> np.ndarray:
        out = self.executor.classify(design, settings, poses, name=name)
        self.poses += len(out)
        return out
