"""``simrt bench study``: the study engine's throughput on this machine.

A short stability-map study (the single suspended wheelset ramping 12 -> 4 m/s, about 7 s
simulated per run) on a LocalCluster of 1 and of 2 workers, alternating (1, 2, 1, 2), each
in a fresh output folder (nothing reused). Measured after the cluster has started and its
workers are warm (the plugin's warm-up: kernels loaded from the numba cache, one model
built):

- runs_per_hour: points / the wall time from the first submit to the last record;
- speedup_2_vs_1 against the goal (2 workers >= 1.8x 1 worker);
- per-run scheduling overhead (median, s): on each worker, the gap between one run's end
  and the next run's start (records' t_end, t_start), while runs were waiting;
- per_run_wall_s: the median of the runs' own time on their worker;
- per_run_cpu_s and worker_cpu_share: the runs' CPU time, and its share of the workers'
  wall time (below 1 when other processes hold the cores);
- worker memory: resident set of each worker after the runs (MB).
The host's core count is reported with them: on 2 cores the driver, the scheduler and
the two workers share them.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

from simrt.config import ROOT
from simrt.studies.engine import open_client, run_points, warm_workers
from simrt.studies.spec import load_study
from simrt.studies.worker import rss_mb

GOAL_SPEEDUP = 1.8


def _study_text(n: int) -> str:
    mus = ", ".join(f"{0.05 + 0.35 * k / max(1, n - 1):.4f}" for k in range(n))
    return f"""
name = "bench_study"
kind = "stability_map"
[base]
vehicle = "{ROOT}/config/vehicles/single_wheelset.toml"
track = "{ROOT}/tracks/straight.toml"
[run]
v_start_m_s = 12.0
v_end_m_s = 4.0
decel_m_s2 = 2.0
hold_s = 3.0
artefacts = false
[grid]
"vehicle.contact.mu0" = [{mus}]
"""


def _gaps(recs: list[dict]) -> list[float]:
    """Per worker, start of each run minus the end of the one before (s)."""
    by: dict[str, list[dict]] = {}
    for r in recs:
        by.setdefault(r["worker"], []).append(r)
    out = []
    for rs in by.values():
        rs.sort(key=lambda r: r["t_start"])
        out += [b["t_start"] - a["t_end"] for a, b in zip(rs[:-1], rs[1:], strict=True)]
    return out


def one(workers: int, n: int, tmp: Path) -> dict:
    """The study on a LocalCluster of workers processes: its figures."""
    tmp.mkdir(parents=True, exist_ok=True)
    path = tmp / f"bench_{workers}.toml"
    path.write_text(_study_text(n))
    study = load_study(path)
    out = tmp / f"out_{workers}"
    (out / "runs").mkdir(parents=True)
    t0 = time.perf_counter()
    client, cluster = open_client(None, workers)
    try:
        started = time.perf_counter() - t0
        t1 = time.perf_counter()
        warm_workers(client, study, study.points[0])  # timed apart from the runs
        warm = time.perf_counter() - t1
        t1 = time.perf_counter()
        recs = run_points(study, out, study.points, client, progress=False, warm=False)
        wall = time.perf_counter() - t1
        rss = list(client.run(rss_mb).values())
    finally:
        client.close()
        cluster.close()
    ok = [r for r in recs if r["status"] == "ok"]
    gaps = _gaps(ok)
    cpu = sum(r["cpu_s"] for r in ok)
    return {"workers": workers, "runs": len(recs), "failed": len(recs) - len(ok),
            "wall_s": round(wall, 3), "runs_per_hour": round(len(recs) / wall * 3600, 1),
            "per_run_wall_s_median": round(statistics.median(r["wall_s"] for r in ok), 3),
            "per_run_cpu_s_median": round(statistics.median(r["cpu_s"] for r in ok), 3),
            # the share of the workers' time they had a core for (1: none taken by others)
            "worker_cpu_share": round(cpu / (wall * workers), 3),
            "scheduling_overhead_s_median": round(statistics.median(gaps), 4) if gaps
            else None,
            "worker_rss_mb": [round(v, 1) for v in rss],
            "cluster_start_s": round(started, 2), "warm_up_s": round(warm, 2)}


def run(quick: bool = False) -> dict:
    """Both cluster sizes and the ratio. The sizes alternate (1, 2, 1, 2) so that a change
    in the host's other load hits both alike; each figure is the median over its passes.
    quick: 4 runs each, one pass."""
    n, reps = (4, 1) if quick else (8, 2)
    load0 = os.getloadavg()[0]
    passes = {1: [], 2: []}
    with tempfile.TemporaryDirectory(prefix="simrt-bench-study-") as tmp:
        for k in range(reps):
            for w in (1, 2):
                passes[w].append(one(w, n, Path(tmp) / f"pass{k}"))
    rph = {w: statistics.median(r["runs_per_hour"] for r in ps) for w, ps in passes.items()}
    speed = rph[2] / rph[1]
    cpu1 = statistics.median(r["per_run_cpu_s_median"] for r in passes[1])
    return {"study": "stability_map, single wheelset 12 -> 4 m/s (7 s simulated per run)",
            "host_cores": os.cpu_count(), "passes": passes,
            "runs_per_hour_1": round(rph[1], 1), "runs_per_hour_2": round(rph[2], 1),
            "speedup_2_vs_1": round(speed, 3), "goal_speedup": GOAL_SPEEDUP,
            "goal_met": speed >= GOAL_SPEEDUP,
            "scheduling_overhead_s_median": statistics.median(
                r["scheduling_overhead_s_median"] for r in passes[2]
                if r["scheduling_overhead_s_median"] is not None),
            # what one free core would give: the runs' CPU time alone (1 worker)
            "runs_per_hour_per_free_core_from_cpu": round(3600 / cpu1, 1),
            "worker_cpu_share": {w: [r["worker_cpu_share"] for r in ps]
                                 for w, ps in passes.items()},
            "worker_rss_mb_max": max(v for ps in passes.values() for r in ps
                                     for v in r["worker_rss_mb"]),
            # other work on the host (1-minute load average, before and after): the goal
            # needs two free cores
            "host_load_before": round(load0, 2), "host_load_after": round(os.getloadavg()[0], 2)}
