"""Sessions that install, test and regenerate every result of the study.

``python3 -m nox -s reproduce_paper`` writes ``reports/out/reproduce_paper.pdf``;
``python3 -m nox -s tests`` runs the test suite.  Long sessions are not run by
default; ``--quick`` (after ``--``) builds a report faster, as CI does.
"""

from __future__ import annotations

import nox

nox.options.sessions = ["lint", "tests"]
nox.options.reuse_venv = "yes"
nox.options.error_on_external_run = True

PYTHON = "3.11"
ENV = {"MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}


def _install(session: nox.Session, extras: str = "") -> None:
    session.install("-e", f".[{extras}]" if extras else ".")


@nox.session(python=PYTHON)
def tests(session: nox.Session) -> None:
    """Run the test suite (pass pytest options after ``--``)."""
    _install(session, "test")
    session.run("pytest", *session.posargs, env=ENV)


OTHER_NUMERICS = {
    "OPENBLAS_CORETYPE": "Nehalem",  # another BLAS kernel than the host's (SSE only)
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4",  # NumPy's baseline SIMD paths instead of AVX2/AVX-512
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
"""Settings that change the last bits of the same computation, as another machine would (tests/conftest.py)."""


@nox.session(python=PYTHON, default=False)
def tests_other_numerics(session: nox.Session) -> None:
    """The test suite with another BLAS kernel, NumPy's baseline SIMD and one thread (what another machine does).

    A test that passes here and under ``tests`` holds on any machine; one that fails only here compares a float
    bitwise with a number this machine wrote.  CI runs it on the tests that are not ``slow``.
    """
    _install(session, "test")
    session.run("pytest", *session.posargs, env=ENV | OTHER_NUMERICS)


STUDIES = ("reproduce_paper", "lmi_study", "mpc_study", "robustness", "traction_study")
"""The study sessions with a report (each has ``-- --quick``)."""


@nox.session(python=PYTHON, default=False)
def reports_quick(session: nox.Session) -> None:
    """Every study's report in its ``--quick`` form, in one environment, then one re-render from a saved bundle.

    What CI builds so that no report rots; ``-- --out DIR`` writes elsewhere than ``reports/out``.
    """
    _install(session)
    for name in STUDIES:
        session.run("python", "-m", f"study.{name}", "--quick", *session.posargs, env=ENV)
    session.run("python", "-m", "study.report", "lmi_study", *session.posargs, env=ENV)


@nox.session(python=PYTHON)
def lint(session: nox.Session) -> None:
    """Static checks with ruff."""
    session.install("ruff>=0.5")
    session.run("ruff", "check", "twr", "mpc", "study", "reports", "tests", "noxfile.py")


@nox.session(python=PYTHON, default=False)
def reproduce_paper(session: nox.Session) -> None:
    """Reproduce Secs. 1-4 of the paper: reports/out/reproduce_paper.pdf, metrics.json, claims.json.

    ``-- --quick`` builds the same report with shorter runs (for CI);
    ``-- --study FILE.toml`` runs a study described in a TOML file.
    """
    _install(session)
    session.run("python", "-m", "study.reproduce_paper", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def envelope(session: nox.Session) -> None:
    """The actuator envelope: which drive torque, no-load speed, gear friction and RW torque reproduce Figs. 5-9.

    Writes reports/out/envelope.pdf and its bundle (envelope.json); the reproduction report shows this envelope's
    map when it is published next to it. ``-- --quick`` computes the reproduction's coarse grid without the
    re-tuning check (for CI).
    """
    _install(session)
    session.run("python", "-m", "study.envelope", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def report(session: nox.Session) -> None:
    """Rebuild one PDF from its saved bundle, without simulating: ``nox -s report -- NAME``.

    NAME is one of the reports of ``reports.RENDERERS`` (reproduce_paper, mpc_study, lmi_study, ...);
    ``-- NAME --out DIR`` reads ``DIR/NAME/``.
    """
    _install(session)
    session.run("python", "-m", "study.report", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def tune(session: nox.Session) -> None:
    """Re-run the LQR weight search and rewrite twr/data/tuned_weights.json."""
    _install(session)
    session.run("python", "-m", "study.tune", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def bench(session: nox.Session) -> None:
    """Benchmarks: one closed-loop run, a 10-minute Section 5 run, the reproduce_paper session, NMPC solve times,
    the campaign engine (its own session: ``bench_campaign``)."""
    _install(session)
    session.run("python", "-m", "study.bench", *session.posargs, env=ENV)
    session.run("python", "-m", "study.bench.mpc", env=ENV)
    session.run("python", "-m", "study.robustness.bench", env=ENV)


@nox.session(python=PYTHON, default=False)
def lmi_study(session: nox.Session) -> None:
    """Robust stability over friction uncertainty by LMIs: reports/out/lmi_study.pdf and its bundle.

    ``-- --quick`` uses coarser bisections and shorter simulations (for CI). The study re-checks every saved
    certificate from its files before publishing; ``python -m twr.robust.verify reports/out/lmi_study``
    does it again at any time.
    """
    _install(session)
    session.run("python", "-m", "study.lmi_study", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def mpc_study(session: nox.Session) -> None:
    """NMPC study: reports/out/mpc_study.pdf and its bundle.

    ``-- --quick`` runs 3 s scenarios and a shorter horizon sweep (for CI).
    """
    _install(session)
    session.run("python", "-m", "study.mpc_study", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def bench_mpc(session: nox.Session) -> None:
    """NMPC benchmark: IPOPT vs real-time iteration per-step solve times (median, p95, max, ratio) at N = 50.

    ``-- --all-qp`` also times the RTI with qrqp and OSQP.
    """
    _install(session)
    session.run("python", "-m", "study.bench.mpc", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def robustness(session: nox.Session) -> None:
    """Robustness campaign on Dask: reports/out/robustness.pdf, runs.parquet and summary.json.

    ``-- --quick`` runs a small campaign (for CI); ``-- --runs N`` sets the draws per controller x surface;
    ``-- --scheduler tcp://HOST:8786`` runs on an existing Dask cluster instead of the local one.
    """
    _install(session)
    session.run("python", "-m", "study.robustness", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def bench_campaign(session: nox.Session) -> None:
    """Campaign engine benchmark: LQR runs/s on 1 and 2 Dask workers, overhead, batching, a 10,000-run campaign."""
    _install(session)
    session.run("python", "-m", "study.robustness.bench", *session.posargs, env=ENV)


@nox.session(python=PYTHON, default=False)
def traction_study(session: nox.Session) -> None:
    """Traction-aware balancing on courses: reports/out/traction_study.pdf and its bundle.

    The twelve named scenarios, then a campaign over randomized courses (every controller on the same courses):
    ``-- --per-kind N`` courses of each kind (drive, stop, hold, push; default 20, 0 for none). ``-- --quick`` uses
    a coarser certificate grid and one course per kind (for CI).
    """
    _install(session)
    session.run("python", "-m", "study.traction_study", *session.posargs, env=ENV)
