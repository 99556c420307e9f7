"""The study driver on Dask distributed: cluster, resumable runs, the results table.

Without a scheduler address a ``distributed.LocalCluster`` runs on this machine (worker
processes with one thread each, loopback only, dashboard off). Each run is keyed by the
content hash of its inputs (``spec.run_id``); its record is written to
``OUT/runs/<run_id>.json`` as soon as it completes, so a study started again runs only the
points without a record (``retry_failed`` also those that failed). A failing run is recorded
with its error and the study goes on. The table of every point is ``OUT/results.parquet``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import time
from pathlib import Path

import dask
from distributed import Client, LocalCluster, as_completed
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from simrt.config import ROOT
from simrt.studies.kinds import KINDS
from simrt.studies.report import write_report
from simrt.studies.spec import Study, StudyError
from simrt.studies.table import write_table
from simrt.studies.worker import Warm, cache_env, execute, rss_mb

ADDRESS = re.compile(r"^tcp://[A-Za-z0-9.\-\[\]:]+:\d{1,5}$")
ARTEFACTS = ("plot", "mcap")  # per-run files a run's metrics may name (table columns)
CONNECT_TIMEOUT_S = 5.0
WORKERS_TIMEOUT_S = 30.0
# A local cluster's housekeeping, eased for runs that hold a core for seconds: on a small
# host the workers share their cores with the scheduler, the nannies and this driver. Off:
# the statistical profiler (a stack sample every 10 ms per worker); slower: the event loops'
# health ticks (20 ms), the system monitors (0.5 s) and the nannies' memory checks (0.1 s).
LOCAL_CONFIG = {"distributed.worker.profile.enabled": False,
                "distributed.admin.tick.interval": "200ms",
                "distributed.admin.system-monitor.interval": "2s",
                "distributed.worker.memory.monitor-interval": "1s"}


def default_out(study: Study) -> Path:
    return ROOT / "out" / "studies" / study.cfg.name


def open_client(scheduler: str | None, workers: int):
    """A Client on the scheduler at its address, or on a new LocalCluster of workers
    processes; (client, cluster or None). Errors name the address."""
    if scheduler is not None:
        if not ADDRESS.match(scheduler):
            raise StudyError(f"--scheduler {scheduler}: want tcp://HOST:PORT")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as e:
            raise StudyError(f"scheduler {scheduler}: does not answer within "
                             f"{CONNECT_TIMEOUT_S:g} s ({type(e).__name__})") from None
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            client.close()
            raise StudyError(f"scheduler {scheduler}: no worker joined within "
                             f"{WORKERS_TIMEOUT_S:g} s") from None
        return client, None
    if workers < 1:
        raise StudyError(f"--workers {workers}: want at least 1")
    # loopback only; the dashboard off (the scheduler's HTTP server keeps its health
    # routes, on a free port: no clash with another cluster's 8787)
    with dask.config.set(LOCAL_CONFIG):  # the nannies hand it to their workers
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0",
                               scheduler_kwargs={"dashboard": False},
                               silence_logs=logging.CRITICAL)  # a run's error: its record
        return Client(cluster), cluster


def _write(path: Path, obj) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=_jsonable))
    os.replace(tmp, path)


def _jsonable(v):
    if hasattr(v, "item"):
        return v.item()
    return str(v)


def done_records(out: Path) -> dict[str, dict]:
    """Records already written under OUT/runs (run_id -> record)."""
    recs = {}
    for f in (out / "runs").glob("*.json"):
        try:
            rec = json.loads(f.read_text())
        except (OSError, ValueError):
            continue  # a record torn by a kill: the point runs again
        recs[rec["run_id"]] = rec
    return recs


def _progress():
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("failed {task.fields[failed]}"), TimeElapsedColumn(),
                    TextColumn("ETA"), TimeRemainingColumn(),
                    console=Console(stderr=True), transient=False)


def warm_workers(client, study: Study, point) -> None:
    """The warm-up plugin on every worker (and those that join later): the driver's cache
    environment, the point's model built and stepped (returns once they have run it)."""
    client.register_plugin(Warm(cache_env(), study.spec(point) if point else None))


