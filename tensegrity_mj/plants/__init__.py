"""Plants the controller can fly: MuJoCo and the analytic model, behind one small interface.

A plant holds a state in the paper's coordinates q = [ψ φ θ X Y Z] (rad, m) and q̇, exposes
its tendon lengths l(q) and Jacobian A(q) = ∂l/∂q (6×12, paper numbering), accepts new
tendon rest lengths with their spring rates k/l_r, and advances one control period with
those held (the tendons stay springs within the period). Another engine joins the
cross-checks by implementing :class:`Plant`.
"""

from .base import Plant, PlantReadings

__all__ = ["Plant", "PlantReadings", "make_plant"]


def make_plant(backend: str, design, *, variant: str = "rigid", dt: float | None = None):
    """A plant by name: ``'mujoco'`` or ``'analytic'`` (``variant`` 'rigid' or 'paper')."""
    from ..errors import TensegrityError

    if backend == "mujoco":
        if variant != "rigid":
            raise TensegrityError("the mujoco backend simulates the rigid structure only (--model rigid)")
        from .mujoco_plant import MujocoPlant

        return MujocoPlant(design, dt=dt)
    if backend == "analytic":
        from .analytic_plant import AnalyticPlant

        return AnalyticPlant(design, variant=variant, dt=dt)
    raise TensegrityError(f"unknown backend {backend!r}: choose mujoco or analytic")
