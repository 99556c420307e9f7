"""PNG plots for people: contact geometry, conicity, benchmarks (matplotlib, no screen)."""

from __future__ import annotations

import numpy as np

from simrt.core import fields as F
from simrt.figures import plt
from simrt.figures import save as _save
from simrt.wheelrail.conicity import equivalent_conicity
from simrt.wheelrail.placement import RIGHT


def conicity_plot(path, y_mm, dr_mm, cf=None, amplitudes=None):
    """delta_r(y) and tan(gamma_e) vs amplitude."""
    amps = amplitudes if amplitudes is not None else np.arange(0.5, min(-y_mm[0], y_mm[-1]), 0.1)
    con = []
    for a in amps:
        try:
            con.append(equivalent_conicity(y_mm, dr_mm, a))
        except ValueError:
            con.append(np.nan)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(y_mm, dr_mm)
    ax[0].set(xlabel="lateral displacement y (mm, toward the right rail)",
              ylabel="delta r = r_right - r_left (mm)", title="rolling-radius difference")
    ax[0].grid(True)
    ax[1].plot(amps, con)
    ax[1].set(xlabel="wheelset amplitude (mm)", ylabel="tan(gamma_e)",
              title="equivalent conicity (EN 15302, integration)")
    ax[1].grid(True)
    return _save(fig, path)


def contact_functions_plot(path, cf):
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(cf.y_mm, cf.delta_r_mm)
    ax[0, 0].set(ylabel="delta r (mm)", title="rolling-radius difference r_R - r_L")
    ax[0, 1].plot(cf.y_mm, np.degrees(cf.angle_left_rad), label="left")
    ax[0, 1].plot(cf.y_mm, np.degrees(cf.angle_right_rad), label="right")
    ax[0, 1].set(ylabel="contact angle (deg)", title="contact angle (> 0 toward the flange)")
    ax[0, 1].legend()
    ax[1, 0].plot(cf.y_mm, cf.roll_rad * 1e3)
    ax[1, 0].set(ylabel="roll (mrad)", title="wheelset roll (ISO, > 0 lifts the left wheel)")
    ax[1, 1].plot(cf.y_mm, cf.y_wheel_left_mm, label="left wheel")
    ax[1, 1].plot(cf.y_mm, cf.y_wheel_right_mm, label="right wheel")
    ax[1, 1].plot(cf.y_mm, cf.y_rail_left_mm, "--", label="left rail")
    ax[1, 1].plot(cf.y_mm, cf.y_rail_right_mm, "--", label="right rail")
    ax[1, 1].set(ylabel="contact position (mm, field side +)", title="contact positions")
    ax[1, 1].legend(fontsize=8)
    for a in ax.flat:
        a.set_xlabel("lateral displacement y (mm, toward the right rail)")
        a.grid(True)
    return _save(fig, path)


def section_plot(path, wr, cases_mm=(0.0, 4.0, 8.0)):
    """Right wheel over the right rail (side-local, mm) with its contact points."""
    s = wr.side(RIGHT)
    fig, axes = plt.subplots(1, len(cases_mm), figsize=(5 * len(cases_mm), 3.2))
    for ax, y in zip(np.atleast_1d(axes), cases_mm, strict=True):
        roll, z, _, pr = wr.rigid_contact(-y * 1e-3, 0.0)
        pose = wr.pose(RIGHT, -y * 1e-3, z, roll, 0.0)
        eta = s.wheel.y
        # wheel bottom line in the rail frame, no yaw: P = O + eta e + R a
        cr, sr = np.cos(pose[F.Q_ROLL]), np.sin(pose[F.Q_ROLL])
        rad = s.r0 + s.wheel.data[0]
        wy = pose[F.Q_Y] + eta * cr + rad * sr
        wz = pose[F.Q_Z] + eta * sr - rad * cr
        ax.plot(s.rail.y * 1e3, s.rail.data[0] * 1e3, label="rail")
        ax.plot(wy * 1e3, wz * 1e3, label="wheel")
        for p in pr:
            ax.plot(p[F.P_Y_RAIL] * 1e3, p[F.P_Z_RAIL] * 1e3, "ko")
        ax.set(title=f"right wheel, y = {y:g} mm toward it", xlabel="rail y (mm, field +)",
               ylabel="z (mm)", xlim=(-45, 45), ylim=(-30, 8))
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True)
        ax.legend(fontsize=8)
    return _save(fig, path)


