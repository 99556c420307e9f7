"""Layouts and the contact pool: same bits whatever the layout, worker loss handled.

The pool's tests are ``realtime``: worker processes start, are lost after a timeout and
respawn (only the layout-file tests are not)."""

import os
import signal

import pytest

from simrt.config import ROOT, ConfigError
from simrt.core import fields as F
from simrt.core.step import run as run_steps
from simrt.runtime.io import Lifecycle
from simrt.runtime.loop import Loop
from simrt.runtime.supervisor import load_rig
from simrt.runtime.workers import cpus, host_layout, layout_path, load_layout, owners
from tests.runtime.conftest import LAYOUTS, layout
from tests.util import wait_until


def test_shipped_layouts_load():
    two = load_layout(LAYOUTS / "two-core.toml")
    assert owners(two, 8).tolist() == [-1, -1, -1, -1, 0, 0, 0, 0]
    assert owners(two, 2).tolist() == [-1, -1]  # wheels a vehicle lacks are ignored
    eight = load_layout(LAYOUTS / "rtcontact-8core.toml")
    assert len(eight.workers) == 7 and eight.workers[0].role == "track"
    assert owners(eight, 8).tolist() == [-1, 0, 1, 2, 3, 4, 5, 6]
    assert cpus(eight) == list(range(2, 10))
    assert load_layout(LAYOUTS / "inline.toml").workers == []


def test_spin_on_too_few_cores_yields_and_says_why():
    from simrt.runtime.workers import for_host, oversubscribed

    eight = load_layout(LAYOUTS / "rtcontact-8core.toml", host=False)
    assert eight.wait == "spin"
    why = oversubscribed(eight, avail={0, 1})
    assert why and "8 spinning processes on 2 core(s)" in why
    with pytest.warns(RuntimeWarning, match="its waits yield instead"):
        assert for_host(eight, avail={0, 1}).wait == "yield"
    assert oversubscribed(eight, avail=set(range(8))) is None  # a core each: spin stays
    assert for_host(eight, avail=set(range(8))).wait == "spin"
    two = load_layout(LAYOUTS / "two-core.toml", host=False)
    assert oversubscribed(two.model_copy(update={"wait": "spin"}), avail={0, 1}) is None


