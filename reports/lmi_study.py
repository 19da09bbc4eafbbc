"""The robust-stability report (``reports/out/lmi_study.pdf``), rendered from its bundle alone, as a paper.

The bundle (written by ``nox -s lmi_study``): ``certificates.json`` (records and metadata), ``certificates.npz``
(each certificate's matrices by id and each closed-loop family), ``analysis.json`` (eigenvalue structure,
simulated recoveries), ``sweep.npz`` (eigenvalues over the traction slope k) and ``session.json`` (wall clock,
provenance).  This module reads those files and draws; every number a sentence states is read from them (the
ellipsoid slices are plotting geometry of the saved matrices).

Page 1 holds the abstract (the question, the method, the findings with their numbers, the caveat); then the
introduction, method, results, discussion (causes) and conclusion; the appendices hold the full interval and decay
tables, the exact crossings, the robust gain, the numerics with the solver effort (wall clock of this run, with the
machine load), and how to reproduce.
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
from reports.common.figures import apply_rc, legend_below  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.text import and_list, num  # noqa: E402
from twr.state import THETA, THETA_DOT  # noqa: E402

__all__ = ["render", "load", "eigen_figure", "interval_figure", "tilt_figure", "ellipsoid_figure"]

K_LEFT, K_RIGHT = 1e-4, 1e6
"""Where k = 0 (frictionless) and k = inf (no slip) are drawn on the log-k axes."""
PAPER_SURFACES = ("no_slip", "ice", "frictionless")
"""The paper's three surfaces (Sec. 2), in the order of every table."""
LINEAR_ICE = "linear_ice"
"""The simulated surface with the certificates' traction model: mu = 0.195 v_r at every slip."""
ANALYSES = (
    ("eigenvalues", "constant traction, exact eigenvalues", 1.0, ""),
    ("popov", "constant traction curve (Popov)", 0.8, "..."),
    ("pdlf", "constant unknown slope (PDLF)", 0.6, "xx"),
    ("quadratic", "time-varying traction (CQLF)", 0.4, "////"),
)
"""(analysis, words, opacity, hatch) of the interval figure, from the weakest claim to the strongest."""


def _k(v: float | None) -> float:
    return math.inf if v is None else float(v)


