"""What the robot's sensor set costs each campaign controller: ``NAME`` against ``NAME[ideal]`` on the same draws.

Per controller and surface, over the draws run with both (the first ``nmpc_runs``): the outcome with the
robot's estimate of ``x`` and ``x_dot`` (the default entry) and with the measured ones (``[ideal]``), the
success rates with their Wilson intervals, the discordant pairs and the exact McNemar p-value
(:func:`study.common.intervals.sign_test`), and the cost in success rate (ideal less robot).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pandas as pd

from study.common.intervals import sign_test, wilson
from study.robustness.runs import IDEAL
from twr.controller_spec import ControllerSpec

__all__ = ["feedback_records", "robot_name"]


def robot_name(ideal: str) -> str | None:
    """The default (robot-feedback) entry of an ``[ideal]`` name, ``None`` for any other name."""
    spec = ControllerSpec.parse(ideal)
    if IDEAL not in spec.options:
        return None
    return str(replace(spec, options=tuple(o for o in spec.options if o != IDEAL)))


def feedback_records(df: pd.DataFrame, confidence: float = 0.95) -> list[dict[str, Any]]:
    """One record per ``[ideal]`` entry and surface (see the module docstring); columns of ``runs.parquet``."""
    out: list[dict[str, Any]] = []
    names = list(dict.fromkeys(df["controller"]))
    for ideal in names:
        robot = robot_name(ideal)
        if robot is None or robot not in names:
            continue
        for surf in dict.fromkeys(df.loc[df["controller"] == ideal, "surface"]):
            i = df[(df["controller"] == ideal) & (df["surface"] == surf)]
            r = df[(df["controller"] == robot) & (df["surface"] == surf)]
            m = i.merge(r, on="draw", suffixes=("_ideal", "_robot"))
            if m.empty:
                continue
            up_i, up_r = ~m["fell_ideal"].astype(bool), ~m["fell_robot"].astype(bool)
            only_ideal, only_robot = int((up_i & ~up_r).sum()), int((up_r & ~up_i).sum())
            n = len(m)
            rec: dict[str, Any] = {"controller": robot, "ideal": ideal, "surface": surf, "pairs": n,
                                   "only_ideal_stayed_up": only_ideal, "only_robot_stayed_up": only_robot,
                                   "mcnemar_p": sign_test(only_ideal, only_robot), "confidence": confidence}
            for side, up in (("robot", up_r), ("ideal", up_i)):
                k = int(up.sum())
                lo, hi = wilson(k, n, confidence)
                rec.update({f"{side}_success_rate": k / n, f"{side}_ci_low": lo, f"{side}_ci_high": hi})
            rec["cost_success_rate"] = rec["ideal_success_rate"] - rec["robot_success_rate"]
            out.append(rec)
    return out
