"""The daemon: systemd notify and watchdog, clean stop on SIGTERM, safe state on a fault."""

import json
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from simrt.config import ConfigError
from simrt.record.check import check
from simrt.record.reader import read
from simrt.record.replay import replay
from simrt.runtime import stale
from simrt.runtime.shm import SHM_DIR
from simrt.runtime.supervisor import EXIT_FAULT, EXIT_LOST, Supervisor, load_rig
from tests.runtime.conftest import ROOT
from tests.util import wait_until


def _rig(tmp_path, duration="0.3", extra=""):
    p = tmp_path / "rig.toml"
    dur = f"duration_s = {duration}\n" if duration else ""
    p.write_text(f'''name = "test"
layout = "inline"
mode = "realtime"
[run]
vehicle = "{ROOT}/config/vehicles/single_wheelset.toml"
track = "{ROOT}/tracks/straight.toml"
speed_kmh = 36
{dur}{extra}
[record]
dir = "{tmp_path}/rec"
keyframe_s = 0.1
[watchdog]
heartbeat_timeout_s = 2.0
status_period_s = 0.1
''')
    return p


def _listen(tmp_path):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = str(tmp_path / "notify.sock")
    s.bind(path)
    s.setblocking(False)
    return s, path


def _drain(s):
    out = []
    while True:
        try:
            out.append(s.recv(4096).decode())
        except BlockingIOError:
            return out


class _Collector(threading.Thread):
    """Reads the notify socket while the daemon runs (its queue holds few datagrams)."""

    def __init__(self, sock):
        super().__init__(daemon=True)
        self.sock, self.msgs, self.done = sock, [], threading.Event()

    def run(self):
        while not self.done.is_set():
            self.msgs += _drain(self.sock)
            time.sleep(0.005)
        self.msgs += _drain(self.sock)


@pytest.fixture(autouse=True)
def no_segment_left():
    """Every exit of every test here: no simrt segment it created is left in /dev/shm
    (new since the test began, and stale: its creator gone, nobody mapping it)."""
    before = set(os.listdir(SHM_DIR))
    yield
    left = [s["name"] for s in stale.find() if s["name"] not in before]
    assert not left, f"segments left in {SHM_DIR}: {left}"


def test_bad_rig_config_names_file_key_and_rule(tmp_path):
    p = _rig(tmp_path, extra="dt = 0.5")
    with pytest.raises(ConfigError, match=r"rig\.toml.*run\.dt"):
        load_rig(p)


@pytest.mark.realtime
def test_notify_watchdog_and_a_verified_recording(tmp_path):
    sock, path = _listen(tmp_path)
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "100000"}
    sup = Supervisor(load_rig(_rig(tmp_path)), env=env)
    col = _Collector(sock)
    col.start()
    try:
        code = sup.run()
    finally:
        col.done.set()
        col.join(5)
        sock.close()
    msgs = col.msgs
    assert code == 0 and sup.summary["loop_state"] == "stopped"
    assert msgs.count("READY=1\nSTATUS=armed: test on layout inline") == 1
    assert "WATCHDOG=1" in msgs and msgs[-1] == "STOPPING=1"
    assert any(m.startswith("STATUS=running") for m in msgs)
    assert msgs.index("WATCHDOG=1") > [m.startswith("READY=1") for m in msgs].index(True)
    rec = sup.summary["recording_path"]
    assert check(rec)["ok"]
    rep = replay(rec)
    assert rep["ok"] and rep["compared"]["state"] == 60  # 0.3 s every 5 ms


@pytest.mark.realtime
def test_a_fault_puts_the_rig_in_its_safe_state_first(tmp_path):
    """40 mm off the centre: the derailment limit at once -> safe state, event, exit 3."""
    sup = Supervisor(load_rig(_rig(tmp_path, extra="disturb_mm = 40")), env={})
    code = sup.run()
    assert code == EXIT_FAULT and sup.summary["loop_state"] == "faulted"
    assert sup.summary["reason"] == "derailment limit"
    assert sup.summary["rt"]["status_steps"]["derail"] == 1  # counted, and it stopped there
    kinds = [e["kind"] for e in read(sup.summary["recording_path"]).topic("/simrt/events")]
    assert kinds[:2] == ["armed", "running"]
    assert kinds.index("safe-state") < kinds.index("faulted")  # the rig first
    assert "fault" in kinds
    rep = check(sup.summary["recording_path"])
    assert rep["complete"] and rep["topics"]["/simrt/keyframe"]["messages"] >= 2