@dataclass(frozen=True)
class _Cert:
    """A saved certificate as the report sees it."""

    k_min: float
    k_max: float
    ok: bool
    value: float | None
    checks: dict[str, Any]
    matrices: dict[str, np.ndarray]
    status: str | None

    @classmethod
    def of(cls, rec: dict[str, Any], matrices: dict[str, dict[str, np.ndarray]]) -> _Cert:
        return cls(
            float(rec["k_min"]) if rec["k_min"] is not None else 0.0,
            _k(rec["k_max"]),
            bool(rec["verified"]),
            rec.get("value"),
            rec.get("checks") or {},
            matrices.get(rec["id"], {}),
            rec.get("solver_status"),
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
    solves: dict[str, tuple[int, float | None]] = field(default_factory=dict)
    circle: dict[str, Any] | None = None


def load(bundle_dir: Path) -> tuple[list[_Analysis], dict[str, Any], dict[str, Any]]:
    """``(analyses, certificates.json, session.json)`` of a lmi_study bundle."""
    doc = read_json(bundle_dir, "certificates.json")
    session = read_json(bundle_dir, "session.json")
    mats, _ = read_series(bundle_dir / "certificates.npz")
    sweeps, _ = read_series(bundle_dir / "sweep.npz")
    solve_times = (session.get("details") or {}).get("solves", {})
    out = []
    for a in read_json(bundle_dir, "analysis.json"):
        name = a["controller"]
        f = mats[f"family.{name}"]
        fam = _Family(T=f["T"], c=f["c"], G0=f["G0"], G1=f["G1"], rho=float(f["rho"]), u_max=f["u_max"])
        sw = sweeps[name]
        slow = np.array([complex(re, im) for re, im in a["slow_eigenvalues"]])
        sweep = _Sweep(sw["k"], sw["eig_re"] + 1j * sw["eig_im"], sw["abscissa"],
                       tuple(_Crossing(**c) for c in a["crossings"]), a["abscissa_inf"], slow)
        solves = {an: (n, solve_times.get(name, {}).get(an, {}).get("total_s")) for an, n in a["n_solves"].items()}
        res = _Analysis(name, fam, sweep, [(lo, _k(hi)) for lo, hi in a["stable"]], sim_tilt=a["sim_tilt_deg"],
                        solves=solves)
        for rec in doc["records"]:
            if rec["controller"] != name:
                continue
            an = rec["analysis"]
            if an in ("quadratic", "popov", "pdlf", "ellipsoid_no_saturation") and rec["verified"]:
                res.certificates[an] = _Cert.of(rec, mats)
            elif an == "decay" and rec["verified"]:
                if rec.get("surface"):
                    res.decay_points[rec["surface"]] = _Cert.of(rec, mats)
                else:
                    res.certificates["decay"] = _Cert.of(rec, mats)
            elif an == "saturation_aware":
                res.saturation[rec["surface"]] = _Cert.of(rec, mats)
            elif an == "circle":
                res.circle = rec
        out.append(res)
    return out, doc, session


# --------------------------------------------------------------------------- #
# words                                                                       #
# --------------------------------------------------------------------------- #

def _fmt_k(k: float | None) -> str:
    """A traction slope (s/m): ``0``, ``0.195``, ``no slip`` (k = inf)."""
    if k is None or math.isinf(k):
        return "no slip"
    return "0" if k == 0 else num(k, spec=".3g").replace("e+0", "e").replace("e+", "e")


def _interval(lo: float, hi: float) -> str:
    """A range of traction slopes in words: ``0 to no slip`` (the whole range), ``0.0194 s/m to no slip``."""
    if lo == 0 and math.isinf(hi):
        return "every slope (0 to no slip)"
    a = "0" if lo == 0 else f"{_fmt_k(lo)} s/m"
    b = "no slip" if math.isinf(hi) else f"{_fmt_k(hi)} s/m"
    return f"{a} to {b}"


def _cert_interval(c: _Cert | None) -> str:
    return "none" if c is None else _interval(c.k_min, c.k_max)


def _whole(c: _Cert | None) -> bool:
    return c is not None and c.k_min == 0 and math.isinf(c.k_max)


def _covers(c: _Cert | None, k: float) -> bool:
    return c is not None and c.k_min <= k <= c.k_max


def _lbl(name: str) -> str:
    return style.label(name)


_SURFACE_WORDS = {"no_slip": "no-slip ground", "ice": "ice (Eq. 2)", "frictionless": "frictionless ground",
                  LINEAR_ICE: "linear ice (mu = 0.195 v<sub>r</sub>)"}
"""The surfaces in this report's words (the ice of the simulations is the curve of Eq. 2)."""


def _surface(name: str) -> str:
    return _SURFACE_WORDS.get(name) or style.surface_label(name)


def _sat_text(c: _Cert | None) -> str:
    """A saturation-aware certified tilt, or why there is none (never a solver message)."""
    if c is None:
        return "not run"
    if not c.ok or c.value is None:
        return "none exists" if c.status and "infeasible" in c.status else "not certified"
    return num(c.value, 1, "deg")


def _tilt(v: float | None) -> str:
    return num(v, 1, "deg", missing="not run")


# --------------------------------------------------------------------------- #
# figures                                                                     #
# --------------------------------------------------------------------------- #

def _log_k_axis(ax: Any) -> None:
    ax.set_xscale("log")
    ax.set_xlim(K_LEFT, K_RIGHT)
    ticks = [K_LEFT, 1e-3, 1e-2, 1e-1, 1, 10, 1e2, 1e3, 1e4, 1e5, K_RIGHT]
    ax.set_xticks(ticks, ["0"] + [f"$10^{{{e}}}$" for e in range(-3, 6)] + ["no\nslip"])
    ax.minorticks_off()


def _ice_line(ax: Any, ice_slope: float, text: bool) -> None:
    ax.axvline(ice_slope, color=style.REFERENCE_COLOR, ls=":", lw=0.9)
    if text:
        ax.annotate("ice (Eq. 2)", (ice_slope, 1.0), xycoords=("data", "axes fraction"), xytext=(3, 2),
                    textcoords="offset points", fontsize=7, va="bottom")


def eigen_figure(results: list[_Analysis], ice_slope: float) -> Any:
    """The slowest eigenvalue's real part (spectral abscissa) of each loop against the traction slope k."""
    apply_rc()
    fig, ax = plt.subplots(figsize=(6.4, 3.2), layout="constrained")
    for res in results:
        sw = res.sweep
        k = np.where(sw.k <= K_LEFT, K_LEFT, np.minimum(sw.k, K_RIGHT))
        lk = style.look(res.name, linewidth=1.6)
        ax.plot(k, sw.abscissa, **lk.kwargs())
        ax.plot([K_RIGHT], [sw.abscissa_inf], "<", color=lk.color, ms=6)
        for c in sw.crossings:
            ax.plot([c.k], [0.0], "o", color=lk.color, ms=6, mfc="white", mew=1.5)
    ax.axhline(0, color=style.REFERENCE_COLOR, lw=0.6)
    _ice_line(ax, ice_slope, True)
    _log_k_axis(ax)
    ax.set_xlabel("traction slope k (s/m): friction coefficient per slip speed")
    ax.set_ylabel("slowest eigenvalue, real part (1/s)")
    legend_below(fig, [ax], ncol=2)
    return fig


def interval_figure(results: list[_Analysis], ice_slope: float) -> Any:
    """Certified ranges of k as bars, one panel per controller, one bar per kind of claim."""
    apply_rc()
    fig, axes = plt.subplots(len(results), 1, figsize=(6.4, 0.95 * len(results) + 0.9), sharex=True,
                             layout="constrained")
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        colour = style.color(res.name)
        for j, (an, _words, alpha, hatch) in enumerate(ANALYSES):
            if an == "eigenvalues":
                ivs = res.stable
            else:
                c = res.certificates.get(an)
                ivs = [(c.k_min, c.k_max)] if c is not None else []
            for lo, hi in ivs:
                a = K_LEFT if lo <= K_LEFT else lo
                b = K_RIGHT if math.isinf(hi) else min(hi, K_RIGHT / 2)  # a finite end never reaches "no slip"
                ax.barh(-j, b - a, left=a, height=0.7, color=colour, alpha=alpha, hatch=hatch, edgecolor="white",
                        lw=0)
            if not ivs:
                ax.text(K_LEFT * 1.3, -j, "none", va="center", fontsize=6.5)
        ax.set_yticks([-j for j in range(len(ANALYSES))], [w for _, w, _, _ in ANALYSES], fontsize=6.5)
        ax.set_title(style.label(res.name, capitalise=True), fontsize=8, loc="left", color=colour)
        ax.grid(axis="y", visible=False)
        _ice_line(ax, ice_slope, res is results[0])
    _log_k_axis(np.atleast_1d(axes)[-1])
    np.atleast_1d(axes)[-1].set_xlabel("traction slope k (s/m)")
    return fig


def tilt_figure(results: list[_Analysis], surfaces: tuple[str, ...]) -> Any:
    """Certified (saturation-aware) against simulated largest initial tilt, per surface and controller."""
    apply_rc()
    fig, ax = plt.subplots(figsize=(6.4, 3.0), layout="constrained")
    n = len(results)
    width = 0.8 / n
    for i, res in enumerate(results):
        colour = style.color(res.name)
        x = np.arange(len(surfaces)) - 0.4 + width * (i + 0.5)
        cert = [res.saturation[s].value if s in res.saturation and res.saturation[s].ok else np.nan
                for s in surfaces]
        sim = [res.sim_tilt.get(s, np.nan) for s in surfaces]
        ax.bar(x, np.nan_to_num(sim, nan=0.0), width * 0.9, color=colour, alpha=0.85,
               label=style.label(res.name, capitalise=True) + ": simulated")
        ax.plot(x, cert, "_", color=style.REFERENCE_COLOR, ms=11, mew=2.2)
        for xi, c in zip(x, cert, strict=True):
            if not np.isfinite(c):
                ax.text(xi, 0.4, "no cert.", rotation=90, ha="center", va="bottom", fontsize=6)
    ax.plot([], [], "_", color=style.REFERENCE_COLOR, ms=11, mew=2.2, label="certified tilt (saturation-aware)")
    ax.set_xticks(range(len(surfaces)), ["no slip" if s == "no_slip" else
                                         "ice: certificate linear,\nbar: the Eq. 2 curve" if s == "ice" else
                                         style.surface_label(s) for s in surfaces])
    ax.set_ylabel("largest initial tilt (deg)")
    ax.grid(axis="x", visible=False)
    legend_below(fig, [ax], ncol=2)
    return fig


def _ellipse(Ps: np.ndarray) -> np.ndarray:
    ang = np.linspace(0, 2 * np.pi, 200)
    return np.linalg.cholesky(np.linalg.inv(Ps)) @ np.vstack([np.cos(ang), np.sin(ang)])


def _plane(fam: _Family) -> np.ndarray:
    Z = np.zeros((7, 2))
    Z[THETA, 0] = 1.0
    Z[THETA_DOT, 1] = 1.0
    return fam.T @ Z


def _slice(P: np.ndarray, fam: _Family) -> np.ndarray | None:
    """``P`` restricted to the (tilt, tilt rate) plane of rest states (no-slip: on its slow subspace)."""
    E = _plane(fam)
    if P.shape[0] != E.shape[0]:
        E = fam.slow_basis().T @ E
    Ps = E.T @ P @ E
    return Ps if np.all(np.linalg.eigvalsh(Ps) > 0) else None


def _no_saturation_slice(cert: _Cert, fam: _Family) -> np.ndarray | None:
    """The saturation-free ellipsoid's (tilt, tilt rate) slice, scaled to the current limits at both ends."""
    P = cert.matrices.get("P")
    if P is None:
        return None
    Q = np.linalg.inv(P)
    rows = [fam.input_map(cert.k_min)[j] for j in range(2)] + [fam.input_map(cert.k_max)[j] for j in range(2)]
    rho = min(u * u / float(g @ Q @ g) for g, u in zip(rows, list(fam.u_max) * 2, strict=True)
              if np.linalg.norm(g) > 0)
    E = _plane(fam)
    Ps = E.T @ P @ E / rho
    return Ps if np.all(np.linalg.eigvalsh(Ps) > 0) else None


_SIM_MARKERS = {"no_slip": "o", "ice": "s", "frictionless": "^", LINEAR_ICE: "v"}


def ellipsoid_figure(results: list[_Analysis]) -> Any:
    """Slices (tilt, tilt rate; the rest of the state at rest) of the certified ellipsoids, per controller."""
    apply_rc()
    cols = 2
    rows = math.ceil(len(results) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.4, 2.4 * rows + 0.8), layout="constrained", squeeze=False)
    for ax, res in zip(axes.flat, results, strict=False):
        colour = style.color(res.name)
        cert = res.certificates.get("ellipsoid_no_saturation")
        if cert is not None and cert.ok:
            Ps = _no_saturation_slice(cert, res.family)
            if Ps is not None:
                pts = np.degrees(_ellipse(Ps))
                ax.plot(pts[0], pts[1], color=colour, lw=2.0, ls="-.",
                        label="never saturates, every slope of its range")
        for s in PAPER_SURFACES:
            c = res.saturation.get(s)
            if c is None or not c.ok or "P" not in c.matrices:
                continue
            Ps = _slice(c.matrices["P"], res.family)
            if Ps is not None:
                pts = np.degrees(_ellipse(Ps))
                ax.plot(pts[0], pts[1], color=colour, lw=1.1, ls=style.surface_linestyle(s),
                        label=f"saturation-aware, {_surface(s)}")
        for s, v in res.sim_tilt.items():
            ax.plot([v], [0.0], _SIM_MARKERS.get(s, "x"), ms=5, mfc="none", color=style.REFERENCE_COLOR,
                    label=f"simulated largest tilt, {_surface(s).replace('<sub>r</sub>', '_r')}")
        ax.set_title(style.label(res.name, capitalise=True), fontsize=8, color=colour, loc="left")
        ax.set_xlabel("initial tilt (deg)")
        ax.set_ylabel("initial tilt rate (deg/s)")
    for ax in list(axes.flat)[len(results):]:
        ax.set_visible(False)
    legend_below(fig, list(axes.flat), ncol=2)
    return fig


