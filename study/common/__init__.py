"""What every study shares: bundle writing and publication, provenance, the session skeleton, run records,
the recovery rule, the named controllers, the paper's expected outcomes and orderings (``paper_outcomes``) and the
actuator envelope (``envelope``: the reproduction's coarse one and ``nox -s envelope``'s fine one)."""
