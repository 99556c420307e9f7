"""``simrt bench rt``: exchange overhead, pool speedup, real-time lateness, 8-core projection.

All timings come from one run on this host, so ratios compare like with like. Lateness is
shown beside the host's own baseline (the same sleep-to-deadline loop with no step, as
cyclictest measures it), because on a shared VM the host, not the loop, sets the floor.
"""

from __future__ import annotations

import os
import platform
import time
import warnings

import numpy as np
from numba import njit

from simrt.core import fields as F
from simrt.core.dynamics import begin, finish, wheel
from simrt.core.unmanaged import model, unmanaged
from simrt.runtime import rt as rt_setup
from simrt.runtime import shm
from simrt.runtime.exchange import _wait_done
from simrt.runtime.loop import Loop, _wait, percentiles
from simrt.runtime.shm import clock_ns, store_release
from simrt.runtime.workers import LayoutCfg, Pool, WorkerCfg, layout_path, load_layout
from simrt.vehicle.sim import from_files

WAGON = "config/vehicles/manchester_vehicle1.toml"


@njit(cache=True)
def _probe(ctl, nwk, n, spin, out):
    """n bare exchanges (workers own no wheels): publish, wait for every worker; ns each."""
    for i in range(n):
        t0 = clock_ns()
        seq = ctl[F.X_SEQ] + 1
        ctl[F.X_STAGE] = 1  # not a step's last stage: the workers never sleep
        ctl[F.X_BUSY] = (1 << nwk) - 1
        store_release(ctl, F.X_SEQ, seq)
        for j in range(nwk):
            _wait_done(ctl, j, seq, spin, t0 + 1_000_000_000)
        out[i] = clock_ns() - t0


@njit(cache=True)
def _profile(M, d, n, out):
    """Mean ns of begin, of each wheel and of finish over n first stages (Data in d); the
    arrays unmanaged, as the loop and the workers run them."""
    M, d = model(M), unmanaged(d)
    adr = M.adr
    xo, dxo = int(adr[F.A_STATE]), int(adr[F.A_DERIV])
    nwh = 2 * M.wheelsets.shape[0]
    for _ in range(n):
        t = clock_ns()
        begin(M, d, xo, dxo)
        t1 = clock_ns()
        out[0] += t1 - t
        for k in range(nwh):
            wheel(M, d, xo, dxo, k, 0)
            t2 = clock_ns()
            out[1 + k] += t2 - t1
            t1 = t2
        finish(M, d, xo, dxo, 0)
        out[1 + nwh] += clock_ns() - t1
    for k in range(nwh + 2):
        out[k] /= n


