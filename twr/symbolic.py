"""Parameter objects whose numbers are CasADi symbols: one problem built once, re-used for every plant.

The NMPC (:mod:`mpc.problem`), the recoverability frontier
(:mod:`study.frontier_ocp`) and the compiled closed loop
(:mod:`twr.simulate`) take a plant's numbers as *inputs* of a
compiled function instead of constants.  They build the model from the same
:class:`~twr.params.PlantParams` (and friction-law) dataclasses, with the
chosen fields set to entries of one CasADi symbol.  The dataclasses' validation
needs numbers, so the instance is assembled field by field; every derived
quantity (``a``, ``I_O``, ``m_T``, ...) is still the dataclass's property,
computed once, symbolically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any, TypeVar

import casadi as ca
import numpy as np

from twr.params import PlantParams

__all__ = ["assemble", "symbolic_plant", "values"]

T = TypeVar("T")


def assemble(cls: type[T], entries: Mapping[str, Any]) -> T:
    """An instance of the frozen dataclass ``cls`` with ``entries`` as its fields (symbols allowed, no validation).

    Raises
    ------
    KeyError
        If a field of ``cls`` has no entry (it is named).
    """
    missing = [f.name for f in fields(cls) if f.name not in entries]  # type: ignore[arg-type]
    if missing:
        raise KeyError(f"{cls.__name__} needs the fields {missing}")
    obj = object.__new__(cls)
    for f in fields(cls):  # type: ignore[arg-type]
        object.__setattr__(obj, f.name, entries[f.name])
    return obj


def symbolic_plant(names: Sequence[str], fixed: PlantParams | Mapping[str, Any], symbol: str = "model"
                   ) -> tuple[PlantParams, ca.SX]:
    """A :class:`PlantParams` whose fields ``names`` are the entries of one symbol; the others from ``fixed``.

    ``fixed`` is a plant (its values are taken for the other fields) or a mapping of them.
    """
    sym = ca.SX.sym(symbol, len(names))
    base = {f.name: getattr(fixed, f.name) for f in fields(PlantParams)} if isinstance(fixed, PlantParams) else fixed
    entries = dict(base)
    entries.update({name: sym[i] for i, name in enumerate(names)})
    return assemble(PlantParams, entries), sym


def values(obj: Any, names: Sequence[str]) -> np.ndarray:
    """The numbers of the fields ``names`` of ``obj`` (the numeric counterpart of :func:`symbolic_plant`)."""
    return np.array([float(getattr(obj, name)) for name in names])
