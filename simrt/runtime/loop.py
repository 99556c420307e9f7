"""The fixed-step loop: lifecycle, absolute deadlines, RT statistics, overrun policy.

Lifecycle: configured -> armed (segments created, workers ready, compiled, memory locked,
GC frozen) -> running -> stopped | faulted; a stopped loop may run again until it is
closed. The steps run in one compiled call per chunk
(``run_rt``): per step it sleeps to the absolute deadline (clock_nanosleep TIMER_ABSTIME on
CLOCK_MONOTONIC, then an optional spin), steps the model (``exchange.pool_step``), and
records compute time and lateness in 1 µs histograms; nothing is allocated per step.
Deadlines advance by one period per step (``next += period``); a step that ends after the
next deadline is an overrun, and the periods already gone are skipped and counted (as
cyclictest does), so one stall is one late sample and the simulation then lags the wall
clock by the missed periods (``missed_periods``). Between chunks (0.1 s by
default) Python drains the telemetry rows and reaps lost workers.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from simrt.core import fields as F
from simrt.core.unmanaged import model, unmanaged
from simrt.runtime import rt, shm
from simrt.runtime.exchange import pool_step
from simrt.runtime.io import N_LOCK, IoPort, Lifecycle
from simrt.runtime.ring import push, zeros_ring
from simrt.runtime.shm import (
    clock_ns,
    load_acquire,
    seq_begin,
    seq_end,
    seq_read,
    sleep_until_ns,
    store_release,
)
from simrt.runtime.workers import LayoutCfg, Pool
from simrt.vehicle import traces
from simrt.vehicle.model import Model

# why the loop's last call ended (RT_REASON), for people
REASONS = dict(zip(F.END_REASONS, ("done", "stop request", "NaN in the state",
                                   "consecutive overruns", "contact worker lost",
                                   "inputs ring full (an input would be lost)",
                                   "derailment limit"), strict=True))


def reason(code: int) -> str:
    """The text of an RT_REASON code."""
    return REASONS[F.END_REASONS[int(code)]]


@njit(cache=True)
def _wait(deadline, spin_ns):
    """Sleep until deadline (ns), the last spin_ns by busy-waiting; returns the wake time."""
    if spin_ns > 0:
        t = deadline - spin_ns
        while clock_ns() < t and sleep_until_ns(t) == 4:  # EINTR: sleep again
            pass
        now = clock_ns()
        while now < deadline:
            now = clock_ns()
        return now
    while sleep_until_ns(deadline) == 4:
        pass
    return clock_ns()


class Clock(NamedTuple):
    """The loop's own arrays (int64): the control segment, the wheels' owners, the RT
    counters and the histograms."""

    ctl: np.ndarray  # control segment (fields.CTL_FIELDS, then WORKER_FIELDS lines)
    owner: np.ndarray  # (n_wheels,): the worker computing each wheel, -1 this process
    rts: np.ndarray  # (len(RT_FIELDS),) clock and counters, kept between calls
    hc: np.ndarray  # (RT_BINS,) compute-time histogram, 1 us bins
    hl: np.ndarray  # (RT_BINS,) lateness histogram, 1 us bins


class Trace(NamedTuple):
    """The run's trace rows of one call (vehicle.traces)."""

    idx: np.ndarray  # (columns,) int64 Data indices (traces.index)
    rows: np.ndarray  # (rows, columns) float64 the call's samples
    dec: int  # a row every dec steps (0: none)


class Io(NamedTuple):
    """The I/O snapshots (simrt.runtime.io) and where their blocks are in Data."""

    io: np.ndarray  # float64: inputs, their scratch, outputs, the rig block
    lock: np.ndarray  # int64 seqlock words (fields.IOLOCK_LINES)
    n_in: int  # input words: the in_axle and in_global blocks
    at_in: int  # Data offset of in_axle
    n_out: int  # output words: the out_wheel, out_axle and out_veh blocks
    at_out: int  # Data offset of out_wheel
    at_time: int  # Data offsets of the time and the step counter (fields.A_TIME, A_STEP)
    at_step: int


