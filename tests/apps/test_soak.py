"""``simrt bench soak``: the sampler's pieces, and a short soak of the embedded daemon."""

import os
import subprocess
import sys
import time

import pytest

from simrt.apps.bench import soak as S
from tests.util import wait_until


def test_analyse_fits_growth_and_descriptors():
    # 2 MB per 10 min of VmRSS (all of it private), 3 descriptors more at the end
    rows = [(t, "loop", 7, 1000 + 2048 * t / 600, 500 + 2048 * t / 600, 100, 10 + (t > 50) * 3)
            for t in range(0, 61, 2)]
    rows += [(t, "supervisor", 1, 2000, 1000, 0, 5) for t in range(0, 61, 2)]
    out = S.analyse(rows, warmup_s=4)
    assert list(out) == ["supervisor", "loop"]
    assert out["loop"]["rss_growth_mb_per_10min"] == pytest.approx(2.0, abs=1e-6)
    assert out["loop"]["anon_growth_mb_per_10min"] == pytest.approx(2.0, abs=1e-6)
    assert out["loop"]["shmem_growth_mb_per_10min"] == 0.0
    assert out["loop"]["rss_growth_2nd_half_mb_per_10min"] == pytest.approx(2.0, abs=1e-6)
    assert out["loop"]["fd_leak"] == 3 and out["loop"]["samples"] == 29
    assert out["supervisor"]["rss_growth_mb_per_10min"] == 0.0
    assert out["supervisor"]["fd_leak"] == 0
    assert out["supervisor"]["rss_largest_step_mb"] == 0.0
    assert out["supervisor"]["rss_largest_step_at_s"] is None
    assert out["loop"]["rss_largest_step_mb"] == pytest.approx(2048 * 2 / 600 / 1024, abs=1e-3)


def test_analyse_tells_a_one_off_step_from_a_slope():
    # flat, then 1.9 MB at once at 40 s, flat again: the fit sees growth, the step says when
    rows = [(t, "supervisor", 1, 2000 + 1900 * (t >= 40), 1000, 0, 5) for t in range(0, 61, 2)]
    out = S.analyse(rows, warmup_s=0)["supervisor"]
    assert out["rss_growth_mb_per_10min"] > 1.0
    assert out["rss_largest_step_mb"] == pytest.approx(1900 / 1024, abs=1e-3)
    assert out["rss_largest_step_at_s"] == 40.0


def test_descendants_and_roles_from_proc():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        wait_until(lambda: "sleep" in " ".join(S._cmdline(child.pid)), 10)
        tree = S.descendants(os.getpid())
        assert tree.get(child.pid) == os.getpid()
        assert S._fds(child.pid) >= 3 and S._status_kb(child.pid)["VmRSS"] > 0
        assert S.role(child.pid, os.getpid(), {}) == "-c import time; time.sleep(30)"
    finally:
        child.kill()
        child.wait()


class _Running:
    def status(self):
        return {"state": "running"}


def test_sampler_keeps_rows_in_its_buffers_and_says_when_full(tmp_path):
    (tmp_path / "a.mcap").write_bytes(b"x" * 1000)
    sm = S.Sampler(_Running(), tmp_path, 0.02, os.getpid(), samples=3)
    sm.start()
    wait_until(lambda: sm.full, 10)
    sm.halt.set()
    sm.join(5)
    rows = sm.rows
    assert len(rows) == 3 * S.MAX_PROCS and sm.n_rec == 3  # this process: one row a time
    assert rows[0][1:3] == ("supervisor", os.getpid()) and rows[0][3] > 0
    assert all(isinstance(v, int) for v in rows[0][2:])
    assert sm.rec[0][1] == 1000 and [r[0] for r in rows[:3]] == sorted(r[0] for r in rows[:3])


class _Arming:
    def status(self):
        return {"state": "arming"}


def test_sampler_apart_ends_when_the_run_never_ran(tmp_path):
    finish = S.sample_apart(_Arming(), tmp_path, 0.05, 10)
    time.sleep(1.0)
    t0 = time.monotonic()
    got = finish()
    assert time.monotonic() - t0 < 20  # not the 30 s wait for a reply that never comes
    assert got.rows == [] and got.rec == [] and got.full is False


@pytest.mark.realtime
def test_short_soak_report():
    t0 = time.monotonic()
    r = S.soak(20.0)
    assert time.monotonic() - t0 < 600
    assert r["exit_code"] == 0 and r["reason"] == "done"
    assert r["steps"] == 40000 and r["run_minutes"] == pytest.approx(1 / 3, rel=1e-3)
    names = set(r["processes"])
    assert {"supervisor", "loop", "recorder", "can_bridge", "ecu_wsp"} <= names
    # the sampler's own process (a multiprocessing child: it would read as a recorder) is
    # left out of the tree it samples
    assert not any(n.startswith("recorder:") for n in names), names
    for p in r["processes"].values():
        assert p["samples"] >= 5 and p["rss_mb_start"] > 0 and p["fds_start"] > 0
        assert p["rss_growth_mb_per_10min"] is not None
    assert r["recording"]["bytes_end"] > 100_000 and r["recording"]["mb_per_min"] > 0
    for k in ("ring_drops", "overruns", "overruns_per_min", "can_stale_events",
              "can_stale_per_min", "can_rx_ok", "fd_leak", "rss_growth_mb_per_10min"):
        assert r[k] is not None, k
    assert r["can_rx_ok"] > 1000  # the ECU answered at its 10 ms cycle throughout
    assert set(r["goals"]) == {"rss_growth_lt_1mb_per_10min", "no_drops", "no_fd_leak"}
    assert r["pass"] == all(g["pass"] for g in r["goals"].values())


def test_loop_run_the_daemons_way_does_not_keep_the_whole_trace(single):
    """Found by the soak: the loop process grew ~53 MB per 10 min (Loop.run kept every
    chunk's trace rows, 52 columns x 200 rows/s, which the daemon discarded; fixed beside us
    in runtime/loop.py with ``keep_trace=False``). The memory a long ``Loop.run`` holds, run
    as the daemon runs it, must not grow with the number of steps."""
    import tracemalloc

    from simrt.runtime import loop as L
    from tests.runtime.conftest import layout

    model, d0 = single
    loop = L.Loop(model, d0, layout("inline"), realtime=False)
    loop.arm()
    held = []
    tracemalloc.start()
    try:
        def probe(lp):
            held.append(tracemalloc.get_traced_memory()[0])
            return False
        loop.run(40_000, 10, on_chunk=probe, chunk=400, keep_trace=False)
    finally:
        tracemalloc.stop()
        loop.close()
    grown = held[-1] - held[len(held) // 10]
    assert grown < 100_000, f"{grown} bytes held more after {len(held)} chunks"
