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
- :mod:`twr.robust.synthesis`: the traction-only LMI state feedback (controller ``robust``);
- :mod:`twr.robust.polytope`: the uncertainty model over the campaign's plant tolerances (:mod:`twr.tolerances`):
  the multi-affine linearised models on the measured states and the primitive box and polytope that hold them;
- :mod:`twr.robust.spread_certificate`: the invariant-set certificate over that polytope, the traction sector
  and any COM offset and tilt bias, and its NumPy check;
- :mod:`twr.robust.spread_design`: its synthesis and the stored design (controller ``robust_spread``);
- :mod:`twr.robust.coverage`: whether a campaign draw lies inside the certified set.
"""
