"""The braking (WSP) run's summary and plot, from its recording.

Sliding: an axle slides while its slip (1 - omega r0 / V) exceeds SLIDE_SLIP; EN 15595
assesses WSP by the slide it allows and the distance it costs, so the summary gives per
axle the largest slip, the time spent sliding and the time vented, and the stopping
distance from the brake application (the run's start) to standstill.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simrt.figures import plt, save
from simrt.record.reader import read
from simrt.vehicle.braking import SLIDE_SLIP, axle_stats


def trace(path) -> dict[str, np.ndarray]:
    """The /simrt/state signals of a recording as arrays (name -> values over time)."""
    rows = [m["values"] | {"step": m["step"]} for m in read(path).topic("/simrt/state")]
    if not rows:
        raise ValueError(f"{path}: /simrt/state: no messages")
    return {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}


def _axles(tr: dict) -> int:
    return sum(1 for k in tr if k.startswith("slip["))


def summarise(path, daemon: dict) -> dict:
    """The run summary (``--json-summary``) from the recording and the daemon's summary."""
    tr = trace(path)
    dt = float(np.median(np.diff(tr["t"]))) if len(tr["t"]) > 1 else 0.0
    n = _axles(tr)
    axles = axle_stats(np.column_stack([tr[f"slip[{k}]"] for k in range(n)]),
                       np.column_stack([tr[f"wsp[{k}]"] for k in range(n)]), dt)
    can = daemon.get("bridges", {}).get("can_bridge", {})
    rt = daemon.get("rt", {})
    return {"stopping_distance_m": float(tr["s"][-1] - tr["s"][0]),
            "stop_time_s": float(tr["t"][-1]), "final_speed_m_s": float(tr["v"][-1]),
            "status": int(rt.get("status", 0)),
            "exit_code": daemon.get("exit_code"), "reason": daemon.get("reason"),
            "axles": axles,
            "can": {"rx_ok": can.get("rx_ok"), "rx_rejected": can.get("rx_rejected", {}),
                    "tx": can.get("tx"), "stale_events": can.get("stale_events")},
            "rt": {k: rt.get(k) for k in ("lateness_us", "compute_us", "overruns",
                                          "missed_periods", "degraded", "worker_losses",
                                          "rejoined", "lost_workers", "layout")},
            "foxglove": daemon.get("foxglove"),
            "mcap": str(path), "slide_slip": SLIDE_SLIP}


def plot(path, out_png) -> Path:
    """Speeds (vehicle and axles), slip and valve states, brake pressure over time."""
    tr = trace(path)
    n = _axles(tr)
    fig, ax = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    t = tr["t"]
    ax[0].plot(t, tr["v"] * 3.6, "k", lw=1.5, label="vehicle")
    for k in range(n):
        ax[0].plot(t, tr[f"axle_speed[{k}]"] * 3.6, lw=0.8, label=f"axle {k + 1}")
        ax[1].plot(t, tr[f"slip[{k}]"], lw=0.8, label=f"axle {k + 1}")
        ax[2].step(t, tr[f"wsp[{k}]"] + 0.05 * k, where="post", lw=0.8, label=f"axle {k + 1}")
        ax[3].plot(t, tr[f"pressure[{k}]"] / 1e5, lw=0.8, label=f"axle {k + 1}")
    ax[1].axhline(SLIDE_SLIP, color="r", ls=":", lw=0.8)
    ax[0].set(ylabel="speed (km/h)", title="vehicle and axle speeds")
    ax[1].set(ylabel="slip (-)", title="axle slip (1 - omega r0 / V)")
    ax[2].set(ylabel="valve", yticks=[0, 1, 2], yticklabels=["apply", "hold", "vent"],
              title="WSP valve command per axle")
    ax[3].set(ylabel="pressure (bar)", xlabel="time (s)", title="brake cylinder pressure")
    for a in ax:
        a.grid(True)
        a.legend(fontsize=7, ncol=5)
    return save(fig, out_png)
