"""A run's recording: rings the loop fills in shared memory, a recorder process that drains
them into one MCAP file (never the loop process: the loop only pushes, and never blocks).

Rings: telemetry (step, t, the trace signals; full -> dropped and counted), inputs (step,
input index, value for every input that changed; full -> the loop faults: an input must
never be lost silently), keyframes (the whole Data buffer every ``keyframe_s``). Events,
metadata and attachments go by a queue (rare, written between chunks).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from pathlib import Path

from simrt.core import fields as F
from simrt.runtime.ring import DROP, FAULT_POLICY, Ring

TEL_CAP, INP_CAP, KEY_CAP = 8192, 8192, 8
DRAIN_S = 0.05  # the recorder drains its rings this often


def wheel_names(model) -> list[str]:
    """Wheel names (``<wheelset body>.left|right``), in wheel order."""
    ws = model.M[2]
    return [f"{model.body_names[int(ws[w, F.W_BODY])]}.{side}"
            for w in range(ws.shape[0]) for side in ("left", "right")]


def _rt_values(rts) -> dict:
    keep = ("steps", "overruns", "missed", "late_max_ns", "compute_max_ns", "lost",
            "status", "input_busy", "period_ns", "n_nan", "n_derail", "n_loss", "n_kernel")
    return {n: float(rts[k]) for k, (n, _u, _d) in enumerate(F.RT_FIELDS) if n in keep}


class Session:
    """The loop-side half of a recording: the rings and the recorder process."""

    def __init__(self, path, n_data: int, tel_names: list[str], in_names: list[str],
                 wheels: list[str], meta: dict, files: dict, keyframe_every: int,
                 contact_every: int):
        self.path = Path(path)
        self.tel = Ring.create("tel", TEL_CAP, 2 + len(tel_names), DROP)
        self.inp = Ring.create("inp", INP_CAP, 3, FAULT_POLICY)
        self.key = Ring.create("key", KEY_CAP, n_data, DROP)
        self.con = Ring.create("con", TEL_CAP, 2 + len(wheels) * F.N_WHEEL_OUT, DROP)
        self.keyframe_every, self.contact_every = keyframe_every, contact_every
        ctx = mp.get_context("spawn")
        self.queue = ctx.Queue()
        self.proc = ctx.Process(
            target=_recorder_main, name="simrt-recorder", daemon=True,
            args=(str(self.path), self.tel.names, self.inp.names, self.key.names,
                  self.con.names, (TEL_CAP, INP_CAP, KEY_CAP), n_data, tel_names, in_names,
                  wheels, meta, files, self.queue))
        self.proc.start()

    def event(self, step: int, t: float, kind: str, detail: str = "") -> None:
        self.queue.put(("event", int(step), float(t), kind, detail))

    @classmethod
    def for_model(cls, path, model, d, meta: dict, files: dict, keyframe_s: float,
                  contact_every: int) -> Session:
        """The session of a run of ``model`` from Data ``d``: the trace, input and wheel
        names from the model; meta gets dt and the initial state's sha256."""
        from simrt.runtime.io import input_names
        from simrt.runtime.loop import telemetry_index, telemetry_names

        dt = model.settings["dt"]
        _, where = telemetry_index(model)
        return cls(path, d.shape[0], telemetry_names(where), input_names(model.M[2].shape[0]),
                   wheel_names(model), {**meta, "dt": dt, "initial_sha256": model.sha256(d)},
                   files, max(1, round(keyframe_s / dt)), contact_every)

    def rt(self, step: int, t: float, rts) -> None:
        """RT statistics so far (between chunks) for ``/simrt/rt``."""
        self.queue.put(("rt", int(step), float(t), _rt_values(rts), ""))

    def client_spec(self) -> dict:
        """What the loop process needs to attach the rings (``Client``); pass the queue
        beside it to the spawned process."""
        return {"tel": self.tel.names, "inp": self.inp.names, "key": self.key.names,
                "con": self.con.names, "caps": (TEL_CAP, INP_CAP, KEY_CAP),
                "tel_width": self.tel.body.shape[1], "con_width": self.con.body.shape[1],
                "n_data": self.key.body.shape[1], "keyframe_every": self.keyframe_every,
                "contact_every": self.contact_every}


    def cpu_s(self) -> float | None:
        """CPU seconds the recorder process has used so far (Linux /proc)."""
        try:
            f = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    def close(self, timeout_s: float = 60.0) -> dict:
        """Finish the file (the recorder drains what is left); counters of the rings."""
        cpu = self.cpu_s()
        self.queue.put(None)
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.kill()
        out = {"path": str(self.path), "telemetry_dropped": self.tel.dropped,
               "keyframes_dropped": self.key.dropped, "inputs_lost": self.inp.dropped,
               "recorder_exit": self.proc.exitcode, "recorder_cpu_s": cpu}
        for r in (self.tel, self.inp, self.key, self.con):
            r.close()
        return out


