"""Public benchmarks run in their reference's conventions.

Manchester contact benchmark, case A-2.2 (Shackleton & Iwnicki 2008): wheelset lateral
displacement 0..10 mm with yaw 0..24 mrad and the benchmark's roll per position; each wheel
carries a prescribed vertical load of 10 kN (G = 82 GPa, nu = 0.28 for both bodies, mu 0.3),
Hertz normal contact and a chosen tangential law at the benchmark's rolling speed (2 m/s)
and pitch rate; the wheelset height is solved per wheel as CONTACT does.

Output conventions are CONTACT's (E.A.H. Vollebregt), as in
``simrt/validate/data/manchester_a22_left.csv``: track frame with y to the right and z down
(positive y_ws moves the wheelset toward the right rail; yaw about z down); profile
coordinates as in the profile files (rail measured from the file's origin, wheel from its
flange-back-based origin), mirrored for the left wheel so that they read in the track's y.
The left wheel is reported as in the reference file; the right wheel in the same frame
(unmirrored profiles, so its lateral positions and contact angle change sign).
"""

from __future__ import annotations

import csv
import math
from importlib import resources

import numpy as np
from scipy.optimize import brentq

from simrt.config import MBENCH
from simrt.core import creep
from simrt.core import fields as F
from simrt.core.hertz import ellipse
from simrt.wheelrail.laws import (
    ContactLaw,
    rolling_state,
    strip_rows,
    vertical_force,
    wheel_forces,
)
from simrt.wheelrail.pair_cfg import load_wheelrail
from simrt.wheelrail.placement import LEFT, RIGHT, WheelRail

MBENCH_FZ = 10e3  # N per wheel
MBENCH_G = 82e9  # Pa
MBENCH_NU = 0.28
MBENCH_MU = 0.3


def load_mbench():
    """The Manchester benchmark wheelset (config/wheelrail/mbench_s1002_uic60.toml)."""
    return load_wheelrail(MBENCH)


def a22_cases() -> list[dict]:
    """The 21 wheelset positions of case A-2.2 (inputs of the benchmark), CONTACT units."""
    path = resources.files("simrt.validate") / "data" / "manchester_a22_left.csv"
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    keys = ("y_ws_mm", "yaw_ws_rad", "roll_ws_rad", "vx_mm_s", "vpitch_rad_s")
    return [{"case": int(r["case"]), **{k: float(r[k]) for k in keys}} for r in rows]


def a22_reference() -> list[dict]:
    """CONTACT's left-wheel results of case A-2.2 (one row per patch)."""
    path = resources.files("simrt.validate") / "data" / "manchester_a22_left.csv"
    with path.open() as fh:
        return [{k: (v if k == "side" else float(v)) for k, v in r.items()}
                for r in csv.DictReader(fh)]


MBENCH_STRIP = 0.2e-3  # m: CONTACT's grid in the benchmark (DX = DS = 0.2 mm)


def mbench_law(law: str = "fastsim", contact_model: str = "hertz") -> ContactLaw:
    """The benchmark's contact: mu 0.3 (constant), G 82 GPa, nu 0.28; static, so no damping;
    non-Hertzian models on CONTACT's 0.2 mm strips."""
    return ContactLaw.preset(law, mu0=MBENCH_MU, shear_modulus_pa=MBENCH_G, poisson=MBENCH_NU,
                             damping_ns_m=0.0, fastsim_nx=40, fastsim_ny=40,
                             contact_model=contact_model, strip_m=MBENCH_STRIP)


def a22_right_reference() -> list[dict]:
    """CONTACT's right-wheel KPEC, ANALYN and exact rows at y = 0, 0.5, 5 mm."""
    path = resources.files("simrt.validate") / "data" / "manchester_a22_right_kpec_analyn.csv"
    with path.open() as fh:
        return [{k: (v if k == "method" else float(v)) for k, v in r.items()}
                for r in csv.DictReader(fh)]


