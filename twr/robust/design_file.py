r"""The stored robust design over the spread (controller ``robust_spread``): writing it, reading it, re-checking it.

The synthesis (:mod:`twr.robust.spread_design`) and the search for the largest
certifiable share ``rho`` of the campaign's spread (:mod:`twr.robust.spread_scale`)
take many minutes, so their result for Table 1's plant under the main reading is
stored in ``twr/data/robust_design.json``, written by
``python -m twr.robust.design_file --write`` (plain JSON: ``rho``, the plant, the
scaled tolerances, the traction sector, the polytope, the gain, the certificate's
matrices, the settings, the synthesis history and the record of the ``rho``
search; the git commit that made it; no wall-clock figure).

:func:`read_design` re-checks a stored design completely: the tolerances must be
the campaign's scaled by the recorded ``rho``, the polytope is rebuilt from the
plant and those tolerances and compared with the stored one, and every vertex
inequality of the certificate is checked in NumPy
(:func:`twr.robust.spread_certificate.verify_spread`); anything else is a
:class:`DesignFileError` naming the problem.  ``python -m twr.robust.verify``
runs it (exit 0 when the design holds, 2 on an unreadable or tampered file).

A campaign worker only needs the gain: :func:`stored_gain` reads it without
rebuilding the polytope and never starts a synthesis (no stored design for the
plant is an error naming the command that writes one); the session that runs the
campaign re-checks the certificate once, where it classifies the draws.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict, fields
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from twr.controller import LinearStateFeedback
from twr.params import PlantParams
from twr.robust.polytope import PrimitiveBox, plant_gain, primitive_box
from twr.robust.spread_certificate import SpreadCertificate, verify_spread
from twr.robust.spread_design import DesignSettings, SpreadDesign, synthesise
from twr.tolerances import PLANT_FACTORS, scaled

__all__ = ["DATA_FILE", "DesignFileError", "design_path", "write_design", "read_design", "stored_design",
           "stored_gain", "robust_controller_factory", "POLYTOPE_RTOL", "main"]

log = logging.getLogger(__name__)

DATA_FILE = "data/robust_design.json"
"""The stored design, relative to the ``twr`` package."""
MATRICES = ("K", "P_slip", "gamma", "H_slip", "P_no_slip", "H_no_slip")
POLYTOPE = ("factor_ranges", "slip_ranges", "no_slip_ranges", "no_slip_halfspaces", "no_slip_vertices")
POLYTOPE_RTOL = 1e-4
"""The stored polytope must cover the rebuilt one to this (relative to each array's largest entry).  The support
search (L-BFGS-B from sampled starts, then a hull) is deterministic on one machine, but another BLAS or SIMD kernel
moves its optima and changes which near-coplanar facets the hull keeps, so the two are compared by what the
certificate needs, not entry by entry (:func:`_covers`).  L-BFGS-B stops at a projected gradient of 1e-5 (SciPy's
default), which fixes each support to about that relative accuracy; the tolerance is ten times it.  Measured with
another OpenBLAS kernel and NumPy's baseline SIMD (``nox -s tests_other_numerics``): the rebuilt polytope has 2219
vertices against the stored 2197, the farthest 4.1e-5 outside the stored hull (largest entry 11.2)."""
TOLERANCE_RTOL = 1e-12
"""The stored tolerance factors must be the campaign's scaled by ``rho`` to rounding."""
TILT_RTOL = 1e-9


class DesignFileError(ValueError):
    """A stored design that cannot be read or does not re-check (the message names the problem)."""


def design_path() -> Path:
    """Where the stored design lives (``twr/data/robust_design.json`` of the imported package)."""
    return Path(str(resources.files("twr").joinpath(DATA_FILE)))


def _plant_record(p: PlantParams) -> dict[str, Any]:
    return {f.name: getattr(p, f.name) for f in fields(p)}


def _factor_ranges(rho: float) -> dict[str, list[float]]:
    return {t.name: [1.0 + t.low, 1.0 + t.high] for t in scaled(rho)}


def write_design(design: SpreadDesign, path: Path, provenance: dict[str, Any] | None = None) -> None:
    """Write ``design`` as the stored design (plain JSON, no wall-clock figure)."""
    cert = design.certificate
    doc = {
        "note": "written by python -m twr.robust.design_file --write; re-checked by python -m twr.robust.verify "
                "(the polytope rebuilt from the plant and rho, every vertex inequality in NumPy)",
        "provenance": provenance or {},
        "rho": cert.rho,
        "settings": asdict(design.settings),
        "plant": _plant_record(cert.plant),
        "tolerances": {k: list(v) for k, v in cert.box.factors.items()},
        "k_max": cert.k_max,
        "tilt_deg": {g: cert.tilt_deg(g) for g in ("slip", "no_slip")},
        "history": design.history,
        "search": design.search,
        "polytope": {k: np.asarray(v, float).tolist() for k, v in cert.box.arrays().items() if k in POLYTOPE},
        "matrices": {k: np.asarray(v, float).tolist() for k, v in cert.arrays().items() if k in MATRICES},
    }
    text = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    Path(path).write_text(text, encoding="utf-8")


def _load(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise DesignFileError(f"no stored robust design at {path} (python -m twr.robust.design_file --write "
                              "writes one)") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DesignFileError(f"cannot read the stored robust design {path}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(doc, dict):
        raise DesignFileError(f"the stored robust design {path} is not a JSON object")
    missing = [k for k in ("rho", "plant", "tolerances", "k_max", "settings", "polytope", "matrices", "tilt_deg")
               if k not in doc]
    if missing:
        raise DesignFileError(f"the stored robust design {path} lacks {', '.join(missing)}")
    return doc


def _plant(doc: dict[str, Any], path: Path) -> PlantParams:
    try:
        return PlantParams(**doc["plant"])
    except (TypeError, ValueError) as exc:
        raise DesignFileError(f"the plant of the stored robust design {path} is not a plant: {exc}") from exc


def _covers(stored: dict[str, np.ndarray], rebuilt: dict[str, np.ndarray]) -> str | None:
    """Why the stored polytope does not cover the rebuilt one (``None``: it does), to :data:`POLYTOPE_RTOL`.

    What the certificate's soundness needs: the factor ranges are the rebuilt ones; every primitive range holds
    the rebuilt range; the hull of the stored no-slip vertices (where the vertex inequalities are checked) holds
    every rebuilt vertex; the stored halfspaces hold every stored and rebuilt vertex and each is tight at some
    stored vertex (none loosened beyond the vertices).
    """
    from scipy.spatial import ConvexHull

    def tol(a: np.ndarray) -> float:
        return POLYTOPE_RTOL * max(float(np.abs(a).max()), 1e-300)

    fr, fb = stored["factor_ranges"], rebuilt["factor_ranges"]
    if fr.shape != fb.shape or not np.allclose(fr, fb, rtol=0.0, atol=tol(fb)):
        return "factor_ranges differ"
    for key in ("slip_ranges", "no_slip_ranges"):
        a, b = stored[key], rebuilt[key]
        if a.shape != b.shape or np.any(a[:, 0] > b[:, 0] + tol(b)) or np.any(a[:, 1] < b[:, 1] - tol(b)):
            return f"{key} narrower"
    v_stored, v_new = stored["no_slip_vertices"], rebuilt["no_slip_vertices"]
    if v_stored.ndim != 2 or v_stored.shape[1] != v_new.shape[1]:
        return "no_slip_vertices malformed"
    t = tol(v_new)
    try:
        # rows [a, c]: a . x + c <= 0 inside, |a| = 1; joggled ("QJ", points moved by about 1e-11 relative, far
        # below the tolerance) so that near-coplanar facets cannot end the hull in a qhull topology error
        eq = ConvexHull(v_stored, qhull_options="QJ").equations
    except Exception as exc:  # noqa: BLE001 (qhull's errors name no common type)
        return f"no hull of the stored vertices: {exc}"
    if np.any(v_new @ eq[:, :-1].T + eq[:, -1] > t):
        return "a rebuilt vertex lies outside the hull of the stored vertices"
    h = stored["no_slip_halfspaces"]
    if h.ndim != 2 or h.shape[1] != v_new.shape[1] + 1:
        return "no_slip_halfspaces malformed"
    nu, rhs = h[:, :-1], h[:, -1]
    scale = np.maximum(np.linalg.norm(nu, axis=1), 1e-300)
    slack = (rhs[:, None] - nu @ v_stored.T) / scale[:, None]  # per halfspace and stored vertex
    slack_new = (rhs[:, None] - nu @ v_new.T) / scale[:, None]
    if np.any(slack < -t) or np.any(slack_new < -t):
        return "a vertex lies outside the stored halfspaces"
    if np.any(slack.min(axis=1) > t):
        return "a stored halfspace is tight at no stored vertex"
    return None


def read_design(path: Path | None = None, rebuild: bool = True) -> SpreadDesign:
    """The stored design, re-checked completely (module docstring).

    ``rebuild=False`` takes the stored polytope as built (the rebuild, a support search over the tolerance box, takes
    minutes) and still checks every vertex inequality on it: what a campaign needs; ``python -m twr.robust.verify``
    and the tests rebuild it.

    Raises
    ------
    DesignFileError
        The file is missing or unreadable, or any check fails (the message names which).
    """
    path = design_path() if path is None else Path(path)
    doc = _load(path)
    p = _plant(doc, path)
    try:
        rho = float(doc["rho"])
        tol = scaled(rho)
    except (TypeError, ValueError) as exc:
        raise DesignFileError(f"the stored robust design {path}: rho {doc['rho']!r}: {exc}") from exc
    want = _factor_ranges(rho)
    got = doc["tolerances"]
    if not isinstance(got, dict) or set(got) != set(PLANT_FACTORS) or not all(
            np.allclose(np.asarray(got[k], float), want[k], rtol=TOLERANCE_RTOL, atol=0.0) for k in PLANT_FACTORS):
        raise DesignFileError(f"the stored robust design {path}: its tolerances are not the campaign's scaled by "
                              f"rho = {rho:g}")
    try:
        s = doc["settings"]
        settings = DesignSettings(**{**s, "scale": tuple(s["scale"])})
        m = {k: np.asarray(doc["matrices"][k], float) for k in MATRICES}
        stored_poly = {k: np.asarray(doc["polytope"][k], float) for k in POLYTOPE}
        k_max = float(doc["k_max"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignFileError(f"the stored robust design {path} is incomplete: {type(exc).__name__}: {exc}") from exc
    if rebuild:
        box = primitive_box(p, tol)
        rebuilt = box.arrays()
        problem = _covers(stored_poly, rebuilt)
        if problem:
            raise DesignFileError(f"the stored robust design {path}: its polytope does not cover the one rebuilt "
                                  f"from its plant and rho = {rho:g} ({problem})")
    else:
        if not np.allclose(stored_poly["factor_ranges"], np.array([want[k] for k in PLANT_FACTORS]),
                           rtol=TOLERANCE_RTOL, atol=0.0):
            raise DesignFileError(f"the stored robust design {path}: its polytope was built on other tolerances")
        box = PrimitiveBox.from_arrays(p, {**stored_poly, "no_slip_corner_hull": np.zeros((0, 5))})
    try:
        cert = SpreadCertificate(box=box, k_max=k_max, c=settings.c, alpha=settings.alpha, K=m["K"],
                                 P_slip=m["P_slip"], gamma=float(m["gamma"]), H_slip=m["H_slip"],
                                 P_no_slip=m["P_no_slip"], H_no_slip=m["H_no_slip"], rho=rho)
        chk = verify_spread(cert)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignFileError(f"the stored robust design {path} cannot be re-checked: {exc}") from exc
    if not chk.ok:
        raise DesignFileError(f"the stored robust design {path} does not re-verify: {', '.join(chk.failures[:4])}")
    for g in ("slip", "no_slip"):
        claimed = doc["tilt_deg"].get(g) if isinstance(doc["tilt_deg"], dict) else None
        if claimed is None or not math.isclose(float(claimed), cert.tilt_deg(g), rel_tol=TILT_RTOL):
            raise DesignFileError(f"the stored robust design {path}: its recorded {g} tilt differs from its set's")
    history = {k: list(v) for k, v in (doc.get("history") or {}).items()}
    return SpreadDesign(cert, settings, history, True, chk.checks, None, doc.get("search") or {})


@lru_cache(maxsize=4)
def stored_design(p: PlantParams, rebuild: bool = True) -> SpreadDesign | None:
    """The stored design, re-checked (:func:`read_design`), if it was made for the nominal plant ``p``; ``None`` if
    there is none for it.

    Raises
    ------
    DesignFileError
        A stored design for ``p`` that does not re-check.
    """
    try:
        doc = _load(design_path())
    except DesignFileError:
        if not design_path().exists():
            return None
        raise
    if doc["plant"] != _plant_record(p):
        return None
    return read_design(rebuild=rebuild)


@lru_cache(maxsize=2)
def stored_gain(p: PlantParams) -> np.ndarray:
    """The stored design's ``(2, 7)`` plant-state gain for the nominal plant ``p`` (not re-checked: a worker's
    read; never a synthesis).

    Raises
    ------
    DesignFileError
        No stored design, or one made for another plant.
    """
    doc = _load(design_path())
    if doc["plant"] != _plant_record(p):
        raise DesignFileError("the stored robust design was made for another plant; robust_spread exists only for "
                              "the main reading (python -m twr.robust.design_file --write)")
    K = np.asarray(doc["matrices"]["K"], float)
    if K.shape != (2, 5) or not np.all(np.isfinite(K)):
        raise DesignFileError(f"the stored robust design's gain has shape {K.shape} or is not finite")
    return plant_gain(K)


def robust_controller_factory(interpretation: str, plant: PlantParams) -> LinearStateFeedback:  # noqa: ARG001
    """A :data:`study.common.controllers.ControllerFactory`: ``robust_spread`` from the stored gain."""
    return LinearStateFeedback("robust_spread", stored_gain(plant))


def search_and_synthesise(p: PlantParams, rho: float | None, budget_s: float, factors: bool = True,
                          settings: DesignSettings | None = None, step: float = 0.9, rho_tol: float = 0.01,
                          rho_low: float = 0.05, rho_high: float = 1.0) -> SpreadDesign:
    """The largest ``rho`` by the cheap test (unless given), the per-factor test at ``rho = 1``, then the synthesis
    at that ``rho``, stepping down by the factor ``step`` while it fails and the time budget lasts.

    Raises
    ------
    RuntimeError
        No ``rho`` passes the cheap test, or the synthesis fails at every ``rho`` tried within the budget.
    """
    from twr.robust.spread_scale import factor_limits, largest_rho

    settings = settings or DesignSettings()
    start = time.perf_counter()
    search: dict[str, Any] = {"method": "bisection on rho with a feasibility test (twr.robust.spread_scale), then the "
                                        f"synthesis at the rho found, rho times {step:g} while it fails",
                              "size_iterations": settings.size_iterations}
    start_gain = None
    if rho is None:
        b = largest_rho(p, settings, low=rho_low, high=rho_high, tol=rho_tol)
        search["bisection"] = b.as_dict()
        if b.feasible_rho is None:
            raise RuntimeError(f"no rho down to {b.infeasible_rho:g} passes the cheap test: nothing to certify")
        rho, start_gain = b.feasible_rho, b.gain
    if factors:
        search["factor_alone_at_rho_1"] = factor_limits(p, 1.0, settings)
    attempts = []
    while True:
        try:
            d = synthesise(p, rho, settings=settings, start_gain=start_gain)
        except RuntimeError as exc:
            attempts.append({"rho": rho, "outcome": str(exc)})
            log.warning("synthesis at rho = %.4f failed: %s", rho, exc)
            if time.perf_counter() - start > budget_s:
                search["synthesis_attempts"] = attempts
                raise RuntimeError(f"the synthesis failed at every rho tried within {budget_s:.0f} s: "
                                   f"{attempts}") from exc
            rho, start_gain = round(step * rho, 6), None
            continue
        attempts.append({"rho": rho, "outcome": "verified" if d.verified else "not verified"})
        if d.verified:
            break
        rho, start_gain = round(step * rho, 6), None
    search["synthesis_attempts"] = attempts
    return SpreadDesign(d.certificate, d.settings, d.history, d.verified, d.checks, d.solve_time_s, search)


def main(argv: list[str] | None = None) -> int:
    """``python -m twr.robust.design_file [--write] [--rho R] [--budget-min M]``: find the largest certifiable
    ``rho``, synthesise there for the main reading, print and (``--write``) store the design."""
    import argparse
    import subprocess

    import cvxpy as cp

    from twr.interpretation import MAIN, resolve

    ap = argparse.ArgumentParser(prog="python -m twr.robust.design_file", description=main.__doc__)
    ap.add_argument("--write", action="store_true", help=f"store the result in twr/{DATA_FILE}")
    ap.add_argument("--out", type=Path, default=None, help="with --write: store it here instead")
    ap.add_argument("--rho", type=float, default=None, help="skip the bisection; synthesise at this rho")
    ap.add_argument("--no-factors", action="store_true", help="skip the per-factor test at rho = 1")
    ap.add_argument("--budget-min", type=float, default=60.0, help="stop stepping rho down after this (minutes)")
    ap.add_argument("--size-iterations", type=int, default=DesignSettings.size_iterations,
                    help="alternations of the size stage (the slow one)")
    ap.add_argument("--step", type=float, default=0.9, help="factor on rho after a failed synthesis")
    ap.add_argument("--rho-tol", type=float, default=0.01, help="width of the bisection's final bracket")
    ap.add_argument("--rho-low", type=float, default=0.05, help="smallest rho the bisection tries")
    ap.add_argument("--rho-high", type=float, default=1.0, help="largest rho the bisection tries (first)")
    ap.add_argument("--iterations", type=int, default=DesignSettings.iterations,
                    help="alternations of the decay stage (the feasibility test's budget)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    settings = DesignSettings(size_iterations=args.size_iterations, iterations=args.iterations)
    d = search_and_synthesise(resolve(MAIN), args.rho, 60.0 * args.budget_min, not args.no_factors, settings,
                              args.step, args.rho_tol, args.rho_low, args.rho_high)
    cert = d.certificate
    print(f"rho {cert.rho:g}: synthesis {d.solve_time_s:.1f} s, verified {d.verified}; tilt certified from rest: "
          f"{cert.tilt_deg('slip'):.2f} deg (slip), {cert.tilt_deg('no_slip'):.2f} deg (no-slip)")
    if args.write:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=False,
                                cwd=Path(__file__).parent).stdout.strip()
        out = args.out or design_path()
        write_design(d, out, {"git_commit": commit, "cvxpy": cp.__version__})
        print(f"written {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
