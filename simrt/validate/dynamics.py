"""Vehicle dynamics checks: statics, Klingel, the single wheelset of seed 001, the Manchester
wagon of seed 000 (critical speed, hunting frequency, curving), braking, determinism.

Runs use the shipped configs (config/vehicles, tracks). Figures are SI unless the key says
otherwise; plots go to ``validate.checks.PLOT_DIR`` when it is set (``simrt validate --plots``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from simrt.config import MBENCH, ROOT
from simrt.core import fields as F
from simrt.figures import plt
from simrt.figures import save as save_png
from simrt.validate import checks as V
from simrt.validate.checks import Check, check
from simrt.vehicle.model import build, disturb, static_report, vehicle_mass
from simrt.vehicle.sim import simulate
from simrt.vehicle.track_cfg import CANT_BASE, TrackCfg, build_track, load_track
from simrt.vehicle.vehicle_cfg import load_vehicle
from simrt.wheelrail.conicity import contact_functions, equivalent_conicity
from simrt.wheelrail.laws import ContactLaw
from simrt.wheelrail.pair_cfg import load_wheelrail
from simrt.wheelrail.placement import RIGHT, WheelRail
from simrt.wheelrail.profile_files import load_profile, raw_from_points

VEH = ROOT / "config" / "vehicles"
TRK = ROOT / "tracks"
MANCHESTER = VEH / "manchester_vehicle1.toml"
UIC60 = ROOT / "profiles" / "MBench_UIC60_v3.prr"  # the benchmark's rail, canted 1:40
# seed 000 (Meli et al.), Table 1: hunting frequency (Hz) by speed (m/s), ADAMS / Simulink
SEED000_FREQ = {25: (1.7, 1.6), 40: (2.5, 2.6), 55: (3.3, 3.5), 70: (4.6, 4.4)}
SEED000_VCRIT = (71.0, 73.0)  # Simulink, ADAMS (m/s)


def _plot(name):
    """A (fig, axes) pair and a save function, or (None, None, None) without PLOT_DIR."""
    if V.PLOT_DIR is None:
        return None, None, None
    fig, ax = plt.subplots(figsize=(9, 4.5))

    def save():
        ax.grid(True)
        return str(save_png(fig, V.PLOT_DIR / f"{name}.png"))
    return fig, ax, save


def _finish(ax, save, figs, invert_x=False, legend_size=None, **labels):
    """Label, legend and save a check's plot into figs['plot'] (nothing without a plot)."""
    if ax is None:
        return
    ax.set(**labels)
    if invert_x:
        ax.invert_xaxis()
    ax.legend(fontsize=legend_size)
    figs["plot"] = save()


def _build(vehicle, track=TRK / "straight.toml", **kw):
    veh = load_vehicle(vehicle) if not hasattr(vehicle, "cfg") else vehicle
    if isinstance(track, np.ndarray):
        trk, ds = track, 0.1
    else:
        trk, tcfg = load_track(track)
        ds = tcfg.ds_m
    return build(veh, trk, ds, **kw)


def _law(veh, **kw):
    return ContactLaw(**{**veh.cfg.contact.model_dump(), **kw})


def _long_tangent(length_m):
    return build_track(TrackCfg(ds_m=0.1, section=[{"type": "tangent",
                                                      "length_m": length_m}]))


@check("dynamics.static_equilibrium")
def static_equilibrium() -> Check:
    figs, ok = {}, True
    for name in ("manchester_vehicle1", "freight_wagon", "single_wheelset"):
        m, d = _build(VEH / f"{name}.toml", contact="online", speed=0.0)
        rep = static_report(m, d)
        q = np.array(rep["wheel_loads_N"])
        # symmetric vehicles: every wheel carries the same share of the weight
        share = rep["weight_N"] / len(q)
        figs[name] = {"weight_N": round(rep["weight_N"], 1), "sum_N": round(rep["sum_N"], 1),
                      "sum_rel_err": abs(rep["sum_N"] / rep["weight_N"] - 1),
                      "split_max_rel_dev": float(np.abs(q / share - 1).max()),
                      "wheel_N": [round(v, 1) for v in q],
                      "residual_accel": rep["max_residual_accel"]}
        ok &= figs[name]["sum_rel_err"] < 1e-3 and figs[name]["split_max_rel_dev"] < 5e-3
    return Check("dynamics.static_equilibrium",
                 "the vehicle weight (sum of body masses x g; frame: the axle load) and the "
                 "even split of a symmetric vehicle",
                 "wheel loads sum to the weight within 0.1 %, each within 0.5 % of its share "
                 "(the equilibrium solve's residual)", bool(ok), figs)