def solve_load(wr: WheelRail, law: ContactLaw, side: int, y: float, roll: float, yaw: float,
               v: float, spin: float, fz: float) -> float:
    """Wheelset height z (m) at which the wheel's vertical contact force (normal and
    tangential parts) equals fz (N)."""
    def f(z):
        pose = wr.pose(side, y, z, roll, yaw)
        v_o, w = rolling_state(side, pose, v, spin)
        p, fo = wheel_forces(wr, law, side, pose, v_o, w, v)
        return vertical_force(p, fo) - fz

    z0 = wr.touch_height(side, y, roll, yaw)
    return brentq(f, z0 - 2e-3, z0, xtol=1e-12)


def manchester_contact(wr: WheelRail, law: str = "fastsim", fz: float = MBENCH_FZ,
                       contact_model: str = "hertz", cases: list[int] | None = None,
                       sides: tuple[str, ...] = ("left", "right")) -> list[dict]:
    """Contact patches of both wheels for the 21 positions of A-2.2 (list of dicts); cases
    and sides select some of them."""
    cl = mbench_law(law, contact_model)
    out = []
    for c in a22_cases():
        if cases is not None and c["case"] not in cases:
            continue
        # CONTACT (y right, yaw about z down) -> ISO 8855 track frame (y left, z up)
        y, yaw, roll = -c["y_ws_mm"] * 1e-3, -c["yaw_ws_rad"], c["roll_ws_rad"]
        v, spin = c["vx_mm_s"] * 1e-3, -c["vpitch_rad_s"]
        for side, name in ((LEFT, "left"), (RIGHT, "right")):
            if name not in sides:
                continue
            s = wr.side(side)
            z = solve_load(wr, cl, side, y, roll, yaw, v, spin, fz)
            pose = wr.pose(side, y, z, roll, yaw)
            v_o, w = rolling_state(side, pose, v, spin)
            patches, forces = wheel_forces(wr, cl, side, pose, v_o, w, v)
            refs = _gap_centres(strip_rows(wr, len(patches)), len(patches)) \
                if contact_model != "hertz" else [None] * len(patches)
            m = -1.0 if side == LEFT else 1.0  # side-local lateral -> CONTACT y (right)
            sgn = float(side)  # pseudo-scalars (spin) and CONTACT's in-plane y axis
            for k, (p, q) in enumerate(zip(patches, forces, strict=True), 1):
                out.append({
                    "case": c["case"], "side": name, "patch": k, "law": law,
                    "contact_model": contact_model,
                    "y_ws_mm": c["y_ws_mm"], "yaw_ws_rad": c["yaw_ws_rad"],
                    "roll_ws_rad": c["roll_ws_rad"], "z_ws_mm": -(z - s.r0) * 1e3,
                    "xcp_tr_mm": (pose[F.Q_X] + p[F.P_X]) * 1e3,
                    "ycp_tr_mm": m * (s.y_rail0 + p[F.P_Y_RAIL]) * 1e3,
                    "zcp_tr_mm": -(s.z_rail0 + p[F.P_Z_RAIL]) * 1e3,
                    "delta_cp_rad": -m * p[F.P_ANGLE],
                    "ycp_rail_mm": m * p[F.P_Y_RAIL] * 1e3,
                    # CONTACT's reference marker: the squared-gap weighted centre (strips)
                    "ycp_ref_mm": m * (p[F.P_Y_RAIL] if refs[k - 1] is None
                                       else refs[k - 1]) * 1e3,
                    "zcp_rail_mm": -p[F.P_Z_RAIL] * 1e3,
                    "ycp_wheel_mm": m * (p[F.P_Y_WHEEL] + s.eta_shift) * 1e3,
                    "zcp_wheel_mm": (p[F.P_RADIUS] - s.r0 + s.h_shift) * 1e3,
                    "rolling_radius_mm": p[F.P_RADIUS] * 1e3,
                    "approach_mm": p[F.P_PEN] * 1e3,
                    # CONTACT: creepages of the rail relative to the wheel, forces on the rail
                    "cksi": -q[F.C_XI], "ceta": sgn * q[F.C_ETA],
                    "cphi_per_mm": sgn * q[F.C_PHI] * 1e-3,
                    "fn_N": q[F.C_FN], "fx_N": -q[F.C_FX], "fs_N": sgn * q[F.C_FY],
                    "mn_Nmm": sgn * q[F.C_MZ] * 1e3,
                    "pmax_MPa": q[F.C_PMAX] * 1e-6,
                    "a_mm": q[F.C_A] * 1e3, "b_mm": q[F.C_B] * 1e3,
                    "area_mm2": math.pi * q[F.C_A] * q[F.C_B] * 1e6,
                    "mu": q[F.C_MU], "power_W": q[F.C_POWER], "tgamma_N": q[F.C_TGAMMA],
                    "status": int(q[F.C_STATUS]),
                })
    return out


