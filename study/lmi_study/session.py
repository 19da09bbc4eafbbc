"""``nox -s lmi_study``: robust stability over friction uncertainty, by LMIs.

For each controller (the three LQRs of the paper, the LMI design ``robust``
and the design over the campaign's spread ``robust_spread``) under the main
interpretation (``geared``):

- eigenvalue sweep over the traction slope ``k`` and its exact stability boundaries;
- largest certified intervals by quadratic stability (with a circle-criterion
  cross-check), the Popov criterion and an affine parameter-dependent
  Lyapunov function; the certified decay rate next to the eigenvalue bound;
- the largest certified saturation-free initial tilt (invariant ellipsoid)
  next to the largest tilt recovered in nonlinear simulation (bisection);
- for ``robust_spread``, its certificate over the polytope of the campaign's plant
  spreads, the traction sector and any COM offset and tilt bias
  (``spread_invariant``, :mod:`twr.robust.spread_certificate`), re-checked at
  every vertex; outside ``--quick`` the synthesis is run again and compared with
  the stored design (:mod:`twr.robust.spread_design`).

Publishes, atomically, the bundle ``reports/out/lmi_study/``:
``certificates.json`` (one record per controller and analysis, each
certificate with an ``id``), ``certificates.npz`` (every certificate's
matrices and each closed-loop family, so that ``python -m twr.robust.verify
reports/out/lmi_study`` re-checks them from the files alone),
``analysis.json`` and ``sweep.npz`` (what the figures draw), ``session.json``
(wall clock, provenance; :mod:`study.common.session`) and ``lmi_study.pdf`` rendered from those files.
``--quick`` uses coarser bisections and shorter simulations.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from study.common.bundle import clean_json, write_json, write_series
from study.common.provenance import provenance
from study.common.recovery import RECOVERED_WITHIN_DEG, largest_recovered_tilt
from study.common.session import Context, InputError, Session, run
from twr.controller import LinearStateFeedback
from twr.interpretation import MAIN, get_interpretation, resolve
from twr.lqr import PAPER_CONTROLLERS, design, tuned_weights
from twr.params import PlantParams
from twr.robust.certificate import Certificate
from twr.robust.design_file import stored_design
from twr.robust.eigen import EigenSweep, eigen_sweep, spectral_abscissa, stable_intervals
from twr.robust.ellipsoid import no_saturation_ellipsoid, saturation_aware
from twr.robust.lmi import SOLVER_SETTINGS, TOLERANCE_LADDER
from twr.robust.pdlf import pdlf
from twr.robust.popov import popov
from twr.robust.quadratic import circle_criterion, decay_rate, largest_interval, quadratic_stability
from twr.robust.spread_design import SpreadDesign, synthesise
from twr.robust.synthesis import robust_design
from twr.robust.uncertainty import ICE_SLOPE, TractionFamily, closed_loop_family
from twr.robust.verify import K_VERIFIED_MIN, REL_MARGIN, verify_bundle
from twr.simulate import SimConfig
from twr.surfaces import PAPER_SURFACES, Surface, get_surface, linear_traction_surface
from twr.validity import ValidityLimits, limits_for

__all__ = ["ControllerAnalysis", "analyse_controller", "simulated_max_tilt", "compute", "write_bundle", "LMIStudy",
           "main"]

log = logging.getLogger("lmi_study")



@dataclass
class ControllerAnalysis:
    """Everything the study computes for one controller."""

    name: str
    family: TractionFamily
    sweep: EigenSweep
    stable: list[tuple[float, float]]
    anchor: float
    certificates: dict[str, Certificate] = field(default_factory=dict)
    circle: dict[str, Any] = field(default_factory=dict)
    sim_tilt: dict[str, float] = field(default_factory=dict)
    saturation: dict[str, Certificate] = field(default_factory=dict)
    decay_points: dict[str, Certificate] = field(default_factory=dict)
    solves: dict[str, tuple[int, float]] = field(default_factory=dict)


def _anchor(fam: TractionFamily, stable: list[tuple[float, float]]) -> float:
    """The ice slope if the loop is stable there, else the middle (in log k) of the first stable interval."""
    if spectral_abscissa(fam, ICE_SLOPE) < 0 or not stable:
        return ICE_SLOPE
    lo, hi = stable[0]
    lo = max(lo, 1e-4)
    hi = min(hi, 1e4)
    return math.sqrt(lo * hi)


SIM_SURFACES: tuple[str, ...] = (*PAPER_SURFACES, "linear_ice")
"""The paper's three surfaces and ``linear_ice`` (``mu = 0.195 v_r``: the ice slope without the peak of Eq. 2)."""


