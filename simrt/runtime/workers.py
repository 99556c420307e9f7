"""Core layouts (``config/rt/*.toml``) and the pool of contact worker processes.

A layout names the dynamics process's core and wheels, and per worker its core, role and
wheels (wheel index 2 w + 0 left / 1 right, w the wheelset from the front). Wheels a
vehicle does not have are ignored; wheels no process lists are computed by the dynamics
process. Workers are spawned (never forked: the loop process holds locked memory and
compiled state), attach the shared segments and serve stages until told to quit.

Worker loss (``[policy] worker_loss``): ``inline`` computes a lost worker's wheels in the
dynamics process from then on; ``safe-stop`` faults the loop; ``respawn`` does what ``inline``
does and starts a replacement process from a helper thread (ordinary priority, so the loop
keeps its deadlines while Python spawns it), whose wheels go back to it between chunks once
it is ready (``Pool.rejoin``). Every layout gives the same bits, so neither changes the run.

With ``respawn`` and ``[policy] standby`` (the default), a hot standby is spawned with the
workers: attached, its kernels loaded, blocked on a pipe at ordinary priority (no CPU). The
first loss sends it the lost worker's index; it takes that worker's core, priority and
wheels at once (nothing is pickled or compiled in the loop process's time): back within
0.3-0.5 s, where a fresh spawn took 6 to 11 s on a loaded 2-core host. One standby per
run: a later loss spawns afresh. (Spawning the next standby from the running loop process
right after the first one took over stalled the loop past the daemon's 0.5 s heartbeat in
the fault matrix; not understood yet, so it is not done.)
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
import warnings
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from simrt.config import ROOT, ConfigError, Strict, read_toml, validate
from simrt.core import fields as F
from simrt.runtime import rt, shm
from simrt.runtime.exchange import serve


class ProcCfg(Strict):
    cpu: Annotated[int, Field(ge=0)] | None = None
    wheels: list[Annotated[int, Field(ge=0, le=63)]] = []


class WorkerCfg(ProcCfg):
    name: str
    role: Literal["contact", "track"] = "contact"


class RealtimeCfg(Strict):
    priority: Annotated[int, Field(ge=0, le=99)] = 80
    worker_priority: Annotated[int, Field(ge=0, le=99)] = 79
    spin_us: Annotated[float, Field(ge=0, le=1000)] = 0.0
    lock_memory: bool = True


class PolicyCfg(Strict):
    overrun: Literal["continue", "safe-stop"] = "continue"
    overrun_consecutive: Annotated[int, Field(ge=1)] = 10
    worker_loss: Literal["inline", "safe-stop", "respawn"] = "inline"
    loss_timeout_periods: Annotated[float, Field(gt=0, le=100)] = 2.0
    afap_loss_timeout_s: Annotated[float, Field(gt=0, le=60)] = 1.0
    standby: bool = True  # respawn: a hot standby takes a lost worker's place at once


class LayoutCfg(Strict):
    name: str
    description: str = ""
    wait: Literal["spin", "yield"] = "yield"
    dynamics: ProcCfg = ProcCfg()
    workers: list[WorkerCfg] = []
    realtime: RealtimeCfg = RealtimeCfg()
    policy: PolicyCfg = PolicyCfg()

    @model_validator(mode="after")
    def _once(self):
        seen: dict[int, str] = {}
        for who, p in [("dynamics", self.dynamics)] + [(f"workers.{w.name}", w)
                                                        for w in self.workers]:
            for k in p.wheels:
                if k in seen:
                    raise ValueError(f"wheel {k} listed by both {seen[k]} and {who}")
                seen[k] = who
        if len(self.workers) > 62:
            raise ValueError("at most 62 workers")
        return self


def load_layout(path, host: bool = True) -> LayoutCfg:
    """Read and validate a layout TOML (errors name the file, key and rule); for this host
    (``for_host``) unless ``host`` is False."""
    lay = validate(LayoutCfg, path, read_toml(path))
    return for_host(lay) if host else lay


def oversubscribed(layout: LayoutCfg, avail: set[int] | None = None) -> str | None:
    """Why the layout's spin waits cannot work here: more spinning processes (dynamics and
    workers) than the cores this process may run on (``avail``, default its affinity), so
    a waiter spins on the core its partner needs (seen: real-time factor 0.007). None when
    they can, or when the layout yields anyway."""
    avail = set(os.sched_getaffinity(0)) if avail is None else set(avail)
    n = 1 + len(layout.workers)
    if layout.wait != "spin" or n <= len(avail):
        return None
    return (f"layout {layout.name}: {n} spinning processes on {len(avail)} core(s) "
            f"(wait = \"spin\" needs a core each): its waits yield instead")


def for_host(layout: LayoutCfg, avail: set[int] | None = None) -> LayoutCfg:
    """The layout as this host can run it: spin waits turned to yield when oversubscribed
    (a RuntimeWarning says why)."""
    why = oversubscribed(layout, avail)
    if why is None:
        return layout
    warnings.warn(why, RuntimeWarning, stacklevel=2)
    return layout.model_copy(update={"wait": "yield"})


def owners(layout: LayoutCfg, n_wheels: int) -> np.ndarray:
    """owner[k]: index of the worker computing wheel k, -1 for the dynamics process."""
    own = np.full(n_wheels, -1, dtype=np.int64)
    for j, w in enumerate(layout.workers):
        for k in w.wheels:
            if k < n_wheels:
                own[k] = j
    return own


def cpus(layout: LayoutCfg) -> list[int]:
    """Every core the layout names."""
    out = [layout.dynamics.cpu] + [w.cpu for w in layout.workers]
    return sorted({c for c in out if c is not None})


WAKE_MARGIN_NS = 30_000  # an idle worker wakes this long before the next deadline


def _pin(cpu, priority) -> None:
    """A worker's core and FIFO priority (the supervisor reports the host's limits once)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if cpu is not None:
            rt.set_affinity([cpu])
        rt.set_fifo(priority)


