"""A wheelset placed on a track: profiles, placement, contact search per wheel.

Placement follows the standards: the track gauge is measured ``gauge_height`` (14 mm)
below the top of rail between the gauge faces; rails are laid with an inclination; the
wheels' flange backs are ``flange_back_distance`` apart; the nominal rolling circle (radius
r0) lies 70 mm from the flange back, at ``flange_back_pos + 70 mm`` in wheel-profile
coordinates.

Frames: track frame ISO 8855 (x forward, y left, z up, origin on the centreline at the
top-of-rail plane). Each wheel's kernel frame is side-local (y toward that wheel's field
side); ``side`` is +1 for the left wheel and -1 for the right one.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from simrt.core import fields as F
from simrt.core import geometry as G
from simrt.core import strips as S
from simrt.wheelrail.profile_files import Profile, RawProfile, incline, raw_from_points, resample

NOMINAL_CIRCLE = 0.070  # m from the flange back to the nominal rolling circle
LEFT, RIGHT = 1, -1


@dataclass(frozen=True)
class Side:
    """One wheel over one rail, placed (SI units)."""

    wheel: Profile  # radius offset h(eta), eta from the nominal rolling circle
    rail: Profile  # inclined rail, z up, in its file's lateral coordinates
    r0: float  # nominal rolling radius (m)
    b: float  # wheelset centre to the nominal rolling circle plane (m)
    y_rail0: float  # rail-profile origin: lateral distance from the track centre (m)
    z_rail0: float  # rail-profile origin height in the track frame (m)
    y_top: float  # rail-profile y of the rail's highest point (m)
    y_gauge: float  # rail-profile y of the gauge point (m)
    eta_shift: float  # wheel-file y of the nominal rolling circle (m)
    h_shift: float  # wheel-file z of the nominal rolling circle (m)

    def pair(self) -> F.Pair:
        """The wheel and rail profiles as the core's search reads them."""
        w, r = self.wheel, self.rail
        return F.Pair(w.y0, w.dy, w.data, self.r0, r.y0, r.dy, r.data)


def place_rail(raw: RawProfile, inclination: float, gauge: float, gauge_height: float,
               **resample_kw) -> tuple[Profile, float, float, float, float]:
    """Incline a rail, find top and gauge point, resample.

    Returns (profile, y_rail0, z_rail0, y_top, y_gauge) in m; the gauge point is the
    point of the gauge face (y below the top's y) ``gauge_height`` below the top.
    """
    inc = incline(raw, inclination)
    y, z = inc.y_mm * 1e-3, inc.z_mm * 1e-3
    itop = int(np.argmax(z))
    z_top, y_top = z[itop], y[itop]
    target = z_top - gauge_height
    below = np.nonzero(z[:itop] <= target)[0]
    if len(below) == 0:
        raise ValueError(f"{raw.source}: rail profile does not reach {gauge_height * 1e3:g} mm "
                         "below its top on the gauge side (y < top); cannot place the gauge")
    j = below[-1]
    y_g = y[j] + (target - z[j]) * (y[j + 1] - y[j]) / (z[j + 1] - z[j])
    prof = resample(inc, **resample_kw)
    return prof, gauge / 2 - y_g, -z_top, y_top, y_g


def place_wheel(raw: RawProfile, flange_back_pos: float,
                **resample_kw) -> tuple[Profile, float, float]:
    """Re-reference a wheel to its nominal rolling circle (eta = 0, h = 0), resample.

    flange_back_pos: flange-back position in the file's lateral coordinates (m).
    Returns (profile, eta_shift, h_shift): file y and z of the nominal circle (m).
    """
    shift_mm = (flange_back_pos + NOMINAL_CIRCLE) * 1e3
    if not raw.y_mm[0] <= shift_mm <= raw.y_mm[-1]:
        raise ValueError(f"{raw.source}: nominal rolling circle y = {shift_mm:g} mm (flange back "
                         f"{flange_back_pos * 1e3:g} mm + 70 mm) lies outside the profile")
    z0 = float(np.interp(shift_mm, raw.y_mm, raw.z_mm))
    ref = raw_from_points(raw.y_mm - shift_mm, raw.z_mm - z0, "wheel", raw.source)
    return resample(ref, **resample_kw), shift_mm * 1e-3, z0 * 1e-3


