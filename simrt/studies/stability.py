"""Stability maps: the nonlinear critical speed (``simrt validate``'s ramp-down method) of
one grid point, and the hunting frequency of its limit cycle at the start speed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.figures import plt, save
from simrt.studies.artefacts import write_mcap
from simrt.studies.model import build_point
from simrt.validate.dynamics import ramp_down
from simrt.vehicle.model import disturb
from simrt.vehicle.sim import status_names


def cycle_hz(t: np.ndarray, y: np.ndarray) -> float:
    """Mean frequency (Hz) of y's upward zero crossings (NaN with fewer than two)."""
    k = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if len(k) < 2:
        return float("nan")
    tc = t[k] + (t[k + 1] - t[k]) * (-y[k]) / (y[k + 1] - y[k])
    return float((len(tc) - 1) / (tc[-1] - tc[0]))


def run_point(spec: dict, out: Path | None) -> dict:
    """Metrics of one point (see kinds.KINDS['stability_map']); a plot under out."""
    p = spec["run"]
    m, d = build_point(spec, p["v_start_m_s"])
    disturb(m, d, p["disturb_mm"] * 1e-3)
    rd = ramp_down(m, d, p["v_start_m_s"], p["v_end_m_s"], p["decel_m_s2"], p["hold_s"],
                   record_dt=p["record_dt_s"], window_s=p["window_s"], fall=p["fall"])
    r = rd.r
    held = (r.t > 1.0) & (r.t < p["hold_s"])
    if r.status & F.STATUS_NAN:
        raise RuntimeError(f"the run went NaN at t = {r.t[-1]:.2f} s")
    # where the envelope never fell: stable already at the start, or hunting at the end
    bound = "found"
    if not math.isfinite(rd.vc):
        bound = "below_end"
    elif r.t[np.argmin(np.abs(r.v - rd.vc))] <= p["hold_s"] + 2 * p["window_s"]:
        bound = "above_start"  # decayed from the start: no limit cycle at v_start
    res = {"critical_speed_m_s": rd.vc if bound == "found" else float("nan"),
           "limit_cycle_amp_mm": rd.cycle_mm,
           "hunting_hz": cycle_hz(r.t[held], r.ws_y[held, 0]),
           "bound": bound, "sim_status": ",".join(status_names(r.status)) or "ok"}
    if out is not None and p["record_mcap"]:
        res["mcap"] = str(write_mcap(out / "run.mcap", m, r, spec))
    if out is not None and p["artefacts"]:
        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(r.v, rd.y_mm, lw=0.5, label="leading wheelset |y|")
        ax.plot(r.v, rd.env_mm, label=f"{p['window_s']:g} s envelope")
        if bound == "found":
            ax.axvline(rd.vc, color="k", ls="--", label=f"critical {rd.vc:.2f} m/s")
        ax.invert_xaxis()
        ax.set(xlabel="speed (m/s, ramping down)", ylabel="lateral displacement (mm)",
               title=f"point {spec['index']}")
        ax.grid(True)
        ax.legend()
        res["plot"] = str(save(fig, out / "ramp.png"))
    return res
