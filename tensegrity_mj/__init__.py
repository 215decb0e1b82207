"""tensegrity-mj: the tensegrity flight simulator in MuJoCo, with an independent analytic
cross-check.

Subpackages by stage of the data flow (no import from a later stage to an earlier one):
:mod:`.model` (the Design, prestress, geometry, coordinates, MJCF generator, scene, meshes),
:mod:`.flight` (aircraft and desired motion), :mod:`.control` (the robust tracker),
:mod:`.plants` (MuJoCo and analytic plants), :mod:`.loop` (the closed loop: stepper, monitors,
reference), :mod:`.compiled` (its fast paths), :mod:`.studies` (experiments, batch, cued flights,
sweep), :mod:`.outputs` (figures, rendering, export, readers), :mod:`.cli`; and at the top
:mod:`.errors`, :mod:`.io`, :mod:`.provenance`, :mod:`.checks`. Importing the package does not
import mujoco, and no import changes process state (``tests/test_import_state.py``).
"""

__version__ = "0.1.0"
