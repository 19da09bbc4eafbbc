"""Summaries of a robustness campaign: success rates with Wilson intervals, and what drives the falls.

Sensitivity: a logistic regression of ``fell`` on the drawn quantities, per
controller x surface, each quantity scaled to ``[-1, 1]`` over its spread, so
a coefficient is the change of the log-odds of a fall from the middle to the
top of the range (and its sign says which end falls).  A quantity spread
symmetrically about zero (COM offset, initial tilt rate, tilt bias) also
enters by its magnitude ``|x|`` (scaled the same way), since an offset of
either sign can make a robot fall.  Why a logistic fit
and not Sobol indices: the outcome is binary, the draws are plain Monte Carlo
(every run also counts for the success rates, which need independent draws;
Saltelli's design would not give them), and with 10^3 runs per cell a
15-parameter logistic model is well determined, gives a direction as well as
a size, and a Wald standard error per coefficient.  A small ridge penalty
(``RIDGE``) keeps the fit finite when the falls are (nearly) separable; cells
with fewer than ``MIN_EVENTS`` falls or successes are not fitted (reported as such).

Estimator entries (:func:`estimator_records`): each ``NAME[est]`` beside its bare
``NAME`` on the same draws (paired by draw index), over all its draws and split by
the draw's IMU delay in 50 Hz periods (the estimator always assumes one), with the
discordant pairs and an exact McNemar test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import minimize
from scipy.stats import binomtest

__all__ = ["summary_records", "sensitivity", "estimator_records", "delay_records", "wilson", "RIDGE", "MIN_EVENTS",
           "parameter_columns", "recoverable_summary"]

RIDGE = 1e-2
"""L2 penalty on the standardised coefficients (not on the intercept)."""
MIN_EVENTS = 5
"""A cell is fitted only with at least this many falls and this many non-falls."""


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (``(nan, nan)`` for ``n = 0``)."""
    if n == 0:
        return math.nan, math.nan
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


ESTIMATED = "[est]"


def _rate(g: pd.DataFrame, confidence: float) -> dict[str, Any]:
    n, falls = len(g), int(g["fell"].sum())
    low, high = wilson(n - falls, n, confidence)
    return {"runs": n, "falls": falls, "success_rate": (n - falls) / n if n else math.nan, "ci_low": low,
            "ci_high": high}


def estimator_records(df: pd.DataFrame, confidence: float = 0.95) -> list[dict[str, Any]]:
    """Each ``NAME[est]`` against the bare ``NAME`` on the same draws, per surface and by the draw's IMU delay.

    Parameters
    ----------
    df
        The runs (columns ``controller``, ``surface``, ``draw``, ``fell``, ``imu_delay_steps``,
        ``control_rate_hz``).
    confidence
        Of the Wilson intervals.

    Returns
    -------
    list of dict
        Per estimator entry, surface and ``delay`` (``"all"``, or the draw's IMU delay in the
        estimator entry's control periods): ``bare`` and ``est`` (runs, falls, success rate and
        Wilson interval, control rate), the pairs in which both fell, only the bare one fell,
        only the estimated one fell, and the exact McNemar p-value of the discordant pairs
        (two-sided binomial test, ``None`` without discordant pairs).  Only draws run with
        both controllers count.
    """
    out: list[dict[str, Any]] = []
    names = list(dict.fromkeys(df["controller"]))
    for est in [c for c in names if c.endswith(ESTIMATED)]:
        bare = est[: -len(ESTIMATED)]
        if bare not in names:
            continue
        for surf in dict.fromkeys(df.loc[df["controller"] == est, "surface"]):
            e = df[(df["controller"] == est) & (df["surface"] == surf)]
            b = df[(df["controller"] == bare) & (df["surface"] == surf)]
            m = e.merge(b, on="draw", suffixes=("_est", "_bare"))
            if m.empty:
                continue
            groups: list[tuple[Any, pd.DataFrame]] = [("all", m)]
            groups += [(int(k), g) for k, g in m.groupby("imu_delay_steps_est", sort=True)]
            for delay, g in groups:
                fe, fb = g["fell_est"].astype(bool), g["fell_bare"].astype(bool)
                only_bare, only_est = int((fb & ~fe).sum()), int((fe & ~fb).sum())
                disc = only_bare + only_est
                rec: dict[str, Any] = {
                    "controller": est,
                    "bare": bare,
                    "surface": surf,
                    "delay": delay,
                    "pairs": len(g),
                    "bare_rate_hz": float(g["control_rate_hz_bare"].iloc[0]),
                    "est_rate_hz": float(g["control_rate_hz_est"].iloc[0]),
                    "both_fell": int((fb & fe).sum()),
                    "only_bare_fell": only_bare,
                    "only_est_fell": only_est,
                    "mcnemar_p": float(binomtest(only_bare, disc).pvalue) if disc else None,
                    "confidence": confidence,
                }
                for side, fell in (("bare", fb), ("est", fe)):
                    r = _rate(pd.DataFrame({"fell": fell}), confidence)
                    rec.update({f"{side}_{k}": v for k, v in r.items()})
                out.append(rec)
    return out


