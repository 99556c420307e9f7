"""``simrt bench soak --duration S``: the daemon on the embedded default for S seconds.

The embedded rig (``config/rigs/embedded.toml``: real time, CAN bridge and the reference
WSP ECU on the local bus, recording) runs one continuous run of S seconds: ``run.duration_s``
is S and ``stop_below_m_s`` is off, so the train brakes from 120 km/h through the
low-adhesion zone (WSP active), stops, and stands with the brake applied while every
process (loop, recorder, CAN bridge, ECU, live view) keeps running. The processes keep
their pids for the whole soak, so their growth can be fitted. The Foxglove live view is
left on, on a free port (``port = 0``) with no client; the recording goes to a temporary
folder (removed at the end; its size is reported).

A sampler reads every ``period_s`` seconds, for the supervisor (this process) and each
of its descendants (``/proc/<pid>/task/*/children``): VmRSS, RssAnon and RssShmem
(``/proc/<pid>/status``), open descriptors (``/proc/<pid>/fd``), and the recording's size,
into buffers allocated and written through before the run. It runs in a process of its own
(``sample_apart``; left out of the tree it samples), told by a thread here when the run is
running: a sampler thread inside the supervisor measured itself too (a list growing per
sample added 0.35 MB per 10 min to it).
After the warm-up (``warmup_s`` once the loop runs) it fits RSS against time per process
(least squares, MB per 10 min) and takes the descriptor change (last sample minus first).
The run's summary gives the ring drops, overruns and CAN stale events (per minute of run).
Goals: RSS growth < 1 MB per 10 min per process, 0 drops, 0 leaked descriptors.

Reading the fit: RssShmem grows while a process first touches the pages of its shared
segments (the recorder's rings, ~20 MB, wrap in 40-80 s), bounded; RssAnon growth is the
private heap. Memory freed before the run (the model and table build) is reused before
RSS grows, so a short soak can hide a slow leak: run the default 600 s for the goals. The
largest rise between two samples (``rss_largest_step_mb``, when: ``rss_largest_step_at_s``)
tells a one-off (a heap extended once: a step, flat either side) from a leak (a slope).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from simrt.apps.bench.hil import embedded_rig
from simrt.runtime.shm import SHM_DIR
from simrt.runtime.supervisor import Supervisor

RSS_GOAL_MB_PER_10MIN = 1.0
MAX_PROCS = 32  # processes sampled at one time, at most (the daemon has about 7)


def _children(pid: int) -> list[int]:
    """Direct children of pid over all its threads (Linux ``task/*/children``)."""
    out: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for t in tasks:
        try:
            out += [int(c) for c in Path(f"/proc/{pid}/task/{t}/children").read_text().split()]
        except (OSError, ValueError):
            pass
    return out


def descendants(pid: int) -> dict[int, int]:
    """Every descendant of pid -> its parent's pid (depth first)."""
    found: dict[int, int] = {}
    todo = [pid]
    while todo:
        p = todo.pop()
        for c in _children(p):
            if c not in found:
                found[c] = p
                todo.append(c)
    return found


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def role(pid: int, parent: int, roles: dict[int, str]) -> str:
    """What a descendant of the supervisor is: can_bridge, ecu_<kind>, loop (it created the
    Data segment), worker (a child of the loop), recorder, resource_tracker, or its argv[1:]."""
    cmd = _cmdline(pid)
    line = " ".join(cmd)
    if "hil_bridge.can.bridge" in line:
        return "can_bridge"
    if "hil_bridge.can.ecu.run" in line:
        kind = cmd[cmd.index("--kind") + 1] if "--kind" in cmd[:-1] else "?"
        return f"ecu_{kind}"
    if "resource_tracker" in line:
        return "resource_tracker"
    if "multiprocessing" in line:
        try:
            if any(n.startswith(f"simrt-{pid}-data-") for n in os.listdir(SHM_DIR)):
                return "loop"
        except OSError:
            pass
        return "worker" if roles.get(parent) == "loop" else "recorder"
    return " ".join(cmd[1:3]) or "?"


def _status_kb(pid: int) -> dict[str, int]:
    out = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            k, _, v = line.partition(":")
            if k in ("VmRSS", "RssAnon", "RssShmem"):
                out[k] = int(v.split()[0])
    except (OSError, ValueError, IndexError):
        pass
    return out


def _fds(pid: int) -> int | None:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def _dir_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.glob("*.mcap") if f.is_file())


class Sampler(threading.Thread):
    """Samples the process tree of ``root`` (pid) every ``period_s`` while ``sup`` runs:
    rows of (t_s since the loop runs, name, pid, VmRSS kB, RssAnon kB, RssShmem kB, fds),
    and the recording folder's size."""

    def __init__(self, sup: Supervisor, rec_dir: Path, period_s: float, root: int,
                 samples: int = 1000):
        """samples: how many sampling times to hold (each: up to MAX_PROCS processes); the
        buffers are written through up front, so that the sampler's own memory does not
        grow while it samples (``sample_apart`` runs it in a process of its own)."""
        super().__init__(name="soak-sampler", daemon=True)
        self.sup, self.rec_dir, self.period_s, self.root = sup, rec_dir, period_s, root
        self.halt = threading.Event()
        # rows: t_s, role index (self.names), pid, VmRSS kB, RssAnon kB, RssShmem kB, fds
        self._rows = np.full((samples * MAX_PROCS, 7), np.nan)
        self._rec = np.full((samples, 2), np.nan)
        self.n_rows = self.n_rec = 0
        self.full = False  # a buffer filled up: the later samples were not kept
        self.names: list[str] = []
        self.roles: dict[int, str] = {root: "supervisor"}
        self.t_run: float | None = None  # monotonic s when the loop was first seen running
        self.skip: int | None = None  # a pid of the tree not to sample (the sampler's own)

    @property
    def rows(self) -> list[tuple]:
        """The process samples: (t_s, name, pid, VmRSS kB, RssAnon kB, RssShmem kB, fds)."""
        return [(r[0], self.names[int(r[1])], int(r[2]), *(int(v) for v in r[3:]))
                for r in self._rows[:self.n_rows]]

    @property
    def rec(self) -> list[tuple[float, int]]:
        """The recording folder's size: (t_s, bytes)."""
        return [(r[0], int(r[1])) for r in self._rec[:self.n_rec]]

    def _keep(self, t: float, name: str, pid: int, kb: dict, fds: int) -> None:
        if self.n_rows == len(self._rows):
            self.full = True
            return
        if name not in self.names:
            self.names.append(name)
        self._rows[self.n_rows] = (t, self.names.index(name), pid, kb["VmRSS"],
                                   kb.get("RssAnon", 0), kb.get("RssShmem", 0), fds)
        self.n_rows += 1

    def _state(self) -> str:
        try:
            return self.sup.status().get("state", "?")
        except Exception:  # the supervisor's words may come and go while it re-arms
            return "?"

    def run(self) -> None:
        while not self.halt.wait(self.period_s if self.t_run is not None else 0.2):
            if self._state() != "running":
                if self.t_run is None:
                    continue
                break  # the run is over: the closing processes are not sampled
            now = time.monotonic()
            if self.t_run is None:
                self.t_run = now
            t = now - self.t_run
            tree = {self.root: 0, **descendants(self.root)}
            tree.pop(self.skip, None)
            for pid, parent in tree.items():
                if self.roles.get(pid, "?") == "?":  # "?": not exec'd yet, ask again
                    self.roles[pid] = role(pid, parent, self.roles)
                kb, fds = _status_kb(pid), _fds(pid)
                if "VmRSS" in kb and fds is not None:
                    self._keep(t, self.roles[pid], pid, kb, fds)
            if self.n_rec < len(self._rec):
                self._rec[self.n_rec] = (t, _dir_bytes(self.rec_dir))
                self.n_rec += 1


class _Flag:
    """What the sampler process knows of the run's state: an event the bench sets."""

    def __init__(self, running):
        self.running = running

    def status(self) -> dict:
        return {"state": "running" if self.running.is_set() else "?"}


def _sampler_main(root, rec_dir, period_s, samples, running, done, conn) -> None:
    """Entry of the sampler process: sample root's tree (this process left out) from
    ``running`` until ``done``; send (rows, rec, full) on conn."""
    sm = Sampler(_Flag(running), Path(rec_dir), period_s, root, samples=samples)
    sm.skip, sm.halt = os.getpid(), done  # done also ends a sampler that never saw a run
    sm.run()
    conn.send((sm.rows, sm.rec, sm.full))


class Samples:
    """A sampler process's results, as ``report`` reads them."""

    def __init__(self, rows: list, rec: list, full: bool):
        self.rows, self.rec, self.full = rows, rec, full


def sample_apart(sup: Supervisor, rec_dir: Path, period_s: float, samples: int):
    """Start sampling this process's tree from a process of its own (so that the
    supervisor's memory holds the daemon only), and a thread here that tells it when the
    run is running and when it is over; returns ``finish()``, which gives the Samples."""
    ctx = mp.get_context("spawn")
    events = running, done = ctx.Event(), ctx.Event()
    mine, theirs = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_sampler_main, name="simrt-soak-sampler", daemon=True,
                       args=(os.getpid(), str(rec_dir), period_s, samples, running, done,
                             theirs))
    proc.start()
    theirs.close()
    halt = threading.Event()

    def tell() -> None:  # the run's state, polled as the in-process sampler did
        seen = False
        while not halt.wait(0.2):
            try:
                live = sup.status().get("state") == "running"
            except Exception:  # the supervisor's words may come and go while it re-arms
                continue
            if live and not seen:
                seen = True
                running.set()
            elif seen and not live:
                break
        done.set()

    th = threading.Thread(target=tell, name="soak-flags", daemon=True)
    th.start()

    def finish() -> Samples:
        halt.set()
        th.join(5)
        events[1].set()  # done; the pair stays referenced until the sampler has it (spawn)
        try:
            got = mine.recv() if mine.poll(30) else ([], [], False)
        except EOFError:  # the sampler died
            got = ([], [], False)
        proc.join(10)
        if proc.is_alive():
            proc.kill()
        return Samples(*got)

    return finish


def _slope_mb_per_10min(t: np.ndarray, kb: np.ndarray) -> float | None:
    if t.size < 3 or np.ptp(t) <= 0:
        return None
    return float(np.polyfit(t, kb, 1)[0] * 600.0 / 1024.0)


def _half(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the second half of the span of t."""
    keep = t >= t[0] + 0.5 * np.ptp(t) if t.size else t.astype(bool)
    return t[keep], y[keep]


def analyse(rows: list[tuple], warmup_s: float) -> dict:
    """Per process (name/pid) after the warm-up: RSS fit (MB per 10 min: VmRSS, and its
    RssAnon and RssShmem parts: private heap, shared segments touched), RSS at start and
    end (MB), descriptors at start and end and their change."""
    out: dict[str, dict] = {}
    keys = sorted({(r[1], r[2]) for r in rows}, key=lambda k: (k[0] != "supervisor", k))
    for name, pid in keys:
        a = np.array([r[0:1] + r[3:] for r in rows if r[2] == pid and r[0] >= warmup_s])
        if a.size == 0:
            continue
        t, rss, anon, shmem, fds = a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4]
        rises = np.diff(rss, prepend=rss[:1])
        at = int(np.argmax(rises))
        step = max(float(rises[at]), 0.0)
        label = name if sum(1 for k in keys if k[0] == name) == 1 else f"{name}:{pid}"
        out[label] = {
            "pid": pid, "samples": int(t.size), "span_s": round(float(np.ptp(t)), 1),
            "rss_mb_start": round(float(rss[0]) / 1024, 2),
            "rss_mb_end": round(float(rss[-1]) / 1024, 2),
            "rss_growth_mb_per_10min": _round(_slope_mb_per_10min(t, rss)),
            "anon_growth_mb_per_10min": _round(_slope_mb_per_10min(t, anon)),
            "shmem_growth_mb_per_10min": _round(_slope_mb_per_10min(t, shmem)),
            # the same fits over the second half: a leak keeps its slope, a warm-up fades
            "rss_growth_2nd_half_mb_per_10min": _round(_slope_mb_per_10min(*_half(t, rss))),
            # the largest rise between two samples, and when: a one-off (a heap extended
            # once) reads as a step with flat parts either side, a leak as a slope
            "rss_largest_step_mb": round(float(step) / 1024, 3),
            "rss_largest_step_at_s": round(float(t[at]), 1) if step > 0 else None,
            "anon_growth_2nd_half_mb_per_10min": _round(_slope_mb_per_10min(*_half(t, anon))),
            "fds_start": int(fds[0]), "fds_end": int(fds[-1]),
            "fd_leak": int(fds[-1] - fds[0])}
    return out


def _round(x: float | None, n: int = 3) -> float | None:
    return None if x is None else round(x, n)


def soak(duration: float = 600.0, period_s: float | None = None,
         warmup_s: float | None = None) -> dict:
    """Run the soak (duration in s of running, after arming) and return its report."""
    period_s = period_s or float(np.clip(duration / 120.0, 0.5, 5.0))
    warmup_s = warmup_s if warmup_s is not None else float(np.clip(0.1 * duration, 5.0, 60.0))
    with tempfile.TemporaryDirectory(prefix="simrt-soak-") as tmp:
        sup = Supervisor(embedded_rig(duration, tmp, foxglove={"port": 0}), env={},
                         out=Path(tmp))
        finish = sample_apart(sup, Path(tmp), period_s, int(duration / period_s) + 64)
        t0 = time.monotonic()
        code = sup.run()
        wall = time.monotonic() - t0
        sampler = finish()
        rec_end = _dir_bytes(Path(tmp))
    return report(sup.summary, code, sampler, duration, period_s, warmup_s, wall, rec_end)


def report(summary: dict, code: int, sampler: Sampler | Samples, duration: float, period_s: float,
           warmup_s: float, wall: float, rec_end: int) -> dict:
    """The soak's JSON: per process, totals, rates and goals."""
    procs = analyse(sampler.rows, warmup_s)
    rt = summary.get("rt") or {}
    can = (summary.get("bridges") or {}).get("can_bridge") or {}
    rec = summary.get("recording") or {}
    steps = int(rt.get("steps") or 0)
    minutes = steps * 5e-4 / 60.0 if steps else duration / 60.0  # the embedded dt 0.5 ms
    drops = {k: int(rec.get(k) or 0) for k in ("telemetry_dropped", "keyframes_dropped",
                                               "inputs_lost")}
    growth = {k: p["rss_growth_mb_per_10min"] for k, p in procs.items()}
    leaks = {k: p["fd_leak"] for k, p in procs.items()}
    rec_t = [r for r in sampler.rec if r[0] >= warmup_s]
    rec_rate = (float(np.polyfit([r[0] for r in rec_t], [r[1] for r in rec_t], 1)[0]) * 60 / 1e6
                if len(rec_t) >= 3 else None)
    worst = max((g for g in growth.values() if g is not None), default=None)
    goals = {
        "rss_growth_lt_1mb_per_10min": {
            "goal": f"< {RSS_GOAL_MB_PER_10MIN} MB per 10 min per process",
            "worst_mb_per_10min": worst,
            "over": {k: g for k, g in growth.items() if g is not None
                     and g >= RSS_GOAL_MB_PER_10MIN},
            "pass": worst is not None and worst < RSS_GOAL_MB_PER_10MIN},
        "no_drops": {"goal": "0 ring drops", "drops": sum(drops.values()),
                     "pass": sum(drops.values()) == 0},
        "no_fd_leak": {"goal": "0 leaked descriptors", "leaked": sum(leaks.values()),
                       "over": {k: v for k, v in leaks.items() if v > 0},
                       "pass": bool(leaks) and all(v <= 0 for v in leaks.values())}}
    return {
        "duration_s": duration, "wall_s": round(wall, 1), "exit_code": code,
        "reason": summary.get("reason"), "loop_state": summary.get("loop_state"),
        "scenario": "one continuous embedded run of duration_s (stop_below_m_s off): the "
                    "WSP brake to standstill, then standing braked; live view on, no client",
        "sample_period_s": period_s, "warmup_s": warmup_s,
        "sampled_s": round(max((r[0] for r in sampler.rows), default=0.0), 1),
        "sampler_full": sampler.full,
        "steps": steps, "run_minutes": round(minutes, 3),
        "processes": procs,
        "rss_growth_mb_per_10min": growth, "fd_leak": leaks,
        "recording": {"bytes_end": rec_end, "mb_per_min": _round(rec_rate), **drops},
        "ring_drops": sum(drops.values()),
        "overruns": rt.get("overruns"),
        "overruns_per_min": _round((rt.get("overruns") or 0) / minutes) if minutes else None,
        "can_stale_events": can.get("stale_events"),
        "can_stale_per_min": (_round((can.get("stale_events") or 0) / minutes)
                              if minutes and can else None),
        "can_rx_ok": can.get("rx_ok"), "can_rx_rejected": can.get("rx_rejected"),
        "goals": goals, "pass": all(g["pass"] for g in goals.values())}
