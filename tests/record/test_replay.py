"""Record a run on the runtime, replay it bit for bit; a changed value is found."""


from simrt.record.check import check
from simrt.record.reader import read
from simrt.record.replay import replay
from simrt.record.writer import Recorder


def test_the_recording_is_complete(recorded):
    path, st, final, model = recorded
    rep = check(path)
    assert rep["ok"] and rep["complete"]
    assert rep["topics"]["/simrt/state"]["messages"] == 40  # every 5 ms of 0.2 s
    assert rep["topics"]["/simrt/inputs"]["messages"] == 1
    # the initial one, every 0.05 s (steps 100 .. 400), and the final one at close
    assert rep["topics"]["/simrt/keyframe"]["messages"] == 6
    assert st["recording"]["telemetry_dropped"] == 0 and st["recording"]["inputs_lost"] == 0
    msg = read(path).topic("/simrt/inputs")[0]
    assert msg["step"] == 200 and msg["inputs"] == {"brake_demand": 2e5}


def test_replay_verifies_bit_for_bit(recorded):
    path, *_ = recorded
    rep = replay(path)
    assert rep["ok"], rep
    assert rep["compared"] == {"state": 40, "keyframe": 5, "inputs": 1}  # 5 distinct steps
    assert rep["steps"] == 400
    assert rep["files_checked"] == 5  # vehicle, track, wheel-rail file, two profiles


def test_a_changed_value_is_the_first_difference(recorded, tmp_path):
    path, *_ = recorded
    bad = tmp_path / "bad.mcap"
    src = read(path)
    with Recorder(bad) as w:
        for name, md in src.metadata.items():
            if name != "attachments":
                w.metadata(name, md)
        for name, att in src.attachments.items():
            w.attach(name, att.data, att.media_type)
        chans = {}
        for m in src.messages():
            if m.topic not in chans:
                chans[m.topic] = w.channel(m.topic)
            obj = m.data
            if m.topic == "/simrt/state" and obj["step"] == 100:
                obj["values"]["v"] = obj["values"]["v"] + 1e-12
            w.write(chans[m.topic], m.log_time_ns, m.publish_time_ns, obj)
    rep = replay(bad)
    assert not rep["ok"]
    assert rep["first_difference"]["step"] == 100
    assert rep["first_difference"]["topic"] == "/simrt/state"
    assert rep["first_difference"]["field"] == "v"
