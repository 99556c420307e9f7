"""``simrt record scene``: the live view's picture added to a recording, drawn from the
replayed run; the recording still verifies bit for bit."""

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader

from simrt.apps.cli import main
from simrt.core.step import run as run_steps
from simrt.record.check import check
from simrt.record.replay import replay
from simrt.record.scene import SceneError, add_scene
from simrt.vehicle.sim import from_run
from simrt.view.scene import Scene
from tests.record.conftest import PARAMS


def _decoded(path, topic):
    out, classes = [], {}
    with open(path, "rb") as f:
        for schema, _channel, msg in make_reader(f).iter_messages(topics=[topic]):
            if schema.id not in classes:
                pool = descriptor_pool.DescriptorPool()
                for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(fd)
                classes[schema.id] = message_factory.GetMessageClass(
                    pool.FindMessageTypeByName(schema.name))
            out.append((msg.log_time, MessageToDict(classes[schema.id].FromString(msg.data),
                                                    preserving_proto_field_name=True)))
    return out


def test_the_scene_is_the_replayed_run_and_the_recording_still_verifies(recorded, tmp_path):
    path, _, _, model = recorded
    out = tmp_path / "scene.mcap"
    rep = add_scene(path, out, hz=20.0)
    assert rep["scene_frames"] == 5 and rep["every_steps"] == 100  # 0 .. 0.2 s every 50 ms
    assert check(out)["ok"]
    a, b = replay(path), replay(out)
    assert b["ok"] and b["compared"] == a["compared"]  # the derived topics are ignored
    tfs = _decoded(out, "/simrt/tf")
    assert [t for t, _ in tfs] == [round(k * 0.05e9) for k in range(5)]  # simulated time
    assert {x["child_frame_id"] for x in tfs[0][1]["transforms"]} == set(model.body_names)
    scenes = _decoded(out, "/simrt/scene")
    ids = {e["id"] for _, s in scenes for e in s["entities"]}
    assert {"track", "contact.0", "contact.1"} | set(model.body_names) <= ids
    # the frame at step 100 is what the live view draws from that Data (before the input)
    m, d = from_run(PARAMS)
    run_steps(m.M, d, 100)
    want = Scene(m).transforms(d, round(0.05e9)).encode()
    with open(out, "rb") as f:
        got = [msg.data for _, _, msg in make_reader(f).iter_messages(topics=["/simrt/tf"])]
    assert got[1] == want


def test_bad_scene_requests_are_refused(recorded, tmp_path, capsys):
    path = recorded[0]
    with pytest.raises(SceneError, match="another file"):
        add_scene(path, path)
    assert main(["record", "scene", str(tmp_path / "none.mcap"), str(tmp_path / "o.mcap")]) == 2
    assert "none.mcap" in capsys.readouterr().err
    assert np.isfinite(add_scene(path, tmp_path / "x.mcap", hz=1.0)["scene_frames"])
