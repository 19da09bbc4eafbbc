"""Re-check saved LMI certificates from a bundle: ``python -m twr.robust.verify reports/out/lmi_study``.

Every certificate that ``certificates.json`` claims as verified is re-checked in
NumPy with its matrices from ``certificates.npz`` (margins of
:mod:`twr.robust.checks`, re-exported here), on the closed-loop family saved
beside it, after checking that this family is the closed loop of the saved
plant and gain.  Certificates of the traction schedule (``schedule_interval``,
``schedule_rate``: :mod:`twr.scheduled_certificate`) are re-checked on the saved
``schedule_family.<controller>`` after checking that it is the one rebuilt from
the saved plant and the two saved gains.  Certificates of the robust design over
the spread (``spread_invariant``: :mod:`twr.robust.spread_certificate`) are
re-checked at every vertex of the polytope rebuilt from the saved plant and the
saved tolerance factors, after checking that the saved polytope is that one and
that the certified gain is the controller's saved gain.  One line per
certificate; the exit status is 1 if any fails, 2 if a file of the bundle is
missing or unreadable.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twr.robust.checks import (
    K_VERIFIED_MIN,
    REL_MARGIN,
    Check,
    check_lyapunov,
    check_negative,
    check_no_slip_end,
    check_positive_definite,
)
from twr.robust.eigen import spectral_abscissa
from twr.robust.ellipsoid import verify_no_saturation, verify_saturation_aware
from twr.robust.pdlf import verify_pdlf
from twr.robust.popov import verify_popov
from twr.robust.quadratic import verify_quadratic
from twr.robust.uncertainty import TractionFamily, closed_loop_family
from twr.scheduled_certificate import ScheduleFamily, verify_interval, verify_rate

__all__ = ["REL_MARGIN", "K_VERIFIED_MIN", "Check", "check_positive_definite", "check_lyapunov", "check_negative",
           "check_no_slip_end", "Recheck", "recheck_record", "recheck_spread", "verify_bundle", "verify_design", "main"]


CERTIFICATES_JSON = "certificates.json"
CERTIFICATES_NPZ = "certificates.npz"
CERTIFICATE_ANALYSES = ("quadratic", "decay", "popov", "pdlf", "ellipsoid_no_saturation", "saturation_aware",
                        "schedule_interval", "schedule_rate", "spread_invariant")
"""Records of these analyses carry matrices that certify them."""
SCHEDULE_ANALYSES = ("schedule_interval", "schedule_rate")
"""Certificates of the traction schedule (:mod:`twr.scheduled_certificate`), checked on ``schedule_family.<name>``."""
SPREAD_ANALYSES = ("spread_invariant",)
"""Certificates over the campaign's spread (:mod:`twr.robust.spread_certificate`), checked on their rebuilt polytope."""
SPREAD_POLYTOPE = ("slip_ranges", "no_slip_ranges", "no_slip_halfspaces", "no_slip_vertices")
"""The saved arrays that describe the polytope (compared with the one rebuilt from the plant and the factors)."""
OTHER_ANALYSES = ("eigenvalues", "circle", "simulated_max_tilt")
"""Records without matrices: eigenvalue intervals are re-checked on a grid, the other two are not certificates."""
FAMILY_RTOL = 1e-8
"""Relative tolerance between a saved closed-loop family and the one rebuilt from the saved plant and gain."""
EIGEN_GRID = 25
"""Interior points per saved Hurwitz interval at which the spectral abscissa is re-checked."""
TILT_RTOL = 1e-6
"""Relative tolerance between a recorded certified tilt and the one recomputed from the saved matrices."""


@dataclass(frozen=True)
class Recheck:
    """The outcome of re-checking one saved certificate from its files."""

    id: str
    analysis: str
    ok: bool
    detail: str


class BundleReadError(ValueError):
    """A certificate file is missing or unreadable (exit 2); the message names it."""


def _load_npz(path: Any) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    try:
        with np.load(path, allow_pickle=False) as z:
            for key in z.files:
                if key == "metadata":
                    continue
                group, _, name = key.partition("|")
                out.setdefault(group, {})[name] = np.asarray(z[key])
    except FileNotFoundError:
        raise BundleReadError(f"{path} is missing") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise BundleReadError(f"{path} is not a readable NPZ file ({exc})") from None
    return out


def _load_json(path: Any) -> dict[str, Any]:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BundleReadError(f"{path} is missing") from None
    except (OSError, ValueError) as exc:
        raise BundleReadError(f"{path} is not readable JSON ({exc})") from None
    if not isinstance(doc, dict) or "records" not in doc or "metadata" not in doc:
        raise BundleReadError(f"{path} has no 'metadata' and 'records': not a certificates file")
    return doc


