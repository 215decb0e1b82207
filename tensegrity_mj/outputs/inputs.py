"""Readers for files users hand back to the tool: run histories (npz) and models (MJCF).

Both validate what they read and raise :class:`~tensegrity_mj.errors.TensegrityError` with a
one-line message for a missing, corrupt or foreign file; nothing here trusts pickles
(``allow_pickle=False``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import TensegrityError
from ..model.geometry import BASE_NODES, CABIN_NODES

if TYPE_CHECKING:
    from ..model.design import Design

#: arrays every run file carries, with their trailing shape
RUN_ARRAYS = {
    "t": (),
    "q": (6,),
    "qd": (6,),
    "qdd": (6,),
    "q_des": (6,),
    "qd_des": (6,),
    "qdd_des": (6,),
    "rest_lengths": (12,),
    "tensions": (12,),
    "slack": (12,),
    "min_bar_distance": (),
}


def _existing(path, kind: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise TensegrityError(f"{kind} {str(p)!r} does not exist")
    if not p.is_file():
        raise TensegrityError(f"{kind} {str(p)!r} is not a file")
    return p


def load_run(path) -> tuple[dict, dict]:
    """(arrays, summary) of a run written by ``tensegrity-mj simulate``."""
    p = _existing(path, "run file")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise TensegrityError(
            f"run file {str(p)!r} is not a readable npz archive ({type(exc).__name__})"
        ) from None
    missing = [k for k in (*RUN_ARRAYS, "summary_json") if k not in data]
    if missing:
        raise TensegrityError(
            f"run file {str(p)!r} is not a tensegrity-mj run: missing {', '.join(missing)}"
        )
    n = len(data["t"])
    for key, tail in RUN_ARRAYS.items():
        if data[key].shape != (n, *tail):
            raise TensegrityError(
                f"run file {str(p)!r}: array {key} has shape "
                f"{data[key].shape}, expected {(n, *tail)}"
            )
    try:
        summary = json.loads(str(data.pop("summary_json")))
    except json.JSONDecodeError:
        raise TensegrityError(f"run file {str(p)!r}: its summary is not valid JSON") from None
    if not isinstance(summary, dict) or "experiment" not in summary:
        raise TensegrityError(
            f"run file {str(p)!r}: its summary is not a tensegrity-mj run summary"
        )
    from .columns import RUN_EXTRAS

    for key in [k for k in data if k.startswith("columns_")]:  # older files have none
        name = key[len("columns_") :]
        target = data.get(name)
        # per-step arrays: one name per column (trailing shape); the others: one name per entry
        width = (
            None
            if target is None
            else target.size
            if name in RUN_EXTRAS
            else int(np.prod(target.shape[1:]))
        )
        if target is None or data[key].ndim != 1 or len(data[key]) != width:
            raise TensegrityError(
                f"run file {str(p)!r}: {key} does not name the columns of {key[len('columns_') :]}"
            )
    return data, summary


#: what a ``fly`` run file adds (tensegrity_mj.outputs.cued_flight.save): the perceived-motion
#: signals on the aircraft's grid
FLY_ARRAYS = (
    "aircraft_stimulus",
    "simulator_stimulus",
    "aircraft_perceived",
    "simulator_perceived",
)
#: the experiments whose run files carry them: ``fly``, and ``serve`` (a live stream, live.server)
FLIGHT_EXPERIMENTS = ("fly", "serve")


@dataclasses.dataclass
class RecordedRun:
    """A run file (``simulate``'s or ``fly``'s) read back: its histories as a RunResult, its design
    and summary."""

    path: Path
    summary: dict
    design: Design  #: the design the run was flown with
    #: :class:`~tensegrity_mj.loop.reference.RunResult` (faults as recorded in the summary)
    result: object
    q_g: np.ndarray  #: the equilibrium the run started from
    arrays: dict  #: every array of the file

    @property
    def is_fly(self) -> bool:
        """A flight (``fly``, or a served live stream): with the aircraft's and simulator's cues."""
        return self.summary.get("experiment") in FLIGHT_EXPERIMENTS

    @property
    def title(self) -> str:
        """ "c172p turn, mpc cueing" for a flight, "live stream, classical cueing" for a served
        one, the scenario's name for a simulate run."""
        s = self.summary
        if s.get("experiment") == "serve":
            return f"live stream, {s['cueing']} cueing"
        return (
            f"{s['aircraft']} {s['manoeuvre']}, {s['cueing']} cueing"
            if self.is_fly
            else str(s["experiment"])
        )


def design_of(summary: dict, path) -> Design:
    """The :class:`~tensegrity_mj.model.design.Design` recorded in a run's summary
    (``Design.as_dict``)."""
    from ..errors import DesignError
    from ..model.design import Design

    try:
        d = dict(summary["design"])
        return Design.from_degrees(
            d.pop("alpha_deg"), d.pop("delta_deg"), **{**d, "inertia": tuple(d["inertia"])}
        )
    except (KeyError, TypeError, ValueError, DesignError) as exc:
        raise TensegrityError(
            f"run file {str(path)!r}: its summary does not hold a valid design ({exc})"
        ) from None


