"""Reading a simrt MCAP recording, complete or cut short.

A complete file (footer and summary present) is read through its indexes
(``mcap.reader.make_reader``). A file whose writer was killed has no summary and no footer and
ends inside a record; it is read front to back (``mcap.stream_reader.StreamReader``) up to the
last complete record: every message of every complete chunk comes back, the partial chunk is
dropped, and ``bytes_unreadable_tail`` says how many bytes at the end could not be read.

Messages are decoded with ``simrt.record.codec.decode`` against their channel's JSON schema;
attachments are checked against the sha256 of the "attachments" metadata records.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.reader import make_reader
from mcap.records import Attachment as McapAttachment
from mcap.records import Channel as McapChannel
from mcap.records import Footer, Header, Metadata, Schema, Statistics
from mcap.records import Message as McapMessage
from mcap.stream_reader import MAGIC_SIZE, StreamReader

from simrt.record import codec
from simrt.record.writer import ATTACHMENTS

MAGIC = b"\x89MCAP0\r\n"


class RecordingError(ValueError):
    """The file is not an MCAP recording at all (missing, empty, wrong magic)."""


@dataclass(frozen=True)
class Message:
    """One decoded message. ``data``: the JSON object (None if it could not be decoded)."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: Any


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: dict | None
    metadata: dict[str, str]


@dataclass(frozen=True)
class Attachment:
    name: str
    media_type: str
    data: bytes
    log_time_ns: int
    create_time_ns: int
    sha256: str
    expected_sha256: str | None  # from the "attachments" metadata; None if none recorded

    @property
    def ok(self) -> bool:
        return self.expected_sha256 is not None and self.expected_sha256 == self.sha256


@dataclass
class _Tail:
    good: int = 0  # bytes up to the end of the last complete record
    complete: bool = False  # the stream ended with footer + magic
    error: str | None = None


def _stream(f: IO[bytes], tail: _Tail) -> Iterator[Any]:
    """Records front to back; stops quietly at an unreadable tail (recorded in ``tail``)."""
    f.seek(0)
    tail.good, tail.complete, tail.error = MAGIC_SIZE, False, None
    records = StreamReader(f, skip_magic=False, validate_crcs=True).records
    while True:
        try:
            rec = next(records)
        except StopIteration:
            tail.complete, tail.good = True, f.tell()
            return
        except Exception as e:  # truncated or corrupt tail: EndOfFile, struct, CRC, zstd...
            tail.error = f"{type(e).__name__}: {e}".rstrip(": ")
            return
        tail.good = f.tell()  # a chunk's records all come after the whole chunk was read
        yield rec


def _schema_dict(s: Schema | None) -> dict | None:
    if s is None or s.encoding != "jsonschema":
        return None
    try:
        return json.loads(s.data)
    except ValueError:
        return None


def _channel(c: McapChannel, schemas: dict[int, Schema]) -> Channel:
    s = schemas.get(c.schema_id)
    return Channel(c.id, c.topic, c.message_encoding, s.name if s else "",
                   s.encoding if s else "", _schema_dict(s), dict(c.metadata))


@dataclass
class Recording:
    """What ``read`` found; messages are read from the file on demand (``messages()``)."""

    path: Path
    size_bytes: int
    complete: bool  # footer present: the writer closed the file
    profile: str = ""
    library: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, Attachment] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    statistics: Statistics | None = None  # from the summary (complete files only)
    bytes_unreadable_tail: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    @property
    def attachments_ok(self) -> bool:
        return all(a.ok for a in self.attachments.values()) and not self.missing_attachments

    @property
    def missing_attachments(self) -> list[str]:
        """Names with a recorded hash but no attachment record."""
        return sorted(set(self.metadata.get(ATTACHMENTS, {})) - set(self.attachments))

    def raw_messages(self, topics: Iterable[str] | str | None = None
                     ) -> Iterator[tuple[Channel, McapMessage]]:
        """(channel, undecoded mcap message) in file order."""
        want = {topics} if isinstance(topics, str) else (set(topics) if topics else None)
        with open(self.path, "rb") as f:
            if self.complete:
                n = 0
                try:
                    reader = make_reader(f, validate_crcs=True)
                    summary = reader.get_summary()
                    for _, c, m in reader.iter_messages(topics=want, log_time_order=False):
                        n += 1
                        yield self._chan(c, summary), m
                    return
                except Exception as e:
                    if n:  # part already delivered: no silent restart
                        raise
                    # an index we cannot use: read front to back instead
                    self.notes.append(f"index unusable ({type(e).__name__}: {e}); "
                                      "read front to back")
            channels: dict[int, Channel] = {}
            schemas: dict[int, Schema] = {}
            for rec in _stream(f, _Tail()):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, McapChannel):
                    channels[rec.id] = _channel(rec, schemas)
                elif isinstance(rec, McapMessage):
                    c = channels.get(rec.channel_id)
                    if c is not None and (want is None or c.topic in want):
                        yield c, rec

    def _chan(self, c: McapChannel, summary) -> Channel:
        got = self.channels.get(c.id)
        if got is None:
            got = self.channels[c.id] = _channel(c, summary.schemas if summary else {})
        return got

    def messages(self, topics: Iterable[str] | str | None = None) -> Iterator[Message]:
        """Decoded messages in file order (= write order); ``topics`` filters."""
        for c, m in self.raw_messages(topics):
            yield Message(c.topic, m.log_time, m.publish_time, m.sequence, decode(c, m.data))

    def topic(self, name: str) -> list[Any]:
        """The decoded objects of one topic, in order."""
        return [m.data for m in self.messages(name)]