def _serve_as(k, M, data, ctl, wheels, spin):
    """Serve as worker k until quit, its pid in its control line; exit status 0 when told
    to quit, 1 when evicted (its state set to gone) or orphaned."""
    ctl[shm.worker_base(k) + F.WK_PID] = os.getpid()
    serve(M, data, ctl, k, np.asarray(wheels, dtype=np.int64), spin, WAKE_MARGIN_NS)
    raise SystemExit(0 if ctl[F.X_CMD] == F.X_CMD_QUIT else 1)


def _worker_main(k, M, data_name, n_data, ctl_name, n_ctl, wheels, spin, cpu, priority):
    """Entry of a spawned worker: pin, attach, serve until quit (runs in the child)."""
    _pin(cpu, priority)
    data = shm.Segment.attach(data_name, n_data, np.float64)
    ctl = shm.Segment.attach(ctl_name, n_ctl, np.int64)
    _serve_as(k, M, data.array, ctl.array, wheels, spin)


def _standby_main(conn, M, data_name, n_data, ctl_name, n_ctl, slots, spin, cpus_free):
    """Entry of a hot standby: attach, load the serve kernel, report ready, then wait (no
    CPU) for the index of the worker to replace and serve as it; exits 0 when the pool
    closes the pipe first. slots: per worker (wheels, cpu, priority); cpus_free: the cores
    the loop process had before it pinned itself."""
    # spawned from the loop's thread it inherits its priority and core: ordinary, any core
    for reset in (lambda: os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0)),
                  lambda: os.sched_setaffinity(0, cpus_free)):
        try:
            reset()
        except (OSError, AttributeError, ValueError):
            pass
    try:
        data = shm.Segment.attach(data_name, n_data, np.float64)
        ctl = shm.Segment.attach(ctl_name, n_ctl, np.int64)
    except FileNotFoundError:  # the run ended (its segments gone) while it started
        raise SystemExit(0) from None
    idle = np.zeros_like(ctl.array)  # a control block that says quit: serve returns at once
    idle[F.X_CMD] = F.X_CMD_QUIT
    serve(M, data.array, idle, 0, np.asarray(slots[0][0], dtype=np.int64), spin,
          WAKE_MARGIN_NS)
    try:
        conn.send("ready")
        k = int(conn.recv())
    except (EOFError, OSError):  # the pool closed first
        raise SystemExit(0) from None
    wheels, cpu, priority = slots[k]
    _pin(cpu, priority)
    _serve_as(k, M, data.array, ctl.array, wheels, spin)


def _end_standby(proc: BaseProcess, conn, wait_s: float = 5.0) -> None:
    """Close a standby's pipe (its recv ends: it exits 0); kill it if it lingers."""
    conn.close()
    proc.join(wait_s)
    if proc.is_alive():
        proc.kill()
        proc.join(5)


