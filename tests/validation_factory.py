"""A user engine for ``validate --engine-factory tests.validation_factory:analytic_rk4`` (the test
of that option)."""

from tensegrity_mj.plants.analytic_plant import AnalyticPlant


def analytic_rk4(design, dt, integrator=None):
    """The analytic model stepped by fixed-step RK4, as a stand-in for an engine a user brings."""
    return AnalyticPlant(design, dt=dt, integrator="rk4")


analytic_rk4.validation_methods = [("rk4", "rk4")]
analytic_rk4.engine_name = "user-rk4"
