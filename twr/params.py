"""Robot parameters (Table 1 of Jones and Stol, 2010) in SI units.

:class:`RobotParams` holds the values as printed in the paper.  How some of
them are to be read (gear ratios, number of drive motors, ...) is not
unambiguous; those choices live in :mod:`twr.interpretation`, and the two
together resolve into the :class:`PlantParams` that the models use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

__all__ = ["RobotParams", "PlantParams", "ParameterError", "TABLE_1"]

FrictionSpeed = Literal["relative", "absolute"]


class ParameterError(ValueError):
    """Raised for an invalid robot or plant parameter; the message names the field."""


def _check_positive(obj: object, names: tuple[str, ...], *, allow_zero: tuple[str, ...] = ()) -> None:
    for f in fields(obj):  # type: ignore[arg-type]
        if f.name not in names and f.name not in allow_zero:
            continue
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{type(obj).__name__}.{f.name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ParameterError(f"{type(obj).__name__}.{f.name} must be finite, got {value!r}")
        if f.name in allow_zero:
            if value < 0:
                raise ParameterError(f"{type(obj).__name__}.{f.name} must be >= 0, got {value!r}")
        elif value <= 0:
            raise ParameterError(f"{type(obj).__name__}.{f.name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class RobotParams:
    """Parameters of the two-wheeled robot with reaction wheel, as in Table 1.

    All values are SI.  Field names follow the paper's symbols.
    """

    # Intermediate body (IB)
    m_P: float = 43.0  # kg, IB mass (Table 1)
    I_P: float = 0.56  # kg m^2, IB inertia about its CoM (Table 1)
    c_P: float = 0.2  # m, CoM to wheel-axle distance (Table 1)
    # Wheel section
    m_W: float = 5.54  # kg, wheel mass (Table 1)
    I_W: float = 0.178  # kg m^2, wheel inertia about the axle (Table 1)
    r: float = 0.196  # m, wheel radius (Table 1)
    K_tM: float = 1.5  # N m/A, drive motor torque constant (Table 1)
    K_fM: float = 1.4  # N m s/rad, drive gear friction constant (Table 1, printed "Nm/rad.s")
    i_max_M: float = 5.0  # A, drive demanded-current limit (Table 1, +-5 A)
    # Reaction wheel (RW)
    I_R: float = 0.05  # kg m^2, RW inertia (Table 1)
    K_tR: float = 0.75  # N m/A, RW motor torque constant (Table 1)
    K_fR: float = 0.7  # N m s/rad, RW gear friction constant (Table 1)
    i_max_R: float = 5.0  # A, RW demanded-current limit (Table 1, +-5 A)
    # Environment
    g: float = 9.81  # m/s^2, gravitational acceleration (not in Table 1; standard value)

    def __post_init__(self) -> None:
        _check_positive(
            self,
            ("m_P", "I_P", "c_P", "m_W", "I_W", "r", "K_tM", "i_max_M", "I_R", "K_tR", "i_max_R", "g"),
            allow_zero=("K_fM", "K_fR"),
        )


TABLE_1 = RobotParams()
"""The parameter values of Table 1."""


@dataclass(frozen=True)
class PlantParams:
    """Resolved physical parameters used by the equations of motion.

    Totals for the whole robot: ``m_W``/``I_W`` are for the wheel section (both
    wheels), ``k_drive`` is the drive torque per ampere of demanded current at
    the wheels (all drive motors together, after the gears) and ``b_drive`` the
    matching gear-friction coefficient.  Likewise ``k_rw``/``b_rw`` for the RW.

    Derived quantities of the paper (``a``, ``I_O``, ``m_T``, ``m_O``) are
    properties, computed from the fields, never stored twice.
    """

    m_P: float
    I_P: float
    c_P: float
    m_W: float
    I_W: float
    r: float
    I_R: float
    g: float
    k_drive: float  # N m/A at the wheels
    b_drive: float  # N m s/rad
    i_max_drive: float  # A
    k_rw: float  # N m/A at the RW
    b_rw: float  # N m s/rad
    i_max_rw: float  # A
    friction_speed: FrictionSpeed = "relative"
    # rad, angle of the IB centre of mass from the body axis that the tilt sensor
    # calls vertical (forward positive).  The body balances at theta = -com_offset.
    # Sec. 5.1: "mass imbalances of around 3 deg".  0 (default) is the paper's model.
    com_offset: float = 0.0

    def __post_init__(self) -> None:
        _check_positive(
            self,
            ("m_P", "I_P", "c_P", "m_W", "I_W", "r", "I_R", "g", "k_drive", "i_max_drive", "k_rw", "i_max_rw"),
            allow_zero=("b_drive", "b_rw"),
        )
        if (
            isinstance(self.com_offset, bool)
            or not isinstance(self.com_offset, (int, float))
            or not (math.isfinite(self.com_offset) and abs(self.com_offset) < math.pi / 2)
        ):
            raise ParameterError(
                f"PlantParams.com_offset must be a finite angle below pi/2 in rad, got {self.com_offset!r}"
            )
        if self.friction_speed not in ("relative", "absolute"):
            raise ParameterError(
                f"PlantParams.friction_speed must be 'relative' or 'absolute', got {self.friction_speed!r}"
            )

    # -- derived quantities (paper notation) ---------------------------------
    @property
    def a(self) -> float:
        """``a = m_P c_P`` in kg m (the paper prints ``m_P c_P^2``: a typo)."""
        return self.m_P * self.c_P

    @property
    def I_O(self) -> float:
        """IB inertia about the wheel axle, ``I_P + m_P c_P^2`` in kg m^2."""
        return self.I_P + self.m_P * self.c_P**2

    @property
    def m_T(self) -> float:
        """Total translating mass ``m_W + m_P`` in kg."""
        return self.m_W + self.m_P

    @property
    def m_O(self) -> float:
        """No-slip effective mass ``I_W / r^2 + m_W + m_P`` in kg."""
        return self.I_W / self.r**2 + self.m_T

    @property
    def max_drive_torque(self) -> float:
        """Largest electromagnetic drive torque at the wheels, N m."""
        return self.k_drive * self.i_max_drive

    @property
    def max_rw_torque(self) -> float:
        """Largest electromagnetic RW torque, N m."""
        return self.k_rw * self.i_max_rw

    def as_dict(self) -> dict[str, float | str]:
        """Fields and derived quantities, for result metadata."""
        out: dict[str, float | str] = {f.name: getattr(self, f.name) for f in fields(self)}
        out.update(a=self.a, I_O=self.I_O, m_T=self.m_T, m_O=self.m_O)
        return out
