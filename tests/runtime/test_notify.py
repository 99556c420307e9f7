"""systemd notify protocol (simrt.runtime.notify) and the unit files in systemd/."""

import configparser
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from simrt.runtime.notify import Notifier, Watchdog

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "systemd" / "simrt.service"
BRIDGE = ROOT / "systemd" / "simrt-bridge@.service"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux only")


@pytest.fixture
def sock_path(tmp_path):
    """A bound AF_UNIX datagram socket on a path (kept under the 108-byte sun_path limit)."""
    d = tmp_path if len(str(tmp_path)) < 80 else Path(tempfile.mkdtemp(prefix="simrt-n"))
    path = d / "notify.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(str(path))
    s.settimeout(1.0)
    yield s, str(path)
    s.close()


def _recv_all(s: socket.socket) -> list[str]:
    out = []
    s.settimeout(0.05)
    while True:
        try:
            out.append(s.recv(4096).decode())
        except (TimeoutError, BlockingIOError):
            return out


def test_datagrams_on_path_socket(sock_path):
    s, path = sock_path
    n = Notifier({"NOTIFY_SOCKET": path})
    assert n.enabled
    assert n.ready()
    assert n.status("armed: 8 workers\nready")
    assert n.watchdog()
    assert n.stopping()
    assert n.ready(status="running")
    assert _recv_all(s) == ["READY=1", "STATUS=armed: 8 workers ready", "WATCHDOG=1",
                            "STOPPING=1", "READY=1\nSTATUS=running"]
    assert n.sent == 5 and n.failures == 0


def test_abstract_socket():
    name = f"simrt-test-{os.getpid()}"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind("\0" + name)
    try:
        n = Notifier({"NOTIFY_SOCKET": "@" + name})
        assert n.enabled and n.ready() and n.extend_timeout(2.5)
        assert _recv_all(s) == ["READY=1", "EXTEND_TIMEOUT_USEC=2500000"]
    finally:
        s.close()


def test_disabled_without_socket():
    n = Notifier({})
    assert not n.enabled
    assert not n.ready() and not n.watchdog() and not n.stopping()
    assert n.watchdog_interval_s() is None
    assert n.failures == 0
    w = Watchdog(n)
    assert not w.enabled and not w.tick(True, 0.0)
    assert not Notifier({"NOTIFY_SOCKET": "vsock:2:1234"}).enabled


def test_socket_gone_counts_failures(sock_path):
    s, path = sock_path
    n = Notifier({"NOTIFY_SOCKET": path})
    assert n.ready()
    s.close()
    os.unlink(path)
    assert not n.watchdog()
    assert not n.status("x")
    assert n.failures == 2 and n.last_error is not None
    n.close()


def test_unset_environment(sock_path):
    _, path = sock_path
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000", "WATCHDOG_PID": str(os.getpid()),
           "OTHER": "1"}
    n = Notifier(env, unset_environment=True)
    assert env == {"OTHER": "1"}
    assert n.enabled and n.watchdog_interval_s() == 1.0


def test_watchdog_interval(sock_path):
    _, path = sock_path
    pid = str(os.getpid())
    base = {"NOTIFY_SOCKET": path}
    assert Notifier(base).watchdog_interval_s() is None
    assert Notifier({**base, "WATCHDOG_USEC": "2000000"}).watchdog_interval_s() == 1.0
    assert Notifier({**base, "WATCHDOG_USEC": "2000000",
                     "WATCHDOG_PID": pid}).watchdog_interval_s() == 1.0
    assert Notifier({**base, "WATCHDOG_USEC": "2000000",
                     "WATCHDOG_PID": str(os.getpid() + 1)}).watchdog_interval_s() is None
    assert Notifier({**base, "WATCHDOG_USEC": "0"}).watchdog_interval_s() is None
    assert Notifier({**base, "WATCHDOG_USEC": "x"}).watchdog_interval_s() is None
    assert Notifier({"WATCHDOG_USEC": "2000000"}).watchdog_interval_s() is None


