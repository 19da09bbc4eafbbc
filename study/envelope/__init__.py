"""``nox -s envelope``: the actuator envelope on a fine grid, with a re-tuning check, and the recoverability frontier
on the fine map (:mod:`study.envelope.session`).

Both computations are shared with the reproduction session (its coarse envelope, its named readings and coarse
frontier map) and live below both, in :mod:`study.common.envelope` and :mod:`study.common.frontier`; this package
holds what only the envelope session does: its grids, the re-tuning check, the fine frontier's plan
(:mod:`study.envelope.frontier`) and the bundle ``reports/out/envelope/``.
"""
