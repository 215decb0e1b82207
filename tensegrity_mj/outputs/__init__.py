"""The output stage: what users look at and hand back.

:mod:`.render` (offscreen video), :mod:`.export` (meshes), :mod:`.plots` (figures),
:mod:`.inputs` (readers for the files the tool writes).
"""
