"""``simrt contact-patch``: one wheel's contact patches, their strips, pressure and slip."""

from __future__ import annotations

from simrt.apps.cli._common import bad_input, dump, number
from simrt.config import MBENCH
from simrt.core import fields as F


def add_subparser(sub) -> None:
    c = sub.add_parser("contact-patch", help="one wheel's contact patches: shape, pressure, "
                                             "adhesion and slip areas (strips)")
    c.add_argument("--y-mm", type=number("mm", -15, 15), default=0.0,
                   help="wheelset lateral displacement (mm, ISO y: to the left)")
    c.add_argument("--yaw-mrad", type=number("mrad", -50, 50), default=0.0)
    c.add_argument("--side", choices=["left", "right"], default="right")
    c.add_argument("--fz-n", type=number("N", 0, 1e6, lo_open=True), default=10e3,
                   help="vertical wheel load (N); the height is solved for it")
    c.add_argument("--contact-model", choices=F.choices(F.LAW_FIELDS, "model"),
                   default="analyn")
    c.add_argument("--strip-mm", type=number("mm", 0.05, 2.0), default=0.2,
                   help="strip width (mm; a multiple of the profiles' 0.1 mm grid)")
    c.add_argument("--speed-kmh", type=number("km/h", 0, 500, lo_open=True), default=7.2)
    c.add_argument("--config", default=str(MBENCH), help="wheel-rail TOML")
    c.add_argument("--plot")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_contact_patch)


def patch_report(a) -> dict:
    """The wheel's patches and strips at the pose the arguments give (dict for JSON)."""
    import numpy as np

    from simrt.validate.manchester import mbench_law, solve_load
    from simrt.wheelrail.laws import ContactLaw, rolling_state, strip_rows, wheel_forces
    from simrt.wheelrail.pair_cfg import load_wheelrail
    from simrt.wheelrail.placement import LEFT, RIGHT

    wr, _ = load_wheelrail(a.config)
    with bad_input(ValueError):  # the benchmark's material and friction (mu 0.3, 82 GPa)
        law = ContactLaw(**{**mbench_law("fastsim", a.contact_model).model_dump(),
                            "strip_m": a.strip_mm * 1e-3})
    side = LEFT if a.side == "left" else RIGHT
    y, yaw = a.y_mm * 1e-3, a.yaw_mrad * 1e-3
    roll, _ = wr.rigid(y, yaw)
    v = a.speed_kmh / 3.6
    spin = v / wr.side(side).r0
    z = solve_load(wr, law, side, y, roll, yaw, v, spin, a.fz_n)
    pose = wr.pose(side, y, z, roll, yaw)
    v_o, w = rolling_state(side, pose, v, spin)
    p, f = wheel_forces(wr, law, side, pose, v_o, w, v)
    out = {"side": a.side, "y_mm": a.y_mm, "yaw_mrad": a.yaw_mrad, "roll_mrad": roll * 1e3,
           "fz_N": a.fz_n, "contact_model": a.contact_model, "strip_mm": a.strip_mm,
           "patches": []}
    for k in range(len(p)):
        out["patches"].append({
            "y_rail_mm": p[k, F.P_Y_RAIL] * 1e3, "angle_rad": p[k, F.P_ANGLE],
            "approach_mm": p[k, F.P_PEN] * 1e3, "fn_N": f[k, F.C_FN], "fx_N": f[k, F.C_FX],
            "fy_N": f[k, F.C_FY], "mz_Nm": f[k, F.C_MZ], "pmax_MPa": f[k, F.C_PMAX] * 1e-6,
            "area_mm2": np.pi * f[k, F.C_A] * f[k, F.C_B] * 1e6,
            "a_mm": f[k, F.C_A] * 1e3, "b_mm": f[k, F.C_B] * 1e3})
    if a.contact_model != "hertz":
        st = strip_rows(wr, len(p))
        out["strips"] = [{"patch": int(r[-1]), **{n: float(r[i]) for i, (n, *_)
                                                  in enumerate(F.STRIP_FIELDS)}}
                         for r in st]
    return out


def cmd_contact_patch(a) -> int:
    rep = patch_report(a)
    if a.plot:
        from simrt.apps.plots import contact_patch_plot

        contact_patch_plot(a.plot, rep)
    if a.json:
        dump(rep)
        return 0
    print(f"{rep['side']} wheel, y {rep['y_mm']:g} mm, yaw {rep['yaw_mrad']:g} mrad, "
          f"{rep['fz_N']:.0f} N, {rep['contact_model']}")
    for k, q in enumerate(rep["patches"], 1):
        print(f"  patch {k}: y_rail {q['y_rail_mm']:8.3f} mm  angle {q['angle_rad']:.4f}  "
              f"Fn {q['fn_N']:8.1f} N  Fx {q['fx_N']:8.1f}  Fy {q['fy_N']:8.1f}  "
              f"pmax {q['pmax_MPa']:7.1f} MPa  area {q['area_mm2']:6.2f} mm2")
    for s in rep.get("strips", []):
        if s["half"] > 0:
            bar = "#" * int(round(20 * s["slip"])) + "." * (20 - int(round(20 * s["slip"])))
            print(f"    y {s['y'] * 1e3:8.2f} mm  half {s['half'] * 1e3:5.2f} mm  "
                  f"p0 {s['p0'] * 1e-6:7.1f} MPa  slip {bar}")
    return 0
