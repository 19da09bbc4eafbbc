"""What share of the campaign's draws the robust design's certificate covers, and how the runs there end.

Each draw of a surface is classified by :func:`twr.robust.coverage.coverage`: its plant inside
the certified polytope, its ground inside the certified traction sector, its start inside the
certified set of its offset's steady state.  For every controller the success rate on the covered
draws (the same draws: the campaign is paired) is reported beside its rate on all of them.  The
covered runs still carry what the certificate leaves out (noise, drift, IMU delay, pushes, the hold and
the nonlinear terms), so a fall there is not a certificate failure; ``covered_without_push`` also
drops the draws whose push lands within the run (the certificate does not bound a push), and the
falls of ``robust`` there are counted apart (``robust_falls_without_push``).
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from study.robustness.analysis import wilson

__all__ = ["certified_records", "draw_coverage", "CERTIFIED_CONTROLLER"]

CERTIFIED_CONTROLLER = "robust_spread"
"""The controller whose certificate is checked."""


def draw_coverage(df: pd.DataFrame, cert: Any | None = None) -> pd.DataFrame:
    """One row per (surface, draw) of ``df`` (``runs.parquet``): ``covered``, each condition and the level.

    ``cert`` defaults to the robust design's certificate for the campaign's nominal plant.
    """
    from twr.robust.coverage import coverage

    if cert is None:
        from twr.interpretation import MAIN, resolve
        from twr.robust.spread_design import spread_design

        cert = spread_design(resolve(MAIN)).certificate  # the campaign's nominal plant (study.robustness.runs)
    cols = [c for c in df.columns if c.startswith("p_")]
    draws = df.drop_duplicates(["surface", "draw"])[["surface", "draw", *cols]]
    rows = []
    for rec in draws.to_dict(orient="records"):
        values = {c[2:]: float(rec[c]) for c in cols if pd.notna(rec[c])}
        cv = coverage(cert, rec["surface"], values)
        rows.append({"surface": rec["surface"], "draw": int(rec["draw"]), "covered": cv.covered,
                     "plant_inside": cv.plant_inside, "ground_inside": cv.ground_inside, "level": cv.level})
    return pd.DataFrame(rows)


def _pushed(df: pd.DataFrame, duration_s: float) -> pd.Series:
    if "p_push_time_s" not in df.columns:
        return pd.Series(False, index=df.index)
    return (df["p_push_time_s"] < duration_s) & (df["p_push_impulse_Ns"].abs() > 0)


def certified_records(df: pd.DataFrame, duration_s: float, cert: Any | None = None,
                      confidence: float = 0.95) -> dict[str, Any]:
    """``certified.json``: the covered share per surface and each controller's success on the covered draws."""
    cov = draw_coverage(df, cert)
    merged = df.merge(cov, on=["surface", "draw"], how="left", validate="many_to_one")
    merged["pushed"] = _pushed(merged, duration_s)
    shares = []
    for surf, g in cov.groupby("surface", sort=False):
        n = len(g)
        shares.append({
            "surface": surf, "draws": n, "covered": int(g["covered"].sum()),
            "covered_share": float(g["covered"].mean()) if n else float("nan"),
            "plant_inside_share": float(g["plant_inside"].mean()) if n else float("nan"),
            "ground_inside_share": float(g["ground_inside"].mean()) if n else float("nan"),
            "median_level": float(g["level"].median()) if n else float("nan"),
        })
    rows = []
    for (ctrl, surf), g in merged.groupby(["controller", "surface"], sort=False):
        c = g[g["covered"]]
        c_np = c[~c["pushed"]]
        rec: dict[str, Any] = {"controller": ctrl, "surface": surf, "runs": len(g),
                               "success_rate": float(1.0 - g["fell"].mean()) if len(g) else float("nan")}
        for key, sub in (("covered", c), ("covered_without_push", c_np)):
            n, falls = len(sub), int(sub["fell"].sum())
            lo, hi = wilson(n - falls, n, confidence)
            rec.update({f"{key}_runs": n, f"{key}_falls": falls,
                        f"{key}_success_rate": (n - falls) / n if n else float("nan"),
                        f"{key}_ci_low": lo, f"{key}_ci_high": hi})
        rows.append(rec)
    robust_np = [r for r in rows if r["controller"] == CERTIFIED_CONTROLLER]
    return {
        "controller": CERTIFIED_CONTROLLER,
        "shares": shares,
        "controllers": rows,
        "robust_falls_without_push": int(sum(r["covered_without_push_falls"] for r in robust_np)),
        "note": "covered: the draw's plant in the certified polytope, its ice law in the certified sector and its "
                "start in the certified set of its offset's steady state (twr.robust.coverage); the runs still have "
                "noise, drift, IMU delay and (unless 'without_push') a push, which the certificate does not cover.",
    }
