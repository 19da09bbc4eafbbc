"""Surfaces: which model of the wheel-ground contact a simulation uses.

``no_slip`` is the kinematic rolling constraint of Eq. 4 (its own model,
:func:`twr.dynamics.no_slip_accelerations`); ``rig`` is the frictionless test
rig of Sec. 5 (bearings on the drive axles carry the robot, the axle is fixed,
the wheels spin freely: :func:`twr.dynamics.rig_accelerations`); every other
surface is the slip-inclusive model with a traction law from :mod:`twr.friction`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from twr.course import COURSES
from twr.friction import ICE, FrictionLaw, Frictionless, LinearTraction, MagicFormula, SmoothCoulomb

__all__ = ["Surface", "SURFACES", "PAPER_SURFACES", "get_surface", "UnknownSurfaceError"]

ContactModel = Literal["no_slip", "slip", "rig"]


class UnknownSurfaceError(KeyError):
    """Raised for a surface name that is not registered."""

    def __str__(self) -> str:  # KeyError quotes its message; print it plainly
        return str(self.args[0])


@dataclass(frozen=True)
class Surface:
    """A ground surface.

    Parameters
    ----------
    name
        Identifier used in studies and tables.
    model
        ``"no_slip"`` (rolling constraint), ``"slip"`` (traction law) or
        ``"rig"`` (fixed axle, wheels off the ground; Sec. 5).
    friction
        Traction law for ``model == "slip"``; ``None`` for no-slip and the rig.
    label
        Human-readable name for figures.
    """

    name: str
    model: ContactModel
    friction: FrictionLaw | None = field(default=None)
    label: str = ""

    def __post_init__(self) -> None:
        if self.model not in ("no_slip", "slip", "rig"):
            raise ValueError(f"Surface.model must be 'no_slip', 'slip' or 'rig', got {self.model!r}")
        if self.model == "slip" and self.friction is None:
            raise ValueError(f"slip surface {self.name!r} needs a friction law")
        if self.model in ("no_slip", "rig") and self.friction is not None:
            raise ValueError(f"{self.model} surface {self.name!r} takes no friction law")

    @property
    def traction_slope(self) -> float:
        """``d mu / d v_r`` at zero; ``inf`` for the no-slip constraint."""
        return float("inf") if self.friction is None else self.friction.slope_at_zero


NO_SLIP = Surface("no_slip", "no_slip", None, "no-slip")
ICE_SURFACE = Surface("ice", "slip", ICE, "ice-like (Eq. 2)")
FRICTIONLESS = Surface("frictionless", "slip", Frictionless(), "frictionless")
RIG = Surface("rig", "rig", None, "test rig (axle on bearings, Sec. 5)")

SURFACES: dict[str, Surface] = {
    s.name: s
    for s in (
        NO_SLIP,
        ICE_SURFACE,
        FRICTIONLESS,
        Surface("ice_magic_formula", "slip", MagicFormula(), "ice, Magic Formula fit"),
        Surface("ice_coulomb", "slip", SmoothCoulomb(), "ice, smoothed Coulomb"),
        RIG,
    )
}
SURFACES.update({name: Surface(name, "slip", course, f"course: {' / '.join(law.name for law in course.laws)}")
                 for name, course in COURSES.items()})

PAPER_SURFACES: tuple[str, ...] = ("no_slip", "ice", "frictionless")
"""The three surfaces of the paper's simulation study (Sec. 2.3)."""


def get_surface(name: str) -> Surface:
    """Look up a registered surface; an unknown name lists the known ones."""
    try:
        return SURFACES[name]
    except KeyError:
        raise UnknownSurfaceError(f"unknown surface {name!r}; known surfaces: {sorted(SURFACES)}") from None


def linear_traction_surface(k: float) -> Surface:
    """A slip surface with ``mu = k v_r`` (for stiff-traction and robustness studies)."""
    return Surface(f"linear_k{k:g}", "slip", LinearTraction(k), f"linear traction k={k:g} s/m")
