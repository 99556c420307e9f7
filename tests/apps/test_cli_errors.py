"""`simrt`'s parser and its errors: user errors exit 2 with one line, bugs propagate."""

import argparse
import subprocess
import sys

import pytest

from simrt.apps import cli
from simrt.apps.cli import UsageError, main, parser
from simrt.apps.cli.run import _kind
from simrt.config import ROOT
from simrt.core import fields as F

VEH = str(ROOT / "config" / "vehicles" / "manchester_vehicle1.toml")
TRACK = str(ROOT / "tracks" / "straight.toml")
DR = str(ROOT / "simrt" / "validate" / "data" / "dr_E1.csv")
WHEEL, RAIL = (str(ROOT / "profiles" / f) for f in ("RUIC519A.dat", "SUIC519A.dat"))


def _py(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True, timeout=120).stdout.strip()


def test_parser_does_not_import_numba():
    code = "import sys; from simrt.apps.cli import parser; parser(); print('numba' in sys.modules)"
    assert _py(code) == "False"


def test_help_does_not_import_numba():
    code = ("import sys\nfrom simrt.apps.cli import main\n"
            "for argv in (['--help'], ['run', '--help'], ['conicity', '--help']):\n"
            "    try:\n        main(argv)\n    except SystemExit as e:\n"
            "        assert e.code == 0, argv\n"
            "print('numba' in sys.modules)")
    assert _py(code).splitlines()[-1] == "False"


def test_python_m_help_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "simrt.apps.cli", "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for cmd in ("run", "doctor", "record", "daemon", "ctl", "replay", "compare", "conicity",
                "benchmark", "contact-curve", "contact-patch", "validate", "bench", "table"):
        assert f"    {cmd} " in out.stdout
    assert "99.85 %)" in out.stdout


def _options(*cmd):
    p = parser()
    for name in cmd:
        sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
        p = sub.choices[name]
    return {o: a for a in p._actions for o in a.option_strings}


def test_coded_choices_come_from_the_field_tables():
    from simrt.wheelrail.laws import POLACH_SETS

    run = _options("run")
    for opt, field in (("--method", "method"), ("--contact", "contact_mode"),
                       ("--contact-stages", "contact_stages"), ("--speed-mode", "speed_mode")):
        assert tuple(run[opt].choices) == F.choices(F.SCALAR_FIELDS, field), opt
    assert run["--contact"].default == "table"
    laws = F.choices(F.LAW_FIELDS, "law") + tuple(POLACH_SETS)
    assert tuple(run["--law"].choices) == laws
    assert tuple(_options("contact-curve")["--law"].choices) == laws


@pytest.mark.parametrize("argv, name", [
    (["run", "no-such-vehicle.toml", "--track", TRACK], "no-such-vehicle.toml"),
    (["run", VEH, "--track", "no-such-track.toml"], "no-such-track.toml"),
    (["run", "--scenario", "no-such-scenario.toml"], "no-such-scenario.toml"),
    (["conicity", "--delta-r", "no-such.csv", "--amplitude-mm", "3"], "no-such.csv"),
    (["conicity", "--wheel", "no-such-wheel.dat", "--rail", RAIL, "--inclination", "0",
      "--amplitude-mm", "3"], "no-such-wheel.dat"),
    (["conicity", "--wheel", WHEEL, "--rail", "no-such-rail.dat", "--amplitude-mm", "3"],
     "no-such-rail.dat"),
    (["replay", "no-such.mcap"], "no-such.mcap"),
    (["compare", "no-such-a.mcap", "no-such-b.mcap"], "no-such-a.mcap"),
    (["benchmark", "manchester-contact", "--config", "no-such-pair.toml"], "no-such-pair.toml"),
    (["doctor", "--layout", "no-such-layout"], "no-such-layout"),
])
def test_a_missing_file_is_a_user_error_naming_it(capsys, argv, name):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"simrt {argv[0]}: error: ") and name in err
    assert "Traceback" not in err