def delay_records(df: pd.DataFrame, rate_hz: float = 50.0, confidence: float = 0.95) -> list[dict[str, Any]]:
    """Success of every controller per surface, split by the draw's IMU delay in periods of the robot's rate.

    The split is the same for every controller (the draw's delay, column ``p_imu_delay_ms``, rounded to
    periods of ``rate_hz`` as the 50 Hz runs round it), so a 1 kHz controller is split on the same draws as
    the 50 Hz ones: what the robot NMPC's delay assumption or identification costs where the draw's delay
    differs, beside what the same draws do to the others.

    Parameters
    ----------
    df
        The runs (columns ``controller``, ``surface``, ``fell``, ``p_imu_delay_ms``, ``control_rate_hz``).
    rate_hz
        The rate whose periods count the delay (the robot's 50 Hz).
    confidence
        Of the Wilson intervals.

    Returns
    -------
    list of dict
        Per controller, surface and ``delay`` (periods of ``rate_hz``): runs, falls, success rate and its Wilson
        interval, the controller's own rate.  Empty if the delay is not drawn.
    """
    if "p_imu_delay_ms" not in df.columns:
        return []
    periods = np.rint(df["p_imu_delay_ms"].to_numpy(float) * 1e-3 * rate_hz).astype(int)
    out: list[dict[str, Any]] = []
    for (ctrl, surf), g in df.assign(delay_periods=periods).groupby(["controller", "surface"], sort=False):
        for delay, h in g.groupby("delay_periods", sort=True):
            out.append({"controller": ctrl, "surface": surf, "delay": int(delay), "delay_rate_hz": rate_hz,
                        "control_rate_hz": float(h["control_rate_hz"].iloc[0]), "confidence": confidence,
                        **_rate(h, confidence)})
    return out


def summary_records(df: pd.DataFrame, confidence: float = 0.95) -> list[dict[str, Any]]:
    """Per controller x surface: runs, falls, success rate (not fallen) and its Wilson interval."""
    out = []
    for (ctrl, surf), g in df.groupby(["controller", "surface"], sort=False):
        n = len(g)
        falls = int(g["fell"].sum())
        ci = binomtest(n - falls, n).proportion_ci(confidence_level=confidence, method="wilson")
        rec = {
            "controller": ctrl,
            "surface": surf,
            "runs": n,
            "falls": falls,
            "success_rate": (n - falls) / n,
            "ci_low": float(ci.low),
            "ci_high": float(ci.high),
            "confidence": confidence,
            "recovered": int(g["recovered"].sum()),
        }
        ok = g[~g["fell"]]
        cols = (
            "max_tilt_deg",
            "settling_time_s",
            "settling_time_5pct_s",
            "overshoot_deg",
            "peak_drive_current_A",
            "peak_rw_current_A",
        )
        for col in cols:
            vals = ok[col].dropna().to_numpy()
            rec[f"{col}_median"] = float(np.median(vals)) if vals.size else None
            rec[f"{col}_p95"] = float(np.percentile(vals, 95)) if vals.size else None
        rec["not_settled"] = int(ok["settling_time_s"].isna().sum())
        rec["not_settled_5pct"] = int(ok["settling_time_5pct_s"].isna().sum())
        if "recoverable" in g:
            rec.update(recoverable_summary(g, confidence))
        out.append(rec)
    return out


def recoverable_summary(g: pd.DataFrame, confidence: float = 0.95) -> dict[str, Any]:
    """Success over the draws some admissible input can recover (:mod:`study.robustness.recoverable`).

    ``recoverable_runs``, ``recoverable_falls``, ``recoverable_success_rate`` and its Wilson interval
    (``recoverable_ci_low``, ``recoverable_ci_high``) over the runs whose draw is recoverable on their surface;
    ``recoverability_method``: how those verdicts were reached, each method with its count of runs (``"ocp"``:
    the exact OCP; ``"linear_surrogate"``: the screened draws; ``"ocp_failed"``: left unclassified, in no rate);
    and the checks: ``unrecoverable_runs`` and ``unrecoverable_successes`` (runs that stayed up on a draw no
    admissible input recovers: in a run shorter than the fall it would be a slow fall, else a wrong verdict),
    ``unclassified_runs``.
    """
    verdict = g["recoverable"]
    known = verdict.notna().to_numpy()
    rec_mask = (verdict == True).fillna(False).to_numpy(bool)  # noqa: E712 (a nullable boolean column)
    fell = g["fell"].to_numpy(bool)
    n, falls = int(rec_mask.sum()), int(fell[rec_mask].sum())
    low, high = wilson(n - falls, n, confidence)
    methods = g["recoverability_method"].fillna("none").value_counts().sort_index()
    return {
        "recoverable_runs": n,
        "recoverable_falls": falls,
        "recoverable_success_rate": (n - falls) / n if n else math.nan,
        "recoverable_ci_low": low,
        "recoverable_ci_high": high,
        "recoverability_method": ", ".join(f"{m} ({int(k)})" for m, k in methods.items()),
        "unrecoverable_runs": int((known & ~rec_mask).sum()),
        "unrecoverable_successes": int((known & ~rec_mask & ~fell).sum()),
        "unclassified_runs": int((~known).sum()),
    }


