"""simrt: real-time railway vehicle simulator (HIL) and its offline numerical core."""

import hashlib
import os
import shutil
import sys
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache by the source of the whole package.

    numba's ``cache=True`` only checks the timestamp of the file defining a function, not of
    the kernels it calls in other files, so a change in ``simrt.core`` could leave a stale
    compiled caller. A cache directory per hash of the modules using numba rules that out.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    pkg = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(pkg.rglob("*.py")):
        src = f.read_bytes()
        # the modules that compile kernels or call them, and all of core/ (its field tables
        # are compile-time constants of every kernel)
        if b"numba" in src or f.parent.name == "core":
            h.update(f.relative_to(pkg).as_posix().encode())
            h.update(src)
    root = pkg.parent / ".cache" / "numba"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # read-only install: numba's default (__pycache__) applies
    os.environ["NUMBA_CACHE_DIR"] = str(root / h.hexdigest()[:16])
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba was imported first and has read the environment already
        config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    old = sorted((p for p in root.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime)
    for p in old[:-4]:  # keep the few most recent builds
        shutil.rmtree(p, ignore_errors=True)


_numba_cache_dir()
