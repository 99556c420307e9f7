"""WSP campaigns (EN 15595-style): a braking run closed with the reference WSP offline
(``studies.wsp_offline``) into a low-adhesion zone, against the same demand on dry rail
and against an ideal use of the available adhesion.

Ideal: the vehicle decelerates as the dry run does at each speed (the brake's fill
included), but never more than mu g where the reference point is in the zone, mu the
zone's initial friction (vehicle mu0 times run.adh_mu_low); the recovery of the friction
with dissipated energy (run.adh_e_rec_j) is not counted, so with recovery a WSP can stop
shorter than this "ideal". Air-use proxy: vent onsets over all axles (each vented
cylinder is refilled from the reservoir afterwards).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.figures import plt, save
from simrt.studies.model import build_point, vehicle_of
from simrt.studies.wsp_offline import WspRun, run_wsp
from simrt.vehicle.braking import axle_stats

G = 9.81
NO_RECOVERY_J = 1e15  # recovery energy (J) that never recovers within a stop
STOP_M_S = 0.3  # run_wsp's stop: slower than this (m/s)


def _run(spec: dict, zones: list, adhesion: dict) -> tuple[WspRun, float]:
    """One closed-loop braking run; (run, start arc length of the reference, m)."""
    p = spec["run"]
    m, d = build_point(spec, p["speed_kmh"] / 3.6, speed_mode="state", law=adhesion,
                       zones=zones, veh=vehicle_of(spec))
    s0 = float(m.state(d)[0])
    m.layout.view(d, "in_global")[0, F.GI_BRAKE_DEMAND] = p["brake_bar"] * 1e5
    return run_wsp(m, d, p["duration_s"], wsp=p["wsp"], cycle_s=p["cycle_s"],
                   stop_below_m_s=STOP_M_S), s0


def ideal_distance(dry: WspRun, v0: float, s0: float, zone: tuple[float, float],
                   mu_zone: float, ds: float = 0.05) -> float:
    """Stopping distance (m) from v0 (m/s) decelerating as the dry run at each speed, at
    most mu_zone g in the zone (from_m, to_m) of the reference's arc length (start s0)."""
    t, v = dry.t, dry.v
    a = -np.gradient(v, t)
    k = max(1, int(round(0.1 / dry.cycle_s)))  # 0.1 s moving average
    a = np.convolve(a, np.ones(k) / k, mode="same")
    order = np.argsort(v)
    vs, acc = v[order], np.maximum(a[order], 1e-3)
    s, v2 = s0, v0 * v0
    while v2 > STOP_M_S ** 2:
        dec = float(np.interp(np.sqrt(v2), vs, acc))
        if zone[0] <= s <= zone[1]:
            dec = min(dec, mu_zone * G)
        v2 -= 2 * dec * ds
        s += ds
    return s - s0


def _axles(r: WspRun) -> list[dict]:
    return axle_stats(r.slip, r.wsp, r.cycle_s)


def run_point(spec: dict, out: Path | None) -> dict:
    """Metrics of one case (kinds.KINDS['wsp']); its plot under out."""
    p = spec["run"]
    zone = (p["zone_from_m"], p["zone_from_m"] + p["zone_length_m"])
    # the core reads adh_e_rec_j <= 0 as "no degraded zone": no recovery is a huge energy
    adhesion = {"adh_mu_low": p["adh_mu_low"], "adh_e_rec_j": p["adh_e_rec_j"] or NO_RECOVERY_J}
    r, s0 = _run(spec, [{"from_m": zone[0], "to_m": zone[1]}], adhesion)
    dry, _ = _run(spec, [], {})
    mu0 = vehicle_of(spec).cfg.contact.mu0
    dist, dist_dry = float(r.s[-1] - s0), float(dry.s[-1] - s0)
    ideal = ideal_distance(dry, p["speed_kmh"] / 3.6, s0, zone, mu0 * p["adh_mu_low"])
    ax = _axles(r)
    vents = int(sum(((r.wsp[1:, k] == 2) & (r.wsp[:-1, k] != 2)).sum()
                    + (r.wsp[0, k] == 2) for k in range(r.wsp.shape[1])))
    res = {"stopping_distance_m": dist, "dry_stopping_distance_m": dist_dry,
           "extension_vs_dry_pct": 100 * (dist / dist_dry - 1),
           "ideal_stopping_distance_m": ideal,
           "extension_vs_ideal_pct": 100 * (dist / ideal - 1),
           "slide_time_s": max(a["slide_time_s"] for a in ax),
           "max_slip": max(a["max_slip"] for a in ax),
           "vent_time_s": sum(a["vent_time_s"] for a in ax),
           "hold_time_s": sum(a["hold_time_s"] for a in ax),
           "air_use_proxy": vents, "stopped": bool(r.v[-1] < STOP_M_S)}
    if out is not None and p["artefacts"]:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        a1.plot(r.s - s0, r.v * 3.6, label="WSP, zone")
        a1.plot(dry.s - s0, dry.v * 3.6, "--", label="dry rail")
        for a in (a1, a2):
            a.axvspan(zone[0] - s0, zone[1] - s0, color="orange", alpha=0.2)
            a.grid(True)
        a1.set(ylabel="speed (km/h)", title=f"case {spec['index']}: stop {dist:.0f} m "
               f"(dry {dist_dry:.0f} m, ideal {ideal:.0f} m)")
        a1.legend()
        a2.plot(r.s - s0, r.slip, lw=0.7)
        a2.set(xlabel="distance from the start (m)", ylabel="slip per axle (-)")
        res["plot"] = str(save(fig, out / "braking.png"))
    return res