def a22_plot(path, rows, reference=None):
    """Manchester A-2.2: rail contact position and contact angle per case, both wheels."""
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for side, mk in (("left", "o"), ("right", "s")):
        rr = [r for r in rows if r["side"] == side]
        y = [r["y_ws_mm"] for r in rr]
        ax[0].plot(y, [r["ycp_rail_mm"] for r in rr], mk, ms=4, label=f"simrt {side}")
        ax[1].plot(y, [r["delta_cp_rad"] for r in rr], mk, ms=4, label=f"simrt {side}")
    if reference:
        y = [r["y_ws_mm"] for r in reference]
        ax[0].plot(y, [r["ycp_rail_mm"] for r in reference], "k+", label="CONTACT left")
        ax[1].plot(y, [r["delta_cp_rad"] for r in reference], "k+", label="CONTACT left")
    ax[0].set(xlabel="y_ws (mm)", ylabel="ycp_rail (mm)", title="A-2.2 rail contact position")
    ax[1].set(xlabel="y_ws (mm)", ylabel="delta_cp (rad)", title="A-2.2 contact angle")
    for a in ax:
        a.grid(True)
        a.legend(fontsize=8)
    return _save(fig, path)


def creep_curve_plot(path, curves):
    """Force-creepage curves (normalised by the normal force); spin moment when present."""
    with_mz = any(np.abs(c["mz_Nm"]).max() > 1e-6 for c in curves)
    fig, axes = plt.subplots(1, 2 if with_mz else 1, figsize=(11 if with_mz else 6, 4))
    ax = np.atleast_1d(axes)
    spin = curves[0]["direction"] == "spin"
    for c in curves:
        x = np.asarray(c["creepage"]) * (1 if spin else 100)
        f = -np.asarray(c["fx_N"] if c["direction"] == "long" else c["fy_N"]) / c["fz_N"]
        ax[0].plot(x, f, label=c["law"])
        if with_mz:
            ax[1].plot(x, np.asarray(c["mz_Nm"]), label=c["law"])
    xl = f"{curves[0]['direction']} creepage ({'1/m' if spin else '%'})"
    ax[0].set(xlabel=xl, ylabel="creep force / normal force",
              title=f"creep force, Fz = {curves[0]['fz_N'] / 1e3:g} kN (rail on wheel, -)")
    if with_mz:
        ax[1].set(xlabel=xl, ylabel="Mz (N m)", title="spin moment")
    for a in ax:
        a.grid(True)
        a.legend(fontsize=8)
    return _save(fig, path)


def a22_forces_plot(path, rows, reference):
    """Manchester A-2.2 left wheel: normal and tangential forces vs CONTACT."""
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    rr = [r for r in rows if r["side"] == "left"]
    y = [r["y_ws_mm"] for r in rr]
    yr = [r["y_ws_mm"] for r in reference]
    for a, key, title in zip(ax, ("fx_N", "fs_N", "pmax_MPa"),
                             ("Fx on the rail (N)", "Fs on the rail (N)", "pmax (MPa)"),
                             strict=True):
        a.plot(y, [r[key] for r in rr], "o", ms=4, label=f"simrt ({rr[0]['law']})")
        a.plot(yr, [r[key] for r in reference], "k+", label="CONTACT")
        a.set(xlabel="y_ws (mm)", title=f"A-2.2 left wheel: {title}")
        a.grid(True)
        a.legend(fontsize=8)
    return _save(fig, path)