def recheck_record(rec: dict[str, Any], matrices: dict[str, np.ndarray], fam: Any) -> Recheck:
    """Re-verify one certificate record with its saved matrices on its saved family, in NumPy only."""
    an = rec["analysis"]
    cid = rec.get("id", "?")
    k1 = math.inf if rec.get("k_min") is None else float(rec["k_min"])
    k2 = math.inf if rec.get("k_max") is None else float(rec["k_max"])
    span = f"k in [{k1:g}, {k2:g}]"
    try:
        if an == "eigenvalues":
            lo = max(k1, 1e-6) if k1 == 0 else k1
            hi = 1e6 * max(lo, 1.0) if math.isinf(k2) else k2
            ks = np.geomspace(lo, hi, EIGEN_GRID + 2)[1:-1]
            ks = np.concatenate([[0.0] if k1 == 0 else [], ks, [math.inf] if math.isinf(k2) else []])
            worst = max(spectral_abscissa(fam, float(k)) for k in ks)
            ok, detail = worst < 0, f"{span}, largest Re eig {worst:.3g} 1/s at {len(ks)} points"
        elif an == "decay" and rec.get("value") is None:
            return Recheck(cid, an, False, "a decay certificate without a rate")
        elif an in ("quadratic", "decay") or (an == "popov" and "q" not in matrices):
            if an == "popov" and k1 != k2:
                return Recheck(cid, an, False, "a Popov certificate on a sector needs its multipliers q and tau")
            alpha = float(rec["value"]) if an == "decay" else 0.0
            if an == "decay" and rec.get("decay_rate_per_s", alpha) != alpha:
                return Recheck(cid, an, False, "decay_rate_per_s differs from the certified value")
            ok = verify_quadratic(fam, matrices["P"], k1, k2, alpha).verified
            detail = span + (f", decay {alpha:.4g} 1/s" if an == "decay" else "")
        elif an == "popov":
            ok, _ = verify_popov(fam, k1, k2, matrices["P"], float(matrices["q"]), float(matrices["tau"]))
            detail = span
        elif an == "pdlf":
            ok, _ = verify_pdlf(fam, k1, k2, matrices["P0"], matrices["P1"])
            detail = span
        elif an == "schedule_interval":
            ok, _ = verify_interval(fam, k1, k2, matrices["P"])
            detail = f"{span} x lambda in [0, 1], any rate"
        elif an == "schedule_rate":
            nu = rec.get("value")
            if nu is None:
                return Recheck(cid, an, False, "a rate certificate without its rate")
            nodes = np.asarray(matrices["nodes"], float)
            if nodes[0] != k1 or nodes[-1] != k2:
                return Recheck(cid, an, False, "the saved nodes do not span the recorded interval")
            ok, _ = verify_rate(fam, nodes, matrices["P"], matrices["X"], float(nu))
            detail = f"{span} x lambda in [0, 1], |dk/dt| <= {float(nu):.4g} s/m/s, {len(nodes) - 1} intervals"
        elif an in ("ellipsoid_no_saturation", "saturation_aware"):
            if an == "saturation_aware":
                ok, _, tilt = verify_saturation_aware(fam, k1, matrices["P"], matrices["H"])
            else:
                ok, _, tilt = verify_no_saturation(fam, k1, k2, matrices["P"])
            claimed = float(rec["value"])
            copies = [v for v in (rec.get("max_tilt_deg"),) if v is not None]
            same = all(abs(v - claimed) <= TILT_RTOL * max(abs(claimed), 1.0) for v in [tilt, *copies])
            ok = ok and same
            detail = f"{span}, tilt {tilt:.4f} deg recomputed, {claimed:.4f} deg recorded"
        else:
            return Recheck(cid, an, False, f"unknown analysis {an!r}")
    except (KeyError, ValueError, TypeError, IndexError, np.linalg.LinAlgError) as exc:
        return Recheck(cid, an, False, f"cannot re-check: {type(exc).__name__}: {exc}")
    return Recheck(cid, an, bool(ok), detail)


