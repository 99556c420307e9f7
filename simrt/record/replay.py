"""``simrt replay FILE --verify``: re-run a recording and compare every recorded value.

The model is rebuilt from the run's parameters (metadata "run") after checking that the
vehicle and track files still hash as their attachments do; the initial Data must match
the recorded sha256. The run is then repeated inline and as fast as possible, each
recorded input applied from the step it took effect; every ``/simrt/state`` value is
compared bit for bit at its step, every keyframe by its sha256. Any layout's recording
replays inline, since all layouts compute the same bits.
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from pathlib import Path

import numpy as np

from simrt.core import fields as F
from simrt.core.step import run as run_steps
from simrt.record.reader import read
from simrt.runtime.io import input_names
from simrt.vehicle import traces
from simrt.vehicle.sim import from_run, run_files


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


def files_changed(rec, meta: dict) -> str | None:
    """Why the model cannot be rebuilt as recorded (an attachment missing or wrong, a file
    changed since), or None."""
    for name, path_now in run_files(meta).items():  # every file the model is built from
        att = rec.attachments.get(name)
        if att is None:
            return f"attachment {name} missing"
        if not att.ok:
            return f"attachment {name}: its hash does not match the recorded one"
        now = hashlib.sha256(Path(path_now).read_bytes()).hexdigest()
        if now != att.sha256:
            return (f"{path_now} changed since the recording (sha256 {now[:12]} vs recorded "
                    f"{att.sha256[:12]})")
    return None


def input_index(model) -> dict[str, int]:
    """Data index of every input by its recorded name."""
    at = model.layout.blocks["in_axle"].offset
    return {n: at + k for k, n in enumerate(input_names(model.M.wheelsets.shape[0]))}


def advance(model, d, cur: int, target: int, inputs: dict) -> int:
    """Step d from step cur to target, each recorded input applied from the step after the
    one it was recorded at (inputs: step -> [(Data index, value)]); returns target."""
    while cur < target:  # inputs at step s hold from the start of step s + 1
        for k, v in inputs.get(cur, ()):
            d[k] = v
        nxt = min([target] + [s for s in inputs if cur < s < target])
        run_steps(model.M, d, nxt - cur)
        cur = nxt
    return cur


def replay(path) -> dict:
    """The verification report: ok, counts, the first difference (step, topic, field)."""
    rec = read(path)
    rep = {"path": str(path), "ok": False, "complete": rec.complete, "compared": {},
           "first_difference": None, "notes": list(rec.notes)}
    meta = rec.metadata.get("run")
    if meta is None:
        rep["notes"].append("no run metadata: not a simrt run recording")
        return rep
    why = files_changed(rec, meta)
    if why:
        rep["notes"].append(why)
        return rep
    rep["files_checked"] = len(run_files(meta))
    model, d = from_run(meta)
    if model.sha256(d) != meta.get("initial_sha256"):
        rep["first_difference"] = {"step": int(d[model.adr[F.A_STEP]]), "topic": "initial state",
                                   "field": "state_sha256"}
        return rep
    idx, where = traces.index(model)
    col = dict(zip(traces.names(where), idx.tolist(), strict=True))
    in_idx = input_index(model)
    inputs, states, keys = defaultdict(list), {}, {}
    for m in rec.messages(["/simrt/inputs", "/simrt/state", "/simrt/keyframe"]):
        topic, msg = m.topic, m.data
        if msg is None:
            rep["notes"].append(f"an undecodable {topic} message")
            return rep
        step = int(msg["step"])
        if topic == "/simrt/inputs":
            inputs[step] += [(in_idx[n], float(v)) for n, v in msg["inputs"].items()]
        elif topic == "/simrt/state":
            states[step] = msg["values"]
        else:
            keys[step] = msg["sha256"]
    rep["compared"] = {"state": 0, "keyframe": 0, "inputs": sum(map(len, inputs.values()))}
    cur = int(d[model.adr[F.A_STEP]])
    marks = sorted(set(states) | set(keys) | {s for s in inputs if s >= cur})
    for target in marks:
        cur = advance(model, d, cur, target, inputs)
        if target in keys:
            rep["compared"]["keyframe"] += 1
            if hashlib.sha256(np.ascontiguousarray(d, "<f8").tobytes()).hexdigest() \
                    != keys[target]:
                rep["first_difference"] = {"step": target, "topic": "/simrt/keyframe",
                                           "field": "sha256"}
                return rep
        if target in states:
            rep["compared"]["state"] += 1
            for name, v in states[target].items():
                if _bits(v) != _bits(d[col[name]]):
                    rep["first_difference"] = {"step": target, "topic": "/simrt/state",
                                               "field": name, "recorded": v,
                                               "replayed": float(d[col[name]])}
                    return rep
    rep["ok"] = rep["compared"]["state"] > 0 and rec.complete
    if not rec.complete:
        rep["notes"].append("recording incomplete: verified up to its last complete chunk")
    rep["steps"] = cur
    return rep


def render(rep: dict) -> str:
    lines = [f"{rep['path']}: {'bit-identical' if rep['ok'] else 'NOT verified'}",
             f"  compared: {rep['compared']}"]
    if rep["first_difference"]:
        lines.append(f"  first difference: {rep['first_difference']}")
    lines += [f"  note: {n}" for n in rep["notes"]]
    return "\n".join(lines)