def load_recorded(path) -> RecordedRun:
    """:func:`load_run` plus what replaying needs: the design, the histories as a RunResult, and,
    for a ``fly`` run, its perceived-motion arrays checked ((K, 6) on ``sample_t``)."""
    from ..loop.reference import RunResult

    data, summary = load_run(path)
    design = design_of(summary, path)
    n = len(data["t"])
    for key in (
        "requested_tensions",
        "control",
    ):  # older files lack them; nothing replayed reads them
        data.setdefault(key, np.full((n, 6), np.nan))
    if summary.get("experiment") in FLIGHT_EXPERIMENTS:
        k = len(data.get("sample_t", ()))
        bad = [a for a in FLY_ARRAYS if a not in data or data[a].shape != (k, 6)]
        if "sample_t" not in data or bad:
            raise TensegrityError(
                f"run file {str(path)!r} is a fly run without its perceived-motion arrays "
                f"({', '.join(bad) or 'sample_t'})"
            )
    dt = float(summary.get("dt") or (data["t"][1] - data["t"][0] if n > 1 else 1.0))
    active = tuple(
        int(a) for a in data.get("active", summary.get("active_tendons", (1, 2, 3, 4, 5, 6)))
    )
    fields = {f.name for f in dataclasses.fields(RunResult)} - {
        "faults",
        "stop_reason",
        "active",
        "dt",
    }
    result = RunResult(
        **{k: data[k] for k in fields},
        faults=[],
        stop_reason=summary.get("stop_reason", summary.get("stopped_reason")),
        active=active,
        dt=dt,
    )
    q_g = np.asarray(data["q_g"], float) if "q_g" in data else np.asarray(data["q"][0], float)
    return RecordedRun(Path(path), summary, design, result, q_g, data)


def load_run_csv(path) -> tuple[list[str], np.ndarray]:
    """(column names, matrix) of a run CSV written by ``simulate -o RUN.csv`` (comment lines
    skipped)."""
    p = _existing(path, "run CSV")
    try:
        with open(p, newline="") as fh:
            lines = [line for line in fh if not line.startswith("#")]
    except OSError as exc:
        raise TensegrityError(f"cannot read run CSV {str(p)!r}: {exc.strerror}") from None
    if not lines:
        raise TensegrityError(f"run CSV {str(p)!r} has no header row")
    names = next(csv.reader(lines[:1]))
    try:
        table = (
            np.loadtxt(lines[1:], delimiter=",", ndmin=2)
            if len(lines) > 1
            else np.empty((0, len(names)))
        )
    except ValueError as exc:
        raise TensegrityError(f"run CSV {str(p)!r} has a malformed row ({exc})") from None
    if table.shape[1] != len(names):
        raise TensegrityError(
            f"run CSV {str(p)!r}: {table.shape[1]} values per row but {len(names)} names"
        )
    return names, table


def load_model(path):
    """A compiled MuJoCo model from an MJCF file that has this project's structure.

    Checks the names the project relies on: sites A11..B32, tendons t1..t12, body and free
    joint ``cabin``, keyframes ``prestress`` and ``equilibrium``.
    """
    import mujoco

    p = _existing(path, "model file")
    try:
        model = mujoco.MjModel.from_xml_path(str(p))
    except ValueError as exc:
        text = " ".join(str(exc).split()) or "unknown error"  # MuJoCo's message, on one line
        raise TensegrityError(f"model file {str(p)!r} does not compile: {text}") from None

    def names(kind, n):
        return {getattr(model, kind)(i).name for i in range(n)}

    need = {
        "site": (set(BASE_NODES + CABIN_NODES), names("site", model.nsite)),
        "tendon": ({f"t{i}" for i in range(1, 13)}, names("tendon", model.ntendon)),
        "body": ({"cabin"}, names("body", model.nbody)),
        "keyframe": ({"prestress", "equilibrium"}, names("key", model.nkey)),
    }
    for kind, (want, have) in need.items():
        if not want <= have:
            raise TensegrityError(
                f"model file {str(p)!r} is not a tensegrity-mj model: missing {kind} "
                f"{', '.join(sorted(want - have))}"
            )
    if (
        "cabin" not in names("joint", model.njnt)
        or model.joint("cabin").type != mujoco.mjtJoint.mjJNT_FREE
    ):
        raise TensegrityError(
            f"model file {str(p)!r} is not a tensegrity-mj model: no free joint 'cabin'"
        )
    return model


def model_problems(model) -> list[str]:
    """What makes a compiled tensegrity-mj model physically wrong, in words (empty: nothing found).

    Each tendon must pull only, with a positive spring rate k/l_r (``tendon_stiffness``) and the
    dead band ``springlength = 0 l_r`` with l_r > 0 (``tendon_lengthspring``); damping may not be
    negative; the cabin must have a positive mass and inertia. An edited model can break any of
    these without failing to compile: a negative stiffness pushes as the tendon stretches.
    """
    import numpy as np

    out = []
    checks = (
        (
            "stiffness",
            model.tendon_stiffness,
            lambda v: np.isfinite(v) & (v > 0),
            "a positive spring rate k/l_r",
        ),
        (
            "damping",
            model.tendon_damping,
            lambda v: np.isfinite(v) & (v >= 0),
            "no negative damping",
        ),
        (
            "rest length",
            model.tendon_lengthspring[:, 1],
            lambda v: np.isfinite(v) & (v > 0),
            "a positive rest length l_r (springlength 0 l_r)",
        ),
        (
            "springlength's lower end",
            model.tendon_lengthspring[:, 0],
            lambda v: v == 0,
            "0 (pull only: the dead band 0 l_r)",
        ),
    )
    for what, values, ok, should in checks:
        bad = np.nonzero(~ok(np.asarray(values, dtype=float)))[0]
        if bad.size:
            listed = ", ".join(f"{model.tendon(int(i)).name} = {values[i]:.4g}" for i in bad[:4])
            out.append(
                f"tendon {what} {listed}{', ...' if bad.size > 4 else ''} "
                f"(each tendon needs {should})"
            )
    cabin = model.body("cabin")
    if not (cabin.mass[0] > 0 and np.all(cabin.inertia > 0)):
        out.append(
            f"cabin mass {cabin.mass[0]:.4g} kg, inertia "
            f"{cabin.inertia.tolist()} (both must be positive)"
        )
    return out
