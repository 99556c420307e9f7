"""Model (frozen arrays the step reads) and Data (one buffer with named views).

``build(vehicle, track)`` assembles the core's model tuple from a vehicle, a track table and
run settings, lays out the Data buffer, places the vehicle on the track and solves its
static equilibrium: the suspension's free offsets are set so that the nominal geometry is
the equilibrium under gravity (preloaded springs), with the wheelsets at their elastic
contact height.
"""

from __future__ import annotations

import hashlib
import math
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from simrt.core import fields as F
from simrt.core.dynamics import deflections, deriv
from simrt.vehicle.layout import Layout, build_layout, wear_len
from simrt.vehicle.vehicle_cfg import Vehicle
from simrt.wheelrail.laws import ContactLaw
from simrt.wheelrail.placement import LEFT, RIGHT, WheelRail
from simrt.wheelrail.table_cache import Z_LIFT, Grid
from simrt.wheelrail.table_cache import build as build_table

PAD_WHEEL = -1.0  # radius offset (m) of padding nodes: far from any rail
PAD_RAIL = -1.0  # rail height (m) of padding nodes


@dataclass
class Model:
    """The core's model tuple M plus the names a person needs to read a run."""

    M: F.ModelArrays
    layout: Layout
    vehicle: Vehicle
    track: np.ndarray
    law: ContactLaw
    settings: dict
    body_names: list[str] = field(default_factory=list)

    @property
    def adr(self) -> np.ndarray:
        return self.M.adr

    def new_data(self) -> np.ndarray:
        return np.zeros(self.layout.n_data)

    def state(self, d):
        return self.layout.view(d, "state")

    def sha256(self, d) -> str:
        return hashlib.sha256(np.ascontiguousarray(d).tobytes()).hexdigest()


def _pairs(wheelrails: list[WheelRail]):
    """Pair rows and padded profile arrays: pair = section * 2 + (0 left, 1 right wheel)."""
    sides = [s for wr in wheelrails for s in (wr.side(LEFT), wr.side(RIGHT))]
    nw = max(s.wheel.n for s in sides)
    nr = max(s.rail.n for s in sides)
    pw = np.full((len(sides), 3, nw), 0.0)
    pr = np.full((len(sides), 3, nr), 0.0)
    rows = np.zeros((len(sides), F.N_PAIR))
    for k, s in enumerate(sides):
        pw[k, 0, :] = PAD_WHEEL
        pr[k, 0, :] = PAD_RAIL
        pw[k, :, :s.wheel.n] = s.wheel.data
        pr[k, :, :s.rail.n] = s.rail.data
        rows[k] = (s.wheel.y0, s.wheel.dy, s.rail.y0, s.rail.dy, s.r0, s.b, s.y_rail0,
                   s.z_rail0, s.r0 + Z_LIFT)
    return rows, np.ascontiguousarray(pw), np.ascontiguousarray(pr), sides


