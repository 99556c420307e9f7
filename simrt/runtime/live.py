"""The live view: the daemon as a Foxglove WebSocket server (``foxglove-sdk``).

A thread of the supervisor (non-RT, outside the loop process) reads what the loop
publishes and logs it on Foxglove channels, each at its own rate, and only while a client
subscribes to it; the SDK queues per client (``backlog`` messages, the oldest dropped), so
a slow or stalled client never slows this reader, and the loop never waits for either.

Channels:

| topic | schema | from |
|---|---|---|
| ``/simrt/scene`` | ``foxglove.SceneUpdate`` | live Data (``view.scene``): track, bodies, contact |
| ``/simrt/tf`` | ``foxglove.FrameTransforms`` | the same: ``world`` -> each body |
| ``/simrt/live/state`` | JSON ``simrt.LiveState`` | outputs and inputs snapshots (seqlocks) |
| ``/simrt/live/contact`` | JSON ``simrt.LiveContact`` | outputs snapshot: per wheel Q, Y, Y/Q |
| ``/simrt/live/rt`` | JSON ``simrt.LiveRt`` | the loop's RT counters and histograms |
| ``/simrt/events`` | ``foxglove.Log`` | lifecycle, commands, status flags, safe state, overruns |

A client that subscribes to the events is sent the current state at once.

The scene's copy of the live Data is taken between two reads of the step counter that
agree; a copy that overlaps a step's own writes may mix two consecutive steps (0.1-0.5 ms
apart), which no picture shows. Numbers for plots come from the seqlock snapshots.

Services ``/simrt/start``, ``/simrt/stop``, ``/simrt/status``, ``/simrt/set-adhesion``,
``/simrt/scenario`` (JSON request and reply, schemas advertised): the daemon's
``hil_bridge.commands.Commands``, the same validation and lifecycle rules as the zenoh
commands; a bad payload gets ``{"ok": false, "error": ...}``, never a crash.

The server outlives re-arms (``attach`` / ``detach`` per run); it binds 127.0.0.1 unless the
rig config sets another host together with ``allow_non_loopback = true``.
"""

from __future__ import annotations

import ipaddress
import json
import os
import threading
import time
from typing import Annotated

import foxglove
import numpy as np
from foxglove import Capability, MessageSchema, Schema, Service, ServiceSchema
from foxglove.channel import Channel
from foxglove.channels import FrameTransformsChannel, LogChannel, SceneUpdateChannel
from foxglove.messages import Log, LogLevel
from foxglove.websocket import ServerListener
from pydantic import Field, model_validator

from hil_bridge.commands import COMMANDS, REPLY_SCHEMA, Commands, clean, dumps, request_schema
from simrt.config import Strict
from simrt.core import fields as F
from simrt.runtime.loop import counters, percentiles
from simrt.view.scene import Look, Scene, stamp

Hz = Annotated[float, Field(gt=0, le=200)]
TOPICS = {"scene": "/simrt/scene", "tf": "/simrt/tf", "state": "/simrt/live/state",
          "contact": "/simrt/live/contact", "rt": "/simrt/live/rt", "events": "/simrt/events"}
SERVICE_PREFIX = "/simrt/"
NICE = 10  # the reader thread's niceness


class FoxgloveCfg(Strict):
    """``[foxglove]`` of a rig config: the live view (rates in Hz)."""

    enabled: bool = False
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, lt=65536)] = 8765  # Foxglove's default; 0: any free
    allow_non_loopback: bool = False
    scene_hz: Hz = 10.0
    state_hz: Hz = 30.0
    contact_hz: Hz = 10.0
    rt_hz: Hz = 2.0
    events_hz: Hz = 10.0  # how often the reader looks for events
    backlog: Annotated[int, Field(ge=16, le=100_000)] = 1024  # messages queued per client
    exaggerate: Annotated[float, Field(ge=1, le=1000)] = 20.0  # lateral, roll, yaw
    behind_m: Annotated[float, Field(gt=0, le=1000)] = 30.0
    ahead_m: Annotated[float, Field(gt=0, le=2000)] = 90.0

    @model_validator(mode="after")
    def _loopback(self):
        try:
            ip = ipaddress.ip_address(self.host)
        except ValueError:
            raise ValueError(f"host: {self.host!r} is not an IP address") from None
        if not ip.is_loopback and not self.allow_non_loopback:
            raise ValueError(f"host: {self.host} is not a loopback address (a wider address "
                             "needs allow_non_loopback = true, as for the zenoh bridge)")
        return self

    def look(self) -> Look:
        return Look(exaggerate=self.exaggerate, behind_m=self.behind_m, ahead_m=self.ahead_m)


def _schema(title: str, props: dict) -> Schema:
    s = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
         "type": "object", "properties": props, "required": list(props)}
    return Schema(name=title, encoding="jsonschema", data=json.dumps(s).encode())


