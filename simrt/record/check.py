"""``simrt record check FILE``: is a recording complete, what is in it, are its hashes right.

``check(path)`` reads the whole file once and returns a JSON-serialisable report;
``render(report)`` formats it for a terminal. ``report["ok"]``: complete, every attachment's
hash right, every message decodable, steps never going back within a topic.
"""

from __future__ import annotations

import os
from typing import Any

from simrt.record.reader import RecordingError, decode, read


def _new_topic(schema: str) -> dict[str, Any]:
    return {"schema": schema, "messages": 0, "undecodable": 0, "first_step": None,
            "last_step": None, "step_regressions": 0, "first_t": None, "last_t": None,
            "first_log_time_ns": None, "last_log_time_ns": None}


def check(path: str | os.PathLike) -> dict[str, Any]:
    """Report on one recording (never raises for a damaged file: it says so in ``notes``)."""
    report: dict[str, Any] = {"path": str(path), "ok": False, "complete": False,
                              "size_bytes": None, "profile": "", "library": "", "messages": 0,
                              "topics": {}, "time_span_s": None, "attachments": {},
                              "attachments_ok": False, "metadata": {},
                              "bytes_unreadable_tail": None, "notes": []}
    try:
        rec = read(path)
    except RecordingError as e:
        report["notes"].append(str(e))
        return report
    topics: dict[str, dict[str, Any]] = {
        c.topic: _new_topic(c.schema_name) for c in rec.channels.values()}
    first = last = None
    total = 0
    for c, m in rec.raw_messages():
        st = topics.setdefault(c.topic, _new_topic(c.schema_name))
        st["messages"] += 1
        total += 1
        first = m.log_time if first is None else min(first, m.log_time)
        last = m.log_time if last is None else max(last, m.log_time)
        if st["first_log_time_ns"] is None:
            st["first_log_time_ns"] = m.log_time
        st["last_log_time_ns"] = m.log_time
        try:
            obj = decode(c, m.data)
        except ValueError:
            st["undecodable"] += 1
            continue
        if not isinstance(obj, dict):
            continue
        step, t = obj.get("step"), obj.get("t")
        if isinstance(step, int):
            if st["first_step"] is None:
                st["first_step"] = step
            elif st["last_step"] is not None and step < st["last_step"]:
                st["step_regressions"] += 1
            st["last_step"] = step
        if isinstance(t, int | float):
            if st["first_t"] is None:
                st["first_t"] = t
            st["last_t"] = t

    notes = list(rec.notes)
    if rec.complete and rec.statistics is not None:
        by_id = rec.statistics.channel_message_counts
        for cid, ch in rec.channels.items():
            want, got = by_id.get(cid, 0), topics.get(ch.topic, {}).get("messages", 0)
            if want != got:
                notes.append(f"{ch.topic}: summary counts {want} messages, file holds {got}")
    for name, st in topics.items():
        if st["undecodable"]:
            notes.append(f"{name}: {st['undecodable']} messages not decodable")
        if st["step_regressions"]:
            notes.append(f"{name}: step went back {st['step_regressions']} times")

    report.update(
        complete=rec.complete, size_bytes=rec.size_bytes, profile=rec.profile,
        library=rec.library, messages=total, topics=dict(sorted(topics.items())),
        time_span_s=None if first is None else (last - first) / 1e9,
        attachments={a.name: {"media_type": a.media_type, "bytes": len(a.data),
                              "sha256": a.sha256, "expected_sha256": a.expected_sha256,
                              "hash_ok": a.ok} for a in rec.attachments.values()},
        attachments_ok=rec.attachments_ok, missing_attachments=rec.missing_attachments,
        metadata={k: sorted(v) for k, v in sorted(rec.metadata.items())},
        bytes_unreadable_tail=rec.bytes_unreadable_tail, notes=notes)
    report["ok"] = bool(rec.complete and rec.attachments_ok and not any(
        st["undecodable"] or st["step_regressions"] for st in topics.values()))
    return report


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def render(report: dict[str, Any]) -> str:
    """The report as plain text (one screen for a typical recording)."""
    r = report
    size = r.get("size_bytes")
    lines = [f"{r['path']}: {'OK' if r['ok'] else 'NOT OK'}",
             f"  complete        {'yes (footer, summary)' if r['complete'] else 'no'}",
             f"  size            {_fmt(size)} bytes"
             + (f", {r['bytes_unreadable_tail']} unreadable at the end"
                if r.get("bytes_unreadable_tail") else ""),
             f"  library         {r.get('library') or '-'}",
             f"  messages        {r['messages']}"
             + (f" over {r['time_span_s']:.6g} s" if r.get("time_span_s") is not None else "")]
    if r["topics"]:
        w = max(len(t) for t in r["topics"])
        lines.append(f"  {'topic':<{w}}  {'messages':>9}  {'steps':>21}  {'t [s]':>23}")
        for name, st in r["topics"].items():
            steps = f"{_fmt(st['first_step'])}..{_fmt(st['last_step'])}"
            ts = f"{_fmt(st['first_t'])}..{_fmt(st['last_t'])}"
            lines.append(f"  {name:<{w}}  {st['messages']:>9}  {steps:>21}  {ts:>23}")
    if r["attachments"]:
        lines.append("  attachments")
        for name, a in r["attachments"].items():
            lines.append(f"    {name}  {a['bytes']} bytes  {a['media_type']}  sha256 "
                         f"{a['sha256'][:16]}  {'ok' if a['hash_ok'] else 'MISMATCH'}")
    for name in r.get("missing_attachments") or []:
        lines.append(f"    {name}  MISSING (hash recorded)")
    if r["metadata"]:
        lines.append("  metadata")
        for name, keys in r["metadata"].items():
            lines.append(f"    {name}: {', '.join(keys)}")
    if r["notes"]:
        lines.append("  notes")
        lines.extend(f"    - {n}" for n in r["notes"])
    return "\n".join(lines)
