"""Linear stability: the model linearised about its steady state on tangent track, the
eigenvalues against speed, the root locus, the linear critical speed and the frequency and
damping ratio of the hunting mode and of the body modes.

The Jacobian is numerical (central differences, relative step ``eps``) of the compiled
state derivative (``simrt.core.dynamics.deriv``) called from Python with every wheel
searched (``vehicle.model._pure``): the contact is linearised as the search gives it, or,
with ``run.cone_tan``, on conical wheels, the linear theory's own case. Left out of the
linear system: arc length and speed (prescribed), the wheelsets' rotation angles (neutral:
nothing depends on them), brake pressures and the adhesion-recovery energies (they do not
feed back at a steady state).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.core.dynamics import deriv
from simrt.figures import plt, save
from simrt.studies.model import build_point, vehicle_of
from simrt.vehicle.model import Model, _pure, _roll_at
from simrt.wheelrail.placement import RIGHT

SKIP = (".pitch", ".brake_pressure", ".energy_left", ".energy_right")
STEP_POS, STEP_RATE = 2e-4, 0.02  # Newton's trust region (m or rad; relative)
STEADY_TOL = 1e-3  # largest |xdot| (m/s, rad/s, m/s2, rad/s2) accepted as steady (a free
# wheelset has no longitudinal restraint against its creep forces: it drifts slowly)
HUNT_SHARE = 0.5  # wheelset lateral + yaw share of a hunting mode's eigenvector
NEUTRAL = 1e-3  # |eigenvalue| (1/s) below which a mode counts as neutral (left out)


def linear_states(model: Model) -> np.ndarray:
    """Indices (into the state) of the states of the linear system."""
    names = model.layout.state_names
    return np.array([i for i, n in enumerate(names)
                     if i >= 2 and not n.endswith(SKIP)], dtype=int)


def jacobian(model: Model, d: np.ndarray, idx: np.ndarray, eps: float) -> np.ndarray:
    """d(xdot[idx]) / d(x[idx]) at Data d's state by central differences (d kept)."""
    adr = model.adr
    xo, dxo = int(adr[F.A_STATE]), int(adr[F.A_DERIV])
    x = model.state(d)
    x0 = x.copy()
    jac = np.zeros((len(idx), len(idx)))
    with _pure(model):
        for j, i in enumerate(idx):
            h = eps * max(1.0, abs(x0[i]))
            x[i] = x0[i] + h
            deriv(model.M, d, xo, dxo, 0)
            up = d[dxo + idx].copy()
            x[i] = x0[i] - h
            deriv(model.M, d, xo, dxo, 0)
            jac[:, j] = (up - d[dxo + idx]) / (2 * h)
            x[i] = x0[i]
        deriv(model.M, d, xo, dxo, 0)
    x[:] = x0
    return jac


def residual(model: Model, d: np.ndarray, idx: np.ndarray) -> float:
    """Largest |xdot| of the linear states at d's state: how steady the state is."""
    adr = model.adr
    with _pure(model):
        deriv(model.M, d, int(adr[F.A_STATE]), int(adr[F.A_DERIV]), 0)
    return float(np.abs(d[int(adr[F.A_DERIV]) + idx]).max())


def steady(model: Model, d: np.ndarray, idx: np.ndarray, eps: float, iters: int = 30) -> float:
    """Move d's state to the steady state at its speed (Newton steps on the linear states,
    least squares where a state is neutral, e.g. a free wheelset's longitudinal position);
    the residual left (largest |xdot|)."""
    x = model.state(d)
    vel = np.array([model.layout.state_names[i].split(".")[-1].startswith("d") for i in idx])
    res = residual(model, d, idx)
    for _ in range(iters):
        if res < 1e-9:
            break
        xdot = d[int(model.adr[F.A_DERIV]) + idx].copy()
        step = np.linalg.lstsq(jacobian(model, d, idx, eps), -xdot, rcond=1e-10)[0]
        # a trust region: positions by at most STEP_POS, rates by STEP_RATE of their size
        cap = np.where(vel, STEP_RATE * np.maximum(1.0, np.abs(x[idx])), STEP_POS)
        step *= min(1.0, float(np.min(cap / np.maximum(np.abs(step), 1e-300))))
        keep = x[idx].copy()
        for _ in range(10):  # backtracking: the creep forces saturate
            x[idx] = keep + step
            new = residual(model, d, idx)
            if new < res:
                break
            step *= 0.5
        else:
            x[idx] = keep
            residual(model, d, idx)
            break
        res = new
    return res


