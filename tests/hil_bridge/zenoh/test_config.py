"""Session configs: loopback endpoints only, no multicast/gossip; wider only when explicit."""

import os

import pytest

from hil_bridge.zenoh import Client, ZenohBridge
from hil_bridge.zenoh.config import endpoints_of, from_dict, local_config

from .conftest import RIG, free_port


def _assert_closed(info):
    assert info["multicast"] is False
    assert info["multicast_listen"] is False
    assert info["gossip"] is False


def test_local_config_loopback_only():
    info = endpoints_of(local_config(7447, [7448, 7449]))
    _assert_closed(info)
    assert info["mode"] == "peer"
    assert info["listen"] == ["tcp/127.0.0.1:7447"]
    assert info["connect"] == ["tcp/127.0.0.1:7448", "tcp/127.0.0.1:7449"]


def test_local_config_no_listen_means_none():
    # not zenoh's mode default (tcp/[::]:0 for a peer)
    info = endpoints_of(local_config(None, [7448], mode="client"))
    _assert_closed(info)
    assert info["mode"] == "client"
    assert info["listen"] == []
    assert info["connect"] == ["tcp/127.0.0.1:7448"]


def test_local_config_bad_mode():
    with pytest.raises(ValueError, match="mode"):
        local_config(7447, mode="router")


def test_from_dict_defaults_and_ports():
    info = endpoints_of(from_dict({"listen": [7447], "connect": ["tcp/127.0.0.1:7448"]}))
    _assert_closed(info)
    assert info["listen"] == ["tcp/127.0.0.1:7447"]
    assert info["connect"] == ["tcp/127.0.0.1:7448"]
    assert endpoints_of(from_dict({}))["listen"] == []


@pytest.mark.parametrize("d, key", [
    ({"listen": ["tcp/0.0.0.0:7447"]}, "listen[0]"),
    ({"listen": ["tcp/[::]:7447"]}, "listen[0]"),
    ({"connect": [7448, "tcp/192.168.1.10:7447"]}, "connect[1]"),
    ({"connect": ["tcp/localhost:7447"]}, "connect[0]"),
    ({"connect": ["tls/127.0.0.1:7447"]}, "connect[0]"),
    ({"connect": ["udp/10.0.0.1:7447"]}, "connect[0]"),
    ({"connect": ["nonsense"]}, "connect[0]"),
    ({"connect": [0]}, "connect[0]"),
    ({"listen": "tcp/0.0.0.0:7447"}, "listen[0]"),
    ({"allow_non_loopback": "yes"}, "allow_non_loopback"),
    ({"multicast": True}, "multicast"),
    ({"mode": "router"}, "mode"),
])
def test_from_dict_refuses_wider(d, key):
    with pytest.raises(ValueError) as e:
        from_dict(d)
    assert str(e.value).startswith(key + ":")


def test_from_dict_wider_when_explicit():
    info = endpoints_of(from_dict({"listen": ["tcp/0.0.0.0:7447"],
                                   "connect": ["tcp/192.168.1.10:7447"],
                                   "allow_non_loopback": True}))
    _assert_closed(info)  # multicast scouting and gossip stay off regardless
    assert info["listen"] == ["tcp/0.0.0.0:7447"]
    assert info["connect"] == ["tcp/192.168.1.10:7447"]


def _own_sockets():
    """(proto, local ip hex, port) of this process's inet sockets, from /proc."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/net/{proto}") as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[9] in inodes:
                    ip, port = cols[1].split(":")
                    out.append((proto, ip, int(port, 16)))
    return out


@pytest.mark.skipif(not os.path.exists("/proc/self/net/tcp"), reason="needs Linux /proc")
def test_sessions_bind_loopback_only(handler):
    port = free_port()
    with ZenohBridge(local_config(port), RIG, None, handler) as br, Client(port) as c:
        assert c.ctl("status", {}, rig=RIG)["ok"]
        socks = _own_sockets()  # every inet socket of this process: no UDP (multicast)
        assert br.running and any(s[2] == port for s in socks)
        loopback = {"0100007F", "0000000000000000FFFF00000100007F"}
        assert all(s[0].startswith("tcp") and s[1] in loopback for s in socks), socks
