"""``simrt daemon --config config/rigs/<rig>.toml``: the supervisor.

It validates the rig config and builds the model once (bad config fails before anything
starts), starts the recorder (a Session), then the loop process (spawned: it rebuilds the
model, checks it is the same bits, arms the loop with its contact workers and reports the
snapshots' names back), and talks to systemd: READY=1 once the loop is armed, WATCHDOG=1
at half WATCHDOG_USEC only while the loop's heartbeat advances, STATUS= lines. SIGTERM or
SIGINT stops the loop cleanly and finishes the recording (exit 0). Any fault (NaN, the
derailment limit, worker loss or overruns beyond policy, the loop process silent or gone)
first puts the rig outputs in their safe state, records the event and a final keyframe
(the loop's close), then exits non-zero.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from hil_bridge.commands import Commands
from simrt.config import ROOT, ConfigError, Strict, read_toml, resolve, validate
from simrt.core import fields as F
from simrt.record.session import Client, Session
from simrt.runtime import shm, stale
from simrt.runtime.bridges import Bridges, CanCfg, CanopenCfg, EcuCfg, ZenohCfg
from simrt.runtime.io import IoPort, Lifecycle
from simrt.runtime.live import FoxgloveCfg, LiveServer, Source, rt_now
from simrt.runtime.loop import Loop, reason
from simrt.runtime.notify import Notifier, Watchdog
from simrt.runtime.workers import cpus, host_layout, layout_path, load_layout
from simrt.vehicle.sim import from_run, run_files

EXIT_OK, EXIT_FAULT, EXIT_LOST = 0, 3, 4


class RunCfg(Strict):
    vehicle: str
    track: str
    speed_kmh: Annotated[float, Field(ge=0, le=500)] = 100.0
    dt: Annotated[float, Field(gt=0, le=2e-3)] = 5e-4
    method: Literal[F.choices(F.SCALAR_FIELDS, "method")] = "rk4"
    contact: Literal[F.choices(F.SCALAR_FIELDS, "contact_mode")] = "table"
    law: str | None = None
    mu: Annotated[float, Field(gt=0, le=1)] | None = None
    speed_mode: Literal[F.choices(F.SCALAR_FIELDS, "speed_mode")] = "state"
    contact_stages: Literal[F.choices(F.SCALAR_FIELDS, "contact_stages")] = "moved"
    contact_model: Literal[F.choices(F.LAW_FIELDS, "model")] | None = None  # None: vehicle's
    wear_law: Literal[F.choices(F.LAW_FIELDS, "wear")] | None = None  # None: vehicle's
    disturb_mm: float | None = None
    brake_bar: Annotated[float, Field(ge=0, le=10)] | None = None
    traction_demand_nm: Annotated[float, Field(ge=-20000, le=20000)] | None = None
    duration_s: Annotated[float, Field(gt=0)] | None = None  # None: until stopped
    stop_below_m_s: Annotated[float, Field(ge=0)] | None = None  # end once this slow
    adh_mu_low: Annotated[float, Field(gt=0, le=1)] | None = None  # low-adhesion zones
    adh_e_rec_j: Annotated[float, Field(ge=0)] | None = None
    low_adhesion: list[dict[str, float]] = []  # zones added to the track's (from_m, to_m)


class RecordCfg(Strict):
    enabled: bool = True
    dir: str = "out/records"
    record_dt: Annotated[float, Field(gt=0)] = 0.005
    contact_dt: Annotated[float, Field(gt=0)] = 0.01
    keyframe_s: Annotated[float, Field(gt=0)] = 1.0


class SafeCfg(Strict):
    traction_nm: float = 0.0
    brake_bar: Annotated[float, Field(ge=0, le=10)] = 5.0

    def values(self) -> dict[str, float]:
        """The rig block's safe values (``IoPort.write_rig``), SI."""
        return {"traction_nm": self.traction_nm, "brake_pa": self.brake_bar * 1e5}


