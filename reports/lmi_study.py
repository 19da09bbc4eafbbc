"""The robust-stability report (``reports/out/lmi_study.pdf``), rendered from its bundle alone.

The bundle (written by ``nox -s lmi_study``): ``certificates.json`` (records
and metadata), ``certificates.npz`` (each certificate's matrices by id and each
closed-loop family), ``analysis.json`` (eigenvalue structure, simulated
recoveries), ``sweep.npz`` (eigenvalues over k) and ``session.json`` (wall
clock, provenance).  This module reads those files and draws; it computes
nothing that a figure or sentence states beyond plotting geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.bundle import read_json, read_series  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.text import and_list, num  # noqa: E402
from twr.state import THETA, THETA_DOT  # noqa: E402

__all__ = ["render", "eigen_figure", "interval_figure", "ellipsoid_figure"]

K_LEFT, K_RIGHT = 1e-4, 1e6  # where k = 0 and k = inf are drawn on log axes


def _k(v: float | None) -> float:
    return math.inf if v is None else float(v)


@dataclass(frozen=True)
class _Cert:
    """A saved certificate as the report sees it."""

    k_min: float
    k_max: float
    ok: bool
    value: float | None
    checks: dict[str, float]
    matrices: dict[str, np.ndarray]

    @classmethod
    def of(cls, rec: dict[str, Any], matrices: dict[str, dict[str, np.ndarray]]) -> _Cert:
        return cls(
            _k(rec["k_min"]) if rec["k_min"] is not None else 0.0,
            _k(rec["k_max"]),
            bool(rec["verified"]),
            rec.get("value"),
            rec.get("checks") or {},
            matrices.get(rec["id"], {}),
        )


@dataclass(frozen=True)
class _Family:
    """The saved quotient family: what the slices need (input maps, slow subspace, coordinates)."""

    T: np.ndarray
    c: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    rho: float
    u_max: np.ndarray

    def input_map(self, k: float) -> np.ndarray:
        if math.isinf(k):
            return self.G1
        w = k * self.rho
        return (self.G0 + w * self.G1) / (1.0 + w)

    def slow_basis(self) -> np.ndarray:
        return np.linalg.svd(self.c[None, :])[2][1:].T


@dataclass(frozen=True)
class _Crossing:
    k: float
    omega: float
    kind: str
    direction: str


@dataclass(frozen=True)
class _Sweep:
    k: np.ndarray
    eigenvalues: np.ndarray
    abscissa: np.ndarray
    crossings: tuple[_Crossing, ...]
    abscissa_inf: float
    slow_eigenvalues: np.ndarray


@dataclass
class _Analysis:
    """One controller's results, read from the bundle."""

    name: str
    family: _Family
    sweep: _Sweep
    stable: list[tuple[float, float]]
    certificates: dict[str, _Cert] = field(default_factory=dict)
    saturation: dict[str, _Cert] = field(default_factory=dict)
    decay_points: dict[str, _Cert] = field(default_factory=dict)
    sim_tilt: dict[str, float] = field(default_factory=dict)
    solves: dict[str, tuple[int, float]] = field(default_factory=dict)


def load(bundle_dir: Path) -> tuple[list[_Analysis], dict[str, Any], dict[str, Any]]:
    """``(analyses, certificates.json, session.json)`` of a lmi_study bundle."""
    doc = read_json(bundle_dir, "certificates.json")
    session = read_json(bundle_dir, "session.json")
    mats, _ = read_series(bundle_dir / "certificates.npz")
    sweeps, _ = read_series(bundle_dir / "sweep.npz")
    out = []
    for a in read_json(bundle_dir, "analysis.json"):
        name = a["controller"]
        f = mats[f"family.{name}"]
        fam = _Family(T=f["T"], c=f["c"], G0=f["G0"], G1=f["G1"], rho=float(f["rho"]), u_max=f["u_max"])
        sw = sweeps[name]
        slow = np.array([complex(re, im) for re, im in a["slow_eigenvalues"]])
        sweep = _Sweep(
            sw["k"],
            sw["eig_re"] + 1j * sw["eig_im"],
            sw["abscissa"],
            tuple(_Crossing(**c) for c in a["crossings"]),
            a["abscissa_inf"],
            slow,
        )
        solves = {
            an: (n, session["details"].get("solves", {}).get(name, {}).get(an, {}).get("total_s", float("nan")))
            for an, n in a["n_solves"].items()
        }
        res = _Analysis(
            name, fam, sweep, [(lo, _k(hi)) for lo, hi in a["stable"]], sim_tilt=a["sim_tilt_deg"], solves=solves
        )
        for rec in doc["records"]:
            if rec["controller"] != name:
                continue
            an = rec["analysis"]
            if an in ("quadratic", "popov", "pdlf", "ellipsoid_no_saturation") and rec["verified"]:
                res.certificates[an] = _Cert.of(rec, mats)
            elif an == "decay" and rec["verified"]:
                (res.decay_points if rec.get("surface") else res.certificates).__setitem__(
                    rec.get("surface") or "decay", _Cert.of(rec, mats)
                )
            elif an == "saturation_aware":
                res.saturation[rec["surface"]] = _Cert.of(rec, mats)
        out.append(res)
    return out, doc, session


