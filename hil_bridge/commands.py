"""The rig commands (``start``, ``stop``, ``status``, ``scenario``, ``set-adhesion``): one
implementation behind every transport that carries them (the zenoh queryables, the Foxglove
services).

A command's payload is a JSON object (an empty payload means ``{}``), validated strictly
(pydantic, unknown fields refused, no string-to-number coercion, finite numbers). The reply
is always ``{"ok": true, "result": ...}`` or ``{"ok": false, "error": "<command>: <field>:
<problem>"}``. Model-changing commands (``MODEL_CHANGING``) are refused while
``handler.status()["state"] == "running"``. Handler calls are serialized (one command at a
time, whichever transport it came by). Nothing raises out of ``Commands.handle``; every
outcome is counted by command and by transport.
"""

from __future__ import annotations

import json
import math
import threading
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

COMMANDS = ("start", "stop", "status", "scenario", "set-adhesion")
MODEL_CHANGING = frozenset({"scenario", "set-adhesion"})
MAX_PAYLOAD = 64 * 1024
OUTCOMES = ("accepted", "rejected", "failed")  # how a command ended (counted)


class Handler(Protocol):
    """What the commands dispatch to (the daemon); each returns (ok, message/result)."""

    def start(self) -> tuple[bool, Any]: ...
    def stop(self) -> tuple[bool, Any]: ...
    def status(self) -> dict: ...
    def scenario(self, name: str) -> tuple[bool, Any]: ...
    def set_adhesion(self, mu: float, from_m: float, to_m: float) -> tuple[bool, Any]: ...