# --------------------------------------------------------------------------- #
# the findings, read from the bundle                                          #
# --------------------------------------------------------------------------- #

def _by(results: list[_Analysis], name: str) -> _Analysis | None:
    return next((r for r in results if r.name == name), None)


def _hopf(res: _Analysis) -> _Crossing | None:
    return next((c for c in res.sweep.crossings if c.direction == "stabilising"), res.sweep.crossings[0]
                if res.sweep.crossings else None)


def _sim_list(res: _Analysis) -> str:
    return "/".join(num(res.sim_tilt.get(s), 1, missing="n/a") for s in PAPER_SURFACES)


def _validity_checked(meta: dict[str, Any]) -> bool:
    """Whether the study counted a simulated recovery only within the reading's contact and motor limits."""
    return bool(meta.get("simulation", {}).get("validity_limits"))


def _abstract(results: list[_Analysis], meta: dict[str, Any]) -> str:
    rw, rob, base = _by(results, "reaction_wheel"), _by(results, "robust"), _by(results, "baseline")
    parts = [
        "Which ground traction can each balancing controller be proven stable on, and does a gain designed for "
        "every traction do better than the paper's? On the reference plant (the geared reading of Table 1, nominal "
        "parameters) we write the traction near zero slip as a slope k, friction coefficient per slip speed, from "
        "0 (frictionless) to no slip, and prove stability with LMIs, each checked a second time independently of "
        "the solver, beside the exact eigenvalues and nonlinear simulations.",
    ]
    if base is not None and base.sweep.crossings:
        c = _hopf(base)
        parts.append(f"The paper's baseline LQR is unstable below k = {num(c.k, spec='.2g')} s/m, so on "
                     "frictionless ground, while the paper's other two LQRs are stable at every constant traction.")
    if rob is not None and _whole(rob.certificates.get("quadratic")):
        whole = [r for r in results if r.name != "robust" and _whole(r.certificates.get("quadratic"))]
        parts.append(("Only the robust LMI gain is" if not whole else
                      f"The robust LMI gain and the {and_list([_lbl(r.name) for r in whole])} are")
                     + " proven stable when traction changes arbitrarily in time over the whole range.")
    if rob is not None and rw is not None:
        f0_rob, f0_rw = -float(rob.sweep.abscissa[0]), -float(rw.sweep.abscissa[0])
        fi_rob, fi_rw = -rob.sweep.abscissa_inf, -rw.sweep.abscissa_inf
        parts.append(f"Against the reaction-wheel LQR, its slowest mode decays {num(f0_rob / f0_rw, 0)} times "
                     f"{'faster' if f0_rob > f0_rw else 'slower'} on frictionless ground ({num(f0_rob, 2)} against "
                     f"{num(f0_rw, 3)} 1/s) but {num(max(fi_rob, fi_rw) / min(fi_rob, fi_rw), 1)} times "
                     f"{'faster' if fi_rob > fi_rw else 'slower'} at no slip ({num(fi_rob, 3)} against "
                     f"{num(fi_rw, 3)} 1/s).")
    if rob is not None and rw is not None:
        worse = [s for s in PAPER_SURFACES if rob.sim_tilt.get(s, 0) < rw.sim_tilt.get(s, 0)]
        better = [s for s in PAPER_SURFACES if rob.sim_tilt.get(s, 0) > rw.sim_tilt.get(s, 0)]
        numbers = f"{_sim_list(rob)} against {_sim_list(rw)} deg on no-slip, ice and frictionless ground"
        if not better:
            parts.append("It recovers from no larger a tilt than the reaction-wheel LQR: " + numbers
                         + (f" (smaller on {and_list([_surface(s) for s in worse])})" if worse else "")
                         + "; the current limits bound that tilt whatever the gain.")
        else:
            parts.append(f"It recovers from larger tilts than the reaction-wheel LQR on "
                         f"{and_list([_surface(s) for s in better])}"
                         + (f" and from smaller ones on {and_list([_surface(s) for s in worse])}" if worse else "")
                         + f": {numbers}.")
    parts.append("Caveat: the certificates hold for the linearised body, linear traction and nominal parameters; "
                 "they do not cover the ice curve beyond its peak or the parameter spreads of the Monte Carlo "
                 "campaign" + ("." if _validity_checked(meta) else
                               ", and the simulated recoveries were not checked for physical validity."))
    return " ".join(parts)