def _fmt_k(k: float | None) -> str:
    if k is None or (isinstance(k, float) and math.isinf(k)):
        return "inf (no-slip)"
    return "0" if k == 0 else f"{k:.4g}"


def eigen_figure(results: list[_Analysis], ice_slope: float) -> Any:
    """Real parts of all eigenvalues against ``k`` (one panel per controller)."""
    fig, axes = plt.subplots(len(results), 1, figsize=(7.0, 2.0 * len(results)), sharex=True)
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        sw = res.sweep
        k = np.where(sw.k == 0, K_LEFT, sw.k)
        re = np.clip(sw.eigenvalues.real, -60, 10)
        ax.plot(k, re, color="0.7", lw=0.6)
        ax.plot(k, np.clip(sw.abscissa, -60, 10), color=style.color(res.name), lw=1.6, label="spectral abscissa")
        slow = np.clip(sw.slow_eigenvalues.real, -60, 10)
        ax.plot(np.full_like(slow, K_RIGHT), slow, "k<", ms=4, label="no-slip limit (exact)")
        for c in sw.crossings:
            ax.axvline(c.k, color="r", ls="--", lw=0.8)
            ax.annotate(f"{c.kind} k={c.k:.4g}", (c.k, 5), fontsize=7, color="r")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(ice_slope, color="tab:cyan", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_ylabel("Re(eig) 1/s")
        ax.set_title(style.label(res.name), fontsize=9)
        ax.set_ylim(-60, 10)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="lower left")
    np.atleast_1d(axes)[-1].set_xlabel("traction slope k (s/m); k=0 drawn at 1e-4, ice dotted")
    fig.tight_layout()
    return fig


def interval_figure(results: list[_Analysis], ice_slope: float) -> Any:
    """Certified intervals as bars on a log-k axis."""
    fig, ax = plt.subplots(figsize=(7.0, 0.6 + 0.9 * len(results)))
    analyses = [("eigenvalues", "0.6"), ("quadratic", "tab:blue"), ("popov", "tab:purple"), ("pdlf", "tab:olive")]
    y = 0.0
    ticks, labels = [], []
    for res in results:
        for j, (an, col) in enumerate(analyses):
            ivs = (
                res.stable
                if an == "eigenvalues"
                else ([(res.certificates[an].k_min, res.certificates[an].k_max)] if an in res.certificates else [])
            )
            for lo, hi in ivs:
                a = K_LEFT if lo == 0 else lo
                b = K_RIGHT if math.isinf(hi) else hi
                ax.barh(
                    y - 0.18 * j,
                    math.log10(b) - math.log10(a),
                    left=math.log10(a),
                    height=0.16,
                    color=col,
                    label=an if res is results[0] else None,
                )
        ticks.append(y - 0.27)
        labels.append(style.label(res.name))
        y -= 1.0
    ax.set_yticks(ticks, labels)
    ax.set_xlim(math.log10(K_LEFT), math.log10(K_RIGHT))
    ax.set_xticks(range(-4, 7), ["0"] + [f"1e{e}" for e in range(-3, 6)] + ["inf"])
    ax.axvline(math.log10(ice_slope), color="tab:cyan", ls=":", lw=0.8)
    ax.set_xlabel("traction slope k (s/m)")
    ax.legend(fontsize=7, loc="lower right", ncol=4)
    fig.tight_layout()
    return fig


