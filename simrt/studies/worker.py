"""What runs on a Dask worker: the warm-up plugin and one point's execution.

A point travels as its spec (paths and config dicts, a few kB); the worker builds the model
itself. The plugin points numba at the driver's cache (the same compiled kernels) and
builds and steps the study's first model once, so the first task does not pay for loading
the kernels.
"""

from __future__ import annotations

import importlib
import os
import socket
import sys
import time
import traceback
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from simrt.studies.kinds import KINDS

CACHE_ENV = ("NUMBA_CACHE_DIR", "SIMRT_CACHE")


def cache_env() -> dict[str, str]:
    """The driver's cache settings that workers take over."""
    return {k: os.environ[k] for k in CACHE_ENV if os.environ.get(k)}


def apply_env(env: dict[str, str]) -> None:
    """Set the cache variables here; numba's config too when it was imported already."""
    os.environ.update(env)
    config = sys.modules.get("numba.core.config")
    if config is not None and "NUMBA_CACHE_DIR" in env:
        config.CACHE_DIR = env["NUMBA_CACHE_DIR"]


def warm(spec: dict | None) -> float:
    """Build the spec's model and take ten steps (kernels loaded or compiled); seconds."""
    t0 = time.perf_counter()
    from simrt.core.step import run as run_steps
    from simrt.studies.model import build_point

    if spec is not None:
        m, d = build_point(spec, 10.0)
        run_steps(m.M, d, 10)
    return time.perf_counter() - t0


class Warm(WorkerPlugin):
    """Cache environment and warm-up on every worker, those that join later too."""

    name = "simrt-warm"

    def __init__(self, env: dict[str, str], spec: dict | None):
        self.env, self.spec = env, spec

    def setup(self, worker):
        apply_env(self.env)
        try:
            worker.simrt_warm_s = warm(self.spec)
        except Exception as e:  # a bad first point fails as a task, with its message
            worker.simrt_warm_s = float("nan")
            print(f"simrt study: warm-up failed: {e}", file=sys.stderr)


def rss_mb() -> float:
    """This process's resident memory (MB)."""
    import psutil

    return psutil.Process().memory_info().rss / 1e6


def execute(spec: dict, out_root: str | None) -> dict:
    """Run one point; its record: run_id, status ok|failed, error, metrics, times."""
    rec = {"run_id": spec["run_id"], "index": spec["index"], "status": "ok", "error": "",
           "worker": f"{socket.gethostname()}:{os.getpid()}", "t_start": time.time()}
    t0, c0 = time.perf_counter(), time.process_time()
    out = None
    if out_root is not None:
        out = Path(out_root) / "runs" / spec["run_id"]
        out.mkdir(parents=True, exist_ok=True)
    try:
        mod, fn = KINDS[spec["kind"]].runner.split(":")
        rec["metrics"] = getattr(importlib.import_module(mod), fn)(spec, out)
    except Exception as e:
        rec.update(status="failed", error=f"{type(e).__name__}: {e}", metrics={},
                   traceback=traceback.format_exc(limit=8))
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0  # below wall_s when the cores are shared
    rec["t_end"] = time.time()
    rec["rss_mb"] = rss_mb()
    return rec
