"""zenoh session configs for the HIL bridge: loopback only unless a rig config says otherwise.

zenoh's own default config listens on every interface (``tcp/[::]:0``) and scouts by UDP
multicast (224.0.0.224:7446); neither is acceptable on a rig LAN by accident. Every config
built here therefore starts from ``zenoh.Config()`` and sets, explicitly:

- ``mode`` (``peer`` for the daemon, ``client`` for ``simrt ctl``);
- ``scouting/multicast/enabled = false`` (no multicast discovery, no multicast listening);
- ``scouting/gossip/enabled = false`` (peers do not learn, or autoconnect to, locators
  advertised by others: the session talks only to the endpoints named here);
- ``listen/endpoints`` and ``connect/endpoints`` to the given ``tcp/127.0.0.1:PORT`` lists
  (an empty listen list, not zenoh's mode default, when nothing is to be listened on);
- ``transport/shared_memory/enabled = false`` (payloads are small JSON; no /dev/shm segments
  left behind by a crashed bridge next to the loop's own).

Wider deployments (another host reading telemetry, a remote operator station) are an explicit
rig-config choice through ``from_dict(..., allow_non_loopback=True)``; such a deployment should
also restrict who may do what with zenoh's access control, the ``access_control`` section of
the zenoh config (``enabled``, ``default_permission: "deny"``, ``rules`` allowing e.g. only
``put``/``declare_subscriber`` on ``simrt/<rig>/telemetry/**`` for the telemetry hosts and
``query`` on ``simrt/<rig>/cmd/**`` for the operator station, ``subjects`` by interface, cert
common name or username, ``policies`` tying them together), together with TLS endpoints
(``tls/...`` with ``transport/link/tls`` certificates). Add those with ``insert_json5`` on the
returned config; see the zenoh configuration reference (DEFAULT_CONFIG.json5, "access_control").
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from typing import Any

import zenoh

LOOPBACK = "127.0.0.1"
MODES = ("peer", "client")
CONFIG_KEYS = ("mode", "listen", "connect", "allow_non_loopback")

# proto/host:port[?metadata][#config]; host may be [v6]
_ENDPOINT = re.compile(r"^(?P<proto>[a-z0-9-]+)/(?P<host>\[[^\]]*\]|[^:/?#\[\]]+):(?P<port>\d+)"
                       r"(?P<rest>[?#].*)?$")


def endpoint(port: int) -> str:
    """``tcp/127.0.0.1:PORT``."""
    return f"tcp/{LOOPBACK}:{_port(port, 'port')}"


def _port(port: Any, key: str, *, allow_zero: bool = False) -> int:
    if isinstance(port, bool) or not isinstance(port, int):
        raise ValueError(f"{key}: port must be an integer, got {port!r}")
    if not (0 if allow_zero else 1) <= port <= 65535:
        raise ValueError(f"{key}: port {port} out of range")
    return port


def check_endpoint(ep: Any, key: str, allow_non_loopback: bool = False,
                   *, allow_zero: bool = False) -> str:
    """Validate one endpoint string; without ``allow_non_loopback`` only tcp/udp on 127.0.0.1.

    Raises ValueError naming ``key`` (e.g. ``listen[0]``).
    """
    if not isinstance(ep, str):
        raise ValueError(f"{key}: endpoint must be a string like 'tcp/127.0.0.1:7447', "
                         f"got {ep!r}")
    m = _ENDPOINT.match(ep)
    if m is None:
        if allow_non_loopback:
            return ep  # other locator kinds (unixsock-stream/..., serial/...) at the rig's risk
        raise ValueError(f"{key}: {ep!r} is not a tcp/udp 127.0.0.1 endpoint "
                         "(anything wider needs allow_non_loopback = true)")
    _port(int(m["port"]), key, allow_zero=allow_zero)
    if not allow_non_loopback:
        if m["proto"] not in ("tcp", "udp"):
            raise ValueError(f"{key}: protocol {m['proto']!r} in {ep!r}: only tcp/udp on "
                             "127.0.0.1 without allow_non_loopback = true")
        if m["host"] != LOOPBACK:
            raise ValueError(f"{key}: {ep!r} is not on {LOOPBACK} (a non-loopback endpoint "
                             "needs allow_non_loopback = true in the rig config)")
    return ep


def _config(mode: str, listen: list[str], connect: list[str]) -> zenoh.Config:
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r} is not one of {MODES}")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/multicast/listen", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    cfg.insert_json5("transport/shared_memory/enabled", "false")
    return cfg


def local_config(listen_port: int | None, connect_ports: Iterable[int] = (),
                 mode: str = "peer") -> zenoh.Config:
    """A loopback-only config: listen on ``tcp/127.0.0.1:listen_port`` (None: listen nowhere),
    connect to ``tcp/127.0.0.1:p`` for each of ``connect_ports``; no multicast, no gossip."""
    listen = [] if listen_port is None else [endpoint(listen_port)]
    return _config(mode, listen, [endpoint(p) for p in connect_ports])


def _endpoints(value: Any, key: str, allow: bool, *, allow_zero: bool) -> list[str]:
    if isinstance(value, (str, int)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list):
        raise ValueError(f"{key}: expected a list of endpoints (or ports), got {value!r}")
    out = []
    for k, ep in enumerate(value):
        if isinstance(ep, int) and not isinstance(ep, bool):
            ep = f"tcp/{LOOPBACK}:{_port(ep, f'{key}[{k}]', allow_zero=allow_zero)}"
        out.append(check_endpoint(ep, f"{key}[{k}]", allow, allow_zero=allow_zero))
    return out


def from_dict(d: dict[str, Any]) -> zenoh.Config:
    """The config from a rig config's zenoh section.

    Keys: ``mode`` ("peer" default, or "client"); ``listen`` and ``connect``: lists of
    endpoint strings (``"tcp/127.0.0.1:7447"``) or bare ports (meaning tcp on 127.0.0.1);
    ``allow_non_loopback`` (default False): without it every endpoint must be tcp/udp on
    127.0.0.1 and any other is refused with a ValueError naming its key. Multicast scouting and
    gossip stay off in every case. With ``allow_non_loopback``, also configure zenoh's
    ``access_control`` (and TLS) on the returned config: see this module's docstring.
    Unknown keys raise ValueError (a typo must not silently fall back to a default).
    """
    if not isinstance(d, dict):
        raise ValueError(f"zenoh config: expected a table, got {type(d).__name__}")
    unknown = sorted(set(d) - set(CONFIG_KEYS))
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown zenoh config key (known: "
                         f"{', '.join(CONFIG_KEYS)})")
    allow = d.get("allow_non_loopback", False)
    if not isinstance(allow, bool):
        raise ValueError(f"allow_non_loopback: expected true/false, got {allow!r}")
    mode = d.get("mode", "peer")
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r} is not one of {MODES}")
    listen = _endpoints(d.get("listen", []), "listen", allow, allow_zero=True)
    connect = _endpoints(d.get("connect", []), "connect", allow, allow_zero=False)
    return _config(mode, listen, connect)


def endpoints_of(cfg: zenoh.Config) -> dict[str, Any]:
    """The settings this module controls, read back from a config (for checks and logs)."""
    def get(key):
        v = cfg.get_json(key)
        return json.loads(v) if isinstance(v, str) else v
    return {"mode": get("mode"), "listen": get("listen/endpoints"),
            "connect": get("connect/endpoints"),
            "multicast": get("scouting/multicast/enabled"),
            "multicast_listen": get("scouting/multicast/listen"),
            "gossip": get("scouting/gossip/enabled"),
            "shared_memory": get("transport/shared_memory/enabled")}
