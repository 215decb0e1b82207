"""Design validation and the prestressable configuration (eqs 16–25)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given

from tensegrity_mj.errors import DesignError
from tensegrity_mj.model import geometry
from tensegrity_mj.model.design import Design

from .conftest import designs

EPS = np.finfo(float).eps


def test_paper_defaults():
    d = Design.paper()
    assert math.degrees(d.alpha) == pytest.approx(60.0) and math.degrees(d.delta) == pytest.approx(
        60.0
    )
    assert (d.bar_length, d.base_side, d.stiffness, d.pretension) == (5.0, 3.33, 5000.0, 2000.0)
    assert (d.mass, d.inertia, d.gravity) == (140.0, (300.0, 400.0, 500.0), 9.81)


def test_paper_prestress_by_hand():
    # α = δ = 60°: eq 21 gives h0 = −l cos δ cos 120°/cos 0° = 2.5 · 0.5 = 1.25 m; S0 = D0 there,
    # so T_S = T_D = P/√12 (norm of 12 equal tensions is P).
    ps = Design.paper().prestress
    assert ps.h0 == pytest.approx(1.25, rel=1e-14)
    assert ps.z0 == pytest.approx(5.0 - 1.25, rel=1e-14)
    assert ps.saddle_length == pytest.approx(ps.diagonal_length, rel=1e-13)
    assert ps.saddle_tension == pytest.approx(2000 / math.sqrt(12), rel=1e-13)
    assert np.linalg.norm(ps.tensions) == pytest.approx(2000.0, rel=1e-13)


@pytest.mark.slow
@given(designs())
def test_prestress_closed_forms_match_geometry(d):
    ps = d.prestress
    lengths = geometry.tendon_lengths(d, ps.q0)
    scale = d.bar_length + d.base_side
    # closed forms (eqs 17–18) vs node positions: both exact, differ by rounding ~ 100 ε · scale
    np.testing.assert_allclose(lengths[:6], ps.saddle_length, atol=100 * EPS * scale)
    np.testing.assert_allclose(lengths[6:], ps.diagonal_length, atol=100 * EPS * scale)
    # eq 25 inverts T = (k/l_r)(l − l_r); the difference l − l_r = l T/(k + T) loses a factor
    # (k + T)/T of relative precision to cancellation
    cancellation = 1 + d.stiffness / ps.tensions.min()
    np.testing.assert_allclose(
        d.stiffness / ps.rest_lengths * (ps.lengths - ps.rest_lengths),
        ps.tensions,
        rtol=10 * EPS * cancellation,
    )
    assert np.linalg.norm(ps.tensions) == pytest.approx(d.pretension, rel=100 * EPS)
    assert 0 < ps.h0 < d.bar_length * math.cos(d.delta)


def test_design_is_immutable_and_replace_revalidates():
    d = Design.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.mass = 1.0
    with pytest.raises(DesignError, match="mass must be positive"):
        dataclasses.replace(d, mass=-1.0)


@pytest.mark.parametrize("delta", [0.0, 90.0, -5.0, 120.0])
def test_delta_out_of_range(delta):
    with pytest.raises(DesignError, match=r"delta must satisfy 0 < delta < 90 deg"):
        Design.from_degrees(60.0, delta)


@pytest.mark.parametrize("alpha", [0.0, 30.0, 90.0, 150.0, 200.0, 270.0, 300.0])
def test_alpha_without_prestressable_configuration(alpha):
    with pytest.raises(DesignError, match=r"alpha must lie in \(30, 90\) or \(210, 270\) deg"):
        Design.from_degrees(alpha, 60.0)


def test_alpha_is_taken_modulo_360():
    assert Design.from_degrees(420.0, 60.0).prestress.h0 == pytest.approx(
        Design.paper().prestress.h0
    )


@pytest.mark.parametrize(
    "field,unit",
    [
        ("bar_length", "m"),
        ("base_side", "m"),
        ("stiffness", "N"),
        ("pretension", "dimensionless"),
        ("mass", "kg"),
        ("bar_radius", "m"),
    ],
)
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_positive_finite_fields(field, unit, value):
    with pytest.raises(DesignError, match=rf"{field} must be positive and finite \({unit}\)"):
        Design(**{field: value})


def test_non_numeric_field():
    with pytest.raises(DesignError, match="bar_length must be a number"):
        Design(bar_length="five")


@pytest.mark.parametrize(
    "inertia,msg",
    [
        ((300, 400), "three numbers"),
        ((300, -1, 500), "inertia J2 must be positive"),
        ((100, 100, 500), "J1 \\+ J2 >= J3"),
        ((300, 400, float("nan")), "J3"),
    ],
)
def test_inertia_rules(inertia, msg):
    with pytest.raises(DesignError, match=msg):
        Design(inertia=inertia)


def test_gravity_rule():
    with pytest.raises(DesignError, match="gravity must be finite and >= 0"):
        Design(gravity=-9.81)
    assert Design(gravity=0.0).gravity == 0.0


def test_touching_bars_are_refused_with_names_and_distance():
    # The paper's closest pair at q0 is A21B21–A12B12 at 1.196 m (the paper quotes 1.2 m);
    # bars of radius 0.7 m (diameter 1.4 m) must therefore touch.
    pair, dist = geometry.closest_bar_pair_at(Design.paper(), "prestress")
    assert dist == pytest.approx(1.2, abs=0.05)
    with pytest.raises(
        DesignError, match=rf"bars {pair[0]} and {pair[1]} touch .* axis distance {dist:.4g} m"
    ):
        Design(bar_radius=0.7)
