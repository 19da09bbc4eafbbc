"""Figures and PDF of the robust-stability study (``reports/out/robust_study.pdf``).

Computation lives in :mod:`study.robust_study` and :mod:`twr.robust`; this
module only draws and writes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.pdf import Report  # noqa: E402
from twr.robust.uncertainty import ICE_SLOPE  # noqa: E402
from twr.state import THETA, THETA_DOT  # noqa: E402

if TYPE_CHECKING:
    from study.robust_study import ControllerAnalysis

__all__ = ["build_report", "eigen_figure", "interval_figure", "ellipsoid_figure"]

K_LEFT, K_RIGHT = 1e-4, 1e6  # where k = 0 and k = inf are drawn on log axes
COLOURS = {"baseline": "tab:blue", "low_friction": "tab:orange", "reaction_wheel": "tab:green", "robust": "tab:red"}


def _fmt_k(k: float | None) -> str:
    if k is None or (isinstance(k, float) and math.isinf(k)):
        return "inf (no-slip)"
    return "0" if k == 0 else f"{k:.4g}"


def eigen_figure(results: list[ControllerAnalysis]) -> Any:
    """Real parts of all eigenvalues against ``k`` (one panel per controller)."""
    fig, axes = plt.subplots(len(results), 1, figsize=(7.0, 2.0 * len(results)), sharex=True)
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        sw = res.sweep
        k = np.where(sw.k == 0, K_LEFT, sw.k)
        re = np.clip(sw.eigenvalues.real, -60, 10)
        ax.plot(k, re, color="0.7", lw=0.6)
        ax.plot(k, np.clip(sw.abscissa, -60, 10), color=COLOURS.get(res.name, "k"), lw=1.6, label="spectral abscissa")
        slow = np.clip(np.linalg.eigvals(res.family.A_inf()).real, -60, 10)
        ax.plot(np.full_like(slow, K_RIGHT), slow, "k<", ms=4, label="no-slip limit (exact)")
        for c in sw.crossings:
            ax.axvline(c.k, color="r", ls="--", lw=0.8)
            ax.annotate(f"{c.kind} k={c.k:.4g}", (c.k, 5), fontsize=7, color="r")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(ICE_SLOPE, color="tab:cyan", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_ylabel("Re(eig) 1/s")
        ax.set_title(res.name, fontsize=9)
        ax.set_ylim(-60, 10)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="lower left")
    np.atleast_1d(axes)[-1].set_xlabel("traction slope k (s/m); k=0 drawn at 1e-4, ice dotted")
    fig.tight_layout()
    return fig


def interval_figure(results: list[ControllerAnalysis]) -> Any:
    """Certified intervals as bars on a log-k axis."""
    fig, ax = plt.subplots(figsize=(7.0, 0.6 + 0.9 * len(results)))
    analyses = [("eigenvalues", "0.6"), ("quadratic", "tab:blue"), ("popov", "tab:purple"), ("pdlf", "tab:olive")]
    y = 0.0
    ticks, labels = [], []
    for res in results:
        for j, (an, col) in enumerate(analyses):
            ivs = res.stable if an == "eigenvalues" else (
                [(res.certificates[an].k_min, res.certificates[an].k_max)] if an in res.certificates else [])
            for lo, hi in ivs:
                a = K_LEFT if lo == 0 else lo
                b = K_RIGHT if math.isinf(hi) else hi
                ax.barh(y - 0.18 * j, math.log10(b) - math.log10(a), left=math.log10(a), height=0.16, color=col,
                        label=an if res is results[0] else None)
        ticks.append(y - 0.27)
        labels.append(res.name)
        y -= 1.0
    ax.set_yticks(ticks, labels)
    ax.set_xlim(math.log10(K_LEFT), math.log10(K_RIGHT))
    ax.set_xticks(range(-4, 7), ["0"] + [f"1e{e}" for e in range(-3, 6)] + ["inf"])
    ax.axvline(math.log10(ICE_SLOPE), color="tab:cyan", ls=":", lw=0.8)
    ax.set_xlabel("traction slope k (s/m)")
    ax.legend(fontsize=7, loc="lower right", ncol=4)
    fig.tight_layout()
    return fig


def ellipsoid_figure(results: list[ControllerAnalysis]) -> Any:
    """Slices of the saturation-free invariant ellipsoids in (theta, theta_dot) against simulated recoveries."""
    fig, axes = plt.subplots(1, len(results), figsize=(7.0, 2.4))
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        cert = res.certificates.get("ellipsoid_no_saturation")
        fam = res.family
        if cert is not None and cert.ok:
            P = cert.matrices["P"]
            Q = np.linalg.inv(P)
            rows = [fam.input_map(cert.k_min)[j] for j in range(2)] + [fam.input_map(cert.k_max)[j] for j in range(2)]
            rho = min(u * u / float(g @ Q @ g) for g, u in zip(rows, list(fam.u_max) * 2, strict=True) if np.linalg.norm(g) > 0)
            Z = np.zeros((7, 2))
            Z[THETA, 0] = 1.0
            Z[THETA_DOT, 1] = 1.0
            E = fam.T @ Z
            Ps = E.T @ P @ E
            ang = np.linspace(0, 2 * np.pi, 200)
            circ = np.vstack([np.cos(ang), np.sin(ang)])
            L = np.linalg.cholesky(np.linalg.inv(Ps / rho))
            pts = L @ circ
            ax.plot(np.degrees(pts[0]), np.degrees(pts[1]), color=COLOURS.get(res.name, "k"), label="no-saturation ellipsoid")
        for s, mk in zip(res.sim_tilt, ("o", "s", "^", "v"), strict=False):
            ax.plot(res.sim_tilt[s], 0.0, mk, ms=5, mfc="none", color="k", label=f"sim: {s}")
        for s, ls in zip(res.saturation, (":", "--", "-."), strict=False):
            c = res.saturation[s]
            if c.ok:
                Ps = _slice(c.matrices["P"], fam, s)
                if Ps is not None:
                    pts = np.linalg.cholesky(np.linalg.inv(Ps)) @ np.vstack([np.cos(np.linspace(0, 2 * np.pi, 200)),
                                                                           np.sin(np.linspace(0, 2 * np.pi, 200))])
                    ax.plot(np.degrees(pts[0]), np.degrees(pts[1]), ls=ls, color="0.4", lw=0.8, label=f"Hu-Lin {s}")
        ax.set_title(res.name, fontsize=8)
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


def _recovery_sentence(results: list[ControllerAnalysis]) -> str:
    rob = next((r for r in results if r.name == "robust"), None)
    if rob is None:
        return ""
    paper = [s for s in rob.sim_tilt if s != "linear_ice"]
    ok = [s for s in paper if rob.sim_tilt[s] >= 10.0]
    if len(ok) == len(paper):
        return "In simulation it recovers from the paper's 10 deg start on all three surfaces."
    return f"In simulation it recovers from 10 deg only on {', '.join(ok) or 'none'} of {', '.join(paper)}."


def _rec(doc: dict[str, Any], controller: str, analysis: str) -> dict[str, Any] | None:
    for r in doc["records"]:
        if r["controller"] == controller and r["analysis"] == analysis:
            return r
    return None


def build_report(results: list[ControllerAnalysis], doc: dict[str, Any], path: Path) -> Path:
    """Write the PDF atomically."""
    meta = doc["metadata"]
    rep = Report("Robust stability over friction uncertainty",
                 f"configuration {meta['configuration']}; commit {meta['git_commit']}; {'quick' if meta['quick'] else 'full'} run")
    rep.heading("Summary")
    rep.paragraph("Certified traction-slope intervals k (s/m; inf = the no-slip limit, treated exactly), decay rates and "
                  "initial tilts per controller, next to the exact eigenvalue range and the simulated recoveries. Every "
                  "certificate is re-verified in NumPy; the sections below explain each method.")
    rows = []
    for res in results:
        def iv(an: str, res: ControllerAnalysis = res) -> str:
            c = res.certificates.get(an)
            return "none" if c is None else f"[{_fmt_k(c.k_min)}, {_fmt_k(c.k_max)}]"

        d = res.certificates.get("decay")
        e = res.certificates.get("ellipsoid_no_saturation")
        sat = "/".join("-" if not c.ok else f"{c.value:.1f}" for c in res.saturation.values())
        sim = "/".join(f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt)
        rows.append([res.name, "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable), iv("quadratic"),
                     iv("popov"), iv("pdlf"),
                     "-" if d is None or d.value is None else f"{d.value:.3g} (bound {d.checks.get('eigenvalue_bound', float('nan')):.3g})",
                     "-" if e is None or not e.ok else f"{e.value:.2f}", sat, sim])
    rep.table(["controller", "Hurwitz", "quadratic", "Popov", "PDLF", "decay 1/s on quadratic interval",
               "no-saturation tilt (deg)", "Hu-Lin tilt (deg) " + "/".join(results[0].saturation),
               "simulated tilt (deg) " + "/".join(results[0].sim_tilt)], rows,
              "Summary of the certified results.", col_widths=[1.2, 1.1, 1.1, 1.1, 1.1, 1.2, 0.9, 1.3, 1.5])
    rep.heading("Uncertainty model")
    rep.paragraph(
        "Near zero slip the traction is a slope, mu = k v<sub>r</sub>; the ice curve of Eq. 2 has k = 0.195 s/m, a "
        "frictionless surface k = 0 and the no-slip surface is the limit k -> inf. Friction enters the linearised plant "
        "through one generalised force, so A(k) = A<sub>0</sub> + k b c<sup>T</sup> with c<sup>T</sup>z = v<sub>r</sub>; "
        "A<sub>0</sub>, b and c come from CasADi Jacobians of the simulator's own equations (the derivative of the "
        "Jacobian with respect to k is exactly rank one). As k -> inf one eigenvalue (~ k c<sup>T</sup>b) goes to -inf and "
        "the others converge to the slow system Pi A<sub>0</sub> on ker c<sup>T</sup> with Pi = I - b c<sup>T</sup>/(c<sup>T</sup>b); "
        "the tests check that this equals the no-slip linearisation.")
    dims = ", ".join(f"{k}: {v} states ({meta['removed_conserved_modes'][k]} removed)" for k, v in meta["quotient_dimensions"].items())
    rep.paragraph(
        "<b>Quotient by conserved modes.</b> Every loop has directions v with A<sub>0</sub>v = 0 and c<sup>T</sup>v = 0, "
        "so A(k)v = 0 for all k: the wheel angle (baseline), the translation (x, phi) -> (x + r d, phi + d), and, for the "
        "loops that feed back the slip integral, a steady roll at constant speed (the partner of the conserved quantity "
        "m<sub>T</sub> x_dot + a theta_dot - k m<sub>T</sub> g r (phi - x/r), which no motor torque can change). Their span V<sub>0</sub> "
        "is invariant for every k, and all analyses work on the quotient z_bar = T z (ker T = V<sub>0</sub>), balanced by a "
        f"diagonal scaling; otherwise every strict LMI would be infeasible. Quotient sizes: {dims}. Stability of the "
        "quotient means the state converges to V<sub>0</sub> (rest, or a steady roll). The currents on the quotient use the "
        "conserved quantity (zero from rest with a tilt) and are exact for a constant surface k.")
    rep.heading("Eigenvalue sweep")
    rep.paragraph(
        "The characteristic polynomial is D(s) - k N(s). A crossing of the imaginary axis at s = jw needs D(jw)/N(jw) real: "
        "the real roots of Im(D(jw) conj N(jw)) give the candidate k, refined by Brent's method on the spectral abscissa "
        "and kept where it changes sign.")
    rep.figure(eigen_figure(results), "Real parts of the closed-loop eigenvalues on the quotient against the traction slope. "
               "Dashed red: exact crossings; triangles at the right edge: the exact no-slip limit.")
    rows = []
    for res in results:
        cr = "; ".join(f"{c.kind} at k = {c.k:.6g} ({c.direction}, w = {c.omega:.3g} rad/s)" for c in res.sweep.crossings) or "none"
        st = "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable) or "none"
        rows.append([res.name, cr, st, f"{res.sweep.abscissa_inf:.4g}"])
    rep.table(["controller", "crossings", "Hurwitz for k in", "abscissa at no-slip"], rows,
              "Exact stability boundaries in k (s/m).", col_widths=[1.2, 3, 2, 1])
    rep.heading("Certified intervals")
    rep.paragraph(
        "<b>Quadratic stability.</b> One P > 0 with A(k)<sup>T</sup>P + P A(k) < 0 for all k in [k<sub>1</sub>, k<sub>2</sub>]: "
        "valid for friction that changes arbitrarily in time (changing surfaces). The inequality is affine in k, so two "
        "vertices suffice. The no-slip end is exact, not a large k: k c b<sup>T</sup>P + k P b c<sup>T</sup> is negative "
        "semidefinite for all k exactly when P b = -lambda c, lambda >= 0. Each interval is found by bisection on log k "
        "around an anchor (ice, or inside the stable range), both ends in both orders. The circle criterion (frequency "
        "grid) is an independent cross-check: for a rank-one uncertainty it is equivalent, so it must pass on the "
        "certified interval and fail just beyond it.")
    rep.paragraph(
        "<b>Popov criterion.</b> For a fixed memoryless friction curve in the sector, the Lur'e function "
        "V = z<sup>T</sup>P z + 2q int psi adds the multiplier q >= 0; one block LMI per sector, and the no-slip end is strict "
        "because q c<sup>T</sup>b < 0. <b>Parameter-dependent Lyapunov function.</b> P(k) = P<sub>0</sub> + k P<sub>1</sub> for a "
        "constant unknown k, with multi-convexity (P<sub>1</sub> b = mu c, mu >= 0) so the vertices suffice; finite k only.")
    rep.figure(interval_figure(results), "Certified intervals on a log-k axis (k = 0 at the left edge, no-slip at the right "
               "edge). Grey: exact Hurwitz range; ice dotted.")
    rows = []
    for res in results:
        row = [res.name, "; ".join(f"[{_fmt_k(lo)}, {_fmt_k(hi)}]" for lo, hi in res.stable)]
        for an in ("quadratic", "popov", "pdlf"):
            c = res.certificates.get(an)
            row.append("none" if c is None else f"[{_fmt_k(c.k_min)}, {_fmt_k(c.k_max)}]")
        circ = _rec(doc, res.name, "circle")
        if circ is None:
            row.append("-")
        else:
            ends = [circ[key] for key in ("fails_2pct_below", "fails_2pct_above") if circ[key] is not None]
            beyond = "whole range" if not ends else ("fails 2 % beyond" if all(ends) else "PASSES beyond (QS conservative?)")
            row.append(f"{'passes' if circ['verified'] else 'FAILS'} inside; {beyond}")
        rows.append(row)
    rep.table(["controller", "eigenvalues", "quadratic", "Popov", "PDLF", "circle check"], rows,
              "Certified traction-slope intervals (s/m); all certificates re-verified in NumPy.", col_widths=[1.2, 1.5, 1.5, 1.5, 1.5, 1.6])
    rep.heading("Decay rates")
    rep.paragraph("The largest alpha with A(k)<sup>T</sup>P + P A(k) + 2 alpha P < 0 on the quadratic interval (bisection) "
                  "bounds |z(t)| <= sqrt(cond P) e<sup>-alpha t</sup>|z(0)| for time-varying friction; the eigenvalue bound "
                  "-max<sub>k</sub> max Re eig A(k) is the most it can approach.")
    rows = []
    for res in results:
        d = res.certificates.get("decay")
        rows.append([res.name, "-" if d is None else f"[{_fmt_k(d.k_min)}, {_fmt_k(d.k_max)}]",
                     "-" if d is None or d.value is None else f"{d.value:.4g}",
                     "-" if d is None else f"{d.checks.get('eigenvalue_bound', float('nan')):.4g}"])
        for s, dp in res.decay_points.items():
            rows.append([res.name, f"{s} (k = {_fmt_k(dp.k_min)})", "-" if dp.value is None else f"{dp.value:.4g}",
                         f"{dp.checks.get('eigenvalue_bound', float('nan')):.4g}"])
    rep.table(["controller", "interval", "certified decay (1/s)", "eigenvalue bound (1/s)"], rows,
              "Certified decay rates: on the largest quadratic interval (it tends to zero as the interval approaches the "
              "largest certifiable one) and on single surfaces, where it approaches the eigenvalue bound.")
    rep.heading("Saturation")
    rep.paragraph(
        "With Q = P<sup>-1</sup>, E = {z<sup>T</sup>Pz <= 1} is invariant when A(k)Q + QA(k)<sup>T</sup> < 0 at the vertices "
        "(Q c = -lambda b at the no-slip end), and the currents stay inside +-5 A on E when g<sub>j</sub> Q g<sub>j</sub><sup>T</sup> "
        "<= i<sub>max</sub><sup>2</sup> for both vertex input maps. Maximising the rest tilt inside E gives a tilt from which "
        "the loop provably never saturates (for the linearised plant); the NumPy check recomputes the tilt from P alone. "
        "The simulated value is the largest tilt (bisection, 0.1 deg) from which the nonlinear loop with saturation "
        f"recovers within {meta['simulation']['recovered_tilt_deg']} deg in {meta['simulation']['duration_s']} s.")
    rep.paragraph(
        "<b>Saturation-aware estimate</b> (Hu and Lin, 2001). For a constant surface k the saturated loop on the quotient is "
        "z' = A<sub>p</sub> z + B sat(G z) (the conserved quantity is kept by any input). E is contractively invariant if an "
        "auxiliary gain H has |h<sub>j</sub> z| <= i<sub>max</sub> on E and A<sub>p</sub> + B(D G + (I - D) H) satisfies the "
        "Lyapunov inequality for every 0/1 diagonal D (the saturated input lies in the convex hull). In Q = P<sup>-1</sup>, "
        "Z = H Q these are LMIs; the tilt is maximised, then backed off by 2 % to maximise the margin so that the NumPy check "
        "passes with room (a first solve at the optimum often verifies with margins of 1e-6 or fails). It uses the linear "
        "traction mu = k v<sub>r</sub> and the linearised body dynamics, so it is compared with simulations on "
        "linear_ice (mu = 0.195 v<sub>r</sub>) as well as on the ice curve of Eq. 2, whose traction peaks and then falls.")
    rows = []
    for res in results:
        row = [res.name]
        for s in res.saturation:
            c = res.saturation[s]
            row.append("not certified" if not c.ok else f"{c.value:.2f}{' (10 deg certified)' if c.value >= 10 else ''}")
        row += [f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt]
        rows.append(row)
    rep.table(["controller"] + [f"Hu-Lin {s} (deg)" for s in results[0].saturation] + [f"sim {s} (deg)" for s in results[0].sim_tilt],
              rows, "Saturation-aware certified tilt (linear traction at the surface's slope; ice = 0.195 s/m) next to the "
              "largest simulated recoveries.")
    rep.figure(ellipsoid_figure(results), "Slices theta-theta_dot (rest otherwise) of the saturation-free invariant "
               "ellipsoids (solid) and the Hu-Lin saturation-aware ellipsoids per surface (grey), against the simulated "
               "recoveries (markers on the theta axis).")
    rows = []
    for res in results:
        e = res.certificates.get("ellipsoid_no_saturation")
        rows.append([res.name, "-" if e is None or not e.ok else f"{e.value:.2f}",
                     "-" if e is None else f"[{_fmt_k(e.k_min)}, {_fmt_k(e.k_max)}]"] +
                    [f"{res.sim_tilt[s]:.1f}" for s in res.sim_tilt])
    rep.table(["controller", "certified no-saturation tilt (deg)", "for k in"] + [f"sim {s} (deg)" for s in results[0].sim_tilt],
              rows, "Certified saturation-free initial tilt next to the simulated recoveries.")
    rep.heading("Robust synthesis (controller robust)")
    rd = meta["robust_design"]
    rep.paragraph(
        "A state feedback on xi = [phi - x/r, theta, x_dot, theta_dot, phi_dot, omega] (drive and RW) from one LMI in "
        "Q = P<sup>-1</sup>, Y = K Q over every k in [0, inf]: the k = 0 vertex and Q c = -lambda b. Since the momentum-slip "
        "quantity is conserved for every k whatever the feedback, the loop must keep a zero eigenvalue; the design makes its "
        "eigenvector a fixed steady roll q (Q q = sigma q, Y q = sigma u*, both linear), so the quotient by q is the same for "
        "every k. A guaranteed cost int |C z|<sup>2</sup> + |R<sup>1/2</sup>u|<sup>2</sup> <= 1/cost_scale (tilt per 10 deg, "
        "tilt rate per rad/s, currents per 5 A), the current limits on the ellipsoid, and the rest tilt inside it; the tilt is "
        f"maximised. Design tilt {rd['tilt_deg']:.2f} deg ({rd['status']}, {rd['solve_time_s'] * 1e3:.0f} ms), recomputed in "
        "NumPy from the design solution for the returned gain (Q_bar > 0, the k = 0 vertex block, the no-slip end, the "
        f"currents on the ellipsoid: {'all verified' if rd.get('verified') else 'NOT verified'}); the gain is then "
        "re-analysed by the same independent path as the LQRs (tables above). " + _recovery_sentence(results))
    rep.code("G_robust (u = G z, plant state [x, theta, phi, x_dot, theta_dot, phi_dot, omega]):\n" +
             "\n".join("  " + "  ".join(f"{v:9.4f}" for v in row) for row in rd["gain"]))
    rep.heading("What is not certified, and caveats")
    rep.bullets([
        "The baseline is unstable below the Hopf crossing (k = 0 included): nothing can certify it on the frictionless "
        "surface, and no certificate claims it.",
        "Quadratic stability (time-varying friction) is much more conservative than the eigenvalues for the low-friction "
        "and reaction-wheel LQRs; Popov (fixed friction curve) recovers the whole range [0, inf] for both.",
        "PDLF is treated on finite intervals only, and its upper ends are numerical limits, not stability limits: the "
        "NumPy margin at the k<sub>2</sub> vertex, 1e-9 ||A(k<sub>2</sub>)|| ||P(k<sub>2</sub>)||, grows linearly in "
        "k<sub>2</sub> until it exceeds the certificate's margin, and at large k<sub>2</sub> Clarabel may fail on the "
        "vertex LMIs (solver errors, not the 1e9 condition-number cap: cond P(k<sub>2</sub>) stays far below it). A common "
        "P is a PDLF with P<sub>1</sub> = 0, so the quadratic certificate seeds the search and is the fallback when the "
        "PDLF solve fails; the PDLF interval then contains the finite part of the quadratic one up to that margin limit.",
        "Decay rates over the largest quadratic interval are small by construction (the interval is pushed to where the "
        "common Lyapunov function barely exists); on a single surface they approach the eigenvalue bound.",
        "The input map on the quotient uses the conserved momentum-slip quantity, exact for a constant surface; the "
        "ellipsoid is invariant for time-varying k, but its current bound assumes a constant surface for loops whose "
        "removed steady-roll mode carries current (low-friction, reaction-wheel, robust).",
        "Saturation analyses are for the linearised body with linear traction mu = k v<sub>r</sub>. The ice curve of Eq. 2 "
        "peaks at v<sub>r</sub> = 0.685 m/s and falls beyond, so its simulated recoveries can be smaller than the "
        "linear-traction certificates; the linear_ice column is the like-for-like comparison.",
        "Simulated maximum tilts come from a bisection that assumes recovery is monotone in the initial tilt.",
        "The synthesis cost is on the quotient state and the quotient part of the input (an LQR-like bound), and the "
        "steady-roll direction is chosen from a small grid.",
    ])
    rep.heading("Numerics")
    rep.paragraph(
        f"Clarabel through cvxpy with settings {meta['solver']['settings']}. The status is recorded but never the verdict: "
        f"every certificate is re-checked in NumPy: P > 0 with lambda<sub>min</sub> >= {meta['verification']['rel_margin']:g} "
        "lambda<sub>max</sub>, each vertex inequality with lambda<sub>max</sub> <= -margin x ||A|| ||P||, block LMIs with "
        "lambda<sub>max</sub> <= -margin x ||M||. For the no-slip end, the residual e of P b = -lambda c (after a rank-two "
        "polish) bounds the verified range, k <= k<sub>1</sub> + 2 lambda m/|e|<sup>2</sup>, which must exceed "
        f"{meta['verification']['k_verified_min']:g}; the slow system is checked on ker c<sup>T</sup> as well. Vertex matrices are "
        "scaled to unit norm and the quotient is balanced. PDLF verification holds each vertex to its own margin and bounds "
        "L(k) between the vertices exactly (quadratic in k) against the interpolated margin. Popov multipliers are stored in "
        "plant units and re-checked after the congruence diag(I, 1/|b|). The interval bisections are kept monotone: a "
        "sub-interval of an interval already certified in the same search counts as certified (no re-solve).")
    rows = []
    for res in results:
        for an, (n, t) in res.solves.items():
            rows.append([res.name, an, n, f"{t:.3f}", f"{1e3 * t / max(n, 1):.1f}"])
    rep.table(["controller", "analysis", "solves", "total solve time (s)", "per solve (ms)"], rows, "Solver effort of the bisections.")
    rep.paragraph(f"Whole study wall time (before the PDF): {meta['wall_time_s']:.1f} s. Versions: {meta['versions']}.", small=True)
    return rep.write(path)
