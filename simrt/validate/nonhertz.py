"""Validation of the non-Hertzian contact (ANALYN, KPEC on strips) on Manchester A-2.2.

Two comparisons with CONTACT (E.A.H. Vollebregt), both at the benchmark's prescribed 10 kN:
the same method on the same inputs (CONTACT's own KPEC and ANALYN rows, right wheel at
y = 0, 0.5, 5 mm), and every method against CONTACT's exact solution (the left wheel's 21
cases and the three right-wheel rows), Hertz beside them. Strips 0.2 mm (CONTACT's grid),
FASTSIM 40 elements per strip.
"""

from __future__ import annotations

import functools

from simrt.figures import plt
from simrt.figures import save as save_png
from simrt.validate import checks as V
from simrt.validate import manchester as MB
from simrt.validate.checks import Check, check

MODELS = ("hertz", "analyn", "kpec")
RIGHT_CASES = {0.0: 1, 0.5: 2, 5.0: 11}  # y_ws (mm) -> A-2.2 case
KEYS = ("ycp_rail_mm", "ycp_ref_mm", "fn_N", "fx_N", "fs_N", "approach_mm", "pmax_MPa", "area_mm2")


def _main(rows: list[dict]) -> dict | None:
    """The patch carrying the most load (CONTACT's rows give patch 1 only)."""
    return max(rows, key=lambda r: r["fn_N"]) if rows else None


@functools.cache
def _right(model: str) -> dict[float, dict]:
    """Our right-wheel main patch at the three reference positions (both checks use it;
    solved once per model)."""
    wr, _ = MB.load_mbench()
    rows = MB.manchester_contact(wr, "fastsim", contact_model=model,
                                 cases=list(RIGHT_CASES.values()), sides=("right",))
    out = {}
    for y, case in RIGHT_CASES.items():
        out[y] = _main([r for r in rows if r["case"] == case])
        out[y]["patches"] = sum(r["case"] == case for r in rows)
    return out


def _rel(a: float, b: float) -> float:
    return a / b - 1.0 if b else float("inf")


@check("contact.nonhertz_same_method")
def same_method() -> Check:
    ref = MB.a22_right_reference()
    figs, ok = {}, True
    for model in ("kpec", "analyn"):
        ours = _right(model)
        rows = []
        for y, o in ours.items():
            r = next(r for r in ref if r["method"] == model.upper() and r["y_ws_mm"] == y)
            dev = {"y_ws_mm": y, "patches": o["patches"],
                   "d_ycp_ref_mm": round(o["ycp_ref_mm"] - r["ycp_rail_mm"], 3),
                   "d_ycp_load_centre_mm": round(o["ycp_rail_mm"] - r["ycp_rail_mm"], 3),
                   **{f"d_{k}_pct": round(100 * _rel(o[k], r[k]), 2)
                      for k in ("area_mm2", "pmax_MPa", "fn_N", "approach_mm", "fx_N", "fs_N")},
                   "ours": {k: round(o[k], 4) for k in KEYS},
                   "contact": {k: r[k if k != "ycp_ref_mm" else "ycp_rail_mm"] for k in KEYS}}
            dev["within"] = bool(abs(dev["d_ycp_ref_mm"]) <= 0.3
                                 and abs(dev["d_area_mm2_pct"]) <= 5
                                 and abs(dev["d_pmax_MPa_pct"]) <= 5
                                 and abs(dev["d_fn_N_pct"]) <= 1
                                 and abs(dev["d_fx_N_pct"]) <= 10
                                 and abs(dev["d_fs_N_pct"]) <= 10)
            ok &= dev["within"]
            rows.append(dev)
        figs[model] = rows
        figs[f"{model}_within"] = f"{sum(r['within'] for r in rows)}/{len(rows)}"
    return Check(
        "contact.nonhertz_same_method",
        "CONTACT's own KPEC and ANALYN (with FASTSIM), Manchester A-2.2 right wheel at "
        "y = 0, 0.5, 5 mm (examples/mbench_a22_kpec)",
        "same method, same inputs: contact position within 0.3 mm, area and peak pressure "
        "within 5 %, Fn within 1 %, Fx and Fs within 10 % (0.2 mm strips, 40 FASTSIM "
        "elements per strip; CONTACT: 0.2 x 0.2 mm elements)",
        bool(ok), figs,
        notes="contact position: CONTACT's reference marker (the squared-gap weighted centre "
              "of the undeformed interpenetration) against ours computed the same way "
              "(d_ycp_ref_mm); our forces act at the load centre (d_ycp_load_centre_mm)")


