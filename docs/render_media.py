"""Render the README's picture and GIF with the project's own renderer (headless).

.venv/bin/python docs/render_media.py        # writes docs/simulator.png and docs/simulator.gif
"""

from pathlib import Path

from tensegrity_mj.outputs.render import render_experiment, render_still
from tensegrity_mj.studies.experiments import run_experiment

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    print("wrote", render_still(HERE / "simulator.png", width=960, height=600))
    exp = run_experiment("elevator", duration=2.1)
    stats = render_experiment(
        exp, HERE / "simulator.gif", width=480, height=270, fps=12.0, duration=2.1
    )
    print(stats.line())
    for p in stats.outputs:
        print("wrote", p, f"({p.stat().st_size / 1e6:.2f} MB)")
