"""Study files: dotted keys, grid values, points and their content hashes (no runs)."""

import shutil
from pathlib import Path

import pytest

from simrt.studies.spec import Range, StudyError, load_study, set_dotted

ROOT = Path(__file__).resolve().parents[2]


def test_set_dotted_tables_and_list_items():
    tree = {"a": {"b": 1}, "s": [{"x": 1}, {"x": 2}]}
    set_dotted(tree, "a.c.d", 2.0)
    set_dotted(tree, "s.1.x", 5)
    assert tree == {"a": {"b": 1, "c": {"d": 2.0}}, "s": [{"x": 1}, {"x": 5}]}
    with pytest.raises(KeyError, match="no item 2"):
        set_dotted(tree, "s.2.x", 1)
    with pytest.raises(KeyError, match="a value"):
        set_dotted(tree, "a.b.c", 1)


def test_range_values():
    assert Range(start=1, stop=4, num=4).values() == [1, 2, 3, 4]
    assert Range(start=0.0, stop=1.0, num=3).values() == [0.0, 0.5, 1.0]
    assert Range(start=2.0, stop=9.0, num=1).values() == [2.0]


def _study(tmp: Path, vehicle: Path, grid: str) -> Path:
    p = tmp / "s.toml"
    p.write_text(f"""
name = "s"
kind = "linear"
[base]
vehicle = "{vehicle}"
track = "{ROOT}/tracks/straight.toml"
[grid]
{grid}
""")
    return p


def test_points_hashes_follow_content(tmp_path):
    veh = ROOT / "config" / "vehicles" / "single_wheelset.toml"
    grid = '"run.cone_tan" = [0.1, 0.2]\n"track.section.0.length_m" = [500.0]'
    a = load_study(_study(tmp_path, veh, grid))
    assert [p.changes["run.cone_tan"] for p in a.points] == [0.1, 0.2]
    assert a.points[0].track["section"][0]["length_m"] == 500.0
    ids = [p.run_id for p in a.points]
    assert len(set(ids)) == 2 and ids == [p.run_id for p in load_study(a.path).points]
    # the vehicle on a copy of its wheel-rail file, then with one profile changed by a
    # byte: a file the model reads changes every id
    wr_dir = tmp_path / "wheelrail"
    wr_dir.mkdir()
    src = ROOT / "config" / "wheelrail" / "mbench_s1002_uic60.toml"
    text = src.read_text().replace("../../profiles/", f"{ROOT}/profiles/")
    (wr_dir / src.name).write_text(text)
    (tmp_path / "vehicles").mkdir()
    veh2 = tmp_path / "vehicles" / veh.name
    shutil.copy(veh, veh2)
    b = [p.run_id for p in load_study(_study(tmp_path, veh2, grid)).points]
    assert b == [p.run_id for p in load_study(_study(tmp_path, veh2, grid)).points]
    prof = tmp_path / "rail.prr"
    prof.write_text((ROOT / "profiles" / "MBench_UIC60_v3.prr").read_text() + "\n")
    (wr_dir / src.name).write_text(text.replace(f"{ROOT}/profiles/MBench_UIC60_v3.prr",
                                                str(prof)))
    c = [p.run_id for p in load_study(_study(tmp_path, veh2, grid)).points]
    assert not set(c) & set(b) and not set(c) & set(ids)


def test_report_and_metrics_are_checked(tmp_path):
    veh = ROOT / "config" / "vehicles" / "single_wheelset.toml"
    p = _study(tmp_path, veh, '"run.cone_tan" = [0.1]\n[report]\nx = "run.nothing"')
    with pytest.raises(StudyError, match="report.x"):
        load_study(p)
    p.write_text(p.read_text().replace('[report]\nx = "run.nothing"', "")
                 .replace('kind = "linear"', 'kind = "linear"\nmetrics = ["speed"]'))
    with pytest.raises(StudyError, match="metrics: speed"):
        load_study(p)
    p.write_text(p.read_text().replace('kind = "linear"', 'kind = "nonsense"'))
    with pytest.raises(StudyError, match="kind"):
        load_study(p)


def test_wheelrail_keys_change_the_pair(tmp_path):
    from simrt.studies.model import vehicle_of

    veh = ROOT / "config" / "vehicles" / "single_wheelset.toml"
    st = load_study(_study(tmp_path, veh,
                           '"wheelrail.wheelset.flange_back_distance_mm" = [1357.0, 1360.0]'))
    a, b = st.points
    assert a.run_id != b.run_id and a.wheelrail["wheelset"]["flange_back_distance_mm"] == 1357
    assert vehicle_of(st.spec(a)).wheelrail.flange_back_distance == pytest.approx(1.357)
    for grid, words in (('"wheelrail.wheel.nominal_radius_mm" = [450.0]', "cannot change"),
                        ('"wheelrail.wheelset.flange_mm" = [1.0]', "unknown key"),
                        ('"wheelrail.rail.inclination" = ["steep"]', "wheelrail.rail")):
        with pytest.raises(StudyError, match=words):
            load_study(_study(tmp_path, veh, grid))