def build(vehicle: Vehicle, track: np.ndarray, track_ds: float, dt: float = 5e-4,
          method: str = "rk4", contact: str = "table", law: ContactLaw | None = None,
          speed: float = 20.0, speed_mode: str = "state", grid: Grid | None = None,
          rails: list[WheelRail] | None = None, s0: float | None = None,
          contact_stages: str = "moved", table_jump: str = "search") -> tuple[Model, np.ndarray]:
    """A model and its initial Data (static equilibrium at the start of the track).

    rails: extra wheel-rail placements for rail sections 1, 2, ... (section 0: the vehicle's).
    table_jump: table cells that do not interpolate (a contact jump inside, found when the
    table is built) answered by the online "search" (exact) or
    the "nearest" node (constant cost, the jump within half a grid step: it excites
    chatter in flange contact, kept for comparison). contact_stages: "every" searches (or
    looks up) at each integrator stage; "first" once per step, carrying the patches to the
    later stages to first order: half the cost and the same curving forces, but a contact
    jump then lags a step, which sustains a 1.8 mm cycle of the single wheelset at mu 0.05
    that "every" damps out; "moved" (the default) searches at any stage once the wheel is
    more than dynamics.CARRY_Y (0.5 um) laterally, CARRY_ROLL or CARRY_YAW from where it
    last searched, and carries that search's patches to first order until then (height
    exactly): a jump lags by at most 0.5 um of lateral motion (a 0.5 um change of the start
    alone moves the released wagon as much), at 0.75 (table) and 0.3 (online) times the
    cost of "every" (``simrt bench step``).
    """
    law = law or vehicle.cfg.contact
    wheelrails = [vehicle.wheelrail] + list(rails or [])
    if law.contact_model != "hertz":
        for wr in wheelrails:
            dy = max(s.wheel.dy for s in (wr.left, wr.right))
            if law.strip_m < dy * (1 - 1e-9):
                raise ValueError(f"contact.strip_m: {law.strip_m * 1e3:g} mm is finer than "
                                 f"the wheel profile's {dy * 1e3:g} mm grid (strips sit on "
                                 f"its nodes: give a multiple of it)")
    pairs, pw, pr, sides = _pairs(wheelrails)
    nsec = int(track[:, F.T_SECTION].max()) + 1
    if nsec > len(wheelrails):
        raise ValueError(f"the track uses rail sections 0..{nsec - 1} but only "
                         f"{len(wheelrails)} rail placement(s) are given")
    if contact == "table":
        grid = grid or vehicle.wheelrail_cfg.table.grid()
        tabs = []
        for wr in wheelrails:
            for side in (LEFT, RIGHT):
                tabs.append(build_table(wr, side, grid, progress=False))
        tables = np.ascontiguousarray(np.stack([t.table for t in tabs]))
        tcount = np.ascontiguousarray(np.stack([t.count for t in tabs]))
        tcell = np.ascontiguousarray(np.stack([t.cells for t in tabs]))
        tgrid = tabs[0].grid
    else:
        tables = np.zeros((len(sides), 2, 2, 2, F.MAX_PATCHES, F.N_PATCH))
        tcount = np.zeros((len(sides), 2, 2, 2), dtype=np.int64)
        tcell = np.zeros((len(sides), 1, 1, 1), dtype=np.int64)
        tgrid = np.array([[0.0, 1.0, 2.0]] * 3)
    bodies = vehicle.bodies.copy()
    ws = vehicle.wheelsets.copy()
    susp = vehicle.susp.copy()
    names = ["s", "v"]
    for b, name in enumerate(vehicle.body_names):
        if bodies[b, F.B_KIND] == F.B_KIND_FRAME:
            bodies[b, F.B_STATE] = -1
            continue
        bodies[b, F.B_STATE] = len(names)
        names += [f"{name}.{n}" for n in F.names(F.DOF_FIELDS)]
        names += [f"{name}.d{n}" for n in F.names(F.DOF_FIELDS)]
    cfg = vehicle.cfg
    for w in range(ws.shape[0]):
        wn = vehicle.body_names[int(ws[w, F.W_BODY])]
        if cfg.brakes.mode == "pneumatic":
            ws[w, F.W_P_STATE] = len(names)
            names.append(f"{wn}.brake_pressure")
        ws[w, F.W_E_STATE] = len(names)
        names += [f"{wn}.energy_left", f"{wn}.energy_right"]
        if cfg.track_flex is not None:
            ws[w, F.W_T_STATE] = len(names)
            names += [f"{wn}.track_y", f"{wn}.track_vy"]
    for e in range(susp.shape[0]):
        if susp[e, F.S_TYPE] == F.S_TYPE_YAW_DAMPER:
            susp[e, F.S_STATE] = len(names)
            names.append(f"{vehicle.susp_names[e]}.u")
    layout = build_layout(bodies.shape[0], ws.shape[0], names, pw.shape[2],
                          wear_len(pw.shape[2], pr.shape[2]) if law.wear_law != "off" else 0)
    scal = np.zeros(F.N_SCALAR)
    scal[F.M_GRAVITY] = 9.81
    scal[F.M_SPEED_MODE] = F.code(F.SCALAR_FIELDS, "speed_mode", speed_mode)
    scal[F.M_CONTACT_MODE] = F.code(F.SCALAR_FIELDS, "contact_mode", contact)
    scal[F.M_PROMINENCE] = vehicle.wheelrail.prominence
    scal[F.M_TABLE_JUMP] = F.code(F.SCALAR_FIELDS, "table_jump", table_jump)
    scal[F.M_T_S0], scal[F.M_T_DS] = 0.0, track_ds
    scal[F.M_P_FILL], scal[F.M_P_VENT] = cfg.brakes.fill_s, cfg.brakes.vent_s
    scal[F.M_V_FRIC] = 0.01
    scal[F.M_CLIMB_ROLL], scal[F.M_CLIMB_LAT] = cfg.limits.relative_roll_rad, cfg.limits.lateral_m
    scal[F.M_RESIST] = cfg.resistance_n
    scal[F.M_METHOD] = F.code(F.SCALAR_FIELDS, "method", method)
    scal[F.M_N_KINDS] = 2
    scal[F.M_DT] = dt
    scal[F.M_CONTACT_STAGES] = F.code(F.SCALAR_FIELDS, "contact_stages", contact_stages)
    M = F.ModelArrays(scal=scal, bodies=bodies, wheelsets=ws, pairs=pairs, wheel=pw, rail=pr,
                      susp=susp, track=track, law=law.params(), friction=law.table(),
                      table=tables, table_count=tcount, table_cells=tcell, table_grid=tgrid,
                      adr=layout.adr)
    model = Model(M, layout, vehicle, track, law,
                  dict(dt=dt, method=method, contact=contact, speed_mode=speed_mode,
                       track_ds=track_ds, table_jump=table_jump,
                       contact_stages=contact_stages), vehicle.body_names)
    if s0 is None:
        s0 = max(0.0, -float(bodies[:, F.B_X_NOM].min())) + 5.0
    d = model.new_data()
    _initial(model, d, s0, speed)
    return model, d


