"""Bridges: the rig is called ready only once the CAN bridge process has opened its bus.

Every test here is ``realtime``: each starts a process and waits for its ready line (or
its exit, or the ready timeout).
"""

import time

import pytest

from simrt.runtime.bridges import Bridges, CanCfg, EcuCfg, ZenohCfg

pytestmark = pytest.mark.realtime


def _bridges(tmp_path, code: str, timeout_s: float = 30.0) -> Bridges:
    """Bridges whose 'CAN bridge' is ``python -c code`` (spawned as the real one is)."""
    b = Bridges(CanCfg(enabled=True, ready_timeout_s=timeout_s), EcuCfg(), ZenohCfg(), "t", 1,
                {}, tmp_path, None, None)
    b.bridge = b._spawn(["-c", code])
    return b


def _end(b: Bridges) -> dict:
    if b.bridge.poll() is None:
        b.bridge.kill()
    return b.stop()


def test_waits_for_the_ready_line(tmp_path):
    b = _bridges(tmp_path, "import time; time.sleep(0.3); print('ready', flush=True); "
                           "time.sleep(30)")
    t0 = time.monotonic()
    b._await_ready(b.bridge, "CAN bridge")
    assert time.monotonic() - t0 >= 0.3 and b.bridge.poll() is None  # ready, still running
    assert b.stop()["can_bridge"]["exit_code"] == -15  # SIGTERM before it printed its stats


def test_stats_after_ready_are_parsed(tmp_path):
    b = _bridges(tmp_path, "import json; print('ready', flush=True); print(json.dumps({'tx': 7}))")
    b._await_ready(b.bridge, "CAN bridge")
    b.bridge.wait(10)
    assert b.stop()["can_bridge"] == {"tx": 7, "exit_code": 0, "stderr_lines": 0}


def test_a_bridge_that_exits_first_names_its_code_and_error(tmp_path):
    b = _bridges(tmp_path, "import sys; sys.stderr.write('no such bus'); sys.exit(3)")
    with pytest.raises(RuntimeError, match=r"CAN bridge exited with code 3 before it opened "
                                           r"its bus: no such bus"):
        b._await_ready(b.bridge, "CAN bridge")
    _end(b)


def test_a_bridge_that_never_opens_its_bus_times_out(tmp_path):
    b = _bridges(tmp_path, "import time; time.sleep(30)", timeout_s=0.5)
    with pytest.raises(RuntimeError,
                       match=r"CAN bridge did not open its bus .* ready_timeout_s = 0.5 s"):
        b._await_ready(b.bridge, "CAN bridge")
    _end(b)


def test_a_chatty_bridge_never_blocks_on_its_pipes(tmp_path, capfd):
    """2 MB on stderr before ready and 2 MB on each pipe after it (a pipe holds 64 kB): the
    process runs to its end on its own, while nobody calls stop; its stats still parse, its
    stderr is counted, and only the first lines are passed on."""
    code = ("import sys, json; line = 'w' * 99 + '\\n'; sys.stderr.write(line * 20000); "
            "print('ready', flush=True); sys.stdout.write(line * 20000); "
            "sys.stderr.write(line * 20000); print(json.dumps({'tx': 3}))")
    b = _bridges(tmp_path, code)
    b._await_ready(b.bridge, "CAN bridge")
    b.pipes[b.bridge.pid].follow()
    assert b.bridge.wait(30) == 0  # not blocked on a full pipe
    res = b.stop()["can_bridge"]
    assert res["tx"] == 3 and res["exit_code"] == 0 and res["stderr_lines"] == 40000
    err = capfd.readouterr().err
    assert 0 < err.count("[child] ") <= 100
