"""Several processes on one CAN bus through a python-can-remote server (loopback only).

The python-can ``virtual`` interface is in-process only; to let the simulator's CAN bridge,
an ECU and a logger run as separate processes without CAN hardware (or vcan), one process
runs a python-can-remote server that owns a ``virtual`` channel, and every participant opens
``can.Bus(**bus_config(port))`` (interface ``remote``, a websocket client). The server opens
one virtual bus per client on the same channel, so a frame sent by one client reaches all the
others (not the sender: virtual buses do not echo by default).

The server is bound to 127.0.0.1 only: python-can-remote's own default (``RemoteServer()``
and ``python -m can_remote``) listens on 0.0.0.0, i.e. it would put the rig bus on every
network the host is on, unauthenticated. Never start it that way.

In a thread::

    srv = start_server("simrt", 0)          # 0: pick a free port (srv.port)
    bus = can.Bus(**bus_config(srv.port, "simrt"))
    ...
    srv.stop()

or as its own process: ``python -m hil_bridge.can.remote --channel simrt --port 54701``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import threading
from typing import Any
from urllib.parse import quote

from can_remote import RemoteServer

HOST = "127.0.0.1"
DEFAULT_PORT = 54701   # python-can-remote's default port

logger = logging.getLogger(__name__)


class ServerHandle:
    """A running python-can-remote server (thread ``thread``); ``stop()`` ends it."""

    def __init__(self, server: RemoteServer, channel: str):
        self.server = server
        self.channel = channel
        self.host, self.port = server.server_address[:2]
        self.thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1},
                                       name=f"can-remote-{self.port}", daemon=True)
        self._stopped = False

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}/"

    def bus_config(self) -> dict[str, Any]:
        return bus_config(self.port, self.channel)

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop accepting, close every client connection, release the port. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        if self.thread.is_alive():
            self.server.shutdown()           # returns once serve_forever has left
            self.thread.join(timeout_s)
        for proto in list(self.server.clients):
            proto.running = False
            with contextlib.suppress(Exception):
                proto.terminate(RuntimeError("server stopped"))
        self.server.server_close()

    def __enter__(self) -> ServerHandle:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_server(channel: str, port: int = DEFAULT_PORT, **bus_kwargs: Any) -> ServerHandle:
    """Serve python-can ``virtual`` channel ``channel`` on ws://127.0.0.1:``port``/.

    ``port`` 0 picks a free port (read it from the handle's ``port``). ``bus_kwargs`` go to
    the server-side ``can.Bus`` of every client and override what the client asks for (the
    server's ``interface`` and ``channel`` always win, so a client cannot open another bus).
    Raises ``OSError`` if the port is taken.
    """
    config = dict(bus_kwargs)
    config.update(interface="virtual", channel=str(channel))
    server = RemoteServer(host=HOST, port=int(port), **config)
    handle = ServerHandle(server, str(channel))
    handle.thread.start()
    return handle


def bus_config(port: int, channel: str | None = None, host: str = HOST) -> dict[str, Any]:
    """``can.Bus(**bus_config(port))`` kwargs of a client of the server on ``port``.

    The server decides which virtual channel a client gets; ``channel`` only goes into the
    URL path (the server ignores the path) so that the config names the bus it is for.
    """
    path = quote(str(channel), safe="") if channel else ""
    return {"interface": "remote", "channel": f"ws://{host}:{int(port)}/{path}"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil_bridge.can.remote",
                                 description="python-can-remote server on 127.0.0.1 backed by "
                                             "a python-can virtual channel")
    ap.add_argument("--channel", default="simrt", help="virtual channel name")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (0: any free)")
    a = ap.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    srv = start_server(a.channel, a.port)
    print(f"serving virtual channel {a.channel!r} on {srv.url}", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        srv.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