def recheck_spread(rec: dict[str, Any], matrices: dict[str, np.ndarray], plant: Any, family: Any) -> Recheck:
    """Re-verify a ``spread_invariant`` certificate: its polytope rebuilt from ``plant`` and the saved tolerance
    factors, its gain the controller's (``family.G``, if a family is given), every vertex inequality in NumPy."""
    from twr.robust.polytope import box_from_factors
    from twr.robust.spread_certificate import SpreadCertificate, verify_spread
    from twr.tolerances import PLANT_FACTORS

    cid = rec.get("id", "?")
    an = rec["analysis"]
    try:
        fr = np.asarray(matrices["factor_ranges"], float)
        claimed_tol = rec.get("tolerance_factors") or {}
        if list(claimed_tol) != list(PLANT_FACTORS) or not np.allclose(
                np.array([claimed_tol[k] for k in PLANT_FACTORS], float), fr, rtol=FAMILY_RTOL, atol=0.0):
            return Recheck(cid, an, False, "the recorded tolerances are not the ones the saved polytope was built on")
        box = box_from_factors(plant, tuple((n, (float(lo), float(hi))) for n, (lo, hi) in
                                            zip(PLANT_FACTORS, fr, strict=True)))
        rebuilt = box.arrays()
        for key in SPREAD_POLYTOPE:
            a, b = np.asarray(matrices[key], float), rebuilt[key]
            tol = FAMILY_RTOL * max(np.abs(b).max(), 1)
            same = a.shape == b.shape and np.allclose(a, b, rtol=FAMILY_RTOL, atol=tol)
            if not same:
                return Recheck(cid, an, False, f"the saved polytope ({key}) is not the one of the saved plant and "
                                               "tolerances")
        cert = SpreadCertificate.from_arrays(matrices, box)
        if family is not None and not np.allclose(cert.gain, family.G, rtol=FAMILY_RTOL, atol=FAMILY_RTOL):
            return Recheck(cid, an, False, "the certified gain is not the controller's saved gain")
        k_max = rec.get("k_max")
        if k_max is None or not math.isclose(float(k_max), cert.k_max, rel_tol=FAMILY_RTOL):
            return Recheck(cid, an, False, "the recorded traction sector differs from the saved one")
        chk = verify_spread(cert)
        tilts = {"slip": cert.tilt_deg("slip"), "no_slip": cert.tilt_deg("no_slip")}
        claimed = rec.get("tilt_deg") or {}
        same = set(claimed) == set(tilts) and all(
            abs(float(claimed[g]) - t) <= TILT_RTOL * max(abs(t), 1.0) for g, t in tilts.items())
        ok = chk.ok and same
        detail = (f"{chk.vertices} vertex inequalities, mu/v_r in [0, {cert.k_max:.4g}] and no-slip; tilt "
                  f"{tilts['slip']:.3f} / {tilts['no_slip']:.3f} deg recomputed"
                  + ("" if same else " (differs from the record)")
                  + ("" if chk.ok else f"; failed: {', '.join(chk.failures[:4])}"))
    except (KeyError, ValueError, TypeError, IndexError, np.linalg.LinAlgError) as exc:
        return Recheck(cid, an, False, f"cannot re-check: {type(exc).__name__}: {exc}")
    return Recheck(cid, an, bool(ok), detail)


def _plant(meta: dict[str, Any]) -> Any:
    from dataclasses import fields

    from twr.params import PlantParams

    names = {f.name for f in fields(PlantParams)}
    return PlantParams(**{k: v for k, v in meta["plant"].items() if k in names})


def _family_matches(saved: Any, rebuilt: Any) -> bool:
    for key, arr in saved.arrays().items():
        ref = rebuilt.arrays()[key]
        if arr.shape != ref.shape or not np.allclose(
            arr, ref, rtol=FAMILY_RTOL, atol=FAMILY_RTOL * max(np.abs(ref).max(), 1.0)
        ):
            return False
    return True


def _schedule_family(plant: Any, arrays: dict[str, np.ndarray] | None) -> ScheduleFamily | None:
    """The saved schedule family if it is the one rebuilt from the saved plant and its saved gains, else ``None``."""
    if arrays is None:
        return None
    from twr.scheduled import Schedule
    from twr.scheduled_certificate import schedule_family

    saved = ScheduleFamily.from_arrays(arrays)
    rebuilt = schedule_family(plant, Schedule(saved.G_rw, saved.G_drive))
    return saved if saved.matches(rebuilt, FAMILY_RTOL) else None