def run_plot(path, model, r, title: str = ""):
    """Time histories of a vehicle run: wheelset lateral, Q, Y, Y/Q, speed."""
    ws_names = [model.body_names[int(model.M.wheelsets[w, F.W_BODY])]
                for w in range(model.M.wheelsets.shape[0])]
    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for k, n in enumerate(ws_names):
        ax[0, 0].plot(r.t, r.ws_y[:, k] * 1e3, lw=0.8, label=n)
        ax[0, 1].plot(r.t, r.ws_yaw[:, k] * 1e3, lw=0.8, label=n)
    ax[0, 0].set(ylabel="lateral displacement (mm)", title="wheelsets (track frame)")
    ax[0, 1].set(ylabel="yaw (mrad)", title="wheelset yaw")
    ax[0, 0].legend(fontsize=7)
    for k in range(r.q.shape[1]):
        lab = f"{ws_names[k // 2]}.{'LR'[k % 2]}"
        ax[1, 0].plot(r.t, r.q[:, k] / 1e3, lw=0.7, label=lab)
        ax[1, 1].plot(r.t, r.y[:, k] / 1e3, lw=0.7, label=lab)
        ax[2, 0].plot(r.t, r.yq[:, k], lw=0.7, label=lab)
    ax[1, 0].set(ylabel="Q (kN)", title="vertical wheel force")
    ax[1, 1].set(ylabel="Y (kN)", title="lateral wheel force (track plane)")
    ax[2, 0].set(ylabel="Y/Q (flange +)", xlabel="time (s)", title="derailment quotient")
    ax[1, 0].legend(fontsize=6, ncol=2)
    ax[2, 1].plot(r.t, r.v)
    ax[2, 1].set(ylabel="speed (m/s)", xlabel="time (s)", title="vehicle speed")
    for a in ax.flat:
        a.grid(True)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def contact_patch_plot(path, rep: dict) -> None:
    """Patch shape (strips as segments along x), pressure, and the slip area (CONTACT's
    character picture as a figure) from ``contact_patch.patch_report``."""
    fig, (ax, axp) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                  gridspec_kw={"height_ratios": [2, 1]})
    strips = [s for s in rep.get("strips", []) if s["half"] > 0]
    if strips:
        pmax = max(s["p0"] for s in strips)
        cmap = plt.get_cmap("viridis")
        for s in strips:
            y = s["y"] * 1e3
            x0, h = s["x"] * 1e3, s["half"] * 1e3
            lead = h * (1 - 2 * s["slip"])  # FASTSIM: adhesion at the leading edge
            ax.plot([y, y], [x0 - h, x0 + h], color=cmap(s["p0"] / pmax), lw=3)
            ax.plot([y, y], [x0 - h, x0 + lead], color="red", lw=1)
        axp.plot([s["y"] * 1e3 for s in strips], [s["p0"] * 1e-6 for s in strips], "o-", ms=2)
        sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, pmax * 1e-6))
        fig.colorbar(sm, ax=ax, label="strip peak pressure (MPa)")
    else:  # Hertz: the ellipses
        t = np.linspace(0, 2 * np.pi, 100)
        for q in rep["patches"]:
            ax.plot(q["y_rail_mm"] + q["b_mm"] * np.cos(t), q["a_mm"] * np.sin(t))
            axp.plot([q["y_rail_mm"]], [q["pmax_MPa"]], "o")
    ax.set(ylabel="x (mm, rolling direction)",
           title=f"{rep['side']} wheel, y {rep['y_mm']:g} mm, yaw {rep['yaw_mrad']:g} mrad, "
                 f"{rep['fz_N']:.0f} N, {rep['contact_model']} (red: slip)")
    axp.set(xlabel="lateral position on the rail profile (mm)", ylabel="p0 (MPa)")
    for a in (ax, axp):
        a.grid(True)
    _save(fig, path)
