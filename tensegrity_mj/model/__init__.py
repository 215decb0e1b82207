"""The model stage: the Design and everything derived from it alone.

:mod:`.design` (parameters), :mod:`.prestress` (eqs 16–25), :mod:`.geometry` (rigid structure),
:mod:`.rotations` (3-1-2 Euler angles, quaternions, Ω), :mod:`.mjcf` (the MJCF generator),
:mod:`.assets` (meshes), :mod:`.equilibrium` (MuJoCo-side statics).
"""
