"""The ``simrt ctl`` backend: commands, liveliness and telemetry from the daemon's bridge.

Client sessions are zenoh ``client`` mode on ``tcp/127.0.0.1:<connect_port>`` only
(``config.local_config``): opening fails at once when nothing listens there, which reads as
"the daemon is not running". ``Client`` keeps one session for several calls; the module
functions open and close one per call.
"""

from __future__ import annotations

import json
import queue
import time
from typing import Any

import zenoh

from .bridge import rig_key
from .config import local_config

NO_REPLY = "no reply (is the daemon running?)"


def _decode(raw: bytes) -> Any:
    return json.loads(raw.decode("utf-8"))


def _encode(payload: dict | str | bytes | None) -> bytes:
    if payload is None:
        return b"{}"
    if isinstance(payload, bytes):
        return payload
    if isinstance(payload, str):
        return payload.encode()
    return json.dumps(payload, allow_nan=False).encode()


class Client:
    """One client session to the bridge listening on ``tcp/127.0.0.1:connect_port``."""

    def __init__(self, connect_port: int, *, config: zenoh.Config | None = None):
        self.session = zenoh.open(config if config is not None
                                  else local_config(None, [connect_port], mode="client"))

    def close(self) -> None:
        self.session.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def ctl(self, command: str, payload: dict | str | bytes | None = None, *, rig: str,
            timeout_s: float = 2.0) -> dict:
        """Send one command (dict as JSON; str/bytes sent as given) and return the decoded
        reply, ``{"ok": True, "result": ...}`` or ``{"ok": False, "error": ...}``."""
        key = rig_key(rig, "cmd", command)
        # no consolidation: the first reply is delivered as it arrives
        replies = self.session.get(key, payload=_encode(payload), timeout=timeout_s,
                                   consolidation=zenoh.ConsolidationMode.NONE)
        for reply in replies:
            if reply.ok is not None:
                try:
                    out = _decode(reply.ok.payload.to_bytes())
                except ValueError as e:
                    return {"ok": False, "error": f"undecodable reply: {e}"}
                if isinstance(out, dict):
                    return out
                return {"ok": False, "error": f"unexpected reply: {out!r}"}
            raw = reply.err.payload.to_bytes()
            try:
                out = _decode(raw)
            except ValueError:
                out = None
            if isinstance(out, dict) and "ok" in out:
                return out
            return {"ok": False, "error": raw.decode("utf-8", "replace")}
        return {"ok": False, "error": NO_REPLY}

    def alive(self, rig: str, timeout_s: float = 1.0) -> bool:
        """True when the bridge's liveliness token ``simrt/<rig>/alive`` is declared."""
        key = rig_key(rig, "alive")
        return any(r.ok is not None for r in self.session.liveliness().get(key,
                                                                           timeout=timeout_s))

    def subscribe(self, key: str, n: int, timeout: float) -> list[Any]:
        """The first ``n`` samples on ``key`` (JSON-decoded; undecodable ones as bytes) within
        ``timeout`` seconds; fewer when the time runs out."""
        q: queue.SimpleQueue = queue.SimpleQueue()
        sub = self.session.declare_subscriber(key, lambda s: q.put(s.payload.to_bytes()))
        out: list[Any] = []
        deadline = time.monotonic() + timeout
        try:
            while len(out) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    raw = q.get(timeout=left)
                except queue.Empty:
                    break
                try:
                    out.append(_decode(raw))
                except ValueError:
                    out.append(raw)
        finally:
            sub.undeclare()
        return out


def _open(connect_port: int) -> Client | None:
    try:
        return Client(connect_port)
    except zenoh.ZError:
        return None


def ctl(command: str, payload: dict | str | bytes | None = None, *, rig: str,
        connect_port: int, timeout_s: float = 2.0) -> dict:
    """One command to the daemon of ``rig`` on ``tcp/127.0.0.1:connect_port``; the decoded
    JSON reply, or ``{"ok": False, "error": "no reply (is the daemon running?)"}``."""
    client = _open(connect_port)
    if client is None:
        return {"ok": False, "error": NO_REPLY}
    with client:
        return client.ctl(command, payload, rig=rig, timeout_s=timeout_s)


def alive(rig: str, connect_port: int, timeout_s: float = 1.0) -> bool:
    """Whether the bridge of ``rig`` is up (its liveliness token answers)."""
    client = _open(connect_port)
    if client is None:
        return False
    with client:
        return client.alive(rig, timeout_s)


def subscribe(key: str, n: int, timeout: float, *, connect_port: int) -> list[Any]:
    """The first ``n`` JSON samples on ``key`` within ``timeout`` s (see ``Client.subscribe``)."""
    client = _open(connect_port)
    if client is None:
        return []
    with client:
        return client.subscribe(key, n, timeout)
