"""tensegrity-mj: the tensegrity flight simulator in MuJoCo, with an independent analytic cross-check.

Modules (one job each): :mod:`.design` (parameters), :mod:`.prestress` (eqs 16–25),
:mod:`.geometry` (rigid structure), :mod:`.mjcf` (model generator), :mod:`.equilibrium`
(MuJoCo-side statics), :mod:`.aircraft` and :mod:`.motion` (desired motion), :mod:`.control`
(robust tracker), :mod:`.plants` (MuJoCo and analytic plants), :mod:`.simulation` (the loop),
:mod:`.experiments` (the paper's runs), :mod:`.cli`. Importing the package does not import mujoco.
"""

__version__ = "0.1.0"
