"""Property-based tests of the CAN codec and the bridge's receive path (hypothesis).

Any frame (11/29-bit id, DLC, payload, error/remote/FD flags) and any receive time: the codec
never raises, a rejected frame is counted under exactly one reason, and an accepted frame's
values lie inside the DBC's [min|max] (read with cantools, not with the codec's own tables).
Sealed frames (valid CRC) on the DBC's ids reach the counter and range checks.
"""

import math
import os
import uuid

import can
import cantools
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_bridge.can.bridge import CanBridge
from hil_bridge.can.codec import DEFAULT_DBC, REASONS, Codec, frame_crc
from simrt.runtime import io as sio
from simrt.runtime.io import IoPort

DB = cantools.database.load_file(str(DEFAULT_DBC), strict=True)
IDS = [m.frame_id for m in DB.messages]
ENCODER = Codec()  # builds the near-valid frames (its counters set per frame)
_DECODER = Codec()


def _fresh() -> Codec:
    """The decoder with its state as new (loading the DBC each example is slow)."""
    c = _DECODER
    c.rejected = dict.fromkeys(REASONS, 0)
    c.rx_ok = 0
    for m in c.by_name.values():
        m.last, m.tx_counter = None, 0
    return c
FAST = settings(max_examples=int(os.environ.get("SIMRT_FUZZ_EXAMPLES", 150)), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

ids = st.one_of(st.sampled_from(IDS), st.integers(0, 0x7FF), st.integers(0, 0x1FFFFFFF))
times = st.one_of(st.floats(0, 1e6), st.floats(allow_nan=True, allow_infinity=True))


@st.composite
def frames(draw, sealed: bool = False):
    """A can.Message with any id, flags, DLC and payload (sealed: CRC byte valid)."""
    fid = draw(ids)
    fd = draw(st.booleans())
    data = bytearray(draw(st.binary(max_size=64 if fd else 8)))
    if sealed and data:
        data[0] = frame_crc(fid, data, 0)
    dlc = draw(st.one_of(st.just(len(data)), st.integers(0, 15 if not fd else 64)))
    msg = can.Message(arbitration_id=fid, data=data, is_fd=fd,
                      is_extended_id=draw(st.booleans()) if fid <= 0x7FF else True,
                      is_remote_frame=draw(st.booleans()), is_error_frame=draw(st.booleans()),
                      bitrate_switch=fd and draw(st.booleans()), check=False)
    msg.dlc = dlc
    return msg


@st.composite
def near_valid(draw):
    """A valid frame of a DBC message (random in-range or raw values, random counter) with
    at most a few mutations: a flag set, the DLC or id changed, a byte flipped, the CRC
    resealed after the flip."""
    m = draw(st.sampled_from(DB.messages))
    codec = ENCODER
    vals = {s.name: draw(st.integers(int(s.minimum), int(s.maximum)) if s.scale == 1
                         else st.floats(s.minimum, s.maximum))
            for s in m.signals if s.name not in ("CRC", "Counter")}
    codec.by_name[m.name].tx_counter = draw(st.integers(0, 15))
    msg = codec.encode(m.name, vals)
    data = bytearray(msg.data)
    for _ in range(draw(st.integers(0, 2))):
        what = draw(st.sampled_from(["fd", "remote", "error", "ext", "dlc", "id", "byte",
                                     "byte_sealed"]))
        if what == "fd":
            msg.is_fd = True
        elif what == "remote":
            msg.is_remote_frame = True
        elif what == "error":
            msg.is_error_frame = True
        elif what == "ext":
            msg.is_extended_id = True
        elif what == "dlc":
            msg.dlc = draw(st.integers(0, 15))
        elif what == "id":
            msg.arbitration_id = draw(st.sampled_from(IDS))
        else:
            data[draw(st.integers(0, 7))] ^= draw(st.integers(1, 255))
            if what == "byte_sealed":
                data[0] = frame_crc(msg.arbitration_id, data, 0)
    msg.data = data
    return msg


def _in_dbc_range(name: str, values: dict) -> None:
    m = DB.get_message_by_name(name)
    for s in m.signals:
        v = values[s.name]
        assert math.isfinite(v), (name, s.name, v)
        assert s.minimum <= v <= s.maximum, (name, s.name, v, s.minimum, s.maximum)
        assert str((s.choices or {}).get(v, "")).lower() != "invalid", (name, s.name, v)


def _check(codec: Codec, msg: can.Message, now: float) -> None:
    before_ok, before = codec.rx_ok, dict(codec.rejected)
    dec = codec.decode(msg, now)
    delta = {r: codec.rejected[r] - before[r] for r in REASONS}
    if dec is None:
        assert sorted(delta.values()) == [0] * (len(REASONS) - 1) + [1], delta
        assert codec.rx_ok == before_ok
    else:
        assert not any(delta.values()) and codec.rx_ok == before_ok + 1
        assert not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id)
        assert not msg.is_fd, "an FD frame accepted on the classic rig bus"
        _in_dbc_range(dec.name, dec.values)