def test_watchdog_paced_and_only_when_healthy(sock_path):
    s, path = sock_path
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    w = Watchdog(n)
    assert w.enabled and w.interval_s == 1.0
    # supervisor checks every 0.1 s for 3 s; healthy until 1.5 s, unhealthy after
    sent_at = []
    for k in range(31):
        t = 0.1 * k
        if w.tick(healthy=t < 1.5, now_s=t):
            sent_at.append(round(t, 6))
    assert sent_at == [0.0, 1.0]
    assert w.withheld == 16
    assert _recv_all(s) == ["WATCHDOG=1", "WATCHDOG=1"]
    # healthy again: sends at once (the interval since the last send has passed)
    assert w.tick(True, 3.0) and not w.tick(True, 3.5) and w.tick(True, 4.0)
    assert _recv_all(s) == ["WATCHDOG=1", "WATCHDOG=1"]
    assert w.sent == 4


# ---- unit files ------------------------------------------------------------------------------

def _parse_unit(path: Path) -> configparser.ConfigParser:
    # systemd units allow repeated keys and are case sensitive: strict=False, optionxform=str
    cp = configparser.ConfigParser(strict=False, interpolation=None, delimiters=("=",),
                                   comment_prefixes=("#", ";"), empty_lines_in_values=False)
    cp.optionxform = str
    cp.read_string(path.read_text())
    return cp


def test_unit_keys():
    u = _parse_unit(UNIT)
    s = u["Service"]
    assert s["Type"] == "notify"
    assert s["NotifyAccess"] == "main"
    assert s["ExecStart"].split()[:2] == ["/opt/simrt/.venv/bin/simrt", "daemon"]
    assert s["WatchdogSec"] == "2s"
    assert s["Restart"] == "on-failure"
    assert s["KillMode"] == "mixed"
    assert s["CPUAffinity"] == "0-1"
    assert s["CPUSchedulingPolicy"] == "fifo"
    assert 1 <= int(s["CPUSchedulingPriority"]) <= 99
    assert s["LimitRTPRIO"] == "99"
    assert s["LimitMEMLOCK"] == "infinity"
    assert s["User"] == "simrt"
    assert set(s["CapabilityBoundingSet"].split()) == {"CAP_SYS_NICE", "CAP_IPC_LOCK"}
    assert set(s["AmbientCapabilities"].split()) == {"CAP_SYS_NICE", "CAP_IPC_LOCK"}
    assert "AF_CAN" in s["RestrictAddressFamilies"].split()
    # options that would break SCHED_FIFO, mlock, the JIT or the shared rings
    for k in ("RestrictRealtime", "MemoryDenyWriteExecute", "PrivateDevices", "PrivateIPC",
              "PrivateUsers", "AllowedCPUs"):
        assert k not in s, k
    b = _parse_unit(BRIDGE)
    assert b["Unit"]["PartOf"] == "simrt.service"
    assert b["Service"]["CPUAffinity"] == "0-1"


# systemd-analyze verify on a development machine: the ExecStart binaries of the units
# live in /opt/simrt/.venv, which is not installed here ("Command ... is not executable: No
# such file or directory"), and the user simrt may not exist (systemd 252 does not check it,
# newer ones may). Those lines are expected; any other line (unknown key, bad value, bad
# dependency) is an error in the unit.
_EXPECTED = (
    re.compile(r"Command /opt/simrt/\S+ is not executable: No such file or directory"),
    re.compile(r"\b[Uu]ser\b.*\bsimrt\b|\bsimrt\b.*\b[Uu]ser\b"),
)


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
@pytest.mark.parametrize("unit", [UNIT, BRIDGE], ids=lambda p: p.name)
def test_unit_verifies(unit):
    r = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True,
                       text=True, timeout=60)
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.strip()]
    unexpected = [ln for ln in lines if not any(p.search(ln) for p in _EXPECTED)]
    assert not unexpected, "\n".join(unexpected)
