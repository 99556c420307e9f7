"""The study kinds run in-process (no cluster): linear stability cross-checked against
Klingel and the time domain, an ensemble run's statistics and the convergence measures."""

import math
from pathlib import Path

import numpy as np
import pytest

from simrt.config import read_toml
from simrt.studies import ensemble, linear
from simrt.studies.kinds import EnsembleParams, LinearParams
from simrt.studies.model import build_point
from simrt.studies.stability import cycle_hz
from simrt.vehicle.model import disturb
from simrt.vehicle.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
VEH = ROOT / "config" / "vehicles" / "single_wheelset.toml"
STRAIGHT = ROOT / "tracks" / "straight.toml"


def spec(params, track=STRAIGHT, **vehicle):
    veh = read_toml(VEH)
    veh["contact"].update(vehicle)
    return {"kind": "x", "run_id": "test", "index": 0, "vehicle_path": str(VEH),
            "track_path": str(track), "vehicle": veh, "track": read_toml(track),
            "run": params.model_dump()}


@pytest.mark.parametrize("cone, free", [(0.1, True), (0.05, False), (0.2, False)])
def test_linear_hunting_is_klingel_at_low_speed(cone, free):
    # at low speed the hunting mode is the kinematic oscillation: v / Klingel's wavelength
    p = LinearParams(cone_tan=cone, free_wheelset=free, v_min_m_s=2.0 if free else 1.0,
                     v_max_m_s=3.0, n_speeds=2)
    res = linear.run_point(spec(p), None)
    assert res["residual_max"] < 1e-3
    assert abs(res["hunting_hz_at_v_min"] / res["klingel_hz_at_v_min"] - 1) < 0.02


def test_linear_agrees_with_the_time_domain_on_a_cone():
    # the suspended wheelset on a 0.1 cone: the linear critical speed separates decaying
    # from growing small oscillations, at the linear hunting frequency
    p = LinearParams(cone_tan=0.1, v_min_m_s=2.0, v_max_m_s=8.0, n_speeds=13)
    sw = linear.sweep(spec(p))
    v = np.array(sw["speeds"])
    re = np.array([r["hunting"]["re"] for r in sw["rows"]])
    vc = linear.crossing(v, re)
    assert 3.0 < vc < 7.0
    for speed in (vc - 1.0, vc + 1.0):
        f_lin = float(np.interp(speed, v, [r["hunting"]["f_hz"] for r in sw["rows"]]))
        m, d = build_point(spec(p), speed)
        disturb(m, d, 0.5e-3)
        r = simulate(m, d, 4.0 / f_lin, record_dt=0.01)
        y = r.ws_y[:, 0]
        f_td = cycle_hz(r.t, y)
        assert abs(f_td / f_lin - 1) < 0.03, (speed, f_td, f_lin)
        first = np.abs(y[r.t < 1.0 / f_lin]).max()
        last = np.abs(y[r.t > 3.0 / f_lin]).max()
        assert (last > first) == (speed > vc), (speed, first, last)


def test_body_modes_and_hunting_pick():
    ms = [{"re": -1.0, "im": 5.0, "f_hz": 0.8, "zeta": 0.2, "dof": "carbody.y",
           "ws_lateral_share": 0.1},
          {"re": -90.0, "im": 200.0, "f_hz": 31.8, "zeta": 0.4, "dof": "wheelset1.yaw",
           "ws_lateral_share": 0.9},
          {"re": -0.1, "im": 12.0, "f_hz": 1.9, "zeta": 0.01, "dof": "bogie1.y",
           "ws_lateral_share": 0.6},
          {"re": 0.5, "im": 4.0, "f_hz": 0.6, "zeta": -0.1, "dof": "carbody.yaw",
           "ws_lateral_share": 0.3}]
    assert linear.hunting(ms)["f_hz"] == 1.9
    # hunting: the least damped mode in which the wheelsets' lateral and yaw motion dominates
    assert linear.body_modes(ms) == {"carbody.yaw": {"f_hz": 0.6, "zeta": -0.1},
                                     "carbody.y": {"f_hz": 0.8, "zeta": 0.2},
                                     "bogie1.y": {"f_hz": 1.9, "zeta": 0.01}}
    assert linear.crossing(np.array([1.0, 2.0, 3.0]), np.array([-2.0, -1.0, 1.0])) == 2.5
    assert math.isnan(linear.crossing(np.array([1.0, 2.0]), np.array([-2.0, -1.0])))