def decode(channel: Channel, data: bytes) -> Any:
    """A message payload -> object (JSON channels); other encodings come back as bytes."""
    if channel.message_encoding != "json":
        return bytes(data)
    return codec.decode(data, channel.schema)


def _attachments(found: list[McapAttachment], hashes: dict[str, str]) -> dict[str, Attachment]:
    out = {}
    for a in found:
        out[a.name] = Attachment(a.name, a.media_type, bytes(a.data), a.log_time, a.create_time,
                                 hashlib.sha256(a.data).hexdigest(), hashes.get(a.name))
    return out


def _merge_metadata(records: list[Metadata]) -> dict[str, dict[str, str]]:
    md: dict[str, dict[str, str]] = {}
    for r in records:
        md.setdefault(r.name, {}).update(r.metadata)
    return md


def _read_indexed(f: IO[bytes], rec: Recording) -> None:
    reader = make_reader(f, validate_crcs=True)
    header = reader.get_header()
    summary = reader.get_summary()
    md = list(reader.iter_metadata())
    atts = list(reader.iter_attachments())
    rec.profile, rec.library = header.profile, header.library
    rec.metadata = _merge_metadata(md)
    rec.attachments = _attachments(atts, rec.metadata.get(ATTACHMENTS, {}))
    if summary is not None:
        rec.channels = {i: _channel(c, summary.schemas) for i, c in summary.channels.items()}
        rec.statistics = summary.statistics


def _read_stream(f: IO[bytes], rec: Recording) -> None:
    tail = _Tail()
    md: list[Metadata] = []
    atts: list[McapAttachment] = []
    schemas: dict[int, Schema] = {}
    footer = False
    for r in _stream(f, tail):
        if isinstance(r, Header):
            rec.profile, rec.library = r.profile, r.library
        elif isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, McapChannel):
            rec.channels[r.id] = _channel(r, schemas)
        elif isinstance(r, Metadata):
            md.append(r)
        elif isinstance(r, McapAttachment):
            atts.append(r)
        elif isinstance(r, Footer):
            footer = True
    rec.metadata = _merge_metadata(md)
    rec.attachments = _attachments(atts, rec.metadata.get(ATTACHMENTS, {}))
    rec.complete = footer and tail.complete
    rec.bytes_unreadable_tail = rec.size_bytes - tail.good
    if not rec.complete:
        rec.notes.append("no footer: the writer did not close the file (killed?), its chunk "
                         "in progress is lost; read front to back, "
                         f"{rec.bytes_unreadable_tail} bytes at the end unreadable"
                         + (f" ({tail.error})" if tail.error else ""))


def read(path: str | os.PathLike) -> Recording:
    """Open a recording: header, metadata, attachments (hash-checked), channels, tail."""
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(MAGIC_SIZE)
            f.seek(max(0, size - MAGIC_SIZE))
            end = f.read(MAGIC_SIZE)
    except OSError as e:
        raise RecordingError(f"{path}: {e.strerror or e}") from e
    if head != MAGIC:
        raise RecordingError(f"{path}: not an MCAP file (bad magic)")
    rec = Recording(path=path, size_bytes=size, complete=False)
    with open(path, "rb") as f:
        if size >= 2 * MAGIC_SIZE and end == MAGIC:
            try:
                _read_indexed(f, rec)
                rec.complete = True
            except Exception as e:  # footer or summary damaged: read front to back instead
                rec.notes.append(f"summary unreadable ({type(e).__name__}: {e})")
                rec.metadata, rec.attachments, rec.channels = {}, {}, {}
        if not rec.complete:
            _read_stream(f, rec)
    for name in rec.missing_attachments:
        rec.notes.append(f"attachment {name!r} has a recorded hash but is missing")
    for a in rec.attachments.values():
        if a.expected_sha256 is None:
            rec.notes.append(f"attachment {a.name!r}: no hash recorded")
        elif not a.ok:
            rec.notes.append(f"attachment {a.name!r}: sha256 mismatch (recorded "
                             f"{a.expected_sha256[:12]}..., data {a.sha256[:12]}...)")
    return rec