def _initial(model: Model, d: np.ndarray, s0: float, speed: float) -> None:
    """Nominal placement, static equilibrium with preloaded springs, rolling wheelsets."""
    scal, bodies, ws = model.M.scal, model.M.bodies, model.M.wheelsets
    susp = model.M.susp
    x = model.state(d)
    x[0], x[1] = s0, 0.0
    for b in range(bodies.shape[0]):
        st = int(bodies[b, F.B_STATE])
        if st >= 0:
            x[st + F.D_Z] = bodies[b, F.B_Z_NOM]
    adr = model.adr
    xo = int(adr[F.A_STATE])
    defl = np.zeros((susp.shape[0], 3))
    deflections(model.M, d, xo, defl)
    susp[:, F.S_D0X:F.S_D0Z + 1] = defl  # unstressed in the nominal geometry
    loads = model.vehicle.frame_loads
    frame_el = [e for e in range(susp.shape[0])
                if bodies[int(susp[e, F.S_BODY_I]), F.B_KIND] == F.B_KIND_FRAME
                and susp[e, F.S_KZ] > 0]
    if loads:  # frame-mounted wheelsets: the frame presses down (axle load - weight)
        for e in frame_el:
            bj = int(susp[e, F.S_BODY_J])
            extra = (loads["axle_load_n"] - bodies[bj, F.B_MASS] * scal[F.M_GRAVITY]) / 2
            susp[e, F.S_D0Z] -= extra / susp[e, F.S_KZ]
    # wheelsets start pressed into their rails (Hertz approach of ~55 kN on a tread): the
    # solve needs contact from the first evaluation
    for w in range(ws.shape[0]):
        b = int(ws[w, F.W_BODY])
        x[int(bodies[b, F.B_STATE]) + F.D_Z] = model.vehicle.wheelrail.touch_height(
            LEFT, 0.0, 0.0, 0.0, penetration=1e-4)
    _seat_on_displaced_rails(model, d)
    nominal = x.copy()
    q_eq = static_equilibrium(model, d)
    for _ in range(3 if loads else 0):  # the springs relax as the wheels settle: top up
        _pure_deriv(model, d)
        q_sum = model.layout.view(d, "out_wheel")[:, F.WO_Q].sum()
        deficit = loads["axle_load_n"] * model.M.wheelsets.shape[0] - q_sum
        for e in frame_el:
            susp[e, F.S_D0Z] -= deficit / len(frame_el) / susp[e, F.S_KZ]
        q_eq = static_equilibrium(model, d)
    # wheelsets where equilibrium puts them; the other bodies nominal, springs preloaded
    wheelsets = [slice(int(bodies[b, F.B_STATE]), int(bodies[b, F.B_STATE]) + 6)
                 for b in range(bodies.shape[0]) if bodies[b, F.B_KIND] == F.B_KIND_WHEELSET]
    start = nominal.copy()
    for sl in wheelsets:
        start[sl] = q_eq[sl]
    x[:] = start
    d_nom = np.zeros_like(defl)
    deflections(model.M, d, xo, d_nom)
    x[:] = q_eq
    d_eq = np.zeros_like(defl)
    deflections(model.M, d, xo, d_eq)
    lin = np.isin(susp[:, F.S_TYPE], (F.S_TYPE_SPRING_DAMPER, F.S_TYPE_DRY_FRICTION))
    susp[lin, F.S_D0X:F.S_D0Z + 1] += d_nom[lin] - d_eq[lin]
    x[:] = start
    _roll_at(model, x, speed)
    model.layout.view(d, "in_global")[0, F.GI_SPEED_SET] = speed
    model.settings["static"] = static_report(model, d)
    model.layout.view(d, "wear")[:] = 0.0  # what the equilibrium's evaluations deposited


