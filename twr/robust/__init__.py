"""Robust stability and synthesis over friction uncertainty, by LMIs (cvxpy + Clarabel).

One concept per module:

- :mod:`twr.robust.uncertainty`: the affine traction family ``A(k) = A0 + k b c^T``,
  its no-slip limit and the quotient that removes conserved modes;
- :mod:`twr.robust.eigen`: eigenvalue sweep over ``k`` and exact stability boundaries;
- :mod:`twr.robust.lmi`: the solver wrapper (Clarabel, tolerances, timing);
- :mod:`twr.robust.checks`: NumPy re-checks of every certificate, with stated margins;
- :mod:`twr.robust.verify`: re-checks every certificate of a saved bundle (``python -m twr.robust.verify DIR``);
- :mod:`twr.robust.quadratic`: quadratic stability, circle criterion, decay rate;
- :mod:`twr.robust.popov`: the Popov criterion (memoryless, time-invariant friction);
- :mod:`twr.robust.pdlf`: affine parameter-dependent Lyapunov functions (constant friction);
- :mod:`twr.robust.ellipsoid`: invariant ellipsoids without saturation;
- :mod:`twr.robust.synthesis`: the robust LMI state feedback (controller ``robust``).
"""
