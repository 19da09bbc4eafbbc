"""What share of the campaign's draws the robust design's certificate covers, how the runs there end, and the
certificate's own check on them.

Each draw of a surface is classified by :func:`twr.robust.coverage.coverage`: its plant inside
the certified polytope (the campaign's tolerances scaled by the design's ``rho``,
:mod:`twr.robust.spread_scale`), its ground inside the certified traction sector, its start inside the
certified set of its offset's steady state.  For every controller the success rate on the covered
draws (the same draws: the campaign is paired) is reported beside its rate on all of them.

The campaign's covered runs still carry what the certificate leaves out (sensor noise and drift, IMU
delay, pushes), so a fall there is not a certificate failure.  The certificate is checked by a
*replay* of every covered draw (:func:`replay_specs`, on the campaign engine): ``robust_spread`` on the
draw's plant, ground, start, COM offset and tilt bias, without noise, drift, delay and push.  A replay that
falls is a bug in the certificate (or in the coverage test): :func:`check_replays` raises
:class:`CertificateBug`, naming the draws, so the session fails loudly and publishes nothing.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pandas as pd

from study.robustness.analysis import wilson
from study.robustness.campaign import rate_for
from study.robustness.runs import RunSpec
from study.robustness.spreads import Draw

__all__ = ["certified_records", "draw_coverage", "replay_specs", "check_replays", "summary_columns",
           "CertificateBug", "CERTIFIED_CONTROLLER"]

CERTIFIED_CONTROLLER = "robust_spread"
"""The controller whose certificate is checked."""


class CertificateBug(RuntimeError):
    """A covered draw fell in its replay: the certificate (or the coverage test) is wrong."""


def draw_coverage(df: pd.DataFrame, cert: Any) -> pd.DataFrame:
    """One row per (surface, draw) of ``df`` (``runs.parquet``): ``covered``, each condition and the level."""
    from twr.robust.coverage import coverage

    cols = [c for c in df.columns if c.startswith("p_")]
    draws = df.drop_duplicates(["surface", "draw"])[["surface", "draw", *cols]]
    rows = []
    for rec in draws.to_dict(orient="records"):
        values = {c[2:]: float(rec[c]) for c in cols if pd.notna(rec[c])}
        cv = coverage(cert, rec["surface"], values)
        rows.append({"surface": rec["surface"], "draw": int(rec["draw"]), "covered": cv.covered,
                     "plant_inside": cv.plant_inside, "ground_inside": cv.ground_inside, "level": cv.level})
    return pd.DataFrame(rows, columns=["surface", "draw", "covered", "plant_inside", "ground_inside", "level"])


def replay_specs(df: pd.DataFrame, cov: pd.DataFrame, duration_s: float) -> list[RunSpec]:
    """The replays of every covered draw (module docstring), in (surface, draw) order; ``run_id`` from 0."""
    cols = [c for c in df.columns if c.startswith("p_")]
    ours = df[df["controller"] == CERTIFIED_CONTROLLER].drop_duplicates(["surface", "draw"])
    covered = ours.merge(cov[cov["covered"]][["surface", "draw"]], on=["surface", "draw"])
    specs = []
    for rec in covered.sort_values(["surface", "draw"]).to_dict(orient="records"):
        values = {c[2:]: float(rec[c]) for c in cols if pd.notna(rec[c])}
        specs.append(RunSpec(run_id=len(specs), controller=CERTIFIED_CONTROLLER, surface=rec["surface"],
                             draw=Draw(int(rec["draw"]), values, int(rec["seed"])), duration_s=duration_s,
                             control_rate_hz=rate_for(CERTIFIED_CONTROLLER), replay=True))
    return [replace(s, run_id=i) for i, s in enumerate(specs)]


def check_replays(replays: pd.DataFrame) -> dict[str, Any]:
    """The record of the replays (runs, falls, runs that left the model's validity); raises on a fall.

    Raises
    ------
    CertificateBug
        A replay fell: the message names its surface, draw and plant factors.
    """
    n = len(replays)
    fell = replays[replays["fell"]] if n else replays
    out = {"replayed_draws": n, "falls": len(fell),
           "what_is_replayed": "robust_spread on the covered draw's plant, ground, start, COM offset and tilt bias; "
                               "no sensor noise or drift, no IMU delay, no push (what the certificate leaves out)"}
    if "physically_valid" in replays.columns and n:
        out["outside_validity"] = int((~replays["physically_valid"].astype(bool)).sum())
    if len(fell):
        names = "; ".join(f"{r['surface']} draw {r['draw']}" for r in fell.to_dict(orient="records"))
        raise CertificateBug(f"CERTIFICATE BUG: {len(fell)} of {n} draws inside the certified set of "
                             f"{CERTIFIED_CONTROLLER} fell in their replay without noise, delay or push: {names}")
    return out


def _pushed(df: pd.DataFrame, duration_s: float) -> pd.Series:
    if "p_push_time_s" not in df.columns:
        return pd.Series(False, index=df.index)
    return (df["p_push_time_s"] < duration_s) & (df["p_push_impulse_Ns"].abs() > 0)


def _rate(sub: pd.DataFrame, key: str, confidence: float) -> dict[str, Any]:
    n, falls = len(sub), int(sub["fell"].sum())
    lo, hi = wilson(n - falls, n, confidence)
    return {f"{key}_runs": n, f"{key}_falls": falls, f"{key}_success_rate": (n - falls) / n if n else math.nan,
            f"{key}_ci_low": lo, f"{key}_ci_high": hi}


def certified_records(df: pd.DataFrame, duration_s: float, cov: pd.DataFrame, cert: Any,
                      replay: dict[str, Any] | None = None, confidence: float = 0.95) -> dict[str, Any]:
    """``certified.json``: the design's ``rho``, the covered share per surface and over every draw, each
    controller's success on the covered draws beside its rate on all of them, and the replay record."""
    merged = df.merge(cov, on=["surface", "draw"], how="left", validate="many_to_one")
    merged["pushed"] = _pushed(merged, duration_s)
    shares = []
    for surf, g in cov.groupby("surface", sort=False):
        n = len(g)
        shares.append({
            "surface": surf, "draws": n, "covered": int(g["covered"].sum()),
            "covered_share": float(g["covered"].mean()) if n else math.nan,
            "plant_inside_share": float(g["plant_inside"].mean()) if n else math.nan,
            "ground_inside_share": float(g["ground_inside"].mean()) if n else math.nan,
            "start_inside_share": float((g["level"] <= 1.0).mean()) if n else math.nan,
            "median_level": float(g["level"].median()) if n else math.nan,
        })
    rows = []
    for (ctrl, surf), g in merged.groupby(["controller", "surface"], sort=False):
        c = g[g["covered"].fillna(False).astype(bool)]
        rec: dict[str, Any] = {"controller": ctrl, "surface": surf, "runs": len(g),
                               "success_rate": float(1.0 - g["fell"].mean()) if len(g) else math.nan}
        rec.update(_rate(c, "covered", confidence))
        rec.update(_rate(c[~c["pushed"]], "covered_without_push", confidence))
        rows.append(rec)
    n_all = len(cov)
    return {
        "controller": CERTIFIED_CONTROLLER,
        "rho": float(cert.rho),
        "tolerance_factors": {k: list(v) for k, v in cert.box.factors.items()},
        "k_max": float(cert.k_max),
        "tilt_deg": {g: cert.tilt_deg(g) for g in ("slip", "no_slip")},
        "covered_share": float(cov["covered"].mean()) if n_all else math.nan,
        "covered_draws": int(cov["covered"].sum()),
        "draws": n_all,
        "shares": shares,
        "controllers": rows,
        "replay": replay or {},
        "note": "covered: the draw's plant in the certified polytope (the campaign's tolerances scaled by rho), its "
                "ice law in the certified sector and its start in the certified set of its offset's steady state "
                "(twr.robust.coverage); the campaign's runs still have noise, drift, IMU delay and (unless "
                "'without_push') a push, which the certificate does not cover; the replay drops them.",
    }


def summary_columns(cert_doc: dict[str, Any]) -> dict[tuple[str, str], dict[str, Any]]:
    """``(controller, surface) -> `` the certified-set columns of ``summary.json``: the surface's covered share
    and the controller's success on the covered draws."""
    share = {s["surface"]: s["covered_share"] for s in cert_doc["shares"]}
    out = {}
    for r in cert_doc["controllers"]:
        out[(r["controller"], r["surface"])] = {
            "certified_rho": cert_doc["rho"], "certified_share": share.get(r["surface"], math.nan),
            **{k: r[k] for k in ("covered_runs", "covered_falls", "covered_success_rate", "covered_ci_low",
                                 "covered_ci_high")}}
    return out