def _crossings(s, y):
    """Arc lengths (m) of the downward zero crossings of y, linearly interpolated."""
    k = np.nonzero((y[:-1] > 0) & (y[1:] <= 0))[0]
    return s[k] + (s[k + 1] - s[k]) * y[k] / (y[k] - y[k + 1])


@check("dynamics.klingel")
def klingel() -> Check:
    rail = load_profile(UIC60)
    speed = 5.0
    figs, ok = {}, True
    _, ax, save = _plot("dynamics_klingel")
    for gamma in (0.05, 0.1, 0.2):
        veh = load_vehicle(VEH / "single_wheelset.toml")
        veh.susp[:, F.S_KX] = 0.0  # a free wheelset: no suspension in the plane
        veh.susp[:, F.S_KY] = 0.0
        veh.wheelrail = _cone(rail, gamma, inclination=0.0)
        m, d = _build(veh, contact="online", speed=speed, speed_mode="prescribed",
                      law=_law(veh, law="kalker-she", mu0=0.4))
        disturb(m, d, 1e-3)
        p = veh.wheelrail.contact(RIGHT, 0.0, veh.wheelrail.touch_height(RIGHT, 0, 0, 0), 0, 0,
                                  gap_max=1e-6)
        l0 = veh.wheelrail.right.y_rail0 + p[0, F.P_Y_RAIL]  # half the contact-point spacing
        lam_k = 2 * math.pi * math.sqrt(0.46 * l0 / gamma)
        r = simulate(m, d, 3.2 * lam_k / speed, record_dt=0.002)
        lam = np.diff(_crossings(r.s, r.ws_y[:, 0]))
        err = abs(lam.mean() / lam_k - 1) if len(lam) else 1.0
        figs[f"gamma_{gamma}"] = {"lambda_sim_m": round(float(lam.mean()), 3) if len(lam) else None,
                                  "lambda_klingel_m": round(lam_k, 3), "rel_err": round(err, 4),
                                  "l0_m": round(l0, 4), "status": r.status}
        ok &= err < 0.03 and not r.status & F.STATUS_NAN
        if ax is not None:
            ax.plot(r.s - r.s[0], r.ws_y[:, 0] * 1e3, label=f"tan(g) {gamma}: "
                    f"{figs[f'gamma_{gamma}']['lambda_sim_m']} m (Klingel {lam_k:.2f} m)")
    _finish(ax, save, figs, xlabel="distance (m)", ylabel="lateral displacement (mm)",
            title="free conical wheelset, 5 m/s")
    return Check("dynamics.klingel",
                 "Klingel's kinematic wavelength 2 pi sqrt(r0 l0 / tan g) of a free wheelset",
                 "within 3 % for tan g = 0.05, 0.1, 0.2 (5 m/s, 1 mm initial offset; the "
                 "formula is linear and ignores creep and inertia, both small at 5 m/s)",
                 bool(ok), figs)


@check("dynamics.single_wheelset")
def single_wheelset() -> Check:
    veh = load_vehicle(VEH / "single_wheelset.toml")
    figs, ok = {}, True
    _, ax, save = _plot("dynamics_single_wheelset")
    for mu in (0.05, 0.4):
        m, d = _build(veh, contact="online", speed=10.0, speed_mode="prescribed",
                      law=_law(veh, mu0=mu))
        disturb(m, d, 2e-3)
        r = simulate(m, d, 20.0)
        y = np.abs(r.ws_y[:, 0]) * 1e3
        first = float(y[r.t < 1.0].max())
        mid = float(y[(r.t > 14) & (r.t < 17)].max())
        last = float(y[r.t > 17].max())
        figs[f"mu_{mu}"] = {"amp_first_s_mm": round(first, 3), "amp_14_17_s_mm": round(mid, 3),
                            "amp_last_3_s_mm": round(last, 3), "status": r.status}
        if mu < 0.1:
            ok &= last < 0.7 * first
        else:
            # grows from 2 mm into a bounded cycle: larger, and steady over the last 6 s
            ok &= last > 1.5 * first and abs(last / mid - 1) < 0.1
        ok &= not r.status & F.STATUS_NAN
        if ax is not None:
            ax.plot(r.t, r.ws_y[:, 0] * 1e3, lw=0.8, label=f"mu {mu}")
    _finish(ax, save, figs, xlabel="time (s)", ylabel="lateral displacement (mm)",
            title="single suspended wheelset, 10 m/s, released from 2 mm")
    return Check("dynamics.single_wheelset",
                 "seed 001 (RTCONTACT vs Simpack): at 10 m/s from 2 mm the wheelset is stable "
                 "at mu 0.05 and unstable at mu 0.4",
                 "mu 0.05: amplitude of the last 3 s below 70 % of the first second's; mu 0.4: "
                 "above 1.5x the first second's and within 10 % between 14-17 s and 17-20 s "
                 "(a limit cycle). Qualitative as in the seed, whose parameters are not given "
                 "(ours are representative, see the vehicle file)", bool(ok), figs)