def modes(jac: np.ndarray, names: list[str]) -> list[dict]:
    """Oscillatory and real modes: eigenvalue, frequency (Hz), damping ratio, the state with
    the largest share of the eigenvector's position part (m and rad alike)."""
    lam, vec = np.linalg.eig(jac)
    pos = [k for k, n in enumerate(names) if not n.split(".")[-1].startswith("d")]
    out = []
    for k in range(len(lam)):
        lk = lam[k]
        if abs(lk) < NEUTRAL or lk.imag < -1e-9:
            continue  # neutral, or the conjugate of one kept
        v = np.abs(vec[pos, k])
        share = v / v.sum() if v.sum() > 0 else v
        top = int(np.argmax(share))
        lateral = sum(float(share[i]) for i in range(len(pos))
                      if names[pos[i]].startswith("wheelset")
                      and names[pos[i]].endswith((".y", ".yaw")))
        out.append({"re": float(lk.real), "im": float(lk.imag),
                    "f_hz": float(abs(lk.imag) / (2 * math.pi)),
                    "zeta": float(-lk.real / abs(lk)), "dof": names[pos[top]],
                    "ws_lateral_share": lateral,
                    "share": {names[pos[i]]: float(share[i]) for i in np.argsort(share)[::-1][:4]}})
    return out


def hunting(ms: list[dict]) -> dict | None:
    """The hunting mode: of the oscillatory modes in which the wheelsets' lateral and yaw
    motion has at least HUNT_SHARE of the eigenvector's position part, the least damped
    (largest real part), the one that goes unstable; None without one."""
    osc = [m for m in ms if m["im"] > 1e-6 and m["ws_lateral_share"] >= HUNT_SHARE]
    return max(osc, key=lambda m: m["re"]) if osc else None


def body_modes(ms: list[dict]) -> dict[str, dict]:
    """Per body DOF other than the wheelsets' (lateral, yaw, roll, vertical, pitch): the
    oscillatory mode it dominates most, lowest frequency first."""
    out = {}
    for m in sorted((m for m in ms if m["im"] > 1e-6), key=lambda m: m["f_hz"]):
        if not m["dof"].startswith("wheelset") and m["dof"] not in out:
            out[m["dof"]] = {"f_hz": m["f_hz"], "zeta": m["zeta"]}
    return out


def crossing(v: np.ndarray, re: np.ndarray) -> float:
    """Lowest speed where re goes from < 0 to >= 0, linearly interpolated (NaN if none)."""
    for k in range(len(v) - 1):
        if re[k] < 0 <= re[k + 1]:
            return float(v[k] + (v[k + 1] - v[k]) * (-re[k]) / (re[k + 1] - re[k]))
    return float("nan")


def klingel_hz(veh, speed: float, gamma: float) -> float:
    """Klingel's kinematic frequency (Hz) v / (2 pi sqrt(r0 l0 / gamma)), l0 half the
    contact-point spacing of the centred wheelset."""
    wr = veh.wheelrail
    p = wr.contact(RIGHT, 0.0, wr.touch_height(RIGHT, 0, 0, 0), 0, 0, gap_max=1e-6)
    l0 = wr.right.y_rail0 + p[0, F.P_Y_RAIL]
    return speed / (2 * math.pi * math.sqrt(wr.left.r0 * l0 / gamma))


def sweep(spec: dict) -> dict:
    """Eigen-analysis at each speed of the point: speeds, modes, hunting, residuals."""
    p = spec["run"]
    veh = vehicle_of(spec)
    speeds = np.linspace(p["v_min_m_s"], p["v_max_m_s"], p["n_speeds"])
    m, d0 = build_point(spec, float(speeds[0]), veh=veh)
    idx = linear_states(m)
    names = [m.layout.state_names[i] for i in idx]
    rows = []
    for v in speeds:
        d = d0.copy()
        _roll_at(m, m.state(d), float(v))
        m.layout.view(d, "in_global")[0, F.GI_SPEED_SET] = float(v)
        res = steady(m, d, idx, p["eps"])
        if not res < STEADY_TOL:
            raise RuntimeError(f"no steady state at {v:.3g} m/s: largest |xdot| {res:.3g} "
                               f"after Newton steps (a wheel off its profile's range?)")
        ms = modes(jacobian(m, d, idx, p["eps"]), names)
        rows.append({"v": float(v), "modes": ms, "hunting": hunting(ms),
                     "body": body_modes(ms), "residual": res})
    return {"speeds": speeds.tolist(), "states": names, "rows": rows, "veh": veh}