def run_points(study: Study, out: Path, todo: list, client, progress: bool = True,
               warm: bool = True) -> list:
    """Submit the points, write each record as it completes; the new records."""
    if warm:
        warm_workers(client, study, todo[0] if todo else None)
    futures = {client.submit(execute, study.spec(p), str(out), key=f"simrt-{p.run_id}",
                             pure=False): p for p in todo}
    recs, failed = [], 0
    bar = _progress() if progress else None
    task = bar.add_task(study.cfg.name, total=len(todo), failed=0) if bar else None
    if bar:
        bar.start()
    try:
        for fut in as_completed(futures):
            p = futures[fut]
            try:
                rec = fut.result()
            except Exception as e:  # the worker died or the task could not run at all
                rec = {"run_id": p.run_id, "index": p.index, "status": "failed",
                       "error": f"{type(e).__name__}: {e}", "metrics": {}, "wall_s": None}
            failed += rec["status"] != "ok"
            _write(out / "runs" / f"{p.run_id}.json", rec)
            recs.append(rec)
            if bar:
                bar.update(task, advance=1, failed=failed)
    finally:
        if bar:
            bar.stop()
    return recs


def table_rows(study: Study, recs: dict[str, dict]) -> list[dict]:
    """One row per point: its inputs (dotted keys), metrics, status, error, wall time."""
    metrics = study.cfg.metrics or list(KINDS[study.cfg.kind].metrics)
    rows = []
    for p in study.points:
        rec = recs.get(p.run_id, {})
        m = rec.get("metrics", {})
        row = {"point": p.index, "run_id": p.run_id}
        row.update({k: p.changes.get(k) for k in study.keys})
        row.update({k: m.get(k) for k in metrics})
        row.update(status=rec.get("status", "missing"), error=rec.get("error", ""),
                   wall_s=rec.get("wall_s"), worker=rec.get("worker"))
        row.update({k: m.get(k) for k in ARTEFACTS})
        rows.append(row)
    for k in ARTEFACTS:  # an artefact column only where some run has one
        if all(r[k] is None for r in rows):
            for r in rows:
                del r[k]
    passes = study.cfg.passes
    if passes:
        for row in rows:
            row["passed"] = row["status"] == "ok" and all(_passes(row, r) for r in passes)
    return rows


def _passes(row: dict, rule: dict) -> bool:
    v = row.get(rule["metric"])
    if not isinstance(v, int | float) or (isinstance(v, float) and math.isnan(v)):
        return False
    return ("min" not in rule or v >= rule["min"]) and ("max" not in rule or v <= rule["max"])


def run_study(study: Study, out: Path | None = None, scheduler: str | None = None,
              workers: int = 2, progress: bool = True, retry_failed: bool = False,
              report: bool = True, client=None) -> dict:
    """Run what is missing of a study; its summary (counts, times, paths)."""
    out = Path(out) if out is not None else default_out(study)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    recs = done_records(out)
    keep = {k: r for k, r in recs.items() if r["status"] == "ok" or not retry_failed}
    todo = [p for p in study.points if p.run_id not in keep]
    todo = list({p.run_id: p for p in todo}.values())  # equal points run once
    new, rss, cluster = [], {}, None
    if todo:
        own = client is None
        if own:
            client, cluster = open_client(scheduler, workers)
        try:
            new = run_points(study, out, todo, client, progress)
            rss = {w: round(v, 1) for w, v in client.run(_worker_rss).items()}
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    keep.update({r["run_id"]: r for r in new})
    rows = table_rows(study, keep)
    table = write_table(rows, out / "results.parquet")
    summary = {"study": study.cfg.name, "kind": study.cfg.kind, "points": len(study.points),
               "ran": len(new), "reused": len(study.points) - len(todo),
               "failed": sum(r["status"] != "ok" for r in rows),
               "wall_s": round(time.perf_counter() - t0, 3), "out": str(out),
               "table": str(table), "worker_rss_mb": rss}
    if report:
        summary["report"] = str(write_report(study, rows, out))
    _write(out / "summary.json", summary)
    return summary


def _worker_rss() -> float:
    return rss_mb()