@dataclass
class Ramp:
    """A ramp-down run: its trace, the leading wheelset's |y| (mm) and its envelope (mm),
    the limit cycle's mean envelope (mm) while held at the start speed, and the critical
    speed (m/s; NaN when the envelope never falls below ``fall`` times the cycle's)."""

    r: object
    y_mm: np.ndarray
    env_mm: np.ndarray
    cycle_mm: float
    vc: float


def ramp_down(m, d, v0, v1, decel, hold, record_dt=0.01, window_s=1.0, fall=0.5) -> Ramp:
    """The ramp-down method of seed 000's critical speed on a disturbed model (prescribed
    speed): held hold (s) at v0, then down to v1 (m/s) at decel (m/s2); the critical speed is
    where the window_s envelope of the leading wheelset's |y| falls below fall times the
    limit cycle's mean envelope between 1 s and hold."""
    gin = m.layout.view(d, "in_global")

    def ramp(model, d, t):
        gin[0, F.GI_SPEED_SET] = v0 if t < hold else max(v1, v0 - decel * (t - hold))
    r = simulate(m, d, hold + (v0 - v1) / decel, record_dt=record_dt, on_chunk=ramp)
    y = np.abs(r.ws_y[:, 0]) * 1e3
    w = int(round(window_s / record_dt))
    env = np.array([y[max(0, i - w):i + 1].max() for i in range(len(y))])
    big = float(env[(r.t > 1.0) & (r.t < hold)].mean())
    below = np.nonzero((env < fall * big) & (r.t > hold))[0]
    vc = float(r.v[below[0]]) if len(below) else float("nan")
    return Ramp(r, y, env, big, vc)


@check("dynamics.manchester_critical_speed")
def manchester_critical_speed() -> Check:
    v0, v1, decel, hold = 90.0, 40.0, 0.5, 3.0
    m, d = _build(MANCHESTER, _long_tangent(9000.0), contact="table", speed=v0,
                  speed_mode="prescribed")
    disturb(m, d, 6e-3)
    rd = ramp_down(m, d, v0, v1, decel, hold)  # 1 s envelope
    r, y, env, big, vc = rd.r, rd.y_mm, rd.env_mm, rd.cycle_mm, rd.vc
    table = {str(v): round(float(env[np.argmin(abs(r.v - v))]), 2) for v in range(85, 39, -5)}
    lo, hi = 0.9 * min(SEED000_VCRIT), 1.1 * max(SEED000_VCRIT)
    figs = {"critical_speed_m_s": round(vc, 1), "limit_cycle_amp_mm": round(big, 2),
            "envelope_mm_by_speed": table, "seed000_simulink": SEED000_VCRIT[0],
            "seed000_adams": SEED000_VCRIT[1], "status": r.status}
    _, ax, save = _plot("dynamics_manchester_critical_speed")
    if ax is not None:
        ax.plot(r.v, y, lw=0.5, label="leading wheelset |y|")
        ax.plot(r.v, env, label="1 s envelope")
        ax.axvline(vc, color="k", ls="--", label=f"critical {vc:.1f} m/s")
        ax.axvspan(*SEED000_VCRIT, color="orange", alpha=0.3, label="seed 000 (71-73)")
    _finish(ax, save, figs, invert_x=True, xlabel="speed (m/s, ramping down)",
            ylabel="lateral displacement (mm)",
            title="Manchester wagon, speed ramp 90 -> 40 m/s at 0.5 m/s2")
    return Check("dynamics.manchester_critical_speed",
                 "seed 000: nonlinear critical speed 71 m/s (Simulink), 73 m/s (ADAMS)",
                 "ramp-down method: the flange-contact limit cycle at 90 m/s (started by a 6 mm "
                 "offset) is followed down at 0.5 m/s2; the critical speed is where the 1 s "
                 "envelope of the leading wheelset falls below half the cycle's amplitude. "
                 "Within 10 % of the seed's range (64-80 m/s): the seed's own two models differ "
                 "by 3 %, and its profile placement and ramp are not given",
                 bool(lo <= vc <= hi and not r.status & F.STATUS_NAN), figs,
                 notes="below the critical speed a small cycle (1-2.5 mm at 50-70 m/s) remains: "
                       "S1002 on UIC60 1:40 at 1435/1360 has tan(g_e) 0.64 at 0.5 mm and 0.37 "
                       "at 1 mm amplitude (contact jump at the tread centre)")


