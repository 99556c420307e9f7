"""``simrt study``: a LocalCluster of 2 workers, an external scheduler and worker, resume,
a failing run, bad input, and the HTML report in a real browser."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import dask
import pyarrow.parquet as pq
import pytest

from simrt.apps.cli import main
from simrt.studies.engine import open_client, run_study
from simrt.studies.model import build_point
from simrt.studies.spec import StudyError, load_study

ROOT = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).parent / "dask"
CHROMIUM = Path("/usr/bin/chromium")

# the single wheelset ramping 12 -> 4 m/s: 6 s simulated per run; an 80 mm release leaves
# the wheels off their rails, so those runs raise (EquilibriumError) in the worker
STUDY = f"""
name = "tiny_map"
kind = "stability_map"

[base]
vehicle = "{ROOT}/config/vehicles/single_wheelset.toml"
track = "{ROOT}/tracks/straight.toml"

[run]
v_start_m_s = 12.0
v_end_m_s = 4.0
decel_m_s2 = 2.0
hold_s = 3.0

[grid]
"vehicle.contact.mu0" = [0.1, 0.4]
"run.disturb_mm" = [5.0, 80.0]
"""


def write(tmp: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The tiny study run once on a LocalCluster of 2 workers: (study, out, summary)."""
    tmp = tmp_path_factory.mktemp("study")
    study = load_study(write(tmp, STUDY))
    out = tmp / "out"
    # the pair's contact table built here first (cached): two workers building it at once
    # would race for the cache file
    build_point(study.spec(study.points[0]), 12.0)
    client, cluster = open_client(None, 2)
    try:
        assert len(client.scheduler_info()["workers"]) == 2
        # the local cluster's eased housekeeping reached the worker processes
        got = client.run(dask.config.get, "distributed.worker.profile.enabled")
        assert list(got.values()) == [False, False]
        summary = run_study(study, out, client=client, progress=False)
    finally:
        client.close()
        cluster.close()
    return study, out, summary


def test_local_cluster_runs_and_records_failures(local):
    study, out, summary = local
    assert summary["points"] == 4 and summary["ran"] == 4 and summary["failed"] == 2
    assert len(summary["worker_rss_mb"]) == 2
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["point"] for r in rows] == [0, 1, 2, 3]
    for r in rows:
        if r["run.disturb_mm"] == 80.0:
            assert r["status"] == "failed" and "EquilibriumError" in r["error"]
        else:
            assert r["status"] == "ok" and r["bound"] in ("found", "below_end")
            assert r["limit_cycle_amp_mm"] > 1.0 and 1.0 < r["hunting_hz"] < 4.0
            assert r["wall_s"] > 0
    ok = {r["vehicle.contact.mu0"]: r for r in rows if r["status"] == "ok"}
    assert set(ok) == {0.1, 0.4}
    assert (out / "report.html").is_file() and (out / "map.png").is_file()


def test_resume_runs_nothing_twice(local, capsys):
    study, out, _ = local
    stamps = {f: f.stat().st_mtime_ns for f in (out / "runs").glob("*.json")}
    again = run_study(load_study(study.path), out, workers=1, progress=False)
    assert again["ran"] == 0 and again["reused"] == 4 and again["failed"] == 2
    assert {f: f.stat().st_mtime_ns for f in (out / "runs").glob("*.json")} == stamps
    # the command: everything reused, the summary as JSON; --check lists the points done
    capsys.readouterr()
    assert main(["study", str(study.path), "--out", str(out), "--json", "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["ran"] == 0 and res["failed"] == 2 and Path(res["report"]).is_file()
    assert main(["study", str(study.path), "--out", str(out), "--check"]) == 0
    assert all(p["done"] for p in json.loads(capsys.readouterr().out)["points"])
    # a changed value is a new point: only it runs (2 of 3 points recorded already)
    text = STUDY.replace('[0.1, 0.4]', '[0.1]').replace('[5.0, 80.0]', '[5.0, 80.0, 6.0]')
    changed = load_study(write(study.path.parent, text, "changed.toml"))
    assert sum(p.run_id in {f.stem for f in stamps} for p in changed.points) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_worker(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.2)
        procs.append(subprocess.Popen(
            [str(DASK), "worker", addr, "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard", "--host", "127.0.0.1"], env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        text = (STUDY.replace('[5.0, 80.0]', '[5.0]').replace('[0.1, 0.4]', '[0.2]')
                .replace("tiny_map", "tiny_ext"))
        study = load_study(write(tmp_path, text))
        res = run_study(study, tmp_path / "out", scheduler=addr, progress=False,
                        report=False)
        assert res["ran"] == 1 and res["failed"] == 0
        rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
        assert all(r["status"] == "ok" and r["bound"] for r in rows)
        assert len({r["worker"] for r in rows}) == 1  # the one external worker
    finally:
        try:  # the scheduler closes itself and its workers (faster than their SIGTERM)
            from distributed import Client

            with Client(addr, timeout=5) as c:
                c.shutdown()
        except (OSError, TimeoutError):
            pass
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()


@pytest.mark.parametrize("change, words", [
    ('"vehicle.primary.kxx" = [1.0]', ["vehicle.primary.kxx", "unknown key"]),
    ('"vehicle.primary.ky_n_m" = []', ["vehicle.primary.ky_n_m", "no values"]),
    ('"vehicle.primary.ky_n_m" = ["stiff"]', ["vehicle.primary.ky_n_m", "valid number"]),
    ('"run.v_start_m_s" = [true, "x"]', ["run.v_start_m_s"]),
    ('"wheel.mu" = [1]', ["wheel.mu", "starts with"]),
    ('"vehicle.wheelrail" = ["nowhere.toml"]', ["vehicle.wheelrail", "file not found"]),
])
def test_bad_input_names_the_key(tmp_path, capsys, change, words):
    text = STUDY.replace('"run.disturb_mm" = [5.0, 80.0]', change)
    path = write(tmp_path, text)
    with pytest.raises(StudyError) as e:
        load_study(path)
    assert str(path) in str(e.value) and all(w in str(e.value) for w in words)
    assert main(["study", str(path), "--no-progress"]) == 2
    assert capsys.readouterr().err.startswith("simrt study: error: ")


def test_no_points_and_unreachable_scheduler(tmp_path, capsys):
    bare = STUDY.split("[grid]")[0]
    with pytest.raises(StudyError, match="no points"):
        load_study(write(tmp_path, bare))
    path = write(tmp_path, STUDY, "ok.toml")
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    assert main(["study", str(path), "--scheduler", addr, "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert addr in err and "does not answer" in err and time.monotonic() - t0 < 30
    assert not list((tmp_path / "o" / "runs").glob("*.json"))  # nothing ran


@pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed "
                    "(.ci/run installs Debian's chromium)")
def test_report_opens_in_a_browser(local, tmp_path):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    _, out, _ = local
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"])
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((out / "report.html").as_uri())
            page.wait_for_load_state("load")
            imgs = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.complete, e.naturalWidth])")
            assert imgs and all(c and w > 100 for c, w in imgs)
            assert page.locator("tr.failed").count() == 2
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert errors == []
    im = Image.open(shot).convert("L")
    lo, hi = im.getextrema()
    assert hi - lo > 100 and sum(c > 0 for c in im.histogram()) > 20  # not blank
    shutil.copy(shot, out / "screenshot.png")