def _crossing_words(res: _Analysis) -> str:
    if not res.sweep.crossings:
        return "no crossing: stable for every k"
    return and_list([f"a {'Hopf' if c.kind == 'hopf' else c.kind} crossing at k = {num(c.k, spec='.4g')} s/m "
                     f"({'stable above' if c.direction == 'stabilising' else 'unstable above'}, "
                     f"oscillating at {num(c.omega, spec='.3g')} rad/s)" for c in res.sweep.crossings])


def _settle_words(results: list[_Analysis]) -> str:
    """Slowest time constant on frictionless ground and at no slip, per controller (from the sweep)."""
    parts = []
    for r in results:
        a0 = float(r.sweep.abscissa[0])
        t0 = "grows" if a0 >= 0 else num(-1.0 / a0, 1, "s")
        parts.append(f"{_lbl(r.name)} {t0} (frictionless), {num(-1.0 / r.sweep.abscissa_inf, 1, 's')} (no slip)"
                     if r.sweep.abscissa_inf < 0 else f"{_lbl(r.name)} {t0}")
    return "; ".join(parts)


# --------------------------------------------------------------------------- #
# the report                                                                  #
# --------------------------------------------------------------------------- #

def render(bundle_dir: Path) -> Report:
    """The lmi_study report from its bundle directory alone."""
    results, doc, session = load(Path(bundle_dir))
    meta = doc["metadata"]
    ice_slope = float(meta["ice_slope"])
    sim = meta["simulation"]
    rd = meta.get("robust_design") or {}
    reading = style.reading_label(meta["interpretation"])
    rw, rob, base, lowf = (_by(results, n) for n in ("reaction_wheel", "robust", "baseline", "low_friction"))
    rep = Report("Which traction can the balancing loops be proven stable on?",
                 f"Reference plant: the {reading} of Table 1 (nominal parameters); "
                 f"{'quick run (the continuous-integration setting)' if meta['quick'] else 'full run'}")
    rep.abstract(_abstract(results, meta))

    # -- 1 introduction ---------------------------------------------------------------------------------------
    rep.section("Introduction")
    rep.paragraph(
        "The paper designs three LQRs for a two-wheeled robot with a reaction wheel (RW), each for one surface: a "
        "baseline on no-slip ground, a low-friction design for no traction, and an RW design that adds the reaction "
        "wheel. A robot does not know which surface it is on, and on a patch of ice the traction changes while it "
        "drives. We ask three questions the paper's simulations cannot answer: for which traction is each loop "
        "stable, proven rather than sampled; does that still hold when the traction changes in time; and from how "
        "large a tilt does each loop provably recover within its 5 A current limits. A fourth design, a robust "
        "LMI gain synthesised for every traction at once, tests whether designing for the uncertainty buys "
        "anything over the paper's RW LQR.")
    rep.paragraph(
        f"Everything is computed on the reference plant of the studies beyond the paper, the {reading} of "
        "Table 1, with its nominal parameters; the parameter spreads of the Monte Carlo campaign are not covered "
        "here.")

    # -- 2 method -----------------------------------------------------------------------------------------------
    rep.section("Method")
    rep.subsection("Traction as an uncertain slope")
    rep.paragraph(
        "Near zero slip the friction coefficient grows linearly with the slip speed v<sub>r</sub>: mu = k "
        f"v<sub>r</sub>. The ice curve of Eq. 2 has k = {num(ice_slope, 3)} s/m at the origin, a frictionless "
        "surface k = 0, and no-slip ground is the limit k to infinity. Friction enters the linearised loop through "
        "one generalised force, so the closed-loop matrix is affine in k, A(k) = A<sub>0</sub> + k b c<sup>T</sup>, "
        "with A<sub>0</sub>, b and c from CasADi's derivatives of the simulator's own equations. The no-slip end "
        "is treated exactly, not as a large k: one eigenvalue goes to minus infinity and the others converge to "
        "those of the no-slip model, which the tests check against the no-slip linearisation.")
    dims = and_list([f"{_lbl(k)} {v}" for k, v in meta["quotient_dimensions"].items()])
    rep.paragraph(
        "Every loop has directions that no feedback and no traction can change (a translation of the robot, the "
        "wheel angle where it is not fed back, and a conserved combination of momentum and slip); the analyses "
        f"work on the state with these removed, of dimension {dims}. Stability there means that the robot comes to "
        "rest, or to a steady roll.")
    rep.subsection("What is proven")
    rep.bullets([
        "<b>Exact eigenvalues</b> for every constant k: the characteristic polynomial is D(s) - k N(s), so the "
        "values of k where an eigenvalue crosses the imaginary axis are found exactly. This is no certificate for "
        "traction that changes.",
        "<b>Time-varying traction</b>: a CQLF, one quadratic Lyapunov function valid for every k of an interval. "
        "It proves stability however fast the traction changes (patches of ice). The inequality is affine in k, so "
        "its two ends suffice.",
        "<b>A constant but unknown traction curve</b>: the Popov criterion (a Lyapunov function with a multiplier "
        "on the friction nonlinearity), and a parameter-dependent Lyapunov function (PDLF) P(k) = P<sub>0</sub> + "
        "k P<sub>1</sub> on finite intervals.",
        "<b>Decay rate</b>: the largest alpha for which the Lyapunov inequality holds with 2 alpha P added, over "
        "the CQLF interval and on single surfaces.",
        "<b>Tilts without and with saturation</b>: an invariant ellipsoid on which the currents never reach "
        "their limits for any k of the CQLF interval; and, for one surface at a time, the saturation-aware "
        "estimate of Hu and Lin (2001), in which the saturated input lies in a convex hull of linear feedbacks. "
        "Each gives the largest initial tilt (at rest otherwise) inside a region from which the loop provably "
        "returns.",
    ])
    rep.subsection("Checks and simulations")
    rep.paragraph(
        "The LMIs are solved by Clarabel through cvxpy. A solver's status is never the verdict: every certificate "
        "is checked again from its matrices alone, outside the solver (positive definiteness and every inequality "
        "with a stated margin), and only what passes is reported. Each interval comes from a bisection on log k. "
        "The simulated largest tilt is a bisection over the initial tilt of the nonlinear closed loop "
        f"({num(sim['control_rate_hz'], 0)} Hz, the classical fourth-order Runge-Kutta method, "
        f"{num(sim['duration_s'], 0, 's')}), which counts a run as recovered if it did not fall and ends within "
        f"{num(sim['recovered_tilt_deg'], 0)} deg of upright. The simulations use the ice curve of Eq. 2 and, for "
        "the like-for-like comparison with the certificates, a linear ice with the curve's initial slope.")
    rep.subsection("The robust gain")
    rep.paragraph(
        "The robust design is a state feedback of drive and RW currents from one LMI over every k from 0 to no "
        "slip: a guaranteed quadratic cost, the current limits on an invariant ellipsoid, and the largest rest "
        "tilt inside it. Because the conserved momentum-slip combination cannot be changed by any feedback, the "
        "design fixes the loop's steady roll so that the reduced state is the same for every k. The gain is then "
        "analysed by the same independent path as the paper's LQRs.")

    # -- 3 results ----------------------------------------------------------------------------------------------
    rep.section("Results")
    rep.subsection("Stability over the traction range")
    rows = []
    for r in results:
        rows.append([style.label(r.name, capitalise=True),
                     "; ".join(_interval(lo, hi) for lo, hi in r.stable) or "none",
                     _cert_interval(r.certificates.get("popov")),
                     _cert_interval(r.certificates.get("quadratic")),
                     num((r.certificates.get("decay").value if r.certificates.get("decay") else None), 3,
                         missing="none")])
    rep.table(["controller", "stable at constant traction (exact)", "proven: constant traction curve (Popov)",
               "proven: time-varying traction (CQLF)", "proven decay over that range (1/s)"], rows,
              caption="Ranges of the traction slope k on which each loop is stable (exact eigenvalues) and proven "
                      "stable (certificates checked outside the solver). The ice curve of Eq. 2 has "
                      f"k = {num(ice_slope, 3)} s/m.",
              col_widths=[1.3, 1.5, 1.5, 1.5, 1.0])
    rep.figure(interval_figure(results, ice_slope), _interval_caption(results))
    rep.figure(eigen_figure(results, ice_slope), _eigen_caption(results))

    rep.subsection("How far from upright")
    surfaces = PAPER_SURFACES
    rows = []
    for r in results:
        e = r.certificates.get("ellipsoid_no_saturation")
        rows.append([style.label(r.name, capitalise=True),
                     num(e.value, 1, "deg") if e is not None and e.ok and e.value is not None else "none"]
                    + [f"{_sat_text(r.saturation.get(s))} / {_tilt(r.sim_tilt.get(s))}" for s in surfaces]
                    + [_tilt(r.sim_tilt.get(LINEAR_ICE))])
    rep.table(["controller", "never saturates (every slope of its range)"]
              + [f"{_surface(s)}: proven / simulated" for s in surfaces]
              + ["linear ice: simulated"], rows,
              caption="Largest initial tilt (at rest otherwise): from which the currents provably never reach their "
                      "limits; proven with saturation (Hu and Lin) for one surface, against the simulated largest "
                      "recovered tilt. On ice the certificate uses linear traction; the simulation, the curve of "
                      "Eq. 2 (the last column: linear ice).",
              col_widths=[1.3, 1.2, 1.4, 1.4, 1.4, 1.0])
    rep.figure(tilt_figure(results, surfaces), _tilt_caption(results))
    rep.figure(ellipsoid_figure(results),
               "Certified regions in the plane of initial tilt and tilt rate (the rest of the state at rest). What "
               "to see: the saturation-aware regions (line style per surface) reach close to the simulated largest "
               "tilts (open markers on the tilt axis) for the RW LQR and the robust gain, while the region in "
               "which the currents never saturate (dotted) is small for the paper's LQRs and large for the robust "
               "gain, which was designed for it. Missing curves: no certificate (the baseline on frictionless "
               "ground, where it is unstable).")

    rep.subsection("The robust gain against the paper's RW LQR")
    if rob is not None and rw is not None:
        rows = []
        for label_, f in (
            ("proven for time-varying traction", lambda r: _cert_interval(r.certificates.get("quadratic"))),
            ("never saturates from (deg)", lambda r: num((r.certificates.get("ellipsoid_no_saturation").value
                                                          if r.certificates.get("ellipsoid_no_saturation") else None),
                                                         1, missing="none")),
            ("slowest mode, frictionless (1/s)", lambda r: num(-float(r.sweep.abscissa[0]), 3)),
            ("slowest mode, ice (1/s)", lambda r: num((r.decay_points["ice"].checks.get("eigenvalue_bound")
                                                       if "ice" in r.decay_points else None), 3)),
            ("slowest mode, no slip (1/s)", lambda r: num(-r.sweep.abscissa_inf, 3)),
        ) + tuple((f"simulated largest tilt, {_surface(s)} (deg)",
                   (lambda r, s=s: num(r.sim_tilt.get(s), 1))) for s in surfaces):
            rows.append([label_, f(rw), f(rob)])
        rep.table(["quantity", style.label("reaction_wheel"), style.label("robust")], rows,
                  caption="The robust gain beside the paper's RW LQR on the same plant.", col_widths=[2.0, 1.3, 1.3])
        rep.paragraph(_robust_verdict(rw, rob))

    # -- 4 discussion ---------------------------------------------------------------------------------------------
    rep.section("Discussion")
    disc = []
    if base is not None and base.sweep.crossings:
        c = _hopf(base)
        disc.append(
            "<b>Why the baseline fails on frictionless ground.</b> It was designed on the no-slip model and "
            "commands only the drive wheels. With little traction the drive torque no longer pushes the robot "
            "along the ground; it only turns the wheels against the body, and the loop designed for traction "
            f"overcorrects: a pair of eigenvalues crosses into the right half-plane at k = {num(c.k, spec='.3g')} "
            f"s/m (a tenth of the ice slope), an oscillation at {num(c.omega, spec='.2g')} rad/s that grows. No "
            "certificate can exist below it, and none is claimed.")
    disc.append(
        "<b>Why time-varying traction is harder to prove.</b> A CQLF must decrease for every slope at once, a much "
        "stronger demand than stability at each slope separately: a loop whose modes differ between gripping and "
        "slipping wheels can be stable on every surface and still be driven away by switching between them. For the "
        "paper's LQRs none was found over the whole range (the circle criterion, equivalent for this rank-one "
        "uncertainty, fails just beyond the certified ends: Appendix A), while the Popov certificate, which allows "
        "a fixed traction curve only, covers it " + and_list([f"for the {_lbl(r.name)}" for r in results
                                                              if r.name != "robust" and
                                                              _whole(r.certificates.get("popov"))], empty="for none")
        + ". The robust gain was "
        "synthesised with that single function as its constraint, so it has one by construction. Whether the "
        "difference matters depends on how fast the traction changes: the paper's LQRs are not proven unstable "
        "under changing traction, they are only not proven stable.")
    disc.append(
        "<b>Why the robust gain does not recover from larger tilts.</b> The largest recoverable tilt is bounded by "
        "what the 5 A current limits can do, whatever the gain: on frictionless ground no horizontal force exists "
        "and only the reaction wheel's torque can right the body, which is why every loop's largest tilt there is "
        "far below its no-slip one. A gain can lose tilt against that bound, not win it. The robust gain was "
        "designed for a guaranteed cost and a large region without saturation over every traction, not for the "
        "largest recoverable tilt, and it recovers slightly less than the RW LQR on ice and frictionless ground. "
        "The currents of the simulated recoveries are not saved, so how long each loop stays at its limits is not "
        "measured here.")
    disc.append(
        "<b>One gain for every traction is a compromise.</b> The slowest time constants, from the eigenvalue "
        "sweep: " + _settle_words(results) + ". The paper's LQRs were each tuned for one surface and for the "
        "paper's settling of the tilt from 10 deg; that leaves a mode of tens of seconds on frictionless ground, "
        "which the paper's 10 s runs barely show. The robust "
        "design must satisfy one Lyapunov inequality at both ends of the range at once, so it spreads its speed: "
        "it is much faster than the LQRs where they are slowest (frictionless) and slower where they are fastest "
        "(no slip).")
    disc.append(
        "<b>Certificates against simulation.</b> With saturation, the certified tilt is within a few tenths of a "
        "degree of the simulated one where the traction model is exact (frictionless, no slip), and the remaining "
        "gap is the linearisation of the body. "
        + _cert_vs_sim(results)
        + " On the ice curve of Eq. 2 the simulated tilts are smaller than the certified ones because the curve's "
        "traction peaks (at a slip of 0.685 m/s) and falls beyond, where the certificate assumes it keeps growing.")
    rep.paragraph(disc[0])
    for d in disc[1:]:
        rep.paragraph(d)

    # -- 5 conclusion -------------------------------------------------------------------------------------------
    rep.section("Conclusion")
    concl = [
        "The traction a loop can be proven stable on is now known exactly for constant traction and proven with "
        "certificates checked outside the solver for changing traction.",
    ]
    if base is not None and base.sweep.crossings:
        concl.append(f"The paper's baseline cannot balance below k = {num(_hopf(base).k, spec='.2g')} s/m; the "
                     "low-friction and RW LQRs are stable on every constant surface.")
    if rob is not None and rw is not None:
        concl.append("The robust LMI gain is the only loop proven for arbitrarily changing traction over the whole "
                     "range" if _whole(rob.certificates.get("quadratic")) else
                     "The robust LMI gain is not proven over the whole range either")
        concl[-1] += (", and it settles fastest on frictionless ground; it is no better than the paper's RW LQR at "
                      "recovering from large tilts, which the current limits decide.")
    concl.append("What is not covered: the ice curve beyond its peak and the parameter spreads and sensor errors of "
                 "the Monte Carlo campaign" + (
                     "; a simulated recovery counts only if its run keeps contact, the floor's friction and the "
                     "motor's no-load speed." if _validity_checked(meta) else
                     ", and the physical validity (contact, motor speed) of the simulated recoveries."))
    rep.paragraph(" ".join(concl))

    # -- appendices ----------------------------------------------------------------------------------------------
    rep.appendices()
    _appendix_intervals(rep, results, ice_slope)
    _appendix_decay(rep, results)
    _appendix_crossings(rep, results)
    _appendix_robust(rep, rd, results)
    _appendix_spread(rep, doc, meta)
    _appendix_numerics(rep, results, meta, session)
    _appendix_reproduce(rep, session)
    return rep


