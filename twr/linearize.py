"""Linearisation of the plant by CasADi automatic differentiation.

The Jacobians are taken of the same :func:`twr.dynamics.state_derivative`
that the simulator integrates, so design model and simulation model cannot
drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from twr.dynamics import state_derivative
from twr.params import PlantParams
from twr.state import N_STATES
from twr.surfaces import Surface

__all__ = ["LinearModel", "linearize"]


@dataclass(frozen=True)
class LinearModel:
    """``dz/dt = A (z - z_eq) + B (u - u_eq)`` in the plant coordinates of :mod:`twr.state`."""

    A: np.ndarray
    B: np.ndarray
    z_eq: np.ndarray
    u_eq: np.ndarray
    surface: str


def linearize(
    p: PlantParams, surface: Surface, z_eq: np.ndarray | None = None, u_eq: np.ndarray | None = None
) -> LinearModel:
    """Jacobians of ``f(z, u)`` at ``(z_eq, u_eq)`` (default: upright, at rest, no current).

    For slip surfaces the friction law enters through its slope at ``v_r = 0``;
    the ``frictionless`` surface gives the ``mu = 0`` model of Secs. 3.2-3.3.
    """
    z_eq = np.zeros(N_STATES) if z_eq is None else np.asarray(z_eq, dtype=float)
    u_eq = np.zeros(2) if u_eq is None else np.asarray(u_eq, dtype=float)
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 2)
    f = state_derivative(p, surface, z, u)
    jac = ca.Function("plant_jacobians", [z, u], [ca.jacobian(f, z), ca.jacobian(f, u)])
    A, B = (np.asarray(m, dtype=float) for m in jac(z_eq, u_eq))
    return LinearModel(A=A, B=B, z_eq=z_eq, u_eq=u_eq, surface=surface.name)