def _gap_centres(rows: np.ndarray, n: int) -> list[float]:
    """Per patch the lateral rail position (m) weighted by the integral over x of the
    squared interpenetration, (16/15) (-h)^2.5 / sqrt(A) per strip (CONTACT's
    compute_wgt_center_1d with squared-gap weights)."""
    out = []
    for r in range(n):
        s = rows[(rows[:, -1] == r) & (rows[:, F.SR_H] < 0)]
        w = (-s[:, F.SR_H]) ** 2.5 / np.sqrt(s[:, F.SR_A_CURV])
        out.append(float(np.sum(w * s[:, F.SR_Y]) / np.sum(w)) if len(s) else float("nan"))
    return out


def law_only_a22(law: str) -> list[dict]:
    """The tangential law alone at CONTACT's own creepages and normal force (left wheel).

    The ellipse comes from this project's curvatures at the reference's approach; this
    separates the law from the geometry (a 0.1 mm shift of the contact point changes the
    small longitudinal creepage of the tread cases by several per cent).
    """
    cl = mbench_law(law)
    prm = cl.params()
    wr, _ = load_mbench()
    out = []
    for r in a22_reference():
        y, yaw, roll = -r["y_ws_mm"] * 1e-3, -r["yaw_ws_rad"], r["roll_ws_rad"]
        z = wr.touch_height(LEFT, y, roll, yaw, penetration=r["approach_mm"] * 1e-3)
        p = wr.contact(LEFT, y, z, roll, yaw)[0]
        a1, b1, _ = ellipse(0.5 * p[F.P_K_WX], max(0.5 * (p[F.P_K_WY] + p[F.P_K_RY]), 1e-3),
                            prm[F.L_E_STAR])
        n = r["fn_N"]
        a, b = a1 * n ** (1 / 3), b1 * n ** (1 / 3)
        fx, fy, mz, st = creep.tangential(
            int(prm[F.L_LAW]), a, b, -r["cksi"], r["ceta"], r["cphi_per_mm"] * 1e3, n, MBENCH_MU,
            MBENCH_G, MBENCH_NU, cl.fastsim_nx, cl.fastsim_ny, cl.polach_ka, cl.polach_ks)
        out.append({"case": int(r["case"]), "fx_N": -fx, "fs_N": fy, "mn_Nmm": mz * 1e3,
                    "pmax_MPa": 3 * n / (2 * math.pi * a * b) * 1e-6, "status": st})
    return out


def compare_a22_left(rows: list[dict]) -> dict:
    """Deviation of the left wheel from CONTACT's reference per case (single patch)."""
    ref = {int(r["case"]): r for r in a22_reference()}
    mine = {}
    for r in rows:
        if r["side"] == "left":
            mine.setdefault(r["case"], []).append(r)
    cases = []
    for case, rr in sorted(ref.items()):
        got = mine.get(case, [])
        if len(got) != 1:
            cases.append({"case": case, "patches": len(got)})
            continue
        g = got[0]
        cases.append({
            "case": case, "patches": 1, "y_ws_mm": rr["y_ws_mm"],
            "d_ycp_rail_mm": g["ycp_rail_mm"] - rr["ycp_rail_mm"],
            "d_ycp_wheel_mm": g["ycp_wheel_mm"] - rr["ycp_wheel_mm"],
            "d_delta_mrad": (g["delta_cp_rad"] - rr["delta_cp_rad"]) * 1e3,
            "d_approach_pct": 100 * (g["approach_mm"] / rr["approach_mm"] - 1),
            "d_z_ws_um": (g["z_ws_mm"] - rr["z_ws_mm"]) * 1e3,
            **{f"d_{k}_pct": 100 * (g[k] / rr[k] - 1) for k in ("fn_N", "pmax_MPa")},
            **{f"d_{k}": g[k] - rr[k] for k in ("fx_N", "fs_N")},
        })
    return {"cases": cases}


def as_array(rows: list[dict], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows])