NUM = {"type": ["number", "null"]}


def _obj(fields) -> dict:
    return {"type": "object", "properties": {f: NUM for f in fields}}


STATE_SCHEMA = _schema("simrt.LiveState", {
    "t": NUM, "step": NUM, **{n: NUM for n in F.names(F.VEH_OUT_FIELDS)},
    **{n: NUM for n in F.names(F.GLOBAL_IN_FIELDS)},
    "axles": {"type": "array", "items": _obj(F.names(F.AXLE_OUT_FIELDS)
                                             + F.names(F.AXLE_IN_FIELDS))}})
CONTACT_SCHEMA = _schema("simrt.LiveContact", {
    "t": NUM, "step": NUM,
    "wheels": {"type": "array", "items": _obj(F.names(F.WHEEL_OUT_FIELDS))}})
_PCT = {"type": ["object", "null"], "properties": {k: NUM for k in ("p50", "p99", "p99.9", "max")}}
RT_SCHEMA = _schema("simrt.LiveRt", {
    "t": NUM, "step": NUM, "steps": NUM, "steps_per_s": NUM, "period_us": NUM,
    "overruns": NUM, "missed_periods": NUM, "status": NUM,
    "lateness_us": _PCT, "compute_us": _PCT,
    "window_lateness_us": _PCT, "window_compute_us": _PCT})

SEVERE = F.STATUS_NAN | F.STATUS_DERAIL  # status bits logged as errors, the others warnings


class Source:
    """What one armed run offers the live view: its model, the live Data, the snapshots
    (``IoPort``) and the RT counters (``Loop.clock_spec`` words)."""

    def __init__(self, model, data: np.ndarray, port, clock: np.ndarray | None):
        self.model, self.data, self.port, self.clock = model, data, port, clock
        self.step_at = int(model.adr[F.A_STEP])
        self.head = model.layout.blocks["deriv"].offset  # time .. npatch: all the scene reads
        self.copy = np.zeros(data.shape[0])
        self.n_axles = model.M.wheelsets.shape[0]

    def snapshot(self) -> np.ndarray:
        """The live Data's head (state, outputs, patches, forces) between two equal step
        counters (a few tries), in a buffer of the Data's length."""
        d, head = self.data, self.head
        for _ in range(5):
            s1 = d[self.step_at]
            self.copy[:head] = d[:head]
            if d[self.step_at] == s1:
                break
        return self.copy


def clock_parts(words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The loop's shared clock words (``Loop.clock_spec``) as (RT counters, compute
    histogram, lateness histogram)."""
    n = len(F.RT_FIELDS)
    return words[:n], words[n:n + F.RT_BINS], words[n + F.RT_BINS:]


def rt_now(words: np.ndarray) -> dict:
    """The loop's RT counters so far (``loop.counters``) from its shared clock words."""
    return counters(*clock_parts(words))


class _Listener(ServerListener):
    """The SDK's server callbacks (the others are the protocol's no-ops): a client
    subscribing to the events is told the state."""

    def __init__(self, live: LiveServer):
        self.live = live

    def on_subscribe(self, client, channel) -> None:
        if channel.topic == TOPICS["events"] and self.live.status is not None:
            state = clean(self.live.status()).get("state")
            self.live.event(LogLevel.Info, f"state: {state}")


