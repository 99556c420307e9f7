"""systemd notify protocol (sd_notify(3)) for the supervisor: READY, STATUS, STOPPING, WATCHDOG.

A datagram per notification to the AF_UNIX socket named by ``NOTIFY_SOCKET`` (a path, or an
abstract name written ``@name``). Nothing here raises when the socket is absent or gone, and
nothing blocks: sends are ``MSG_DONTWAIT`` and failures are counted (``failures``,
``last_error``), because a lost notification must never take the supervisor down.

The ``sdnotify`` package is not used: it reads ``os.environ`` only (no injected environment
for tests), connects once at construction and swallows errors without counting them.

Runs in the supervisor, never in the loop process.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping, MutableMapping

_ENV_KEYS = ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID")


def _address(raw: str) -> str | None:
    """``NOTIFY_SOCKET`` -> the address for ``sendto``; None for what is not AF_UNIX."""
    if raw.startswith("@") and len(raw) > 1:
        return "\0" + raw[1:]
    if raw.startswith("/"):
        return raw
    return None  # e.g. systemd's vsock: addresses; not supported here


class Notifier:
    """Sends notifications to systemd if ``NOTIFY_SOCKET`` is set; does nothing otherwise.

    ``env`` is the environment to read (``os.environ`` by default). With
    ``unset_environment=True`` the three variables are removed from it afterwards (as
    ``sd_notify(unset_environment=1)`` does), so spawned children do not inherit them.
    """

    def __init__(self, env: Mapping[str, str] | None = None, *,
                 unset_environment: bool = False) -> None:
        env = os.environ if env is None else env
        raw = env.get("NOTIFY_SOCKET", "")
        self.socket_name: str = raw
        self._addr = _address(raw) if raw else None
        self.enabled: bool = self._addr is not None
        self._watchdog_usec = env.get("WATCHDOG_USEC")
        self._watchdog_pid = env.get("WATCHDOG_PID")
        self._sock: socket.socket | None = None
        self.sent = 0
        self.failures = 0
        self.last_error: OSError | None = None
        if unset_environment and isinstance(env, MutableMapping):
            for k in _ENV_KEYS:
                env.pop(k, None)

    def notify(self, *fields: str) -> bool:
        """Send ``fields`` ("KEY=value") as one datagram; True if it was sent."""
        if not self.enabled:
            return False
        data = "\n".join(fields).encode("utf-8")
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX,
                                           socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto(data, socket.MSG_DONTWAIT | socket.MSG_NOSIGNAL, self._addr)
        except OSError as e:  # ENOENT, ECONNREFUSED, EAGAIN, ...: counted, never raised
            self.failures += 1
            self.last_error = e
            return False
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        """``READY=1`` (with a ``STATUS=`` in the same datagram if given)."""
        if status is None:
            return self.notify("READY=1")
        return self.notify("READY=1", _status(status))

    def status(self, text: str) -> bool:
        """``STATUS=text`` (one line: newlines become spaces)."""
        return self.notify(_status(text))

    def stopping(self) -> bool:
        """``STOPPING=1``: the service is shutting down."""
        return self.notify("STOPPING=1")

    def watchdog(self) -> bool:
        """``WATCHDOG=1``: keep-alive; send it only when healthy (see ``Watchdog``)."""
        return self.notify("WATCHDOG=1")

    def extend_timeout(self, seconds: float) -> bool:
        """``EXTEND_TIMEOUT_USEC=``: more time for the current start/stop (e.g. compiling)."""
        return self.notify(f"EXTEND_TIMEOUT_USEC={max(0, round(seconds * 1e6))}")

    def watchdog_interval_s(self) -> float | None:
        """Keep-alive interval in s: half of ``WATCHDOG_USEC``; None if there is no watchdog.

        None too when notifications are disabled, when ``WATCHDOG_USEC`` is not a positive
        integer, or when ``WATCHDOG_PID`` is set and names another process (the watchdog is
        the supervisor's, not an inheriting child's).
        """
        if not self.enabled or not self._watchdog_usec:
            return None
        try:
            usec = int(self._watchdog_usec)
        except ValueError:
            return None
        if usec <= 0:
            return None
        if self._watchdog_pid:
            try:
                pid = int(self._watchdog_pid)
            except ValueError:
                return None
            if pid != os.getpid():
                return None
        return usec / 2 / 1e6

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> Notifier:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _status(text: str) -> str:
    return "STATUS=" + " ".join(str(text).splitlines())


class Watchdog:
    """Paces ``WATCHDOG=1``: at most once per interval, and only while the loop is healthy.

    The supervisor calls ``tick(healthy, now_s)`` from its own periodic check (any rate
    faster than the interval); ``healthy`` is its verdict on the loop (heartbeat advancing,
    no fault). While unhealthy nothing is sent, so systemd's ``WatchdogSec=`` expires and
    systemd kills the stuck service. ``interval_s`` defaults to the notifier's
    ``watchdog_interval_s()``; with neither, the watchdog is disabled and ticks do nothing.
    """

    def __init__(self, notifier: Notifier, interval_s: float | None = None) -> None:
        self.notifier = notifier
        self.interval_s = notifier.watchdog_interval_s() if interval_s is None else interval_s
        self.enabled = notifier.enabled and self.interval_s is not None and self.interval_s > 0
        self._last_s: float | None = None
        self.sent = 0
        self.withheld = 0  # ticks on which the loop was unhealthy

    def tick(self, healthy: bool, now_s: float) -> bool:
        """One check; True if a ``WATCHDOG=1`` was sent. ``now_s``: a monotonic clock in s."""
        if not self.enabled:
            return False
        if not healthy:
            self.withheld += 1
            return False
        if self._last_s is not None and now_s - self._last_s < self.interval_s:
            return False
        self._last_s = now_s
        ok = self.notifier.watchdog()
        self.sent += ok
        return ok
