"""Equations of motion of a whole vehicle on its track (numba): one derivative evaluation.

Coordinates: every body has 6 coordinates relative to its own track frame, the frame that
follows the track centreline at the body's nominal arc length s + x_nom (x forward, y left,
z up from the top-of-rail plane, rolled by the cant). A wheelset's pitch coordinate is its
spin angle and its pitch rate the absolute spin rate. The vehicle's arc length s and speed
V are states (or V is prescribed). Small relative rotations: diagonal inertia in track
axes, with the moving-frame terms of curvature and cant and the wheelsets' gyroscopic
moments (e.g. Meli et al., seed 000; Pascal, seed 002):

    m (r'' + a_frame) = F + m g,   a_frame = (dV/dt, V^2 k cos c, -V^2 k sin c)
    Ix phi''  = Mx - Ix (V^2 c'' + V' c') + Iy Omega (psi' + V k)       (wheelsets)
    Iz psi''  = Mz - Iz (V' k + V^2 k')   - Iy Omega (phi' + V c')      (wheelsets)
    Iy Omega' = My + brake + traction torques

Suspension elements act between attachment points whose positions and velocities are
computed in the fixed frame from each body's track frame, so curves and cant enter the
element deflections exactly. Contact: per wheel, the search (or table) against its rail
displaced by the irregularities (and by the lateral track mass when flexible), then Hertz
and the tangential law (simrt.core.contact).

M: the model (``fields.ModelArrays``, built by simrt.vehicle.model); d: the Data buffer
(block offsets in M.adr; the per-wheel scratch laid out by ``fields.SCRATCH_FIELDS``).
"""

import math

from numba import njit

from simrt.core import fields as F
from simrt.core import geometry as G
from simrt.core import stiff as SF
from simrt.core import strips as S
from simrt.core import table as TB
from simrt.core import wear as WE
from simrt.core.contact import patch as patch_forces
from simrt.core.contact import wheel_force
from simrt.core.rigid import cross, mtv, mv, rot
from simrt.core.track import at as track_at

GAP_MARGIN = 0.2e-3  # m: minima this close to contact are kept for the step's later stages
# contact_stages "moved": the last search's patches are carried (first order, exact slopes)
# while the wheel stays this close to where they were found, laterally and in roll (the
# carry's own variables; height is carried exactly) and in yaw (not carried)
CARRY_Y = 0.5e-6  # m
CARRY_ROLL = 1e-6  # rad: CARRY_Y over the wheel radius
CARRY_YAW = 2e-5  # rad


@njit(cache=True)
def _kinematics(M, d, xo):
    """Track frame, body rotation and frame angular velocity of every body into kin, and
    each body's absolute rotation, centre, centre velocity and angular velocity (fixed
    frame) with its suspension load accumulators cleared."""
    scal, bodies = M.scal, M.bodies
    s, v = d[xo], d[xo + 1]
    kin = int(M.adr[F.A_KIN])
    for b in range(bodies.shape[0]):
        k = kin + b * F.N_KIN
        track_at(M.track, scal[F.M_T_S0], scal[F.M_T_DS], s + bodies[b, F.B_X_NOM], d,
                 k + F.K_TR_X)
        cant = d[k + F.K_TR_CANT]
        d[k + F.K_O0] = d[k + F.K_TR_X]
        d[k + F.K_O1] = d[k + F.K_TR_Y]
        d[k + F.K_O2] = 0.0
        rot(cant, 0.0, d[k + F.K_TR_HEADING], d, k + F.K_RT0)
        st = int(bodies[b, F.B_STATE])
        if st >= 0:
            wheelset = int(bodies[b, F.B_KIND]) == F.B_KIND_WHEELSET
            pitch = 0.0 if wheelset else d[xo + st + F.D_PITCH]
            rot(d[xo + st + F.D_ROLL], pitch, d[xo + st + F.D_YAW], d, k + F.K_RB0)
        else:
            rot(0.0, 0.0, 0.0, d, k + F.K_RB0)
        kap = d[k + F.K_TR_CURV]
        w0 = v * d[k + F.K_TR_DCANT]
        w1 = v * kap * math.sin(cant)
        w2 = v * kap * math.cos(cant)
        d[k + F.K_W0], d[k + F.K_W1], d[k + F.K_W2] = w0, w1, w2
        for j in range(3):  # absolute rotation Rt Rb, column by column (row-major)
            o = k + F.K_RA0 + j
            d[o], d[o + 3], d[o + 6] = mv(d, k + F.K_RT0, d[k + F.K_RB0 + j],
                                          d[k + F.K_RB0 + 3 + j], d[k + F.K_RB0 + 6 + j])
        rx, ry, rz, vx, vy, vz = _body_r(bodies, d, xo, b)
        gx, gy, gz = mv(d, k + F.K_RT0, rx, ry, rz)
        d[k + F.K_C0] = d[k + F.K_O0] + gx
        d[k + F.K_C1] = d[k + F.K_O1] + gy
        d[k + F.K_C2] = d[k + F.K_O2] + gz
        tx, ty, tz = cross(w0, w1, w2, rx, ry, rz)
        d[k + F.K_VC0], d[k + F.K_VC1], d[k + F.K_VC2] = mv(d, k + F.K_RT0, v + tx + vx,
                                                             ty + vy, tz + vz)
        wx, wy, wz = _body_w(bodies, d, xo, b)
        d[k + F.K_OM0], d[k + F.K_OM1], d[k + F.K_OM2] = mv(d, k + F.K_RT0, w0 + wx, w1 + wy,
                                                             w2 + wz)
        for i in range(6):
            d[k + F.K_SF0 + i] = 0.0


