"""The actuator envelope (issue 20, item 5), shared by the reproduction session (a coarse grid) and the envelope
session (a fine one, ``nox -s envelope``): which actuators reproduce the paper's Sec. 4 outcomes and orderings.

- :mod:`~study.common.envelope.grid`: the grid of actuator points (:class:`EnvelopeGrid`, :data:`COARSE_GRID`);
- :mod:`~study.common.envelope.runs`: one controller at one point on the paper's surfaces (:func:`run_task`);
- :mod:`~study.common.envelope.verdict`: a point's verdict from its runs, and when the contact model is needed;
- :mod:`~study.common.envelope.compute`: the whole grid on the campaign engine (:func:`compute_envelope`).
"""

from study.common.envelope.compute import CHOICES, RECORD_KEYS, compute_envelope, evaluate_point, summarise
from study.common.envelope.grid import COARSE_GRID, EnvelopeGrid
from study.common.envelope.runs import RunTask, run_task
from study.common.envelope.verdict import point_verdict, runs_to_rerun

__all__ = ["CHOICES", "COARSE_GRID", "EnvelopeGrid", "RECORD_KEYS", "RunTask", "compute_envelope", "evaluate_point",
           "point_verdict",
           "run_task", "runs_to_rerun", "summarise"]