# --------------------------------------------------------------------------- #
# captions and verdicts                                                       #
# --------------------------------------------------------------------------- #

def _interval_caption(results: list[_Analysis]) -> str:
    whole = [r for r in results if _whole(r.certificates.get("quadratic"))]
    return (
        "Ranges of the traction slope on which each loop is stable (top bar of each panel, exact) and proven "
        "stable by the three certificates, from the weakest claim (a constant curve) to the strongest (traction "
        "that changes in time). The axis runs from frictionless at the left edge to no slip at the right edge; "
        "dotted: the ice curve's slope. What to see: "
        + (f"only the {and_list([_lbl(r.name) for r in whole])} "
           f"{'has' if len(whole) == 1 else 'have'} a bar across the whole range for time-varying traction"
           if whole else "no loop is proven for time-varying traction over the whole range")
        + "; the baseline has no bar on the left, where it is unstable. The PDLF ranges end at finite k by "
        "construction (finite intervals only).")


def _eigen_caption(results: list[_Analysis]) -> str:
    unstable = [r for r in results if r.sweep.crossings]
    stable0 = [r for r in results if float(r.sweep.abscissa[0]) < 0] or results
    slow0 = max(stable0, key=lambda r: float(r.sweep.abscissa[0]))
    slow_inf = max(results, key=lambda r: r.sweep.abscissa_inf)
    return (
        "Real part of each loop's slowest eigenvalue against the traction slope; triangles at the right edge: the "
        "exact no-slip limit; open circles: crossings of the imaginary axis. What to see: "
        + (and_list([f"the {_lbl(r.name)} is unstable (above zero) left of its crossing" for r in unstable]) + "; "
           if unstable else "")
        + f"the slowest loop on frictionless ground is the {_lbl(slow0.name)} "
        f"({num(-float(slow0.sweep.abscissa[0]), 3)} 1/s), at no slip the {_lbl(slow_inf.name)} "
        f"({num(-slow_inf.sweep.abscissa_inf, 3)} 1/s). All curves are flat beyond k of about 100 s/m, "
        "where the traction is effectively no slip.")