class WheelRail:
    """A wheelset (left and right wheel) over a pair of rails.

    All lengths in m. ``wheel_left`` / ``rail`` are RawProfiles in the internal convention;
    ``wheel_right`` and ``r0_right`` default to the left ones. The right rail is the mirror
    of the left (one rail profile for both).
    """

    def __init__(self, wheel_left: RawProfile, rail: RawProfile, r0: float,
                 gauge: float = 1.435, inclination: float = 1 / 40,
                 flange_back_distance: float = 1.360, flange_back_pos: float = -0.070,
                 wheel_right: RawProfile | None = None, r0_right: float | None = None,
                 gauge_height: float = 0.014, step_mm: float = 0.1, smooth_um: float = 1.0,
                 max_angle_deg: float = 80.0, prominence: float = 20e-6,
                 centroid: bool = True):
        kw = dict(step_mm=step_mm, smooth_um=smooth_um, max_angle_deg=max_angle_deg)
        rp, y_r0, z_r0, y_top, y_g = place_rail(rail, inclination, gauge, gauge_height, **kw)
        b = flange_back_distance / 2 + NOMINAL_CIRCLE
        sides = []
        for raw, rad in ((wheel_left, r0), (wheel_right or wheel_left, r0_right or r0)):
            wp, shift, hs = place_wheel(raw, flange_back_pos, **kw)
            sides.append(Side(wp, rp, rad, b, y_r0, z_r0, y_top, y_g, shift, hs))
        self.left, self.right = sides
        self.gauge, self.inclination, self.prominence = gauge, inclination, prominence
        self.centroid = centroid
        self.flange_back_distance = flange_back_distance
        self._pose = np.zeros(F.N_POSE)
        self._out = np.zeros((F.MAX_PATCHES, F.N_PATCH))
        self._work = np.zeros(G.work_size(max(s.wheel.n for s in sides)))
        self.strip_work = np.zeros(S.work_size())  # non-Hertzian strips (laws.wheel_forces)
        h = hashlib.sha256()
        for s in sides:
            h.update(s.wheel.sha256.encode() + s.rail.sha256.encode())
            h.update(np.array([s.r0, s.b, s.y_rail0, s.z_rail0]).tobytes())
        h.update(np.array([prominence]).tobytes())
        self.sha256 = h.hexdigest()

    def side(self, side: int) -> Side:
        return self.left if side == LEFT else self.right

    def pose(self, side: int, y_ws: float, z_ws: float, roll: float, yaw: float) -> np.ndarray:
        """Side-local pose (Q_* fields) of one wheel for a wheelset pose (track frame)."""
        s = self.side(side)
        p = np.zeros(F.N_POSE)
        G.wheel_pose(side, y_ws, z_ws, roll, yaw, s.b, s.y_rail0, s.z_rail0, p)
        return p

    def search(self, side: int, pose: np.ndarray, gap_max: float = 0.0,
               window: tuple[float, float] = (-1.0, 1.0)) -> np.ndarray:
        """Patches (n, N_PATCH) of one wheel at a side-local pose, flange first; window:
        the wheel range (m) to scan (``table.hint``), default all of it."""
        n = G.search(self.side(side).pair(), pose, gap_max, self.prominence, self.centroid,
                     self._work, self._out, *window)
        return self._out[:n].copy()

    def contact(self, side: int, y_ws: float, z_ws: float, roll: float, yaw: float,
                gap_max: float = 0.0) -> np.ndarray:
        """Patches of one wheel for a wheelset pose (track frame)."""
        return self.search(side, self.pose(side, y_ws, z_ws, roll, yaw), gap_max)

    def min_gap(self, side: int, y_ws: float, z_ws: float, roll: float, yaw: float) -> float:
        """Smallest vertical gap (m) of one wheel; negative when penetrating."""
        p = self.contact(side, y_ws, z_ws, roll, yaw, gap_max=1.0)
        return float(p[:, F.P_GAP].min()) if len(p) else 1.0

    def touch_height(self, side: int, y_ws: float, roll: float, yaw: float,
                     penetration: float = 0.0) -> float:
        """Wheelset height z_ws (m) at which this wheel's deepest vertical gap is -penetration.

        Exact in one step: a vertical translation changes every gap by the same amount.
        """
        s = self.side(side)
        z = s.r0 + s.b * abs(np.sin(roll)) + 0.01  # clear of the rail: gaps are exact
        return z - self.min_gap(side, y_ws, z, roll, yaw) - penetration

    def rigid(self, y_ws: float, yaw: float = 0.0) -> tuple[float, float]:
        """Rigid two-wheel contact: (roll, z_ws) with both wheels just touching their rails."""
        def f(roll):
            return (self.touch_height(LEFT, y_ws, roll, yaw)
                    - self.touch_height(RIGHT, y_ws, roll, yaw))
        roll = brentq(f, -0.05, 0.05, xtol=1e-12)
        return roll, self.touch_height(LEFT, y_ws, roll, yaw)

    def rigid_contact(self, y_ws: float, yaw: float = 0.0, tol: float = 1e-9):
        """Rigid contact at lateral displacement y_ws: roll, z and both wheels' patches.

        Patches within ``tol`` (m) of touching are returned (two-point contact shows as two).
        """
        roll, z = self.rigid(y_ws, yaw)
        pl = self.contact(LEFT, y_ws, z, roll, yaw, gap_max=tol)
        pr = self.contact(RIGHT, y_ws, z, roll, yaw, gap_max=tol)
        return roll, z, pl, pr