def test_bad_layouts_name_file_key_and_rule(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n[dynamics]\nwheels = [0]\n[[workers]]\nname = "a"\nwheels = [0]\n')
    with pytest.raises(ConfigError, match=r"bad\.toml.*wheel 0 listed by both dynamics"):
        load_layout(p)
    p.write_text('name = "x"\nwait = "sleepy"\n')
    with pytest.raises(ConfigError, match=r"bad\.toml.*wait"):
        load_layout(p)
    p.write_text('name = "x"\n[realtime]\npriority = 120\n')
    with pytest.raises(ConfigError, match=r"bad\.toml.*realtime\.priority"):
        load_layout(p)


def _reference(model_d, n):
    model, d0 = model_d
    d = d0.copy()
    run_steps(model.M, d, n)
    return model.sha256(d)


def _run(model_d, lay, n, on_chunk=None):
    model, d0 = model_d
    loop = Loop(model, d0, lay, realtime=False)
    loop.arm()
    try:
        loop.run(n, 0, on_chunk=on_chunk, chunk=10)
        stats = loop.stats()
    finally:
        final = loop.close()
    return model.sha256(final), stats, loop


@pytest.mark.realtime
@pytest.mark.parametrize("name", ["inline", "two-core", "rtcontact-8core"])
def test_every_layout_gives_the_inline_bits(wagon, name):
    """Same state_sha256 as core.step.run, the 8-core layout oversubscribed on 2 cores."""
    n = 30
    sha, stats, loop = _run(wagon, layout(name, wait="yield"), n)
    assert sha == _reference(wagon, n)
    assert stats["steps"] == n and not stats["degraded"] and loop.state == Lifecycle.STOPPED


@pytest.mark.realtime
def test_killed_worker_is_lost_its_wheels_go_inline_same_bits(wagon):
    lay = layout("two-core", policy=layout("two-core").policy.model_copy(
        update={"afap_loss_timeout_s": 0.2, "standby": False}))
    killed = []

    def kill(loop):
        if not killed and loop.rts[F.RT_STEPS] >= 10:
            pid = loop.pool.pids()[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    n = 40
    sha, stats, loop = _run(wagon, lay, n, on_chunk=kill)
    assert killed
    assert stats["degraded"] and stats["lost_workers"] == ["contact-1"]
    assert ("worker-lost", "contact-1") in loop.events
    assert stats["steps"] == n
    assert sha == _reference(wagon, n)  # the inline wheels compute the same bits


@pytest.mark.realtime
def test_worker_loss_can_safe_stop(wagon):
    pol = layout("two-core").policy.model_copy(update={"afap_loss_timeout_s": 0.2,
                                                       "worker_loss": "safe-stop"})
    lay = layout("two-core", policy=pol)

    def kill(loop):
        if loop.rts[F.RT_STEPS] == 10:
            os.kill(loop.pool.pids()[0], signal.SIGKILL)

    sha, stats, loop = _run(wagon, lay, 40, on_chunk=kill)
    assert loop.state == Lifecycle.FAULTED and stats["end"] == "contact worker lost"
    assert stats["steps"] == 11  # the step during which it was lost is the last


@pytest.mark.realtime
def test_a_stalled_worker_is_killed_before_its_wheels_go_inline(wagon):
    """SIGSTOP (a stall, not a death): evicted after the timeout and killed, so it cannot
    write into the shared Data when it would wake up; the bits stay the inline ones."""
    lay = layout("two-core", policy=layout("two-core").policy.model_copy(
        update={"afap_loss_timeout_s": 0.2, "standby": False}))
    stalled = []

    def stall(loop):
        if not stalled and loop.rts[F.RT_STEPS] >= 10:
            proc = loop.pool.procs[0]
            os.kill(proc.pid, signal.SIGSTOP)
            stalled.append(proc)

    n = 40
    sha, stats, loop = _run(wagon, lay, n, on_chunk=stall)
    proc = stalled[0]
    proc.join(5)
    assert proc.exitcode == -signal.SIGKILL  # killed by the loop on eviction
    assert stats["degraded"] and stats["lost_workers"] == ["contact-1"]
    assert sha == _reference(wagon, n)


@pytest.mark.realtime
@pytest.mark.parametrize("name,victim,standby", [("two-core", 0, False),
                                                 ("two-core", 0, True),
                                                 ("rtcontact-8core", 3, True)])
def test_respawn_replaces_a_lost_worker_and_hands_its_wheels_back(wagon, name, victim,
                                                                   standby):
    """Policy respawn: the killed worker's wheels go inline, a replacement starts, serves
    nothing while the other workers go on (X_BUSY) and takes its wheels back once ready;
    the bits stay the inline ones throughout. With the hot standby (the default) the
    replacement is the standby, back within a few chunks, and a new standby waits behind."""
    import time

    from simrt.runtime import shm

    pol = layout(name).policy.model_copy(update={"afap_loss_timeout_s": 0.2,
                                                 "worker_loss": "respawn",
                                                 "standby": standby})
    lay = layout(name, wait="yield", policy=pol)
    seen = {"killed": None, "beats_after": 0}

    base = shm.worker_base(victim)

    def step(loop):
        beats = int(loop.ctl.array[base + F.WK_BEATS])
        if seen["killed"] is None and loop.rts[F.RT_STEPS] >= 10:
            seen["standby"] = loop.pool.standby_pid()
            seen["killed"] = loop.pool.pids()[victim]
            seen["at"] = time.monotonic()
            os.kill(seen["killed"], signal.SIGKILL)
        elif ("worker-rejoined", lay.workers[victim].name) in loop.events:
            seen["beats_after"] = beats  # the replacement's own count, from 0
            seen["pids"] = loop.pool.pids()
            seen.setdefault("back_s", time.monotonic() - seen["at"])
            seen["used"] = loop.pool.standbys_used
        elif ("worker-lost", lay.workers[victim].name) in loop.events:
            # the replacement is starting (respawn marked it so with the loss): chunks go on
            # without it, paced (afap is too quick) so that its start overlaps the run; half
            # way through, wait for it, so the run never ends before it has its wheels back
            if loop.rts[F.RT_STEPS] < n // 2:
                time.sleep(0.1)
            else:
                wait_until(lambda: loop.ctl.array[base + F.WK_STATE] == F.WK_STATE_READY,
                           120, what="the replacement worker ready")

    n = 1000  # 10-step chunks: ~5 s of paced ones before the wait half way
    sha, stats, loop = _run(wagon, lay, n, on_chunk=step)
    names = [e for e in loop.events if e[0].startswith("worker-")]
    assert names == [("worker-lost", lay.workers[victim].name),
                     ("worker-rejoined", lay.workers[victim].name)]
    assert stats["worker_losses"] == 1 and stats["rejoined"] == 1
    assert stats["lost_workers"] == [] and stats["degraded"]  # degraded for a while
    assert seen["beats_after"] > 0 and seen["killed"] not in seen["pids"]
    assert sha == _reference(wagon, n)
    if standby:
        assert seen["standby"] is not None and seen["pids"][victim] == seen["standby"]
        assert seen["back_s"] < 3.0, seen  # a fresh spawn: 6-11 s on a loaded 2-core host
        assert seen["used"] == 1
    else:
        assert seen["standby"] is None


def test_host_layout_leaves_a_core_for_the_rest():
    """auto: the layout with the most workers whose cores this host has, one core spare."""
    assert host_layout(avail={0, 1}) == "inline"  # two-core would leave the bridges none
    assert host_layout(avail={0, 1, 2}) == "two-core"
    assert host_layout(avail={0}) == "inline"
    assert host_layout(avail=set(range(12))) == "rtcontact-8core"
    assert host_layout(avail={2, 3, 4, 5}) == "inline"  # two-core names cores 0 and 1
    assert layout_path("auto").stem == host_layout()


def test_a_rig_with_layout_auto_names_the_layout_it_runs():
    cfg = load_rig(ROOT / "config" / "rigs" / "embedded.toml")
    assert cfg.layout == host_layout() and layout_path(cfg.layout).exists()
