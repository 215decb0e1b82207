"""The loop stage: the closed loop itself.

:mod:`.stepper` (the loop one control period at a time, for N cabins: reset, step, then read
the state, faults and record), :mod:`.monitors` (the design domain D and what a fault is),
:mod:`.reference` (the plain loop along a whole desired track, a for-loop over the stepper,
and its results). The compiled back-ends that fly the same loop faster are
:mod:`tensegrity_mj.compiled`; the studies built on it, :mod:`tensegrity_mj.studies`.
"""
