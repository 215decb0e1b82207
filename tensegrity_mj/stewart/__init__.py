"""A Stewart platform (6-UPS hexapod) with the footprint of a tensegrity design: the baseline
motion base the tensegrity is compared with.

:mod:`.datasheet` (the Moog 6DOF2000E class it is scaled from), :mod:`.geometry` (joints, leg
kinematics, joint angles, clearance), :mod:`.statics` (leg forces, the legs' limits),
:mod:`.mjcf` (the MuJoCo model), :mod:`.plant` (the model as a plant with leg actuators),
:mod:`.control` (inverse kinematics and a leg servo), :mod:`.monitors` and :mod:`.loop` (the
closed loop and its faults), :mod:`.workspace` (ranges and volume). ``docs/stewart.md``
describes them. Importing this package imports nothing heavy; its modules import mujoco
where they need it.
"""
