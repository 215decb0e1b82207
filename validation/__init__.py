"""Validation suite: every engine cross-checked against the independent analytic model.

``run_validation(out_dir, quick, engines=[...])`` runs the cases of :mod:`.cases` on every
engine (:mod:`.engines`) through the plant-agnostic harness of :mod:`.harness`, with the
thresholds of :mod:`.thresholds`, and writes ``report.md``, ``metrics.json``, the figures,
``work_precision.csv`` and ``timings.json`` into ``out_dir``. :mod:`.reference_data` exports
the analytic reference of each case for engines outside Python and scores their trajectories.
"""

from .suite import run_validation, validation_designs

__all__ = ["run_validation", "validation_designs"]
