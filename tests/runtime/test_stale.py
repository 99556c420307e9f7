"""Segments that runs killed whole left in /dev/shm: found, listed by doctor, removed at
start; never one a live process created or still maps."""

import os
import signal
import subprocess
import sys
import time

import numpy as np

from simrt.config import ROOT
from simrt.runtime import doctor, shm, stale


def _dead_pid() -> int:
    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                       capture_output=True, text=True, check=True)
    pid = int(p.stdout)
    assert not os.path.exists(f"/proc/{pid}")
    return pid


def test_fake_tree_only_dead_and_unmapped(tmp_path):
    dead, live = _dead_pid(), os.getpid()
    d = tmp_path / "dev" / "shm"
    d.mkdir(parents=True)
    for name in (f"simrt-{dead}-data-aa", f"simrt-{live}-data-bb", f"simrt-{dead}-ctl-cc",
                 "sem.mp-xyz", "other"):
        (d / name).write_bytes(b"\0" * 4096)
    proc = tmp_path / "proc"
    (proc / str(live)).mkdir(parents=True)
    (proc / str(live) / "maps").write_text(
        f"7f00-7f01 rw-s 00000000 00:1a 5 {d}/simrt-{dead}-ctl-cc\n")
    found = stale.find(str(d), proc)
    assert [s["name"] for s in found] == [f"simrt-{dead}-data-aa"]
    assert found[0]["bytes"] == 4096 and found[0]["pid"] == dead
    row = next(c for c in doctor.check(root=tmp_path) if c.name == "stale segments")
    assert not row.ok and not row.blocker and f"simrt-{dead}-data-aa" in row.value
    assert [s["name"] for s in stale.clean(str(d), proc)] == [f"simrt-{dead}-data-aa"]
    assert sorted(os.listdir(d)) == sorted([f"simrt-{live}-data-bb", f"simrt-{dead}-ctl-cc",
                                            "sem.mp-xyz", "other"])
    assert next(c for c in doctor.check(root=tmp_path) if c.name == "stale segments").ok


def test_a_process_group_killed_whole_leaves_segments_that_clean_removes():
    code = ("import time, numpy as np; from simrt.runtime import shm; "
            "s = shm.Segment.create('stale-test', 1000, np.float64); print(s.name, flush=True); "
            "time.sleep(60)")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        name = p.stdout.readline().strip()
        assert name.startswith(f"simrt-{p.pid}-stale-test")
        mine = shm.Segment.create("stale-mine", 10, np.float64)  # alive: never touched
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the resource tracker goes with it
        p.wait(timeout=30)
    try:
        deadline = time.monotonic() + 10
        while os.path.exists(f"/proc/{p.pid}") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert os.path.exists(os.path.join(shm.SHM_DIR, name))  # left behind
        assert name in [s["name"] for s in stale.find()]
        assert name in [s["name"] for s in stale.clean()]
        assert not os.path.exists(os.path.join(shm.SHM_DIR, name))
        assert os.path.exists(os.path.join(shm.SHM_DIR, mine.name))
    finally:
        mine.close()
        if os.path.exists(os.path.join(shm.SHM_DIR, name)):
            os.unlink(os.path.join(shm.SHM_DIR, name))