@contextmanager
def _pure(model: Model, standstill: bool = False, raw: bool = True):
    """Derivatives within depend on the state only: every wheel searched (contact_stages
    "every", no search carried from an earlier call), and with standstill V held at 0. With
    raw they are the physics' own: the creep modes not bounded to the step (law low_speed
    "explicit", simrt.core.stiff), so a static solve or a linearisation does not see dt."""
    scal, law = model.M.scal, model.M.law
    kept = scal[F.M_SPEED_MODE], scal[F.M_CONTACT_STAGES], law[F.L_LOW_SPEED]
    scal[F.M_CONTACT_STAGES] = F.M_CONTACT_STAGES_EVERY
    if raw:
        law[F.L_LOW_SPEED] = F.L_LOW_SPEED_EXPLICIT
    if standstill:
        scal[F.M_SPEED_MODE] = F.M_SPEED_MODE_PRESCRIBED
    try:
        yield
    finally:
        scal[F.M_SPEED_MODE], scal[F.M_CONTACT_STAGES], law[F.L_LOW_SPEED] = kept


def _pure_deriv(model: Model, d: np.ndarray) -> None:
    """One derivative of Data's state that depends on the state only (``_pure``)."""
    adr = model.adr
    with _pure(model):
        deriv(model.M, d, int(adr[F.A_STATE]), int(adr[F.A_DERIV]), 0)