class Client:
    """The producer half of a Session in another process (the loop's): attached rings,
    events by the session's queue. ``close`` detaches; the Session owns the segments."""

    def __init__(self, spec: dict, queue):
        cap = spec["caps"]
        self.tel = Ring.attach(*spec["tel"], cap[0], spec["tel_width"])
        self.inp = Ring.attach(*spec["inp"], cap[1], 3)
        self.key = Ring.attach(*spec["key"], cap[2], spec["n_data"])
        self.con = Ring.attach(*spec["con"], cap[0], spec["con_width"])
        self.keyframe_every, self.contact_every = spec["keyframe_every"], spec["contact_every"]
        self.queue = queue

    def rt(self, step: int, t: float, rts) -> None:
        self.queue.put(("rt", int(step), float(t), _rt_values(rts), ""))

    def event(self, step: int, t: float, kind: str, detail: str = "") -> None:
        self.queue.put(("event", int(step), float(t), kind, detail))

    def close(self) -> None:
        for r in (self.tel, self.inp, self.key, self.con):
            r.close()


def _recorder_main(path, tel_names_shm, inp_names_shm, key_names_shm, con_names_shm, caps,
                   n_data, tel_names, in_names, wheels, meta, files, queue):
    """The recorder process: attach the rings, write until the sentinel, then drain."""
    import queue as q

    from simrt.record import topics
    from simrt.record.writer import Recorder, run_metadata

    tel = Ring.attach(*tel_names_shm, caps[0], 2 + len(tel_names))
    inp = Ring.attach(*inp_names_shm, caps[1], 3)
    key = Ring.attach(*key_names_shm, caps[2], n_data)
    nwf = F.N_WHEEL_OUT
    con = Ring.attach(*con_names_shm, caps[0], 2 + len(wheels) * nwf)
    wfields = [n for n, _u, _d in F.WHEEL_OUT_FIELDS]
    with Recorder(path) as rec:
        rec.metadata("simrt", run_metadata())
        rec.metadata("run", {k: str(v) for k, v in meta.items()})
        for name, p in files.items():
            rec.attach(name, Path(p).read_bytes(), "text/plain")
        ch = {t: rec.channel(t) for t in ("/simrt/state", "/simrt/inputs", "/simrt/keyframe",
                                          "/simrt/events", "/simrt/contact", "/simrt/rt")}
        done = False
        parent = mp.parent_process()
        while True:
            if parent is not None and not parent.is_alive():
                done = True  # the owner died: drain what is there and finish the file
            try:
                item = queue.get(timeout=DRAIN_S)
                if item is None:
                    done = True
                elif item[0] == "rt":
                    _, step, t, vals, _ = item
                    rec.write(ch["/simrt/rt"], int(t * 1e9), time.time_ns(),
                              {"step": step, "t": t, "overruns": int(vals["overruns"]),
                               "values": vals})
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
            for row in con.pop():
                ws = [{"wheel": k, "name": nm, "patches": int(row[2 + k * nwf + F.WO_NPATCH]),
                       "values": dict(zip(wfields, row[2 + k * nwf:2 + (k + 1) * nwf].tolist(),
                                          strict=True))} for k, nm in enumerate(wheels)]
                rec.write(ch["/simrt/contact"], int(row[1] * 1e9), time.time_ns(),
                          {"step": int(row[0]), "t": float(row[1]), "wheels": ws})
            for row in key.pop():
                rec.write(ch["/simrt/keyframe"], int(row[0] * 1e9), time.time_ns(),
                          topics.keyframe(int(row[1]), float(row[0]), row))
            if done and not (tel.pending or inp.pending or key.pending or con.pending):
                break
        rec.metadata("counters", {"telemetry_dropped": str(tel.dropped),
                                  "keyframes_dropped": str(key.dropped),
                                  "inputs_lost": str(inp.dropped)})