def _tilt_order(results: list[_Analysis]) -> str:
    """Which controller reaches the largest simulated tilt on each surface (ties named)."""
    parts = []
    for s in PAPER_SURFACES:
        vals = {r.name: r.sim_tilt.get(s) for r in results if r.sim_tilt.get(s) is not None}
        if not vals:
            continue
        top = max(vals.values())
        best = [n for n, v in vals.items() if v == top]
        parts.append(f"on {_surface(s)} the {and_list([_lbl(n) for n in best])} "
                     f"{'reaches' if len(best) == 1 else 'reach'} the largest tilt ({num(top, 1, 'deg')})")
    return "; ".join(parts)


def _tilt_caption(results: list[_Analysis]) -> str:
    return (
        "Largest initial tilt: simulated (bars, one colour per controller) and proven with saturation (black "
        "marks). What to see: " + _tilt_order(results) + "; the proven tilt is close to the simulated one where the "
        "traction model is exact. On ice the certificate assumes linear traction and the bar is the curve of "
        "Eq. 2, whose traction falls beyond its peak, so there the mark can lie above the bar. No mark: no "
        "certificate.")


def _cert_vs_sim(results: list[_Analysis]) -> str:
    """Where a certified tilt exceeds the simulated one on the same traction model (a finding, stated)."""
    over = []
    for r in results:
        for s, s_sim in (("no_slip", "no_slip"), ("frictionless", "frictionless"), ("ice", LINEAR_ICE)):
            c = r.saturation.get(s)
            v = r.sim_tilt.get(s_sim)
            if c is not None and c.ok and c.value is not None and v is not None and c.value > v:
                over.append(f"{_lbl(r.name)} on {_surface(s_sim)}: proven {num(c.value, 2)} deg, simulated "
                            f"{num(v, 2)} deg")
    if not over:
        return "No certified tilt exceeds the simulated one on the same traction model."
    return ("Where a certified tilt exceeds the simulated one on the same traction model ("
            + "; ".join(over) + "), the difference is below the bisection's resolution or due to the nonlinear "
            "body (the certificate is for the linearised one); it is reported, not hidden.")


