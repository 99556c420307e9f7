"""A recorded run shared by the replay and scene tests."""

import pytest

from simrt.core import fields as F
from simrt.record.session import simulate
from simrt.vehicle.sim import from_run, run_files
from tests.runtime.conftest import ROOT, layout

PARAMS = {"vehicle": str(ROOT / "config" / "vehicles" / "single_wheelset.toml"),
          "track": str(ROOT / "tracks" / "straight.toml"), "speed_m_s": 10.0, "dt": 5e-4,
          "contact": "table"}
FILES = run_files(PARAMS)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """0.2 s on the two-core layout, a brake demand set through the inputs mid-run."""
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    model, d = from_run(PARAMS)

    def brake(loop):
        if loop.rts[F.RT_STEPS] == 200:
            loop.set_input("in_global", 0, F.GI_BRAKE_DEMAND, 2e5)
    r, st, final, events = simulate(model, d, layout("two-core"), 0.2, str(path), PARAMS,
                                    FILES, realtime=False, on_chunk=brake, keyframe_s=0.05)
    return path, st, final, model
