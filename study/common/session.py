"""The session skeleton: everything a study session does around its own computation, written once.

A study supplies a :class:`Session` (its name, its options, its early checks,
its computation and the files it writes); :func:`run` does the rest, in this
order:

1. **arguments**: ``--quick``, ``--out``, ``--verbose``, ``--progress/--no-progress``
   (and ``--scheduler``/``--workers`` for a session that uses the campaign
   engine), then the session's own;
2. **early checks** (:meth:`Session.check`, the output place, a scheduler
   address): bad input is one line naming the problem, exit 2, before anything
   is computed;
3. **the lock** on the output name (:func:`study.common.bundle.publishing`):
   another run writing the same bundle is exit 3, and its output is untouched;
4. **a header** (what is computed, where it goes), then :meth:`Session.compute`
   with a progress bar per phase (:meth:`Context.phase`; on a terminal only),
   then :meth:`Session.write` into the staging directory;
5. ``session.json`` (one key set for every session: :data:`SESSION_KEYS`) and
   ``session.log`` (the full log, INFO and above, with times);
6. **the PDF**, rendered from the bundle's files alone, then one atomic
   publication;
7. **a summary** of a few lines (:meth:`Session.summary`), exit 0.

On the console only warnings and errors of the libraries appear (Dask's INFO
log is silenced) unless ``--verbose``.  Ctrl-C ends with one line and exit 130;
an unexpected error with its traceback and exit 1; in both cases nothing is
published and the previous output stays as it was.  The exit codes are
:data:`EXIT_CODES` (README's table).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from study.common.bundle import LockedError, OutputError, check_output_dir, publishing, render_pdf, write_json
from study.common.progress import bar, progress_enabled
from study.common.provenance import provenance

__all__ = ["Session", "Context", "Interrupt", "InputError", "run", "EXIT_CODES", "DEFAULT_OUT", "SESSION_KEYS",
           "check_scheduler_address", "quiet_libraries", "setup_console", "EXIT_OK", "EXIT_FAILED",
           "EXIT_BAD_INPUT", "EXIT_LOCKED", "EXIT_INTERRUPTED"]

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "reports" / "out"
"""Where bundles and PDFs go unless ``--out`` says otherwise."""

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_LOCKED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "done: bundle and PDF published",
    EXIT_FAILED: "the run failed (a traceback says where); nothing published",
    EXIT_BAD_INPUT: "bad input (an option, a study file, the output place, a scheduler address, a bundle file); "
                    "nothing computed",
    EXIT_LOCKED: "another run is writing the same output; it is left alone",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C); nothing published",
}
"""Exit code -> meaning, the same for every session."""

SESSION_KEYS: tuple[str, ...] = ("session", "output", "argv", "quick", "settings", "provenance", "machine", "engine",
                                 "timings_s", "wall_s", "details")
"""The keys of every ``session.json``: wall-clock and machine figures live here, never in the result files."""

SCHEDULER_TIMEOUT_S = 10.0
"""How long an existing Dask scheduler may take to answer before the session gives up (exit 2)."""

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})$")

_NOISY = ("distributed", "dask", "tornado", "bokeh", "asyncio", "fsspec", "matplotlib", "PIL")

log = logging.getLogger("study.session")


class InputError(ValueError):
    """Bad input found before anything is computed (exit 2); the message names the problem."""


class Interrupt:
    """Ctrl-C remembered for the whole session.

    The SIGINT handler raises ``KeyboardInterrupt`` as Python's does, and also records it, so that a library that
    catches the exception (an NLP solver that stops "on the user's request" and returns) cannot make the session
    go on: :meth:`check` (at every phase boundary and before publishing) raises it again.
    """

    def __init__(self) -> None:
        self.seen = False
        self._previous: Any = None

    def __enter__(self) -> Interrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum: int, frame: Any) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if Ctrl-C came, whoever caught it since."""
        if self.seen:
            raise KeyboardInterrupt


