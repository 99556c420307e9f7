"""``simrt compare``: two recordings of /simrt/state, sample by sample and in statistics."""

import json
import math

import numpy as np
import pytest

from simrt.record.compare import compare, plot, render
from simrt.record.writer import Recorder

DT = 2.5e-4


def _write(path, rows, topic="/simrt/state"):
    """rows: (step, {name: value}) -> a recording of ``topic``."""
    with Recorder(path, chunk_size=8192) as rec:
        ch = rec.channel(topic)
        for step, values in rows:
            rec.write(ch, int(step * DT * 1e9), None,
                      {"step": int(step), "t": step * DT, "values": values})
    return path


def _signals(n=500, bump_from=None):
    k = np.arange(n)
    x = np.sin(2 * np.pi * k / 97.0)
    v = 0.5 * np.cos(2 * np.pi * k / 61.0) + 0.1
    f = 4.0e4 + 3.0e3 * np.sin(2 * np.pi * k / 23.0)  # newtons: relative tolerance matters
    if bump_from is not None:
        x = x.copy()
        x[bump_from:] *= 1.10  # B's x 10 % larger from step bump_from on
    return [(i, {"x": float(x[i]), "v": float(v[i]), "F": float(f[i])}) for i in range(n)]


def _logistic(x0, n, r=3.9):
    x = np.empty(n)
    x[0] = x0
    for i in range(1, n):
        x[i] = r * x[i - 1] * (1.0 - x[i - 1])
    return x


def test_identical(tmp_path):
    a = _write(tmp_path / "a.mcap", _signals())
    b = _write(tmp_path / "b.mcap", _signals())
    rep = compare(a, b)
    assert rep["identical"] is True and rep["diverge"] is None
    assert rep["a"]["messages"] == rep["b"]["messages"] == 500
    assert rep["common_steps"] == 500 and rep["only_in_a_steps"] == rep["only_in_b_steps"] == 0
    assert rep["signals"] == ["F", "v", "x"]
    assert rep["missing_in_a"] == rep["missing_in_b"] == []
    for p in rep["per_signal"].values():
        assert p["identical"] and p["diverge_step"] is None and p["max_abs_diff"] == 0.0
        assert all(p["rel_diff"][s] == 0.0 for s in p["rel_diff"])
        assert p["a"] == p["b"]
    x = np.array([v["x"] for _, v in _signals()])
    st = rep["per_signal"]["x"]["a"]
    assert st["mean"] == pytest.approx(x.mean()) and st["std"] == pytest.approx(x.std())
    assert st["max"] == x.max() and st["min"] == x.min()
    assert st["q99_85_abs"] == pytest.approx(np.quantile(np.abs(x), 0.9985))
    json.dumps(rep, allow_nan=False)  # JSON-able as it is
    text = render(rep)
    assert "identical    yes" in text and "diverge      never" in text


def test_deviation_from_step_300(tmp_path):
    a = _write(tmp_path / "a.mcap", _signals())
    b = _write(tmp_path / "b.mcap", _signals(bump_from=300))
    rep = compare(a, b)
    assert rep["identical"] is False
    d = rep["diverge"]
    # x(300) = sin(2 pi 300/97) is far from 0, so the 10 % bump shows at once
    assert d["step"] == 300 and d["t"] == pytest.approx(300 * DT) and d["signals"] == ["x"]
    px = rep["per_signal"]["x"]
    assert px["diverge_step"] == 300 and px["diverge_t"] == pytest.approx(300 * DT)
    assert px["diverged_steps"] > 150 and not px["identical"]
    assert px["max_abs_diff_step"] >= 300
    assert px["rel_diff"]["max"] == pytest.approx(0.10, rel=1e-6)  # max of x is after 300
    assert px["rel_diff"]["std"] > 0.02 and px["b"]["std"] > px["a"]["std"]
    for s in ("v", "F"):
        p = rep["per_signal"][s]
        assert p["identical"] and p["diverge_step"] is None and p["rel_diff"]["mean"] == 0.0
    text = render(rep)
    assert "diverge      step 300" in text and "|x| q99.85%" in text


def test_tolerance_relative_to_rms(tmp_path):
    rows = _signals()
    a = _write(tmp_path / "a.mcap", rows)
    # F (~4e4 N) off by 1e-6 N: 2.5e-11 of its RMS: within tol 1e-9 relative, not absolute
    rows_b = [(k, {**v, "F": v["F"] + 1e-6}) for k, v in rows]
    b = _write(tmp_path / "b.mcap", rows_b)
    rel = compare(a, b)
    assert rel["diverge"] is None and rel["identical"] is False
    assert rel["per_signal"]["F"]["max_abs_diff"] == pytest.approx(1e-6, rel=1e-3)
    ab = compare(a, b, relative=False)
    assert ab["diverge"]["step"] == 0 and ab["diverge"]["signals"] == ["F"]
    assert ab["tolerance"] == "absolute"


