"""Per-run artefacts beyond the plots: the run's trace as an MCAP file (``run.record_mcap``).

The trace is written after the run from its samples (no recorder process on the worker):
``/simrt/state`` messages with the same names as a ``simrt run --record`` recording's
(``vehicle.traces``), so Foxglove opens the file and ``simrt compare A.mcap B.mcap``
compares two runs of an ensemble; the point's spec (its configs) is attached.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from simrt.record.topics import schema
from simrt.record.writer import Recorder, run_metadata
from simrt.vehicle import traces
from simrt.vehicle.model import Model
from simrt.vehicle.traces import Run


def trace_rows(model: Model, r: Run) -> tuple[list[str], np.ndarray]:
    """Column names (``traces.names``) and the samples (samples, columns) of a run."""
    _, where = traces.index(model)
    cols = []
    for name in where:
        a = np.asarray(getattr(r, name), float)
        cols.append(a[:, None] if a.ndim == 1 else a)
    return traces.names(where), np.hstack(cols)


def write_mcap(path: Path, model: Model, r: Run, spec: dict) -> Path:
    """The run's trace as /simrt/state messages (step = t / dt) with the spec attached."""
    names, rows = trace_rows(model, r)
    dt = model.settings["dt"]
    with Recorder(path) as rec:
        rec.metadata("run", run_metadata({"study_run_id": spec["run_id"],
                                            "study_point": str(spec["index"]),
                                            "study_kind": spec["kind"]}))
        rec.attach("study_spec.json", json.dumps(spec, sort_keys=True).encode(),
                   "application/json")
        cid = rec.channel("/simrt/state", *schema("/simrt/state", names))
        t_at = names.index("t")
        for row in rows:
            t = float(row[t_at])
            rec.write(cid, int(round(t * 1e9)), None,
                      {"step": int(round(t / dt)), "t": t,
                       "values": dict(zip(names, row.tolist(), strict=True))})
    return path
