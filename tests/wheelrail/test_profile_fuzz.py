"""Property-based tests of the profile loaders (hypothesis): random corruptions of the
shipped files (CSV, SIMPACK .prw/.prr, EN 15302 .dat) -- a non-numeric, NaN, infinite or
huge value, lines swapped (non-monotonic), lines deleted (too few points), the file
truncated, binary garbage, a SIMPACK processing option set to 0, NaN or a huge value --
give a ``ProfileError`` naming the file, or a raw profile that resamples (as every user of
the loaders does) to a valid one: finite, uniform grid, at least MIN_POINTS points.
"""

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from simrt.config import ROOT
from simrt.wheelrail import profile_files as P

FILES = {"S1002.csv": "wheel", "60E1.csv": "rail", "MBench_S1002_v3.prw": None,
         "MBench_UIC60_v3.prr": None, "SUIC519A.dat": "rail", "RUIC519A.dat": "wheel"}
TEXT = {n: (ROOT / "profiles" / n).read_bytes() for n in FILES}
SETTINGS = settings(max_examples=int(os.environ.get("SIMRT_FUZZ_EXAMPLES", 20)),
                    deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                          HealthCheck.function_scoped_fixture])
OPTIONS = ("point.dist.min", "shift.y", "shift.z", "rotate", "bound.y.min", "bound.y.max",
           "units.len.f", "units.ang.f", "mirror.y", "inversion")
bad_tokens = st.sampled_from(["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e999", "x",
                              "", "1.2.3", "0", "-0", "1e5", "1D400", "0x10", "--1"])


@st.composite
def corrupted(draw, body: bytes) -> bytes:
    lines = body.split(b"\n")
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["token", "swap", "delete", "truncate", "garbage",
                                     "option", "keep_few", "duplicate"]))
        n = len(lines)
        i = draw(st.integers(0, max(0, n - 1)))
        if kind == "token" and lines:
            parts = lines[i].split()
            if parts:
                parts[draw(st.integers(0, len(parts) - 1))] = draw(bad_tokens).encode()
                lines[i] = b" ".join(parts) if b"," not in lines[i] else b",".join(parts)
        elif kind == "swap" and n > 1:
            j = draw(st.integers(0, n - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "delete" and lines:
            del lines[i:i + draw(st.integers(1, max(1, n // 2)))]
        elif kind == "truncate":
            blob = b"\n".join(lines)
            lines = blob[:draw(st.integers(0, len(blob)))].split(b"\n")
        elif kind == "garbage":
            lines.insert(i, draw(st.binary(min_size=1, max_size=40)))
        elif kind == "option":
            key = draw(st.sampled_from(OPTIONS)).encode()
            lines.insert(i, key + b" = " + draw(bad_tokens).encode())
        elif kind == "keep_few":
            lines = lines[:i] + lines[i:i + draw(st.integers(0, 12))]
        elif kind == "duplicate" and lines:
            lines.insert(i, lines[i])
    return b"\n".join(lines)


def _check(path: Path, kind) -> None:
    try:
        raw = P.load_profile(path, kind)
        prof = P.resample(raw)
    except P.ProfileError as e:
        assert str(path) in str(e), str(e)
        return
    assert np.isfinite(raw.y_mm).all() and np.isfinite(raw.z_mm).all()
    assert np.all(np.diff(raw.y_mm) > 0)
    assert prof.n >= P.MIN_POINTS and prof.dy > 0 and math.isfinite(prof.y0)
    assert np.isfinite(prof.data).all()


@pytest.mark.parametrize("name", list(FILES))
@SETTINGS
@given(data=st.data())
def test_corrupted_profile_is_a_profile_error_or_valid(name, tmp_path, data):
    path = tmp_path / name
    path.write_bytes(data.draw(corrupted(TEXT[name])))
    _check(path, FILES[name])


@SETTINGS
@given(ys=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=30),
       kind=st.sampled_from(["wheel", "rail"]))
@example(ys=[0.0, 1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4, 7e-4, 8e-4, 9e-4, 1.0, 50.0],
         kind="rail")
def test_any_points_csv(tmp_path, ys, kind):
    path = tmp_path / "points.csv"
    path.write_text("y_mm,z_mm\n" + "".join(f"{y!r},{0.01 * y * y!r}\n" for y in ys))
    _check(path, kind)


@pytest.mark.parametrize("option", ["units.len.f = 0", "units.ang.f = 0", "units.len.f = nan",
                                    "shift.y = 1e308", "rotate = inf"])
def test_simpack_bad_option_is_a_profile_error(tmp_path, option):
    """Regression (fuzzing): a zero SIMPACK unit factor raised ZeroDivisionError; NaN,
    infinite or overflowing options gave NaN or infinite points."""
    body = TEXT["MBench_UIC60_v3.prr"].replace(b"spline.end", option.encode() +
                                               b"\nspline.end", 1)
    path = tmp_path / "bad.prr"
    path.write_bytes(body)
    with pytest.raises(P.ProfileError, match=str(path)):
        P.load_profile(path)


def test_huge_coordinates_are_a_profile_error(tmp_path):
    """Regression (fuzzing): a point at y = 1e8 mm made resample allocate its grid (1e9
    points) -- a MemoryError, not a ProfileError."""
    path = tmp_path / "huge.csv"
    path.write_text("".join(f"{y},{0.0}\n" for y in [*range(-20, 20, 2), 1e8]))
    with pytest.raises(P.ProfileError, match="huge.csv"):
        P.resample(P.load_profile(path, "rail"))


def test_a_flat_part_narrower_than_the_grid_is_a_profile_error(tmp_path):
    """Regression (fuzzing): when the part below the slope limit spans less than the grid
    step (10 points within 0.09 mm, the rest steeper), resample returned a 1-point profile."""
    path = tmp_path / "narrow.csv"
    pts = [(i * 0.01, 0.0) for i in range(10)] + [(1.0, 100.0), (1.1, 200.0), (1.2, 300.0)]
    path.write_text("".join(f"{y},{z}\n" for y, z in pts))
    with pytest.raises(P.ProfileError, match="narrow.csv.*fewer than 10 grid points"):
        P.resample(P.load_profile(path, "rail"))