@pytest.mark.realtime
def test_sigterm_stops_cleanly_and_finishes_the_recording(tmp_path):
    sock, path = _listen(tmp_path)
    env = {**os.environ, "NOTIFY_SOCKET": path}
    p = subprocess.Popen([sys.executable, "-m", "simrt.apps.cli", "daemon", "--config",
                          str(_rig(tmp_path, duration=None))], env=env, cwd=ROOT,
                         stdout=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 120
        msgs = []
        while not any(m.startswith("READY=1") for m in msgs):
            assert time.monotonic() < t_end and p.poll() is None, msgs
            time.sleep(0.05)
            msgs += _drain(sock)

        def running():  # SIGTERM a running loop, not an armed one
            msgs.extend(_drain(sock))
            assert p.poll() is None, msgs
            return any(m.startswith("STATUS=running: step ") and m != "STATUS=running: step 0"
                       for m in msgs)

        wait_until(running, 60, poll_s=0.05, what="the daemon's STATUS running")
        p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
        sock.close()
    assert p.returncode == 0
    summary = json.loads(out)
    assert summary["reason"] == "stopped" and summary["loop_state"] == "stopped"
    rec = summary["recording_path"]
    assert check(rec)["ok"]
    assert replay(rec)["ok"]


@pytest.mark.parametrize("rig", sorted((ROOT / "config" / "rigs").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_shipped_rig_configs_load(rig):
    cfg = load_rig(rig)
    assert cfg.name == rig.stem and os.path.exists(cfg.run.vehicle)
    if cfg.ecu.traction:
        assert "traction" in cfg.can.inputs  # its torque requests must reach the loop


def test_an_ecu_without_its_can_input_is_refused(tmp_path):
    p = _rig(tmp_path, extra="").read_text() + '[can]\nenabled = true\ninputs = ["wsp"]\n' \
        '[ecu]\ntraction = true\n'
    (tmp_path / "bad.toml").write_text(p)
    with pytest.raises(ConfigError, match=r"bad\.toml.*ecu\.traction.*can\.inputs"):
        load_rig(tmp_path / "bad.toml")


@pytest.mark.realtime
def test_a_loop_process_that_dies_before_arming_is_a_fault_not_a_hang(tmp_path):
    """A config the loop process refuses (validation skipped by model_copy here) -> the
    supervisor sees the process gone at once, exits with a fault."""
    cfg = load_rig(_rig(tmp_path))
    bad = cfg.model_copy(update={"ecu": cfg.ecu.model_copy(update={"wsp": True})})
    sup = Supervisor(bad, env={})
    t0 = time.monotonic()
    assert sup.run() == EXIT_FAULT
    assert "before it was armed" in sup.summary["reason"]
    assert time.monotonic() - t0 < 60


@pytest.mark.realtime
def test_a_late_start_is_not_a_lost_heartbeat(tmp_path):
    """Armed for longer than the heartbeat timeout, then started: the run goes through."""
    cfg = load_rig(_rig(tmp_path))
    cfg = cfg.model_copy(update={"autostart": False, "watchdog": cfg.watchdog.model_copy(
        update={"heartbeat_timeout_s": 0.5})})
    sup = Supervisor(cfg, env={})

    def later():
        t_end = time.monotonic() + 120
        while getattr(sup, "_sup", None) is None or sup.status()["state"] != "armed":
            assert time.monotonic() < t_end
            time.sleep(0.05)
        time.sleep(1.5)  # the behaviour under test: three heartbeat timeouts while armed
        sup.start()

    th = threading.Thread(target=later, daemon=True)
    th.start()
    assert sup.run() == 0 and sup.summary["reason"] == "done"
    th.join(5)


@pytest.mark.realtime
def test_a_stalled_loop_is_a_lost_heartbeat(tmp_path):
    """The loop process stopped (SIGSTOP) mid-run: no step completes, the supervisor kills it
    after heartbeat_timeout_s and exits EXIT_LOST naming the last step."""
    cfg = load_rig(_rig(tmp_path, duration=None))
    cfg = cfg.model_copy(update={"watchdog": cfg.watchdog.model_copy(
        update={"heartbeat_timeout_s": 0.5})})
    sup = Supervisor(cfg, env={})
    stalled = {}

    def stall():
        t_end = time.monotonic() + 120
        while getattr(sup, "_sup", None) is None or sup.status()["steps"] < 200:
            assert time.monotonic() < t_end
            time.sleep(0.02)
        loop = [p for p in mp.active_children() if p.name == "simrt-loop"]
        stalled["steps"] = sup.status()["steps"]
        os.kill(loop[0].pid, signal.SIGSTOP)

    th = threading.Thread(target=stall, daemon=True)
    th.start()
    t0 = time.monotonic()
    assert sup.run() == EXIT_LOST
    th.join(5)
    assert "heartbeat lost for 0.5 s" in sup.summary["reason"]
    assert time.monotonic() - t0 < 150 and stalled["steps"] >= 200


@pytest.mark.realtime
def test_a_stop_while_arming_is_a_clean_stop(tmp_path):
    """stop (the command, or SIGTERM: the same flag) while the loop process arms: it closes
    once armed without running; exit 0, said so, the recording complete, nothing left."""
    sup = Supervisor(load_rig(_rig(tmp_path, duration=None)), env={})

    def stop_while_arming():
        t_end = time.monotonic() + 120
        while not [p for p in mp.active_children() if p.name == "simrt-loop"]:
            assert time.monotonic() < t_end
            time.sleep(0.01)
        assert sup.status()["state"] == "arming"
        stopped["reply"] = sup.stop()

    stopped = {}
    th = threading.Thread(target=stop_while_arming, daemon=True)
    th.start()
    t0 = time.monotonic()
    assert sup.run() == 0
    th.join(5)
    assert stopped["reply"] == (True, "stopping")
    assert sup.summary["reason"] == "stopped while arming", sup.summary["reason"]
    assert sup.summary["rt"]["steps"] == 0 and time.monotonic() - t0 < 120
    assert check(sup.summary["recording_path"])["complete"]