class _Cmd(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class StartCmd(_Cmd):
    pass


class StopCmd(_Cmd):
    pass


class StatusCmd(_Cmd):
    pass


class ScenarioCmd(_Cmd):
    name: str = Field(min_length=1, max_length=256)


class SetAdhesionCmd(_Cmd):
    """A low-adhesion zone: friction factor ``mu`` in (0, 1] from ``from_m`` to ``to_m``."""

    mu: float = Field(gt=0.0, le=1.0, allow_inf_nan=False)
    from_m: float = Field(ge=0.0, allow_inf_nan=False)
    to_m: float = Field(allow_inf_nan=False)

    @field_validator("to_m")
    @classmethod
    def _after_from(cls, v: float, info) -> float:
        f = info.data.get("from_m")
        if f is not None and not v > f:
            raise ValueError(f"must be greater than from_m ({f})")
        return v


SCHEMAS: dict[str, type[_Cmd]] = {
    "start": StartCmd, "stop": StopCmd, "status": StatusCmd,
    "scenario": ScenarioCmd, "set-adhesion": SetAdhesionCmd,
}


class CommandError(Exception):
    """A command refused before or by dispatch (its message goes into the error reply)."""


def clean(obj: Any) -> Any:
    """A JSON-safe copy: non-finite floats -> None, tuples -> lists, numpy scalars -> Python."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    item = getattr(obj, "item", None)  # numpy scalar / 0-d array
    if callable(item):
        try:
            return clean(item())
        except (TypeError, ValueError):
            pass
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return clean(tolist())
    return str(obj)


def dumps(obj: Any) -> bytes:
    return json.dumps(clean(obj), separators=(",", ":"), allow_nan=False).encode()


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed")


def parse_payload(command: str, raw: bytes | None) -> _Cmd:
    """Decode and validate a command payload; CommandError naming the field otherwise."""
    if raw is None or not raw.strip():
        data: Any = {}
    else:
        if len(raw) > MAX_PAYLOAD:
            raise CommandError(f"{command}: payload: too large ({len(raw)} bytes)")
        try:
            data = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
        except (UnicodeDecodeError, ValueError, RecursionError) as e:  # too deep: Recursion
            raise CommandError(f"{command}: payload: not JSON ({e})") from None
    if not isinstance(data, dict):
        raise CommandError(f"{command}: payload: expected a JSON object, got "
                           f"{type(data).__name__}")
    try:
        return SCHEMAS[command].model_validate(data)
    except ValidationError as e:
        parts = []
        for err in e.errors():
            loc = ".".join(str(x) for x in err["loc"]) or "payload"
            parts.append(f"{loc}: {err['msg']}")
        raise CommandError(f"{command}: " + "; ".join(parts)) from None


def _outcome(ret: Any) -> tuple[bool, Any]:
    if isinstance(ret, tuple) and len(ret) == 2 and isinstance(ret[0], bool):
        return ret
    return True, ret


def request_schema(command: str) -> dict:
    """The JSON schema of a command's payload (for transports that advertise one)."""
    return SCHEMAS[command].model_json_schema()


REPLY_SCHEMA = {
    "type": "object", "title": "simrt.CommandReply",
    "properties": {"ok": {"type": "boolean"}, "result": {},
                   "error": {"type": "string", "description": "<command>: <field>: <problem>"}},
    "required": ["ok"]}


class Commands:
    """Validate, apply the lifecycle rule, dispatch to ``handler`` and count; shared by
    every transport of one daemon (one lock: one command at a time)."""

    def __init__(self, handler: Handler):
        self.handler = handler
        self.listeners: list = []  # called (via, command, reply) after each command
        self._lock = threading.Lock()
        self._stats_lock = threading.Lock()
        self._stats: dict[tuple[str, str], dict[str, int]] = {}  # (via, command) -> counts

    def stats(self, via: str | None = None) -> dict:
        """Per command ``accepted`` (dispatched, handler ok), ``rejected`` (malformed payload
        or refused by the lifecycle rule) and ``failed`` (handler returned not ok or
        raised), for one transport (``via``) or summed over all."""
        with self._stats_lock:
            out = {c: dict.fromkeys(OUTCOMES, 0) for c in COMMANDS}
            for (v, c), counts in self._stats.items():
                if via is None or v == via:
                    for kind, n in counts.items():
                        out[c][kind] += n
            return out

    def _count(self, via: str, command: str, kind: str) -> None:
        with self._stats_lock:
            row = self._stats.setdefault((via, command), dict.fromkeys(OUTCOMES, 0))
            row[kind] += 1

    def handle(self, command: str, raw: bytes | None, via: str = "direct") -> dict:
        """Validate and dispatch one command; the reply object. Never raises."""
        reply = self._handle(command, raw, via)
        for listen in list(self.listeners):
            try:
                listen(via, command, reply)
            except Exception:  # a listener's failure is its own business
                pass
        return reply

    def _handle(self, command: str, raw: bytes | None, via: str) -> dict:
        if command not in SCHEMAS:
            return {"ok": False, "error": f"command: unknown {command!r}"}
        try:
            cmd = parse_payload(command, raw)
        except CommandError as e:
            self._count(via, command, "rejected")
            return {"ok": False, "error": str(e)}
        with self._lock:
            try:
                if command in MODEL_CHANGING and self._state() == "running":
                    self._count(via, command, "rejected")
                    return {"ok": False, "error": f"{command}: refused while the "
                            "simulation is running (stop it first)"}
                ok, result = self._dispatch(command, cmd)
            except Exception as e:
                self._count(via, command, "failed")
                return {"ok": False, "error": f"{command}: handler error: {e}"}
        if ok:
            self._count(via, command, "accepted")
            return {"ok": True, "result": clean(result)}
        self._count(via, command, "failed")
        return {"ok": False, "error": f"{command}: {result}"}

    def _state(self) -> Any:
        ok, st = _outcome(self.handler.status())
        if not ok or not isinstance(st, dict):
            raise RuntimeError(f"status() gave no state ({st!r})")
        return st.get("state")

    def _dispatch(self, command: str, cmd: _Cmd) -> tuple[bool, Any]:
        h = self.handler
        if command == "start":
            return _outcome(h.start())
        if command == "stop":
            return _outcome(h.stop())
        if command == "status":
            return _outcome(h.status())
        if command == "scenario":
            return _outcome(h.scenario(cmd.name))
        return _outcome(h.set_adhesion(cmd.mu, cmd.from_m, cmd.to_m))