def verify_bundle(bundle_dir: Any) -> list[Recheck]:
    """Re-check every record that ``certificates.json`` claims as verified, from the files alone.

    Each controller's saved closed-loop family must be the one rebuilt from the
    saved plant parameters and the saved gain; every certificate is then
    re-checked on it, and every Hurwitz interval on a grid of its interior.
    Records of an unknown analysis that claim to be verified fail.
    """
    root = Path(bundle_dir).resolve()  # one version, even if a run publishes another meanwhile
    doc = _load_json(root / CERTIFICATES_JSON)
    arrays = _load_npz(root / CERTIFICATES_NPZ)
    plant = _plant(doc["metadata"])
    families: dict[str, TractionFamily | None] = {}
    schedules: dict[str, ScheduleFamily | None] = {}
    out: list[Recheck] = []
    for rec in doc["records"]:
        an = rec.get("analysis")
        if not rec.get("verified") or an in ("circle", "simulated_max_tilt"):
            continue
        if "id" not in rec:
            out.append(Recheck("?", str(an), False, f"a {an} record of {rec.get('controller')} has no id"))
            continue
        if an not in CERTIFICATE_ANALYSES + OTHER_ANALYSES:
            out.append(Recheck(rec["id"], str(an), False, f"unknown analysis {an!r} claims to be verified"))
            continue
        name = rec["controller"]
        if an in SPREAD_ANALYSES:  # its own polytope and gain (the controller has no traction family)
            if rec["id"] not in arrays:
                out.append(Recheck(rec["id"], an, False, "its matrices are missing from the bundle"))
            else:
                out.append(recheck_spread(rec, arrays[rec["id"]], plant, None))
            continue
        if an in SCHEDULE_ANALYSES:
            key = f"schedule_family.{name}"
            if key not in schedules:
                schedules[key] = _schedule_family(plant, arrays.get(key))
            fam = schedules[key]
            if fam is None:
                out.append(Recheck(rec["id"], an, False,
                                   "the saved schedule family is not the one of the saved plant and gains"))
            elif rec["id"] not in arrays:
                out.append(Recheck(rec["id"], an, False, "its matrices are missing from the bundle"))
            else:
                out.append(recheck_record(rec, arrays[rec["id"]], fam))
            continue
        if name not in families:
            saved = TractionFamily.from_arrays(name, arrays[f"family.{name}"])
            rebuilt = closed_loop_family(plant, saved.G, name)
            families[name] = saved if _family_matches(saved, rebuilt) else None
        fam = families[name]
        if fam is None:
            out.append(
                Recheck(rec["id"], an, False, "the saved family is not the closed loop of the saved plant and gain")
            )
            continue
        if an in CERTIFICATE_ANALYSES and rec["id"] not in arrays:
            out.append(Recheck(rec["id"], an, False, "its matrices are missing from the bundle"))
            continue
        out.append(recheck_record(rec, arrays.get(rec["id"], {}), fam))
    return out


def verify_design(path: Any = None) -> Recheck:
    """Re-check the stored robust design over the spread (:func:`twr.robust.design_file.read_design`).

    Raises
    ------
    twr.robust.design_file.DesignFileError
        The file is missing, unreadable or does not re-check (the message names the problem).
    """
    from twr.robust.design_file import read_design

    d = read_design(path)
    c = d.certificate
    return Recheck("robust_spread.stored_design", "spread_invariant", True,
                   f"rho {c.rho:.4g}: polytope rebuilt ({len(c.box.n_vertices)} no-slip vertices x 4, 2^8 x 2 slip "
                   f"corners), every vertex inequality holds; tilt {c.tilt_deg('slip'):.3f} / "
                   f"{c.tilt_deg('no_slip'):.3f} deg")


def main(argv: list[str] | None = None) -> int:
    """CLI: one line per certificate; exit 1 if any fails, 2 if the bundle cannot be read.  Without a bundle, or
    with ``--design [FILE]``: the stored robust design (exit 0 if it holds, 2 if it is unreadable or tampered)."""
    import argparse
    import sys

    from twr.robust.design_file import DesignFileError

    ap = argparse.ArgumentParser(
        prog="python -m twr.robust.verify",
        description="Re-check every saved LMI certificate of a lmi_study bundle in NumPy, or the stored robust "
                    "design over the campaign's spread (twr/data/robust_design.json).",
    )
    ap.add_argument("bundle", nargs="?", default=None, help="bundle directory, e.g. reports/out/lmi_study")
    ap.add_argument("--design", nargs="?", const="", default=None, metavar="FILE",
                    help="re-check a stored robust design (default: twr/data/robust_design.json)")
    args = ap.parse_args(argv)
    if args.bundle is None or args.design is not None:
        path = args.design or None
        try:
            r = verify_design(path)
        except DesignFileError as exc:
            print(f"FAIL  stored robust design: {exc}", file=sys.stderr)
            return 2
        print(f"OK    {r.id:<45s} {r.analysis:<24s} {r.detail}")
        if args.bundle is None:
            return 0
    try:
        results = verify_bundle(args.bundle)
    except BundleReadError as exc:
        print(f"cannot read the bundle {args.bundle}: {exc}", file=sys.stderr)
        return 2
    except (OSError, KeyError, ValueError) as exc:
        print(f"cannot read the bundle {args.bundle}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    for r in results:
        print(f"{'OK  ' if r.ok else 'FAIL'}  {r.id:<45s} {r.analysis:<24s} {r.detail}")
    failed = sum(not r.ok for r in results)
    print(
        f"{len(results) - failed} of {len(results)} certificates re-verified" + (f"; {failed} FAILED" if failed else "")
    )
    return 1 if failed or not results else 0


if __name__ == "__main__":
    raise SystemExit(main())