def _kinematic_bogie_hz(v, gamma, l0=0.75, r0=0.46, a=1.28):
    """Rigid-bogie kinematic frequency (Hz): wavelength 2 pi sqrt(r0 l0 / g) sqrt(1 + (a/l0)^2)."""
    return v / (2 * math.pi * math.sqrt(r0 * l0 / gamma) * math.sqrt(1 + (a / l0) ** 2))


RELEASES_MM = (3.0, 6.0, 9.0)  # lateral releases of the wagon; the check's is the first
MODELS = F.choices(F.LAW_FIELDS, "model")  # normal contact models, reported side by side


def _first_period(m, d0, release):
    """Time, leading wheelset y (m), the frequency (Hz) of the first full period after a
    lateral release (m) of the model from its initial Data d0 (kept), and the peak |y|
    within that period."""
    d = d0.copy()
    disturb(m, d, release)
    r = simulate(m, d, 3.0, record_dt=0.002)
    y = r.ws_y[:, 0]
    k = np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]  # three zero crossings: a period
    if len(k) < 3:
        return r.t, y, float("nan"), float("nan")
    return r.t, y, 1.0 / (r.t[k[2]] - r.t[k[0]]), float(np.abs(y[k[0]:k[2] + 1]).max())


def _gravity_stiffness(cf, amp_mm, wheel_load_n):
    """Secant lateral stiffness (N/m) of one wheelset from its contact-angle difference:
    the normal forces' lateral components Q (tan d_l - tan d_r) between -amp and +amp."""
    f = wheel_load_n * (np.tan(cf.angle_left_rad) - np.tan(cf.angle_right_rad))
    lo, hi = (np.interp(a, cf.y_mm, f) for a in (-amp_mm, amp_mm))
    return abs(hi - lo) / (2 * amp_mm * 1e-3)


def _cone(rail, slope, r0=0.46, **placement):
    """A wheel/rail pair of conical wheels of the given slope (tan) on the raw rail profile,
    placed as WheelRail's keywords say (a cone has no contact-angle difference between its
    wheels: no gravitational stiffness)."""
    y = np.linspace(-70.0, 60.0, 1301)
    return WheelRail(raw_from_points(y, -slope * y, "wheel"), rail, r0, **placement)


def _cone_like(wr, rail, slope):
    """_cone with wr's radius, gauge, inclination, flange-back distance and prominence."""
    return _cone(rail, slope, wr.left.r0, gauge=wr.gauge, inclination=wr.inclination,
                 flange_back_distance=wr.flange_back_distance, prominence=wr.prominence)


def _equivalent_cone(wr, rail, gamma_e, amp_mm):
    """Cone slope whose EN 15302 equivalent conicity at amp_mm, placed as wr on the raw rail
    profile, is gamma_e."""
    def err(slope):
        cf = contact_functions(_cone_like(wr, rail, slope), 2 * amp_mm, 0.1)
        return equivalent_conicity(cf.y_mm, cf.delta_r_mm, amp_mm) - gamma_e
    return brentq(err, 0.02, 0.6, xtol=1e-5)