class Rec(NamedTuple):
    """What the loop records into the rings (simrt.record.session; stand-ins when off)."""

    on: bool  # recording
    key_every: int  # a keyframe every so many steps
    con_every: int  # a contact row every so many steps
    con_at: int  # Data offset of out_wheel (the contact row's values)
    tel_ctl: np.ndarray  # telemetry ring: control words, body, scratch row
    tel_body: np.ndarray
    tel_row: np.ndarray
    inp_ctl: np.ndarray  # inputs ring (step, input index, value)
    inp_body: np.ndarray
    inp_row: np.ndarray
    key_ctl: np.ndarray  # keyframes ring (the whole Data)
    key_body: np.ndarray
    con_ctl: np.ndarray  # contact ring (step, t, out_wheel)
    con_body: np.ndarray
    con_row: np.ndarray


@njit(cache=True)
def _inputs(d, io, rts, rec):
    """Read the inputs snapshot (seqlock) into d's input blocks; keep the last if busy.

    When recording, every input that changed goes to the inputs ring with the step from
    whose start it holds; False when the ring could not take it (a fault).
    """
    n_in, at = io.n_in, io.at_in
    if n_in == 0:
        return True
    if not seq_read(io.lock, F.IO_IN, io.io[0:n_in], io.io[n_in:2 * n_in], 16):
        rts[F.RT_INPUT_BUSY] += 1
        return True
    ok = True
    row = rec.inp_row
    for k in range(n_in):
        v = io.io[n_in + k]
        if rec.on and v != d[at + k]:
            row[0], row[1], row[2] = d[io.at_step], k, v
            ok &= push(rec.inp_ctl, rec.inp_body, row)
        d[at + k] = v
    return ok


@njit(cache=True)
def _outputs(d, io):
    """Publish time, step and the output blocks as one seqlock-consistent snapshot."""
    o = 2 * io.n_in
    s = seq_begin(io.lock, F.IO_OUT)
    io.io[o] = d[io.at_time]
    io.io[o + 1] = d[io.at_step]
    for k in range(io.n_out):
        io.io[o + 2 + k] = d[io.at_out + k]
    seq_end(io.lock, F.IO_OUT, s)


@njit(cache=True)
def _record(d, io, tr, rec):
    """Push the step's telemetry row, keyframe and contact row when the step counter is a
    multiple of tr.dec, rec.key_every and rec.con_every (the contact row: step, t, then the
    out_wheel block)."""
    step = int(d[io.at_step])
    if tr.dec > 0 and step % tr.dec == 0:
        row = rec.tel_row
        row[0], row[1] = d[io.at_step], d[io.at_time]
        for j in range(tr.idx.shape[0]):
            row[2 + j] = d[tr.idx[j]]
        push(rec.tel_ctl, rec.tel_body, row)
    if rec.key_every > 0 and step % rec.key_every == 0:
        push(rec.key_ctl, rec.key_body, d)
    if rec.con_every > 0 and step % rec.con_every == 0:
        row = rec.con_row
        row[0], row[1] = d[io.at_step], d[io.at_time]
        for j in range(row.shape[0] - 2):
            row[2 + j] = d[rec.con_at + j]
        push(rec.con_ctl, rec.con_body, row)