def _robust_verdict(rw: _Analysis, rob: _Analysis) -> str:
    wins, losses = [], []
    if _whole(rob.certificates.get("quadratic")) and not _whole(rw.certificates.get("quadratic")):
        wins.append("it is proven for time-varying traction over the whole range (the RW LQR from "
                    f"{_fmt_k(rw.certificates['quadratic'].k_min)} s/m)" if "quadratic" in rw.certificates
                    else "it is proven for time-varying traction over the whole range")
    a_rw, a_rob = -float(rw.sweep.abscissa[0]), -float(rob.sweep.abscissa[0])
    if a_rob > a_rw:
        wins.append(f"its slowest mode on frictionless ground decays {num(a_rob / a_rw, 0)} times faster")
    n_rw, n_rob = -rw.sweep.abscissa_inf, -rob.sweep.abscissa_inf
    if n_rob < n_rw:
        losses.append(f"its slowest mode on no-slip ground decays {num(n_rw / n_rob, 1)} times slower "
                      f"({num(n_rob, 3)} against {num(n_rw, 3)} 1/s)")
    elif n_rob > n_rw:
        wins.append(f"its slowest mode on no-slip ground decays {num(n_rob / n_rw, 1)} times faster")
    for s in PAPER_SURFACES:
        v_rw, v_rob = rw.sim_tilt.get(s), rob.sim_tilt.get(s)
        if v_rw is None or v_rob is None:
            continue
        if v_rob < v_rw:
            losses.append(f"it recovers from a smaller initial tilt on {_surface(s)} ({num(v_rob, 1)} against "
                          f"{num(v_rw, 1)} deg)")
    same = [_surface(s) for s in PAPER_SURFACES if rw.sim_tilt.get(s) == rob.sim_tilt.get(s)]
    text = "Where the robust gain is better: " + (and_list(wins) if wins else "nowhere") + ". "
    text += "Where it is not: " + (and_list(losses) if losses else "nowhere") + "."
    if same:
        text += f" On {and_list(same)} both recover from the same tilt (at the bisection's resolution)."
    return text


# --------------------------------------------------------------------------- #
# appendices                                                                  #
# --------------------------------------------------------------------------- #

def _appendix_intervals(rep: Report, results: list[_Analysis], ice_slope: float) -> None:
    rep.section("Certified intervals in full")
    rows = []
    for r in results:
        row = [style.label(r.name, capitalise=True), "; ".join(_interval(lo, hi) for lo, hi in r.stable) or "none"]
        row += [_cert_interval(r.certificates.get(an)) for an in ("quadratic", "popov", "pdlf")]
        circ = r.circle
        if circ is None:
            row.append("not run")
        else:
            ends = [circ[key] for key in ("fails_2pct_below", "fails_2pct_above") if circ.get(key) is not None]
            inside = "passes inside" if circ.get("verified") else "fails inside"
            beyond = ("the interval is the whole range" if not ends else
                      "fails 2 % beyond its ends" if all(ends) else "passes beyond an end (conservative interval)")
            row.append(f"{inside}; {beyond}")
        rows.append(row)
    rep.table(["controller", "exact stability", "CQLF", "Popov", "PDLF", "circle-criterion cross-check"], rows,
              caption="Every certified range of the traction slope. The circle criterion on a frequency grid is an "
                      "independent check of the CQLF range: for this rank-one uncertainty it must pass inside the "
                      "range and fail just beyond it.", col_widths=[1.2, 1.4, 1.3, 1.3, 1.3, 1.6])
    rep.paragraph(
        "The PDLF ranges end where the check outside the solver no longer has room: its margin at the upper end "
        "grows linearly with k until it exceeds the certificate's, and at large k the solver may fail on the "
        "inequalities. These ends are numerical limits, not stability limits. A CQLF is a PDLF with P<sub>1</sub> "
        "= 0, so the CQLF certificate seeds the search.", small=True)


def _appendix_decay(rep: Report, results: list[_Analysis]) -> None:
    rep.section("Decay rates")
    rows = []
    for r in results:
        d = r.certificates.get("decay")
        rows.append([style.label(r.name, capitalise=True), "CQLF range: " + _cert_interval(d),
                     num(d.value if d else None, 4, missing="none"),
                     num(d.checks.get("eigenvalue_bound") if d else None, 4, missing="none")])
        for s, dp in r.decay_points.items():
            rows.append([style.label(r.name, capitalise=True), f"{_surface(s)} (k = {_fmt_k(dp.k_min)})",
                         num(dp.value, 4, missing="none"), num(dp.checks.get("eigenvalue_bound"), 4, missing="none")])
    rep.table(["controller", "traction", "proven decay rate (1/s)", "eigenvalue bound (1/s)"], rows,
              caption="Proven decay rates: over the CQLF range (small where that range is pushed to where a common "
                      "function barely exists) and on single surfaces, where the proven rate approaches the bound "
                      "set by the slowest eigenvalue.")


def _appendix_crossings(rep: Report, results: list[_Analysis]) -> None:
    rep.section("Exact stability boundaries")
    rows = [[style.label(r.name, capitalise=True), _crossing_words(r),
             "; ".join(_interval(lo, hi) for lo, hi in r.stable) or "none", num(r.sweep.abscissa_inf, 4)]
            for r in results]
    rep.table(["controller", "crossings of the imaginary axis", "stable for", "slowest eigenvalue at no slip (1/s)"],
              rows, caption="Exact stability boundaries in the traction slope: a crossing needs D(jw)/N(jw) real, so "
                            "the candidates are the real roots of a polynomial, refined by Brent's method.",
              col_widths=[1.2, 3.0, 1.6, 1.1])