@check("contact.nonhertz_vs_exact")
def vs_exact() -> Check:
    """Every model against CONTACT's exact solution; every case reported."""
    wr, _ = MB.load_mbench()
    left = {int(r["case"]): r for r in MB.a22_reference()}
    right = {r["y_ws_mm"]: r for r in MB.a22_right_reference() if r["method"] == "CONTACT"}
    figs, ok = {}, True
    counts = {}
    fig, axes, save = _plot()
    for model in MODELS:
        rows = MB.manchester_contact(wr, "fastsim", contact_model=model, sides=("left",))
        ours = {c: _main([r for r in rows if r["case"] == c]) for c in left}
        rr = _right(model)
        cases, n_in, n_all = [], 0, 0
        pairs = [(f"left {c}", ours[c], left[c], False) for c in sorted(left)]
        pairs += [(f"right y={y:g}", rr[y], right[y], True) for y in sorted(right)]
        for name, o, r, has_area in pairs:
            mun = MB.MBENCH_MU * r["fn_N"]
            dev = {"case": name}
            checks = []
            if has_area:
                dev["d_area_pct"] = round(100 * _rel(o["area_mm2"], r["area_mm2"]), 1)
                checks.append(abs(dev["d_area_pct"]) <= 25)
            dev["d_pmax_pct"] = round(100 * _rel(o["pmax_MPa"], r["pmax_MPa"]), 1)
            checks.append(abs(dev["d_pmax_pct"]) <= 20)
            for k in ("fx_N", "fs_N"):
                dev[f"{k}_ours"] = round(o[k], 1)
                dev[f"{k}_ref"] = r[k]
                if abs(r[k]) >= 0.05 * mun:  # not near zero: 5 % of mu N
                    checks.append(abs(o[k] - r[k]) <= 0.2 * abs(r[k]))
            dev["within"] = bool(all(checks))
            n_in += dev["within"]
            n_all += 1
            cases.append(dev)
        counts[model] = f"{n_in}/{n_all}"
        figs[model] = cases
        if axes is not None:
            x = [float(left[c]["y_ws_mm"]) for c in sorted(left)]
            axes[0].plot(x, [ours[c]["pmax_MPa"] for c in sorted(left)], "o-", ms=3,
                         label=model)
            axes[1].plot(x, [ours[c]["fs_N"] for c in sorted(left)], "o-", ms=3, label=model)
    # the criterion: a non-Hertzian model within tolerance on at least as many cases as
    # Hertz, and on the three right-wheel rows (the near-conformal ones)
    best = max(("analyn", "kpec"), key=lambda m: int(counts[m].split("/")[0]))
    ok = (int(counts[best].split("/")[0]) >= int(counts["hertz"].split("/")[0])
          and all(c["within"] for c in figs[best] if c["case"].startswith("right")))
    figs["within_tolerance"] = counts
    for model, c in counts.items():
        figs[f"{model}_within"] = c
    if axes is not None:
        x = [float(left[c]["y_ws_mm"]) for c in sorted(left)]
        axes[0].plot(x, [left[c]["pmax_MPa"] for c in sorted(left)], "k--", label="CONTACT")
        axes[1].plot(x, [left[c]["fs_N"] for c in sorted(left)], "k--", label="CONTACT")
        axes[0].set_ylabel("pmax (MPa)")
        axes[1].set_ylabel("Fs (N)")
        axes[1].set_xlabel("wheelset lateral displacement (mm), left wheel")
        axes[0].legend()
        figs["plot"] = save()
    return Check(
        "contact.nonhertz_vs_exact",
        "CONTACT's exact solution: Manchester A-2.2 left wheel (21 cases), right wheel "
        "y = 0, 0.5, 5 mm",
        "per case: area within 25 % (right rows; the left file has none), peak pressure "
        "within 20 %, Fx and Fs within 20 % where the reference exceeds 5 % of mu N; passes "
        "when the better non-Hertzian model is within on as many cases as Hertz and on all "
        "three right-wheel rows",
        bool(ok), figs, notes=f"best non-Hertzian model: {best}")


def _plot():
    """Two stacked axes and a save function, or (None, None, None) without PLOT_DIR."""
    if V.PLOT_DIR is None:
        return None, None, None
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)

    def save():
        for ax in axes:
            ax.grid(True)
        return str(save_png(fig, V.PLOT_DIR / "contact_nonhertz_vs_exact.png"))
    return fig, axes, save