@njit(cache=True, inline="always")
def _body_r(bodies, d, xo, b):
    """Position and velocity of body b's centre in its track frame (6 values)."""
    st = int(bodies[b, F.B_STATE])
    if st < 0:
        return 0.0, 0.0, bodies[b, F.B_Z_NOM], 0.0, 0.0, 0.0
    o = xo + st
    return d[o], d[o + 1], d[o + 2], d[o + 6], d[o + 7], d[o + 8]


@njit(cache=True, inline="always")
def _body_w(bodies, d, xo, b):
    """Relative angular velocity of body b (track axes; wheelsets: without the spin)."""
    st = int(bodies[b, F.B_STATE])
    if st < 0:
        return 0.0, 0.0, 0.0
    o = xo + st + 6
    pitch_rate = 0.0 if int(bodies[b, F.B_KIND]) == F.B_KIND_WHEELSET else d[o + F.D_PITCH]
    return d[o + F.D_ROLL], pitch_rate, d[o + F.D_YAW]


@njit(cache=True, inline="always")
def _point(d, k, px, py, pz):
    """Fixed-frame position and velocity of the point p (body axes) of the body whose kin
    block starts at k: C + A p and V_c + Omega x (A p)."""
    ax, ay, az = mv(d, k + F.K_RA0, px, py, pz)
    cx, cy, cz = cross(d[k + F.K_OM0], d[k + F.K_OM1], d[k + F.K_OM2], ax, ay, az)
    return (d[k + F.K_C0] + ax, d[k + F.K_C1] + ay, d[k + F.K_C2] + az,
            d[k + F.K_VC0] + cx, d[k + F.K_VC1] + cy, d[k + F.K_VC2] + cz)


@njit(cache=True, inline="always")
def _apply(d, k, fx, fy, fz, px, py, pz):
    """Add a fixed-frame force applied at the fixed-frame point P to the suspension load
    (fixed frame, about the centre) of the body whose kin block starts at k."""
    mx, my, mz = cross(px - d[k + F.K_C0], py - d[k + F.K_C1], pz - d[k + F.K_C2], fx, fy, fz)
    d[k + F.K_SF0] += fx
    d[k + F.K_SF1] += fy
    d[k + F.K_SF2] += fz
    d[k + F.K_SM0] += mx
    d[k + F.K_SM1] += my
    d[k + F.K_SM2] += mz


@njit(cache=True)
def _suspension(scal, bodies, susp, kin, d, xo, dxo, acc):
    """Forces of every suspension element into the body loads; internal-state rates."""
    for e in range(susp.shape[0]):
        typ = int(susp[e, F.S_TYPE])
        bi, bj = int(susp[e, F.S_BODY_I]), int(susp[e, F.S_BODY_J])
        if typ == F.S_TYPE_ANTI_ROLL_BAR:  # roll moment on the relative roll (with the cant)
            ki, kj = kin + bi * F.N_KIN, kin + bj * F.N_KIN
            si, sj = int(bodies[bi, F.B_STATE]), int(bodies[bj, F.B_STATE])
            ri = d[ki + F.K_TR_CANT] + (d[xo + si + F.D_ROLL] if si >= 0 else 0.0)
            rj = d[kj + F.K_TR_CANT] + (d[xo + sj + F.D_ROLL] if sj >= 0 else 0.0)
            m = -susp[e, F.S_P1] * (rj - ri)
            if sj >= 0:
                d[acc + bj * 6 + 3] += m
            if si >= 0:
                d[acc + bi * 6 + 3] -= m
            continue
        ki, kj = kin + bi * F.N_KIN, kin + bj * F.N_KIN
        pix, piy, piz, vix, viy, viz = _point(d, ki, susp[e, F.S_PIX], susp[e, F.S_PIY],
                                              susp[e, F.S_PIZ])
        pjx, pjy, pjz, vjx, vjy, vjz = _point(d, kj, susp[e, F.S_PJX], susp[e, F.S_PJY],
                                              susp[e, F.S_PJZ])
        # element frame = body i's absolute orientation A_i: deflection A_i^T (P_j - P_i),
        # its rate A_i^T ((v_j - v_i) - Omega_i x (P_j - P_i))
        tx, ty, tz = pjx - pix, pjy - piy, pjz - piz
        lx, ly, lz = mtv(d, ki + F.K_RA0, tx, ty, tz)
        cx, cy, cz = cross(d[ki + F.K_OM0], d[ki + F.K_OM1], d[ki + F.K_OM2], tx, ty, tz)
        ux, uy, uz = mtv(d, ki + F.K_RA0, vjx - vix - cx, vjy - viy - cy, vjz - viz - cz)
        dx, dy, dz = lx - susp[e, F.S_D0X], ly - susp[e, F.S_D0Y], lz - susp[e, F.S_D0Z]
        fx = -(susp[e, F.S_KX] * dx + susp[e, F.S_CX] * ux)
        fy = -(susp[e, F.S_KY] * dy + susp[e, F.S_CY] * uy)
        fz = -(susp[e, F.S_KZ] * dz + susp[e, F.S_CZ] * uz)
        if typ == F.S_TYPE_BUMP_STOP:  # lateral, beyond a clearance
            over = abs(dy) - susp[e, F.S_P1]
            if over > 0.0:
                fy -= susp[e, F.S_P2] * over * (1.0 if dy > 0.0 else -1.0)
        elif typ == F.S_TYPE_YAW_DAMPER:  # series spring p1, damper p2, internal elongation u
            so = int(susp[e, F.S_STATE])
            u = d[xo + so]
            f_s = susp[e, F.S_P1] * (dx - u)
            fx -= f_s
            d[dxo + so] = f_s / susp[e, F.S_P2]
        elif typ == F.S_TYPE_DRY_FRICTION:  # regularised
            vr = scal[F.M_V_FRIC]
            fx -= susp[e, F.S_P1] * math.tanh(ux / vr)
            fy -= susp[e, F.S_P2] * math.tanh(uy / vr)
            fz -= susp[e, F.S_P3] * math.tanh(uz / vr)
        # back to the fixed frame; +f on body j at P_j, -f on body i at P_i
        gx, gy, gz = mv(d, ki + F.K_RA0, fx, fy, fz)
        _apply(d, kj, gx, gy, gz, pjx, pjy, pjz)
        _apply(d, ki, -gx, -gy, -gz, pix, piy, piz)
    # the accumulated loads into track axes (a wheelset's bearings pass no moment about
    # the axle; bodies without a state take none)
    for b in range(bodies.shape[0]):
        if bodies[b, F.B_STATE] < 0:
            continue
        k = kin + b * F.N_KIN
        o = acc + b * 6
        tfx, tfy, tfz = mtv(d, k + F.K_RT0, d[k + F.K_SF0], d[k + F.K_SF1], d[k + F.K_SF2])
        tmx, tmy, tmz = mtv(d, k + F.K_RT0, d[k + F.K_SM0], d[k + F.K_SM1], d[k + F.K_SM2])
        d[o] += tfx
        d[o + 1] += tfy
        d[o + 2] += tfz
        d[o + 3] += tmx
        if int(bodies[b, F.B_KIND]) != F.B_KIND_WHEELSET:
            d[o + 4] += tmy
        d[o + 5] += tmz