class WatchdogCfg(Strict):
    heartbeat_timeout_s: Annotated[float, Field(gt=0)] = 1.0
    status_period_s: Annotated[float, Field(gt=0)] = 1.0
    arm_timeout_s: Annotated[float, Field(gt=0)] = 300.0
    close_timeout_s: Annotated[float, Field(gt=0)] = 30.0


class RigCfg(Strict):
    name: str
    run: RunCfg
    layout: str = "auto"  # config/rt/NAME, a file, or "auto": runtime.workers.host_layout
    wait: Literal["spin", "yield"] | None = None
    mode: Literal["realtime", "afap"] = "realtime"
    autostart: bool = True
    record: RecordCfg = RecordCfg()
    safe: SafeCfg = SafeCfg()
    watchdog: WatchdogCfg = WatchdogCfg()
    can: CanCfg = CanCfg()
    canopen: CanopenCfg = CanopenCfg()
    ecu: EcuCfg = EcuCfg()
    zenoh: ZenohCfg = ZenohCfg()
    foxglove: FoxgloveCfg = FoxgloveCfg()

    @model_validator(mode="after")
    def _ecus_need_can(self):
        if (self.ecu.wsp or self.ecu.traction) and not self.can.enabled:
            raise ValueError("ecu: reference ECUs talk CAN: set [can] enabled = true")
        for name in ("wsp", "traction"):
            if getattr(self.ecu, name) and name not in self.can.inputs:
                raise ValueError(f"ecu.{name}: its commands reach the loop only with "
                                 f"{name!r} in can.inputs")
        return self


def load_rig(path) -> RigCfg:
    """Read and validate a rig TOML; vehicle and track paths resolved and checked."""
    cfg = validate(RigCfg, path, read_toml(path))
    run = cfg.run.model_copy(update={"vehicle": str(resolve(path, cfg.run.vehicle)),
                                     "track": str(resolve(path, cfg.run.track))})
    for key in ("vehicle", "track"):
        if not Path(getattr(run, key)).exists():
            raise ConfigError(f"{path}: run.{key}: file not found: {getattr(cfg.run, key)}")
    layout = host_layout() if cfg.layout == "auto" else cfg.layout  # the one that runs, named
    return cfg.model_copy(update={"run": run, "layout": layout})


def run_params(cfg: RigCfg) -> dict:
    r = cfg.run
    return {"vehicle": r.vehicle, "track": r.track, "speed_m_s": r.speed_kmh / 3.6,
            "dt": r.dt, "method": r.method, "contact": r.contact, "law": r.law, "mu": r.mu,
            "speed_mode": r.speed_mode, "contact_stages": r.contact_stages,
            "disturb_mm": r.disturb_mm, "brake_bar": r.brake_bar,
            "traction_demand_nm": r.traction_demand_nm, "adh_mu_low": r.adh_mu_low,
            "adh_e_rec_j": r.adh_e_rec_j, "contact_model": r.contact_model,
            "wear_law": r.wear_law,
            "low_adhesion": json.dumps(r.low_adhesion) if r.low_adhesion else None}


