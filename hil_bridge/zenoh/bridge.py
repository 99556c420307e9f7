"""The zenoh side of the HIL bridge: telemetry, rig setpoints, validated commands, liveliness.

Key space (``<rig>``: one key chunk, ``[A-Za-z0-9_.-]+``):

- ``simrt/<rig>/telemetry/state``    JSON, at ``telemetry_hz``: ``time``, ``step``, ``s``,
  ``v``, ``accel``, ``cb_ay``, ``cb_az``, ``status`` and ``axles``: one
  ``{omega, speed, slip, pressure}`` per axle (the loop's outputs snapshot, ``IoPort``);
- ``simrt/<rig>/telemetry/contact``  JSON, at ``telemetry_hz``: ``time``, ``step`` and
  ``wheels``: per wheel every ``wheel{k}.*`` output (``fields.WHEEL_OUT_FIELDS``: q, y, fx,
  yq, nadal, ...);
- ``simrt/<rig>/telemetry/rt``       JSON, at ``telemetry_hz``: whatever ``handler.rt_stats()``
  returns (skipped when the handler has no ``rt_stats``);
- ``simrt/<rig>/rig/setpoints``      JSON, at ``setpoint_hz``: ``seq``, ``time``, ``step``,
  ``safe`` (bool, the rig block's ``safe`` flag), ``rig`` (the rig block's safe-state values
  by name, ``IoPort.read_rig()`` without ``safe``) and ``axles``: one ``{speed, omega}`` per
  axle, the roller-rig motor speed setpoints (m/s circumferential, rad/s). When ``safe`` is
  true ``axles`` is null: the rig must apply the ``rig`` values (its safe state), not follow
  the model;
- ``simrt/<rig>/cmd/{start,stop,status,scenario,set-adhesion}``  queryables (see ``COMMANDS``);
- ``simrt/<rig>/alive``              liveliness token, held while the bridge runs.

Non-finite floats are sent as null (JSON has no NaN). Without a port (``port=None``) only the
commands, ``telemetry/rt`` and the token exist.

Commands: ``hil_bridge.commands`` (validation, the lifecycle rule, one at a time, counted),
shared with the daemon's other transports; the reply is always an ok sample on the
command's key, ``{"ok": true, "result": ...}`` or ``{"ok": false, "error": ...}``. Nothing
raises out of a zenoh callback: failures are counted in ``stats()``.
"""

from __future__ import annotations

import math
import re
import threading
import time
from typing import Any

import zenoh

from hil_bridge.commands import COMMANDS, Commands, dumps
from simrt.runtime.io import output_names

PREFIX = "simrt"
STATE_KEYS = ("s", "v", "accel", "cb_ay", "cb_az", "status")
AXLE_STATE_KEYS = ("omega", "speed", "slip", "pressure")
_RIG_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
JSON = zenoh.Encoding.APPLICATION_JSON


def rig_key(rig: str, *parts: str) -> str:
    """``simrt/<rig>/<parts...>``; the rig name must be one plain key chunk."""
    if not isinstance(rig, str) or not _RIG_NAME.match(rig):
        raise ValueError(f"rig: {rig!r} is not a plain name ([A-Za-z0-9_.-], no '/' or globs)")
    return "/".join((PREFIX, rig, *parts))