@njit(cache=True, nogil=True)  # no GIL held: a respawn thread may run between steps
def run_rt(M, d, clk, n, tr, io, rec):
    """Up to n steps at the period of clk.rts (afap when 0); returns the steps done.

    Each period: read the inputs snapshot, step, publish the outputs snapshot (both under
    seqlocks, ``Io``), record (``Rec``), and every tr.dec steps copy the trace columns into
    the next row of tr.rows. clk: the control segment, owners, counters and histograms
    (``Clock``). Why it ended: clk.rts[RT_REASON].
    """
    M, d = model(M), unmanaged(d)  # no reference counting inside (simrt.core.unmanaged)
    ctl, rts, hc, hl = clk.ctl, clk.rts, clk.hc, clk.hl
    period = rts[F.RT_PERIOD_NS]
    spin = rts[F.RT_SPIN] == 1
    last = hc.shape[0] - 1
    rows = 0
    rts[F.RT_REASON] = F.RT_REASON_DONE
    if period > 0:  # idle workers sleep until just before it
        store_release(ctl, F.X_WAKE_NS, rts[F.RT_NEXT_NS])
    i = 0
    while i < n:
        if load_acquire(ctl, F.X_STOP) != 0:
            rts[F.RT_REASON] = F.RT_REASON_STOP
            break
        if period > 0:
            deadline = rts[F.RT_NEXT_NS]
            t0 = _wait(deadline, rts[F.RT_SPIN_NS])
            late = t0 - deadline
        else:
            t0 = clock_ns()
            late = 0
        in_ok = _inputs(d, io, rts, rec)
        status, lost = pool_step(M, d, ctl, clk.owner, spin, rts[F.RT_TIMEOUT_NS])
        _outputs(d, io)
        if rec.on:
            _record(d, io, tr, rec)
        t1 = clock_ns()
        comp = t1 - t0
        hc[min(comp // 1000, last)] += 1
        hl[min(max(late, 0) // 1000, last)] += 1
        rts[F.RT_COMPUTE_MAX_NS] = max(rts[F.RT_COMPUTE_MAX_NS], comp)
        rts[F.RT_LATE_MAX_NS] = max(rts[F.RT_LATE_MAX_NS], late)
        rts[F.RT_STEPS] += 1
        rts[F.RT_STATUS] |= status
        if status:  # how many steps carried each flag, not only whether one did
            rts[F.RT_N_NAN] += (status & F.STATUS_NAN) != 0
            rts[F.RT_N_DERAIL] += (status & F.STATUS_DERAIL) != 0
            rts[F.RT_N_LOSS] += (status & F.STATUS_LOSS) != 0
            rts[F.RT_N_KERNEL] += (status & F.STATUS_KERNEL) != 0
            rts[F.RT_N_COARSE] += (status & F.STATUS_COARSE) != 0
        rts[F.RT_LOST] |= lost
        i += 1
        if tr.dec > 0 and rts[F.RT_STEPS] % tr.dec == 0 and rows < tr.rows.shape[0]:
            for j in range(tr.idx.shape[0]):
                tr.rows[rows, j] = d[tr.idx[j]]
            rows += 1
        if period > 0:
            nxt = deadline + period
            if t1 > nxt:  # overrun: skip the periods already gone (as cyclictest does)
                rts[F.RT_OVERRUNS] += 1
                rts[F.RT_CONSECUTIVE] += 1
                rts[F.RT_WORST_CONSECUTIVE] = max(rts[F.RT_WORST_CONSECUTIVE],
                                                  rts[F.RT_CONSECUTIVE])
                while nxt < t1:
                    nxt += period
                    rts[F.RT_MISSED] += 1
            else:
                rts[F.RT_CONSECUTIVE] = 0
            rts[F.RT_NEXT_NS] = nxt
            # Only now, with the overrun skip applied: a worker reading it early sees this
            # step's deadline (past, so it polls on); published before the step, it slept
            # through the next step's start after every overrun (a full period lost each).
            store_release(ctl, F.X_WAKE_NS, nxt)
        if status & F.STATUS_NAN:
            rts[F.RT_REASON] = F.RT_REASON_NAN
            break
        if not in_ok:
            rts[F.RT_REASON] = F.RT_REASON_INPUT_LOST
            break
        if status & F.STATUS_DERAIL and rts[F.RT_DERAIL_STOP] == 1:
            rts[F.RT_REASON] = F.RT_REASON_DERAIL
            break
        lim = rts[F.RT_OVERRUN_LIMIT]
        if lim > 0 and rts[F.RT_CONSECUTIVE] >= lim:
            rts[F.RT_REASON] = F.RT_REASON_OVERRUN
            break
        if lost and rts[F.RT_LOSS_STOP] == 1:
            rts[F.RT_REASON] = F.RT_REASON_LOST
            break
    rts[F.RT_TEL_ROWS] = rows
    return i


def percentiles(hist: np.ndarray, qs=(50.0, 99.0, 99.9)) -> dict:
    """Percentiles (µs, bin upper edges) of a 1 µs histogram."""
    total = int(hist.sum())
    if total == 0:
        return {f"p{q:g}": None for q in qs}
    cum = np.cumsum(hist)
    return {f"p{q:g}": float(np.searchsorted(cum, q / 100.0 * total) + 1) for q in qs}


def counters(rts: np.ndarray, hc: np.ndarray, hl: np.ndarray) -> dict:
    """What a reader reports of the RT counters (RT_FIELDS) and the compute and lateness
    histograms: steps, period, overruns, missed periods, status bits, percentiles (µs)."""
    return {"period_us": rts[F.RT_PERIOD_NS] / 1e3, "steps": int(rts[F.RT_STEPS]),
            "compute_us": {**percentiles(hc), "max": rts[F.RT_COMPUTE_MAX_NS] / 1e3},
            "lateness_us": {**percentiles(hl), "max": rts[F.RT_LATE_MAX_NS] / 1e3},
            "overruns": int(rts[F.RT_OVERRUNS]), "missed_periods": int(rts[F.RT_MISSED]),
            "status": int(rts[F.RT_STATUS])}


@dataclass
class Loop:
    """One model on one layout through its lifecycle (see the module docstring)."""

    model: Model
    d0: np.ndarray
    layout: LayoutCfg
    realtime: bool = True
    state: Lifecycle = Lifecycle.CONFIGURED
    applied: list = field(default_factory=list)  # what rt.prepare could set up
    events: list = field(default_factory=list)  # (kind, detail) as they happened
    session: object = field(default=None, repr=False)  # a recording's Session or Client
    rig_safe: dict = field(default_factory=dict)  # rig outputs' safe values (bridges apply)
    derail_stop: bool = False  # fault at the derailment limit (the daemon's runs do)
    tel_dec: int = 0  # telemetry decimation of the recording (steps)
    # while armed: shared segments, the pool, the compiled loop's arguments
    data: shm.Segment | None = field(default=None, init=False, repr=False)
    ctl: shm.Segment | None = field(default=None, init=False, repr=False)
    io: shm.Segment | None = field(default=None, init=False, repr=False)
    iolock: shm.Segment | None = field(default=None, init=False, repr=False)
    clk: shm.Segment | None = field(default=None, init=False, repr=False)  # rts, hc, hl
    port: IoPort | None = field(default=None, init=False, repr=False)
    pool: Pool | None = field(default=None, init=False, repr=False)
    clock: Clock | None = field(default=None, init=False, repr=False)
    io_arrays: Io | None = field(default=None, init=False, repr=False)
    warnings: list = field(default_factory=list, init=False)  # what arming warned about
    worker_losses: int = field(default=0, init=False)
    rejoined: int = field(default=0, init=False)
    _sched: tuple | None = field(default=None, init=False, repr=False)  # scheduling before arm

    @property
    def rts(self) -> np.ndarray:
        """The RT counters (fields.RT_FIELDS)."""
        return self.clock.rts

    def _event(self, kind: str, detail: str = "") -> None:
        self.events.append((kind, detail))
        if self.session is not None:
            d = self.data.array if self.data is not None else self.d0
            adr = self.model.adr
            self.session.event(int(d[adr[F.A_STEP]]), float(d[adr[F.A_TIME]]), kind, detail)

    def _rec(self, tr_width: int) -> Rec:
        """The ring arguments of run_rt (stand-ins when nothing is recorded)."""
        s = self.session
        if s is None:
            c, b = zeros_ring()
            return Rec(False, 0, 0, 0, c, b, np.zeros(1), c, b, np.zeros(3), c, b, c, b,
                       np.zeros(3))
        return Rec(True, int(s.keyframe_every), int(s.contact_every),
                   self.model.layout.blocks["out_wheel"].offset, s.tel.ctl, s.tel.body,
                   np.zeros(s.tel.body.shape[1]), s.inp.ctl, s.inp.body, np.zeros(3),
                   s.key.ctl, s.key.body, s.con.ctl, s.con.body,
                   np.zeros(s.con.body.shape[1]))

    def arm(self) -> None:
        """Segments, workers, compiled code, memory lock, GC frozen: ready to run."""
        if self.state != Lifecycle.CONFIGURED:
            raise RuntimeError(f"arm: the loop is {self.state.name.lower()}, not configured")
        nw = 2 * self.model.M.wheelsets.shape[0]
        self.data = shm.Segment.create("data", self.d0.shape[0], np.float64)
        self.data.array[:] = self.d0
        self.ctl = shm.Segment.create("ctl", shm.ctl_words(len(self.layout.workers)),
                                      np.int64)
        lay = self.model.layout.blocks
        a_in, a_out = lay["in_axle"], lay["out_wheel"]
        n_in = lay["in_axle"].size + lay["in_global"].size
        n_out = lay["patches"].offset - a_out.offset  # out_wheel, out_axle, out_veh
        n_axles = self.model.M.wheelsets.shape[0]
        rig = list(self.rig_safe)
        self.io = shm.Segment.create("io", IoPort.size(n_axles, rig), np.float64)
        self.io.array[:n_in] = self.d0[a_in.offset:a_in.offset + n_in]
        self.iolock = shm.Segment.create("iolock", N_LOCK, np.int64)
        self.port = IoPort(self.io.array, self.iolock.array, n_axles, rig)
        assert self.port.n_in == n_in and self.port.n_out == 2 + n_out  # one field table
        adr = self.model.adr
        self.io_arrays = Io(self.io.array, self.iolock.array, n_in, a_in.offset, n_out,
                            a_out.offset, int(adr[F.A_TIME]), int(adr[F.A_STEP]))
        self.pool = Pool(self.layout, self.model.M, self.data, self.ctl, nw, self.realtime)
        dt = self.model.settings["dt"]
        pol = self.layout.policy
        # the counters and histograms in one shared segment: the supervisor's live view
        # reads them while the loop runs (clock_spec); copied out at the close
        n_rt = len(F.RT_FIELDS)
        self.clk = shm.Segment.create("clock", n_rt + 2 * F.RT_BINS, np.int64)
        words = self.clk.array
        rts = words[:n_rt]
        rts[F.RT_PERIOD_NS] = round(dt * 1e9) if self.realtime else 0
        rts[F.RT_SPIN_NS] = round(self.layout.realtime.spin_us * 1e3)
        tmo = pol.loss_timeout_periods * dt if self.realtime else pol.afap_loss_timeout_s
        rts[F.RT_TIMEOUT_NS] = round(tmo * 1e9)
        rts[F.RT_SPIN] = int(self.layout.wait == "spin")
        rts[F.RT_OVERRUN_LIMIT] = pol.overrun_consecutive if pol.overrun == "safe-stop" else 0
        rts[F.RT_LOSS_STOP] = int(pol.worker_loss == "safe-stop")
        rts[F.RT_DERAIL_STOP] = int(self.derail_stop)
        self.clock = Clock(self.ctl.array, self.pool.owner, rts,
                           words[n_rt:n_rt + F.RT_BINS], words[n_rt + F.RT_BINS:])
        try:
            self.pool.start()
        except Exception:
            self._release()
            raise
        self._warm()
        rtc = self.layout.realtime
        cpu = self.layout.dynamics.cpu
        self._sched = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.applied = rt.prepare(priority=rtc.priority if self.realtime else 0,
                                      cpus=[cpu] if cpu is not None and self.realtime
                                      else None,
                                      lock=rtc.lock_memory and self.realtime, gc_freeze=True)
        self.warnings = [str(w.message) for w in caught]
        self.state = Lifecycle.ARMED
        if self.session is not None:
            self.session.key.push(self.data.array)  # the initial keyframe
        self._event("armed")

    def _warm(self) -> None:
        """Load (or compile) run_rt with zero steps: the first real step pays nothing."""
        idx, _ = traces.index(self.model)
        clk = self.clock._replace(rts=self.clock.rts.copy())
        run_rt(self.model.M, self.data.array, clk, 0, Trace(idx, np.zeros((1, len(idx))), 0),
               self.io_arrays, self._rec(len(idx)))

    @property
    def d(self) -> np.ndarray:
        """The live Data buffer (shared memory while armed)."""
        return self.data.array

    def run(self, n: int, dec: int, on_chunk=None, chunk: int = 200,
            keep_trace: bool = True) -> np.ndarray:
        """Run up to n steps in chunks; returns the trace rows (every dec steps, columns of
        ``vehicle.traces.index``).

        on_chunk(loop), called between chunks, returning True stops the run. keep_trace False
        (the daemon: its recording holds the trace) keeps no rows, so the memory of a run of
        any length stays bounded; the rows returned are then none.
        """
        if self.state not in (Lifecycle.ARMED, Lifecycle.STOPPED) or self.data is None:
            raise RuntimeError(f"run: the loop is {self.state.name.lower()}, not armed")
        self.state = Lifecycle.RUNNING
        self._event("running")
        idx, _ = traces.index(self.model)
        rec = self._rec(len(idx))
        if self.session is not None and dec != self.tel_dec:
            raise ValueError(f"run: dec {dec} differs from the recording's {self.tel_dec}")
        rts = self.rts
        if rts[F.RT_PERIOD_NS] > 0:
            rts[F.RT_NEXT_NS] = rt.monotonic_ns() + rts[F.RT_PERIOD_NS]
        chunk = max(chunk, dec) // max(dec, 1) * max(dec, 1)
        tr = Trace(idx, np.zeros((chunk // max(dec, 1) + 1, len(idx))), dec)
        rows = []
        done = 0
        adr = self.model.adr
        while done < n:
            k = run_rt(self.model.M, self.data.array, self.clock, min(chunk, n - done), tr,
                       self.io_arrays, rec)
            done += k
            if keep_trace:
                rows.append(tr.rows[:rts[F.RT_TEL_ROWS]].copy())
            if self.session is not None:
                d = self.data.array
                self.session.rt(int(d[adr[F.A_STEP]]), float(d[adr[F.A_TIME]]), rts)
            if rts[F.RT_LOST]:
                self._losses(int(rts[F.RT_LOST]))
            code = int(rts[F.RT_REASON])
            if code != F.RT_REASON_DONE:
                stopped = code == F.RT_REASON_STOP
                self.state = Lifecycle.STOPPED if stopped else Lifecycle.FAULTED
                if not stopped:
                    self.safe_state(reason(code))  # the rig first
                self._event(self.state.name.lower(), reason(code))
                break
            if on_chunk is not None and on_chunk(self) is True:
                break
        if self.state == Lifecycle.RUNNING:
            self.state = Lifecycle.STOPPED
            self._event("stopped", "done")
        return np.concatenate(rows) if rows else np.zeros((0, len(idx)))

    def set_input(self, block: str, row: int, field: int, value: float) -> None:
        """Set one input (e.g. ``("in_global", 0, F.GI_BRAKE_DEMAND)``) for the next step.

        Inputs reach the loop only through the inputs snapshot (one writer: this process
        or a bridge); a write to the live Data's input blocks would be overwritten.
        """
        b = self.model.layout.blocks[block]
        at = b.offset - self.model.layout.blocks["in_axle"].offset + row * len(b.fields) + field
        self.port.write_inputs({self.port.inputs[at]: value})

    def outputs(self) -> tuple[float, int, np.ndarray]:
        """(time s, step, output blocks) from the last published snapshot."""
        out = np.array(list(self.port.read_outputs(1_000_000).values()))
        return float(out[0]), int(out[1]), out[2:]

    def clock_spec(self) -> dict:
        """What a reader of the RT counters needs (``clock_words``): the segment's name
        and length; RT_FIELDS, then the compute and lateness histograms (RT_BINS each)."""
        return {"clock": self.clk.name, "clock_words": self.clk.array.shape[0]}

    def io_spec(self) -> dict:
        """What a bridge needs to attach the snapshots (``IoPort.attach``)."""
        return {"io": self.io.name, "io_words": self.io.array.shape[0],
                "lock": self.iolock.name, "n_axles": self.port.n_axles,
                "rig": list(self.rig_safe)}

    def safe_state(self, why: str) -> None:
        """Put the rig outputs in their safe state (first, before anything else on a fault)
        and record why."""
        if self.port is not None:
            self.port.write_rig(True, self.rig_safe)
        self._event("safe-state", why)

    def _losses(self, mask: int) -> None:
        """Reap the workers the step evicted; with ``respawn``, replace them and hand the
        wheels of the ready replacements back (their bits leave the lost mask)."""
        for name in self.pool.reap(mask):
            self.worker_losses += 1
            self._event("worker-lost", name)
        if self.layout.policy.worker_loss != "respawn":
            return
        for k in self.pool.rejoin():
            self.rts[F.RT_LOST] &= ~(1 << k)
            self.rejoined += 1
            self._event("worker-rejoined", self.layout.workers[k].name)
        for k in range(len(self.layout.workers)):
            if int(self.rts[F.RT_LOST]) & (1 << k):  # still lost: replace (once)
                self.pool.respawn(k)

    def request_stop(self) -> None:
        """Ask the running loop to stop after its current step (any thread)."""
        self.ctl.array[F.X_STOP] = 1

    def stats(self) -> dict:
        """RT statistics: percentiles (µs), maxima, overruns, degraded mode."""
        r = self.rts
        hc, hl = self.clock.hc, self.clock.hl
        lost = [self.layout.workers[k].name for k in range(len(self.layout.workers))
                if int(r[F.RT_LOST]) & (1 << k)]
        return {"layout": self.layout.name, "wait": self.layout.wait,
                "mode": "realtime" if r[F.RT_PERIOD_NS] > 0 else "afap",
                **counters(r, hc, hl), "input_busy": int(r[F.RT_INPUT_BUSY]),
                "status_steps": {"nan": int(r[F.RT_N_NAN]), "derail": int(r[F.RT_N_DERAIL]),
                                 "contact_loss": int(r[F.RT_N_LOSS]),
                                 "kernel": int(r[F.RT_N_KERNEL])},
                "worst_consecutive_overruns": int(r[F.RT_WORST_CONSECUTIVE]),
                "degraded": bool(lost) or self.worker_losses > 0, "lost_workers": lost,
                "worker_losses": self.worker_losses, "rejoined": self.rejoined,
                "respawn_failed": list(self.pool.failed) if self.pool else [],
                "standbys_used": self.pool.standbys_used if self.pool else 0,
                "standby_failed": list(self.pool.standby_failed) if self.pool else [],
                "workers": len(self.layout.workers), "state": self.state.name.lower(),
                "end": reason(r[F.RT_REASON]),
                "host": [{"name": a.name, "ok": a.ok, "detail": a.detail}
                         for a in self.applied],
                "warnings": list(self.warnings)}

    def close(self) -> np.ndarray:
        """Stop the workers, release the segments; returns a copy of the final Data.

        A recorded run gets its final keyframe here (the session itself is closed by its
        owner, after the last events)."""
        final = self.data.array.copy() if self.data is not None else None
        if self.session is not None and final is not None:
            self.session.key.push(final)
        self._release()
        rt.thaw_gc()
        if self._sched is not None:  # back to how arm found the process
            policy, param, cpus = self._sched
            try:
                os.sched_setscheduler(0, policy, param)
                os.sched_setaffinity(0, cpus)
            except OSError:
                pass
            self._sched = None
        if any(a.name == "mlockall" and a.ok for a in self.applied):
            rt.unlock_memory()
        if self.state in (Lifecycle.ARMED, Lifecycle.RUNNING):
            self.state = Lifecycle.STOPPED
        return final

    def _release(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        if self.clock is not None:  # the counters outlive the segment (stats after close)
            c = self.clock
            self.clock = c._replace(rts=c.rts.copy(), hc=c.hc.copy(), hl=c.hl.copy())
        for name in ("data", "ctl", "io", "iolock", "clk"):
            seg = getattr(self, name)
            if seg is not None and seg.array is not None:
                seg.close()
            setattr(self, name, None)


def simulate(model: Model, d: np.ndarray, layout: LayoutCfg, duration: float,
             realtime: bool = True, record_dt: float = 0.005, on_chunk=None, session=None):
    """``sim.simulate`` on the runtime: (vehicle.traces.Run, RT statistics, final Data,
    events).

    The loop is armed, run for duration (s) and closed; d is left untouched. session: a
    recording's Session (``simrt.record.session.simulate`` opens one), closed here; its
    counters go into the statistics as ``recording``.
    """
    dt = model.settings["dt"]
    dec = max(1, int(round(record_dt / dt)))
    _, where = traces.index(model)
    loop = Loop(model, d, layout, realtime=realtime, session=session, tel_dec=dec)
    try:
        loop.arm()
    except Exception:
        if session is not None:
            session.close()
        raise
    try:
        t0 = time.perf_counter()
        tel = loop.run(int(round(duration / dt)), dec, on_chunk=on_chunk)
        wall = time.perf_counter() - t0
        stats = loop.stats()
    finally:
        final = loop.close()
        rec_info = session.close() if session is not None else None
    if rec_info is not None:
        stats["recording"] = rec_info
    run = traces.run(tel, where, int(loop.rts[F.RT_STATUS]), int(loop.rts[F.RT_STEPS]), wall)
    return run, stats, final, list(loop.events)