def test_ensemble_run_statistics():
    p = EnsembleParams(speed_m_s=6.0, duration_s=3.0, skip_s=0.5, artefacts=False)
    s = spec(p, ROOT / "tracks" / "straight_b176_low.toml")
    s["track"]["section"][0]["length_m"] = 100.0
    s["track"]["irregularities"]["start_m"] = 10.0
    res = ensemble.run_point(s, None)
    q = 110e3 / 2  # the frame presses each wheel with half the axle load
    assert abs(res["Q_N_mean"] / q - 1) < 0.05 and res["Q_N_q99_85_abs"] > q
    assert 0 < res["YQ_q99_85_abs"] < 0.8 and res["Y_N_std"] > 0
    assert res["ws_y_q99_85_abs_mm"] > 0.01 and "nan" not in res["sim_status"]


def test_running_mean_and_band():
    x = np.array([1.0, 3.0, 2.0, 2.0])
    mean, half = ensemble.running(x)
    assert mean.tolist() == [1.0, 2.0, 2.0, 2.0]
    assert math.isnan(half[0]) and half[-1] == pytest.approx(1.96 * np.std(x, ddof=1) / 2)


def test_wsp_case_against_dry_rail_and_ideal():
    from simrt.studies import wsp
    from simrt.studies.kinds import WspParams

    veh_path = ROOT / "config" / "vehicles" / "manchester_vehicle1.toml"
    veh = read_toml(veh_path)
    veh["contact"]["mu0"] = 0.2
    p = WspParams(speed_kmh=40.0, zone_from_m=10.0, zone_length_m=60.0, adh_mu_low=0.25,
                  artefacts=False)
    s = {"kind": "wsp", "run_id": "test", "index": 0, "vehicle_path": str(veh_path),
         "track_path": str(STRAIGHT), "vehicle": veh, "track": read_toml(STRAIGHT),
         "run": p.model_dump()}
    res = wsp.run_point(s, None)
    assert res["stopped"] and res["extension_vs_dry_pct"] > 5.0
    assert res["dry_stopping_distance_m"] < res["ideal_stopping_distance_m"]
    assert abs(res["extension_vs_ideal_pct"]) < 25.0  # the WSP uses most of the adhesion
    assert res["vent_time_s"] > 0 and res["air_use_proxy"] > 0 and res["max_slip"] < 0.5


def test_linear_manchester_wagon_on_a_cone_against_seed_000():
    # the wagon on a 0.2 cone (seed 000's frequencies follow tan g_e about 0.2): hunting
    # at 40 m/s near the seed's 2.5 / 2.6 Hz, linear critical speed within 10 % of 71-73 m/s
    wagon = ROOT / "config" / "vehicles" / "manchester_vehicle1.toml"
    p = LinearParams(cone_tan=0.2, v_min_m_s=40.0, v_max_m_s=80.0, n_speeds=5)
    s = {"kind": "linear", "run_id": "test", "index": 0, "vehicle_path": str(wagon),
         "track_path": str(STRAIGHT), "vehicle": read_toml(wagon),
         "track": read_toml(STRAIGHT), "run": p.model_dump()}
    res = linear.run_point(s, None)
    assert abs(res["hunting_hz_at_v_min"] / 2.55 - 1) < 0.2
    assert 0.9 * 71.0 < res["linear_critical_speed_m_s"] < 1.1 * 73.0
    assert "carbody.y" in res["body_modes_at_v_min"]


def test_ensemble_runs_recorded_to_mcap_compare(tmp_path):
    # the per-run MCAP (run.record_mcap) is what `simrt compare` reads: the same run twice is
    # bit identical, another seed is not
    from simrt.record.compare import compare

    p = EnsembleParams(speed_m_s=6.0, duration_s=1.5, skip_s=0.2, artefacts=False,
                       record_mcap=True)
    paths = []
    for k, seed in enumerate((1, 1, 2)):
        s = spec(p, ROOT / "tracks" / "straight_b176_low.toml")
        s["track"]["section"][0]["length_m"] = 60.0
        s["track"]["irregularities"].update(start_m=8.0, seed=seed)
        out = tmp_path / f"run{k}"
        out.mkdir()
        paths.append(Path(ensemble.run_point(s, out)["mcap"]))
    same, other = compare(paths[0], paths[1]), compare(paths[0], paths[2])
    assert same["identical"] and not other["identical"]
