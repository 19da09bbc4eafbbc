"""Compile CasADi functions to native code, with an on-disk cache.

CasADi's virtual machine evaluates a closed-loop step in a few microseconds;
compiled C is several times faster.  :func:`compiled` generates C with
CasADi's code generator, builds a shared library with the system C compiler
and loads it with :func:`casadi.external`.  Libraries are cached by a hash of
the generated source, so a function is compiled once per machine, not once
per process.  Without a C compiler the function is returned unchanged.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["compiled", "cache_dir", "compiler_available"]

log = logging.getLogger(__name__)


def cache_dir() -> Path:
    """Directory of compiled libraries (``$TWR_CACHE_DIR`` or ``~/.cache/twr-codegen``)."""
    root = os.environ.get("TWR_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "twr-codegen"
    )
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler_available() -> str | None:
    """Name of the C compiler that will be used, or ``None``."""
    cc = os.environ.get("CC", "gcc")
    return cc if shutil.which(cc) else None


def compiled(fn: ca.Function, *, flags: tuple[str, ...] = ("-O2",), enabled: bool = True) -> ca.Function:
    """Return a natively compiled equivalent of ``fn`` (or ``fn`` itself if impossible).

    Parameters
    ----------
    fn
        Any CasADi function that supports code generation.
    flags
        Extra compiler flags.
    enabled
        ``False`` returns ``fn`` (the CasADi VM), e.g. to compare the two.
    """
    cc = compiler_available()
    if not enabled or cc is None:
        if enabled:
            log.warning("no C compiler found; %s runs in the CasADi virtual machine", fn.name())
        return fn
    with tempfile.TemporaryDirectory() as tmp:
        name = fn.name()
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        source = Path(tmp, f"{name}.c").read_text()
        key = hashlib.sha256((source + " ".join(flags) + ca.__version__).encode()).hexdigest()[:20]
        target = cache_dir() / f"{name}_{key}.so"
        if not target.exists():
            partial = Path(tmp, "lib.so")
            cmd = [cc, "-shared", "-fPIC", *flags, "-o", str(partial), str(Path(tmp, f"{name}.c")), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                log.warning("compiling %s failed (%s); using the CasADi VM", name, proc.stderr.strip()[:500])
                return fn
            tmp_target = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(partial, tmp_target)
            os.replace(tmp_target, target)  # atomic: concurrent processes never see half a library
    return ca.external(name, str(target))
