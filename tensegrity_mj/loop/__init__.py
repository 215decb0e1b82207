"""The loop stage: the closed loop and what runs it.

:mod:`.closed_loop` (the loop, monitors, results), :mod:`.kernels` (its compiled fast path),
:mod:`.batch` (many cabins at once), :mod:`.experiments` (the paper's runs), :mod:`.sweep`
(design-space sweeps).
"""