@njit(cache=True)
def _baseline(n, period, spin_ns, hist):
    """The loop's sleep-to-deadline with no step: the host's own lateness (1 us bins)."""
    deadline = clock_ns() + period
    worst = 0
    for _ in range(n):
        now = _wait(deadline, spin_ns)
        late = now - deadline
        hist[min(late // 1000, hist.shape[0] - 1)] += 1
        worst = max(worst, late)
        deadline += period
        while deadline < now:  # skip what a stall took, as the loop does
            deadline += period
    return worst


def _model(contact: str, contact_model: str | None = None):
    return from_files(WAGON, "tracks/straight.toml", 30.0, contact=contact,
                      speed_mode="prescribed",
                      adhesion={"contact_model": contact_model} if contact_model else None)


def _pool_and_projection(m, d0, lays, n: int, profile_n: int, ex: float) -> dict:
    """Inline vs two-core afap, the per-wheel profile and the 8-core projection of a model."""
    t_in, t_two = _afap(m, d0, lays, n)
    prof = np.zeros(2 + 8)
    _profile(m.M, d0.copy(), profile_n, prof)
    wheel_us = prof[1:9] / 1e3
    stage = (prof[0] + prof[9]) / 1e3 + float(wheel_us.max()) + ex
    step = float(4 * stage)
    return {"afap_us_per_step": {"inline": round(t_in, 1), "two-core": round(t_two, 1)},
            "two_core_speedup": round(t_in / t_two, 2),
            "per_stage_us": {"begin": round(prof[0] / 1e3, 2),
                             "finish": round(prof[9] / 1e3, 2),
                             "wheel_mean": round(float(wheel_us.mean()), 2),
                             "wheel_max": round(float(wheel_us.max()), 2)},
            "projection_8core": {"step_us": round(step, 1), "max_rate_hz": round(1e6 / step),
                                 "meets_10khz": step <= 100.0}}


def exchange_overhead(n: int) -> dict:
    """Bare exchange round trips with one worker (two-core), spin and yield waits."""
    m, d0 = _model("table")
    out = {}
    for wait in ("spin", "yield"):
        lay = LayoutCfg(name="probe", wait=wait, workers=[WorkerCfg(name="probe", cpu=1)])
        data = shm.Segment.create("bench", d0.shape[0], np.float64)
        ctl = shm.Segment.create("bench", shm.ctl_words(1), np.int64)
        pool = Pool(lay, m.M, data, ctl, 0, realtime=False)
        try:
            pool.start()
            ns = np.zeros(n, np.int64)
            _probe(ctl.array, 1, n, wait == "spin", ns)
            us = ns[n // 10:] / 1e3  # the first round trips warm the caches
            out[wait] = {"median_us": round(float(np.median(us)), 3),
                         "p99_us": round(float(np.percentile(us, 99)), 3)}
        finally:
            pool.close()
            data.close()
            ctl.close()
    return out


def _afap(m, d0, lays, n: int, repeats: int = 3) -> list[float]:
    """Best µs per step of each layout, the layouts' runs interleaved (same host load)."""
    loops = [Loop(m, d0, lay, realtime=False) for lay in lays]
    best = [float("inf")] * len(lays)
    try:
        for loop in loops:
            loop.arm()
            loop.run(20, 0)  # warm
        for _ in range(repeats):
            for k, loop in enumerate(loops):
                t = time.perf_counter()
                loop.run(n, 0)
                best[k] = min(best[k], (time.perf_counter() - t) / n * 1e6)
    finally:
        for loop in loops:
            loop.close()
    return best


def rt(quick: bool = False, duration: float | None = None) -> dict:
    """The whole ``bench rt`` report (see the module docstring)."""
    duration = duration if duration is not None else (5.0 if quick else 60.0)
    res: dict = {"exchange": exchange_overhead(2000 if quick else 20000)}
    # pool vs inline, online contact, afap
    m, d0 = _model("online")
    n = 400 if quick else 2000
    inline = load_layout(layout_path("inline"))
    two = load_layout(layout_path("two-core"))
    ex = res["exchange"]["spin"]["median_us"]
    hz = _pool_and_projection(m, d0, [inline, two], n, 200 if quick else 2000, ex)
    res["online_afap_us_per_step"] = hz["afap_us_per_step"]
    res["two_core_speedup"] = hz["two_core_speedup"]
    res["per_stage_us"] = hz["per_stage_us"]
    res["projection_8core"] = {
        **hz["projection_8core"],
        "formula": "4 RK4 stages x (begin + finish + slowest wheel + spin exchange); "
                   "each wheel on its own isolated core, measured costs from this host"}
    # the non-Hertzian contact beside it (table seeds, strips per stage): the pool's work
    for cm in ("analyn", "kpec"):
        mm, dd = _model("table", cm)
        res[cm] = _pool_and_projection(mm, dd, [inline, two], n // 2,
                                          100 if quick else 1000, ex)
    # real time at 2 kHz: the host's baseline, then the loop (two-core, online contact)
    period = 500_000
    nb = int(min(duration, 10.0) * 2000)
    hb = np.zeros(F.RT_BINS, np.int64)
    _baseline(1, period, 0, hb)  # compile
    hb[:] = 0
    before = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
    with warnings.catch_warnings():  # the loop below reports the host's refusals
        warnings.simplefilter("ignore")
        applied = rt_setup.prepare(priority=two.realtime.priority, cpus=[two.dynamics.cpu],
                                   gc_freeze=False)
    try:
        worst = _baseline(nb, period, 0, hb)
    finally:
        os.sched_setscheduler(0, before[0], before[1])
        os.sched_setaffinity(0, before[2])
        if any(a.name == "mlockall" and a.ok for a in applied):
            rt_setup.unlock_memory()
    res["host_baseline_2khz"] = {**percentiles(hb), "max": worst / 1e3, "samples": nb,
                                 "note": "sleep to each deadline with no step, under the "
                                         "loop's priority and core"}
    loop = Loop(m, d0, two, realtime=True)
    loop.arm()
    try:
        loop.run(int(duration * 2000), 0, chunk=2000)
        st = loop.stats()
    finally:
        loop.close()
    res["realtime_2khz"] = {"layout": "two-core", "contact": "online", "seconds": duration,
                            "lateness_us": st["lateness_us"], "compute_us": st["compute_us"],
                            "overruns": st["overruns"], "steps": st["steps"],
                            "missed_periods": st["missed_periods"],
                            "degraded": st["degraded"], "host": st["host"]}
    res["goals"] = {"exchange_spin_median_us": 2.0, "two_core_speedup": 1.5,
                    "projection_8core_10khz": True}
    res["goals"]["analyn_two_core_speedup"] = 1.5
    res["met"] = {"analyn_two_core_speedup": res["analyn"]["two_core_speedup"] >= 1.5,
                  "exchange_spin_median_us": ex <= 2.0,
                  "two_core_speedup": res["two_core_speedup"] >= 1.5,
                  "projection_8core_10khz": res["projection_8core"]["meets_10khz"]}
    res["machine"] = {"cpu": platform.processor() or platform.machine(),
                      "cores": os.cpu_count(), "python": platform.python_version()}
    return res
