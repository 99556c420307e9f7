"""Creep-stiff modes at low speed (numba): a wheelset's motion on its creep forces bounded
to what the fixed step resolves.

The creep forces act on a wheelset's slip velocities as a damper of rate D ~ G c^2 C11 / V
(N s/m), growing as 1/V. Below about 10 m/s at dt 0.5 ms the fastest of these modes (the
spin, then yaw, lateral and roll) leave the explicit method's stability region (h lambda
beyond -2.785 for RK4) and chatter step to step, bounded only by the creep saturation.

Per wheelset, at each step's first stage: D = sum over its patches of the creep tangents
d_x g_x g_x^T + d_y g_t g_t^T (g: the patch's longitudinal or lateral slip direction as a
row over the N velocities the creep acts on, the wheelset's six and the lateral track
mass's under it; d: Kalker's linear slope over V', reduced by sqrt(1 - |F| / mu N) toward
saturation), and its modes are those of M^-1/2 D M^-1/2 (mass-weighted; Jacobi). In every
stage of that step, the share of the accelerations (relative to rolling: the spin less
vdot / r0) that lies on a mode with z = h lambda above Z0 is scaled by sat(z) / z, so that
the mode's h lambda_eff stays below Z_MAX, inside RK4's and DOPRI5's regions. Steady
states, and steady rolling at a constant deceleration, are unchanged; only transients
faster than about two steps are slowed to that. A wheelset whose modes are all below Z0 is
left as it was, bit for bit (the contact law's ``low_speed = "explicit"`` turns the bound
off everywhere).
"""

import math

from numba import njit

from simrt.core import fields as F
from simrt.core.kalker import coefficients

Z0 = 2.0  # h lambda below which a mode is left alone
Z_MAX = 2.4  # the bound it approaches (RK4's real boundary is 2.785, DOPRI5's about 3.3)
SWEEPS = 12  # Jacobi sweeps at most (a 7 x 7 converges in 5 to 7)
N = F.N_STIFF_DOF  # vx, vy, vz, roll, spin, yaw rates, the track mass's lateral velocity
NN = N * N
# a wheelset's modes (N_MODES words): flag, scales, vectors (columns), matrix work, then the
# accelerations, their rolling values and their change (bound's in, in and work)
O_SCALE, O_VEC = 1, 1 + N
O_WORK = O_VEC + NN
O_ACC = O_WORK + NN
O_REF = O_ACC + N
O_DU = O_REF + N


@njit(cache=True, inline="always")
def _row(rows, k, dv, g0, g1, g2, g3, g4, g5, g6):
    """Term k of a wheel's damping: its rate dv and direction g."""
    o = 1 + (N + 1) * k
    rows[o], rows[o + 1], rows[o + 2], rows[o + 3], rows[o + 4] = dv, g0, g1, g2, g3
    rows[o + 5], rows[o + 6], rows[o + 7] = g4, g5, g6


@njit(cache=True)
def wheel_damp(rows, side, pose, patches, forces, n, ox, oy, oz, v, prm):
    """A wheel's creep damping on its wheelset's velocities, as terms d g g^T, into rows
    (N_DAMP: their count, then per term its rate d (N s/m) and its direction g).

    g's entries: vx, vy, vz (m/s), the roll, spin, yaw rates (rad/s), track axes, and the
    lateral velocity of the track mass under the wheelset (m/s); (ox, oy, oz): the wheel
    origin from the wheelset's centre (m, track axes); v: the rolling speed (m/s); prm:
    LAW_FIELDS.
    """
    vref = math.sqrt(v * v + prm[F.L_V_REG] * prm[F.L_V_REG])
    k = 0
    for p in range(n):
        fn, a, b = forces[p, F.C_FN], forces[p, F.C_A], forces[p, F.C_B]
        if not (fn > 0.0 and a > 0.0 and b > 0.0):
            continue
        c11, c22, _, _, _ = coefficients(a, b, prm[F.L_NU])
        lim = forces[p, F.C_MU] * fn
        r = math.sqrt(forces[p, F.C_FX] ** 2 + forces[p, F.C_FY] ** 2) / lim if lim > 0 else 1.0
        gab = prm[F.L_G_MOD] * a * b * (math.sqrt(1.0 - r) if r < 1.0 else 0.0) / vref
        ang = patches[p, F.P_ANGLE]
        ty, tz = side * math.cos(ang), math.sin(ang)
        # the patch from the wheelset's centre, track axes
        rx = ox + patches[p, F.P_X]
        ry = oy + side * (patches[p, F.P_Y_RAIL] - pose[F.Q_Y])
        rz = oz + patches[p, F.P_Z_RAIL] - pose[F.Q_Z]
        # slip along e = e . (v - v_rail) + w . (r x e): e_x = (1, 0, 0), e_t = (0, ty, tz)
        _row(rows, k, gab * c11, 1.0, 0.0, 0.0, 0.0, rz, -ry, 0.0)
        _row(rows, k + 1, gab * c22, 0.0, ty, tz, ry * tz - rz * ty, -rx * tz, rx * ty, -ty)
        k += 2
    rows[0] = k


