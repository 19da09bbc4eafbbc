"""How well the robot's numbers are known: the tolerances of Table 1 and of the ground, with their sources.

Table 1 gives one value per parameter; a real robot differs from it, and the
ice law of Eq. 2 is one fit of a surface that changes with temperature.  The
ranges below are written once, here, with the reason for each: the robustness
campaign draws its parameter spreads from them (:mod:`study.robustness.spreads`)
and the robust design of :mod:`twr.robust.spread_design` is certified over
the polytope they span (:mod:`twr.robust.polytope`), so the two cannot drift apart.

Plant quantities are relative half-widths around Table 1's value under the
*geared* reading (``value = nominal (1 + U(low, high))``); ``K_t`` and
``K_f`` are one factor each on both motors.  The others are absolute ranges.
:func:`perturbed_plant` and :func:`perturbed_ice` turn factors into a plant and
an ice law.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

from twr.friction import ICE, PaperFriction
from twr.params import PlantParams

__all__ = [
    "Tolerance",
    "PLANT_TOLERANCES",
    "PLANT_FACTORS",
    "COM_OFFSET_DEG",
    "TILT_BIAS_DEG",
    "ICE_PEAK_SCALE",
    "ICE_SHAPE_SCALE",
    "ROBOT_TOLERANCES",
    "perturbed_plant",
    "perturbed_ice",
    "factor_range",
    "scaled",
    "REST_SCALE",
]


@dataclass(frozen=True)
class Tolerance:
    """A uniform range of one quantity (the fields of a campaign spread).

    Parameters
    ----------
    name
        Quantity: a Table 1 factor (``m_P``, ..., ``K_f``) or an absolute quantity.
    low, high
        Relative half-width (``relative=True``, ``low = -high``) or absolute bounds.
    relative
        ``True``: ``value = nominal (1 + x)``, ``x`` in ``[low, high]``.
    unit
        Unit of absolute bounds.
    source
        Where the range comes from, or why it was chosen.
    """

    name: str
    low: float
    high: float
    relative: bool
    unit: str
    source: str


PLANT_TOLERANCES: tuple[Tolerance, ...] = (
    Tolerance("m_P", -0.10, 0.10, True, "",
              "Body mass of Table 1 (43 kg) +-10 %: payload and battery differ from robot to robot."),
    Tolerance("I_P", -0.20, 0.20, True, "",
              "Body inertia +-20 %: Table 1's value is computed, not measured; inertias are the least certain mass "
              "property."),
    Tolerance("c_P", -0.10, 0.10, True, "", "COM height +-10 % (2 cm): found by balancing, and shifts with payload."),
    Tolerance("m_W", -0.10, 0.10, True, "", "Wheel-section mass +-10 %, as the body mass."),
    Tolerance("I_W", -0.20, 0.20, True, "", "Wheel inertia +-20 %, as the body inertia."),
    Tolerance("r", -0.02, 0.02, True, "", "Wheel radius +-2 % (4 mm): tyre pressure and wear."),
    Tolerance("K_t", -0.10, 0.10, True, "",
              "Motor torque constants (drive and RW, one factor) +-10 %: a typical datasheet tolerance of brushed DC "
              "motors."),
    Tolerance("K_f", -0.30, 0.30, True, "",
              "Gear friction constants (drive and RW, one factor) +-30 %: viscous gear losses change with temperature "
              "and lubrication."),
)
"""The Table 1 factors, in this order (the plant fields each one scales: :func:`perturbed_plant`)."""

PLANT_FACTORS: tuple[str, ...] = tuple(t.name for t in PLANT_TOLERANCES)

COM_OFFSET_DEG = Tolerance(
    "com_offset_deg", -3.0, 3.0, False, "deg",
    "COM offset (PlantParams.com_offset) within +-3 deg: Sec. 5.1, 'mass imbalances of around 3 deg'.")
ICE_PEAK_SCALE = Tolerance(
    "ice_peak_scale", 0.7, 1.3, False, "",
    "Factor on C1 and C2 of Eq. 2 (the ice law's peak mu and its limit, +-30 %): ice friction varies several-fold "
    "with temperature; the paper's curve is one fit.")
ICE_SHAPE_SCALE = Tolerance(
    "ice_shape_scale", 0.7, 1.3, False, "",
    "Factor on A1 and A2 of Eq. 2 (the slip-velocity scale: the peak moves to v_peak / factor, the slope at zero "
    "scales with it), +-30 %, as the peak.")
TILT_BIAS_DEG = Tolerance(
    "tilt_bias_deg", -1.0, 1.0, False, "deg", "Constant tilt-sensor error: Sec. 5.1, IMU 'errors of up to +-1 deg'.")

ROBOT_TOLERANCES: dict[str, Tolerance] = {
    t.name: t for t in (*PLANT_TOLERANCES, COM_OFFSET_DEG, ICE_PEAK_SCALE, ICE_SHAPE_SCALE, TILT_BIAS_DEG)
}
"""Every tolerance by name."""


def factor_range(t: Tolerance) -> tuple[float, float]:
    """The range of the drawn value: factors ``(1 + low, 1 + high)`` for a relative tolerance, else ``(low, high)``."""
    return (1.0 + t.low, 1.0 + t.high) if t.relative else (t.low, t.high)


def perturbed_plant(p: PlantParams, factors: Mapping[str, float], com_offset_deg: float = 0.0) -> PlantParams:
    """``p`` with each Table 1 factor applied (missing factors are 1) and a COM offset (deg).

    ``K_t`` scales both torque constants and ``K_f`` both gear-friction constants.
    """
    unknown = set(factors) - set(PLANT_FACTORS)
    if unknown:
        raise KeyError(f"unknown plant factors {sorted(unknown)}; known: {', '.join(PLANT_FACTORS)}")
    f = {k: float(factors.get(k, 1.0)) for k in PLANT_FACTORS}
    return replace(
        p,
        m_P=p.m_P * f["m_P"],
        I_P=p.I_P * f["I_P"],
        c_P=p.c_P * f["c_P"],
        m_W=p.m_W * f["m_W"],
        I_W=p.I_W * f["I_W"],
        r=p.r * f["r"],
        k_drive=p.k_drive * f["K_t"],
        k_rw=p.k_rw * f["K_t"],
        b_drive=p.b_drive * f["K_f"],
        b_rw=p.b_rw * f["K_f"],
        com_offset=math.radians(com_offset_deg),
    )


def perturbed_ice(peak_scale: float = 1.0, shape_scale: float = 1.0) -> PaperFriction:
    """The ice law of Eq. 2 with ``C1, C2`` scaled by ``peak_scale`` and ``A1, A2`` by ``shape_scale``."""
    return PaperFriction(C1=ICE.C1 * peak_scale, C2=ICE.C2 * peak_scale, A1=ICE.A1 * shape_scale,
                         A2=ICE.A2 * shape_scale, name="ice")


REST_SCALE = 0.01
"""The scale of the other factors when one factor alone is scaled (:func:`scaled`): not zero, as the polytope of a
one-factor family is flat."""


def scaled(rho: float, tolerances: tuple[Tolerance, ...] = PLANT_TOLERANCES, only: str | None = None,
           rest: float = REST_SCALE) -> tuple[Tolerance, ...]:
    """The relative tolerances with every range scaled by ``rho`` about the nominal value (``value = nominal (1 + rho
    x)``), or, with ``only``, that factor by ``rho`` and the others by ``rest``.

    Raises
    ------
    ValueError
        ``rho`` or ``rest`` outside ``(0, 1]``, an absolute tolerance, or an unknown ``only``.
    """
    for name, v in (("rho", rho), ("rest", rest)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v <= 1.0):
            raise ValueError(f"the spread scale {name} must lie in (0, 1], got {v!r}")
    if only is not None and only not in {t.name for t in tolerances}:
        raise ValueError(f"unknown plant factor {only!r}; known: {', '.join(t.name for t in tolerances)}")
    out = []
    for t in tolerances:
        if not t.relative:
            raise ValueError(f"tolerance {t.name!r} is not relative: only the Table 1 factors are scaled")
        s = float(rho) if only is None or t.name == only else float(rest)
        out.append(t if s == 1.0 else replace(t, low=s * t.low, high=s * t.high,
                                               source=f"{t.source} (scaled by {s:g} for the certificate)"))
    return tuple(out)
