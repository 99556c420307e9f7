"""Scenarios behind ``simrt run``: a TOML naming a job and its parameters."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field
from rich.table import Table

from simrt.apps import braking, plots
from simrt.apps.plots import run_plot
from simrt.apps.report import console, degraded_text, percentiles_text, print_a22
from simrt.config import ConfigError, Strict, read_toml, resolve, validate
from simrt.core import fields as F
from simrt.runtime.supervisor import Supervisor, load_rig
from simrt.validate import manchester as benchmarks
from simrt.validate.table_compare import compare
from simrt.vehicle import sim
from simrt.wheelrail.conicity import contact_functions, equivalent_conicity
from simrt.wheelrail.laws import ContactLaw, creep_curve
from simrt.wheelrail.pair_cfg import load_wheelrail
from simrt.wheelrail.placement import LEFT
from simrt.wheelrail.table_cache import build


class GeometryJob(Strict):
    wheelrail: str
    lateral_max_mm: float = Field(default=10.0, gt=0, le=20)
    step_mm: float = Field(default=0.1, gt=0.005, le=1)
    amplitudes_mm: list[float] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    table_check_poses: int = Field(default=500, ge=0, le=100_000)
    law: Literal["fastsim", "kalker-she", "polach"] = "fastsim"


def creep_curves(path):
    """Longitudinal creep curves of every law at 100 kN, mu 0.3, 36 km/h, one plot."""
    x = np.linspace(0.0, 0.03, 121)
    curves = []
    for name in ("kalker-she", "fastsim", "polach", "polach-dry", "polach-wet"):
        c = creep_curve(ContactLaw.preset(name, **({} if "-" in name and name != "kalker-she"
                                                   else {"mu0": 0.3})), 100e3, x, "long", 10.0)
        c["law"] = name
        curves.append(c)
    return plots.creep_curve_plot(path, curves)


class VehicleJob(Strict):
    vehicle: str
    track: str
    speed_kmh: float = Field(gt=0, le=500)
    duration_s: float = Field(gt=0, le=3600)
    speed_mode: Literal["state", "prescribed"] = "prescribed"
    contact: Literal["table", "online"] = "table"
    mu: float | None = Field(default=None, gt=0, le=2)
    dt_s: float = Field(default=5e-4, ge=5e-5, le=1e-3)


class HilJob(Strict):
    rig: str  # config/rigs/<rig>.toml: the daemon's config, with bridges and ECUs


class Scenario(Strict):
    name: str = ""
    job: Literal["geometry", "vehicle", "hil"]
    geometry: GeometryJob | None = None
    vehicle: VehicleJob | None = None
    hil: HilJob | None = None


def run_scenario(path, out_dir, no_wsp: bool = False, json_summary: bool = False) -> int:
    sc = validate(Scenario, path, read_toml(path))
    sub = getattr(sc, sc.job)
    if sub is None:
        raise ConfigError(f"{path}: {sc.job}: section required for job = {sc.job!r}")
    if sc.job == "geometry":
        return geometry_job(sc, path, Path(out_dir) / "geometry")
    if sc.job == "hil":
        return hil_job(sc, path, Path(out_dir) / "hil", no_wsp, json_summary)
    return vehicle_job(sc, path, Path(out_dir) / "vehicle")


def hil_job(sc: Scenario, path, out: Path, no_wsp: bool, json_summary: bool) -> int:
    """The daemon on a rig config (loop, workers, recorder, CAN bridge, reference ECUs) to
    the end of the run; the braking summary and plot from its recording."""
    cfg = load_rig(resolve(path, sc.hil.rig))
    if no_wsp:
        cfg = cfg.model_copy(update={"ecu": cfg.ecu.model_copy(update={"wsp": False})})
    out.mkdir(parents=True, exist_ok=True)
    if not json_summary:
        console.rule(f"[bold]{sc.name or cfg.name}" + (" (no WSP)" if no_wsp else ""))
    sup = Supervisor(cfg, out=out)
    code = sup.run()
    rec = sup.summary.get("recording_path")
    if rec is None:
        raise ConfigError(f"{path}: hil: the rig records nothing ([record] enabled = false)")
    summ = braking.summarise(rec, sup.summary)
    summ.update(scenario=str(path), wsp=not no_wsp,
                plot=str(braking.plot(rec, out / ("braking-no-wsp.png" if no_wsp
                                                 else "braking.png"))))
    (out / "summary.json").write_text(json.dumps(summ, indent=2, default=str))
    if json_summary:
        print(json.dumps(summ, indent=2, default=str))
        return code
    rt = summ["rt"]
    t = Table(title=f"stopping distance {summ['stopping_distance_m']:.1f} m in "
                    f"{summ['stop_time_s']:.1f} s, exit {code} ({summ['reason']})")
    for col in ("axle", "max slip", "sliding s", "vented s", "held s"):
        t.add_column(col, justify="right")
    for a in summ["axles"]:
        t.add_row(str(a["axle"] + 1), f"{a['max_slip']:.3f}", f"{a['slide_time_s']:.2f}",
                  f"{a['vent_time_s']:.2f}", f"{a['hold_time_s']:.2f}")
    console.print(t)
    can = summ["can"]
    console.print(f"CAN: tx {can['tx']}, rx ok {can['rx_ok']}, rejected {can['rx_rejected']},"
                  f" stale events {can['stale_events']}")
    if rt.get("lateness_us"):
        p = percentiles_text
        console.print(f"RT ({rt['layout']}): lateness p50/p99/p99.9/max "
                      f"{p(rt['lateness_us'])} us, compute {p(rt['compute_us'])} us, "
                      f"{rt['overruns']} overruns" + degraded_text(rt))
    fox = summ.get("foxglove") or {}
    if fox.get("error"):
        console.print(f"live view: {fox['error']}")
    elif fox:
        sent = sum(n for k, n in fox["published"].items() if k != "events")
        console.print(f"live view: ws://{fox['host']}:{fox['port']} ({sent} messages to "
                      f"clients, {fox['published']['events']} events; layout "
                      "config/foxglove/rig.json)")
    console.print(f"recording {rec}\nplot and summary in {out}/")
    return code



def vehicle_job(sc: Scenario, path, out: Path) -> int:
    """A vehicle on a track, afap: summary table, time-history plot, summary.json."""
    j = sc.vehicle
    out.mkdir(parents=True, exist_ok=True)
    console.rule(f"[bold]{sc.name or j.vehicle}")
    m, d = sim.from_files(resolve(path, j.vehicle), resolve(path, j.track), j.speed_kmh / 3.6,
                          dt=j.dt_s, contact=j.contact, mu=j.mu, speed_mode=j.speed_mode)
    duration = min(j.duration_s, sim.time_to_end(m, d))
    r = sim.simulate(m, d, duration)
    summ = sim.summary(m, d, r)
    summ.update(scenario=str(path), vehicle=j.vehicle, track=j.track, contact=j.contact,
                plot=str(run_plot(out / "run.png", m, r, sc.name)))
    (out / "summary.json").write_text(json.dumps(summ, indent=2))
    t = Table(title=f"{summ['sim_time_s']:.2f} s in {summ['wall_s']:.2f} s "
                    f"(x{summ['realtime_factor']} real time), status "
                    f"{summ['status_flags'] or 'ok'}")
    for col in ("wheel", "Q max kN", "Q mean kN", "Y max kN", "Y mean kN", "Y/Q max"):
        t.add_column(col, justify="right")
    for w in summ["wheels"]:
        t.add_row(w["wheel"], f"{w['Q_max_N'] / 1e3:.1f}", f"{w['Q_mean_N'] / 1e3:.1f}",
                  f"{w['Y_max_N'] / 1e3:.1f}", f"{w['Y_mean_N'] / 1e3:.1f}",
                  f"{w['YQ_max']:.3f}")
    console.print(t)
    console.print(f"plot and summary in {out}/")
    return 1 if summ["status"] & F.STATUS_NAN else 0


def geometry_job(sc: Scenario, path, out: Path) -> int:
    """Contact geometry of a wheelset: functions, conicity, Manchester A-2.2, table check."""
    g = sc.geometry
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    wr, cfg = load_wheelrail(resolve(path, g.wheelrail))
    console.rule(f"[bold]{sc.name or cfg.name}")
    cf = contact_functions(wr, g.lateral_max_mm, g.step_mm, roll=True)
    cf_level = contact_functions(wr, g.lateral_max_mm, g.step_mm, roll=False)
    con = []
    for a in g.amplitudes_mm:
        row = {"amplitude_mm": a}
        for key, f in (("tan_ge_rigid_roll", cf), ("tan_ge_level_axle", cf_level)):
            try:
                row[key] = round(equivalent_conicity(f.y_mm, f.delta_r_mm, a), 4)
            except ValueError:
                row[key] = None
        con.append(row)
    rows = benchmarks.manchester_contact(wr, g.law)
    cmp = benchmarks.compare_a22_left(rows)["cases"]
    wr_t, _ = load_wheelrail(resolve(path, g.wheelrail), centroid=False)
    tab = build(wr_t, LEFT, cfg.table.grid())
    tcheck = compare(wr_t, tab, n=g.table_check_poses, seed=1) if g.table_check_poses else {}
    files = [
        plots.section_plot(out / "sections.png", wr),
        plots.contact_functions_plot(out / "contact_functions.png", cf),
        plots.conicity_plot(out / "conicity.png", cf.y_mm, cf.delta_r_mm),
        plots.a22_plot(out / "manchester_a22.png", rows, benchmarks.a22_reference()),
        plots.a22_forces_plot(out / "manchester_a22_forces.png", rows,
                              benchmarks.a22_reference()),
        creep_curves(out / "creep_curves.png"),
    ]
    two_point = sorted({r["case"] for r in rows if r["side"] == "right" and r["patch"] == 2})
    summary = {
        "scenario": str(path), "wheelrail": cfg.name,
        "placement_mm": {"rail_origin_from_centre": round(wr.left.y_rail0 * 1e3, 4),
                         "wheel_circle_from_centre": round(wr.left.b * 1e3, 4),
                         "gauge_point_rail_y": round(wr.left.y_gauge * 1e3, 4)},
        "conicity": con,
        "flange_contact_from_mm": float(cf.y_mm[(cf.y_mm > 0)
                                                 & (cf.angle_right_rad > 0.6)][0])
        if any((cf.y_mm > 0) & (cf.angle_right_rad > 0.6)) else None,
        "a22_two_point_cases_right": two_point,
        "a22_left_max_dev": {
            "ycp_rail_mm": max(abs(c["d_ycp_rail_mm"]) for c in cmp if c["patches"] == 1),
            "delta_mrad": max(abs(c["d_delta_mrad"]) for c in cmp if c["patches"] == 1),
            "fx_N_cases_2_21": max(abs(c["d_fx_N"]) for c in cmp if c["case"] >= 2),
            "fs_N_cases_2_21": max(abs(c["d_fs_N"]) for c in cmp if c["case"] >= 2)},
        "law": g.law,
        "table": {"build_s": round(tab.build_s, 3), "cached": tab.cached,
                  "interpolable_cells": round(tab.interpolable_fraction(), 4),
                  "check": tcheck},
        "plots": [str(f) for f in files], "seconds": round(time.perf_counter() - t0, 2),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "manchester_a22.json").write_text(json.dumps(rows, indent=1))
    print_a22([r for r in rows if r["case"] in (1, 7, 11, 14, 21)])
    t = Table(title="equivalent conicity (EN 15302 integration of delta r)")
    for col in ("amplitude mm", "rigid wheelset (roll)", "axle level (EN 15302 reference)"):
        t.add_column(col, justify="right")
    for r in con:
        t.add_row(f"{r['amplitude_mm']:g}", str(r["tan_ge_rigid_roll"]),
                  str(r["tan_ge_level_axle"]))
    console.print(t)
    console.print(f"flange contact (right wheel, angle > 0.6 rad) from y = "
                  f"{summary['flange_contact_from_mm']} mm; A-2.2 two-point contact on the "
                  f"right wheel in cases {two_point}")
    dev = summary["a22_left_max_dev"]
    console.print(f"A-2.2 left vs CONTACT ({g.law}): max |d ycp_rail| = {dev['ycp_rail_mm']:.3f}"
                  f" mm, max |d delta| = {dev['delta_mrad']:.3f} mrad, cases 2-21 max |d Fx| = "
                  f"{dev['fx_N_cases_2_21']:.0f} N, max |d Fs| = {dev['fs_N_cases_2_21']:.0f} N")
    if tcheck:
        console.print(f"table {tab.table.shape[:3]} built in {tab.build_s:.2f} s "
                      f"(cached: {tab.cached}); vs online at {tcheck['poses']} poses: "
                      f"pen p99 {tcheck['pen_um']['p99']:.2f} um, fallback "
                      f"{tcheck['fallback_poses']} poses")
    console.print(f"plots and summary in {out}/ ({summary['seconds']} s)")
    return 0