class Context:
    """What a session's computation gets: its arguments, the staging directory, phases and the engine."""

    def __init__(self, args: argparse.Namespace, bundle: Path, progress: bool, uses_engine: bool) -> None:
        self.args = args
        self.quick: bool = bool(args.quick)
        self.bundle = bundle
        self.progress = progress
        self.timings: dict[str, float] = {}
        self._uses_engine = uses_engine
        self._engine: Any = None
        self._stack = contextlib.ExitStack()
        self.interrupt = Interrupt()  # the session's (run() installs it)

    @contextlib.contextmanager
    def phase(self, name: str, total: int | None = None, unit: str = "run") -> Iterator[Any]:
        """Time one phase (``timings_s[name]`` in ``session.json``) and show a progress bar of ``total`` items.

        The yielded bar has ``update(n=1)`` and ``set_postfix_str(s)``; it draws nothing off a terminal.
        """
        self.interrupt.check()
        log.info("%s ...", name)
        start = time.perf_counter()
        b = bar(total, name, self.progress, unit)
        try:
            yield b
        finally:
            b.close()
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - start
            log.info("%s: %.1f s", name, self.timings[name])
        self.interrupt.check()

    def engine(self) -> Any:
        """The campaign engine (:class:`study.campaign.Engine`), started on first use and closed with the session."""
        if not self._uses_engine:
            raise RuntimeError("this session does not declare uses_engine = True")
        if self._engine is None:
            from study.campaign import Engine

            args = self.args
            with self.phase("start the Dask cluster", unit="step"):
                self._engine = self._stack.enter_context(
                    Engine(workers=args.workers, scheduler=args.scheduler, progress=self.progress))
        return self._engine

    @property
    def engine_info(self) -> dict[str, Any] | None:
        """Where the engine ran (``None`` if the session never started it)."""
        if self._engine is None or self._engine.info is None:
            return None
        return self._engine.info.as_dict()

    def close(self) -> None:
        """Stop the engine if it was started."""
        self._stack.close()


@dataclass
class Session:
    """One study session: what makes it different from the others.

    Subclasses set :attr:`name` and :attr:`title` and implement :meth:`compute`
    and :meth:`write`; the rest has defaults.
    """

    name: ClassVar[str]
    """The nox session, and the name of the bundle and PDF unless :meth:`output_name` says otherwise."""
    title: ClassVar[str]
    """One line: what the session computes."""
    uses_engine: ClassVar[bool] = False
    """The session runs independent work on the campaign engine (it gets ``--scheduler`` and ``--workers``)."""
    quick_help: ClassVar[str] = "a faster, smaller build of the same report (CI)"
    details: dict[str, Any] = field(default_factory=dict)
    """Study-specific wall-clock figures for ``session.json``'s ``details`` (set during :meth:`compute`)."""

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        """Add the session's own options."""

    def check(self, args: argparse.Namespace) -> None:
        """Check everything that can be checked before computing; raise :class:`InputError` naming the problem."""

    def output_name(self, args: argparse.Namespace) -> str:
        """The bundle's name under ``--out`` (and of its PDF, ``NAME.pdf``)."""
        return self.name

    def compute(self, ctx: Context) -> Any:
        """Every result of the study (plain data); use ``ctx.phase`` around each long part."""
        raise NotImplementedError

    def write(self, ctx: Context, results: Any) -> None:
        """Write the bundle's result files into ``ctx.bundle`` (not ``session.json``: the skeleton writes it)."""
        raise NotImplementedError

    def settings(self, args: argparse.Namespace, results: Any) -> dict[str, Any]:
        """What the session ran with, for ``session.json`` (deterministic settings go to the result files too)."""
        return {}

    def summary(self, results: Any) -> list[str]:
        """A few lines for the console after publication: the main findings."""
        return []


def quiet_libraries(verbose: bool) -> None:
    """Libraries log at WARNING (INFO with ``verbose``), Dask's loggers and worker processes included."""
    level = logging.INFO if verbose else logging.WARNING
    for name in _NOISY:
        logging.getLogger(name).setLevel(level)
    # worker processes read their log level from the environment: their errors while a cluster shuts down
    # (heartbeats to a closed scheduler) say nothing about the results, and a failed task reaches the session anyway
    os.environ["DASK_LOGGING__DISTRIBUTED"] = "info" if verbose else "critical"
    with contextlib.suppress(ImportError):
        import dask

        dask.config.set({"logging.distributed": "info" if verbose else "warning"})


