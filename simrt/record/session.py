"""A run's recording: rings the loop fills in shared memory, a recorder process that drains
them into one MCAP file (never the loop process: the loop only pushes, and never blocks).

Rings: telemetry (step, t, the trace signals; full -> dropped and counted), inputs (step,
input index, value for every input that changed; full -> the loop faults: an input must
never be lost silently), keyframes (the whole Data buffer every ``keyframe_s``). Events,
metadata and attachments go by a queue (rare, written between chunks).
"""

from __future__ import annotations

import hashlib
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from simrt.runtime.ring import DROP, FAULT_POLICY, Ring

TEL_CAP, INP_CAP, KEY_CAP = 8192, 8192, 8
DRAIN_S = 0.05  # the recorder drains its rings this often


def input_names(model) -> list[str]:
    """Names of the input snapshot's entries (in_axle rows, then in_global)."""
    lay = model.layout.blocks
    out = []
    for block in ("in_axle", "in_global"):
        b = lay[block]
        for r in range(b.count):
            pre = f"axle{r}." if block == "in_axle" else ""
            out += [f"{pre}{name}" for name, _u, _d in b.fields]
    return out


class Session:
    """The loop-side half of a recording: the rings and the recorder process."""

    def __init__(self, path, n_data: int, tel_names: list[str], in_names: list[str],
                 meta: dict, files: dict, keyframe_every: int):
        self.path = Path(path)
        self.tel = Ring.create("tel", TEL_CAP, 2 + len(tel_names), DROP)
        self.inp = Ring.create("inp", INP_CAP, 3, FAULT_POLICY)
        self.key = Ring.create("key", KEY_CAP, n_data, DROP)
        self.keyframe_every = keyframe_every
        ctx = mp.get_context("spawn")
        self.queue = ctx.Queue()
        self.proc = ctx.Process(
            target=_recorder_main, name="simrt-recorder", daemon=True,
            args=(str(self.path), self.tel.names, self.inp.names, self.key.names,
                  (TEL_CAP, INP_CAP, KEY_CAP), n_data, tel_names, in_names, meta, files,
                  self.queue))
        self.proc.start()

    def event(self, step: int, t: float, kind: str, detail: str = "") -> None:
        self.queue.put(("event", int(step), float(t), kind, detail))

    def close(self, timeout_s: float = 60.0) -> dict:
        """Finish the file (the recorder drains what is left); counters of the rings."""
        self.queue.put(None)
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.kill()
        out = {"path": str(self.path), "telemetry_dropped": self.tel.dropped,
               "keyframes_dropped": self.key.dropped, "inputs_lost": self.inp.dropped,
               "recorder_exit": self.proc.exitcode}
        for r in (self.tel, self.inp, self.key):
            r.close()
        return out


def _recorder_main(path, tel_names_shm, inp_names_shm, key_names_shm, caps, n_data,
                   tel_names, in_names, meta, files, queue):
    """The recorder process: attach the rings, write until the sentinel, then drain."""
    import queue as q

    from simrt.record import topics
    from simrt.record.writer import Recorder, run_metadata

    tel = Ring.attach(*tel_names_shm, caps[0], 2 + len(tel_names))
    inp = Ring.attach(*inp_names_shm, caps[1], 3)
    key = Ring.attach(*key_names_shm, caps[2], n_data)
    with Recorder(path) as rec:
        rec.metadata("simrt", run_metadata())
        rec.metadata("run", {k: str(v) for k, v in meta.items()})
        for name, p in files.items():
            rec.attach(name, Path(p).read_bytes(), "text/plain")
        ch = {t: rec.channel(t) for t in ("/simrt/state", "/simrt/inputs", "/simrt/keyframe",
                                          "/simrt/events")}
        done = False
        while True:
            try:
                item = queue.get(timeout=DRAIN_S)
                if item is None:
                    done = True
                else:
                    _, step, t, kind, detail = item
                    rec.write(ch["/simrt/events"], int(t * 1e9), time.time_ns(),
                              {"step": step, "t": t, "kind": kind, "detail": detail})
            except q.Empty:
                pass
            for row in inp.pop():
                step, k, v = int(row[0]), int(row[1]), float(row[2])
                rec.write(ch["/simrt/inputs"], 0, time.time_ns(),
                          {"step": step, "t": float("nan"), "source": "loop",
                           "inputs": {in_names[k]: v}})
            for row in tel.pop():
                vals = {n: float(x) for n, x in zip(tel_names, row[2:], strict=True)}
                rec.write(ch["/simrt/state"], int(row[1] * 1e9), time.time_ns(),
                          {"step": int(row[0]), "t": float(row[1]), "values": vals})
            for row in key.pop():
                rec.write(ch["/simrt/keyframe"], int(row[0] * 1e9), time.time_ns(),
                          topics.keyframe(int(row[1]), float(row[0]), row))
            if done and not (tel.pending or inp.pending or key.pending):
                break
        rec.metadata("counters", {"telemetry_dropped": str(tel.dropped),
                                  "keyframes_dropped": str(key.dropped),
                                  "inputs_lost": str(inp.dropped)})


def file_hashes(files: dict) -> dict:
    """sha256 of each file (for the run metadata)."""
    return {k: hashlib.sha256(Path(p).read_bytes()).hexdigest() for k, p in files.items()}


def zeros_ring() -> tuple[np.ndarray, np.ndarray]:
    """A 1-slot stand-in ring for runs that record nothing (never pushed to)."""
    ctl = np.zeros(24, np.int64)
    ctl[0], ctl[1] = 1, 1
    return ctl, np.zeros((1, 1))