def ellipsoid_figure(results: list[_Analysis]) -> Any:
    """Slices of the saturation-free invariant ellipsoids in (theta, theta_dot) against simulated recoveries."""
    fig, axes = plt.subplots(1, len(results), figsize=(7.0, 2.4))
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        cert = res.certificates.get("ellipsoid_no_saturation")
        fam = res.family
        if cert is not None and cert.ok:
            P = cert.matrices["P"]
            Q = np.linalg.inv(P)
            rows = [fam.input_map(cert.k_min)[j] for j in range(2)] + [fam.input_map(cert.k_max)[j] for j in range(2)]
            rho = min(
                u * u / float(g @ Q @ g)
                for g, u in zip(rows, list(fam.u_max) * 2, strict=True)
                if np.linalg.norm(g) > 0
            )
            Z = np.zeros((7, 2))
            Z[THETA, 0] = 1.0
            Z[THETA_DOT, 1] = 1.0
            E = fam.T @ Z
            Ps = E.T @ P @ E
            ang = np.linspace(0, 2 * np.pi, 200)
            circ = np.vstack([np.cos(ang), np.sin(ang)])
            L = np.linalg.cholesky(np.linalg.inv(Ps / rho))
            pts = L @ circ
            ax.plot(
                np.degrees(pts[0]), np.degrees(pts[1]), color=style.color(res.name), label="no-saturation ellipsoid"
            )
        for s, mk in zip(res.sim_tilt, ("o", "s", "^", "v"), strict=False):
            ax.plot(res.sim_tilt[s], 0.0, mk, ms=5, mfc="none", color="k", label=f"sim: {s}")
        for s, ls in zip(res.saturation, (":", "--", "-."), strict=False):
            c = res.saturation[s]
            if c.ok:
                Ps = _slice(c.matrices["P"], fam, s)
                if Ps is not None:
                    pts = np.linalg.cholesky(np.linalg.inv(Ps)) @ np.vstack(
                        [np.cos(np.linspace(0, 2 * np.pi, 200)), np.sin(np.linspace(0, 2 * np.pi, 200))]
                    )
                    ax.plot(np.degrees(pts[0]), np.degrees(pts[1]), ls=ls, color="0.4", lw=0.8, label=f"Hu-Lin {s}")
        ax.set_title(style.label(res.name), fontsize=8)
        ax.set_xlabel("theta0 (deg)", fontsize=7)
        ax.tick_params(labelsize=6)
    np.atleast_1d(axes)[0].set_ylabel("theta_dot0 (deg/s)", fontsize=7)
    np.atleast_1d(axes)[-1].legend(fontsize=5, loc="upper right")
    fig.tight_layout()
    return fig


def _slice(P: np.ndarray, fam: Any, surface: str) -> np.ndarray | None:
    """``P`` restricted to the (theta, theta_dot) plane of rest states (no-slip: on its slow subspace)."""
    Z = np.zeros((7, 2))
    Z[THETA, 0] = 1.0
    Z[THETA_DOT, 1] = 1.0
    E = fam.T @ Z
    if P.shape[0] != E.shape[0]:
        E = fam.slow_basis().T @ E
    Ps = E.T @ P @ E
    return Ps if np.all(np.linalg.eigvalsh(Ps) > 0) else None


def _recovery_sentence(results: list[_Analysis], name: str = "robust") -> str:
    rob = next((r for r in results if r.name == name), None)
    if rob is None:
        return ""
    paper = [s for s in rob.sim_tilt if s != "linear_ice"]
    ok = [s for s in paper if rob.sim_tilt[s] >= 10.0]
    if len(ok) == len(paper):
        return "In simulation it recovers from the paper's 10 deg start on all three surfaces."
    return f"In simulation it recovers from 10 deg only on {', '.join(ok) or 'none'} of {', '.join(paper)}."


