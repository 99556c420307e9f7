"""CAN codec for the simrt rig bus: DBC encode/decode with E2E checks, range checks, staleness.

Frame protection (every message of ``config/can/simrt_rig.dbc``): an 8-bit ``CRC`` signal on a
byte boundary (byte 0) and a 4-bit alive ``Counter`` (0..15, +1 per frame, wrapping). The CRC is
CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, no reflection, xorout 0xFF; check value 0x4B for
b"123456789"; computed by ``crccheck.crc.Crc8SaeJ1850``) over ``[frame_id & 0xFF]`` followed
by every payload byte except the CRC byte, so the ID low byte works like an AUTOSAR E2E data
ID (a frame copied onto another ID fails). The low ID bytes of the DBC's messages must
therefore be distinct (checked at load).

``Codec.decode`` never raises on bus input; a rejected frame returns None and increments
``Codec.rejected[reason]``, checked in this order:

- ``error_frame`` / ``remote_frame`` / ``extended_id``: frame kinds that the rig bus never uses;
- ``fd_frame``: a CAN FD frame for a classic DBC message (the rig bus is classic CAN);
- ``unknown_id``: not in the DBC;  ``bad_length``: DLC differs from the DBC length;
- ``bad_crc``;  ``decode_error``: cantools could not decode (should not happen after the above);
- ``bad_counter``: counter advanced by 0 (stuck/repeated) or more than ``max_counter_jump``. The
  reference is the counter of the last CRC-valid frame of that message, so after a loss one frame
  is rejected and the next one resynchronises; the first frame, or one arriving after the
  message timeout, is accepted as a fresh start;
- ``out_of_range``: a physical value outside the DBC [min|max], or a VAL_ entry named "invalid".

Units are those of the DBC (km/h, bar, N.m); convert to SI at the boundary.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import cantools
from crccheck.crc import Crc8SaeJ1850

DEFAULT_DBC = Path(__file__).resolve().parents[2] / "config" / "can" / "simrt_rig.dbc"
COUNTER, CRC = "Counter", "CRC"
REASONS = ("error_frame", "remote_frame", "extended_id", "fd_frame", "unknown_id", "bad_length",
           "bad_crc", "decode_error", "bad_counter", "out_of_range")


def crc8_sae_j1850(data: bytes | bytearray, init: int = 0xFF) -> int:
    """CRC-8/SAE-J1850 of ``data`` (poly 0x1D, init 0xFF, xorout 0xFF), via ``crccheck``."""
    return Crc8SaeJ1850.calc(data, init)


def frame_crc(frame_id: int, data: bytes | bytearray, crc_byte: int = 0) -> int:
    """Frame CRC: CRC-8/SAE-J1850 over ``frame_id & 0xFF`` then ``data`` without ``crc_byte``.

    A ``crc_byte`` outside ``data`` excludes nothing (every byte of ``data`` is covered).
    """
    head = bytes((frame_id & 0xFF,))
    if 0 <= crc_byte < len(data):
        return Crc8SaeJ1850.calc(head + data[:crc_byte] + data[crc_byte + 1:])
    return Crc8SaeJ1850.calc(head + data)


@dataclass(slots=True)
class Decoded:
    """An accepted frame: physical values by signal name (Counter/CRC included), receive time s,
    and ``jump``, the counter advance from the previous frame (0 for a fresh start)."""

    name: str
    frame_id: int
    counter: int
    jump: int
    values: dict[str, Any]
    t_s: float


@dataclass(slots=True)
class _Msg:
    msg: Any                              # cantools Message
    crc_byte: int
    timeout_s: float                      # SimrtTimeoutMs attribute
    cycle_s: float                        # GenMsgCycleTime attribute
    payload: tuple[str, ...]              # signal names without Counter/CRC
    limits: tuple[tuple[str, float, float, frozenset], ...]   # name, lo, hi, invalid values
    bounds: tuple[tuple[str, float, float], ...]              # name, DBC min, DBC max
    tx_counter: int = 0
    last: tuple[int, float] | None = field(default=None)      # (counter, t_s) last CRC-valid


class Codec:
    """Loads and checks the DBC once; ``encode`` / ``decode`` are then lean per-frame calls."""

    def __init__(self, dbc_path: str | Path = DEFAULT_DBC, max_counter_jump: int = 1):
        db = cantools.database.load_file(str(dbc_path), strict=True)
        self.db = db
        self.max_counter_jump = int(max_counter_jump)
        self.by_name: dict[str, _Msg] = {}
        self.by_id: dict[int, _Msg] = {}
        self.rejected: dict[str, int] = dict.fromkeys(REASONS, 0)
        self.rx_ok = 0
        seen_sig: set[str] = set()
        low_bytes: set[int] = set()
        for m in db.messages:
            sig = {s.name: s for s in m.signals}
            crc, ctr = sig.get(CRC), sig.get(COUNTER)
            if crc is None or ctr is None or crc.length != 8 or crc.start % 8 or ctr.length != 4:
                raise ValueError(f"{m.name}: needs an 8-bit byte-aligned CRC and 4-bit Counter")
            if m.is_extended_frame or (m.frame_id & 0xFF) in low_bytes:
                raise ValueError(f"{m.name}: extended id or ID low byte not unique")
            low_bytes.add(m.frame_id & 0xFF)
            attrs = m.dbc.attributes if m.dbc else {}
            if "SimrtTimeoutMs" not in attrs or attrs["SimrtTimeoutMs"].value <= 0:
                raise ValueError(f"{m.name}: missing SimrtTimeoutMs attribute")
            payload = tuple(n for n in sig if n not in (CRC, COUNTER))
            if seen_sig & set(payload):
                raise ValueError(f"{m.name}: payload signal names must be unique in the DBC")
            seen_sig |= set(payload)
            limits = []
            for n in payload:
                s = sig[n]
                tol = 0.5 * abs(s.scale)   # half a resolution step: float noise, never a step
                bad = frozenset(k for k, v in (s.choices or {}).items()
                                if str(v).lower() == "invalid")
                limits.append((n, s.minimum - tol, s.maximum + tol, bad))
            info = _Msg(m, crc.start // 8, attrs["SimrtTimeoutMs"].value / 1000.0,
                        (m.cycle_time or 0) / 1000.0, payload, tuple(limits),
                        tuple((n, sig[n].minimum, sig[n].maximum) for n in payload))
            self.by_name[m.name] = self.by_id[m.frame_id] = info

    def timeout_s(self, name: str) -> float:
        """Signal timeout of message ``name`` in s (DBC attribute SimrtTimeoutMs)."""
        return self.by_name[name].timeout_s

    def cycle_s(self, name: str) -> float:
        """Nominal cycle of message ``name`` in s (DBC attribute GenMsgCycleTime)."""
        return self.by_name[name].cycle_s

    def seal(self, frame_id: int, data: bytes | bytearray) -> bytearray:
        """Return ``data`` with its CRC byte set for ``frame_id`` (tools and tests)."""
        out = bytearray(data)
        pos = self.by_id[frame_id].crc_byte
        out[pos] = frame_crc(frame_id, out, pos)
        return out

    def encode(self, name: str, values: dict[str, float], clip: bool = True) -> can.Message:
        """Frame for message ``name`` from physical ``values`` (all payload signals, DBC units).

        Counter (per-message, +1 each call) and CRC are filled in. With ``clip`` finite values
        are clipped to the DBC range (e.g. -1e-9 km/h -> 0); NaN or missing signals raise.
        """
        m = self.by_name[name]
        vals = dict(values)
        if clip:
            for n, lo, hi in m.bounds:
                vals[n] = min(max(vals[n], lo), hi)
        vals[COUNTER], vals[CRC] = m.tx_counter, 0
        data = bytearray(m.msg.encode(vals, scaling=True, padding=False, strict=True))
        m.tx_counter = (m.tx_counter + 1) & 0xF
        data[m.crc_byte] = frame_crc(m.msg.frame_id, data, m.crc_byte)
        return can.Message(arbitration_id=m.msg.frame_id, data=data, is_extended_id=False)

    def _reject(self, reason: str) -> None:
        self.rejected[reason] += 1
        return None

    def decode(self, msg: can.Message, now_s: float) -> Decoded | None:
        """Validate and decode ``msg`` received at ``now_s`` (s, any monotonic clock).

        Returns None (reason counted in ``rejected``) or a ``Decoded`` (``rx_ok`` counted).
        """
        if msg.is_error_frame:
            return self._reject("error_frame")
        if msg.is_remote_frame:
            return self._reject("remote_frame")
        if msg.is_extended_id:
            return self._reject("extended_id")
        m = self.by_id.get(msg.arbitration_id)
        if msg.is_fd and not (m is not None and m.msg.is_fd):
            return self._reject("fd_frame")
        if m is None:
            return self._reject("unknown_id")
        data = bytes(msg.data or b"")
        if len(data) != m.msg.length or msg.dlc != m.msg.length:
            return self._reject("bad_length")
        if data[m.crc_byte] != frame_crc(msg.arbitration_id, data, m.crc_byte):
            return self._reject("bad_crc")
        try:
            values = m.msg.decode(data, decode_choices=False, scaling=True)
            ctr = int(values[COUNTER])
        except Exception:  # cantools raises several types; never crash the loop
            return self._reject("decode_error")
        last, m.last = m.last, (ctr, now_s)
        jump = 0
        if last is not None and 0.0 <= now_s - last[1] <= m.timeout_s:
            jump = (ctr - last[0]) & 0xF
            if not 1 <= jump <= self.max_counter_jump:
                return self._reject("bad_counter")
        for n, lo, hi, bad in m.limits:
            v = values[n]
            if not lo <= v <= hi or v in bad:
                return self._reject("out_of_range")
        self.rx_ok += 1
        return Decoded(m.msg.name, msg.arbitration_id, ctr, jump, values, now_s)


class Signals:
    """Latest accepted value of every payload signal with its staleness rule.

    ``safe`` maps signal names or fnmatch patterns (e.g. ``"Valve*": 0``) to the value returned
    while a signal is stale or was never received; unmatched signals default to None ("not
    provided"). ``stale_events[message]`` counts fresh -> stale transitions, once per episode.
    """

    def __init__(self, codec: Codec, safe: dict[str, Any] | None = None):
        safe = safe or {}
        self._payload = {k: m.payload for k, m in codec.by_name.items()}
        self._timeout = {k: m.timeout_s for k, m in codec.by_name.items()}
        self._msg_of = {n: k for k, m in codec.by_name.items() for n in m.payload}
        self._safe: dict[str, Any] = {}
        for n in self._msg_of:
            hit = [v for p, v in safe.items() if fnmatch.fnmatchcase(n, p)]
            self._safe[n] = safe[n] if n in safe else (hit[0] if hit else None)
        self._val: dict[str, Any] = {}
        self._t: dict[str, float] = {}
        self._stale: set[str] = set()
        self.stale_events: dict[str, int] = dict.fromkeys(codec.by_name, 0)

    def update(self, dec: Decoded) -> None:
        """Store the payload values of an accepted frame, stamped with ``dec.t_s``."""
        for n in self._payload[dec.name]:
            self._val[n] = dec.values[n]
        self._t[dec.name] = dec.t_s
        self._stale.discard(dec.name)

    def fresh(self, message: str, now_s: float) -> bool:
        """True if ``message`` was received within its timeout; counts a stale transition."""
        t = self._t.get(message)
        if t is not None and now_s - t <= self._timeout[message]:
            return True
        if t is not None and message not in self._stale:
            self._stale.add(message)
            self.stale_events[message] += 1
        return False

    def get(self, name: str, now_s: float) -> tuple[Any, bool]:
        """(value, valid) of signal ``name`` at ``now_s`` s; (safe value, False) when stale."""
        if self.fresh(self._msg_of[name], now_s):
            return self._val[name], True
        return self._safe[name], False

    def poll(self, now_s: float) -> None:
        """Update staleness of every message (so episodes count even if nobody calls ``get``)."""
        for k in self._timeout:
            self.fresh(k, now_s)