def _loop_main(cfg_json, sha, session_spec, queue, sup_name, conn):
    """The loop process: build, check, arm, report, run until stopped or faulted."""
    cfg = RigCfg.model_validate_json(cfg_json)
    sup = shm.Segment.attach(sup_name, F.N_SUP, np.int64).array
    model, d = from_run(run_params(cfg))
    if model.sha256(d) != sha:
        conn.send({"error": "the loop process built a different model than the supervisor"})
        return EXIT_FAULT
    lay = load_layout(layout_path(cfg.layout))
    if cfg.wait:
        lay = lay.model_copy(update={"wait": cfg.wait})
    client = Client(session_spec, queue) if session_spec else None
    dt = model.settings["dt"]
    dec = max(1, round(cfg.record.record_dt / dt))
    loop = Loop(model, d, lay, realtime=cfg.mode == "realtime", session=client,
                tel_dec=dec, rig_safe=cfg.safe.values(), derail_stop=True)
    loop.arm()
    conn.send({"io": loop.io_spec(), **loop.clock_spec(), "ctl": loop.ctl.name,
               "n_ctl": loop.ctl.array.shape[0],
               "data": loop.data.name, "n_data": loop.d.shape[0],
               "step_at": int(model.adr[F.A_STEP]), "stats": loop.stats()})
    sup[F.SUP_STATE] = Lifecycle.ARMED
    while sup[F.SUP_START] == 0 and sup[F.SUP_STOP] == 0:
        time.sleep(0.01)
    if sup[F.SUP_START] == 0:  # stopped while armed (a re-arm): close without running
        conn.send({"stats": loop.stats(), "events": loop.events})
        loop.close()
        if client is not None:
            client.close()
        sup[F.SUP_STATE] = Lifecycle.STOPPED
        return EXIT_OK
    sup[F.SUP_STATE] = Lifecycle.RUNNING
    n = round(cfg.run.duration_s / dt) if cfg.run.duration_s else 2**62

    slow = cfg.run.stop_below_m_s
    v_at = model.layout.blocks["out_veh"].offset + F.VO_V
    failed = []  # SIGUSR1: stop after this chunk and exit with status 1 (the fault matrix)
    signal.signal(signal.SIGUSR1, lambda *_: failed.append(1))

    def beat(lp):
        sup[F.SUP_BEAT] = int(lp.rts[F.RT_STEPS])
        if slow is not None and lp.d[v_at] < slow:
            lp._event("scenario", f"speed below {slow:g} m/s: end of run")
            return True
        return bool(sup[F.SUP_STOP]) or bool(failed)
    try:
        loop.run(n, dec, on_chunk=beat, chunk=max(dec, round(0.05 / dt)), keep_trace=False)
    finally:
        sup[F.SUP_BEAT] = int(loop.rts[F.RT_STEPS])
        faulted = loop.state == Lifecycle.FAULTED or bool(failed)
        sup[F.SUP_REASON] = int(loop.rts[F.RT_REASON])
        # the run is over: the heartbeat stops counting, the close has its own timeout
        sup[F.SUP_STATE] = Lifecycle.FAULTED if faulted else Lifecycle.STOPPED
        conn.send({"stats": loop.stats(), "events": loop.events})
        loop.close()
        if client is not None:
            client.close()
    return 1 if failed else EXIT_FAULT if faulted else EXIT_OK


def _loop_entry(*args):
    raise SystemExit(_loop_main(*args))


class _StoppedArming(Exception):
    """A stop came while the loop process armed (``Supervisor._run_once``)."""


