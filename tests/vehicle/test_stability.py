"""The fixed step's stability limit: the integrators' stability functions, a step just
above the limit diverging where one just below does not, and the creep-stiff modes bounded
to the step (simrt.core.stiff) giving a smooth stop to standstill."""

import json

import numpy as np
import pytest

from simrt.apps.cli import main
from simrt.config import ROOT
from simrt.core import fields as F
from simrt.core.step import run as run_steps
from simrt.studies.wsp_offline import run_wsp
from simrt.vehicle.sim import from_files
from simrt.vehicle.stability import stability_function, step_limit

SINGLE = ROOT / "config" / "vehicles" / "single_wheelset.toml"
STRAIGHT = ROOT / "tracks" / "straight.toml"
WAGON = ROOT / "config" / "vehicles" / "manchester_vehicle1.toml"
EXPLICIT = {"low_speed": "explicit"}  # the creep modes left to the integrator


def test_rk4_stability_boundary():
    """RK4's region meets the negative real axis at -2.785 and the imaginary at 2.828."""
    rk4 = F.M_METHOD_RK4
    r = np.abs(stability_function(rk4, np.array([-2.78, -2.79, 2.82j, 2.84j, -1.0])))
    assert r[0] <= 1 < r[1] and r[2] <= 1 < r[3]
    assert r[4] == pytest.approx(abs(1 - 1 + 1 / 2 - 1 / 6 + 1 / 24))
    # DOPRI5's 5th-order weights: a larger real interval than RK4's (about -3.3)
    d5 = np.abs(stability_function(F.M_METHOD_DOPRI5, np.array([-3.2, -3.4])))
    assert d5[0] <= 1 < d5[1]


def _chatter(dt: float, speed: float, state: str, adhesion: dict | None = None) -> float:
    """Step-to-step std of a state over the second half of 0.1 s: a mode beyond its stable
    step alternates each step (bounded here by the creep force's saturation)."""
    m, d = from_files(SINGLE, STRAIGHT, speed, dt=dt, contact="online", adhesion=adhesion)
    i = m.layout.state_names.index(state)
    x = m.state(d)
    vals = []
    for _ in range(int(0.1 / dt)):
        run_steps(m.M, d, 1)
        vals.append(x[i])
    v = np.asarray(vals)
    return float(np.diff(v[len(v) // 2:]).std()) if np.all(np.isfinite(v)) else np.inf


def test_a_step_above_the_limit_chatters_one_below_does_not():
    """The single wheelset at 8 m/s with its creep modes left to RK4: its spin on the creep
    forces is the fastest mode. Bounded (the default), the same step does not chatter."""
    m, d = from_files(SINGLE, STRAIGHT, 8.0, contact="online", adhesion=EXPLICIT)
    lim = step_limit(m, d)
    assert "dpitch" in lim.state and lim.eigenvalue.real < 0
    assert 1e-4 < lim.dt_max < 2e-3
    below = _chatter(0.9 * lim.dt_max, 8.0, lim.state, EXPLICIT)
    above = _chatter(1.1 * lim.dt_max, 8.0, lim.state, EXPLICIT)
    assert above > 1e3 * below
    bounded = _chatter(1.1 * lim.dt_max, 8.0, lim.state)
    assert bounded < 1e-2 * above, (below, above, bounded)
    # and the bounded model's own limit lies beyond the step it was built for
    mb, db = from_files(SINGLE, STRAIGHT, 8.0, dt=1.1 * lim.dt_max, contact="online")
    assert step_limit(mb, db).dt_max > 1.1 * lim.dt_max


def _stop(dt: float, adhesion: dict | None = None, v0: float = 2.0):
    """The wagon braking at 5 bar on dry rail (mu 0.2) from v0 to 0.3 m/s: (speed, axle
    slips) every 0.5 ms."""
    m, d = from_files(WAGON, STRAIGHT, v0, dt=dt, mu=0.2, adhesion=adhesion)
    lay = m.layout
    lay.view(d, "in_global")[0, F.GI_BRAKE_DEMAND] = 5e5
    ax, veh = lay.view(d, "out_axle"), lay.view(d, "out_veh")
    per = int(round(5e-4 / dt))
    rows = []
    while not rows or (rows[-1][0] > 0.3 and len(rows) < 20000):
        run_steps(m.M, d, per)
        rows.append((veh[0, F.VO_V], *ax[:, F.AO_SLIP]))
    r = np.array(rows)
    return r[:, 0], r[:, 1:]


def test_a_stop_to_standstill_is_smooth_at_the_default_step():
    """Issue 21 item 5: below about 10 m/s the creep modes are beyond RK4's step at 0.5 ms,
    and left to it the axle slip chatters step to step near standstill (0 to 0.05 in make
    run). Bounded, the slip follows a 1e-5 s reference run (RK4 stable to 0.3 m/s there)."""
    v, slip = _stop(5e-4)
    v_ref, slip_ref = _stop(1e-5, EXPLICIT)
    _, slip_explicit = _stop(5e-4, EXPLICIT)
    jump = np.abs(np.diff(slip, axis=0)).max()
    assert np.abs(np.diff(slip_explicit, axis=0)).max() > 20 * jump  # the test can fail
    assert jump < 5e-4, jump
    order = np.argsort(v_ref)
    for k in range(slip.shape[1]):
        ref = np.interp(v, v_ref[order], slip_ref[order, k])
        assert np.abs(slip[:, k] - ref).max() < 1e-3, (k, np.abs(slip[:, k] - ref).max())


def test_no_wsp_activity_at_the_end_of_a_stop():
    """The reference WSP closed around the wagon braking to standstill on dry rail, as the
    ECU sees it (axle speeds every 10 ms, quantised): within adhesion, no hold or vent, and
    no slip spike (left to RK4, the chatter reaches several times the bound)."""
    def run(adhesion):
        m, d = from_files(WAGON, STRAIGHT, 4.0, mu=0.2, adhesion=adhesion)
        m.layout.view(d, "in_global")[0, F.GI_BRAKE_DEMAND] = 5e5
        return run_wsp(m, d, 10.0)
    r = run(None)
    assert r.v[-1] < 0.31 and np.all(r.wsp == 0), np.unique(r.wsp, return_counts=True)
    assert np.abs(r.slip).max() < 0.01, np.abs(r.slip).max()  # the 1e-5 s run: -0.005
    assert np.abs(run(EXPLICIT).slip).max() > 0.02


def test_run_warns_about_a_step_above_the_limit(capsys):
    """The freight wagon at 20 km/h and 2 ms: a wheelset yaw mode (1.75 ms) beyond RK4's
    step; the single wheelset's spin at 20 km/h is bounded to any step: no warning."""
    freight = ROOT / "config" / "vehicles" / "freight_wagon.toml"
    assert main(["run", str(freight), "--track", str(STRAIGHT), "--speed-kmh", "20",
                 "--dt", "0.002", "--duration", "0.02", "--json-summary"]) == 0
    cap = capsys.readouterr()
    assert "is above this model's stable step" in cap.err and "wheelset" in cap.err
    assert json.loads(cap.out)["dt_limit_s"] < 0.002
    assert main(["run", str(SINGLE), "--track", str(STRAIGHT), "--speed-kmh", "20",
                 "--dt", "0.002", "--duration", "0.02", "--json-summary"]) == 0
    cap = capsys.readouterr()
    assert "stable step" not in cap.err and json.loads(cap.out)["dt_limit_s"] > 0.002