def _spread_section(rep: Any, doc: dict[str, Any], meta: dict[str, Any], session: dict[str, Any],
                    results: list[_Analysis]) -> None:
    """The robust design over the campaign's spread: its uncertainty model, certificate, sets and synthesis."""
    rec = _rec(doc, "robust_spread", "spread_invariant")
    rd = meta.get("robust_spread_design") or {}
    rep.heading("Robust design over the campaign's spread (controller robust_spread)")
    if rec is None:
        rep.paragraph("This bundle holds no certificate of the robust design over the spread.")
        return
    tol = rec["tolerance_factors"]
    rows = [[name, f"{num(lo, 3)} to {num(hi, 3)}"] for name, (lo, hi) in tol.items()]
    rep.paragraph(
        "u = sat(K y) on the measured states y = [theta, phi, theta_dot, phi_dot, omega] (no ground position or "
        "speed), with the wheel-angle gain c = " + num(rec["structure_ratio"], spec=".3g")
        + " times the tilt gain, so that any constant COM offset beta and tilt-sensor bias b only move the steady "
        "state (the body at its balance tilt, the wheel parked (beta - b)/c rad away, both currents zero): the "
        "wheel angle is the integral action the offset needs. Certified for every plant whose model primitives "
        "lie in a polytope that covers the "
        "campaign's Table 1 tolerances (" + and_list([f"{k} x[{num(lo, 3)}, {num(hi, 3)}]" for k, (lo, hi) in
                                                     tol.items()]) + "), on slip ground with any friction "
        "0 <= mu/v<sub>r</sub> <= " + num(rec["k_max"], spec=".3g")
        + " s/m varying in time (frictionless ground and every tolerated ice law) and on no-slip ground: two sets, "
        "contractively invariant for the saturated linearised loop (Hu-Lin auxiliary gains within the current "
        "limits) at every vertex ("
        + and_list([f"{n} {g}" for g, n in rec["vertices"].items()]) + "), decay "
        + num(rec["decay_per_s"], spec=".3g")
        + " 1/s. The model is multi-affine in the primitives (checked against CasADi's Jacobians in the tests); "
        "the slip primitives are bounded by a box, the no-slip ones by a polytope of "
        + str(rec["no_slip_polytope"]["facets"]) + " facets and " + str(rec["no_slip_polytope"]["vertices"])
        + " vertices (corner hull with its facets moved out to their support over the tolerance box). "
        f"NumPy re-check of every vertex inequality: {'verified' if rec['verified'] else 'NOT verified'}."
    )
    rep.table(["tolerance factor", "range"], rows, "The plant tolerances the certificate covers.")
    rep.paragraph(
        "Largest certified tilt deviation from rest (no offset): " + num(rec["tilt_deg"]["slip"], 3)
        + " deg on slip ground, " + num(rec["tilt_deg"]["no_slip"], 3) + " deg on no-slip ground. Not certified "
        "(tested by simulation and the campaign): the nonlinear terms, the 1 kHz hold, noise, drift, IMU delay and "
        "pushes. " + _recovery_sentence(results, "robust_spread")
    )
    rep.code(
        "K (A per rad, rad/s; columns theta, phi, theta_dot, phi_dot, omega):\n"
        + "\n".join("  " + "  ".join(f"{v:9.4f}" for v in row) for row in rd["K"])
    )
    hist = rd.get("history") or {}
    synth = (session.get("details") or {}).get("robust_spread_design_s") or {}
    sentence = ("The gain and sets come from a stored synthesis (twr/data/robust_design.json: an alternation of "
                "convex cvxpy + Clarabel problems, a local method), re-checked on every load.")
    if hist.get("tilt_deg"):
        sentence += " Certified box of starts per size iteration: " + and_list(
            [num(t, 3) for t in hist["tilt_deg"]]) + " deg."
    rp = rd.get("reproduced")
    if rp:
        sentence += (f" Re-run in this session: {num(synth.get('synthesis'), 0)} s, largest relative gain "
                     f"difference {num(rp['max_relative_gain_difference'], spec='.2g')} "
                     f"({'reproduces' if rp['same_gain'] else 'does NOT reproduce'} the stored gain).")
    else:
        sentence += " Not re-run in this session (--quick)."
    rep.paragraph(sentence)


def _rec(doc: dict[str, Any], controller: str, analysis: str) -> dict[str, Any] | None:
    for r in doc["records"]:
        if r["controller"] == controller and r["analysis"] == analysis:
            return r
    return None


