"""Contact laws: validated parameters -> the core's parameter row; forces of one wheel.

A law is chosen per vehicle config (``[contact]`` in a vehicle or wheel-rail TOML) by name:
``kalker`` (linear, unsaturated), ``kalker-she`` (Shen-Hedrick-Elkins saturation),
``fastsim`` (Kalker's simplified theory) or ``polach``. Friction is either
mu0 [(1-A) e^(-B w) + A] (A = 1: constant) or a table of mu against slip speed. Polach's
published parameter sets (Polach 2005, Wear 258, Table 2) ship as ``polach-dry`` and
``polach-wet`` presets.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from simrt.config import Strict
from simrt.core import contact as K
from simrt.core import fields as F
from simrt.core import strips as S
from simrt.core.adhesion import friction
from simrt.core.creep import LAW_NAMES, tangential
from simrt.core.dynamics import GAP_MARGIN  # the minima a run keeps seed the strips
from simrt.core.hertz import combined_modulus, ellipse
from simrt.wheelrail import wear_sets
from simrt.wheelrail.placement import WheelRail

# Polach (2005), Table 2: recommended parameters for dry and wet rails.
POLACH_SETS = {
    "polach-dry": dict(polach_ka=1.00, polach_ks=0.40, mu0=0.55, mu_a=0.40, mu_b=0.60),
    "polach-wet": dict(polach_ka=0.30, polach_ks=0.10, mu0=0.30, mu_a=0.40, mu_b=0.20),
}


class ContactLaw(Strict):
    """Tangential law, friction and material of one wheel-rail contact (SI)."""

    law: Literal["kalker", "kalker-she", "fastsim", "polach"] = "fastsim"
    mu0: Annotated[float, Field(ge=0.0, le=2.0)] = 0.3
    mu_a: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    mu_b: Annotated[float, Field(ge=0.0)] = 0.0
    friction_table: list[tuple[float, float]] | None = None  # (slip speed m/s, mu)
    shear_modulus_pa: Annotated[float, Field(gt=1e9, lt=1e12)] = 82e9
    poisson: Annotated[float, Field(ge=0.0, le=0.5)] = 0.28
    damping_ns_m: Annotated[float, Field(ge=0.0)] = 1e4
    v_reg_m_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.1
    fastsim_nx: Annotated[int, Field(ge=2, le=400)] = 20
    fastsim_ny: Annotated[int, Field(ge=2, le=400)] = 20
    polach_ka: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    polach_ks: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    adh_mu_low: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    adh_e_rec_j: Annotated[float, Field(ge=0.0)] = 0.0
    contact_model: Literal["hertz", "analyn", "kpec"] = "hertz"
    # strips: at most 1 mm, so a 3 mm wide flange-root patch still has 3 strips in contact
    strip_m: Annotated[float, Field(ge=0.05e-3, le=1e-3)] = 0.5e-3
    # wear per contact element (simrt.core.wearlaw; coefficient sets: wear_sets)
    wear_law: Literal["off", "archard", "usfd", "energy"] = "off"
    wear_set: str | None = None
    wear_coefficients: dict[str, Annotated[float, Field(allow_inf_nan=False)]] = {}
    wear_rail: bool = False
    wear_nx: Annotated[int, Field(ge=2, le=100)] = 10  # Hertz patches: the wear pass
    wear_ny: Annotated[int, Field(ge=2, le=100)] = 10
    # creep-stiff modes beyond the step (below ~10 m/s at 0.5 ms): bounded (simrt.core.stiff)
    low_speed: Literal["bounded", "explicit"] = "bounded"

    @model_validator(mode="after")
    def _table(self):
        t = self.friction_table
        if t is not None:
            w = [p[0] for p in t]
            if len(t) < 2 or any(b <= a for a, b in zip(w[:-1], w[1:], strict=True)):
                raise ValueError("friction_table: at least 2 rows with strictly increasing "
                                 "slip speed")
            if any(p[0] < 0 or not 0 <= p[1] <= 2 for p in t):
                raise ValueError("friction_table: slip speed >= 0 and 0 <= mu <= 2")
        return self

    @model_validator(mode="after")
    def _wear(self):
        c = wear_sets.coefficients(self.wear_law, self.wear_set, self.wear_coefficients)
        if any(v <= 0 for k, v in c.items() if k not in ("usfd_b3",)):
            bad = next(k for k, v in c.items() if v <= 0 and k != "usfd_b3")
            raise ValueError(f"wear_coefficients.{bad}: must be > 0")
        if "wear_v1" in c and not c["wear_v1"] < c["wear_v2"]:
            raise ValueError("wear_coefficients: wear_v1 must be below wear_v2")
        if "usfd_t1" in c and not c["usfd_t1"] < c["usfd_t2"]:
            raise ValueError("wear_coefficients: usfd_t1 must be below usfd_t2")
        return self

    @classmethod
    def preset(cls, name: str, **kw) -> ContactLaw:
        """A Polach parameter set ('polach-dry' / 'polach-wet') or a plain law name."""
        if name in POLACH_SETS:
            return cls(law="polach", **{**POLACH_SETS[name], **kw})
        return cls(law=name, **kw)

    def params(self) -> np.ndarray:
        """The core's parameter row (LAW_FIELDS)."""
        p = np.zeros(F.N_LAW)
        p[F.L_LAW] = LAW_NAMES.index(self.law)
        p[F.L_MU0], p[F.L_MU_A], p[F.L_MU_B] = self.mu0, self.mu_a, self.mu_b
        p[F.L_FRICTION] = 1.0 if self.friction_table else 0.0
        p[F.L_G_MOD], p[F.L_NU] = self.shear_modulus_pa, self.poisson
        p[F.L_E_STAR] = combined_modulus(self.shear_modulus_pa, self.poisson)
        p[F.L_DAMPING], p[F.L_V_REG] = self.damping_ns_m, self.v_reg_m_s
        p[F.L_FASTSIM_NX], p[F.L_FASTSIM_NY] = self.fastsim_nx, self.fastsim_ny
        p[F.L_POLACH_KA], p[F.L_POLACH_KS] = self.polach_ka, self.polach_ks
        p[F.L_ADH_MU_LOW], p[F.L_ADH_E_REC] = self.adh_mu_low, self.adh_e_rec_j
        p[F.L_MODEL] = F.code(F.LAW_FIELDS, "model", self.contact_model)
        p[F.L_STRIP] = self.strip_m
        p[F.L_WEAR] = F.code(F.LAW_FIELDS, "wear", self.wear_law)
        for k, v in wear_sets.coefficients(self.wear_law, self.wear_set,
                                           self.wear_coefficients).items():
            p[getattr(F, "L_" + k.upper())] = v
        p[F.L_WEAR_RAIL] = float(self.wear_rail)
        p[F.L_WEAR_NX], p[F.L_WEAR_NY] = self.wear_nx, self.wear_ny
        p[F.L_LOW_SPEED] = F.code(F.LAW_FIELDS, "low_speed", self.low_speed)
        return p

    def table(self) -> np.ndarray:
        """Friction table (2, n) for the core (n = 0 without one)."""
        if not self.friction_table:
            return np.zeros((2, 0))
        return np.ascontiguousarray(np.array(self.friction_table, float).T)