class LiveServer:
    """The Foxglove server of one daemon (see the module docstring)."""

    def __init__(self, cfg: FoxgloveCfg, rig: str, commands: Commands, status=None,
                 avoid_cpus=()):
        """status: a callable giving the daemon's status dict (for lifecycle events);
        avoid_cpus: the cores the loop and its workers are pinned to, which the server's
        threads keep off (when the host has another)."""
        self.cfg, self.rig, self.commands, self.status = cfg, rig, commands, status
        free = set(os.sched_getaffinity(0)) - set(avoid_cpus)
        self.cpus = free if free and avoid_cpus else None
        self.ctx = foxglove.Context()
        self._lock = threading.Lock()
        self._src: Source | None = None
        self._view: Scene | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server = None
        self.bound_port: int | None = None
        self.published = {k: 0 for k in TOPICS}
        self.errors = {"read": 0, "log": 0, "service": 0}
        self.last_error = ""
        self.cpu_s = 0.0
        self._ev = {"state": None, "status": 0, "safe": False, "overruns": 0}
        self._rt_prev: tuple | None = None
        commands.listeners.append(self._on_command)

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> LiveServer:
        c = self.ctx
        self.ch = {"scene": SceneUpdateChannel(TOPICS["scene"], context=c),
                   "tf": FrameTransformsChannel(TOPICS["tf"], context=c),
                   "events": LogChannel(TOPICS["events"], context=c)}
        for key, schema in (("state", STATE_SCHEMA), ("contact", CONTACT_SCHEMA),
                            ("rt", RT_SCHEMA)):
            self.ch[key] = Channel(TOPICS[key], schema=schema, message_encoding="json",
                                   context=c)
        mine = os.sched_getaffinity(0)
        if self.cpus:  # the SDK's threads inherit the affinity they are created with
            os.sched_setaffinity(0, self.cpus)
        try:
            self._start_server(c)
        finally:
            os.sched_setaffinity(0, mine)
        self.bound_port = self.server.port
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="foxglove-live", daemon=True)
        self._thread.start()
        return self

    def _start_server(self, c) -> None:
        self.server = foxglove.start_server(
            name=f"simrt {self.rig}", host=self.cfg.host, port=self.cfg.port, context=c,
            capabilities=[Capability.Services], supported_encodings=["json"],
            services=[self._service(cmd) for cmd in COMMANDS],
            message_backlog_size=self.cfg.backlog, server_listener=_Listener(self))

    @property
    def port(self) -> int | None:
        """The port the server is bound to (``[foxglove] port`` 0: the one it picked)."""
        return self.bound_port

    def close(self) -> None:
        """Stop the reader and the server. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self._on_command in self.commands.listeners:
            self.commands.listeners.remove(self._on_command)

    def attach(self, source: Source) -> None:
        """A new armed run: its model and live buffers (the scene is rebuilt for it)."""
        scene = Scene(source.model, self.cfg.look())
        with self._lock:
            self._src, self._view, self._rt_prev = source, scene, None
            self._ev.update(status=0, safe=False, overruns=0)
        self.event(LogLevel.Info, f"armed: {len(source.model.body_names)} bodies, "
                                  f"{2 * source.n_axles} wheels")

    def detach(self, why: str = "") -> None:
        """The run's buffers are going away: stop reading them."""
        with self._lock:
            self._src = self._view = None
        self.event(LogLevel.Info, f"run ended{': ' + why if why else ''}")

    # -- services and events ---------------------------------------------------------------
    def _service(self, command: str) -> Service:
        req = MessageSchema(encoding="json", schema=Schema(
            name=f"simrt.{command}.Request", encoding="jsonschema",
            data=json.dumps(request_schema(command)).encode()))
        rep = MessageSchema(encoding="json", schema=Schema(
            name="simrt.CommandReply", encoding="jsonschema",
            data=json.dumps(REPLY_SCHEMA).encode()))

        def handler(request) -> bytes:
            try:
                return dumps(self.commands.handle(command, bytes(request.payload),
                                                  via="foxglove"))
            except Exception as e:  # never out of the SDK's callback
                self._note("service", e)
                return dumps({"ok": False, "error": f"{command}: internal error: {e!r}"})
        return Service(SERVICE_PREFIX + command, schema=ServiceSchema(
            f"simrt.{command}", request=req, response=rep), handler=handler)

    def _on_command(self, via: str, command: str, reply: dict) -> None:
        if reply.get("ok"):
            self.event(LogLevel.Info, f"command {command} (via {via}): "
                                      f"{json.dumps(reply.get('result'))[:300]}")
        else:
            self.event(LogLevel.Warning, f"command {command} (via {via}) refused: "
                                         f"{reply.get('error')}")

    def event(self, level: LogLevel, message: str) -> None:
        """One ``foxglove.Log`` on ``/simrt/events`` (kept whether or not anyone listens:
        the count says how many)."""
        try:
            self.ch["events"].log(Log(timestamp=stamp(time.time_ns()), level=level,
                                      message=message, name=f"simrt.{self.rig}"))
        except Exception as e:
            self._note("log", e)
            return
        self.published["events"] += 1

    def _note(self, what: str, err) -> None:
        self.errors[what] += 1
        self.last_error = f"{what}: {err}"

    def stats(self) -> dict:
        """Messages logged per channel, errors, the reader's CPU time (s)."""
        return {"port": self.bound_port, "host": self.cfg.host,
                "published": dict(self.published), "errors": dict(self.errors),
                "last_error": self.last_error, "reader_cpu_s": round(self.cpu_s, 3),
                "commands": self.commands.stats("foxglove")}

    # -- the reader ------------------------------------------------------------------------
    def _run(self) -> None:
        try:  # the view yields to everything else, off the loop's cores where it can
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)
            if self.cpus:
                os.sched_setaffinity(threading.get_native_id(), self.cpus)
        except OSError:
            pass
        c = self.cfg
        rates = {"scene": c.scene_hz, "state": c.state_hz, "contact": c.contact_hz,
                 "rt": c.rt_hz, "events": c.events_hz}
        due = dict.fromkeys(rates, time.monotonic())
        t_cpu = time.thread_time()
        while not self._stop.is_set():
            now = time.monotonic()
            for key, hz in rates.items():
                if now < due[key]:
                    continue
                due[key] = max(due[key] + 1.0 / hz, now)  # behind: skip, never burst
                try:
                    with self._lock:
                        if self._src is not None:
                            getattr(self, "_pub_" + key)(self._src)
                except Exception as e:  # keep serving whatever one reading did
                    self._note("read", e)
            self.cpu_s = time.thread_time() - t_cpu
            self._stop.wait(max(0.0, min(due.values()) - time.monotonic()))

    def _log(self, key: str, msg) -> None:
        self.ch[key].log(msg)
        self.published[key] += 1

    def _pub_scene(self, src: Source) -> None:
        if not (self.ch["scene"].has_sinks() or self.ch["tf"].has_sinks()):
            return
        d = src.snapshot()
        t = time.time_ns()
        view = self._view
        poses = view.poses(d)
        if view.track_due(d):
            self._log("scene", view.track(d, t))
        self._log("scene", view.bodies_update(d, t, poses))
        self._log("tf", view.transforms(d, t, poses))

    def _pub_state(self, src: Source) -> None:
        if not self.ch["state"].has_sinks():
            return
        out, inp = src.port.read_outputs(), src.port.read_inputs()
        msg = {"t": out["time"], "step": out["step"]}
        msg.update({n: out[n] for n in F.names(F.VEH_OUT_FIELDS)})
        msg.update({n: inp[n] for n in F.names(F.GLOBAL_IN_FIELDS)})
        msg["axles"] = [{**{n: out[f"axle{k}.{n}"] for n in F.names(F.AXLE_OUT_FIELDS)},
                         **{n: inp[f"axle{k}.{n}"] for n in F.names(F.AXLE_IN_FIELDS)}}
                        for k in range(src.n_axles)]
        self._log("state", dumps(msg))

    def _pub_contact(self, src: Source) -> None:
        if not self.ch["contact"].has_sinks():
            return
        out = src.port.read_outputs()
        wheels = [{n: out[f"wheel{k}.{n}"] for n in F.names(F.WHEEL_OUT_FIELDS)}
                  for k in range(2 * src.n_axles)]
        self._log("contact", dumps({"t": out["time"], "step": out["step"], "wheels": wheels}))

    def _pub_rt(self, src: Source) -> None:
        if src.clock is None or not self.ch["rt"].has_sinks():
            return
        self._log("rt", dumps(self.rt_message(src)))

    def rt_message(self, src: Source) -> dict:
        """The RT counters now, cumulative and over the window since the last message."""
        w = np.array(src.clock)  # one copy: counters and histograms
        rts, hc, hl = clock_parts(w)
        now = time.monotonic()
        prev, self._rt_prev = self._rt_prev, (now, rts, hc, hl)
        steps = int(rts[F.RT_STEPS])
        msg = {"t": float(src.data[int(src.model.adr[F.A_TIME])]), "step": steps,
               **counters(rts, hc, hl), "steps_per_s": None, "window_lateness_us": None,
               "window_compute_us": None}
        if prev is not None:
            t0, r0, hc0, hl0 = prev
            msg["steps_per_s"] = (steps - int(r0[F.RT_STEPS])) / max(now - t0, 1e-9)
            for key, h in (("window_lateness_us", hl - hl0), ("window_compute_us", hc - hc0)):
                top = np.nonzero(h)[0]
                msg[key] = {**percentiles(h), "max": float(top[-1] + 1) if top.size else None}
        return msg

    def _pub_events(self, src: Source) -> None:
        """Lifecycle changes, new status flags, the safe state, overruns: as Log lines."""
        ev = self._ev
        if self.status is not None:
            state = clean(self.status()).get("state")
            if state != ev["state"]:
                ev["state"] = state
                self.event(LogLevel.Info, f"state: {state}")
        out = src.port.read_outputs()
        status = int(out["status"]) if np.isfinite(out["status"]) else 0
        for k, (_name, _unit, text) in enumerate(F.STATUS_BITS):
            bit = 1 << k
            if status & bit and not ev["status"] & bit:
                self.event(LogLevel.Error if bit & SEVERE else LogLevel.Warning,
                           f"status at t = {out['time']:.3f} s: {text}")
        ev["status"] = status
        safe = src.port.read_rig().get("safe", 0.0) >= 0.5
        if safe and not ev["safe"]:
            self.event(LogLevel.Error, "rig outputs in their safe state")
        ev["safe"] = safe
        if src.clock is not None:  # overruns: one line a second at most, with the count
            over, now = int(src.clock[F.RT_OVERRUNS]), time.monotonic()
            if over > ev["overruns"] and now - ev.get("overruns_t", -1e9) >= 1.0:
                self.event(LogLevel.Warning, f"overruns: {over} (+{over - ev['overruns']})")
                ev["overruns"], ev["overruns_t"] = over, now