class ZenohBridge:
    """Telemetry/setpoint publisher, command queryables and liveliness token of one rig."""

    def __init__(self, session_config: zenoh.Config, rig: str, port, handler, *,
                 telemetry_hz: float = 50.0, setpoint_hz: float = 100.0,
                 commands: Commands | None = None):
        """handler: the daemon (``commands.Handler``, also ``rt_stats`` if it has one);
        commands: the daemon's shared ``Commands`` (one is made around handler if None)."""
        for name, hz in (("telemetry_hz", telemetry_hz), ("setpoint_hz", setpoint_hz)):
            if not (isinstance(hz, (int, float)) and math.isfinite(hz) and 0 < hz <= 10_000):
                raise ValueError(f"{name}: {hz!r} must be in (0, 10000] Hz")
        self.rig = rig
        self.keys = {
            "state": rig_key(rig, "telemetry", "state"),
            "contact": rig_key(rig, "telemetry", "contact"),
            "rt": rig_key(rig, "telemetry", "rt"),
            "setpoints": rig_key(rig, "rig", "setpoints"),
            "alive": rig_key(rig, "alive"),
        }
        self.cmd_keys = {c: rig_key(rig, "cmd", c) for c in COMMANDS}
        self._config, self.port, self.handler = session_config, port, handler
        self.telemetry_hz, self.setpoint_hz = float(telemetry_hz), float(setpoint_hz)
        self._session = None
        self._pubs: dict[str, Any] = {}
        self._queryables: list[Any] = []
        self._token = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.commands = commands if commands is not None else Commands(handler)
        self._stats_lock = threading.Lock()
        self._published = {k: 0 for k in ("state", "contact", "rt", "setpoints")}
        self._errors = {k: 0 for k in ("read_outputs", "read_rig", "rt_stats", "publish",
                                        "reply", "close")}
        self._last_error = ""
        self._seq = 0
        if port is not None:
            self._index_outputs(port)

    # -- output layout ---------------------------------------------------------------------
    def _index_outputs(self, port) -> None:
        names = port.outputs
        n_axles = port.n_axles
        missing = [n for n in ("time", "step", *STATE_KEYS) if n not in names]
        if missing:
            raise ValueError(f"port: outputs lack {missing}")
        self._axle_names = [{f: f"axle{k}.{f}" for f in AXLE_STATE_KEYS}
                            for k in range(n_axles)]
        self._wheel_names = wheel_output_names(n_axles)

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> ZenohBridge:
        if self._session is not None:
            raise RuntimeError("bridge already started")
        self._session = zenoh.open(self._config)
        try:
            s = self._session
            pub_keys = ["rt"] + (["state", "contact", "setpoints"] if self.port else [])
            for k in pub_keys:
                self._pubs[k] = s.declare_publisher(
                    self.keys[k], encoding=JSON,
                    congestion_control=zenoh.CongestionControl.DROP)
            for c in COMMANDS:
                self._queryables.append(
                    s.declare_queryable(self.cmd_keys[c], self._callback(c), complete=True))
            self._token = s.liveliness().declare_token(self.keys["alive"])
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name=f"zenoh-bridge-{self.rig}",
                                            daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        """Stop publishing, undeclare everything, close the session. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for ent in [self._token, *self._queryables, *self._pubs.values()]:
            if ent is None:
                continue
            try:
                ent.undeclare()
            except Exception as e:  # session already closed: undeclare is a no-op or raises
                self._note("close", e)
        self._token, self._queryables, self._pubs = None, [], {}
        if self._session is not None:
            try:
                self._session.close()
            finally:
                self._session = None

    def __enter__(self) -> ZenohBridge:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self._session is not None and self._thread is not None

    # -- stats -----------------------------------------------------------------------------
    def _note(self, what: str, err: BaseException | str, count: bool = True) -> None:
        with self._stats_lock:
            if count:
                self._errors[what] += 1
            self._last_error = f"{what}: {err}"

    def stats(self) -> dict:
        """Per-command ``accepted`` (dispatched, handler ok), ``rejected`` (malformed payload
        or refused by the lifecycle rule) and ``failed`` (handler returned not ok or raised);
        publications per stream; errors by kind and the last one."""
        cmds = self.commands.stats("zenoh")
        with self._stats_lock:
            return {"commands": cmds, "published": dict(self._published),
                    "errors": dict(self._errors), "last_error": self._last_error}

    # -- commands --------------------------------------------------------------------------
    def _callback(self, command: str):
        def on_query(query: zenoh.Query) -> None:
            # ``with``: the query is finalized (its final message sent) on exit, not when the
            # object is garbage-collected; an exception cycle holding this frame would
            # otherwise delay the end of the reply stream until the querier's timeout.
            with query:
                try:
                    reply = self.handle(command, _payload_bytes(query))
                except BaseException as e:  # never out of a zenoh callback
                    reply = {"ok": False, "error": f"{command}: internal error: {e!r}"}
                try:
                    query.reply(self.cmd_keys[command], dumps(reply), encoding=JSON)
                except Exception as e:
                    self._note("reply", e)
        return on_query

    def handle(self, command: str, raw: bytes | None) -> dict:
        """Validate and dispatch one command; the reply object (also usable without zenoh)."""
        return self.commands.handle(command, raw, via="zenoh")

    # -- publishing ------------------------------------------------------------------------
    def state_message(self, out: dict[str, float]) -> dict:
        msg = {"time": out["time"], "step": _int(out["step"])}
        msg.update({k: out[k] for k in STATE_KEYS})
        msg["status"] = _int(out["status"])
        msg["axles"] = [{f: out[n] for f, n in ax.items()} for ax in self._axle_names]
        return msg

    def contact_message(self, out: dict[str, float]) -> dict:
        return {"time": out["time"], "step": _int(out["step"]),
                "wheels": [{f: out[n] for f, n in w.items()} for w in self._wheel_names]}

    def setpoint_message(self, out: dict[str, float], rig: dict[str, float]) -> dict:
        safe = bool(rig.get("safe", 0.0) >= 0.5)
        self._seq += 1
        return {"seq": self._seq, "time": out["time"], "step": _int(out["step"]),
                "safe": safe, "rig": {k: v for k, v in rig.items() if k != "safe"},
                "axles": None if safe else [{"speed": out[ax["speed"]],
                                             "omega": out[ax["omega"]]}
                                            for ax in self._axle_names]}

    def _put(self, stream: str, msg: Any) -> None:
        try:
            self._pubs[stream].put(dumps(msg))
        except Exception as e:
            self._note("publish", e)
            return
        with self._stats_lock:
            self._published[stream] += 1

    def _outputs(self) -> dict[str, float] | None:
        try:
            return self.port.read_outputs()
        except Exception as e:
            self._note("read_outputs", e)
            return None

    def publish_telemetry(self) -> None:
        if self.port is not None:
            out = self._outputs()
            if out is not None:
                self._put("state", self.state_message(out))
                self._put("contact", self.contact_message(out))
        rt = getattr(self.handler, "rt_stats", None)
        if callable(rt):
            try:
                stats = rt()
            except Exception as e:
                self._note("rt_stats", e)
            else:
                self._put("rt", stats)

    def publish_setpoints(self) -> None:
        if self.port is None:
            return
        out = self._outputs()
        if out is None:
            return
        try:
            rig = self.port.read_rig()
        except Exception as e:
            self._note("read_rig", e)
            return
        self._put("setpoints", self.setpoint_message(out, rig))

    def _run(self) -> None:
        sp_dt, tel_dt = 1.0 / self.setpoint_hz, 1.0 / self.telemetry_hz
        next_sp = next_tel = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now >= next_sp:
                    self.publish_setpoints()
                    next_sp += sp_dt
                    if next_sp <= now:  # fell behind: skip, do not burst
                        next_sp = now + sp_dt
                if now >= next_tel:
                    self.publish_telemetry()
                    next_tel += tel_dt
                    if next_tel <= now:
                        next_tel = now + tel_dt
            except Exception as e:  # keep publishing whatever happens
                self._note("publish", e)
            self._stop.wait(max(0.0, min(next_sp, next_tel) - time.monotonic()))


def wheel_output_names(n_axles: int) -> list[dict[str, str]]:
    """Per wheel (``2 * n_axles``), field -> output name (``wheel{k}.{field}``), in the order
    of ``simrt.runtime.io.output_names`` (the only simrt module a bridge may import)."""
    names = output_names(n_axles)
    wheels = []
    for k in range(2 * n_axles):
        prefix = f"wheel{k}."
        wheels.append({n[len(prefix):]: n for n in names if n.startswith(prefix)})
    return wheels


def _payload_bytes(query: zenoh.Query) -> bytes | None:
    p = query.payload
    return None if p is None else p.to_bytes()


def _int(x: float) -> int | None:
    return int(x) if math.isfinite(x) else None