def sim_surface(name: str) -> Surface:
    """A registered surface, or ``linear_ice``."""
    return linear_traction_surface(ICE_SLOPE) if name == "linear_ice" else get_surface(name)


def simulated_max_tilt(
    p: PlantParams, ctrl: LinearStateFeedback, surface: str, cfg: SimConfig, tol_deg: float,
    limits: ValidityLimits | None = None,
) -> float:
    """Largest initial tilt (deg, up to 44) recovered from in nonlinear simulation (:mod:`study.common.recovery`),
    a run outside ``limits`` (the reading's contact and motor limits) counting as no recovery."""
    return largest_recovered_tilt(p, sim_surface(surface), ctrl, cfg, tol_deg=tol_deg, limits=limits)


def analyse_controller(name: str, p: PlantParams, G: np.ndarray, quick: bool, sim_cfg: SimConfig,
                       limits: ValidityLimits | None = None) -> ControllerAnalysis:
    """Run every analysis for the loop ``u = G z``."""
    rel_tol = 1e-2 if quick else 1e-3
    fam = closed_loop_family(p, G, name)
    sweep = eigen_sweep(fam, None if not quick else np.concatenate([[0.0], np.logspace(-4, 6, 121)]))
    stable = stable_intervals(fam, list(sweep.crossings))
    anchor = _anchor(fam, stable)
    out = ControllerAnalysis(name=name, family=fam, sweep=sweep, stable=stable, anchor=anchor)
    for analysis, certify in (
        ("quadratic", lambda a, b: quadratic_stability(fam, a, b)),
        ("popov", lambda a, b: popov(fam, a, b)),
        ("pdlf", lambda a, b: pdlf(fam, a, b, seed=_quadratic_seed(out))),
    ):
        start = time.perf_counter()
        cert, n, t_solve = largest_interval(certify, anchor, rel_tol=rel_tol)
        out.solves[analysis] = (n, t_solve)
        if cert is not None:
            out.certificates[analysis] = cert
        log.info(
            "%-15s %-9s [%s, %s] (%d solves, %.2f s)",
            name,
            analysis,
            _fmt(cert.k_min) if cert else "-",
            _fmt(cert.k_max) if cert else "-",
            n,
            time.perf_counter() - start,
        )
    q = out.certificates.get("quadratic")
    if q is not None:
        inside = circle_criterion(fam, q.k_min, q.k_max)
        beyond_lo = circle_criterion(fam, q.k_min * 0.98, q.k_max) if q.k_min > 0 else None
        beyond_hi = circle_criterion(fam, q.k_min, q.k_max * 1.02) if math.isfinite(q.k_max) else None
        out.circle = {"inside": inside, "below": beyond_lo, "above": beyond_hi}
        d = decay_rate(fam, q.k_min, q.k_max, rel_tol=rel_tol)
        out.certificates["decay"] = d
        log.info(
            "%-15s decay     %.4g 1/s (eigenvalue bound %.4g)",
            name,
            d.value or 0.0,
            d.checks.get("eigenvalue_bound", float("nan")),
        )
        for surface in ("frictionless", "ice"):
            k = _surface_k(surface)
            if spectral_abscissa(fam, k) < 0:
                out.decay_points[surface] = decay_rate(fam, k, k, rel_tol=rel_tol)
        # the largest quadratic interval first; at its edge the LMI may have no interior left,
        # then the paper's low-traction range [0, ice] within it, then the ice surface alone
        tries = [(q.k_min, q.k_max)]
        if q.k_min <= ICE_SLOPE:
            tries.append((q.k_min, min(q.k_max, ICE_SLOPE)))
        tries.append((ICE_SLOPE, ICE_SLOPE))
        for lo, hi in tries:
            e = no_saturation_ellipsoid(fam, lo, hi)
            if e.ok:
                break
        out.certificates["ellipsoid_no_saturation"] = e
        log.info("%-15s ellipsoid %.3g deg on [%s, %s]", name, e.value or 0.0, _fmt(e.k_min), _fmt(e.k_max))
    for surface in PAPER_SURFACES:
        k = _surface_k(surface)
        c = saturation_aware(fam, k)
        out.saturation[surface] = c
        log.info("%-15s saturation-aware on %-12s %s", name, surface, f"{c.value:.2f} deg" if c.ok else "not certified")
    ctrl = LinearStateFeedback(name, G)
    for surface in SIM_SURFACES:
        out.sim_tilt[surface] = simulated_max_tilt(p, ctrl, surface, sim_cfg, 0.5 if quick else 0.1, limits)
        log.info("%-15s simulated recovery on %-12s up to %.1f deg", name, surface, out.sim_tilt[surface])
    return out