@check("dynamics.manchester_hunting_frequency")
def manchester_hunting_frequency() -> Check:
    wr, _ = load_wheelrail(MBENCH)
    cf = contact_functions(wr, 10.0, 0.1)
    g1, g3 = (equivalent_conicity(cf.y_mm, cf.delta_r_mm, a) for a in (1.0, 3.0))
    figs, ok = {"tan_gamma_e_1mm": round(g1, 3), "tan_gamma_e_3mm": round(g3, 3)}, True
    figs["contact_model"] = load_vehicle(MANCHESTER).cfg.contact.contact_model
    _, ax, save = _plot("dynamics_manchester_hunting")
    veh = load_vehicle(MANCHESTER)
    # the lateral mode that the gravitational stiffness alone gives a bogie (frame and two
    # wheelsets on it; the soft secondary and the yaw coupling left out)
    kind = veh.bodies[:, F.B_KIND]
    m_bogie = veh.bodies[kind == 1, F.B_MASS][0] + 2 * veh.bodies[kind == 2, F.B_MASS][0]
    q = veh.bodies[:, F.B_MASS].sum() * 9.81 / (2 * int((kind == 2).sum()))
    for a in (1.0, 3.0):
        kg = _gravity_stiffness(cf, a, q)
        figs[f"gravity_stiffness_{a:.0f}mm_MN_m"] = round(kg / 1e6, 3)
        figs[f"bogie_lateral_Hz_from_gravity_stiffness_{a:.0f}mm"] = round(
            math.sqrt(2 * kg / m_bogie) / (2 * math.pi), 2)
    for v, ref in SEED000_FREQ.items():
        row = {"seed000_adams_Hz": ref[0], "seed000_simulink_Hz": ref[1],
               "kinematic_bogie_Hz_at_1mm": round(_kinematic_bogie_hz(v, g1), 2),
               "kinematic_bogie_Hz_at_3mm": round(_kinematic_bogie_hz(v, g3), 2)}
        # the check's release (3 mm), and larger ones: the frequency depends on amplitude
        m, d0 = _build(veh, contact="table", speed=float(v), speed_mode="prescribed")
        for release in RELEASES_MM:
            t, y, f, peak = _first_period(m, d0, release * 1e-3)
            if release == RELEASES_MM[0]:
                dev = f / np.mean(ref) - 1
                row.update(f_Hz=round(f, 2), rel_dev=round(dev, 3))
                ok &= abs(dev) <= 0.2
                if ax is not None:
                    ax.plot(t, y * 1e3, lw=0.8, label=f"{v} m/s: {f:.2f} Hz (seed {ref[0]}/"
                                                       f"{ref[1]})")
            row[f"release_{release:.0f}mm"] = {"f_Hz": round(f, 2),
                                               "first_period_peak_mm": round(peak * 1e3, 2),
                                               "rel_dev": round(f / np.mean(ref) - 1, 3)}
        # every normal contact model side by side (the check's release)
        for model in MODELS:
            if model == veh.cfg.contact.contact_model:
                continue
            m, d0 = _build(veh, contact="table", speed=float(v), speed_mode="prescribed",
                           law=_law(veh, contact_model=model))
            f = _first_period(m, d0, RELEASES_MM[0] * 1e-3)[2]
            row[model] = {"f_Hz": round(f, 2), "rel_dev": round(f / np.mean(ref) - 1, 3)}
        figs[f"{v}_m_s"] = row
    # diagnostic, not the criterion: the same wagon on the quasi-linear equivalent of its
    # pair, a cone with the pair's equivalent conicity at the release amplitude
    rail = load_profile(UIC60)  # the pair's rail file (already canted, as in its config)
    slope = _equivalent_cone(wr, rail, g3, RELEASES_MM[0])
    veh_c = load_vehicle(MANCHESTER)
    veh_c.wheelrail = _cone_like(wr, rail, slope)
    cone = {"cone_tan": round(slope, 4), "tan_gamma_e": round(g3, 3)}
    for v, ref in SEED000_FREQ.items():
        m, d0 = _build(veh_c, contact="online", speed=float(v), speed_mode="prescribed")
        f = _first_period(m, d0, RELEASES_MM[0] * 1e-3)[2]
        cone[f"{v}_m_s"] = {"f_Hz": round(f, 2), "rel_dev": round(f / np.mean(ref) - 1, 3)}
    figs["equivalent_cone"] = cone
    _finish(ax, save, figs, xlabel="time (s)", ylabel="leading wheelset y (mm)",
            title="Manchester wagon released from 3 mm", legend_size=8)
    return Check("dynamics.manchester_hunting_frequency",
                 "seed 000 Table 1: 1.7/1.6, 2.5/2.6, 3.3/3.5, 4.6/4.4 Hz at 25, 40, 55, 70 m/s",
                 "first period after a 3 mm release within 20 % of the mean of ADAMS and "
                 "Simulink", bool(ok), figs,
                 notes="open: matches at 70 m/s, 1.3-1.8x high at 25-55 m/s with Hertz; the "
                       "non-Hertzian models (figures per speed: analyn, kpec) close part of "
                       "the gap (ANALYN 1.5x, KPEC 1.4x at 25 m/s) but not the criterion: "
                       "the tread-centre jump of this pair smooths into a fast but continuous "
                       "shift of load between the two basins of the gap, and the "
                       "contact-angle difference behind the gravitational stiffness remains. "
                       "The frequency "
                       "falls with amplitude (figures release_6mm, release_9mm; not the "
                       "criterion, as the seed does not give its disturbance). The seed's "
                       "frequencies follow the rigid-bogie kinematic frequency at tan g_e about "
                       "0.2 (our pair's at 3 mm). Ours, released from 3 mm, swing 1.9-3.8 mm in "
                       "their first period and less after it; toward 1 mm this pair "
                       "(S1002/UIC60 1:40, 1360 mm) has tan g_e 0.37 and a contact jump toward "
                       "the flange root (contact angle 0.024 -> 0.066 within 0.5 mm): its "
                       "gravitational stiffness alone (the figures, secant at 1 and 3 mm) gives "
                       "the bogie a lateral mode at 3.5-4.9 Hz, the band ours rise into. The "
                       "seed gives neither its rail inclination in these runs nor its "
                       "disturbance. Diagnostic (figures equivalent_cone): the same wagon on a "
                       "cone with this pair's tan g_e at 3 mm, which has no contact-angle "
                       "difference, runs within 6-15 % below the seed at every speed; so the "
                       "vehicle's inertia, suspension and creep forces agree with the seed, and "
                       "the gap is this pair's geometry at small amplitude")


