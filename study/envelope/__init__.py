"""``nox -s envelope``: the actuator envelope on a fine grid, with a re-tuning check (:mod:`study.envelope.session`).

The computation is shared with the reproduction session (its coarse envelope) and lives below both, in
:mod:`study.common.envelope`; this package holds what only the envelope session does: its grids, the re-tuning
check and the bundle ``reports/out/envelope/``.
"""
