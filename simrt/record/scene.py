"""``simrt record scene IN OUT``: a recording with the live view's picture added.

The run is rebuilt from IN and re-run with its inputs (as ``simrt replay`` does, so the
Data it draws from is the recorded run's, bit for bit), and every ``1 / hz`` s of simulated
time the same messages the live server sends are written: ``/simrt/scene``
(``foxglove.SceneUpdate``: track, bodies, contact) and ``/simrt/tf``
(``foxglove.FrameTransforms``), protobuf with their descriptor sets, at the simulated time
(the recording's timeline). OUT holds everything IN holds (channels, messages, attachments,
metadata), so ``simrt replay --verify OUT`` still compares the recorded topics bit for bit
and ignores these derived ones. A Foxglove 3D panel on OUT shows what it showed live.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from foxglove.messages import FrameTransforms, SceneUpdate
from mcap.reader import make_reader

from simrt.core import fields as F
from simrt.record.reader import read
from simrt.record.replay import advance, files_changed, input_index
from simrt.record.writer import ATTACHMENTS, Recorder
from simrt.vehicle.sim import from_run
from simrt.view.scene import Look, Scene

TOPICS = {"scene": "/simrt/scene", "tf": "/simrt/tf"}


class SceneError(ValueError):
    """A recording the scene cannot be drawn from (its message names the file and why)."""


def add_scene(src, dst, hz: float = 10.0, look: Look | None = None) -> dict:
    """Write dst = src + the scene topics at ``hz`` (simulated time); a summary."""
    src, dst = Path(src), Path(dst)
    if not hz > 0:
        raise SceneError(f"--hz: {hz} must be > 0")
    if src.resolve() == dst.resolve():
        raise SceneError(f"{dst}: the output must be another file than the input")
    rec = read(src)
    if not rec.complete:
        raise SceneError(f"{src}: incomplete recording (a killed writer); run "
                         "`simrt record check` on it")
    meta = rec.metadata.get("run")
    if meta is None:
        raise SceneError(f"{src}: no run metadata: not a simrt run recording")
    why = files_changed(rec, meta)
    if why:
        raise SceneError(f"{src}: {why}")
    model, d = from_run(meta)
    in_idx = input_index(model)
    inputs, last = defaultdict(list), int(d[model.adr[F.A_STEP]])
    for m in rec.messages(["/simrt/inputs", "/simrt/state"]):
        step = int(m.data["step"])
        last = max(last, step)
        if m.topic == "/simrt/inputs":
            inputs[step] += [(in_idx[n], float(v)) for n, v in m.data["inputs"].items()]
    dt = model.settings["dt"]
    every = max(1, round(1.0 / (hz * dt)))
    scene = Scene(model, look or Look())
    at_time = int(model.adr[F.A_TIME])
    with Recorder(dst) as out:
        copied = _copy(src, out)
        ch_scene = out.raw_channel(TOPICS["scene"], "protobuf", "foxglove.SceneUpdate",
                                   "protobuf", SceneUpdate.get_schema().data)
        ch_tf = out.raw_channel(TOPICS["tf"], "protobuf", "foxglove.FrameTransforms",
                                "protobuf", FrameTransforms.get_schema().data)
        cur = int(d[model.adr[F.A_STEP]])
        n = 0
        for target in range(-(-cur // every) * every, last + 1, every):  # from cur, rounded up
            cur = advance(model, d, cur, target, inputs)
            t_ns = round(d[at_time] * 1e9)
            poses = scene.poses(d)
            if scene.track_due(d):
                out.write_raw(ch_scene, t_ns, t_ns, scene.track(d, t_ns).encode(), n)
            out.write_raw(ch_scene, t_ns, t_ns, scene.bodies_update(d, t_ns, poses).encode(),
                          n)
            out.write_raw(ch_tf, t_ns, t_ns, scene.transforms(d, t_ns, poses).encode(), n)
            n += 1
    return {"input": str(src), "output": str(dst), "copied_messages": copied,
            "scene_frames": n, "hz": hz, "every_steps": every, "last_step": last}


def _copy(src: Path, out: Recorder) -> int:
    """Every channel, message, attachment and metadata record of src into out."""
    n = 0
    with open(src, "rb") as f:
        r = make_reader(f)
        ids: dict[int, int] = {}
        for schema, channel, msg in r.iter_messages(log_time_order=False):
            if channel.id not in ids:
                ids[channel.id] = out.raw_channel(
                    channel.topic, channel.message_encoding, schema.name if schema else "",
                    schema.encoding if schema else "", schema.data if schema else b"",
                    metadata=dict(channel.metadata))
            out.write_raw(ids[channel.id], msg.log_time, msg.publish_time, msg.data,
                          msg.sequence)
            n += 1
        for a in r.iter_attachments():
            out.attach(a.name, a.data, a.media_type, log_time_ns=a.log_time,
                       create_time_ns=a.create_time)
        for md in r.iter_metadata():
            if md.name != ATTACHMENTS:  # attach() writes those again
                out.metadata(md.name, dict(md.metadata))
    return n