def _quadratic_seed(out: ControllerAnalysis) -> np.ndarray | None:
    """The quadratic certificate's ``P``: a PDLF with ``P1 = 0`` (checked by :func:`twr.robust.pdlf.verify_pdlf`)."""
    q = out.certificates.get("quadratic")
    return None if q is None else q.matrices["P"]


def _fmt(k: float) -> str:
    return "inf" if math.isinf(k) else f"{k:.4g}"


def _surface_k(surface: str) -> float:
    return sim_surface(surface).traction_slope


_TIMING_KEYS = ("solve_time_s", "bisection_solve_time_s")


def _with_id(rec: dict[str, Any], cid: str, timings: dict[str, dict[str, float]]) -> dict[str, Any]:
    """``rec`` with its certificate id; wall-clock entries move to ``timings`` (session.json), out of the results."""
    rec["id"] = cid
    t = {k: rec.pop(k) for k in _TIMING_KEYS if k in rec}
    t = {k: v for k, v in t.items() if v is not None}
    if t:
        timings[cid] = t
    return rec


def certificate_records(
    res: ControllerAnalysis, timings: dict[str, dict[str, float]] | None = None
) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]]:
    """The ``certificates.json`` records of one controller and the matrices behind them, by certificate id.

    Every record of a certificate has an ``id``; ``certificates.npz`` holds its
    matrices under that id and the closed-loop family under ``family.<controller>``,
    so ``python -m twr.robust.verify`` can re-check it from the files alone.
    Solve times go to ``timings`` (wall clock is not a result).
    """
    timings = {} if timings is None else timings
    recs: list[dict[str, Any]] = []
    mats: dict[str, dict[str, np.ndarray]] = {f"family.{res.name}": res.family.arrays()}

    def add(cid: str, rec: dict[str, Any], cert: Certificate | None = None) -> None:
        recs.append(_with_id(rec, cid, timings))
        if cert is not None and cert.matrices:
            mats[cid] = {k: np.asarray(v, float) for k, v in cert.matrices.items()}

    for i, (lo, hi) in enumerate(res.stable):
        add(
            f"{res.name}.eigenvalues.{i}",
            {
                "controller": res.name,
                "analysis": "eigenvalues",
                "k_min": lo,
                "k_max": None if math.isinf(hi) else hi,
                "max_tilt_deg": None,
                "verified": True,
                "note": "Hurwitz on this interval (exact boundaries); not a certificate for time-varying k",
            },
        )
    for analysis in ("quadratic", "popov", "pdlf", "decay", "ellipsoid_no_saturation"):
        cid = f"{res.name}.{analysis}"
        cert = res.certificates.get(analysis)
        if cert is None:
            add(
                cid,
                {
                    "controller": res.name,
                    "analysis": analysis,
                    "k_min": None,
                    "k_max": None,
                    "max_tilt_deg": None,
                    "verified": False,
                    "note": "nothing certified around the anchor",
                },
            )
            continue
        rec = {"controller": res.name, **cert.record()}
        rec["max_tilt_deg"] = cert.value if analysis == "ellipsoid_no_saturation" else None
        if analysis == "decay":
            rec["decay_rate_per_s"] = cert.value
            rec["eigenvalue_bound_per_s"] = cert.checks.get("eigenvalue_bound")
        if analysis in res.solves:
            rec["n_solves"], rec["bisection_solve_time_s"] = res.solves[analysis]
        add(cid, rec, cert)
    for surface, d in res.decay_points.items():
        add(
            f"{res.name}.decay.{surface}",
            {
                "controller": res.name,
                "surface": surface,
                **d.record(),
                "max_tilt_deg": None,
                "decay_rate_per_s": d.value,
                "eigenvalue_bound_per_s": d.checks.get("eigenvalue_bound"),
                "note": "constant surface: the certified rate approaches -max Re eig",
            },
            d,
        )
    if res.circle:
        inside, below, above = res.circle["inside"], res.circle["below"], res.circle["above"]
        q = res.certificates["quadratic"]
        add(
            f"{res.name}.circle",
            {
                "controller": res.name,
                "analysis": "circle",
                "k_min": q.k_min,
                "k_max": None if math.isinf(q.k_max) else q.k_max,
                "max_tilt_deg": None,
                "verified": bool(inside[0]),
                "margin": inside[1],
                "fails_2pct_below": None if below is None else not below[0],
                "fails_2pct_above": None if above is None else not above[0],
                "note": "frequency-grid cross-check of the quadratic interval",
            },
        )
    for surface, cert in res.saturation.items():
        rec = {"controller": res.name, "surface": surface, **cert.record()}
        rec["max_tilt_deg"] = cert.value if cert.ok else None
        rec["certifies_10_deg"] = bool(cert.ok and (cert.value or 0.0) >= 10.0)
        rec["traction_model"] = "no-slip constraint" if surface == "no_slip" else "linear, mu = k v_r"
        rec["note"] = (
            "Hu-Lin: saturated linearised loop, linear traction mu = k v_r at constant k (null k = no-slip slow system)"
        )
        add(f"{res.name}.saturation_aware.{surface}", rec, cert)
    for surface, tilt in res.sim_tilt.items():
        k = _surface_k(surface)
        add(
            f"{res.name}.simulated_max_tilt.{surface}",
            {
                "controller": res.name,
                "analysis": "simulated_max_tilt",
                "surface": surface,
                "k_min": None if math.isinf(k) else k,
                "k_max": None if math.isinf(k) else k,
                "max_tilt_deg": tilt,
                "verified": None,
                "note": "nonlinear simulation, bisection; null k = no-slip",
            },
        )
    return recs, mats