@FAST
@given(st.lists(st.tuples(st.one_of(frames(), frames(sealed=True)), times), max_size=20))
def test_any_frame_never_raises_counted_or_in_range(seq):
    codec = _fresh()
    for msg, now in seq:
        _check(codec, msg, now)


@FAST
@given(st.lists(st.tuples(near_valid(), st.floats(0, 10)), min_size=1, max_size=10))
def test_near_valid_frames_counted_or_in_range(seq):
    codec = _fresh()
    for msg, now in sorted(seq, key=lambda x: x[1]):
        _check(codec, msg, now)


def test_fd_frame_rejected():
    """Regression (fuzzing): a CAN FD frame (is_fd, bitrate switch) carrying a valid
    WSP_Valves payload was accepted; the rig bus and every DBC message are classic CAN."""
    codec = Codec()
    msg = codec.encode("WSP_Valves", {"Valve1": 0, "Valve2": 0, "Valve3": 0, "Valve4": 0})
    msg.is_fd = msg.bitrate_switch = True
    assert codec.decode(msg, 0.0) is None and codec.rejected["fd_frame"] == 1
    assert codec.rx_ok == 0


@FAST
@given(name=st.sampled_from([m.name for m in DB.messages]),
       raw=st.binary(min_size=8, max_size=8), counters=st.lists(st.integers(0, 15), max_size=6),
       t0=st.floats(0, 1e4), gaps=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_sealed_dbc_frames_reach_every_check(name, raw, counters, t0, gaps):
    """Valid-CRC frames of DBC messages with random payloads and counters: rejected only for
    bad_counter or out_of_range, otherwise inside the DBC ranges."""
    codec = _fresh()
    m = DB.get_message_by_name(name)
    ctr = next(s for s in m.signals if s.name == "Counter")
    now = t0
    for c, gap in zip(counters, gaps, strict=False):
        data = bytearray(raw)
        data[ctr.start // 8] = (data[ctr.start // 8] & ~(0xF << (ctr.start % 8)) & 0xFF
                                | (c << (ctr.start % 8)))
        msg = can.Message(arbitration_id=m.frame_id, data=codec.seal(m.frame_id, data),
                          is_extended_id=False)
        now += gap
        before = dict(codec.rejected)
        dec = codec.decode(msg, now)
        if dec is None:
            hit = [r for r in REASONS if codec.rejected[r] != before[r]]
            assert hit in (["bad_counter"], ["out_of_range"]), hit
        else:
            _in_dbc_range(name, dec.values)


class _Loop:
    """The loop's side of an IoPort on plain arrays (as tests/hil_bridge/can/test_bridge)."""

    def __init__(self, n_axles=4):
        self.io = np.zeros(IoPort.size(n_axles, ["traction_zero"]))
        self.lock = np.zeros(sio.N_LOCK, np.int64)
        self.port = IoPort(self.io, self.lock, n_axles, ["traction_zero"])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(frames(), frames(sealed=True)), max_size=30),
       st.integers(1, 4))
def test_bridge_receive_never_raises_inputs_in_range(batch, cycles):
    """The bridge's receive path (every family enabled) on a virtual bus: every frame is
    counted (accepted or by reason), no bus error, and the inputs it writes stay in range."""
    cfg = {"interface": "virtual", "channel": f"fuzz-{uuid.uuid4().hex}",
           "receive_own_messages": False}
    loop = _Loop()
    with can.Bus(**cfg) as inj, CanBridge(loop.port, cfg, axles=4,
                                          inputs={"wsp": True, "traction": True,
                                                  "pressure": True}) as bridge:
        n0 = bridge.stats()["rx_ok"] + sum(bridge.stats()["rx_rejected"].values())
        for msg in batch:
            inj.send(msg)
        for k in range(cycles):
            bridge.step(100.0 + 0.01 * k)
        s = bridge.stats()
        assert s["rx_errors"] == 0
        assert s["rx_ok"] + sum(s["rx_rejected"].values()) - n0 == len(batch)
        ins = loop.port.read_inputs()
        for k in range(4):
            assert ins[f"axle{k}.wsp"] in (0.0, 1.0, 2.0)
            assert -20000.0 <= ins[f"axle{k}.traction"] <= 20000.0
            assert 0.0 <= ins[f"axle{k}.p_meas"] <= 10e5
            assert all(math.isfinite(ins[f"axle{k}.{f}"]) for f in ("wsp", "traction",
                                                                    "p_meas"))
