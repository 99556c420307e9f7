"""Standard topics of a simrt recording and their JSON schemas (``jsonschema`` + ``json``).

Foxglove opens such MCAP files natively. Every message carries ``step`` (the loop's step
index) and ``t`` (simulated time, s). Named values live in a ``values`` object whose members
are numbers; a number may also be one of the strings "NaN", "Infinity", "-Infinity" (see
``simrt.record.codec``), which ``NUMBER`` allows.

| topic | what |
|---|---|
| ``/simrt/inputs`` | inputs as events: what changed, and the step from whose start it holds |
| ``/simrt/state`` | decimated state / outputs telemetry |
| ``/simrt/contact`` | decimated per-wheel contact telemetry |
| ``/simrt/rt`` | real-time statistics of the loop over the last window |
| ``/simrt/keyframe`` | the full Data buffer, bit exact (base64 of little-endian float64) |
| ``/simrt/events`` | lifecycle changes, faults, overruns, scenario events |

Recommended times: ``log_time_ns`` = simulated time of the step in ns (the timeline Foxglove
shows and replay aligns on), ``publish_time_ns`` = CLOCK_REALTIME when the loop published it.
"""

from __future__ import annotations

import base64
import copy
import hashlib
from collections.abc import Iterable, Mapping

import numpy as np

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

NUMBER = {"type": ["number", "string"], "pattern": "^(NaN|-?Infinity)$"}
STEP = {"type": "integer", "minimum": 0, "description": "step index of the loop"}
TIME = {**NUMBER, "description": "simulated time [s]"}


def _values(description: str) -> dict:
    return {"type": "object", "description": description, "additionalProperties": NUMBER}


def _object(title: str, description: str, props: dict, required: Iterable[str]) -> dict:
    return {"$schema": SCHEMA_DIALECT, "title": title, "description": description,
            "type": "object", "properties": props, "required": list(required)}


INPUTS = _object(
    "simrt.Inputs", "inputs that changed, effective from the start of step `step`",
    {"step": STEP, "t": TIME,
     "source": {"type": "string", "description": "can, zenoh, scenario, command, ..."},
     "inputs": _values("changed inputs by field name (SI units)")},
    ("step", "t", "inputs"))

STATE = _object(
    "simrt.State", "decimated state and outputs at the end of step `step`",
    {"step": STEP, "t": TIME, "values": _values("named values (SI units)")},
    ("step", "t", "values"))

CONTACT = _object(
    "simrt.Contact", "decimated contact telemetry, one entry per wheel",
    {"step": STEP, "t": TIME,
     "wheels": {"type": "array", "items": {
         "type": "object",
         "properties": {"wheel": {"type": "integer", "minimum": 0},
                        "name": {"type": "string"},
                        "patches": {"type": "integer", "minimum": 0},
                        "values": _values("contact values of this wheel (SI units)")},
         "required": ["wheel", "values"]}}},
    ("step", "t", "wheels"))

RT = _object(
    "simrt.Rt", "real-time statistics over the window ending at step `step`",
    {"step": STEP, "t": TIME,
     "overruns": {"type": "integer", "minimum": 0, "description": "since start"},
     "values": _values("e.g. compute_max_ns, compute_mean_ns, lateness_max_ns, period_ns")},
    ("step", "t", "values"))

KEYFRAME = _object(
    "simrt.Keyframe", "the full Data buffer at the end of step `step`, bit exact",
    {"step": STEP, "t": TIME,
     "n": {"type": "integer", "minimum": 0, "description": "number of float64 values"},
     "dtype": {"const": "<f8"},
     "data": {"type": "string", "contentEncoding": "base64",
              "description": "base64 of the little-endian float64 bytes"},
     "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$",
                "description": "sha256 of the raw bytes (before base64)"}},
    ("step", "t", "n", "dtype", "data", "sha256"))

EVENTS = _object(
    "simrt.Event", "something that happened at step `step`",
    {"step": STEP, "t": TIME,
     "kind": {"type": "string", "description": "lifecycle, fault, overrun, scenario, ..."},
     "detail": {"type": "string"},
     "data": _values("numbers that go with the event")},
    ("step", "t", "kind"))

TOPICS: dict[str, dict] = {
    "/simrt/inputs": INPUTS,
    "/simrt/state": STATE,
    "/simrt/contact": CONTACT,
    "/simrt/rt": RT,
    "/simrt/keyframe": KEYFRAME,
    "/simrt/events": EVENTS,
}


def schema(topic: str, fields: Mapping[str, str] | Iterable[str] = ()) -> tuple[str, dict]:
    """(schema name, JSON schema) of a standard topic.

    ``fields`` (names, or names -> descriptions) are listed as explicit properties of the
    ``values`` object (of each wheel for ``/simrt/contact``), so that viewers offer them;
    other names stay allowed.
    """
    s = copy.deepcopy(TOPICS[topic])
    fields = dict(fields) if isinstance(fields, Mapping) else {f: "" for f in fields}
    if fields:
        target = s["properties"].get("values") or s["properties"].get("inputs")
        if topic == "/simrt/contact":
            target = s["properties"]["wheels"]["items"]["properties"]["values"]
        if target is not None:
            target["properties"] = {k: ({**NUMBER, "description": d} if d else dict(NUMBER))
                                    for k, d in fields.items()}
    return s["title"], s


def keyframe(step: int, t: float, data: np.ndarray) -> dict:
    """The ``/simrt/keyframe`` message of a float64 buffer (any shape, flattened C order)."""
    a = np.asarray(data)
    if a.dtype != np.float64:
        raise TypeError(f"keyframe data must be float64, got {a.dtype}")
    raw = np.ascontiguousarray(a, dtype="<f8").tobytes()
    return {"step": int(step), "t": float(t), "n": a.size, "dtype": "<f8",
            "data": base64.b64encode(raw).decode("ascii"),
            "sha256": hashlib.sha256(raw).hexdigest()}


def keyframe_array(msg: Mapping) -> np.ndarray:
    """The float64 buffer of a ``/simrt/keyframe`` message; ValueError if its hash is wrong."""
    if msg.get("dtype", "<f8") != "<f8":
        raise ValueError(f"keyframe dtype {msg.get('dtype')!r}, expected '<f8'")
    raw = base64.b64decode(msg["data"], validate=True)
    if hashlib.sha256(raw).hexdigest() != msg["sha256"]:
        raise ValueError(f"keyframe of step {msg.get('step')}: sha256 mismatch")
    a = np.frombuffer(raw, dtype="<f8").astype(np.float64)
    if a.size != msg.get("n", a.size):
        raise ValueError(f"keyframe of step {msg.get('step')}: {a.size} values, "
                         f"expected {msg['n']}")
    return a
