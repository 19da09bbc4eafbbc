r"""Which robots and starts the robust design's certificate covers (:mod:`twr.robust.spread_certificate`).

A start is *covered* on a ground if all of these hold:

- the plant's tolerance factors put its primitives inside the certificate's
  polytope (:meth:`twr.robust.polytope.PrimitiveBox.contains`);
- on ice, the ice law lies in the certified traction sector: its slope at zero
  (the largest ``mu(v) / v`` of Eq. 2's concave law) is at most ``k_max``;
  frictionless ground is ``k = 0``, no-slip ground has its own set;
- the start's deviation from the steady state of its offset lies in the set:
  with COM offset ``beta`` and tilt-sensor bias ``b`` the loop settles at tilt
  ``-beta`` and wheel angle ``(beta - b) / c``, so a start at tilt ``theta_0``, rate
  ``theta_dot_0``, wheel angle 0 and rest otherwise has the deviation
  ``e = (theta_0 + beta, -(beta - b) / c, theta_dot_0, 0, 0)`` and, on slip ground,
  the momentum ``p = m_T x_dot_0 + a theta_dot_0``; covered if its level is at most 1.

What the certificate does not cover (the IMU delay, sensor noise and drift,
pushes, the zero-order hold and the nonlinear terms) is not part of this verdict:
a covered run of the campaign may still fall from them, and the robustness study
reports those falls apart from the certificate's (none may fall without them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from twr.robust.spread_certificate import SpreadCertificate
from twr.tolerances import PLANT_FACTORS, perturbed_ice, perturbed_plant

__all__ = ["Coverage", "GROUNDS", "coverage", "start_deviation"]

GROUNDS: dict[str, str] = {"no_slip": "no_slip", "ice": "slip", "frictionless": "slip"}
"""The certificate's set (``slip`` or ``no_slip``) that holds each campaign surface."""


@dataclass(frozen=True)
class Coverage:
    """The verdict for one start: each condition and the start's level (``<= 1``: in the set)."""

    plant_inside: bool
    ground_inside: bool
    level: float

    @property
    def covered(self) -> bool:
        return self.plant_inside and self.ground_inside and self.level <= 1.0


def start_deviation(cert: SpreadCertificate, tilt0_rad: float, tilt_rate0_rad_s: float, com_offset_rad: float,
                    tilt_bias_rad: float) -> np.ndarray:
    """The deviation ``e`` (5,) of a start at wheel angle 0, otherwise at rest, from its steady state."""
    y_meas = np.array([tilt0_rad + tilt_bias_rad, 0.0, tilt_rate0_rad_s, 0.0, 0.0])
    return cert.deviation(y_meas, com_offset_rad - tilt_bias_rad)


def coverage(cert: SpreadCertificate, surface: str, values: Mapping[str, float]) -> Coverage:
    """Whether the certificate covers a campaign draw on ``surface`` (the module docstring's conditions).

    ``values`` are the draw's quantities as the campaign names them (:mod:`study.robustness.spreads`): Table 1
    factors ``m_P, ..., K_f`` (missing: 1), ``com_offset_deg``, ``tilt_bias_deg``, ``tilt0_deg``,
    ``tilt_rate0_deg_s``, ``ice_peak_scale``, ``ice_shape_scale`` (missing: nominal, 0 or 1).

    Raises
    ------
    KeyError
        An unknown surface (the message lists the known ones).
    """
    if surface not in GROUNDS:
        raise KeyError(f"unknown surface {surface!r} for the certificate; known: {', '.join(GROUNDS)}")
    factors = {k: float(values.get(k, 1.0)) for k in PLANT_FACTORS}
    plant_inside = cert.box.contains(factors)
    if surface == "ice":
        law = perturbed_ice(float(values.get("ice_peak_scale", 1.0)), float(values.get("ice_shape_scale", 1.0)))
        ground_inside = float(law.slope_at_zero) <= cert.k_max * (1.0 + 1e-12)
    else:
        ground_inside = True
    beta = math.radians(float(values.get("com_offset_deg", 0.0)))
    b = math.radians(float(values.get("tilt_bias_deg", 0.0)))
    theta_dot0 = math.radians(float(values.get("tilt_rate0_deg_s", 0.0)))
    e = start_deviation(cert, math.radians(float(values.get("tilt0_deg", 0.0))), theta_dot0, beta, b)
    ground = GROUNDS[surface]
    if ground == "slip":
        plant = perturbed_plant(cert.plant, factors)
        level = cert.level("slip", e, 0.0, p=plant.a * theta_dot0)  # x_dot_0 = 0
    else:
        level = cert.level("no_slip", e, 0.0)
    return Coverage(plant_inside=bool(plant_inside), ground_inside=bool(ground_inside), level=float(level))