def analysis_record(res: ControllerAnalysis) -> dict[str, Any]:
    """What the report draws besides the certificates: eigenvalue structure and simulated recoveries."""
    return {
        "controller": res.name,
        "anchor": res.anchor,
        "stable": [[lo, None if math.isinf(hi) else hi] for lo, hi in res.stable],
        "crossings": [
            {"k": c.k, "omega": c.omega, "kind": c.kind, "direction": c.direction} for c in res.sweep.crossings
        ],
        "abscissa_inf": res.sweep.abscissa_inf,
        "slow_eigenvalues": [[complex(e).real, complex(e).imag] for e in np.linalg.eigvals(res.family.A_inf())],
        "sim_tilt_deg": res.sim_tilt,
        "n_solves": {an: n for an, (n, _t) in res.solves.items()},
    }


def reproduction(p: PlantParams, sd: SpreadDesign) -> dict[str, Any]:
    """The synthesis run again from its stored settings, compared with the design in use (``synthesis_s``: wall)."""
    sg = sd.history.get("start_gain")  # a design warm-started from an earlier run's gain is re-run from it
    again = synthesise(p, sd.rho, settings=sd.settings, start_gain=None if sg is None else np.reshape(sg, (2, 5)))
    K0, K1 = sd.certificate.K, again.certificate.K
    diff = float(np.abs(K1 - K0).max() / np.abs(K0).max())
    log.info("robust synthesis re-run: %.1f s, largest gain difference %.2g (relative)", again.solve_time_s, diff)
    return {"max_relative_gain_difference": diff, "same_gain": diff <= REPRODUCE_RTOL, "verified": again.verified,
            "tilt_deg": {g: again.certificate.tilt_deg(g) for g in ("slip", "no_slip")},
            "synthesis_s": again.solve_time_s}


REPRODUCE_RTOL = 1e-6
"""A re-run of the synthesis reproduces the stored gain if no entry differs by more than this (relative to |K|)."""