@check("dynamics.manchester_curving")
def manchester_curving() -> Check:
    veh = load_vehicle(MANCHESTER)
    v, radius, cant = 45.0, 1200.0, 0.040
    m, d = _build(veh, TRK / "r1200_c40.toml", contact="table", speed=v,
                  speed_mode="prescribed", law=_law(veh, mu0=0.2))
    r = simulate(m, d, 12.0)
    steady = (r.s > 260.0) & (r.s < 760.0)  # the whole vehicle inside the 600 m curve
    side = np.tile([1.0, -1.0], r.y.shape[1] // 2)  # Y is toward each wheel's field side
    total = float((r.y[steady] * side).sum(axis=1).mean())
    phi = math.asin(cant / CANT_BASE)
    need = vehicle_mass(m) * (v * v / radius * math.cos(phi) - 9.81 * math.sin(phi))
    q = r.q[steady].mean(axis=0)
    y = r.y[steady].mean(axis=0)
    figs = {"sum_Y_N": round(total, 1), "m_a_nc_N": round(need, 1),
            "rel_err": round(abs(total / need - 1), 4),
            "wheelset_y_mm": np.round(r.ws_y[steady].mean(axis=0) * 1e3, 2).tolist(),
            "Q_mean_kN": np.round(q / 1e3, 1).tolist(), "Y_mean_kN": np.round(y / 1e3, 1).tolist(),
            "YQ_max": round(float(r.yq[steady].max()), 3),
            "Q_std_max_kN": round(float(r.q[steady].std(axis=0).max() / 1e3), 2),
            "status": r.status}
    # left curve: the right (outer) wheels carry more; quasi-static, no chatter
    ok = (figs["rel_err"] < 0.03 and all(q[1::2] > q[0::2]) and figs["Q_std_max_kN"] < 2.0
          and figs["YQ_max"] < 0.8 and not r.status & F.STATUS_NAN)
    _, ax, save = _plot("dynamics_manchester_curving")
    if ax is not None:
        for k in range(r.ws_y.shape[1]):
            ax.plot(r.s, r.ws_y[:, k] * 1e3, label=f"wheelset {k + 1}")
    _finish(ax, save, figs, xlabel="arc length (m)", ylabel="lateral displacement (mm)",
            title="Manchester wagon, R 1200 m, cant 40 mm, 45 m/s, mu 0.2")
    return Check("dynamics.manchester_curving",
                 "quasi-static balance of the curve (seed 000's R 1200 m / 40 mm / 45 m/s / "
                 "mu 0.2 run; its results are figures only)",
                 "in the curve the lateral rail forces sum to m (V^2/R cos p - g sin p) within "
                 "3 %, outer wheels loaded more, Q steady (std < 2 kN), Y/Q < 0.8",
                 bool(ok), figs)


@check("dynamics.braking")
def braking() -> Check:
    veh = load_vehicle(MANCHESTER)
    figs, ok = {}, True
    _, ax, save = _plot("dynamics_braking")
    v0 = 12.0
    for mu in (0.15, 0.05):  # the brakes' 4 kN m per axle stay below / exceed adhesion
        law = _law(veh, mu0=mu, mu_a=1.0, mu_b=0.0, friction_table=None)
        m, d = _build(veh, _long_tangent(1500.0), contact="table", speed=v0, law=law)
        m.layout.view(d, "in_global")[0, F.GI_BRAKE_DEMAND] = 3.8e5
        stop = {}

        def watch(model, d, t, stop=stop):
            if "t" not in stop and model.state(d)[1] < 0.05:
                stop["t"] = t
            return t > stop.get("t", math.inf) + 2.0  # 2 s at standstill, then end
        r = simulate(m, d, 3.0 * v0 / (mu * 9.81) + 3.0, record_dt=0.01, on_chunk=watch)
        t_stop = stop.get("t", float("nan"))
        a = -np.gradient(r.v, r.t)
        moving = r.v > 0.5
        win = np.convolve(a[moving], np.ones(100) / 100, mode="valid")  # 1 s means
        figs[f"mu_{mu}"] = {"stop_s": round(t_stop, 2), "mean_decel": round(v0 / t_stop, 4),
                            "max_1s_decel": round(float(win.max()), 4),
                            "mu_g": round(mu * 9.81, 4), "final_v": round(float(r.v[-1]), 4),
                            "min_v": round(float(r.v.min()), 4), "status": r.status}
        f = figs[f"mu_{mu}"]
        ok &= (math.isfinite(t_stop) and f["mean_decel"] <= mu * 9.81
               and f["max_1s_decel"] <= mu * 9.81 * 1.01 and f["min_v"] > -0.05
               and not r.status & F.STATUS_NAN)
        if ax is not None:
            ax.plot(r.t, r.v, label=f"mu {mu}: stop {t_stop:.1f} s")
    _finish(ax, save, figs, xlabel="time (s)", ylabel="speed (m/s)",
            title="Manchester wagon braking from 12 m/s, 3.8 bar, constant mu")
    return Check("dynamics.braking",
                 "Coulomb's limit: no train stops faster than mu g",
                 "mean deceleration to standstill <= mu g, 1 s means <= 1.01 mu g (the "
                 "pneumatic fill adds none), standstill reached without running backwards, no "
                 "NaN; mu 0.05 slides the wheels (brake torque above adhesion)", bool(ok), figs)


@check("dynamics.determinism")
def determinism() -> Check:
    figs, ok = {}, True
    finals = {}
    veh = load_vehicle(MANCHESTER)
    for method, dt in (("rk4", 5e-4), ("rk4", 5e-4), ("rk4", 1e-4), ("dopri5", 5e-4)):
        m, d = _build(veh, contact="table", speed=30.0, speed_mode="prescribed",
                      method=method, dt=dt)
        disturb(m, d, 3e-3)
        r = simulate(m, d, 1.0)
        key = f"{method}_{dt:g}"
        if key in finals:
            figs["same_sha256"] = m.sha256(d) == finals[key][1]
            ok &= figs["same_sha256"]
        finals[key] = (r.ws_y[-1].copy(), m.sha256(d))
        ok &= not r.status & F.STATUS_NAN
    ref = finals["rk4_0.0001"][0]
    for key, (y, _) in finals.items():
        figs[f"{key}_dy_um"] = round(float(np.abs(y - ref).max() * 1e6), 3)
    ok &= max(figs[k] for k in figs if k.endswith("_dy_um")) < 50.0
    return Check("dynamics.determinism",
                 "the run itself: the same model and inputs give the same Data buffer",
                 "two runs give one state_sha256; RK4 at 5e-4 s and DOPRI5 at 5e-4 s stay within "
                 "50 um of RK4 at 1e-4 s after 1 s of a 3 mm release at 30 m/s (stable and "
                 "converged at both steps)", bool(ok), figs)
