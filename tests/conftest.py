"""Shared fixtures and hypothesis strategies."""

import math
import os

import pytest
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from tensegrity_mj.errors import DesignError
from tensegrity_mj.model.design import Design

os.environ.setdefault("MUJOCO_GL", "egl")
settings.register_profile(
    "ci", deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.load_profile("ci")


@st.composite
def designs(draw, *, alpha_upper_range: bool = True, load_fraction=(0.01, 0.4)):
    """Designs over the valid domain. The cabin weight is drawn as a fraction of the pretension P
    (the paper's is M_t g / P = 0.69) so that most draws can carry their mass."""
    ranges = [(31.0, 89.0)] + ([(211.0, 269.0)] if alpha_upper_range else [])
    lo, hi = ranges[draw(st.integers(0, len(ranges) - 1))]
    alpha = draw(st.floats(lo, hi))
    delta = draw(st.floats(10.0, 80.0))
    bar_length = draw(st.floats(1.0, 10.0))
    base_side = draw(st.floats(0.3, 1.2)) * bar_length
    pretension = draw(st.floats(200.0, 5000.0))
    gravity = 9.81
    mass = draw(st.floats(*load_fraction)) * pretension / gravity
    j = draw(st.floats(0.5, 3.0)) * mass
    inertia = (j * draw(st.floats(0.7, 1.0)), j * draw(st.floats(0.7, 1.0)), j)
    try:
        d = Design.from_degrees(
            alpha,
            delta,
            bar_length=bar_length,
            base_side=base_side,
            stiffness=draw(st.floats(1000.0, 50000.0)),
            pretension=pretension,
            mass=mass,
            inertia=inertia,
            gravity=gravity,
            bar_radius=0.01 * bar_length,
        )
    except DesignError:
        assume(False)
    return d


@pytest.fixture(scope="session")
def paper_design():
    return Design.paper()


@pytest.fixture(scope="session")
def paper_model():
    from tensegrity_mj.model.mjcf import generate

    return generate(Design.paper())


def deg(x):
    return math.radians(x)


@pytest.fixture(scope="session")
def fly_run_file(tmp_path_factory):
    """A short flight's run file (tensegrity-mj fly's format): c172p in turbulence, 2 s, MPC cueing
    (the cabin moves from the start), for the tests that read fly runs back (render, view)."""
    pytest.importorskip("jsbsim")
    pytest.importorskip("osqp")
    from tensegrity_mj.outputs.cued_flight import save
    from tensegrity_mj.studies import cued_flight

    path = tmp_path_factory.mktemp("fly") / "turbulence.npz"
    save(cued_flight.fly("c172p", "turbulence", 2.0, "mpc"), path)
    return path