def _seat_on_displaced_rails(model: Model, d: np.ndarray) -> None:
    """Height and roll of each wheelset pressed 0.1 mm into rails that the track displaces
    where it stands (alignment, gauge, level, cross-level): a 15 mm wider gauge changes
    the touching height by more than the Hertz approach, and a wheel off its rail gives the
    static solve no gradient. Nothing changes on undisplaced rails."""
    bodies, ws, adr = model.M.bodies, model.M.wheelsets, model.adr
    wr = model.vehicle.wheelrail
    x = model.state(d)
    _pure_deriv(model, d)  # the track rows in kin
    for w in range(ws.shape[0]):
        b = int(ws[w, F.W_BODY])
        k = int(adr[F.A_KIN]) + b * F.N_KIN
        align, half_g = d[k + F.K_TR_ALIGN], 0.5 * d[k + F.K_TR_GAUGE]
        level, half_c = d[k + F.K_TR_LEVEL], 0.5 * d[k + F.K_TR_CROSS]
        if align == 0.0 and half_g == 0.0 and level == 0.0 and half_c == 0.0:
            continue
        # the wheel of side s sits on its rail as at y_ws = -(align + s half_g), z up level +
        # s half_c (dynamics._wheel's rail displacement)
        z_l = wr.touch_height(LEFT, -(align + half_g), 0.0, 0.0, penetration=1e-4) + level + half_c
        z_r = wr.touch_height(RIGHT, -(align - half_g), 0.0, 0.0, penetration=1e-4) + level - half_c
        st = int(bodies[b, F.B_STATE])
        x[st + F.D_Z] = 0.5 * (z_l + z_r)
        x[st + F.D_ROLL] = 0.5 * (z_l - z_r) / wr.left.b


def disturb(model: Model, d: np.ndarray, lateral_m: float) -> None:
    """Move every wheelset laterally by lateral_m and let it settle vertically (roll, height
    and the bodies above), the lateral positions and yaws held, at standstill; then roll at
    the model's speed again. The disturbance of seed 000's stability runs, without an impact.
    """
    x = model.state(d)
    bodies, ws = model.M.bodies, model.M.wheelsets
    speed = x[1]
    hold, seats = [], []
    for w in range(ws.shape[0]):
        st = int(bodies[int(ws[w, F.W_BODY]), F.B_STATE])
        seats.append((st, x[st + F.D_Y]))
        x[st + F.D_Y] += lateral_m
        x[st + 6:st + 12] = 0.0
        hold += [st + F.D_Y, st + F.D_YAW]
    x[1] = 0.0
    for b in range(bodies.shape[0]):
        st = int(bodies[b, F.B_STATE])
        if st >= 0:
            x[st + 6:st + 12] = 0.0
    moved = x.copy()
    try:
        x[:] = static_equilibrium(model, d, hold)
    except EquilibriumError:
        # the move changed the wheels' heights by more than their elastic approach (a cone,
        # a widened gauge) and left a wheel off its rail, where the solve has no gradient:
        # move in steps of SEAT_STEP, each solved from the last
        n = math.ceil(abs(lateral_m) / SEAT_STEP)
        for k in range(1, n + 1):
            for st, y0 in seats:
                x[st + F.D_Y] = y0 + lateral_m * k / n
            try:
                x[:] = static_equilibrium(model, d, hold)
            except EquilibriumError as e:
                x[:] = moved
                raise EquilibriumError(f"moving the wheelsets by {lateral_m * 1e3:g} mm, step "
                                       f"{k} of {n}: {e}") from e
    _roll_at(model, x, speed)


def _roll_at(model: Model, x: np.ndarray, speed: float) -> None:
    """Vehicle speed (m/s) and every wheelset's spin rate rolling at it."""
    bodies, ws, pairs = model.M.bodies, model.M.wheelsets, model.M.pairs
    x[1] = speed
    for w in range(ws.shape[0]):
        st = int(bodies[int(ws[w, F.W_BODY]), F.B_STATE])
        x[st + 6 + F.D_PITCH] = speed / pairs[int(ws[w, F.W_KIND_L]), F.PR_R0]


def _free_positions(model: Model) -> np.ndarray:
    """State indices of the position coordinates the static solve moves."""
    bodies = model.M.bodies
    idx = []
    for b in range(bodies.shape[0]):
        st = int(bodies[b, F.B_STATE])
        if st < 0:
            continue
        for k in range(6):
            kind = bodies[b, F.B_KIND]
            if ((kind == F.B_KIND_CARBODY and k == F.D_X)
                    or (kind == F.B_KIND_WHEELSET and k == F.D_PITCH)):
                continue
            idx.append(st + k)
    return np.array(idx, dtype=int)