def test_chaotic_pair(tmp_path):
    n = 2000
    xa, xb = _logistic(0.3, n), _logistic(0.3 + 1e-12, n)

    def rows(x):
        return [(k, {"x": float(x[k]), "y": float(2 * x[k] - 1), "x2": float(x[k] ** 2)})
                for k in range(n)]

    a = _write(tmp_path / "a.mcap", rows(xa))
    b = _write(tmp_path / "b.mcap", rows(xb))
    rep = compare(a, b)
    assert not rep["identical"]
    assert rep["diverge"] is not None and rep["diverge"]["step"] < 60  # Lyapunov ~0.5 / step
    for name, p in rep["per_signal"].items():
        assert p["diverge_step"] < 60, name
        assert p["max_abs_diff"] > 0.1  # the samples are unrelated by the end
        for st in ("std", "q99_85_abs", "min", "max"):
            assert abs(p["rel_diff"][st]) < 0.05, (name, st, p["rel_diff"][st])
        assert abs(p["mean_shift_std"]) < 0.1  # mean shift in A's standard deviations
    for name in ("x", "x2"):  # mean well away from 0: the relative difference is small too
        assert abs(rep["per_signal"][name]["rel_diff"]["mean"]) < 0.05


def test_signals_common_steps_and_missing(tmp_path):
    rows = _signals(400)
    a = _write(tmp_path / "a.mcap", rows)
    b_rows = [(k, {**{n: v for n, v in vals.items() if n != "v"}, "extra": 1.0})
              for k, vals in rows[100:]]
    b = _write(tmp_path / "b.mcap", b_rows)
    rep = compare(a, b)
    assert rep["a"]["messages"] == 400 and rep["b"]["messages"] == 300
    assert rep["common_steps"] == 300 and rep["only_in_a_steps"] == 100
    assert rep["missing_in_b"] == ["v"] and rep["missing_in_a"] == ["extra"]
    assert rep["signals"] == ["F", "x"] and rep["diverge"] is None
    assert rep["identical"] is False  # a signal recorded in one run only
    assert rep["per_signal"]["x"]["a"]["n"] == 300
    only = compare(a, b, signals=["x"])
    assert only["identical"] is True and only["signals"] == ["x"]
    with pytest.raises(ValueError, match="nope"):
        compare(a, b, signals=["nope"])
    assert "missing in b: v" in render(rep)


def test_nonfinite_and_missing_value(tmp_path):
    rows = _signals(50)
    rows_a = [(k, {**v, "x": math.nan if k == 10 else v["x"]}) for k, v in rows]
    a = _write(tmp_path / "a.mcap", rows_a)
    b_same = _write(tmp_path / "b.mcap", rows_a)
    assert compare(a, b_same)["identical"] is True  # NaN == NaN, same bits
    rows_b = [(k, {n: x for n, x in v.items() if not (k == 20 and n == "v")})
              for k, v in rows_a]
    rows_b[30] = (30, {**rows_b[30][1], "F": math.inf})
    b = _write(tmp_path / "b2.mcap", rows_b)
    rep = compare(a, b)
    assert rep["diverge"]["step"] == 20 and rep["diverge"]["signals"] == ["v"]
    assert rep["per_signal"]["F"]["diverge_step"] == 30
    assert rep["per_signal"]["x"]["identical"]
    assert rep["per_signal"]["x"]["a"]["nonfinite"] == 1
    assert rep["per_signal"]["F"]["b"]["nonfinite"] == 1
    assert rep["per_signal"]["v"]["b"]["n"] == 49
    render(rep)


def test_bad_input(tmp_path):
    a = _write(tmp_path / "a.mcap", _signals(10))
    other = _write(tmp_path / "other.mcap", [(0, {"x": 1.0})], topic="/simrt/rt")
    with pytest.raises(ValueError, match=r"other\.mcap.*/simrt/state"):
        compare(a, other)
    missing = tmp_path / "missing.mcap"
    with pytest.raises(ValueError, match=r"missing\.mcap.*/simrt/state"):
        compare(missing, a)
    with pytest.raises(ValueError, match=r"a\.mcap.*/simrt/contact"):
        compare(a, a, topic="/simrt/contact")
    # another topic with values works the same
    rt = compare(other, other, topic="/simrt/rt")
    assert rt["identical"] and rt["signals"] == ["x"]


def test_plot_writes_png(tmp_path):
    a = _write(tmp_path / "a.mcap", _signals())
    b = _write(tmp_path / "b.mcap", _signals(bump_from=300))
    out = plot(compare(a, b), tmp_path / "cmp.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    out2 = plot((a, a), tmp_path / "same.png")
    assert out2.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