@njit(cache=True)
def _taylor(base, now, n, pose0, pose, prominence):
    """Patches of the step's first stage carried to the current pose to first order
    (``table.carried``: exact slopes of the gap). Within one step (< 0.1 mm of motion) the
    neglected terms are below the geometry's own resolution.
    """
    dy = pose[F.Q_Y] - pose0[F.Q_Y]
    dz = pose[F.Q_Z] - pose0[F.Q_Z]
    dr = pose[F.Q_ROLL] - pose0[F.Q_ROLL]
    for p in range(n):
        for f in range(F.N_PATCH):
            now[p, f] = base[p, f]
        ry = base[p, F.P_Y_RAIL] - pose0[F.Q_Y]
        rz = base[p, F.P_Z_WHEEL] - pose0[F.Q_Z]
        gap = TB.carried(base[p], dz, dy, dr, pose0[F.Q_Y], pose0[F.Q_Z])
        now[p, F.P_GAP] = gap
        now[p, F.P_PEN] = -gap * math.cos(base[p, F.P_ANGLE])
        now[p, F.P_Y_RAIL] += dy - rz * dr
        now[p, F.P_Z_WHEEL] += dz + ry * dr
        now[p, F.P_HILL] += dz
    G.zone_split(now, n, prominence)


@njit(cache=True)
def keep(M, d, wheel, what):
    """Wheel's carried search (pose0, count, pair, searches and the patches in use) copied
    aside (what 0), back (1), or the copy cleared to zeros (2).

    The runtime keeps the carried searches of a worker's wheels before each stage it hands
    out: a worker evicted halfway through a stage may have written part of a search, and the
    inline redo, from the kept copy, then takes the same decisions and gives the same bits.
    The copy is cleared once the stage is done, so Data holds the inline run's bits.
    """
    wl = _scratch(M, wheel)
    ko = wl + F.SCR_KEEP
    n = int(d[wl + F.SCR_BASE_N] if what == 0 else d[ko + F.N_POSE])  # the count kept
    rows = max(0, min(n, F.MAX_PATCHES)) * F.N_PATCH
    # (live offset, offset in the copy, length): pose0; count, pair, searches; the patches
    for live, at, length in ((F.SCR_POSE0, 0, F.N_POSE), (F.SCR_BASE_N, F.N_POSE, 3),
                             (F.SCR_BASE, F.N_POSE + 3, rows)):
        for k in range(length):
            if what == 0:
                d[ko + at + k] = d[wl + live + k]
            elif what == 1:
                d[wl + live + k] = d[ko + at + k]
            else:
                d[ko + at + k] = 0.0


@njit(cache=True, inline="always")
def _scratch(M, wheel):
    """Data offset of a wheel's scratch (``fields.SCRATCH_FIELDS``, then its search work)."""
    return int(M.adr[F.A_WORK]) + wheel * int(M.adr[F.A_WORK_LEN])


