"""The studies: runs of the closed loop that answer a question.

:mod:`.experiments` (the paper's runs, one cabin), :mod:`.batch` (many cabins at once, MuJoCo C
or MuJoCo Warp), :mod:`.cued_flight` (an aircraft's manoeuvre flown by JSBSim, cued onto the
simulator, and what the pilot feels), :mod:`.sweep` (the design space).
"""
