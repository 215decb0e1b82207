"""The main job: everything the paper reports, on its defaults, with our numbers beside its own.

``tensegrity-mj reproduce -o DIR [--quick]`` (what ``make run`` runs) writes

* ``DIR/models/``: the MJCF model, scene and mesh assets of the paper's design;
* ``DIR/statics.json`` and ``figures/fig3_continuation.png``: statics of both analytic variants;
* ``DIR/bounds.json``: controller bounds β0..β3 on the paper's grid, both variants;
* ``DIR/runs/*.npz|json`` and ``figures/fig4..fig11``: the experiments flown on MuJoCo;
* ``DIR/validation/``: the MuJoCo-vs-analytic validation report (:func:`validation.run_validation`),
  computed in a child process beside the other stages (it depends on none of them), so two cores
  share the job;
* ``DIR/video/elevator.mp4``: the elevator manoeuvre rendered headless;
* ``DIR/index.md`` (paper vs `paper` variant vs `rigid`/MuJoCo, checks, stage times, links)
  and ``DIR/reproduce.json`` (the same, machine-readable).

Checks (each a line in index.md; the command exits 1 if any fails):

* trims at both flight conditions within the printed rounding of δ_e0 = −1.34°, T_r0 = 1479 N;
* the `paper` variant's statics within the printed rounding of ψ_g = 302.2°, Z_g = 3.46 m;
  its best active set the saddles 1–6;
* MuJoCo's equilibrium keyframe equals the analytic rigid equilibrium (1e-6);
* eq 52's β0..β2 bound the computed ones (β3 is reported: it does not bound the rigid cabin);
* the guarantee ‖q̃(t)‖ ≤ (c1‖q̃0‖ + c2‖q̃̇0‖)e^{−γt} + r holds on the MuJoCo onset runs of the
  nominal cabin (elevator, flap, throttle, robust-nominal);
* the validation report's verdicts all pass;
* the video decodes with the expected number of frames.

``--quick`` flies 1 s instead of 3 s, runs the quick validation and a small video (≲ 1 min).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TensegrityError
from ..io import check_writable, write_text_atomic
from ..provenance import provenance

PAPER: dict[str, Any] = {
    "psi_g_deg": 302.2,
    "z_g": 3.46,
    "clearance_q0": 1.2,
    "min_bar_distance": 0.7,
    "active": [1, 2, 3, 4, 5, 6],
    "beta": {"beta0": 90.0, "beta1": 700.0, "beta2": 500.0, "beta3": 40000.0},
    "delta_e0_deg": -1.34,
    "thrust": 1479.0,
}
ROUND = {
    "psi_g_deg": 0.05,
    "z_g": 0.005,
    "delta_e0_deg": 0.005,
    "thrust": 0.5,
}  #: half a unit in the last printed digit
FLIGHT = [(3000.0, 86.4), (100.0, 74.8)]  #: the paper's two trim conditions (m, m/s)
ONSET_RUNS = (
    "elevator",
    "flap",
    "throttle",
    "robust-nominal",
)  #: nominal cabin: the guarantee applies
ALL_RUNS = ONSET_RUNS + ("robust-plus", "robust-minus")
FIGURES = {  # paper figure → our file under figures/
    "Fig. 3": "fig3_continuation.png",
    "Fig. 4": "elevator_accelerations.png",
    "Fig. 5": "elevator_controls.png",
    "Fig. 6": "elevator_forces.png",
    "Fig. 7": "flap_accelerations.png",
    "Fig. 8": "flap_controls.png",
    "Fig. 9": "throttle_accelerations.png",
    "Fig. 10": "throttle_controls.png",
    "Fig. 11": "fig11_robustness.png",
}


@dataclasses.dataclass
class Check:
    name: str
    passed: bool
    detail: str


class Job:
    """State shared by the stages; each stage fills ``self.results`` and appends to
    ``self.checks``."""

    def __init__(self, out: Path, quick: bool, command=None):
        self.out, self.quick = out, quick
        self.command = command if command is not None else default_command(out, quick)
        self.results: dict = {}
        self.checks: list[Check] = []
        self.timings: dict[str, float | None] = {}
        self.experiments: dict = {}
        self._validation: Future[dict] | None = (
            None  #: the validation report's future (a child process)
        )
        from ..model.design import Design

        self.design = Design.paper()

    def check(self, name: str, passed: bool, detail: str) -> None:
        self.checks.append(Check(name, bool(passed), detail))

    # ---------------------------------------------------------------------------- stages
    def models(self):
        import mujoco

        from ..model.assets import cabin_mass_properties
        from ..model.files import scene_path, write_model_files
        from ..model.mjcf import generate, q_from_qpos
        from .main import generate_command

        folder = self.out / "models"
        model_path = folder / "tensegrity_simulator.xml"
        gen = generate(self.design, command=generate_command(self.design, True, str(model_path)))
        write_model_files(gen, model_path, scene="include")
        model = mujoco.MjModel.from_xml_path(
            str(scene_path(model_path))
        )  # loads from its own folder
        q_eq = q_from_qpos(gen.qpos_equilibrium)
        self.generated = gen
        mp = cabin_mass_properties(self.design)
        self.results["models"] = {
            "model": str(model_path.relative_to(self.out)),
            "timestep": gen.timestep,
            "omega_max": gen.omega_max,
            "psi_g_deg": math.degrees(q_eq[0]),
            "z_g": float(q_eq[5]),
            "nbody": int(model.nbody),
            "ntendon": int(model.ntendon),
            "cabin_mass_properties": mp.as_dict(),
            "cabin_mass_table": mp.table(),
        }

    def statics(self):
        from analytic.statics import continuation, statics_report

        from ..io import save_figure
        from ..outputs.plots import continuation_figure

        reports = {v: statics_report(self.design, None, v) for v in ("paper", "rigid")}
        write_text_atomic(self.out / "statics.json", json.dumps(reports, indent=2) + "\n")
        branches = [
            continuation(self.design, 300.0, v, n_steps=25 if self.quick else 50)
            for v in ("rigid", "paper")
        ]
        save_figure(
            continuation_figure(branches),
            self.out / "figures" / FIGURES["Fig. 3"],
            design=self.design,
            command=self.command,
        )
        self.results["statics"] = reports
        self.results["continuation"] = {
            b.variant: {
                "mass_max": float(b.mass[-1]),
                "stop_reason": b.stop_reason,
                "min_bar_distance_300kg": float(b.min_bar_distance.min()),
            }
            for b in branches
        }
        p, r = reports["paper"], reports["rigid"]
        self.check(
            "paper-variant statics",
            abs(p["psi_deg"] - PAPER["psi_g_deg"]) <= ROUND["psi_g_deg"]
            and abs(p["z"] - PAPER["z_g"]) <= ROUND["z_g"],
            f"ψ_g = {p['psi_deg']:.4f}° (302.2 ± 0.05), Z_g = {p['z']:.5f} m (3.46 ± 0.005)",
        )
        self.check(
            "paper-variant best active set = saddles",
            p["active_tendons"] == PAPER["active"],
            f"{p['active_tendons']} (σ_min {p['active_sigma_min']:.4f})",
        )
        m = self.results["models"]
        self.check(
            "MuJoCo equilibrium = analytic rigid",
            abs(math.radians(m["psi_g_deg"] - r["psi_deg"])) <= 1e-6
            and abs(m["z_g"] - r["z"]) <= 1e-6,
            f"MuJoCo ψ_g = {m['psi_g_deg']:.6f}°, Z_g = {m['z_g']:.7f} "
            f"m; analytic {r['psi_deg']:.6f}°, {r['z']:.7f} m",
        )

    def bounds(self):
        from analytic.bounds import controller_bounds

        from ..control import ACTIVE_SADDLES

        out = {"paper_eq52": PAPER["beta"]}
        for v in ("paper", "rigid"):
            q_g = np.array(self.results["statics"][v]["q"])
            b = controller_bounds(self.design, q_g, ACTIVE_SADDLES, variant=v).as_dict()
            b["paper_values_are_valid_bounds"] = bool(
                PAPER["beta"]["beta0"] <= b["beta0"]
                and all(PAPER["beta"][k] >= b[k] for k in ("beta1", "beta2", "beta3"))
            )
            out[v] = b
        write_text_atomic(self.out / "bounds.json", json.dumps(out, indent=2, default=float) + "\n")
        self.results["bounds"] = out
        ok = all(
            PAPER["beta"]["beta0"] <= out[v]["beta0"] + 1e-9
            and PAPER["beta"]["beta1"] >= out[v]["beta1"]
            and PAPER["beta"]["beta2"] >= out[v]["beta2"]
            for v in ("paper", "rigid")
        )
        self.check(
            "eq 52 β0..β2 bound both variants",
            ok,
            "; ".join(
                f"{v}: β0 {out[v]['beta0']:.4g}, β1 {out[v]['beta1']:.6g}, "
                f"β2 {out[v]['beta2']:.6g}, β3 {out[v]['beta3']:.6g}"
                for v in ("paper", "rigid")
            ),
        )

    def trims(self):
        from ..flight.aircraft import Aircraft

        ac = Aircraft()
        rows = []
        for z, v in FLIGHT:
            tr = ac.trim(z, v)
            rows.append(
                {
                    "altitude": z,
                    "speed": v,
                    "alpha_deg": math.degrees(tr.alpha),
                    "delta_e_deg": math.degrees(tr.delta_e),
                    "thrust": tr.thrust,
                }
            )
        self.results["trims"] = rows
        for r in rows:
            self.check(
                f"trim at {r['altitude']:g} m, {r['speed']:g} m/s",
                abs(r["delta_e_deg"] - PAPER["delta_e0_deg"]) <= ROUND["delta_e0_deg"]
                and abs(r["thrust"] - PAPER["thrust"]) <= ROUND["thrust"],
                f"δ_e0 = {r['delta_e_deg']:.4f}° (−1.34 ± "
                f"0.005), T_r0 = {r['thrust']:.2f} N (1479 ± 0.5)",
            )

    def experiments_stage(self, progress=None):
        from ..outputs.plots import experiment_figures, robustness
        from ..outputs.runfile import save_run
        from ..studies import experiments as ex

        duration = 1.0 if self.quick else ex.DEFAULT_DURATION
        figs = self.out / "figures"
        summaries = {}
        for name in ALL_RUNS:
            exp = ex.run_experiment(name, duration=duration)
            self.experiments[name] = exp
            summaries[name] = save_run(
                exp,
                self.out / "runs" / f"{name}.npz",
                self.out / "runs" / f"{name}.json",
                command=self.command,
            )
            if name in ("elevator", "flap", "throttle"):
                experiment_figures(exp, figs, command=self.command)
            if progress:
                progress(name)
        robustness(
            {n: self.experiments[n] for n in ("robust-nominal", "robust-plus", "robust-minus")},
            figs / FIGURES["Fig. 11"],
            command=self.command,
        )
        self.results["experiments"] = {
            "duration": duration,
            "summaries": {
                n: {
                    k: s.get(k)
                    for k in (
                        "max_tracking_error",
                        "guarantee_holds",
                        "min_tension",
                        "max_tension",
                        "min_bar_distance",
                        "stop_reason",
                        "left_domain_at",
                        "rms_accel_error_relative",
                        "wall_s",
                        "steps",
                    )
                }
                | {"first_slack": (s["slack_events"][0] if s["slack_events"] else None)}
                for n, s in summaries.items()
            },
        }
        for n in ONSET_RUNS:
            s = summaries[n]
            self.check(
                f"guarantee on MuJoCo {n}",
                s["guarantee_holds"],
                f"max ‖q̃‖ = {s['max_tracking_error']:.3g} over {s['duration']:.2f} s "
                f"(r = {s['guarantee_r']:g})",
            )

    def validation(self):
        """The validation report's verdicts; the report itself is computed in a child process
        started with the job (:meth:`run`), beside the other stages, since it depends on none of
        them."""
        if self._validation is None:
            self._start_validation()
        assert self._validation is not None  # submitted by _start_validation
        metrics = self._validation.result()
        self.timings["validation report (its own time, run in parallel)"] = metrics.get("wall_s")
        self.results["validation"] = {
            "verdicts": metrics.get("verdicts", {}),
            "all_pass": metrics.get("all_pass"),
            "closed_loop": metrics.get("closed_loop"),
            "paper_vs_rigid": {
                k: v for k, v in (metrics.get("paper_vs_rigid") or {}).items() if k != "figure"
            },
        }
        verdicts = metrics.get("verdicts", {})
        self.check(
            "validation verdicts",
            bool(metrics.get("all_pass")) and bool(verdicts),
            ", ".join(f"{k} {'pass' if v else 'FAIL'}" for k, v in verdicts.items())
            or "no verdicts",
        )

    def video(self):
        from ..outputs.render import render_experiment, render_still

        exp = self.experiments["elevator"]
        path = self.out / "video" / "elevator.mp4"
        size = (
            dict(width=320, height=180, fps=10.0)
            if self.quick
            else dict(width=960, height=540, fps=30.0)
        )
        stats = render_experiment(
            exp,
            path,
            duration=None,
            generated=getattr(self, "generated", None),
            command=self.command,
            **size,
        )
        still = render_still(
            self.out / "figures" / "simulator.png",
            design=self.design,
            width=480 if self.quick else 960,
            height=300 if self.quick else 600,
        )
        import imageio.v2 as imageio

        reader: Any = imageio.get_reader(
            str(path)
        )  # a frame iterator (imageio's stubs say otherwise)
        try:
            decoded = sum(1 for _ in reader)
        finally:
            reader.close()
        self.results["video"] = stats.as_dict() | {
            "decoded_frames": decoded,
            "still": str(still.relative_to(self.out)),
        }
        self.check(
            "video decodes",
            decoded == stats.frames,
            f"{decoded} of {stats.frames} frames; {stats.line()}",
        )

    # ---------------------------------------------------------------------------- driver
    def stages(self):
        return [
            ("models", self.models),
            ("statics (both variants, Fig. 3)", self.statics),
            ("controller bounds", self.bounds),
            ("aircraft trims", self.trims),
            ("experiments on MuJoCo (Figs 4-11)", self.experiments_stage),
            ("video", self.video),
            ("validation report", self.validation),
            ("index.md", self.index),
        ]  # validation: computed in parallel

    def _start_validation(self) -> None:
        import concurrent.futures
        import multiprocessing

        # spawn: a fresh interpreter, whatever threads (numba's, MuJoCo's) this process runs later
        self._pool = concurrent.futures.ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn")
        )
        self._validation = self._pool.submit(
            _run_validation, str(self.out / "validation"), self.quick
        )

    def run(self, show_progress: bool = True) -> dict:
        from tqdm import tqdm

        stages = self.stages()
        start = time.perf_counter()
        self._start_validation()
        try:
            self._run_stages(stages, show_progress, tqdm)
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
        self.timings["total"] = time.perf_counter() - start
        return self._write_record()

    def _run_stages(self, stages, show_progress: bool, tqdm) -> None:
        with tqdm(
            total=len(stages),
            desc="reproduce",
            unit="stage",
            disable=not show_progress,
            bar_format="{desc}: {n_fmt}/{total_fmt} |{bar}| {elapsed} {postfix}",
        ) as bar:
            for label, fn in stages:
                bar.set_postfix_str(label)
                t0 = time.perf_counter()
                try:
                    fn()
                except Exception as exc:  # a broken stage is a failed check; later stages still run
                    first = str(exc).splitlines()[0] if str(exc) else ""
                    self.check(f"stage '{label}' ran", False, f"{type(exc).__name__}: {first}")
                self.timings[label] = time.perf_counter() - t0
                bar.update(1)

    def _write_record(self) -> dict:
        record = {
            "quick": self.quick,
            "passed": all(c.passed for c in self.checks),
            "checks": [dataclasses.asdict(c) for c in self.checks],
            "results": self.results,
            "provenance": provenance(self.design, self.command),
        }
        write_text_atomic(
            self.out / "reproduce.json", json.dumps(record, indent=2, default=_json_default) + "\n"
        )
        # wall times vary between runs: apart, so reproduce.json and index.md are reproducible
        write_text_atomic(self.out / "timings.json", json.dumps(self.timings, indent=2) + "\n")
        self._rewrite_index_timings()
        return dict(record, timings_s=self.timings)

    # ---------------------------------------------------------------------------- index.md
    def index(self):
        write_text_atomic(self.out / "index.md", self._index_text())

    def _rewrite_index_timings(self):
        try:
            text = self._index_text()
        except Exception as exc:  # a stage failed and left results missing: still say what passed
            text = (
                "# Tensegrity flight simulator: reproduce (incomplete)\n\n"
                f"The full index could not be written ({type(exc).__name__}: {exc}).\n\n"
                "| check | result | detail |\n|---|---|---|\n"
                + "".join(
                    f"| {c.name} | {'pass' if c.passed else '**FAIL**'} | {c.detail} |\n"
                    for c in self.checks
                )
            )
        write_text_atomic(self.out / "index.md", text)

    def _index_text(self) -> str:
        """index.md: the paper's claims beside our numbers, the checks, the figures, the cabin
        mesh."""
        sections = (
            self._index_intro(),
            self._claims_table(),
            self._checks_table(),
            self._figure_links(),
            self._mesh_section(),
        )
        return "\n".join(line for section in sections for line in section) + "\n"

    def _index_intro(self) -> list[str]:
        return [
            "# Tensegrity flight simulator: the paper's claims and our numbers\n",
            f"Generated by `tensegrity-mj reproduce{' --quick' if self.quick else ''}` on the "
            "paper's design (α = δ = 60°, l = 5 m, b = 3.33 m, k = 5000 N, P = 2000, M_t = 140 "
            "kg, J = diag(300, 400, 500) kg m²). Flights last "
            f"{self.results['experiments']['duration']:g} s (command at 0.5 s)"
            + (
                " — **quick mode: shortened runs, quick validation, small video**"
                if self.quick
                else ""
            )
            + ".\n",
            "Columns: the paper as printed; the analytic `paper` variant (Appendix A as printed: "
            "cabin-bar offsets fixed in the inertial frame); the `rigid` structure, which MuJoCo "
            "simulates (analytic rigid model and MuJoCo agree, see the validation report). Why "
            "they differ: `docs/errata.md` in the repository.\n",
        ]

    def _claims_table(self) -> list[str]:
        R = self.results
        st, bd = R["statics"], R["bounds"]
        p, r, m, cont = st["paper"], st["rigid"], R["models"], R["continuation"]
        rows = [
            "## Claims side by side\n",
            "| claim | paper | `paper` variant | `rigid` / MuJoCo |",
            "|---|---|---|---|",
            f"| ψ_g at 140 kg | 302.2° | {p['psi_deg']:.4f}° "
            f"| {r['psi_deg']:.4f}° / {m['psi_g_deg']:.4f}° |",
            f"| Z_g at 140 kg | 3.46 m | {p['z']:.5f} m | {r['z']:.5f} m / {m['z_g']:.5f} m |",
            f"| clearance at q0 | 1.2 m | {p['clearance_q0']:.4f} m | {r['clearance_q0']:.4f} m |",
            f"| min bar distance, 0–140 kg | 0.7 m | {p['min_bar_distance_along_branch']:.4f} m | "
            f"{r['min_bar_distance_along_branch']:.4f} m |",
            "| min bar distance, 0–300 kg (Fig. 3 axis) | 0.7 m | "
            f"{cont['paper']['min_bar_distance_300kg']:.4f} m | "
            f"{cont['rigid']['min_bar_distance_300kg']:.4f} m |",
            f"| best active set (σ_min) | saddles 1–6 | {p['active_tendons']} "
            f"({p['active_sigma_min']:.4f}) | {r['active_tendons']} ({r['active_sigma_min']:.4f}) "
            "|",
        ]
        rows += [
            f"| {k.replace('beta', 'β')} (eq 52) | {PAPER['beta'][k]:g} "
            f"| {bd['paper'][k]:.6g} | {bd['rigid'][k]:.6g} |"
            for k in ("beta0", "beta1", "beta2", "beta3")
        ]
        rows += [
            f"| trim at {t['altitude']:g} m, {t['speed']:g} m/s: δ_e0, T_r0 | −1.34°, 1479 N | "
            f"{t['delta_e_deg']:.4f}°, {t['thrust']:.2f} N (aircraft model, same for both) | same |"
            for t in R["trims"]
        ]
        return rows + self._flight_rows() + [""]

    def _flight_rows(self) -> list[str]:
        """Claims about the flights: the validation onset on both variants, the three manoeuvres,
        Fig. 11."""
        R, rows = self.results, []
        ex = R["experiments"]["summaries"]
        pvr = (R.get("validation") or {}).get("paper_vs_rigid") or {}
        mte = pvr.get("max_tracking_error") or {}
        cl = (R.get("validation") or {}).get("closed_loop") or {}
        if mte:
            mj = cl.get("mujoco_max_tracking_error")
            rows.append(
                f"| elevator onset, validation run ({cl.get('duration', float('nan')):g} s): max "
                f"‖q̃‖ | bounded by r | {mte.get('paper', float('nan')):.3g} (analytic) | "
                f"{mte.get('rigid', float('nan')):.3g} (analytic) / "
                + (f"{mj:.3g} (MuJoCo)" if mj is not None else "—")
                + " |"
            )
        if cl.get("max_pos_err_m") is not None:
            rows.append(
                "| MuJoCo vs analytic rigid, same controller "
                f"({cl.get('duration', float('nan')):g} s onset) | — | — | max position "
                f"difference {cl['max_pos_err_m']:.3g} m, angle {cl['max_ang_err_rad']:.3g} rad "
                "(validation/metrics.json, closed_loop) |"
            )
        for n in ("elevator", "flap", "throttle"):
            s = ex[n]
            fs = s["first_slack"]
            slack = (
                f"first slack at {fs['time']:.2f} s ({fs['detail']})" if fs else "no tendon slack"
            )
            rows.append(
                f"| {n}: none of the tendons slack; tracking | yes | — | {slack}; guarantee "
                f"{'holds' if s['guarantee_holds'] else 'FAILS'}; max ‖q̃‖ "
                f"{s['max_tracking_error']:.3g}"
                + (f"; stopped: {s['stop_reason']}" if s["stop_reason"] else "")
                + " |"
            )
        rob = ", ".join(
            f"{n}: {ex[n]['rms_accel_error_relative']['Z']:.3g}"
            for n in ("robust-nominal", "robust-plus", "robust-minus")
        )
        return rows + [
            f"| Fig. 11: ±50 % mass/inertia still tracks Z̈ | yes | — | rms Z̈ error / peak: {rob} |"
        ]

    def _checks_table(self) -> list[str]:
        return [
            "## Checks\n",
            "| check | result | detail |",
            "|---|---|---|",
            *(
                f"| {c.name} | {'pass' if c.passed else '**FAIL**'} | {c.detail} |"
                for c in self.checks
            ),
            "",
        ]

    def _figure_links(self) -> list[str]:
        rows = [
            "## Figures\n",
            *(f"- {fig}: [figures/{name}](figures/{name})" for fig, name in FIGURES.items()),
            *(
                f"- (extra) [figures/{extra}](figures/{extra})"
                for extra in ("flap_forces.png", "throttle_forces.png")
            ),
            "- the model at its equilibrium: [figures/simulator.png](figures/simulator.png)",
        ]
        vfig = (
            sorted((self.out / "validation").glob("*.png"))
            if (self.out / "validation").exists()
            else []
        )
        rows.append(
            "- validation: [validation/report.md](validation/report.md)"
            + "".join(f", [{f.name}](validation/{f.name})" for f in vfig)
        )
        if "video" in self.results:
            v = self.results["video"]
            rows.append(
                f"- video: [video/elevator.mp4](video/elevator.mp4) ({v['frames']} frames "
                f"{v['width']}×{v['height']} at {v['fps']:g} fps; MuJoCo renderer "
                f"{v['render_fps']:.0f} frames/s, end to end {v['total_fps']:.0f} frames/s, "
                f"{v['backend']})"
            )
        rows += [
            "- data: [statics.json](statics.json), [bounds.json](bounds.json), runs/*.npz and "
            "runs/*.json, [reproduce.json](reproduce.json), models/ (MJCF, scene, mesh assets)",
            "",
        ]
        return rows

    def _mesh_section(self) -> list[str]:
        m = self.results["models"]
        mp = m["cabin_mass_properties"]
        prov = provenance(self.design, self.command)
        return [
            "## Cabin mesh vs the design's inertia\n",
            "The cabin mesh (deck + fuselage; the canopy counted massless) as a uniform solid of "
            f"mass {mp['mass']:g} kg (volume {mp['volume']:.4f} m³, density {mp['density']:.1f} "
            f"kg/m³) has its mass centre {mp['centre_of_mass'][2]:.3f} m above the origin of s. "
            "The MJCF uses the design's values (the mesh is visual):\n",
            m["cabin_mass_table"],
            "",
            f"Made by tensegrity-mj {prov['tensegrity_mj_version']} with MuJoCo "
            f"{prov['mujoco_version']} (design hash {prov['design_hash']}); wall time per stage: "
            "[timings.json](timings.json).",
            "",
        ]


def _run_validation(folder: str, quick: bool) -> dict:
    """The validation report, in a child process: its metrics and its own wall time."""
    from validation import run_validation

    start = time.perf_counter()
    metrics = run_validation(Path(folder), quick)
    return dict(metrics, wall_s=time.perf_counter() - start)


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    return str(x)


def default_command(out_dir, quick: bool) -> str:
    """The CLI command equivalent to ``reproduce(out_dir, quick)`` (recorded when none is given)."""
    from ..provenance import cli_command

    return cli_command(["reproduce", "-o", str(out_dir), *(["--quick"] if quick else [])])


def reproduce(out_dir, quick: bool = False, show_progress: bool = True, command=None) -> dict:
    """Run every stage into ``out_dir``; returns the record written to ``reproduce.json``.

    ``command`` is recorded in every output (default: the equivalent
    ``tensegrity-mj reproduce``)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise TensegrityError(f"output {str(out)!r} exists and is not a folder")
    check_writable(out / "index.md")
    return Job(out, quick, command).run(show_progress)
