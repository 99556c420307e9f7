"""Ensembles: Monte Carlo over irregularity seeds and levels (ERRI B176), or seed 002's chaos
study (the same line from slightly different starts), compared statistically as ``simrt
compare`` does: per run the mean, std, max and 99.85 % quantile of |x| of Y, Q, Y/Q and the
lateral acceleration; across the ensemble their mean, spread and quantiles, and their
convergence against ensemble size.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.figures import plt, save
from simrt.record.compare import _stats
from simrt.studies.artefacts import write_mcap
from simrt.studies.kinds import KINDS, STATS
from simrt.studies.model import build_point
from simrt.studies.spec import Study
from simrt.vehicle.model import disturb
from simrt.vehicle.sim import simulate, status_names

Z95 = 1.96  # two-sided 95 % normal quantile: the running mean's confidence band


def run_point(spec: dict, out: Path | None) -> dict:
    """Statistics of one run (kinds.KINDS['ensemble']): for each signal and statistic the
    largest over the wheels (Y, Q, Y/Q) or of the carbody (lateral acceleration)."""
    p = spec["run"]
    m, d = build_point(spec, p["speed_m_s"])
    if p["disturb_mm"]:
        disturb(m, d, p["disturb_mm"] * 1e-3)
    r = simulate(m, d, p["duration_s"], record_dt=p["record_dt_s"])
    if r.status & F.STATUS_NAN:  # statistics of a blown-up run mean nothing
        raise RuntimeError(f"the run went NaN at t = {r.t[-1]:.2f} s")
    keep = r.t >= p["skip_s"]
    if keep.sum() < 10:
        raise ValueError(f"run.skip_s {p['skip_s']} leaves {keep.sum()} samples")
    sig = {"Y_N": r.y[keep], "Q_N": r.q[keep], "YQ": r.yq[keep], "ay_m_s2": r.cb_ay[keep, None]}
    res = {}
    for name, x in sig.items():
        per = [_stats(x[:, k]) for k in range(x.shape[1])]
        for st in STATS:
            res[f"{name}_{st}"] = max(s[st] for s in per)
    res["ws_y_q99_85_abs_mm"] = _stats(r.ws_y[keep, 0])["q99_85_abs"] * 1e3
    res["sim_status"] = ",".join(status_names(r.status)) or "ok"
    if out is not None and p["record_mcap"]:
        res["mcap"] = str(write_mcap(out / "run.mcap", m, r, spec))
    if out is not None and p["artefacts"]:
        fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
        ax[0].plot(r.s, r.ws_y[:, 0] * 1e3, lw=0.6)
        ax[0].set(ylabel="wheelset 1 y (mm)", title=f"point {spec['index']}")
        ax[1].plot(r.s, r.yq, lw=0.5)
        ax[1].set(xlabel="arc length (m)", ylabel="Y/Q per wheel")
        for a in ax:
            a.grid(True)
        res["plot"] = str(save(fig, out / "run.png"))
    return res


def ensemble_key(study: Study) -> str:
    """The key the ensemble runs over: the report's x, else the first with 'seed' in it,
    else the first key."""
    if study.cfg.report.x:
        return study.cfg.report.x
    return next((k for k in study.keys if "seed" in k), study.keys[0])


def groups(study: Study, rows: list[dict]) -> dict[str, list[dict]]:
    """Successful rows by the values of every key but the ensemble's, in point order."""
    ek = ensemble_key(study)
    others = [k for k in study.keys if k != ek
              and len({str(p.changes.get(k)) for p in study.points}) > 1]
    out: dict[str, list[dict]] = {}
    for r in rows:
        if r["status"] == "ok":
            name = ", ".join(f"{k}={r.get(k)}" for k in others) or "all"
            out.setdefault(name, []).append(r)
    return out


def running(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Running mean and 95 % half-width (Z95 s / sqrt(n), s the sample std) for n = 1.."""
    n = np.arange(1, len(x) + 1)
    mean = np.cumsum(x) / n
    var = np.array([x[:k].var(ddof=1) if k > 1 else np.nan for k in n])
    return mean, Z95 * np.sqrt(var / n)


def ensemble_stats(study: Study, rows: list[dict]) -> list[dict]:
    """Per group and metric: n, mean, std, 5/50/95 % quantiles, the running mean's 95 %
    half-width relative to the mean, and its change over the second half of the ensemble."""
    out = []
    metrics = [m for m in KINDS["ensemble"].metrics if m != "sim_status"]
    for g, rs in groups(study, rows).items():
        for m in metrics:
            x = np.array([r[m] for r in rs if isinstance(r.get(m), int | float)], float)
            x = x[np.isfinite(x)]
            if not len(x):
                continue
            mean, half = running(x)
            mid = mean[len(x) // 2 - 1] if len(x) >= 2 else np.nan
            scale = abs(mean[-1]) if mean[-1] else 1.0
            out.append({"group": g, "metric": m, "n": len(x), "mean": float(x.mean()),
                        "std": float(x.std(ddof=1)) if len(x) > 1 else math.nan,
                        "q05": float(np.quantile(x, 0.05)), "q50": float(np.median(x)),
                        "q95": float(np.quantile(x, 0.95)),
                        "ci95_rel": float(half[-1] / scale),
                        "second_half_change_rel": float(abs(mean[-1] - mid) / scale)})
    return out


def convergence_plot(study: Study, rows: list[dict], path: Path, metric: str) -> Path:
    """Running mean of the metric against ensemble size with its 95 % band, per group."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for g, rs in groups(study, rows).items():
        x = np.array([r[metric] for r in rs], float)
        mean, half = running(x)
        n = np.arange(1, len(x) + 1)
        (line,) = ax.plot(n, mean, "o-", ms=3, label=g)
        ax.fill_between(n, mean - half, mean + half, color=line.get_color(), alpha=0.2)
    ax.set(xlabel="ensemble size", ylabel=f"running mean of {metric}",
           title=f"{study.cfg.name}: convergence (95 % band)")
    ax.grid(True)
    ax.legend(fontsize=8)
    return save(fig, path)
