from simrt import bench
from simrt.config import ROOT
from simrt.model import build, disturb
from simrt.tracks import load_track
from simrt.vehicles import load_vehicle


def test_ivp_baselines_run_one_model():
    veh = load_vehicle(ROOT / "config" / "vehicles" / "single_wheelset.toml")
    track, tcfg = load_track(ROOT / "tracks" / "straight.toml")
    m, d = build(veh, track, tcfg.ds_m, contact="online", speed=10.0, speed_mode="prescribed")
    disturb(m, d, 2e-3)
    fast, slow = bench.ivp_baselines(m, d, 2e-3, 5e-4)
    assert fast["status"] == slow["status"] == 0
    assert fast["nfev"] > 6 and slow["nfev"] > 6
    # the interpreted derivative is the compiled one, rounding apart
    assert slow["dx0_max_rel_diff_vs_compiled"] < 1e-9