def check_scheduler_address(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> str:
    """``address`` if it is a ``tcp://HOST:PORT`` (or ``tls://``) address that answers within ``timeout_s``.

    Raises
    ------
    InputError
        A malformed address, or one where nothing answers in time (the message names it).
    """
    m = _ADDRESS.match(address.strip()) if isinstance(address, str) else None
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise InputError(f"--scheduler {address!r} is not a Dask scheduler address such as tcp://127.0.0.1:8786")
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise InputError(f"no Dask scheduler answers at {address} within {timeout_s:g} s "
                         f"({exc.strerror or exc}); start one with `dask scheduler` or leave out --scheduler "
                         "for a local cluster") from None
    return address.strip()


def _parser(session: Session) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=f"python -m study.{session.name}", description=session.title,
                                 epilog="exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()))
    ap.add_argument("--quick", action="store_true", help=session.quick_help)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    ap.add_argument("--verbose", action="store_true", help="log every step and the libraries' INFO lines")
    ap.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bars (default: on a terminal, off when CI is set)")
    if session.uses_engine:
        ap.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
        ap.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core)")
    session.add_arguments(ap)
    return ap


def setup_console(verbose: bool) -> None:
    root = logging.getLogger()
    root.setLevel(logging.INFO)
    for h in list(root.handlers):
        if getattr(h, "_twr_console", False):
            root.removeHandler(h)
    h = logging.StreamHandler(sys.stderr)
    h.setLevel(logging.INFO if verbose else logging.WARNING)
    h.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    h._twr_console = True  # type: ignore[attr-defined]
    root.addHandler(h)
    quiet_libraries(verbose)


@contextlib.contextmanager
def _log_file(path: Path) -> Iterator[None]:
    h = logging.FileHandler(path, encoding="utf-8")
    h.setLevel(logging.INFO)
    h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(h)
    try:
        yield
    finally:
        root.removeHandler(h)
        h.close()


def _say(name: str, text: str) -> None:
    print(f"{name}: {text}", file=sys.stderr, flush=True)


def run(session: Session, argv: Sequence[str] | None = None) -> int:
    """Run ``session`` with the command-line arguments ``argv``; return the exit code (:data:`EXIT_CODES`)."""
    ap = _parser(session)
    args = ap.parse_args(None if argv is None else list(argv))
    setup_console(args.verbose)
    name = session.name
    try:
        if session.uses_engine:
            if args.workers is not None and args.workers < 1:
                raise InputError(f"--workers must be >= 1, got {args.workers}")
            if args.scheduler is not None:
                args.scheduler = check_scheduler_address(args.scheduler)
        session.check(args)
        out_name = session.output_name(args)
        out = check_output_dir(args.out)
    except (InputError, OutputError) as exc:
        _say(name, f"bad input: {exc}")
        return EXIT_BAD_INPUT
    start = time.perf_counter()
    load_before = list(os.getloadavg())
    try:
        with Interrupt() as interrupt, publishing(out, out_name) as staging:
            ctx = Context(args, staging, progress_enabled(args.progress), session.uses_engine)
            ctx.interrupt = interrupt
            with _log_file(staging / "session.log"):
                _say(name, f"{session.title}{' (quick)' if args.quick else ''} -> {out / out_name}.pdf")
                try:
                    results = session.compute(ctx)
                except KeyboardInterrupt:
                    logging.getLogger("distributed").setLevel(logging.CRITICAL)  # the cluster's shutdown is expected
                    raise
                finally:
                    ctx.close()
                interrupt.check()
                with ctx.phase("write the bundle", unit="file"):
                    session.write(ctx, results)
                record = {
                    "session": name, "output": out_name, "argv": list(sys.argv[1:] if argv is None else argv),
                    "quick": bool(args.quick), "settings": session.settings(args, results),
                    "provenance": provenance(),
                    "machine": {"cpu_count": os.cpu_count(), "load_average_before": load_before,
                                "load_average_after": list(os.getloadavg())},
                    "engine": ctx.engine_info, "timings_s": ctx.timings,
                    "wall_s": time.perf_counter() - start, "details": session.details,
                }
                write_json(staging / "session.json", record)  # the PDF shows these figures
                with ctx.phase("render the PDF", unit="page"):
                    render_pdf(out_name, staging)
                record["wall_s"] = time.perf_counter() - start
                write_json(staging / "session.json", record)
                interrupt.check()  # before publishing
    except LockedError as exc:
        _say(name, str(exc))
        return EXIT_LOCKED
    except OutputError as exc:
        _say(name, f"bad output place: {exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _say(name, "interrupted; nothing published (the previous output is unchanged)")
        return EXIT_INTERRUPTED
    wall = time.perf_counter() - start
    lines = session.summary(results)
    _say(name, f"done in {wall:.0f} s: {out / out_name}.pdf (bundle {out / out_name}/)")
    for line in lines:
        print(f"  {line}", file=sys.stderr)
    return EXIT_OK
