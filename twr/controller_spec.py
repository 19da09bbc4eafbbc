"""Names of controller variants: a base controller, its prediction model, options and estimator, as one spec.

Studies run variants of a few base controllers (``nmpc_rti``, ``reaction_wheel``,
``traction_aware``, ...): with another prediction model, behind an estimator, with
an option.  :class:`ControllerSpec` holds those parts; its string form is the
stable name used in records, series keys and file names::

    base[MODEL model][OPTION]...[ESTIMATOR]

for example ``nmpc_rti[ice model][offset]``, ``reaction_wheel[est]`` or
``traction_aware[passive]``.  :meth:`ControllerSpec.parse` reads it back, so no
study or report takes a name apart with string operations.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

__all__ = ["ControllerSpec", "ESTIMATED", "OFFSET", "ESTIMATORS"]

ESTIMATED = "est"
"""Behind the delay/offset estimator (:mod:`twr.estimation.delay_offset`)."""
OFFSET = "offset"
"""Fed back the traction EKF's current-time, tilt-offset-free state (:mod:`twr.estimation.ekf`)."""
ESTIMATORS: tuple[str, ...] = (ESTIMATED, OFFSET)
"""The estimator qualifiers a name may end with."""

_PART = re.compile(r"\[([^\[\]]+)\]")


@dataclass(frozen=True)
class ControllerSpec:
    """A controller variant (see the module docstring).

    Parameters
    ----------
    base
        The base controller's name (letters, digits and ``_``).
    model
        The prediction model, e.g. ``"ice"`` for ``[ice model]`` (``None``: the controller's own).
    options
        Further qualifiers in their order (``"passive"``, ``"N=10"``, ``"faults"``, a mismatch model ``"ice"``).
    estimator
        One of :data:`ESTIMATORS`, or ``None``.
    """

    base: str
    model: str | None = None
    options: tuple[str, ...] = ()
    estimator: str | None = None

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", self.base or ""):
            raise ValueError(f"controller base name {self.base!r} must be letters, digits and '_'")
        if self.estimator is not None and self.estimator not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.estimator!r}; known: {list(ESTIMATORS)}")

    @classmethod
    def parse(cls, name: str) -> ControllerSpec:
        """The spec of a name in the string form of the module docstring; a malformed name raises ValueError."""
        base, _, rest = name.partition("[")
        rest = "[" + rest if rest else ""
        parts = _PART.findall(rest)
        if "".join(f"[{p}]" for p in parts) != rest:
            raise ValueError(f"malformed controller name {name!r}: expected base[qualifier]...")
        model, options, estimator = None, [], None
        for part in parts:
            if part in ESTIMATORS:
                estimator = part
            elif part.endswith(" model"):
                model = part.removesuffix(" model")
            else:
                options.append(part)
        return cls(base, model, tuple(options), estimator)

    def __str__(self) -> str:
        parts = ([f"{self.model} model"] if self.model else []) + list(self.options) + \
            ([self.estimator] if self.estimator else [])
        return self.base + "".join(f"[{p}]" for p in parts)

    def option(self, key: str) -> str | None:
        """The value of the option ``key=VALUE`` (``"N=10"``: ``option("N") == "10"``); ``None`` if absent.

        Raises
        ------
        ValueError
            If the option is given twice.
        """
        values = [o.partition("=")[2] for o in self.options if o.partition("=")[0] == key and "=" in o]
        if len(values) > 1:
            raise ValueError(f"controller {self}: option {key!r} given {len(values)} times")
        return values[0] if values else None

    @property
    def bare(self) -> ControllerSpec:
        """The same controller without its estimator."""
        return replace(self, estimator=None)

    def with_estimator(self, estimator: str | None) -> ControllerSpec:
        """The same controller behind ``estimator`` (``None``: bare)."""
        return replace(self, estimator=estimator)