def run_point(spec: dict, out: Path | None) -> dict:
    """Metrics of one point (kinds.KINDS['linear']); eigenvalues (JSON) and root locus."""
    p = spec["run"]
    sw = sweep(spec)
    rows = sw["rows"]
    v = np.array(sw["speeds"])
    hre = np.array([r["hunting"]["re"] if r["hunting"] else np.nan for r in rows])
    hf = np.array([r["hunting"]["f_hz"] if r["hunting"] else np.nan for r in rows])
    vc = crossing(v, hre)
    res = {"linear_critical_speed_m_s": vc,
           "hunting_hz_at_critical": float(np.interp(vc, v, hf)) if math.isfinite(vc)
           else float("nan"),
           "hunting_hz_at_v_min": float(hf[0]),
           "hunting_damping_at_v_min": rows[0]["hunting"]["zeta"] if rows[0]["hunting"]
           else float("nan"),
           "klingel_hz_at_v_min": klingel_hz(sw["veh"], float(v[0]), p["cone_tan"])
           if p.get("cone_tan") else float("nan"),
           "residual_max": max(r["residual"] for r in rows),
           "body_modes_at_v_min": json.dumps({k: {"f_hz": round(b["f_hz"], 3),
                                                  "zeta": round(b["zeta"], 3)}
                                              for k, b in rows[0]["body"].items()})}
    if out is not None:
        keep = {"speeds": sw["speeds"], "states": sw["states"],
                "rows": [{k: r[k] for k in ("v", "modes", "hunting", "body", "residual")}
                         for r in rows]}
        (out / "eigs.json").write_text(json.dumps(keep))
        if p["artefacts"]:
            res["plot"] = str(locus_plot_one(keep, out / "root_locus.png",
                                             f"point {spec['index']}"))
    return res


def _locus(ax, rows, label=None):
    """The hunting mode joined over speed, the other modes below twice its frequency grey
    (the stiff contact and vertical modes, at tens of Hz and more, left out)."""
    h = [(r["hunting"]["re"], r["hunting"]["f_hz"]) for r in rows if r["hunting"]]
    fmax = 2.0 * max((f for _, f in h), default=1.0) + 0.5
    lo = 3.0 * min((re for re, _ in h), default=-1.0) - 1.0
    pts = [(m["re"], m["f_hz"]) for r in rows for m in r["modes"]
           if m["im"] > 1e-6 and m["f_hz"] < fmax and m["re"] > lo]
    if pts:
        ax.scatter(*zip(*pts, strict=True), s=6, c="0.7")
    if h:
        ax.plot(*zip(*h, strict=True), "o-", ms=3, label=label)


def locus_plot_one(eigs: dict, path: Path, title: str) -> Path:
    """Root locus (real part vs frequency) of every mode at every speed, hunting joined;
    and the hunting mode's damping ratio against speed."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    _locus(a1, eigs["rows"], "hunting")
    a1.axvline(0, color="k", lw=0.8)
    a1.set(xlabel="real part (1/s)", ylabel="frequency (Hz)", title=f"{title}: root locus")
    a1.legend()
    a1.grid(True)
    v = [r["v"] for r in eigs["rows"] if r["hunting"]]
    a2.plot(v, [r["hunting"]["zeta"] for r in eigs["rows"] if r["hunting"]], "o-")
    a2.axhline(0, color="k", lw=0.8)
    a2.set(xlabel="speed (m/s)", ylabel="hunting damping ratio (-)", title="hunting mode")
    a2.grid(True)
    return save(fig, path)


def locus_plot(rows: list[dict], out: Path, path: Path, keys: list[str]) -> Path:
    """Every successful run's hunting-mode locus together (from runs/<id>/eigs.json),
    labelled with its values of keys."""
    fig, ax = plt.subplots(figsize=(9, 5))
    for r in rows:
        f = out / "runs" / r["run_id"] / "eigs.json"
        label = ", ".join(f"{k} {r[k]}" for k in keys if r.get(k) is not None)
        if f.is_file():
            _locus(ax, json.loads(f.read_text())["rows"], label or f"point {r['point']}")
    ax.axvline(0, color="k", lw=0.8)
    ax.set(xlabel="real part (1/s)", ylabel="frequency (Hz)",
           title="root locus against speed (hunting joined; other modes grey)")
    ax.grid(True)
    ax.legend(fontsize=8)
    return save(fig, path)