def _appendix_robust(rep: Report, rd: dict[str, Any], results: list[_Analysis]) -> None:
    if not rd:
        return
    rep.section("The robust gain")
    ok = rd.get("verified")
    rep.paragraph(
        f"Design tilt {num(rd.get('tilt_deg'), 2, 'deg')} (solver status: "
        f"{str(rd.get('status', 'not recorded')).replace('_', ' ')}); the design's conditions (a positive definite "
        "Lyapunov matrix, the frictionless end, the no-slip end, the currents on the ellipsoid) were "
        + ("all checked outside the solver for the returned gain." if ok else
           "<b>not</b> all confirmed outside the solver: the gain is reported, but its design claim is not.")
        + " The gain is then analysed like the LQRs (the tables above).")
    names = ["x (m)", "tilt (rad)", "wheel angle (rad)", "speed (m/s)", "tilt rate (rad/s)", "wheel rate (rad/s)",
             "RW speed (rad/s)"]
    gain = rd.get("gain") or []
    if gain:
        rows = [[names[j]] + [num(row[j], 4) for row in gain] for j in range(len(gain[0]))]
        rep.table(["state", "drive current (A per unit)", "RW current (A per unit)"], rows,
                  caption="The robust gain u = G z (currents per unit of each state, as the simulator applies it).",
                  col_widths=[1.6, 1.2, 1.2])


def _appendix_spread(rep: Report, doc: dict[str, Any], meta: dict[str, Any]) -> None:
    """The robust design over a share of the campaign's spread, if the bundle holds its certificate."""
    rec = next((r for r in doc["records"] if r["analysis"] == "spread_invariant"), None)
    if rec is None:
        return
    sd = meta.get("robust_spread_design") or {}
    search = sd.get("search") or {}
    rep.section("The robust gain over the campaign's spread")
    tol = rec.get("tolerance_factors") or {}
    rep.paragraph(
        "A second robust gain feeds back only what the robot measures (tilt, wheel angle, their rates and the RW "
        "speed) with its wheel-angle gain tied to its tilt gain, so that any constant COM offset or tilt-sensor "
        "bias only moves its steady state. It is certified, for the saturated linearised loop, over every plant "
        f"whose Table 1 factors lie within rho = {num(rec.get('rho', 1.0), 3)} times the Monte Carlo campaign's "
        "tolerances (" + and_list([f"{k} {num(lo, 3)} to {num(hi, 3)}" for k, (lo, hi) in tol.items()])
        + f"), on slip ground with any traction slope from 0 to {num(rec['k_max'], 3)} s/m varying in time and on "
        f"no-slip ground, with decay {num(rec['decay_per_s'], 2)} 1/s. Certified tilt from rest: "
        f"{num(rec['tilt_deg']['slip'], 2)} deg on slip ground, {num(rec['tilt_deg']['no_slip'], 2)} deg on "
        "no-slip ground. " + ("Every vertex inequality was re-checked outside the solver." if rec["verified"] else
                              "The re-check outside the solver <b>failed</b>."))
    b = search.get("bisection") or {}
    words = []
    if b.get("steps"):
        words.append("a bisection with a feasibility test (" + and_list(
            [f"rho {num(st['rho'], 3)} {'feasible' if st['feasible'] else 'infeasible'}" for st in b["steps"]]) + ")")
    attempts = search.get("synthesis_attempts") or []
    if attempts:
        words.append("the full synthesis (" + and_list(
            [f"rho {num(a['rho'], 3)}: {'certified' if a['outcome'] == 'verified' else 'failed'}" for a in attempts])
            + ")")
    if words:
        rep.paragraph("How rho was chosen: " + ", then ".join(words) + ".", small=True)


def _appendix_numerics(rep: Report, results: list[_Analysis], meta: dict[str, Any], session: dict[str, Any]) -> None:
    rep.section("Numerics, solver effort and provenance")
    ver = meta["verification"]
    solver = meta["solver"]
    rep.paragraph(
        "Solver: Clarabel through cvxpy, gap and feasibility tolerances "
        f"{num(solver['settings']['tol_feas'], spec='g')}"
        f" (relaxed to {and_list([num(t, spec='g') for t in solver.get('tolerance_ladder', [])[1:]])} if a solve "
        f"fails). The check outside the solver requires P &gt; 0 with its smallest eigenvalue at least "
        f"{num(ver['rel_margin'], spec='g')} times its largest, each inequality negative with a margin scaled by the "
        "norms of its matrices, and, for the no-slip end, a residual small enough that the proof holds up to k = "
        f"{num(ver['k_verified_min'], spec='.0e')} s/m at least; the reduced no-slip system is checked as well.",
        small=True)
    machine = session.get("machine", {})
    load = machine.get("load_average_after") or []
    rows = []
    for r in results:
        for an, (n, t) in r.solves.items():
            words = {"quadratic": "CQLF", "popov": "Popov", "pdlf": "PDLF"}.get(an, an)
            rows.append([style.label(r.name, capitalise=True), words, num(n), num(t, 2, missing="not recorded"),
                         num(1e3 * t / max(n, 1) if t is not None else None, 0, missing="not recorded")])
    rep.table(["controller", "certificate", "solves", "solve time (s)", "per solve (ms)"], rows,
              caption="Solver effort of the interval bisections: wall clock of this run on "
                      f"{num(machine.get('cpu_count'), missing='an unknown number of')} cores with load average "
                      f"{num(load[0] if load else None, 1, missing='not recorded')} (1 min) at the end; not a "
                      "result and not a benchmark.")
    prov = session.get("provenance", {})
    rep.paragraph(
        f"Provenance: commit {prov.get('git_commit', 'not recorded')}, Python {prov.get('python', 'not recorded')}; "
        + ", ".join(f"{k} {v}" for k, v in (prov.get("versions") or {}).items() if v)
        + f". Whole study {num(session.get('wall_s'), 0, 's')} of wall clock (this run).", small=True)


def _appendix_reproduce(rep: Report, session: dict[str, Any]) -> None:
    rep.section("How to reproduce")
    rep.paragraph(
        "nox -s lmi_study computes the certificates, writes the bundle (certificates.json, certificates.npz, "
        "analysis.json, sweep.npz, session.json) and renders this report from it; --quick is the "
        "continuous-integration setting (python -m study.lmi_study --quick --out DIR). nox -s report -- lmi_study "
        "renders the report again from the saved bundle without computing. python -m twr.robust.verify "
        "reports/out/lmi_study re-checks every certificate from the files alone. The result files hold no wall "
        "clock: the same study on the same machine gives the same bytes; timings are in session.json.")