class Supervisor:
    """One rig's daemon (see the module docstring). ``run()`` returns the exit code."""

    def __init__(self, cfg: RigCfg, env=None, out: Path | None = None):
        self.cfg, self.env = cfg, env
        self.notifier = Notifier(env)
        self.watchdog = Watchdog(self.notifier)
        self.out = out
        self.summary: dict = {}
        self._term = False
        self._rearm = None
        self._arming = True  # until the (re-)armed loop's words are attached
        self._start_queued = False  # a start that came while (re-)arming
        self.bridges: Bridges | None = None  # while a run's bridges are up
        self._session = None  # the run's recording session (its process is watched)
        self.commands = Commands(self)  # behind the zenoh commands and the Foxglove services
        self.live: LiveServer | None = None  # the Foxglove live view, across re-arms
        self._clock = None  # the loop's shared RT counters while a run is attached

    def _on_term(self, signum, frame):
        self._term = True

    def run(self) -> int:
        """Run the rig; a model change while armed (``scenario``, ``set-adhesion``) re-arms
        with the new config (a new loop process and recording). Segments that runs killed
        whole left in /dev/shm are removed first (``stale``)."""
        removed = stale.clean()
        if removed:
            self.summary["stale_segments_removed"] = [s["name"] for s in removed]
            print(f"simrt: removed {len(removed)} stale segment(s) of killed runs from "
                  f"{shm.SHM_DIR}", file=sys.stderr)
        self._start_live()
        try:
            while True:
                self._rearm = None
                code = self._run_once()
                if self._rearm is None or code != EXIT_OK:
                    return code
                self.summary.setdefault("rearms", []).append(
                    self.summary.get("recording_path"))
                self.cfg = self._rearm
                self._arming = True
        finally:
            if self.live is not None:
                self.live.close()
                self.summary["foxglove"] = self.live.stats()
                self.live = None

    def _start_live(self) -> None:
        """The Foxglove live view, if configured. It is not part of the rig's safety: a
        server that cannot start (its port taken) is reported and the daemon goes on."""
        fc = self.cfg.foxglove
        if not fc.enabled:
            return
        try:
            pinned = cpus(load_layout(layout_path(self.cfg.layout))) if \
                self.cfg.mode == "realtime" else []
            self.live = LiveServer(fc, self.cfg.name, self.commands, self.status,
                                   avoid_cpus=pinned).start()
        except Exception as e:
            self.live = None
            msg = f"[foxglove] {fc.host}:{fc.port}: the live view did not start: {e}"
            self.summary["foxglove"] = {"error": msg}
            print(f"simrt: {msg}", file=sys.stderr)
            return
        print(f"simrt: Foxglove live view on ws://{fc.host}:{self.live.port}",
              file=sys.stderr)

    def _run_once(self) -> int:
        cfg = self.cfg
        model, d = from_run(run_params(cfg))
        self.mu0 = model.law.mu0
        sha = model.sha256(d)
        session = None
        rec_path = None
        if cfg.record.enabled:
            rec_dir = Path(cfg.record.dir) if self.out is None else self.out
            rec_dir = rec_dir if rec_dir.is_absolute() else ROOT / rec_dir
            rec_dir.mkdir(parents=True, exist_ok=True)
            rec_path = rec_dir / f"{cfg.name}-{time.strftime('%Y%m%dT%H%M%S')}.mcap"
            session = Session.for_model(
                rec_path, model, d, {**run_params(cfg), "rig": cfg.name,
                                     "record_dt": cfg.record.record_dt, "layout": cfg.layout,
                                     "realtime": cfg.mode == "realtime"},
                run_files(run_params(cfg)), cfg.record.keyframe_s,
                max(1, round(cfg.record.contact_dt / cfg.run.dt)))
        self._session = session
        sup_seg = shm.Segment.create("sup", F.N_SUP, np.int64)
        sup = sup_seg.array
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_loop_entry, name="simrt-loop", args=(
            cfg.model_dump_json(), sha, session.spec() if session else None,
            session.queue if session else None, sup_seg.name, child))
        old = {s: signal.signal(s, self._on_term) for s in (signal.SIGTERM, signal.SIGINT)}
        code, port, ctl, data, clock, stats, why = EXIT_OK, None, None, None, None, {}, ""
        try:
            proc.start()
            self.notifier.status("arming: building the model, starting contact workers")
            t_arm = time.monotonic() + cfg.watchdog.arm_timeout_s
            while not parent.poll(0.1):
                if not proc.is_alive():
                    raise RuntimeError(f"the loop process exited with code {proc.exitcode} "
                                       f"before it was armed")
                if self._term and not sup[F.SUP_STOP]:  # a stop while arming: the loop
                    sup[F.SUP_STOP] = 1  # closes cleanly once armed, without running
                    self.notifier.status("stopping: the loop closes once it is armed")
                if time.monotonic() > t_arm:
                    raise RuntimeError(f"the loop process did not arm in "
                                       f"{cfg.watchdog.arm_timeout_s:g} s")
            hello = parent.recv()
            if "error" in hello:
                raise RuntimeError(hello["error"])
            if sup[F.SUP_STOP]:  # stopped while arming: it closes at once, attach nothing
                raise _StoppedArming
            port = IoPort.attach(hello["io"])
            ctl = shm.Segment.attach(hello["ctl"], hello["n_ctl"], np.int64)
            data = shm.Segment.attach(hello["data"], hello["n_data"], np.float64)
            clock = shm.Segment.attach(hello["clock"], hello["clock_words"], np.int64)
            self._clock = clock.array
            if self.live is not None:
                self.live.attach(Source(model, data.array, port, clock.array))
            self._sup, self._ctl = sup, ctl.array
            self._arming = False
            self._tmp = tempfile.TemporaryDirectory(prefix="simrt-daemon-")
            bridges = Bridges(cfg.can, cfg.ecu, cfg.zenoh, cfg.name, port.n_axles, hello["io"],
                              Path(self._tmp.name), self, port, self.commands,
                              canopen=cfg.canopen, loop_dt_s=cfg.run.dt)
            self.bridges = bridges
            bridges.start()
            self.notifier.ready(f"armed: {cfg.name} on layout {cfg.layout}")
            if cfg.autostart or self._start_queued:
                self._start_queued = False
                sup[F.SUP_START] = 1
            at = hello["step_at"]
            code, why, stats = self._watch(proc, sup, ctl.array,
                                           lambda: int(data.array[at]), parent)
            if code != EXIT_OK:  # the rig first, before the loop's last report is read
                self._rig_safe(port)
            while parent.poll(0.5):
                stats = parent.recv()
        except _StoppedArming:
            code, why, stats = self._closing(proc, parent, cfg.watchdog.close_timeout_s)
        except Exception as e:  # arm failure or a lost loop process: safe state first
            code, why = EXIT_FAULT, str(e)
        finally:
            bridges = self.bridges
            if code != EXIT_OK and port is not None:  # the rig first, then the bridges go
                self._rig_safe(port)
                time.sleep(0.05)  # a bridge cycle or two to apply it
            if bridges is not None:
                self.summary["bridges"] = bridges.stop()
                if session is not None:
                    for name, res in self.summary["bridges"].items():
                        session.event(int(sup[F.SUP_BEAT]), 0.0, f"bridge-{name}",
                                      json.dumps(res, default=str)[:4000])
            if code != EXIT_OK:
                if port is not None:
                    port.write_rig(True, cfg.safe.values())
                if session is not None:
                    session.event(int(sup[F.SUP_BEAT]), 0.0, "fault", why)
            self.notifier.stopping()
            if proc.is_alive():
                proc.join(10)
                if proc.is_alive():
                    proc.kill()
                    proc.join(5)
            if session is not None:
                self.summary["recording"] = session.close()
            for s, h in old.items():
                signal.signal(s, h)
            sup_state = _state(sup)
            if self.live is not None and data is not None:
                self.live.detach(why or sup_state)
            # numpy views do not pin a mapping: what other threads read after the close
            # (status(), the fault matrix's driver) is a copy, or None
            self._sup, self._ctl = np.array(sup), None
            sup_seg.close()
            self._clock = None
            for seg in (port, ctl, data, clock):  # our mappings of the loop's segments
                if seg is not None:
                    seg.close()
            left = stale.clean()  # what a killed loop process (or its workers) left behind
            if left:
                self.summary.setdefault("segments_removed", []).extend(
                    s["name"] for s in left)
        self.summary.update(exit_code=code, reason=why, loop_state=sup_state,
                            recording_path=str(rec_path) if rec_path else None,
                            rt=stats.get("stats", {}), events=stats.get("events", []))
        return code

    def _rig_safe(self, port: IoPort) -> None:
        """The rig block's safe flag and values, for the bridges to apply; the first time
        stamped in the summary (``rig_safe_at``, s of time.monotonic)."""
        port.write_rig(True, self.cfg.safe.values())
        self.summary.setdefault("rig_safe_at", time.monotonic())

    def _closing(self, proc, conn, timeout: float) -> tuple[int, str, dict]:
        """A loop process told to stop while it armed: it reports and closes without
        running; wait for it (killed after timeout s)."""
        proc.join(timeout)
        stats: dict = {}
        while conn.poll(0.5):
            stats = conn.recv()
        if proc.is_alive():
            proc.kill()
            return EXIT_FAULT, f"the loop process did not close in {timeout:g} s", stats
        if proc.exitcode != EXIT_OK:
            return EXIT_FAULT, f"loop process exit code {proc.exitcode} (stopped while " \
                "arming)", stats
        return EXIT_OK, "stopped while arming", stats

    def _watch(self, proc, sup, ctl, step, conn) -> tuple[int, str, dict]:
        """Until the loop process ends: heartbeat, watchdog, status, SIGTERM. The heartbeat
        is the step counter in the live Data (``step()``): lost when no step completes in
        heartbeat_timeout_s while running; a process that outlives its run by
        close_timeout_s is killed. The loop's last report (``conn``) is read as it comes."""
        cfg = self.cfg.watchdog
        last_beat, last_change = -1, time.monotonic()
        next_status = 0.0
        stopping = False
        ended = None  # when the loop process said it is done (stopped or faulted)
        stats: dict = {}
        while proc.is_alive():
            time.sleep(0.02)
            while conn.poll():  # a report bigger than the pipe would block its sender
                stats = conn.recv()
            now = time.monotonic()
            beat = step()
            running = sup[F.SUP_STATE] == Lifecycle.RUNNING
            if ended is None and sup[F.SUP_STATE] in (Lifecycle.STOPPED, Lifecycle.FAULTED):
                ended = now
                if sup[F.SUP_STATE] == Lifecycle.FAULTED:  # the rig first, then its close
                    self._rig_safe(self.bridges.port)
            if ended is None and stale.dying(proc.pid):  # killed without ending its run:
                self._rig_safe(self.bridges.port)  # the rig first, its exit can take a second
                break  # joined below
            if beat != last_beat or not running:  # the clock starts when the run does
                last_beat, last_change = beat, now
            healthy = not running or now - last_change < cfg.heartbeat_timeout_s
            self.watchdog.tick(healthy and not stopping, now)
            if self._rearm is not None and not stopping and sup[F.SUP_STATE] == Lifecycle.ARMED:
                stopping = True
                sup[F.SUP_STOP] = 1  # the armed loop process closes without running
                self.notifier.status("re-arming with a changed model")
            if self._term and not stopping:
                stopping = True
                sup[F.SUP_STOP] = 1
                ctl[F.X_STOP] = 1  # the loop stops after its current step
                self.notifier.status("stopping (SIGTERM)")
            gone = self.bridges.lost(now) if self.bridges is not None else None
            if gone is None and self._session is not None and not self._session.proc.is_alive():
                gone = f"recorder exited with code {self._session.proc.exitcode}"
            if gone and not stopping:
                self._rig_safe(self.bridges.port)  # the rig first, then the loop stops
                sup[F.SUP_STOP] = 1
                ctl[F.X_STOP] = 1
                proc.join(10)
                return EXIT_FAULT, f"process loss: {gone}", stats
            if not healthy and not stopping:
                proc.kill()
                return EXIT_LOST, (f"loop heartbeat lost for {cfg.heartbeat_timeout_s:g} s "
                                   f"at step {beat}"), stats
            if ended is not None and now - ended > cfg.close_timeout_s:
                proc.kill()
                return EXIT_FAULT, (f"the loop process did not close in "
                                    f"{cfg.close_timeout_s:g} s after its run"), stats
            if now >= next_status:
                next_status = now + cfg.status_period_s
                self.notifier.status(f"{_state(sup)}: step {beat}")
        proc.join()
        if proc.exitcode == EXIT_OK:
            if self._rearm is not None:
                return EXIT_OK, "re-arm", stats
            return EXIT_OK, "stopped" if stopping else "done", stats
        code = int(sup[F.SUP_REASON])
        if code in (F.RT_REASON_DONE, F.RT_REASON_STOP):  # it died without saying why
            return EXIT_FAULT, f"loop process exit code {proc.exitcode}", stats
        return EXIT_FAULT, reason(code), stats


    # the zenoh bridge's command handler (called from its thread)
    def start(self):
        if self._arming or self._rearm is not None:  # queued: starts once armed
            self._start_queued = True
            return True, "queued: starts once the loop is armed"
        sup = self._sup
        if sup[F.SUP_STATE] != Lifecycle.ARMED:
            return False, f"start: the loop is {_state(sup)}, not armed"
        sup[F.SUP_START] = 1
        return True, "starting"

    def stop(self):
        self._term = True
        return True, "stopping"

    def status(self) -> dict:
        if self._arming or self._rearm is not None:
            return {"state": "arming", "steps": 0, "start_queued": self._start_queued,
                    "rig": self.cfg.name, "layout": self.cfg.layout, "mode": self.cfg.mode}
        sup = self._sup
        return {"state": _state(sup), "steps": int(sup[F.SUP_BEAT]),
                "rig": self.cfg.name, "layout": self.cfg.layout, "mode": self.cfg.mode}

    def _armed(self, what: str):
        state = "arming" if self._arming else _state(self._sup)
        if state != "armed" or self._rearm is not None:
            return f"{what}: the model changes only while armed, the loop is {state}"
        return None

    def scenario(self, name: str):
        """Another rig config's [run] section (config/rigs/<name>.toml), re-armed."""
        if err := self._armed("scenario"):
            return False, err
        path = ROOT / "config" / "rigs" / f"{name}.toml"
        if not name.replace("-", "").replace("_", "").isalnum() or not path.exists():
            return False, f"scenario: no rig config {name!r} in config/rigs/"
        try:
            run = load_rig(path).run
        except ConfigError as e:
            return False, f"scenario: {e}"
        self._rearm = self.cfg.model_copy(update={"run": run})
        return True, f"re-arming with the run of {path.name}"

    def set_adhesion(self, mu: float, from_m: float, to_m: float):
        """A low-adhesion zone (friction mu at its start, recovering), re-armed."""
        if err := self._armed("set-adhesion"):
            return False, err
        r = self.cfg.run
        zones = [*r.low_adhesion, {"from_m": from_m, "to_m": to_m}]
        run = r.model_copy(update={"low_adhesion": zones,
                                   "adh_mu_low": min(1.0, mu / self.mu0)})
        self._rearm = self.cfg.model_copy(update={"run": run})
        return True, (f"re-arming with a low-adhesion zone {from_m:g}-{to_m:g} m (mu {mu:g} "
                      f"at its start)")

    def rt_stats(self) -> dict:
        """The zenoh bridge's ``telemetry/rt``: the loop's live RT counters (``rt_now``)
        while a run is attached, else the steps."""
        clock = None if self._arming else self._clock
        if clock is None:
            return {"steps": 0 if self._arming else int(self._sup[F.SUP_BEAT])}
        return rt_now(np.array(clock))


def _state(sup) -> str:
    """The lifecycle state in the supervision words, by name."""
    return Lifecycle(int(sup[F.SUP_STATE])).name.lower()


def main(config_path, as_json: bool = True) -> int:
    sup = Supervisor(load_rig(config_path))
    code = sup.run()
    print(json.dumps(sup.summary, indent=2, default=str) if as_json else sup.summary)
    return code
