"""Property-based tests of the TOML configs (hypothesis): random mutations of the shipped
files (a value's type changed, a key deleted, an unknown key added, a number out of range)
load either successfully or with a ``ConfigError`` that names the file and the key; never
another exception.

Each mutated file is written to a temporary folder with its path values made absolute
(resolved against the shipped file), so it refers to the same vehicles, tracks, profiles.
``tracks/straight_b176_low.toml`` is left out (its irregularities take ~5 s to generate).
"""

import json
import math
import os
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simrt.config import ROOT, ConfigError, resolve
from simrt.runtime.supervisor import load_rig
from simrt.runtime.workers import load_layout
from simrt.vehicle.track_cfg import load_track
from simrt.vehicle.vehicle_cfg import load_vehicle
from simrt.wheelrail.pair_cfg import load_wheelrail

SLOW = {"straight_b176_low.toml"}
KINDS = {"config/vehicles": load_vehicle, "config/rigs": load_rig, "tracks": load_track,
         "config/wheelrail": load_wheelrail, "config/rt": load_layout}
FILES = [(d, p) for d in KINDS for p in sorted((ROOT / d).glob("*.toml")) if p.name not in SLOW]
SETTINGS = settings(max_examples=int(os.environ.get("SIMRT_FUZZ_EXAMPLES", 25)), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


# -- a small TOML writer (inline tables; enough for what tomllib reads back) -------------------

def _string(s: str) -> str:
    """A TOML basic string (JSON's escapes, with DEL escaped as TOML wants)."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_string(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dump_toml(data: dict) -> str:
    return "".join(f"{_string(k)} = {_value(v)}\n" for k, v in data.items())


def _absolute(src: Path, data):
    """Path-like strings (they resolve to a file next to src) made absolute."""
    if isinstance(data, dict):
        return {k: _absolute(src, v) for k, v in data.items()}
    if isinstance(data, list):
        return [_absolute(src, v) for v in data]
    if isinstance(data, str) and ("/" in data or data.endswith((".toml", ".csv", ".prr",
                                                                ".prw", ".dat"))):
        p = resolve(src, data)
        return str(p.resolve()) if p.exists() else data
    return data


# -- mutations -------------------------------------------------------------------------------

def _paths(data, at=()):
    """Every (path, value) in the tree (tables, array items and leaves)."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        out.append((at + (k,), v))
        if isinstance(v, dict | list):
            out += _paths(v, at + (k,))
    return out


def _parent(data, path):
    for k in path[:-1]:
        data = data[k]
    return data


others = st.one_of(st.text(max_size=6), st.integers(-10**6, 10**6), st.floats(),
                   st.booleans(), st.lists(st.integers(0, 3), max_size=3),
                   st.dictionaries(st.sampled_from(["a", "x_mm"]), st.integers(), max_size=2))
bad_numbers = st.sampled_from([-1.0, 0.0, -0.0, -1e9, 1e12, 1e308, -1, 0, 10**12, 2**63 - 1,
                               math.nan, math.inf, -math.inf, 1e-300])


@st.composite
def mutated(draw, data: dict):
    """data with 1 to 3 mutations; the paths of the keys touched (for the error message)."""
    data = json.loads(json.dumps(data))  # a deep copy (no NaN in shipped files)
    touched = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        kind = draw(st.sampled_from(["type", "delete", "unknown", "range"]))
        if kind == "unknown" or not paths:
            tables = [()] + [p for p, v in paths if isinstance(v, dict)]
            at = draw(st.sampled_from(tables))
            key = draw(st.sampled_from(["bogus", "typo_mm", "Name", "x"]))
            _parent(data, at + (key,))[key] = draw(others)
            touched.append(at + (key,))
            continue
        if kind == "range":
            nums = [(p, v) for p, v in paths if isinstance(v, int | float)
                    and not isinstance(v, bool)]
            if nums:
                path, _ = draw(st.sampled_from(nums))
                _parent(data, path)[path[-1]] = draw(bad_numbers)
                touched.append(path)
                continue
        path, value = draw(st.sampled_from(paths))
        parent = _parent(data, path)
        if kind == "delete":
            if isinstance(parent, list):
                parent.pop(path[-1])
            else:
                del parent[path[-1]]
        else:
            parent[path[-1]] = draw(others.filter(lambda x, v=value: type(x) is not type(v)))
        touched.append(path)
    return data, touched


def _names_key(msg: str, touched) -> bool:
    """The message names one of the touched keys (any component of a touched path), or the
    path (dotted) of an item under them."""
    words = {str(k) for path in touched for k in path if isinstance(k, str)}
    return any(w in msg for w in words) or not words


@pytest.mark.parametrize("folder,src", FILES, ids=[f"{d}/{p.name}" for d, p in FILES])
@SETTINGS
@given(data=st.data())
def test_mutated_config_loads_or_names_file_and_key(folder, src, tmp_path, data):
    shipped = _absolute(src, tomllib.loads(src.read_text()))
    doc, touched = data.draw(mutated(shipped))
    path = tmp_path / src.name
    path.write_text(dump_toml(doc))
    assert tomllib.loads(path.read_text()) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            loaded = KINDS[folder](path)
        except ConfigError as e:
            msg = str(e)
            assert str(path) in msg, msg
            assert _names_key(msg, touched), (msg, touched)
            return
    for obj in loaded if isinstance(loaded, tuple) else (loaded,):
        _all_finite(obj)


def _all_finite(obj) -> None:
    """Nothing accepted is NaN or infinite: the config models' numbers and the arrays built."""
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f":
            assert np.isfinite(obj).all(), "a NaN or infinity accepted"
        return
    cfg = getattr(obj, "cfg", obj)
    if hasattr(cfg, "model_dump"):
        for path, v in _paths(cfg.model_dump()):
            if isinstance(v, float):
                assert math.isfinite(v), (path, v)


def test_writer_round_trips_every_shipped_file():
    for _, src in FILES:
        data = tomllib.loads(src.read_text())
        assert tomllib.loads(dump_toml(data)) == data, src


# -- the failing examples fuzzing found (each was another exception, or accepted) -----------

def _write(tmp_path, src: Path, edit) -> Path:
    data = _absolute(src, tomllib.loads(src.read_text()))
    edit(data)
    path = tmp_path / src.name
    path.write_text(dump_toml(data))
    return path


@pytest.mark.parametrize("length,rule", [
    (math.inf, "finite number"),             # was OverflowError (ceil of inf)
    (1e12, "less than or equal to 1000000"),  # was numpy MemoryError (a 1e13-row table)
    (5e5, "above 2000000"),                   # 5e6 rows: refused with the rule
])
def test_track_length_bounded(tmp_path, length, rule):
    def edit(d):
        d["section"][0]["length_m"] = length
    path = _write(tmp_path, ROOT / "tracks" / "straight.toml", edit)
    with pytest.raises(ConfigError, match=rf"{path}: .*(section|<root>).*{rule}"):
        load_track(path)


def test_track_without_sections(tmp_path):
    """Was numpy's 'Shape of array too small to calculate a numerical gradient'."""
    path = _write(tmp_path, ROOT / "tracks" / "straight.toml", lambda d: d.update(section=[]))
    with pytest.raises(ConfigError, match=rf"{path}: section: .*at least 1"):
        load_track(path)


def test_irregularity_wavelength_bounded(tmp_path):
    """wavelength_max_m = 1e308 made the B176 synthesis allocate ~1e308 / 3 components."""
    path = _write(tmp_path, ROOT / "tracks" / "straight_b176_low.toml",
                  lambda d: d["irregularities"].update(wavelength_max_m=1e308))
    with pytest.raises(ConfigError, match=rf"{path}: irregularities.wavelength_max_m"):
        load_track(path)


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_vehicle_number_must_be_finite(tmp_path, value):
    """contact.damping_ns_m = inf (and NaN) loaded: config numbers are finite (Strict)."""
    path = _write(tmp_path, ROOT / "config" / "vehicles" / "manchester_vehicle1.toml",
                  lambda d: d["contact"].update(damping_ns_m=value))
    with pytest.raises(ConfigError, match=rf"{path}: contact.damping_ns_m: .*finite"):
        load_vehicle(path)


def test_wheel_placement_error_names_the_key(tmp_path):
    """wheel.flange_back_pos_mm = 0 puts the nominal rolling circle outside the profile: the
    error named the profile file but not the key."""
    path = _write(tmp_path, ROOT / "config" / "wheelrail" / "mbench_s1002_uic60.toml",
                  lambda d: d["wheel"].update(flange_back_pos_mm=0.0))
    with pytest.raises(ConfigError, match=rf"{path}: wheel.flange_back_pos_mm: .*rolling"):
        load_wheelrail(path)