def render(bundle_dir: Path) -> Report:
    """The lmi_study report from its bundle directory alone."""
    results, doc, session = load(Path(bundle_dir))
    meta = doc["metadata"]
    ice_slope = meta["ice_slope"]
    rep = Report(
        "Robust stability over friction uncertainty",
        f"interpretation {meta['interpretation']}; commit {meta['git_commit']}; {'quick' if meta['quick'] else 'full'} "
        "run",
    )
    rep.heading("Summary")
    rep.paragraph(
        "Certified traction-slope intervals k (s/m; inf = the no-slip limit, treated exactly), decay rates and "
        "initial tilts per controller, next to the exact eigenvalue range and the simulated recoveries. Every "
        "certificate is re-verified in NumPy; the sections below explain each method."
    )
    rows = []
    for res in results:

        def iv(an: str, res: _Analysis = res) -> str:
            c = res.certificates.get(an)
            return "none" if c is None else f"[{_fmt_k(c.k_min)}, {_fmt_k(c.k_max)}]"

        d = res.certificates.get("decay")
        e = res.certificates.get("ellipsoid_no_saturation")
        sat = "/".join("-" if not c.ok else f"{c.value:.1f}" for c in res.saturation.values())
        sim = "/".join(f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt)
        rows.append(
            [
                style.label(res.name),
                "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable),
                iv("quadratic"),
                iv("popov"),
                iv("pdlf"),
                "-"
                if d is None or d.value is None
                else f"{d.value:.3g} (bound {d.checks.get('eigenvalue_bound', float('nan')):.3g})",
                "-" if e is None or not e.ok else f"{e.value:.2f}",
                sat,
                sim,
            ]
        )
    rep.table(
        [
            "controller",
            "Hurwitz",
            "quadratic",
            "Popov",
            "PDLF",
            "decay 1/s on quadratic interval",
            "no-saturation tilt (deg)",
            "Hu-Lin tilt (deg) " + "/".join(results[0].saturation),
            "simulated tilt (deg) " + "/".join(results[0].sim_tilt),
        ],
        rows,
        "Summary of the certified results.",
        col_widths=[1.2, 1.1, 1.1, 1.1, 1.1, 1.2, 0.9, 1.3, 1.5],
    )
    rep.heading("Uncertainty model")
    rep.paragraph(
        "Near zero slip the traction is a slope, mu = k v<sub>r</sub>; the ice curve of Eq. 2 has k = 0.195 s/m, a "
        "frictionless surface k = 0 and the no-slip surface is the limit k -> inf. Friction enters the linearised "
        "plant "
        "through one generalised force, so A(k) = A<sub>0</sub> + k b c<sup>T</sup> with c<sup>T</sup>z = "
        "v<sub>r</sub>; "
        "A<sub>0</sub>, b and c come from CasADi Jacobians of the simulator's own equations (the derivative of the "
        "Jacobian with respect to k is exactly rank one). As k -> inf one eigenvalue (~ k c<sup>T</sup>b) goes to -inf "
        "and "
        "the others converge to the slow system Pi A<sub>0</sub> on ker c<sup>T</sup> with Pi = I - b "
        "c<sup>T</sup>/(c<sup>T</sup>b); "
        "the tests check that this equals the no-slip linearisation."
    )
    dims = ", ".join(
        f"{k}: {v} states ({meta['removed_conserved_modes'][k]} removed)"
        for k, v in meta["quotient_dimensions"].items()
    )
    rep.paragraph(
        "<b>Quotient by conserved modes.</b> Every loop has directions v with A<sub>0</sub>v = 0 and c<sup>T</sup>v = "
        "0, "
        "so A(k)v = 0 for all k: the wheel angle (baseline), the translation (x, phi) -> (x + r d, phi + d), and, for "
        "the "
        "loops that feed back the slip integral, a steady roll at constant speed (the partner of the conserved "
        "quantity "
        "m<sub>T</sub> x_dot + a theta_dot - k m<sub>T</sub> g r (phi - x/r), which no motor torque can change). Their "
        "span V<sub>0</sub> "
        "is invariant for every k, and all analyses work on the quotient z_bar = T z (ker T = V<sub>0</sub>), balanced "
        "by a "
        f"diagonal scaling; otherwise every strict LMI would be infeasible. Quotient sizes: {dims}. Stability of the "
        "quotient means the state converges to V<sub>0</sub> (rest, or a steady roll). The currents on the quotient "
        "use the "
        "conserved quantity (zero from rest with a tilt) and are exact for a constant surface k."
    )
    rep.heading("Eigenvalue sweep")
    rep.paragraph(
        "The characteristic polynomial is D(s) - k N(s). A crossing of the imaginary axis at s = jw needs D(jw)/N(jw) "
        "real: "
        "the real roots of Im(D(jw) conj N(jw)) give the candidate k, refined by Brent's method on the spectral "
        "abscissa "
        "and kept where it changes sign."
    )
    rep.figure(
        eigen_figure(results, ice_slope),
        "Real parts of the closed-loop eigenvalues on the quotient against the traction slope. "
        "Dashed red: exact crossings; triangles at the right edge: the exact no-slip limit.",
    )
    rows = []
    for res in results:
        cr = (
            "; ".join(
                f"{c.kind} at k = {c.k:.6g} ({c.direction}, w = {c.omega:.3g} rad/s)" for c in res.sweep.crossings
            )
            or "none"
        )
        st = "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable) or "none"
        rows.append([style.label(res.name), cr, st, f"{res.sweep.abscissa_inf:.4g}"])
    rep.table(
        ["controller", "crossings", "Hurwitz for k in", "abscissa at no-slip"],
        rows,
        "Exact stability boundaries in k (s/m).",
        col_widths=[1.2, 3, 2, 1],
    )
    rep.heading("Certified intervals")
    rep.paragraph(
        "<b>Quadratic stability.</b> One P > 0 with A(k)<sup>T</sup>P + P A(k) < 0 for all k in [k<sub>1</sub>, "
        "k<sub>2</sub>]: "
        "valid for friction that changes arbitrarily in time (changing surfaces). The inequality is affine in k, so "
        "two "
        "vertices suffice. The no-slip end is exact, not a large k: k c b<sup>T</sup>P + k P b c<sup>T</sup> is "
        "negative "
        "semidefinite for all k exactly when P b = -lambda c, lambda >= 0. Each interval is found by bisection on log "
        "k "
        "around an anchor (ice, or inside the stable range), both ends in both orders. The circle criterion (frequency "
        "grid) is an independent cross-check: for a rank-one uncertainty it is equivalent, so it must pass on the "
        "certified interval and fail just beyond it."
    )
    rep.paragraph(
        "<b>Popov criterion.</b> For a fixed memoryless friction curve in the sector, the Lur'e function "
        "V = z<sup>T</sup>P z + 2q int psi adds the multiplier q >= 0; one block LMI per sector, and the no-slip end "
        "is strict "
        "because q c<sup>T</sup>b < 0. <b>Parameter-dependent Lyapunov function.</b> P(k) = P<sub>0</sub> + k "
        "P<sub>1</sub> for a "
        "constant unknown k, with multi-convexity (P<sub>1</sub> b = mu c, mu >= 0) so the vertices suffice; finite k "
        "only."
    )
    rep.figure(
        interval_figure(results, ice_slope),
        "Certified intervals on a log-k axis (k = 0 at the left edge, no-slip at the right "
        "edge). Grey: exact Hurwitz range; ice dotted.",
    )
    rows = []
    for res in results:
        row = [style.label(res.name), "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable)]
        for an in ("quadratic", "popov", "pdlf"):
            c = res.certificates.get(an)
            row.append("none" if c is None else f"[{_fmt_k(c.k_min)}, {_fmt_k(c.k_max)}]")
        circ = _rec(doc, res.name, "circle")
        if circ is None:
            row.append("-")
        else:
            ends = [circ[key] for key in ("fails_2pct_below", "fails_2pct_above") if circ[key] is not None]
            beyond = (
                "whole range" if not ends else ("fails 2 % beyond" if all(ends) else "PASSES beyond (QS conservative?)")
            )
            row.append(f"{'passes' if circ['verified'] else 'FAILS'} inside; {beyond}")
        rows.append(row)
    rep.table(
        ["controller", "eigenvalues", "quadratic", "Popov", "PDLF", "circle check"],
        rows,
        "Certified traction-slope intervals (s/m); all certificates re-verified in NumPy.",
        col_widths=[1.2, 1.5, 1.5, 1.5, 1.5, 1.6],
    )
    rep.heading("Decay rates")
    rep.paragraph(
        "The largest alpha with A(k)<sup>T</sup>P + P A(k) + 2 alpha P < 0 on the quadratic interval (bisection) "
        "bounds |z(t)| <= sqrt(cond P) e<sup>-alpha t</sup>|z(0)| for time-varying friction; the eigenvalue bound "
        "-max<sub>k</sub> max Re eig A(k) is the most it can approach."
    )
    rows = []
    for res in results:
        d = res.certificates.get("decay")
        rows.append(
            [
                style.label(res.name),
                "-" if d is None else f"[{_fmt_k(d.k_min)}, {_fmt_k(d.k_max)}]",
                "-" if d is None or d.value is None else f"{d.value:.4g}",
                "-" if d is None else f"{d.checks.get('eigenvalue_bound', float('nan')):.4g}",
            ]
        )
        for s, dp in res.decay_points.items():
            rows.append(
                [
                    style.label(res.name),
                    f"{s} (k = {_fmt_k(dp.k_min)})",
                    "-" if dp.value is None else f"{dp.value:.4g}",
                    f"{dp.checks.get('eigenvalue_bound', float('nan')):.4g}",
                ]
            )
    rep.table(
        ["controller", "interval", "certified decay (1/s)", "eigenvalue bound (1/s)"],
        rows,
        "Certified decay rates: on the largest quadratic interval (it tends to zero as the interval approaches the "
        "largest certifiable one) and on single surfaces, where it approaches the eigenvalue bound.",
    )
    rep.heading("Saturation")
    rep.paragraph(
        "With Q = P<sup>-1</sup>, E = {z<sup>T</sup>Pz <= 1} is invariant when A(k)Q + QA(k)<sup>T</sup> < 0 at the "
        "vertices "
        "(Q c = -lambda b at the no-slip end), and the currents stay inside +-5 A on E when g<sub>j</sub> Q "
        "g<sub>j</sub><sup>T</sup> "
        "<= i<sub>max</sub><sup>2</sup> for both vertex input maps. Maximising the rest tilt inside E gives a tilt "
        "from which "
        "the loop provably never saturates (for the linearised plant); the NumPy check recomputes the tilt from P "
        "alone. "
        "The simulated value is the largest tilt (bisection, 0.1 deg) from which the nonlinear loop with saturation "
        f"recovers within {meta['simulation']['recovered_tilt_deg']} deg in {meta['simulation']['duration_s']} s."
    )
    rep.paragraph(
        "<b>Saturation-aware estimate</b> (Hu and Lin, 2001). For a constant surface k the saturated loop on the "
        "quotient is "
        "z' = A<sub>p</sub> z + B sat(G z) (the conserved quantity is kept by any input). E is contractively invariant "
        "if an "
        "auxiliary gain H has |h<sub>j</sub> z| <= i<sub>max</sub> on E and A<sub>p</sub> + B(D G + (I - D) H) "
        "satisfies the "
        "Lyapunov inequality for every 0/1 diagonal D (the saturated input lies in the convex hull). In Q = "
        "P<sup>-1</sup>, "
        "Z = H Q these are LMIs; the tilt is maximised, then backed off by 2 % to maximise the margin so that the "
        "NumPy check "
        "passes with room (a first solve at the optimum often verifies with margins of 1e-6 or fails). It uses the "
        "linear "
        "traction mu = k v<sub>r</sub> and the linearised body dynamics, so it is compared with simulations on "
        "linear_ice (mu = 0.195 v<sub>r</sub>) as well as on the ice curve of Eq. 2, whose traction peaks and then "
        "falls."
    )
    rows = []
    for res in results:
        row = [style.label(res.name)]
        for s in res.saturation:
            c = res.saturation[s]
            row.append(
                "not certified" if not c.ok else f"{c.value:.2f}{' (10 deg certified)' if c.value >= 10 else ''}"
            )
        row += [f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt]
        rows.append(row)
    rep.table(
        ["controller"]
        + [f"Hu-Lin {s} (deg)" for s in results[0].saturation]
        + [f"sim {s} (deg)" for s in results[0].sim_tilt],
        rows,
        "Saturation-aware certified tilt (linear traction at the surface's slope; ice = 0.195 s/m) next to the "
        "largest simulated recoveries.",
    )
    rep.figure(
        ellipsoid_figure(results),
        "Slices theta-theta_dot (rest otherwise) of the saturation-free invariant "
        "ellipsoids (solid) and the Hu-Lin saturation-aware ellipsoids per surface (grey), against the simulated "
        "recoveries (markers on the theta axis).",
    )
    rows = []
    for res in results:
        e = res.certificates.get("ellipsoid_no_saturation")
        rows.append(
            [
                style.label(res.name),
                "-" if e is None or not e.ok else f"{e.value:.2f}",
                "-" if e is None else f"[{_fmt_k(e.k_min)}, {_fmt_k(e.k_max)}]",
            ]
            + [f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt]
        )
    rep.table(
        ["controller", "certified no-saturation tilt (deg)", "for k in"]
        + [f"sim {s} (deg)" for s in results[0].sim_tilt],
        rows,
        "Certified saturation-free initial tilt next to the simulated recoveries.",
    )
    _spread_section(rep, doc, meta, session, results)
    rep.heading("Robust synthesis (controller robust)")
    rd = meta["robust_design"]
    rep.paragraph(
        "A state feedback on xi = [phi - x/r, theta, x_dot, "
        "theta_dot, phi_dot, omega] (drive and RW) from one LMI in "
        "Q = P<sup>-1</sup>, Y = K Q over every k in [0, inf] for Table 1's plant only: the k = 0 vertex and "
        "Q c = -lambda b. Since the momentum-slip "
        "quantity is conserved for every k whatever the feedback, the loop must keep a zero eigenvalue; the design "
        "makes its "
        "eigenvector a fixed steady roll q (Q q = sigma q, Y q = sigma u*, both linear), so the quotient by q is the "
        "same for "
        "every k. A guaranteed cost int |C z|<sup>2</sup> + |R<sup>1/2</sup>u|<sup>2</sup> <= 1/cost_scale (tilt per "
        "10 deg, "
        "tilt rate per rad/s, currents per 5 A), the current limits on the ellipsoid, and the rest tilt inside it; the "
        "tilt is "
        f"maximised. Design tilt {num(rd['tilt_deg'], 3)} deg ({rd['status']}, "
        f"{num(session['details']['robust_design_solve_time_s'] * 1e3, 0)} ms), recomputed in "
        "NumPy from the design solution for the returned gain (Q_bar > 0, the k = 0 vertex block, the no-slip end, the "
        f"currents on the ellipsoid: {'all verified' if rd.get('verified') else 'NOT verified'}); the gain is then "
        "re-analysed by the same independent path as the LQRs (tables above). "
        + _recovery_sentence(results, "robust")
    )
    rep.code(
        "G_robust (u = G z, plant state [x, theta, phi, x_dot, theta_dot, phi_dot, omega]):\n"
        + "\n".join("  " + "  ".join(f"{v:9.4f}" for v in row) for row in rd["gain"])
    )
    rep.heading("What is not certified, and caveats")
    rep.bullets(
        [
            "The baseline is unstable below the Hopf crossing (k = 0 included): nothing can certify it on the "
            "frictionless "
            "surface, and no certificate claims it.",
            "Quadratic stability (time-varying friction) is much more conservative than the eigenvalues for the "
            "low-friction "
            "and reaction-wheel LQRs; Popov (fixed friction curve) recovers the whole range [0, inf] for both.",
            "PDLF is treated on finite intervals only, and its upper ends are numerical limits, not stability limits: "
            "the "
            "NumPy margin at the k<sub>2</sub> vertex, 1e-9 ||A(k<sub>2</sub>)|| ||P(k<sub>2</sub>)||, grows linearly "
            "in "
            "k<sub>2</sub> until it exceeds the certificate's margin, and at large k<sub>2</sub> Clarabel may fail on "
            "the "
            "vertex LMIs (solver errors, not the 1e9 condition-number cap: cond P(k<sub>2</sub>) stays far below it). "
            "A common "
            "P is a PDLF with P<sub>1</sub> = 0, so the quadratic certificate seeds the search and is the fallback "
            "when the "
            "PDLF solve fails; the PDLF interval then contains the finite part of the quadratic one up to that margin "
            "limit.",
            "Decay rates over the largest quadratic interval are small by construction (the interval is pushed to "
            "where the "
            "common Lyapunov function barely exists); on a single surface they approach the eigenvalue bound.",
            "The input map on the quotient uses the conserved momentum-slip quantity, exact for a constant surface; "
            "the "
            "ellipsoid is invariant for time-varying k, but its current bound assumes a constant surface for loops "
            "whose "
            "removed steady-roll mode carries current (low-friction, reaction-wheel, robust).",
            "Saturation analyses are for the linearised body with linear traction mu = k v<sub>r</sub>. The ice curve "
            "of Eq. 2 "
            "peaks at v<sub>r</sub> = 0.685 m/s and falls beyond, so its simulated recoveries can be smaller than the "
            "linear-traction certificates; the linear_ice column is the like-for-like comparison.",
            "Simulated maximum tilts come from a bisection that assumes recovery is monotone in the initial tilt.",
            "The synthesis cost is on the quotient state and the quotient part of the input (an LQR-like bound), and "
            "the "
            "steady-roll direction is chosen from a small grid.",
        ]
    )
    rep.heading("Numerics")
    rep.paragraph(
        f"Clarabel through cvxpy with settings {meta['solver']['settings']}. The status is recorded but never the "
        "verdict: "
        "every certificate is re-checked in NumPy: P > 0 with lambda<sub>min</sub> >= "
        f"{meta['verification']['rel_margin']:g} "
        "lambda<sub>max</sub>, each vertex inequality with lambda<sub>max</sub> <= -margin x ||A|| ||P||, block LMIs "
        "with "
        "lambda<sub>max</sub> <= -margin x ||M||. For the no-slip end, the residual e of P b = -lambda c (after a "
        "rank-two "
        "polish) bounds the verified range, k <= k<sub>1</sub> + 2 lambda m/|e|<sup>2</sup>, which must exceed "
        f"{meta['verification']['k_verified_min']:g}; the slow system is checked on ker c<sup>T</sup> as well. Vertex "
        "matrices are "
        "scaled to unit norm and the quotient is balanced. PDLF verification holds each vertex to its own margin and "
        "bounds "
        "L(k) between the vertices exactly (quadratic in k) against the interpolated margin. Popov multipliers are "
        "stored in "
        "plant units and re-checked after the congruence diag(I, 1/|b|). The interval bisections are kept monotone: a "
        "sub-interval of an interval already certified in the same search counts as certified (no re-solve)."
    )
    rows = []
    for res in results:
        for an, (n, t) in res.solves.items():
            rows.append([style.label(res.name), an, n, f"{t:.3f}", f"{1e3 * t / max(n, 1):.1f}"])
    rep.table(
        ["controller", "analysis", "solves", "total solve time (s)", "per solve (ms)"],
        rows,
        "Solver effort of the bisections.",
    )
    prov = session["provenance"]
    rep.heading("Provenance")
    rep.paragraph(
        f"Commit {prov['git_commit']}, created {prov['created_utc']} (UTC), Python {prov['python']} on "
        f"{prov['platform']}; "
        f"{session['machine']['cpu_count']} cores, load average "
        f"{', '.join(f'{v:.2f}' for v in session['machine']['load_average_after'])} at the end. "
        f"Whole study wall time (before the PDF): {session['wall_s']:.1f} s. Versions: "
        + ", ".join(f"{k} {v}" for k, v in prov["versions"].items() if v)
        + ". Re-check every certificate from the files "
        "alone with <i>python -m twr.robust.verify reports/out/lmi_study</i>.",
        small=True,
    )
    return rep
