"""JSON encoding of recorded messages that gives floats back bit for bit.

Finite floats: Python writes a float as its shortest ``repr``, which reads back to the same
double (including ``-0.0``, subnormals such as ``5e-324``, ``1e-300``, ``1.7976931348623157e308``).
Non-finite floats are not JSON (RFC 8259), so they are written as the strings ``"NaN"``,
``"Infinity"``, ``"-Infinity"`` and turned back into floats on decoding wherever the channel's
JSON schema allows a number there (a string field that holds the text "NaN" stays a string).
A NaN comes back as the canonical quiet NaN: its sign and payload are not kept by JSON (the
keyframes, base64 of the raw float64 bytes, keep every bit).

numpy scalars and arrays are accepted (``tolist()`` / ``item()``, exact for float64).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

NONFINITE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return _nonfinite_to_str(o.tolist())
    if isinstance(o, np.generic):
        return _nonfinite_to_str(o.item())
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


_strict = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=_default).encode


def _nonfinite_to_str(o: Any) -> Any:
    if isinstance(o, float):
        if math.isfinite(o):
            return o
        return "NaN" if math.isnan(o) else ("Infinity" if o > 0 else "-Infinity")
    if isinstance(o, dict):
        return {k: _nonfinite_to_str(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_nonfinite_to_str(v) for v in o]
    if isinstance(o, np.ndarray):
        return _nonfinite_to_str(o.tolist())
    if isinstance(o, np.generic):
        return _nonfinite_to_str(o.item())
    return o


def encode(obj: Any) -> bytes:
    """``obj`` -> compact UTF-8 JSON; non-finite floats as "NaN" / "Infinity" / "-Infinity"."""
    try:
        return _strict(obj).encode()
    except ValueError:  # a non-finite float somewhere (the fast path is the common case)
        return _strict(_nonfinite_to_str(obj)).encode()


def _allows_number(schema: Any) -> bool:
    if not isinstance(schema, dict):
        return schema is not False
    t = schema.get("type")
    if t is None:
        return not any(k in schema for k in ("properties", "items", "const", "enum"))
    return t == "number" or (isinstance(t, list) and "number" in t)


def _child(schema: Any, key: str) -> Any:
    if not isinstance(schema, dict):
        return schema
    props = schema.get("properties") or {}
    if key in props:
        return props[key]
    extra = schema.get("additionalProperties", True)
    return extra if isinstance(extra, dict) else (extra is not False)


def _restore(value: Any, schema: Any) -> Any:
    if isinstance(value, str):
        if value in NONFINITE and _allows_number(schema):
            return NONFINITE[value]
        return value
    if isinstance(value, dict):
        return {k: _restore(v, _child(schema, k)) for k, v in value.items()}
    if isinstance(value, list):
        items = schema.get("items", True) if isinstance(schema, dict) else schema
        return [_restore(v, items) for v in value]
    return value


def decode(data: bytes | str, schema: dict | None = None) -> Any:
    """JSON -> Python, the non-finite strings back to floats where ``schema`` allows numbers.

    ``schema`` is the channel's JSON schema; None (no schema) restores them everywhere.
    """
    obj = json.loads(data)
    raw = data if isinstance(data, bytes) else data.encode()
    if b'"NaN"' not in raw and b'Infinity"' not in raw:
        return obj
    return _restore(obj, True if schema is None else schema)