def spread_record(sd: SpreadDesign) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The ``spread_invariant`` record of ``robust_spread`` and its matrices (``certificates.npz``)."""
    cert = sd.certificate
    box = cert.box
    rec = {
        "id": "robust_spread.spread_invariant",
        "controller": "robust_spread",
        "analysis": "spread_invariant",
        "k_min": 0.0,
        "k_max": cert.k_max,
        "rho": cert.rho,
        "verified": bool(sd.verified),
        "value": cert.tilt_deg("slip"),
        "max_tilt_deg": None,
        "tilt_deg": {"slip": cert.tilt_deg("slip"), "no_slip": cert.tilt_deg("no_slip")},
        "decay_per_s": cert.alpha,
        "structure_ratio": cert.c,
        "tolerance_factors": {k: list(v) for k, v in box.factors.items()},
        "slip_primitives": {k: list(v) for k, v in box.slip.items()},
        "no_slip_primitives": {k: list(v) for k, v in box.no_slip.items() if k in ("a", "k_scale", "f_scale")},
        "no_slip_polytope": {"vertices": int(len(box.n_vertices)), "facets": int(len(box.n_halfspaces))},
        "interior_extensions": dict(box.interior_extensions),
        "vertices": {"slip": 2 * sum(1 for _ in box.corners("slip")), "no_slip": sum(1 for _ in box.corners("no_slip")),
                     "saturation": 4},
        "checks": {k: float(v) for k, v in sd.checks.items()},
        "note": "robust over the polytope of the campaign's plant spreads scaled by rho, friction mu/v_r in "
                "[0, k_max] varying in time (frictionless and every tolerated ice law) and no-slip ground, any "
                "constant COM offset and tilt bias (an exact shift of the steady state, K w = 0); sets of the "
                "saturated linearised loop",
    }
    return rec, cert.arrays()


def spread_summary(sd: SpreadDesign, reproduced: dict[str, Any] | None) -> dict[str, Any]:
    """What the report says about the robust design (settings, gain, sets, synthesis history)."""
    cert = sd.certificate
    return {
        "verified": bool(sd.verified),
        "gain": cert.gain.tolist(),
        "K": cert.K.tolist(),
        "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(sd.settings).items()},
        "tilt_deg": {"slip": cert.tilt_deg("slip"), "no_slip": cert.tilt_deg("no_slip")},
        "rho": cert.rho,
        "search": sd.search,
        "history": sd.history,
        "reproduced": reproduced,
    }


def bundle_name(interpretation: str) -> str:
    """``lmi_study`` for the main interpretation, ``lmi_study_<interpretation>`` for another one."""
    return "lmi_study" if interpretation == MAIN else f"lmi_study_{interpretation}"


def compute(interpretation: str, quick: bool, timings: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Every certificate, analysis and sweep of the study (plain data); solve times go to ``timings``."""
    p = resolve(get_interpretation(interpretation))
    sim_cfg = SimConfig(duration_s=5.0 if quick else 10.0)
    gains = {name: design(name, p, tuned_weights(interpretation, name)).plant_gain for name in PAPER_CONTROLLERS}
    start = time.perf_counter()
    sd = stored_design(p)  # the synthesis takes tens of minutes: only the stored design (main reading) is analysed
    sd_wall = time.perf_counter() - start
    if sd is None:
        log.warning("robust_spread: no stored design for the %s reading; not analysed", interpretation)
    else:
        log.info("robust_spread: certified tilt %.2f deg (slip) / %.2f deg (no-slip), NumPy-verified %s",
                 sd.certificate.tilt_deg("slip"), sd.certificate.tilt_deg("no_slip"), sd.verified)
    reproduced = None if quick or sd is None else reproduction(p, sd)
    synthesis_s = None if reproduced is None else reproduced.pop("synthesis_s")
    rd = robust_design(p)
    log.info("robust synthesis: design tilt %.2f deg (%s, NumPy-verified %s, %.3f s)", rd.tilt_deg,
             rd.solve.status, rd.verified, rd.solve.solve_time_s)
    gains["robust"] = rd.gain
    # robust_spread is not analysed over the traction slope like the others: it feeds back no x, so its loop keeps
    # a neutral mode the quotient of those analyses does not remove (their re-check found Re = 0); its own
    # certificate over the spread is the spread_invariant record
    limits = limits_for(interpretation)
    results = [analyse_controller(name, p, G, quick, sim_cfg, limits) for name, G in gains.items()]
    records: list[dict[str, Any]] = []
    matrices: dict[str, dict[str, np.ndarray]] = {}
    for res in results:
        r, m = certificate_records(res, timings)
        records += r
        matrices.update(m)
    if sd is not None:
        rec, mats = spread_record(sd)
        records.append(rec)
        matrices[rec["id"]] = mats
    prov = provenance()
    doc = clean_json({
        "metadata": {
            "git_commit": prov["git_commit"],
            "versions": prov["versions"],
            "interpretation": interpretation,
            "ice_slope": ICE_SLOPE,
            "plant": p.as_dict(),
            "quick": quick,
            "solver": {"name": "CLARABEL", "settings": SOLVER_SETTINGS, "tolerance_ladder": list(TOLERANCE_LADDER)},
            "verification": {"rel_margin": REL_MARGIN, "k_verified_min": K_VERIFIED_MIN},
            "quotient_dimensions": {res.name: res.family.n for res in results},
            "removed_conserved_modes": {res.name: int(res.family.V0.shape[1]) for res in results},
            "robust_spread_design": None if sd is None else spread_summary(sd, reproduced),
            "robust_design": {
                "tilt_deg": rd.tilt_deg,
                "verified": rd.verified,
                "checks": dict(rd.checks),
                "status": rd.solve.status,
                "gain": rd.gain.tolist(),
                "weights": {k: v for k, v in vars(rd.weights).items()},
            },
            "simulation": {
                "duration_s": sim_cfg.duration_s,
                "control_rate_hz": sim_cfg.control_rate_hz,
                "integrator": sim_cfg.integrator_record(),
                "recovered_tilt_deg": RECOVERED_WITHIN_DEG,
                "validity_limits": limits_for(interpretation).record(),  # a run outside them is no recovery
            },
        },
        "records": records,
    })
    details = {"solve_times_s": timings, "robust_design_solve_time_s": rd.solve.solve_time_s,
               "robust_spread_design_s": {"load_and_verify": sd_wall, "synthesis": synthesis_s},
               "solves": {res.name: {an: {"n": n, "total_s": t} for an, (n, t) in res.solves.items()}
                          for res in results}}
    return {"doc": doc, "matrices": matrices, "results": results, "details": details}