EQ_TOL = 1e-2  # N (N m): largest residual generalized force of a static solution
SEAT_STEP = 0.1e-3  # m: lateral step of disturb()'s stepped solve


class EquilibriumError(RuntimeError):
    """The static solve ended with a residual force above EQ_TOL."""


def static_equilibrium(model: Model, d: np.ndarray, hold=()) -> np.ndarray:
    """Positions with zero generalized forces at standstill (least squares); returns the state.

    hold: state indices kept where they are (e.g. an imposed lateral displacement). Raises
    EquilibriumError (the state left as it was) if a residual force stays above EQ_TOL.
    """
    adr = model.adr
    xo, dxo = int(adr[F.A_STATE]), int(adr[F.A_DERIV])
    x = model.state(d)
    x0 = x.copy()
    held = set(hold)
    idx = np.array([i for i in _free_positions(model) if i not in held], dtype=int)
    scale = np.array([_inertia_of(model, i) for i in idx])

    def resid(q):
        x[idx] = q
        deriv(model.M, d, xo, dxo, 0)
        return d[dxo + idx + 6] * scale / 1e4

    with _pure(model, standstill=True):
        sol = least_squares(resid, x[idx].copy(), method="lm", xtol=1e-14, ftol=1e-14,
                            gtol=1e-14, max_nfev=4000)
    x[idx] = sol.x
    worst = int(np.argmax(np.abs(sol.fun)))
    force = abs(sol.fun[worst]) * 1e4  # the residual back in N (N m for a rotation)
    if not force <= EQ_TOL:
        x[:] = x0  # the state as it was
        raise EquilibriumError(
            f"no static equilibrium: residual {force:.3g} N (or N m) on "
            f"{model.layout.state_names[idx[worst]]} after {sol.nfev} evaluations "
            f"(tolerance {EQ_TOL:g}); a wheel may have been left off its rail")
    return x.copy()


def _inertia_of(model: Model, i: int) -> float:
    bodies = model.M.bodies
    for b in range(bodies.shape[0]):
        st = int(bodies[b, F.B_STATE])
        if 0 <= st <= i < st + 6:
            k = i - st
            return bodies[b, (F.B_MASS, F.B_MASS, F.B_MASS, F.B_IXX, F.B_IYY, F.B_IZZ)[k]]
    return 1.0


def vehicle_mass(model: Model) -> float:
    """Mass (kg) of the moving bodies (a frame that only carries wheelsets excluded)."""
    bodies = model.M.bodies
    return float(sum(bodies[b, F.B_MASS] for b in range(bodies.shape[0])
                     if bodies[b, F.B_KIND] != F.B_KIND_FRAME))


def static_report(model: Model, d: np.ndarray) -> dict:
    """Wheel loads and residual accelerations of the initial (static) state."""
    scal = model.M.scal
    adr = model.adr
    x = model.state(d)
    keep = x.copy()
    x[1] = 0.0
    ws, bodies = model.M.wheelsets, model.M.bodies
    for w in range(ws.shape[0]):
        x[int(bodies[int(ws[w, F.W_BODY]), F.B_STATE]) + 6 + F.D_PITCH] = 0.0
    with _pure(model, standstill=True):
        deriv(model.M, d, int(adr[F.A_STATE]), int(adr[F.A_DERIV]), 0)
    q = model.layout.view(d, "out_wheel")[:, F.WO_Q].copy()
    idx = _free_positions(model)
    res = np.abs(model.layout.view(d, "deriv")[idx + 6]).max()
    x[:] = keep
    weight = vehicle_mass(model) * scal[F.M_GRAVITY]
    if model.vehicle.frame_loads:
        weight = model.vehicle.frame_loads["axle_load_n"] * ws.shape[0]
    return {"wheel_loads_N": q.tolist(), "sum_N": float(q.sum()), "weight_N": weight,
            "max_residual_accel": float(res)}