def parameter_columns(df: pd.DataFrame) -> list[str]:
    """The drawn quantities (columns ``p_*``) that vary in ``df``."""
    return [c for c in df.columns if c.startswith("p_") and df[c].nunique() > 1]


def _fit(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Ridge-penalised logistic regression by Newton's method with a trust region (SciPy's ``trust-exact``).

    The penalised negative log-likelihood is smooth and strictly convex, and its Hessian ``A' W A + diag(pen)``
    is cheap in closed form, so Newton steps converge quadratically; ``converged`` is SciPy's verdict with the
    gradient tolerance ``gtol`` relative to the number of runs (the likelihood is a sum over runs).
    """
    n, k = X.shape
    A = np.column_stack([np.ones(n), X])
    pen = np.r_[0.0, np.full(k, RIDGE)]

    def prob(b: np.ndarray) -> np.ndarray:
        return 0.5 * (1.0 + np.tanh(0.5 * (A @ b)))

    def f(b: np.ndarray) -> tuple[float, np.ndarray]:
        eta = A @ b
        nll = float(np.sum(np.logaddexp(0.0, eta) - y * eta) + 0.5 * np.sum(pen * b * b))
        return nll, A.T @ (prob(b) - y) + pen * b

    def hess(b: np.ndarray) -> np.ndarray:
        mu = prob(b)
        return A.T @ (A * (mu * (1 - mu))[:, None]) + np.diag(pen)

    res = minimize(f, np.zeros(k + 1), jac=True, hess=hess, method="trust-exact",
                   options={"gtol": 1e-9 * n, "maxiter": 200})
    se = np.sqrt(np.clip(np.diag(np.linalg.inv(hess(res.x))), 0.0, None))
    return res.x, se, bool(res.success)


def _design(g: pd.DataFrame, cols: list[str], ranges: dict[str, tuple[float, float]]) -> tuple[np.ndarray, list[str]]:
    """Regressors scaled to [-1, 1]; a range symmetric about 0 also enters by its magnitude ``|x|``."""
    X, names = [], []
    for c in cols:
        lo, hi = ranges[c]
        x = g[c].to_numpy(float)
        X.append((x - 0.5 * (lo + hi)) / (0.5 * (hi - lo)))
        names.append(c[2:])
        if lo < 0 < hi and math.isclose(-lo, hi):
            X.append(2.0 * np.abs(x) / hi - 1.0)
            names.append(f"|{c[2:]}|")
    return (np.column_stack(X) if X else np.zeros((len(g), 0))), names


def sensitivity(df: pd.DataFrame, ranges: dict[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """Logistic fit of ``fell`` per controller x surface (see the module docstring).

    Parameters
    ----------
    df
        The runs.
    ranges
        ``column -> (low, high)`` of each drawn quantity (the spread's range), for the scaling.
    """
    out = []
    for (ctrl, surf), g in df.groupby(["controller", "surface"], sort=False):
        # the ice law's coefficients act on the ice surface only
        cols = [c for c in parameter_columns(g) if c in ranges and (surf == "ice" or not c.startswith("p_ice_"))]
        X, names = _design(g, cols, ranges)
        y = g["fell"].to_numpy(float)
        falls = int(y.sum())
        rec: dict[str, Any] = {"controller": ctrl, "surface": surf, "runs": len(g), "falls": falls}
        if falls < MIN_EVENTS or len(g) - falls < MIN_EVENTS or not cols:
            rec.update(fitted=False, reason=f"fewer than {MIN_EVENTS} falls or non-falls", coefficients=[])
            out.append(rec)
            continue
        beta, se, ok = _fit(X, y)
        coefs = [
            {"parameter": c, "coef": float(b), "se": float(s), "z": float(b / s) if s > 0 else math.nan}
            for c, b, s in zip(names, beta[1:], se[1:], strict=True)
        ]
        coefs.sort(key=lambda r: -abs(r["coef"]))
        rec.update(fitted=True, converged=ok, intercept=float(beta[0]), coefficients=coefs, ridge=RIDGE)
        out.append(rec)
    return out
