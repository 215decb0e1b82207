"""The flight stage: what the aircraft does and the cabin motion asked of the simulator.

:mod:`.aircraft` (the paper's longitudinal aircraft, eqs 44–47, App. C), :mod:`.motion`
(desired motion q^d, q̇^d, q̈^d, eqs 48–50).
"""