def test_an_unwritable_output_path_is_a_user_error(capsys, tmp_path):
    png = tmp_path / "no-such-dir" / "c.png"
    assert main(["conicity", "--delta-r", DR, "--amplitude-mm", "3", "--plot", str(png)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("simrt conicity: error: ") and str(png) in err


@pytest.mark.parametrize("argv, words", [
    (["run", "--track", TRACK], "--track needs a VEHICLE.toml"),
    (["run", VEH], "--track TRACK.toml"),
    (["conicity", "--amplitude-mm", "3"], "--wheel and --rail are needed"),
    (["conicity", "--wheel", WHEEL, "--amplitude-mm", "3"], "--wheel and --rail are needed"),
    (["conicity", "--delta-r", DR, "--rail", RAIL, "--amplitude-mm", "3"],
     "either --delta-r or --wheel/--rail"),
    (["ctl", "set-adhesion", "--mu", "0.1"], "give --mu, --from-m and --to-m"),
    (["ctl", "scenario"], "give --name"),
    (["ctl", "status", "--rig", "a/b"], "not a plain name"),
])
def test_wrong_arguments_exit_2_with_one_line(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"simrt {argv[0]}: error: ") and words in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("argv, words", [  # values the parser passes, the code refuses
    (["conicity", "--delta-r", DR, "--amplitude-mm", "15"], "needs a delta_r range"),
    (["validate", "--only", "no-such-check"], "no validation check matches 'no-such-check'"),
])
def test_bad_values_the_called_code_rejects_exit_2(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"simrt {argv[0]}: error: ") and words in err
    assert err.count("\n") == 1


def test_a_bad_vehicle_file_names_file_and_key(capsys, tmp_path):
    bad = tmp_path / "veh.toml"
    bad.write_text("no_such_key = 1\n" + (ROOT / VEH).read_text())
    assert main(["run", str(bad), "--track", TRACK]) == 2
    err = capsys.readouterr().err
    assert err.startswith("simrt run: error: ") and "veh.toml" in err and "no_such_key" in err


def test_a_bad_contact_model_names_the_key(capsys, tmp_path):
    bad = tmp_path / "veh.toml"
    bad.write_text((ROOT / VEH).read_text().replace('law = "kalker-she"',
                                                    'law = "kalker-she"\ncontact_model = "x"'))
    assert main(["run", str(bad), "--track", TRACK]) == 2
    err = capsys.readouterr().err
    assert "veh.toml" in err and "contact_model" in err and "analyn" in err
    assert _options("run")["--contact-model"].choices == ("hertz", "analyn", "kpec")


def test_strips_finer_than_the_profile_grid_are_refused():
    from simrt.vehicle.sim import from_files

    with pytest.raises(ValueError, match=r"contact\.strip_m: 0\.06 mm is finer than the wheel "
                                         r"profile's 0\.1 mm grid"):
        from_files(VEH, TRACK, 30.0, adhesion={"contact_model": "analyn", "strip_m": 0.6e-4})


def test_doctor_reports_an_oversubscribed_spin_layout(capsys, monkeypatch):
    import json
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    main(["doctor", "--layout", "rtcontact-8core", "--json"])
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["wait"]["value"] == "spin -> yield" and not rows["wait"]["ok"]
    assert "8 spinning processes on 2 core(s)" in rows["wait"]["advice"]


def test_a_bad_layout_file_names_file_and_key(capsys, tmp_path):
    bad = tmp_path / "lay.toml"
    bad.write_text('name = "x"\nwiat = "spin"\n')
    assert main(["doctor", "--layout", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "lay.toml" in err and "wiat" in err


@pytest.mark.parametrize("exc", [KeyError("bug"), ValueError("bug"), RuntimeError("bug")])
def test_an_unexpected_exception_propagates(monkeypatch, exc):
    def boom(a):
        raise exc

    monkeypatch.setattr(cli.run, "cmd_run", boom)
    with pytest.raises(type(exc), match="bug"):
        main(["run", VEH, "--track", TRACK])


def test_usage_error_is_a_user_error(monkeypatch, capsys):
    def refuse(a):
        raise UsageError("no, thanks")

    monkeypatch.setattr(cli.validate, "cmd_validate", refuse)
    assert main(["validate"]) == 2
    assert capsys.readouterr().err == "simrt validate: error: no, thanks\n"


@pytest.mark.parametrize("argv,name,rule", [
    (["run", VEH, "--track", TRACK, "--duration", "0"], "--duration", "> 0"),
    (["run", VEH, "--track", TRACK, "--duration", "-1"], "--duration", "> 0"),
    (["run", VEH, "--track", TRACK, "--duration", "nan"], "--duration", "finite"),
    (["run", VEH, "--track", TRACK, "--dt", "0.01"], "--dt", "<= 0.002"),
    (["run", VEH, "--track", TRACK, "--dt", "abc"], "--dt", "is not a finite number"),
    (["run", VEH, "--track", TRACK, "--speed-kmh", "-5"], "--speed-kmh", "> 0"),
    (["run", VEH, "--track", TRACK, "--disturb-mm", "50"], "--disturb-mm", "<= 20"),
    (["run", VEH, "--track", TRACK, "--brake-bar", "-1"], "--brake-bar", ">= 0"),
    (["run", VEH, "--track", TRACK, "--mu", "0"], "--mu", "> 0"),
    (["conicity", "--delta-r", DR, "--amplitude-mm", "0"], "--amplitude-mm", "> 0"),
    (["conicity", "--delta-r", DR, "--amplitude-mm", "3", "--gauge-mm", "inf"], "--gauge-mm",
     "finite"),
    (["contact-curve", "--law", "kalker", "--fz-n", "-10"], "--fz-n", "> 0"),
    (["ctl", "status", "--port", "70000"], "--port", "<= 65535"),
    (["ctl", "status", "--port", "1.5"], "--port", "an integer"),
    (["ctl", "status", "--timeout", "0"], "--timeout", "> 0"),
])
def test_numeric_arguments_name_the_argument_and_the_rule(argv, name, rule, capsys):
    """Every numeric argument is checked by the parser: exit 2, one line naming it."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"argument {name}" in err and rule in err, err


def test_a_scenario_or_rig_config_given_as_the_vehicle_is_recognised(capsys):
    rig = str(ROOT / "config" / "rigs" / "embedded.toml")
    assert main(["run", rig]) == 2
    err = capsys.readouterr().err
    assert "a rig config" in err and f"simrt daemon --config {rig}" in err
    scen = str(ROOT / "config" / "scenarios" / "default.toml")
    assert main(["run", scen, "--track", TRACK]) == 2
    assert "a scenario" in capsys.readouterr().err
    assert _kind(scen) == "scenario" and _kind(VEH) == "vehicle" and _kind(rig) == "rig"
