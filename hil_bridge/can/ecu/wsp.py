"""Reference wheel slide protection (WSP) controller: pure logic, no I/O.

Representative of the classic slip + deceleration scheme that EN 15595 (railway braking, WSP)
tests; the thresholds below are plausible defaults, not values of any certified product.

Reference speed: follows the fastest axle upward at once, downward at most
``ref_decel_limit_mps2``: ``ref = max(fastest, ref_prev - ref_decel_limit * dt)``, so when all
axles slide together the reference keeps decaying at a rate the vehicle can actually brake at
and the slip becomes visible. Per axle: ``slip = (ref - v) / ref``, its rate, and the
deceleration ``-dv/dt``, both through a first-order low-pass (``decel_filter_tau_s``). Rules,
first match wins:

- ref < ``min_ref_mps``: no action (standstill, slip undefined);
- vent-time lockout active: none;
- vent if the axle slips and is not yet recovering: slip > ``slip_vent`` with the slip rate
  above ``-slip_rate_recover``, or slip > ``slip_hold`` and still rising; or decel >
  ``decel_vent_mps2``; or the axle is being probed (below);
- slip > ``slip_hold`` or decel > ``decel_hold_mps2``: hold;
- otherwise none (normal brake application).

Venting until the axle recovers, rather than until its slip is back under a threshold, brings
the pressure below the adhesion limit at once; holding at a pressure still above it lets the
axle slide on.

Reference recovery: when every axle slides together the fastest one is no measure of the
vehicle's speed, and a controller that keeps the axles at the (extrapolated) reference keeps
them all sliding. After the reference has been extrapolated for ``probe_after_s`` the fastest
axle is vented until it has spun up to the vehicle's speed (it sets the reference and no longer
accelerates); the reference then follows it back up and the others' slip shows.

Lockout: an axle vented continuously for more than ``max_vent_s`` goes back to none and may not
vent again until its slip falls below ``slip_hold`` (EN 15595 requires that WSP cannot release
the brake indefinitely: a stuck-slide or a sensor fault must not cost the whole brake force).
Axles with a non-finite speed (missing / stale) get none and do not enter the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VALVE_NONE, VALVE_HOLD, VALVE_VENT = 0, 1, 2


@dataclass(frozen=True)
class WspParams:
    """WSP thresholds. Slips are fractions of the reference speed; rates in m/s^2."""

    slip_hold: float = 0.08
    slip_vent: float = 0.15
    # Above any service/emergency deceleration (~1.2 m/s^2 without track brake), so a true
    # vehicle deceleration never trips them; a starting slide decelerates the axle much faster.
    decel_hold_mps2: float = 2.5
    decel_vent_mps2: float = 4.0
    # g * mu for mu ~ 0.15 (dry-ish rail): adhesion-limited braking cannot exceed this, so a
    # reference falling faster than this means all axles slide. Raise with magnetic track brake.
    ref_decel_limit_mps2: float = 1.5
    # Derivative filter: with 10 ms samples and 0.01 km/h quantisation the raw derivative has
    # ~0.3 m/s^2 steps; 30 ms keeps the reaction within ~3 cycles.
    decel_filter_tau_s: float = 0.03
    # Slip rate (1/s) below which a slipping axle counts as recovering: hold instead of vent.
    slip_rate_recover: float = 0.2
    # Reference recovery: after the reference has been extrapolated (every axle below it) this
    # long, the fastest axle is vented until it has spun up to the vehicle's speed.
    probe_after_s: float = 1.0
    max_vent_s: float = 3.0
    min_ref_mps: float = 0.5


class WspController:
    """Per-axle valve commands (0 none / 1 hold / 2 vent) from axle speeds in m/s."""

    def __init__(self, n_axles: int = 4, params: WspParams | None = None):
        self.n = int(n_axles)
        self.p = params or WspParams()
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.ref_mps: float | None = None
        self.decel_mps2 = np.zeros(n)
        self.slip = np.zeros(n)
        self.slip_rate = np.zeros(n)
        self.vent_s = np.zeros(n)
        self.locked = np.zeros(n, bool)
        self.extrap_s = 0.0
        self.probe = -1
        self._v_prev: np.ndarray | None = None

    def update(self, axle_speeds_mps, dt_s: float) -> np.ndarray:
        """One control step. ``axle_speeds_mps``: shape (n_axles,), m/s (NaN = unknown);
        ``dt_s``: time since the previous step, s. Returns int8 valve commands, shape (n,)."""
        p, n = self.p, self.n
        v = np.asarray(axle_speeds_mps, dtype=float).reshape(n)
        ok = np.isfinite(v)
        cmd = np.full(n, VALVE_NONE, np.int8)
        if not ok.any():
            self.reset()
            return cmd
        fastest = float(v[ok].max())
        if self.ref_mps is None:
            self.ref_mps = fastest
        else:
            self.ref_mps = max(fastest, self.ref_mps - p.ref_decel_limit_mps2 * dt_s)
        self.extrap_s = self.extrap_s + dt_s if fastest < self.ref_mps else 0.0
        # Filtered deceleration (positive when slowing down), 0 where unknown
        a = dt_s / (p.decel_filter_tau_s + dt_s)  # low-pass weight of this sample
        if self._v_prev is not None and dt_s > 0:
            raw = (self._v_prev - v) / dt_s
            good = ok & np.isfinite(self._v_prev)
            self.decel_mps2 = np.where(good, self.decel_mps2 + a * (raw - self.decel_mps2), 0.0)
        self._v_prev = v.copy()
        ref = self.ref_mps
        if ref < p.min_ref_mps:
            self.slip[:] = 0.0
            self.vent_s[:] = 0.0
            self.locked[:] = False
            return cmd
        slip = np.where(ok, (ref - v) / ref, 0.0)
        if dt_s > 0:
            self.slip_rate += a * ((slip - self.slip) / dt_s - self.slip_rate)
        self.slip = slip
        s, d, r = slip, self.decel_mps2, self.slip_rate
        # vent while slipping and not yet recovering (the axle's slip still rising)
        slipping = ((s > p.slip_vent) & (r > -p.slip_rate_recover)) | ((s > p.slip_hold) & (r > 0))
        vent = ok & (slipping | (d > p.decel_vent_mps2))
        hold = ok & ((s > p.slip_hold) | (d > p.decel_hold_mps2))
        self._probe(v, ok, ref, vent)
        # Lockout: cleared once the axle has recovered (slip below the hold threshold)
        self.locked &= ok & ~(s < p.slip_hold)
        self.vent_s = np.where(vent & ~self.locked, self.vent_s + dt_s, 0.0)
        expired = self.vent_s > p.max_vent_s
        self.locked |= expired
        self.vent_s[expired] = 0.0
        cmd[hold] = VALVE_HOLD
        cmd[vent] = VALVE_VENT
        cmd[self.locked] = VALVE_NONE
        return cmd

    def _probe(self, v, ok, ref: float, vent) -> None:
        """Reference recovery: start, continue (vent[k] set) or end the probe of one axle."""
        p, k = self.p, self.probe
        if k < 0 and self.extrap_s > p.probe_after_s:
            k = self.probe = int(np.nanargmax(np.where(ok, v, -np.inf)))
        if k < 0:
            return
        # spun up: it sets the reference and no longer accelerates
        spun_up = v[k] >= ref and self.decel_mps2[k] > 0.0
        if not ok[k] or spun_up or self.locked[k]:
            self.probe, self.extrap_s = -1, 0.0
        else:
            vent[k] = True
