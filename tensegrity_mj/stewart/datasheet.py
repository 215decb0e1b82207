"""The commercial hexapod class the Stewart platform is scaled from: Moog 6DOF2000E, as published.

Source: Moog Inc., *6DOF2000E Electric Motion Platform* product data sheet (Moog, East
Aurora NY), its geometry and its single-axis performance table. The values are the ones
quoted for that class (see ``docs/stewart.md``); they are used as given, not re-measured.

Reading of "base joints at radius 0.787 m ± 0.102 m": the six joints form three pairs on a
circle of radius 0.787 m; the two joints of a pair sit 0.102 m either side of the pair's
centre line (a chord of 0.204 m), the usual way a ± spacing is quoted. The other reading
(joints 0.102 m apart) fits the datasheet's excursions worse: RMS deviation over the twelve
single-axis ends 15.2 % instead of 12.7 %, heave +38 % instead of +29 % (``docs/stewart.md``).
"""

from __future__ import annotations

import math

#: radius of the circle of base (universal) joints, m
BASE_RADIUS = 0.787
#: half the spacing of the two base joints of a pair (either side of the pair's centre line), m
BASE_HALF_SPACING = 0.102
#: radius of the circle of platform (spherical) joints, m
PLATFORM_RADIUS = 0.572
#: half the spacing of the two platform joints of a pair, m
PLATFORM_HALF_SPACING = 0.102
#: distance between the base and platform joint planes with the legs fully retracted (settled), m
SETTLED_HEIGHT = 0.478
#: leg stroke (maximum minus minimum leg length), m
LEG_STROKE = 0.34

#: single-axis excursions from the neutral pose (lower, upper): m for surge, sway, heave, rad for
#: roll, pitch, yaw; surge is along the pilot's forward axis
EXCURSIONS = {
    "surge": (-0.241, 0.259),
    "sway": (-0.259, 0.259),
    "heave": (-0.178, 0.178),
    "roll": (math.radians(-21.0), math.radians(21.0)),
    "pitch": (math.radians(-22.0), math.radians(22.0)),
    "yaw": (math.radians(-22.0), math.radians(22.0)),
}
#: peak velocities: the datasheet quotes 0.3-0.5 m/s and 30-40 deg/s over the axes; the leg speed
#: limit is sized with the larger of each on every axis (the most any axis could ask)
LINEAR_VELOCITY = 0.5  #: m/s
ANGULAR_VELOCITY = math.radians(40.0)  #: rad/s
LINEAR_VELOCITY_RANGE = (0.3, 0.5)  #: m/s, as quoted
ANGULAR_VELOCITY_RANGE = (math.radians(30.0), math.radians(40.0))  #: rad/s, as quoted
#: peak linear acceleration on every axis, in units of standard gravity
ACCELERATION_G = 0.6
STANDARD_GRAVITY = 9.80665  #: m/s², the g of "0.6 g"
