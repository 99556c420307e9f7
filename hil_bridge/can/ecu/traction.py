"""Reference traction (anti-spin / anti-slide) controller: pure logic, no I/O.

Traction (demand >= 0): wheels spin faster than the vehicle, so the reference is the slowest
axle, allowed to rise at most ``ref_accel_limit_mps2`` (so that all axles spinning together is
still seen): ``ref_lo = min(slowest, ref_lo_prev + ref_accel_limit * dt)``. Electric braking
(demand < 0): mirror image, reference = fastest axle falling at most ``ref_decel_limit_mps2``.

Per axle, slip velocity ``s = v - ref_lo`` (traction) or ``ref_hi - v`` (braking). While
``s > creep_limit_mps`` the torque cap ramps down from the torque applied now at
``ramp_down_nm_s`` (to 0 at most); otherwise it ramps up at ``ramp_up_nm_s`` up to
``torque_max_nm``. Output = sign(demand) * min(|demand|, cap). Unknown (NaN) speed -> 0 N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TractionParams:
    """Creep limit in m/s, reference rate limits in m/s^2, torque ramps in N m/s."""

    # 1 km/h: conservative end of the creep range where adhesion still rises on most rails
    creep_limit_mps: float = 1.0 / 3.6
    # Above the ~1.0-1.3 m/s^2 that multiple units / metros can accelerate or ED-brake at
    ref_accel_limit_mps2: float = 1.5
    ref_decel_limit_mps2: float = 1.5
    # Full 20 kN m removed in 0.5 s, restored in 2.5 s (fast cut, gentle re-application)
    ramp_down_nm_s: float = 40000.0
    ramp_up_nm_s: float = 8000.0
    torque_max_nm: float = 20000.0


class TractionController:
    """Per-axle torque requests (N m) from driver demand and axle speeds."""

    def __init__(self, n_axles: int = 4, params: TractionParams | None = None):
        self.n = int(n_axles)
        self.p = params or TractionParams()
        self.reset()

    def reset(self) -> None:
        self.ref_lo_mps: float | None = None
        self.ref_hi_mps: float | None = None
        self.cap_nm = np.full(self.n, self.p.torque_max_nm)
        self.out_nm = np.zeros(self.n)

    def update(self, torque_demand_nm, axle_speeds_mps, dt_s: float) -> np.ndarray:
        """``torque_demand_nm``: (n,) N m (0 on unmotored axles); ``axle_speeds_mps``: (n,) m/s;
        ``dt_s``: s. Returns torque requests, (n,) N m."""
        p, n = self.p, self.n
        d = np.clip(np.asarray(torque_demand_nm, float).reshape(n), -p.torque_max_nm,
                    p.torque_max_nm)
        v = np.asarray(axle_speeds_mps, float).reshape(n)
        ok = np.isfinite(v) & np.isfinite(d)
        if not ok.any():
            self.reset()
            return self.out_nm.copy()
        lo, hi = float(v[ok].min()), float(v[ok].max())
        self.ref_lo_mps = lo if self.ref_lo_mps is None else min(
            lo, self.ref_lo_mps + p.ref_accel_limit_mps2 * dt_s)
        self.ref_hi_mps = hi if self.ref_hi_mps is None else max(
            hi, self.ref_hi_mps - p.ref_decel_limit_mps2 * dt_s)
        slip = np.where(d >= 0, v - self.ref_lo_mps, self.ref_hi_mps - v)
        slipping = ok & (slip > p.creep_limit_mps)
        down = np.maximum(np.minimum(self.cap_nm, np.abs(self.out_nm)) - p.ramp_down_nm_s * dt_s,
                          0.0)
        up = np.minimum(self.cap_nm + p.ramp_up_nm_s * dt_s, p.torque_max_nm)
        self.cap_nm = np.where(ok, np.where(slipping, down, up), 0.0)
        self.out_nm = np.where(ok, np.sign(d) * np.minimum(np.abs(d), self.cap_nm), 0.0)
        return self.out_nm.copy()