@njit(cache=True)
def wheel(M, d, xo, dxo, wheel, stage):
    """Contact of one wheel (index 2 w + (0 left, 1 right)) for an integrator stage.

    Reads the state at d[xo:] and the kinematics of ``begin``; writes only the wheel's own
    blocks and scratch (its loads and status in the scratch for ``finish``), so the wheels
    of a stage can run in any order, or in other processes sharing d.
    """
    side = 1 if wheel % 2 == 0 else -1
    d[_scratch(M, wheel) + F.SCR_STATUS] = _wheel(M, d, xo, dxo, wheel // 2, side, stage)


@njit(cache=True, inline="always")
def _pair(M, pair):
    """The wheel and rail profiles of a pair as the contact kernels read them."""
    pg = M.pairs[pair]
    return F.Pair(pg[F.PR_W_Y0], pg[F.PR_W_DY], M.wheel[pair], pg[F.PR_R0], pg[F.PR_R_Y0],
                  pg[F.PR_R_DY], M.rail[pair])


@njit(cache=True, inline="always")
def _find(M, pair, pose, work, out):
    """Patches of a wheel pose on its pair by the table or the online search into out;
    their count. Minima within GAP_MARGIN of contact are kept (for carrying)."""
    scal = M.scal
    pg = M.pairs[pair]
    pp = _pair(M, pair)
    if int(scal[F.M_CONTACT_MODE]) == F.M_CONTACT_MODE_TABLE:
        return TB.contact(M.table[pair], M.table_count[pair], M.table_cells[pair],
                          M.table_grid, pg[F.PR_B] - pg[F.PR_Y_RAIL0], pg[F.PR_Z_REF], pp, pose,
                          scal[F.M_PROMINENCE], GAP_MARGIN,
                          int(scal[F.M_TABLE_JUMP]) == F.M_TABLE_JUMP_NEAREST, work, out)
    return G.search(pp, pose, GAP_MARGIN, scal[F.M_PROMINENCE], False, work, out)


@njit(cache=True, inline="always")
def _rail(d, kin, xo, ws, w, side):
    """The wheel's rail as displaced by the irregularities (and the lateral track mass):
    lateral offset (m), yaw (rad), height (m), lateral velocity (m/s)."""
    half_g = 0.5 * d[kin + F.K_TR_GAUGE]
    dy_rail = d[kin + F.K_TR_ALIGN] + side * half_g
    dpsi_rail = d[kin + F.K_TR_DALIGN] + side * 0.5 * d[kin + F.K_TR_DGAUGE]
    dz_rail = d[kin + F.K_TR_LEVEL] + side * 0.5 * d[kin + F.K_TR_CROSS]
    ts = int(ws[w, F.W_T_STATE])
    vy_rail = 0.0
    if ts >= 0:
        dy_rail += d[xo + ts]
        vy_rail = d[xo + ts + 1]
    return dy_rail, dpsi_rail, dz_rail, vy_rail


@njit(cache=True, inline="always")
def _patches(M, d, wl, po, wheel, pair, pose, pose0, patches, work, write):
    """The wheel's patches at its pose by the contact-stages policy (``_wheel``); their
    count."""
    stages = int(M.scal[F.M_CONTACT_STAGES])
    if stages == F.M_CONTACT_STAGES_MOVED:  # search once the wheel has left pose0
        base = d[wl + F.SCR_BASE:wl + F.SCR_BASE_N].reshape((F.MAX_PATCHES, F.N_PATCH))
        if (d[wl + F.SCR_BASE_PAIR] != pair + 1 or abs(pose[F.Q_Y] - pose0[F.Q_Y]) > CARRY_Y
                or abs(pose[F.Q_ROLL] - pose0[F.Q_ROLL]) > CARRY_ROLL
                or abs(pose[F.Q_YAW] - pose0[F.Q_YAW]) > CARRY_YAW):
            d[wl + F.SCR_BASE_N] = _find(M, pair, pose, work, base)
            d[wl + F.SCR_BASE_PAIR] = pair + 1
            d[wl + F.SCR_SEARCHES] += 1.0
            for k in range(F.N_POSE):
                pose0[k] = pose[k]
        n = int(d[wl + F.SCR_BASE_N])
        _taylor(base, patches, n, pose0, pose, M.scal[F.M_PROMINENCE])
        if write:
            d[int(M.adr[F.A_NPATCH]) + wheel] = n
    elif write or stages == F.M_CONTACT_STAGES_EVERY:
        n = _find(M, pair, pose, work, patches)
        if write:
            d[int(M.adr[F.A_NPATCH]) + wheel] = n
            for k in range(F.N_POSE):
                pose0[k] = pose[k]
    else:  # "first": the step's first stage carried
        n = int(d[int(M.adr[F.A_NPATCH]) + wheel])
        base = d[po:po + F.MAX_PATCHES * F.N_PATCH].reshape((F.MAX_PATCHES, F.N_PATCH))
        _taylor(base, patches, n, pose0, pose, M.scal[F.M_PROMINENCE])
    return n


@njit(cache=True, inline="always")
def _outputs(d, wo, side, patches, forces, n, n_in, fx, fy, fz, tg, power):
    """The wheel's outputs (WHEEL_OUT_FIELDS) at Data offset wo (stage 0)."""
    d[wo + F.WO_Q] = fz
    d[wo + F.WO_Y] = side * fy
    d[wo + F.WO_FX] = fx
    d[wo + F.WO_YQ] = -side * fy / fz if fz > 1.0 else 0.0
    main, flange = -1, -1
    for p in range(n):
        if forces[p, F.C_FN] <= 0.0:
            continue
        if main < 0 or forces[p, F.C_FN] > forces[main, F.C_FN]:
            main = p
        if flange < 0 or patches[p, F.P_ANGLE] > patches[flange, F.P_ANGLE]:
            flange = p
    d[wo + F.WO_NPATCH] = n_in
    d[wo + F.WO_TGAMMA] = tg
    d[wo + F.WO_POWER] = power
    if main >= 0:
        tan_d = math.tan(patches[flange, F.P_ANGLE])
        mu = forces[flange, F.C_MU]
        d[wo + F.WO_NADAL] = (tan_d - mu) / (1.0 + mu * tan_d)
        d[wo + F.WO_ANGLE] = patches[flange, F.P_ANGLE]
        d[wo + F.WO_XI] = forces[main, F.C_XI]
        d[wo + F.WO_ETA] = forces[main, F.C_ETA]
        d[wo + F.WO_PHI] = forces[main, F.C_PHI]
    else:
        for k in (F.WO_NADAL, F.WO_ANGLE, F.WO_XI, F.WO_ETA, F.WO_PHI):
            d[wo + k] = 0.0


@njit(cache=True, inline="always")
def _wheel(M, d, xo, dxo, w, side, stage):
    """Contact of one wheel: pose over its displaced rail, patches, forces, loads, outputs.

    Stage 0 writes the patches, forces and outputs to the Data blocks; later stages work in
    the wheel's scratch. With contact_stages "first" only stage 0 searches (or looks up),
    keeping minima within GAP_MARGIN of contact, and later stages carry those patches to
    their pose (``_taylor``); with "every" every stage searches; with "moved" (the model
    builder's default) any stage searches once the pose is more than CARRY_Y, CARRY_ROLL or
    CARRY_YAW from the last search's (kept in the scratch with its pose), and every stage
    carries that search.
    """
    bodies, ws, adr = M.bodies, M.wheelsets, M.adr
    write = stage == 0
    b = int(ws[w, F.W_BODY])
    kin = int(adr[F.A_KIN]) + b * F.N_KIN
    st = xo + int(bodies[b, F.B_STATE])
    v = d[xo + 1]
    wheel = 2 * w + (0 if side == 1 else 1)
    kind = int(ws[w, F.W_KIND_L] if side == 1 else ws[w, F.W_KIND_R])
    pair = int(d[kin + F.K_TR_SECTION]) * int(M.scal[F.M_N_KINDS]) + kind
    pg = M.pairs[pair]
    dy_rail, dpsi_rail, dz_rail, vy_rail = _rail(d, kin, xo, ws, w, side)
    po = int(adr[F.A_PATCHES]) + wheel * F.MAX_PATCHES * F.N_PATCH
    wl = _scratch(M, wheel)
    if write:  # stage 0: the Data blocks; later stages: the wheel's scratch
        fo = int(adr[F.A_FORCES]) + wheel * F.MAX_PATCHES * F.N_FORCE
        patches = d[po:po + F.MAX_PATCHES * F.N_PATCH].reshape((F.MAX_PATCHES, F.N_PATCH))
        forces = d[fo:fo + F.MAX_PATCHES * F.N_FORCE].reshape((F.MAX_PATCHES, F.N_FORCE))
    else:
        patches = d[wl + F.SCR_PATCH:wl + F.SCR_FORCE].reshape((F.MAX_PATCHES, F.N_PATCH))
        forces = d[wl + F.SCR_FORCE:wl + F.SCR_BASE].reshape((F.MAX_PATCHES, F.N_FORCE))
    pose = d[wl + F.SCR_POSE:wl + F.SCR_POSE + F.N_POSE]
    v_o = d[wl + F.SCR_V_O:wl + F.SCR_V_O + 3]
    w_l = d[wl + F.SCR_W:wl + F.SCR_W + 3]
    res = d[wl + F.SCR_LOADS:wl + F.SCR_LOADS + 6]
    pose0 = d[wl + F.SCR_POSE0:wl + F.SCR_POSE0 + F.N_POSE]
    work = d[wl + F.N_SCR:wl + int(adr[F.A_WORK_LEN])]
    G.wheel_pose(side, d[st + F.D_Y], d[st + F.D_Z], d[st + F.D_ROLL], d[st + F.D_YAW],
                 pg[F.PR_B], pg[F.PR_Y_RAIL0], pg[F.PR_Z_RAIL0], pose)
    pose[F.Q_Y] -= side * dy_rail
    pose[F.Q_Z] -= dz_rail
    pose[F.Q_YAW] -= dpsi_rail
    n = _patches(M, d, wl, po, wheel, pair, pose, pose0, patches, work, write)
    # velocities relative to the rail, track axes, then side-local
    b_y = side * pg[F.PR_B]
    ox, oy, oz = mv(d, kin + F.K_RB0, 0.0, b_y, 0.0)
    qx, qy, qz = d[st] + ox, d[st + 1] + oy, d[st + 2] + oz
    wrx, wry, wrz = d[st + 6 + F.D_ROLL], 0.0, d[st + 6 + F.D_YAW]
    cx, cy, cz = cross(wrx, wry, wrz, ox, oy, oz)
    tx, ty, tz = cross(d[kin + F.K_W0], d[kin + F.K_W1], d[kin + F.K_W2], qx, qy, qz)
    vox = v + tx + d[st + 6] + cx
    voy = ty + d[st + 7] + cy - vy_rail - vox * dpsi_rail
    voz = tz + d[st + 8] + cz
    omega = d[st + 6 + F.D_PITCH]
    ax, ay, az = mv(d, kin + F.K_RB0, 0.0, 1.0, 0.0)  # axle direction, track axes
    gwx = d[kin + F.K_W0] + wrx + omega * ax
    gwy = d[kin + F.K_W1] + omega * ay
    gwz = d[kin + F.K_W2] + wrz + omega * az
    v_o[0], v_o[1], v_o[2] = vox, side * voy, voz
    w_l[0], w_l[1], w_l[2] = side * gwx, gwy, side * gwz
    eo = xo + int(ws[w, F.W_E_STATE]) + (0 if side == 1 else 1)
    zone = d[kin + F.K_TR_LOW_ADHESION] > 0.5
    status = 0
    wearing = write and int(adr[F.A_WEAR_LEN]) > 0
    if int(M.law[F.L_MODEL]) != F.L_MODEL_HERTZ:  # strips: one patch per region
        sw = d[wl + F.SCR_STRIPS:wl + F.SCR_STRIPS + F.N_STRIP_WORK]
        n, st = S.wheel(_pair(M, pair), patches, n, pose, v_o, w_l, v, M.law, M.friction,
                        d[eo], zone, sw, patches, forces, wearing)
        if st & S.COARSE:
            status |= F.STATUS_COARSE
        if st & ~S.COARSE:
            status |= F.STATUS_KERNEL
        if write:
            d[int(adr[F.A_NPATCH]) + wheel] = n
    else:
        for p in range(n):
            if patch_forces(patches[p], pose, v_o, w_l, v, M.law, M.friction, d[eo], zone,
                            forces[p]):
                status = F.STATUS_KERNEL
    if wearing:
        _wear(M, d, wheel, pair, patches, forces, n, v, wl)
    if write and int(M.law[F.L_LOW_SPEED]) == F.L_LOW_SPEED_BOUNDED:
        SF.wheel_damp(d[wl + F.SCR_DAMP:wl + F.SCR_DAMP + F.N_DAMP], side, pose, patches, forces, n,
                      ox, oy, oz, v, M.law)
    # loads on the wheelset (track axes): forces and moments about the wheel origin
    wheel_force(side, pose, patches, forces, n, res)
    fx, fy, fz = res[0], res[1], res[2]
    ex, ey, ez = cross(ox, oy, oz, fx, fy, fz)  # to the centre of mass
    res[3] += ex
    res[4] += ey
    res[5] += ez
    power = 0.0
    tg = 0.0
    n_in = 0  # patches carrying load
    for p in range(n):
        power += forces[p, F.C_POWER]
        tg += forces[p, F.C_TGAMMA]
        n_in += forces[p, F.C_FN] > 0.0
    d[dxo + eo - xo] = power if zone else -d[eo] / 0.05
    if write:
        _outputs(d, int(adr[F.A_OUT_WHEEL]) + wheel * F.N_WHEEL_OUT, side, patches, forces, n,
                 n_in, fx, fy, fz, tg, power)
    return status | (0 if n_in > 0 else F.STATUS_LOSS)


@njit(cache=True)
def _wear(M, d, wheel, pair, patches, forces, n, v, wl):
    """A step's wear of one wheel into its accumulators (stage 0; simrt.core.wear): the rail
    nodes on the first rail section only (one rail grid)."""
    pp = _pair(M, pair)
    tot, acc_w, acc_r = WE.views(d, M.adr, wheel, M.wheel.shape[2])
    dt = M.scal[F.M_DT]
    rail = M.law[F.L_WEAR_RAIL] > 0.5 and pair < int(M.scal[F.M_N_KINDS])
    if int(M.law[F.L_MODEL]) != F.L_MODEL_HERTZ:
        st, _, reg = S.views(d[wl + F.SCR_STRIPS:wl + F.SCR_STRIPS + F.N_STRIP_WORK])
        WE.strips(tot, acc_w, acc_r, pp, st, reg, n, v, dt, rail)
    else:
        for p in range(n):
            WE.hertz(tot, acc_w, acc_r, pp, patches[p], forces[p], M.law, v, dt, rail)
    for p in range(n):
        tot[F.WR_WORK] += forces[p, F.C_POWER] * dt
    tot[F.WR_DIST] += v * dt
    tot[F.WR_STEPS] += 1.0


@njit(cache=True)
def deriv(M, d, xo, dxo, stage):
    """State derivative of the state at d[xo:] into d[dxo:] for an integrator stage.

    Stage 0 (the step's first) does the contact search or lookup and writes the outputs;
    later stages reuse its patches (see ``_wheel``). Returns status flags (STATUS_*).
    The three parts, ``begin``, ``wheel`` for every wheel and ``finish``, are what the
    real-time runtime spreads over its contact workers (one exchange per stage).
    """
    begin(M, d, xo, dxo)
    for k in range(2 * M.wheelsets.shape[0]):
        wheel(M, d, xo, dxo, k, stage)
    return finish(M, d, xo, dxo, stage)


@njit(cache=True)
def begin(M, d, xo, dxo):
    """First part of a derivative: cleared loads, kinematics of every body, suspension."""
    bodies, adr = M.bodies, M.adr
    acc = int(adr[F.A_ACCEL])
    for k in range(bodies.shape[0] * 6 + M.wheelsets.shape[0]):
        d[acc + k] = 0.0
    for k in range(int(adr[F.A_N_STATE])):
        d[dxo + k] = 0.0
    _kinematics(M, d, xo)
    _suspension(M.scal, bodies, M.susp, int(adr[F.A_KIN]), d, xo, dxo, acc)


@njit(cache=True)
def finish(M, d, xo, dxo, stage):
    """Last part of a derivative: the wheels' loads summed in wheel order (the same sums
    whichever process computed them), brakes, traction and the equations of motion."""
    write = stage == 0
    scal, bodies, ws, pairs, adr = M.scal, M.bodies, M.wheelsets, M.pairs, M.adr
    nb = bodies.shape[0]
    nw = ws.shape[0]
    acc = int(adr[F.A_ACCEL])
    status = 0
    for k in range(2 * nw):
        w = k // 2
        wl = _scratch(M, k)
        o = acc + int(ws[w, F.W_BODY]) * 6
        for j in range(6):
            d[o + j] += d[wl + F.SCR_LOADS + j]
        if ws[w, F.W_T_STATE] >= 0:  # reaction on the track mass
            d[acc + nb * 6 + w] -= d[wl + F.SCR_LOADS + 1]
        status |= int(d[wl + F.SCR_STATUS])
    g = scal[F.M_GRAVITY]
    v = d[xo + 1]
    # longitudinal motion of the vehicle
    mass = 0.0
    fsum = 0.0
    for b in range(nb):
        if bodies[b, F.B_STATE] >= 0:
            mass += bodies[b, F.B_MASS]
            fsum += d[acc + b * 6]
    ai = int(adr[F.A_IN_AXLE])
    gi = int(adr[F.A_IN_GLOBAL])
    # brakes and traction per axle
    for w in range(nw):
        b = int(ws[w, F.W_BODY])
        st = xo + int(bodies[b, F.B_STATE])
        omega = d[st + 6 + F.D_PITCH]
        ps = int(ws[w, F.W_P_STATE])
        if ps >= 0:
            p = d[xo + ps]
            cmd = int(d[ai + w * F.N_AXLE_IN + F.AI_WSP])
            demand = d[gi + F.GI_BRAKE_DEMAND]
            if cmd == F.AI_WSP_HOLD:
                dp = 0.0
            elif cmd == F.AI_WSP_VENT:
                dp = -p / scal[F.M_P_VENT]
            elif demand >= p:
                dp = (demand - p) / scal[F.M_P_FILL]
            else:
                dp = (demand - p) / scal[F.M_P_VENT]
            d[dxo + ps] = dp
        else:
            p = d[ai + w * F.N_AXLE_IN + F.AI_P_MEAS]
        torque = (-ws[w, F.W_BRAKE_GAIN] * max(p, 0.0) * math.tanh(omega / ws[w, F.W_BRAKE_REG])
                  + d[ai + w * F.N_AXLE_IN + F.AI_TRACTION])
        d[acc + b * 6 + 4] += torque
        rb = int(ws[w, F.W_REACTION])
        if rb >= 0:
            d[acc + rb * 6 + 4] -= torque
        if write:
            ao = int(adr[F.A_OUT_AXLE]) + w * F.N_AXLE_OUT
            r0 = pairs[int(ws[w, F.W_KIND_L]), F.PR_R0]
            d[ao + F.AO_OMEGA] = omega
            d[ao + F.AO_SPEED] = omega * r0
            d[ao + F.AO_SLIP] = 1.0 - omega * r0 / v if abs(v) > 1e-3 else 0.0
            d[ao + F.AO_PRESSURE] = p
            d[ao + F.AO_REL_ROLL] = d[st + F.D_ROLL]
    if int(scal[F.M_SPEED_MODE]) == F.M_SPEED_MODE_PRESCRIBED:
        vdot = 0.0
    else:
        resist = scal[F.M_RESIST] * math.tanh(v / 0.1)
        vdot = (fsum - resist) / mass
    d[dxo] = v
    d[dxo + 1] = vdot
    # bodies
    for b in range(nb):
        so = int(bodies[b, F.B_STATE])
        if so < 0:
            continue
        kin = int(adr[F.A_KIN]) + b * F.N_KIN
        kap = d[kin + F.K_TR_CURV]
        cant = d[kin + F.K_TR_CANT]
        m = bodies[b, F.B_MASS]
        o = acc + b * 6
        q = xo + so
        for k in range(6):
            d[dxo + so + k] = d[q + 6 + k]
        kind = int(bodies[b, F.B_KIND])
        ax = 0.0 if kind == F.B_KIND_CARBODY else d[o] / m - vdot
        ay = d[o + 1] / m - g * math.sin(cant) - v * v * kap * math.cos(cant)
        az = d[o + 2] / m - g * math.cos(cant) + v * v * kap * math.sin(cant)
        roll_f = v * v * d[kin + F.K_TR_DDCANT] + vdot * d[kin + F.K_TR_DCANT]
        yaw_f = vdot * kap + v * v * d[kin + F.K_TR_DCURV]
        mx, my, mz = d[o + 3], d[o + 4], d[o + 5]
        if kind == F.B_KIND_WHEELSET:
            spin = bodies[b, F.B_IYY] * d[q + 6 + F.D_PITCH]
            mx += spin * (d[q + 6 + F.D_YAW] + d[kin + F.K_W2])
            mz -= spin * (d[q + 6 + F.D_ROLL] + d[kin + F.K_W0])
        d[dxo + so + 6] = ax
        d[dxo + so + 7] = ay
        d[dxo + so + 8] = az
        d[dxo + so + 9] = mx / bodies[b, F.B_IXX] - roll_f
        d[dxo + so + 10] = my / bodies[b, F.B_IYY]
        d[dxo + so + 11] = mz / bodies[b, F.B_IZZ] - yaw_f
        if write and kind == F.B_KIND_CARBODY:
            vo = int(adr[F.A_OUT_VEH])
            d[vo + F.VO_CB_AY] = ay + g * math.sin(cant)  # what an accelerometer feels
            d[vo + F.VO_CB_AZ] = az + g * math.cos(cant)
    # lateral track masses
    for w in range(nw):
        ts = int(ws[w, F.W_T_STATE])
        if ts >= 0:
            y, vy = d[xo + ts], d[xo + ts + 1]
            d[dxo + ts] = vy
            d[dxo + ts + 1] = (d[acc + nb * 6 + w] - ws[w, F.W_T_STIFF] * y
                               - ws[w, F.W_T_DAMP] * vy) / ws[w, F.W_T_MASS]
    if int(M.law[F.L_LOW_SPEED]) == F.L_LOW_SPEED_BOUNDED:
        _bound(M, d, xo, dxo, vdot, write)
    if write:
        vo = int(adr[F.A_OUT_VEH])
        d[vo + F.VO_S] = d[xo]
        d[vo + F.VO_V] = v
        d[vo + F.VO_ACCEL] = vdot
    return status


@njit(cache=True)
def _bound(M, d, xo, dxo, vdot, write):
    """The wheelsets' creep-stiff modes bounded to the step (simrt.core.stiff): their modes
    from the wheels' damping at stage 0, applied to every stage's accelerations (the
    wheelset's six and its lateral track mass's)."""
    bodies, ws = M.bodies, M.wheelsets
    for w in range(ws.shape[0]):
        b = int(ws[w, F.W_BODY])
        so = int(bodies[b, F.B_STATE])
        if so < 0:
            continue
        ts = int(ws[w, F.W_T_STATE])
        m = SF.masses(bodies[b], ws[w, F.W_T_MASS] if ts >= 0 else 0.0)
        wl, wr = _scratch(M, 2 * w), _scratch(M, 2 * w + 1)
        o = wl + F.SCR_MODES
        md = d[o:o + F.N_MODES]
        if write:
            SF.modes(d[wl + F.SCR_DAMP:wl + F.SCR_DAMP + F.N_DAMP],
                     d[wr + F.SCR_DAMP:wr + F.SCR_DAMP + F.N_DAMP], md, m, M.scal[F.M_DT])
        if d[o] == 0.0:  # its flag: no mode bounded this step
            continue
        acc, ref = md[SF.O_ACC:SF.O_ACC + SF.N], md[SF.O_REF:SF.O_REF + SF.N]
        for i in range(6):
            acc[i], ref[i] = d[dxo + so + 6 + i], 0.0
        acc[6], ref[6] = d[dxo + ts + 1] if ts >= 0 else 0.0, 0.0
        ref[4] = vdot / M.pairs[int(ws[w, F.W_KIND_L]), F.PR_R0]  # rolling: the spin follows V
        SF.bound(acc, md, m, ref)
        for i in range(6):
            d[dxo + so + 6 + i] = acc[i]
        if ts >= 0:
            d[dxo + ts + 1] = acc[6]


@njit(cache=True)
def deflections(M, d, xo, out):
    """Raw relative vector R_i^T (P_j - P_i) of every element (body i axes) into out (ne, 3).

    Used by the model builder to set the elements' free offsets (static preload).
    """
    susp = M.susp
    kin = int(M.adr[F.A_KIN])
    _kinematics(M, d, xo)
    for e in range(susp.shape[0]):
        el = susp[e]
        bi, bj = int(el[F.S_BODY_I]), int(el[F.S_BODY_J])
        ki = kin + bi * F.N_KIN
        pix, piy, piz, _, _, _ = _point(d, ki, el[F.S_PIX], el[F.S_PIY], el[F.S_PIZ])
        pjx, pjy, pjz, _, _, _ = _point(d, kin + bj * F.N_KIN, el[F.S_PJX], el[F.S_PJY],
                                        el[F.S_PJZ])
        out[e, 0], out[e, 1], out[e, 2] = mtv(d, ki + F.K_RA0, pjx - pix, pjy - piy,
                                              pjz - piz)