def rolling_state(side: int, pose: np.ndarray, v: float, spin: float,
                  yaw_rate: float = 0.0, lateral_v: float = 0.0):
    """Side-local velocity of the wheel origin and angular velocity of the wheel.

    The wheel moves at v (m/s) along the track and turns at spin (rad/s, > 0 rolling
    forward) about its axle, whose direction follows the pose's roll and yaw; yaw_rate
    (rad/s) and lateral_v (m/s, ISO y) are the wheelset's (small-angle rigid body, the
    origin's velocity from the yaw rate is neglected here). The angular velocity is a
    pseudo-vector: a right wheel's mirror image turns the same way as a left wheel.
    """
    cr, sr = np.cos(pose[F.Q_ROLL]), np.sin(pose[F.Q_ROLL])
    cy, sy = np.cos(pose[F.Q_YAW]), np.sin(pose[F.Q_YAW])
    axle = np.array([-sy * cr, cy * cr, sr])
    v_o = np.array([v, side * lateral_v, 0.0])
    w = spin * axle + np.array([0.0, 0.0, side * yaw_rate])
    return v_o, w


def wheel_forces(wr: WheelRail, law: ContactLaw, side: int, pose: np.ndarray,
                 v_o: np.ndarray, w: np.ndarray, v_roll: float, energy: float = 0.0,
                 degraded_zone: bool = False, patches: np.ndarray | None = None):
    """Patches and their forces (N_FORCE rows) for one wheel at a side-local pose.

    With a non-Hertzian ``contact_model`` the search's patches seed the strip regions
    (``simrt.core.strips``) and each region is one patch; ``strips`` then holds the wheel's
    strip storage (``strip_rows`` reads it)."""
    p = wr.search(side, pose, gap_max=0.0 if law.contact_model == "hertz" else GAP_MARGIN) \
        if patches is None else patches
    prm, tab = law.params(), law.table()
    out = np.zeros((max(len(p), 1), F.N_FORCE))
    if law.contact_model != "hertz":
        pr = np.zeros((max(len(p), 1), F.N_PATCH))
        pr[:len(p)] = p
        n, _ = S.wheel(wr.side(side).pair(), pr, len(p), pose, v_o, w, v_roll, prm, tab,
                       energy, degraded_zone, wr.strip_work, pr, out, law.wear_law != "off")
        return pr[:n], out[:n]
    for k in range(len(p)):
        K.patch(p[k], pose, v_o, w, v_roll, prm, tab, energy, degraded_zone, out[k])
    return p, out[:len(p)]


