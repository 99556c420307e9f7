"""Contact forces of one patch and of one wheel (numba): Hertz, creepages, law, power.

Kinematics in the wheel's side-local frame: the wheel origin moves with velocity v_o
(m/s) relative to the rail and the wheel turns with angular velocity w (rad/s, a
pseudo-vector: for a right wheel use its mirror image, see ``simrt.core.geometry``).
"""

import math

import numpy as np
from numba import njit

from simrt.core import fields as F
from simrt.core.adhesion import friction
from simrt.core.creep import NAN_INPUT, creepages, tangential


@njit(cache=True, inline="always")
def normal_force(k_h, pen, pen_rate, damping):
    """N = k_h pen^1.5 + damping * pen_rate for pen > 0 (seed 000), never negative (N)."""
    if pen <= 0.0:
        return 0.0
    return max(0.0, k_h * pen * math.sqrt(pen) + damping * pen_rate)


@njit(cache=True, inline="always")
def patch(patch_row, pose, v_o, w, v_roll, prm, table, energy, degraded_zone, out):
    """Forces of one patch into out (N_FORCE); returns its status flags.

    patch_row: a geometry patch (N_PATCH); pose: the wheel's side-local pose (N_POSE);
    v_o, w: velocity of the wheel origin and angular velocity of the wheel, relative to the
    rail (side-local, 3 each); v_roll: rolling speed (m/s); prm: LAW_FIELDS; table:
    friction table (2, n) (n may be 0); energy: the wheel's dissipated energy (J) for the
    degraded-adhesion model; degraded_zone: whether the patch is in such a zone.
    """
    for k in range(F.N_FORCE):
        out[k] = 0.0
    pen = patch_row[F.P_PEN]
    if not math.isfinite(pen) or pen <= 0.0:
        out[F.C_STATUS] = NAN_INPUT if not math.isfinite(pen) else 0.0
        return int(out[F.C_STATUS])
    ang = patch_row[F.P_ANGLE]
    xi, eta, phi, pen_rate, slip_x, slip_y = at_point(
        patch_row[F.P_X], patch_row[F.P_Y_RAIL] - pose[F.Q_Y],
        patch_row[F.P_Z_WHEEL] - pose[F.Q_Z], ang, v_o, w, v_roll, prm[F.L_V_REG])
    # Hertz from the patch's unit-load ellipse: N = E* (pen / d1)^1.5, a = a1 (N / E*)^(1/3)
    e_star = prm[F.L_E_STAR]
    d1 = patch_row[F.P_HZ_D]
    n = normal_force(e_star / (d1 * math.sqrt(d1)), pen, pen_rate, prm[F.L_DAMPING])
    s13 = np.cbrt(n / e_star)
    a, b = patch_row[F.P_HZ_A] * s13, patch_row[F.P_HZ_B] * s13
    slip = math.sqrt(slip_x * slip_x + slip_y * slip_y)  # (libm hypot: 4x the time)
    mu = friction(slip, prm, table, energy, degraded_zone)
    status = 0
    fx = fy = mz = 0.0
    if n > 0.0:
        fx, fy, mz, status = tangential(
            int(prm[F.L_LAW]), a, b, xi, eta, phi, n, mu, prm[F.L_G_MOD], prm[F.L_NU],
            int(prm[F.L_FASTSIM_NX]), int(prm[F.L_FASTSIM_NY]), prm[F.L_POLACH_KA],
            prm[F.L_POLACH_KS])
    write(out, ang, w, n, fx, fy, mz, xi, eta, phi, a, b,
          3.0 * n / (2.0 * math.pi * a * b) if n > 0.0 else 0.0, mu, slip, slip_x, slip_y,
          status)
    return status


@njit(cache=True, inline="always")
def at_point(rx, ry, rz, ang, v_o, w, v_roll, v_reg):
    """Kinematics at the wheel's (undeformed) surface point r (m, relative to its origin)
    with contact angle ang: (xi, eta, phi, approach rate (m/s), slip velocity along x and
    across in the contact plane (m/s))."""
    vx = v_o[0] + w[1] * rz - w[2] * ry
    vy = v_o[1] + w[2] * rx - w[0] * rz
    vz = v_o[2] + w[0] * ry - w[1] * rx
    xi, eta, phi = creepages(vx, vy, vz, w[0], w[1], w[2], ang, v_roll, v_reg)
    # normal: approach rate is the velocity of the wheel point into the rail (-v . n)
    pen_rate = -(-vy * math.sin(ang) + vz * math.cos(ang))
    return xi, eta, phi, pen_rate, vx, vy * math.cos(ang) + vz * math.sin(ang)


@njit(cache=True, inline="always")
def write(out, ang, w, n, fx, fy, mz, xi, eta, phi, a, b, pmax, mu, slip, slip_x, slip_y,
          status):
    """A patch's FORCE_FIELDS row, its frictional power and T-gamma from the values."""
    spin_w = -w[1] * math.sin(ang) + w[2] * math.cos(ang)
    out[F.C_FN] = n
    out[F.C_FX] = fx
    out[F.C_FY] = fy
    out[F.C_MZ] = mz
    out[F.C_XI] = xi
    out[F.C_ETA] = eta
    out[F.C_PHI] = phi
    out[F.C_A] = a
    out[F.C_B] = b
    out[F.C_PMAX] = pmax
    out[F.C_MU] = mu
    out[F.C_SLIP] = slip
    out[F.C_POWER] = -(fx * slip_x + fy * slip_y + mz * spin_w)
    out[F.C_TGAMMA] = -(fx * xi + fy * eta)
    out[F.C_STATUS] = status


@njit(cache=True, inline="always")
def wheel_force(side, pose, patches, forces, npatch, out):
    """Total force and moment of a wheel's patches in the ISO track frame into out (6).

    out[0:3]: force (N) on the wheel; out[3:6]: moment (N m) about the wheel origin.
    side: +1 left, -1 right (the side-local frame of a right wheel is mirrored).
    """
    for k in range(6):
        out[k] = 0.0
    for p in range(npatch):
        ang = patches[p, F.P_ANGLE]
        c, s = math.cos(ang), math.sin(ang)
        fn, fx, fy, mz = (forces[p, F.C_FN], forces[p, F.C_FX], forces[p, F.C_FY],
                          forces[p, F.C_MZ])
        # side-local: n = (0, -s, c), t_y = (0, c, s)
        gx, gy, gz = fx, fy * c - fn * s, fy * s + fn * c
        mx, my, mzz = 0.0, -mz * s, mz * c
        rx = patches[p, F.P_X]
        ry = patches[p, F.P_Y_RAIL] - pose[F.Q_Y]
        rz = patches[p, F.P_Z_RAIL] - pose[F.Q_Z]
        mx += ry * gz - rz * gy
        my += rz * gx - rx * gz
        mzz += rx * gy - ry * gx
        # to the track frame: y flips for a right wheel; moments are pseudo-vectors
        out[0] += gx
        out[1] += side * gy
        out[2] += gz
        out[3] += side * mx
        out[4] += my
        out[5] += side * mzz
    return out
