"""A study's report: PNG plots and one HTML page with them and the results table.

The page is static (no script, no external resource): it opens from the file system.
Plots: the map of the report metric over the grid (one key: a curve; two keys: a coloured
grid with the values written in), the kind's own (ensemble convergence, WSP cases), and each
run's plot linked from its row.
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path

import numpy as np

from simrt.figures import plt, save
from simrt.studies.ensemble import convergence_plot, ensemble_stats
from simrt.studies.kinds import KINDS
from simrt.studies.linear import locus_plot
from simrt.studies.spec import Study
from simrt.studies.table import write_table

DEFAULT_METRIC = {"stability_map": "critical_speed_m_s", "linear": "linear_critical_speed_m_s",
                  "ensemble": "YQ_q99_85_abs", "wsp": "stopping_distance_m"}


def _num(v) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _axes(study: Study) -> tuple[str | None, str | None]:
    keys = [k for k in study.keys if len({str(p.changes.get(k)) for p in study.points}) > 1]
    x = study.cfg.report.x or (keys[0] if keys else None)
    y = study.cfg.report.y or next((k for k in keys if k != x), None)
    return x, y


def map_plot(study: Study, rows: list[dict], metric: str, path: Path) -> Path | None:
    """The metric over the grid's first one or two keys (or the report's x, y)."""
    x, y = _axes(study)
    if x is None:
        return None
    fig, ax = plt.subplots(figsize=(8, 5))
    xs = sorted({r[x] for r in rows if r.get(x) is not None}, key=_sort)
    if any(r.get(x) is None for r in rows):  # cases that change different keys: one per case
        labels = [", ".join(f"{k} {_label(r[k])}" for k in study.keys if r.get(k) is not None)
                  or f"point {r['point']}" for r in rows]
        ax.bar(range(len(rows)), [_num(r.get(metric)) for r in rows])
        ax.set_xticks(range(len(rows)), labels, rotation=20, ha="right", fontsize=8)
        ax.set(ylabel=metric)
        y = None
    elif y is None or any(r.get(y) is None for r in rows):
        pts = sorted(((r[x], _num(r.get(metric))) for r in rows), key=lambda t: _sort(t[0]))
        ax.plot([_label(p[0]) for p in pts], [p[1] for p in pts], "o-")
        ax.set(xlabel=x, ylabel=metric)
        y = None
    else:
        ys = sorted({r[y] for r in rows if r.get(y) is not None}, key=_sort)
        z = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if r.get(x) in xs and r.get(y) in ys:
                z[ys.index(r[y]), xs.index(r[x])] = _num(r.get(metric))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        lo, hi = (np.nanmin(z), np.nanmax(z)) if np.isfinite(z).any() else (0.0, 1.0)
        for (i, j), v in np.ndenumerate(z):
            light = math.isfinite(v) and hi > lo and (v - lo) / (hi - lo) > 0.6
            ax.text(j, i, "n/a" if math.isnan(v) else f"{v:.3g}", ha="center",
                    va="center", color="k" if light else "w", fontsize=9)
        ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
        ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
        ax.set(xlabel=x, ylabel=y)
        fig.colorbar(im, ax=ax, label=metric)
    ax.set_title(f"{study.cfg.name}: {metric}")
    ax.grid(y is None)
    return save(fig, path)


def _sort(v):
    return (0, v, "") if isinstance(v, int | float) else (1, 0, str(v))


def _label(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    s = str(v)
    return s if len(s) < 24 else "..." + s[-21:]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "NaN" if math.isnan(v) else f"{v:.5g}"
    return html.escape(str(v))


def html_table(rows: list[dict], out: Path) -> str:
    """Rows as an HTML table; a row whose status is not ok has class failed, a plot column
    becomes a link relative to out."""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = []
    for r in rows:
        cls = "failed" if r.get("status", "ok") != "ok" else "ok"
        cells = []
        for c in cols:
            v = r.get(c)
            if c in ("plot", "mcap") and v:
                rel = html.escape(os.path.relpath(v, out))
                cells.append(f'<td><a href="{rel}">{c}</a></td>')
            else:
                cells.append(f"<td>{_cell(v)}</td>")
        body.append(f'<tr class="{cls}">{"".join(cells)}</tr>')
    return (f"<table><thead><tr>{head}</tr></thead><tbody>\n" + "\n".join(body)
            + "\n</tbody></table>")


def write_report(study: Study, rows: list[dict], out: Path) -> Path:
    """out/report.html with its PNGs beside it; the page's path."""
    kind = KINDS[study.cfg.kind]
    metric = study.cfg.report.metric or DEFAULT_METRIC[kind.name]
    plots = []
    ok = [r for r in rows if r["status"] == "ok"]
    p = map_plot(study, rows, metric, out / "map.png")
    if p is not None:
        plots.append(("map", p))
    extra = ""
    if kind.name == "ensemble" and ok:
        plots.append(("convergence", convergence_plot(study, ok, out / "convergence.png",
                                                      metric)))
        stats = ensemble_stats(study, ok)
        write_table(stats, out / "ensemble.parquet")
        extra = "<h2>Across the ensemble</h2>" + html_table(stats, out)
    if kind.name == "linear" and ok:
        plots.append(("root locus", locus_plot(ok, out, out / "root_locus.png", study.keys)))
    figs = "".join(f'<figure><img src="{html.escape(os.path.relpath(p, out))}" '
                   f'alt="{html.escape(n)}"><figcaption>{html.escape(n)}</figcaption></figure>'
                   for n, p in plots)
    n_fail = sum(r["status"] != "ok" for r in rows)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{html.escape(study.cfg.name)}: simrt study</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
table {{ border-collapse: collapse; font-size: 0.85em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
tr.failed {{ background: #fdd; }}
figure {{ display: inline-block; margin: 0.5em; }}
img {{ max-width: 900px; }}
</style></head><body>
<h1>{html.escape(study.cfg.name)}</h1>
<p>kind <b>{kind.name}</b>: {html.escape(kind.doc)}. {html.escape(study.cfg.description)}</p>
<p>{len(rows)} points, {n_fail} failed; study file {html.escape(str(study.path))};
table <code>results.parquet</code>.</p>
{figs}
{extra}
<h2>Runs</h2>
{html_table(rows, out)}
</body></html>
"""
    path = out / "report.html"
    path.write_text(page)
    return path