def strip_rows(wr: WheelRail, n: int) -> np.ndarray:
    """The strips of the last non-Hertzian ``wheel_forces`` call that gave n patches (rows
    STRIP_FIELDS, a column appended: the patch's index)."""
    st, _, reg = S.views(wr.strip_work)
    rows = []
    for r in range(n):
        f, last = int(reg[r, 0]), int(reg[r, 1])
        rows.append(np.column_stack([st[f:last + 1], np.full(last - f + 1, r)]))
    return np.vstack(rows) if rows else np.zeros((0, F.N_STRIP + 1))


def vertical_force(patches: np.ndarray, forces: np.ndarray) -> float:
    """Vertical force (N, up) of the rail on the wheel: N cos d + Fy sin d summed."""
    if len(patches) == 0:
        return 0.0
    c, s = np.cos(patches[:, F.P_ANGLE]), np.sin(patches[:, F.P_ANGLE])
    return float(np.sum(forces[:, F.C_FN] * c + forces[:, F.C_FY] * s))


def creep_curve(law: ContactLaw, fz: float, creep: np.ndarray, direction: str = "long",
                speed: float = 10.0, a: float | None = None, b: float | None = None,
                wheel_radius: float = 0.46, rail_crown: float = 0.30) -> dict:
    """Force-creepage curve of one law: Fx, Fy, Mz (rail on wheel) over creepages.

    direction: 'long' (xi), 'lat' (eta) or 'spin' (phi, 1/m). The ellipse is Hertz's for a
    wheel of wheel_radius on a rail crown of rail_crown (m) under fz, unless a, b are given.
    speed (m/s) sets the slip speed of falling-friction laws.
    """
    prm, tab = law.params(), law.table()
    if a is None or b is None:
        a1, b1, _ = ellipse(0.5 / wheel_radius, 0.5 / rail_crown, prm[F.L_E_STAR])
        a, b = a1 * fz ** (1 / 3), b1 * fz ** (1 / 3)
    out = {"law": law.law, "fz_N": fz, "mu0": law.mu0, "direction": direction,
           "a_mm": a * 1e3, "b_mm": b * 1e3, "speed_m_s": speed, "creepage": [],
           "fx_N": [], "fy_N": [], "mz_Nm": [], "mu": [], "status": []}
    for c in np.asarray(creep, float):
        xi, eta, phi = {"long": (c, 0.0, 0.0), "lat": (0.0, c, 0.0), "spin": (0.0, 0.0, c)}[
            direction]
        slip = speed * float(np.hypot(xi, eta))
        mu = friction(slip, prm, tab, 0.0, False)
        fx, fy, mz, st = tangential(int(prm[F.L_LAW]), a, b, xi, eta, phi, fz, mu,
                                    prm[F.L_G_MOD], prm[F.L_NU], law.fastsim_nx,
                                    law.fastsim_ny, law.polach_ka, law.polach_ks)
        for k, v in (("creepage", c), ("fx_N", fx), ("fy_N", fy), ("mz_Nm", mz), ("mu", mu),
                     ("status", st)):
            out[k].append(float(v) if k != "status" else int(v))
    return out
