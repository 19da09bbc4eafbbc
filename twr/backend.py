"""Scalar-type-generic maths: one model, written once, for NumPy and CasADi.

Every model function in :mod:`twr` (friction laws, motors, equations of motion)
is written with the helpers below, so that the same code evaluates on floats,
NumPy arrays and CasADi ``SX``/``MX`` symbols.  Simulation, automatic
linearisation and the NMPC therefore all use one set of equations.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["is_symbolic", "sin", "cos", "exp", "tanh", "atan", "sqrt", "fabs", "where", "vertcat"]

_SYMBOLIC = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values: Any) -> bool:
    """Return ``True`` if any argument is a CasADi type."""
    return any(isinstance(v, _SYMBOLIC) for v in values)


def _unary(np_fn, ca_fn):
    def fn(x):
        return ca_fn(x) if is_symbolic(x) else np_fn(x)

    fn.__name__ = np_fn.__name__
    fn.__doc__ = f"``{np_fn.__name__}`` for NumPy values and CasADi symbols."
    return fn


sin = _unary(np.sin, ca.sin)
cos = _unary(np.cos, ca.cos)
exp = _unary(np.exp, ca.exp)
tanh = _unary(np.tanh, ca.tanh)
atan = _unary(np.arctan, ca.atan)
sqrt = _unary(np.sqrt, ca.sqrt)
fabs = _unary(np.abs, ca.fabs)


def where(condition: Any, if_true: Any, if_false: Any) -> Any:
    """Elementwise selection that differentiates through the chosen branch.

    CasADi's ``if_else`` is used for symbols: at ``condition`` boundaries the
    derivative is that of the selected branch, which keeps odd friction laws
    such as ``sign(v) g(|v|)`` correctly differentiable at ``v = 0``.
    """
    if is_symbolic(condition, if_true, if_false):
        return ca.if_else(condition, if_true, if_false)
    return np.where(condition, if_true, if_false)


def vertcat(*items: Any) -> Any:
    """Stack scalars (or equal-shape arrays) into a column / leading axis."""
    if is_symbolic(*items):
        return ca.vertcat(*items)
    return np.stack(np.broadcast_arrays(*[np.asarray(i, dtype=float) for i in items]))