class Pool:
    """The worker processes of a layout, serving the Data segment through the control one.

    ``start`` spawns them and waits until every worker is ready (compiled and attached).
    """

    def __init__(self, layout: LayoutCfg, M: tuple, data: shm.Segment, ctl: shm.Segment,
                 n_wheels: int, realtime: bool = True):
        self.layout, self.M, self.data, self.ctl = layout, M, data, ctl
        self.realtime = realtime  # afap runs leave the workers' scheduling alone
        self.owner = owners(layout, n_wheels)
        self.procs: list[BaseProcess] = []
        self.lost: set[int] = set()
        self._spawning: dict[int, BaseProcess | Exception | None] = {}
        self.failed: list[str] = []  # replacements that did not start
        self._standby: tuple[BaseProcess, object] | None = None  # (process, its pipe)
        self._cpus_free = sorted(os.sched_getaffinity(0))  # before the loop pins itself
        self.standbys_used = 0
        self.standby_failed: list[str] = []  # standbys that died or did not start

    @property
    def wants_standby(self) -> bool:
        pol = self.layout.policy
        return bool(self.layout.workers) and pol.worker_loss == "respawn" and pol.standby

    @property
    def spin(self) -> bool:
        return self.layout.wait == "spin"

    def _wheels(self, k: int) -> list[int]:
        """Worker k's wheels that the vehicle has."""
        return [x for x in self.layout.workers[k].wheels if x < self.owner.shape[0]]

    def _spawn(self, k: int) -> BaseProcess:
        w, c = self.layout.workers[k], self.ctl.array
        wheels = self._wheels(k)
        p = mp.get_context("spawn").Process(
            target=_worker_main, name=f"simrt-{w.name}", daemon=True,
            args=(k, self.M, self.data.name, self.data.array.shape[0], self.ctl.name,
                  c.shape[0], wheels, self.spin, w.cpu if self.realtime else None,
                  self.layout.realtime.worker_priority if self.realtime else 0))
        p.start()
        return p

    def _spawn_standby(self) -> None:
        """Spawn the hot standby (``_standby_main``); it reports ready on its pipe."""
        ctx = mp.get_context("spawn")
        mine, theirs = ctx.Pipe()
        prio = self.layout.realtime.worker_priority if self.realtime else 0
        slots = [(self._wheels(k), w.cpu if self.realtime else None, prio)
                 for k, w in enumerate(self.layout.workers)]
        p = ctx.Process(target=_standby_main, name="simrt-standby", daemon=True,
                        args=(theirs, self.M, self.data.name, self.data.array.shape[0],
                              self.ctl.name, self.ctl.array.shape[0], slots, self.spin,
                              self._cpus_free))
        p.start()
        theirs.close()
        self._standby = (p, mine)

    def standby_pid(self) -> int | None:
        """The waiting standby's pid (None: none, or not started)."""
        sb = self._standby
        return sb[0].pid if sb is not None and sb[0].is_alive() else None

    def start(self, timeout_s: float = 120.0) -> None:
        c = self.ctl.array
        c[F.X_N_WORKERS] = len(self.layout.workers)
        self.procs = [self._spawn(k) for k in range(len(self.layout.workers))]
        if self.wants_standby:
            self._spawn_standby()
        t_end = time.monotonic() + timeout_s
        for k, p in enumerate(self.procs):
            while c[shm.worker_base(k) + F.WK_STATE] != F.WK_STATE_READY:
                if not p.is_alive():
                    self.close()
                    raise RuntimeError(f"contact worker {self.layout.workers[k].name} exited "
                                       f"with code {p.exitcode} before it was ready")
                if time.monotonic() > t_end:
                    self.close()
                    raise RuntimeError(f"contact worker {self.layout.workers[k].name} not "
                                       f"ready after {timeout_s:g} s")
                time.sleep(0.01)
        sb = self._standby
        if sb is not None:  # loaded beside the workers: ready too, for the first loss
            while not sb[1].poll(0.01):
                if not sb[0].is_alive() or time.monotonic() > t_end:
                    self.standby_failed.append(
                        f"start: exited with code {sb[0].exitcode}" if not sb[0].is_alive()
                        else f"start: not ready after {timeout_s:g} s")
                    self._drop_standby()  # a loss then spawns afresh
                    return
            sb[1].recv()

    def _drop_standby(self) -> None:
        sb, self._standby = self._standby, None
        if sb is not None:
            _end_standby(*sb)

    def respawn(self, k: int) -> None:
        """Start a replacement for lost worker k (reaped): the hot standby where there is
        one (the first loss of a run), else a fresh process from a helper thread; it serves
        nothing until ``rejoin`` hands its wheels back."""
        if k in self._spawning:
            return
        base = shm.worker_base(k)
        c = self.ctl.array
        c[base + F.WK_PID] = 0
        c[base + F.WK_STATE] = F.WK_STATE_STARTING
        sb, self._standby = self._standby, None
        if sb is not None:
            try:
                if not sb[0].is_alive():
                    raise OSError(f"exited with code {sb[0].exitcode}")
                sb[1].send(k)
            except OSError as e:  # dead or its pipe broken: a fresh spawn
                self.standby_failed.append(f"for {self.layout.workers[k].name}: {e}")
                _end_standby(*sb, wait_s=0.0)
            else:
                sb[1].close()  # it has its index; it reads the pipe no more
                self._spawning[k] = sb[0]
                self.standbys_used += 1
                return
        self._spawning[k] = None

        def go():
            try:  # the thread inherits the loop's FIFO priority: spawning must not hold it
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except (OSError, AttributeError):
                pass
            try:
                self._spawning[k] = self._spawn(k)
            except Exception as e:  # noqa: BLE001 (reported; the wheels stay inline)
                self._spawning[k] = e

        threading.Thread(target=go, name=f"respawn-{k}", daemon=True).start()

    def rejoin(self) -> list[int]:
        """Hand the wheels back to replacements that are ready (between chunks only); their
        indices. A replacement that failed to start is dropped (its wheels stay inline)."""
        back = []
        for k, p in list(self._spawning.items()):
            if isinstance(p, Exception) or (p is not None and not p.is_alive()):
                del self._spawning[k]
                self.failed.append(f"{self.layout.workers[k].name}: {p!r}")
                continue
            if p is None or self.ctl.array[shm.worker_base(k) + F.WK_STATE] != F.WK_STATE_READY:
                continue
            del self._spawning[k]
            old, self.procs[k] = self.procs[k], p
            old.join(0)
            self.owner[self._wheels(k)] = k
            self.lost.discard(k)
            back.append(k)
        return back

    def pids(self) -> list[int]:
        return [p.pid for p in self.procs]

    def reap(self, lost_mask: int) -> list[str]:
        """Kill the workers of a lost mask (evicted by the step); their names."""
        names = []
        for k, p in enumerate(self.procs):
            if lost_mask & (1 << k) and k not in self.lost:
                self.lost.add(k)
                names.append(self.layout.workers[k].name)
                if p.is_alive():  # joined in close(): no wait inside a run
                    os.kill(p.pid, signal.SIGKILL)
        return names

    def close(self) -> None:
        """Tell the workers to quit, wait for them (kill what does not exit)."""
        if self.ctl.array is not None:
            self.ctl.array[F.X_CMD] = F.X_CMD_QUIT
        t_end = time.monotonic() + 10
        while any(p is None for p in self._spawning.values()) and time.monotonic() < t_end:
            time.sleep(0.01)  # a replacement still being spawned: wait for it, then stop it
        procs = self.procs + [p for p in self._spawning.values() if isinstance(p, BaseProcess)]
        self._spawning = {}
        for p in procs:
            p.join(5)
            if p.is_alive():
                p.kill()
                p.join(5)
        self.procs = []
        self._drop_standby()


def host_layout(spare: int = 1, avail: set[int] | None = None) -> str:
    """The shipped layout (config/rt/) with the most contact workers that this host holds:
    every core it names is one this process may run on (``avail``, default its affinity)
    and ``spare`` more are left for the bridges, the ECUs and the recorder. "inline" when
    none does (a two-core layout on a two-core host would leave the rest no core)."""
    avail = set(os.sched_getaffinity(0)) if avail is None else set(avail)
    best, most = "inline", 0
    for path in sorted((ROOT / "config" / "rt").glob("*.toml")):
        lay = load_layout(path, host=False)
        need = set(cpus(lay)) or {0}
        if need <= avail and len(avail - need) >= spare and len(lay.workers) > most:
            best, most = lay.name, len(lay.workers)
    return best


def layout_path(name_or_path: str) -> Path:
    """A layout by file path or by name in config/rt/; "auto" is ``host_layout()``."""
    if name_or_path == "auto":
        name_or_path = host_layout()
    p = Path(name_or_path)
    if p.exists():
        return p
    q = ROOT / "config" / "rt" / f"{name_or_path}.toml"
    if q.exists():
        return q
    raise ConfigError(f"{name_or_path}: layout not found (a file, or a name in config/rt/)")