def write_bundle(bundle: Path, out: dict[str, Any]) -> None:
    """The bundle's files, re-verified from the files just written (a failure raises: nothing is published)."""
    results = out["results"]
    write_json(bundle / "certificates.json", out["doc"])
    write_series(bundle / "certificates.npz", out["matrices"],
                 {"note": "certificate matrices by id; family.<controller>: the closed-loop family on its quotient"})
    write_json(bundle / "analysis.json", [analysis_record(res) for res in results])
    write_series(bundle / "sweep.npz", {res.name: {"k": res.sweep.k, "eig_re": res.sweep.eigenvalues.real,
                                                   "eig_im": res.sweep.eigenvalues.imag,
                                                   "abscissa": res.sweep.abscissa} for res in results})
    failed = [r for r in verify_bundle(bundle) if not r.ok]
    if failed:
        raise RuntimeError("saved certificates do not re-verify: " + "; ".join(f"{r.id}: {r.detail}" for r in failed))


class LMIStudy(Session):
    """``nox -s lmi_study``."""

    name = "lmi_study"
    title = "LMI robust-stability certificates over friction uncertainty (cvxpy + Clarabel)"
    quick_help = "coarser bisections and shorter simulations (CI)"

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--interpretation", default=MAIN,
                        help=f"interpretation of Table 1 (default: {MAIN}; another one writes lmi_study_NAME/)")

    def check(self, args: argparse.Namespace) -> None:
        try:
            get_interpretation(args.interpretation)
        except KeyError as exc:
            raise InputError(exc.args[0]) from None

    def output_name(self, args: argparse.Namespace) -> str:
        return bundle_name(args.interpretation)

    def compute(self, ctx: Context) -> dict[str, Any]:
        with ctx.phase("certificates and their simulations", unit="controller"):
            out = compute(ctx.args.interpretation, ctx.quick, {})
        self.details.update(out["details"])
        return out

    def write(self, ctx: Context, results: dict[str, Any]) -> None:
        write_bundle(ctx.bundle, results)

    def settings(self, args: argparse.Namespace, results: dict[str, Any]) -> dict[str, Any]:
        return {"interpretation": args.interpretation}

    def summary(self, results: dict[str, Any]) -> list[str]:
        recs = results["doc"]["records"]
        return [f"{sum(1 for r in recs if r.get('verified'))} of {len(recs)} certificates verified in NumPy"]


def main(argv: list[str] | None = None) -> int:
    """``python -m study.lmi_study [--quick] [--interpretation NAME] [--out DIR]``; returns the exit code."""
    return run(LMIStudy(), argv)