@njit(cache=True)
def jacobi(a, vec):
    """Eigen-decomposition of the symmetric N x N a (NN, row-major) in place: its diagonal
    ends as the eigenvalues, vec (NN) as the eigenvectors in columns (cyclic Jacobi)."""
    for i in range(N):
        for j in range(N):
            vec[N * i + j] = 1.0 if i == j else 0.0
    for _ in range(SWEEPS):
        off = 0.0
        diag = 0.0
        for i in range(N):
            diag += a[(N + 1) * i] ** 2
            for j in range(i + 1, N):
                off += a[N * i + j] ** 2
        if off <= 1e-30 * diag:
            return
        for p in range(N - 1):
            for q in range(p + 1, N):
                apq = a[N * p + q]
                if apq == 0.0:
                    continue
                th = (a[(N + 1) * q] - a[(N + 1) * p]) / (2.0 * apq)
                t = (1.0 if th >= 0.0 else -1.0) / (abs(th) + math.sqrt(th * th + 1.0))
                cs = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * cs
                for k in range(N):  # columns p, q
                    akp, akq = a[N * k + p], a[N * k + q]
                    a[N * k + p] = cs * akp - sn * akq
                    a[N * k + q] = sn * akp + cs * akq
                for k in range(N):  # rows p, q
                    apk, aqk = a[N * p + k], a[N * q + k]
                    a[N * p + k] = cs * apk - sn * aqk
                    a[N * q + k] = sn * apk + cs * aqk
                for k in range(N):
                    vkp, vkq = vec[N * k + p], vec[N * k + q]
                    vec[N * k + p] = cs * vkp - sn * vkq
                    vec[N * k + q] = sn * vkp + cs * vkq


@njit(cache=True, inline="always")
def sat(z):
    """The bounded h lambda: z up to Z0, then rising smoothly (C1) toward Z_MAX."""
    if z <= Z0:
        return z
    w = Z_MAX - Z0
    return Z_MAX - w * math.exp(-(z - Z0) / w)


@njit(cache=True, inline="always")
def masses(body, track_mass):
    """The masses of the N velocities (kg, kg m2); track_mass 0: a rigid track (the last
    velocity is left out of the modes)."""
    return (body[F.B_MASS], body[F.B_MASS], body[F.B_MASS], body[F.B_IXX], body[F.B_IYY],
            body[F.B_IZZ], max(track_mass, 0.0))


@njit(cache=True, inline="always")
def _n(m):
    """The velocities in the modes: N, or N - 1 on a rigid track."""
    return N if m[N - 1] > 0.0 else N - 1


@njit(cache=True)
def modes(rl, rr, out, m, h):
    """The wheelset's bounded modes from its wheels' damping terms rl, rr (N_DAMP each) into
    out (N_MODES); m: the N masses (``masses``); h: the step (s).

    out[0], the flag, 0: every mode below Z0 (nothing to do). Otherwise out[O_SCALE + k] =
    sat(z) / z (1 where z <= Z0) for the mode in column k of the vectors at O_VEC
    (mass-weighted coordinates).
    """
    out[0] = 0.0
    n = _n(m)
    tr = 0.0  # the trace bounds the largest eigenvalue (M^-1/2 D M^-1/2 is semi-definite)
    for rows in (rl, rr):
        for k in range(int(rows[0])):
            o = 1 + (N + 1) * k
            for i in range(n):
                tr += rows[o] * rows[o + 1 + i] * rows[o + 1 + i] / m[i]
    if h * tr <= Z0:
        return
    a = out[O_WORK:O_WORK + NN]
    for i in range(NN):
        a[i] = 0.0
    for rows in (rl, rr):
        for k in range(int(rows[0])):
            o = 1 + (N + 1) * k
            for i in range(n):
                gi = rows[o] * rows[o + 1 + i] / math.sqrt(m[i])
                for j in range(n):
                    a[N * i + j] += gi * rows[o + 1 + j] / math.sqrt(m[j])
    jacobi(a, out[O_VEC:O_VEC + NN])
    for k in range(N):
        z = h * a[(N + 1) * k]
        out[O_SCALE + k] = sat(z) / z if z > Z0 else 1.0
        if z > Z0:
            out[0] = 1.0


@njit(cache=True)
def bound(acc, md, m, ref):
    """Scale the accelerations acc (N: the wheelset's ax, ay, az, roll, spin, yaw and the
    track mass's lateral one) relative to rolling (ref: acc's values in steady rolling, the
    spin's vdot / r0, the rest 0) on the bounded modes (md from ``modes``, flag 1)."""
    n = _n(m)
    du = md[O_DU:O_DU + N]
    for i in range(n):
        du[i] = 0.0
    for k in range(N):
        f = md[O_SCALE + k]
        if f == 1.0:
            continue
        ck = 0.0
        for i in range(n):
            ck += md[O_VEC + N * i + k] * (acc[i] - ref[i]) * math.sqrt(m[i])
        for i in range(n):
            du[i] += (f - 1.0) * ck * md[O_VEC + N * i + k]
    for i in range(n):
        acc[i] += du[i] / math.sqrt(m[i])
