"""Validation suite: MuJoCo cross-checked against the independent analytic model.

``run_validation(out_dir, quick)`` runs the seven cases of :mod:`.cases` through the
plant-agnostic harness of :mod:`.harness` and writes ``report.md``, ``metrics.json`` and the
figures into ``out_dir``.
"""

from .report import run_validation

__all__ = ["run_validation"]
