"""MCAP writer of one run: attachments with hashes, metadata, JSON-schema channels, messages.

Chunks are written through to the file (an ``os.write`` per finished record, no user-space
buffer) the moment they are finished, so a recorder killed with SIGKILL loses at most the
chunk in progress (``chunk_size`` bytes of uncompressed messages, 256 KiB by default, plus
whatever ``flush()`` has not yet pushed out); with ``fsync=True`` every chunk also reaches the
disk before the next one starts (power loss). ``close()`` writes the summary (schemas,
channels, statistics, chunk / attachment / metadata indexes) and the footer.

Chunk compression: zstd when ``zstandard`` is importable (mcap requires it, so normally
yes), else lz4, else none; ``compression=`` forces one.

This is the file level. The recorder process that drains the shared-memory rings into it
runs on a housekeeping core, never in the loop process.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import platform
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.writer import CompressionType, Writer

from simrt import __version__
from simrt.record import codec
from simrt.record.topics import TOPICS
from simrt.record.topics import schema as standard_schema

CHUNK_SIZE = 256 * 1024
ATTACHMENTS = "attachments"  # metadata record: attachment name -> sha256 hex


def available_compression() -> str:
    """The best chunk compression the installed packages provide: zstd, lz4 or none (the
    codecs are optional: imported here to find out)."""
    try:
        import zstandard  # noqa: F401
        return "zstd"
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401
        return "lz4"
    except ImportError:
        return "none"


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


class _WriteThrough:
    """File object for mcap's Writer: every write goes to the kernel at once (no buffer)."""

    def __init__(self, path: Path, fsync: bool) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        self._fsync = fsync
        self.pos = 0
        self.chunks = 0

    def write(self, data) -> int:
        view = memoryview(data)
        if not view.nbytes:
            return 0
        chunk = view[0] == Opcode.CHUNK  # mcap writes each finished chunk in one call
        while view.nbytes:
            n = os.write(self._fd, view)
            view = view[n:]
            self.pos += n
        if chunk:
            self.chunks += 1
            if self._fsync:
                os.fsync(self._fd)
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class Recorder:
    """One MCAP recording.

    ``path``: the file (created / truncated). ``chunk_size``: uncompressed bytes of messages
    per chunk. ``compression``: "auto", "zstd", "lz4" or "none". ``profile``: the MCAP header
    profile (none by default; the library field says "simrt <version>").
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = CHUNK_SIZE,
                 compression: str = "auto", fsync: bool = False, profile: str = "") -> None:
        self.path = Path(path)
        self.compression = available_compression() if compression == "auto" else compression
        if self.compression not in _COMPRESSION:
            raise ValueError(f"compression {compression!r}: auto, zstd, lz4 or none")
        self.chunk_size = int(chunk_size)
        self._out = _WriteThrough(self.path, fsync)
        self._w = Writer(self._out, chunk_size=self.chunk_size,
                         compression=_COMPRESSION[self.compression])
        self._w.start(profile=profile, library=f"simrt {__version__}")
        self._schemas: dict[tuple[str, bytes], int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.attachments: dict[str, str] = {}
        self.messages_written = 0
        self.closed = False

    # ---- file-level records (written outside chunks, at once) -----------------------------

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """A metadata record; values are converted with ``str()``."""
        if name == ATTACHMENTS:
            raise ValueError(f"metadata name {ATTACHMENTS!r} is reserved for attachment hashes")
        self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream", *,
               log_time_ns: int | None = None, create_time_ns: int = 0) -> str:
        """An attachment (config, track, profile file...); returns its sha256 (hex).

        The hash also goes into a metadata record named "attachments" ({name: sha256}),
        written right after the attachment, which the reader checks the data against.
        """
        if name in self.attachments:
            raise ValueError(f"attachment {name!r} already written")
        data = bytes(data)
        digest = hashlib.sha256(data).hexdigest()
        self._w.add_attachment(create_time=create_time_ns,
                               log_time=time.time_ns() if log_time_ns is None else log_time_ns,
                               name=name, media_type=media_type, data=data)
        self._w.add_metadata(ATTACHMENTS, {name: digest})
        self.attachments[name] = digest
        return digest

    def attach_file(self, path: str | os.PathLike, name: str | None = None,
                    media_type: str = "text/plain") -> str:
        """Attach a file by path (name: its file name unless given)."""
        p = Path(path)
        return self.attach(name or p.name, p.read_bytes(), media_type,
                           create_time_ns=p.stat().st_mtime_ns)

    # ---- channels and messages ------------------------------------------------------------

    def channel(self, topic: str, schema_name: str | None = None,
                json_schema: dict | None = None, *,
                metadata: dict[str, str] | None = None) -> int:
        """A channel (JSON messages, ``jsonschema`` schema); returns its id.

        For the standard topics (``simrt.record.topics.TOPICS``) the schema may be left out.
        A topic registered twice returns the same id.
        """
        if topic in self._channels:
            return self._channels[topic]
        if json_schema is None:
            if topic not in TOPICS:
                raise ValueError(f"topic {topic!r} is not standard: give its JSON schema")
            std_name, json_schema = standard_schema(topic)
            schema_name = schema_name or std_name
        if not schema_name:
            schema_name = json_schema.get("title") or topic
        return self.raw_channel(topic, "json", schema_name, "jsonschema",
                                codec.encode(json_schema), metadata=metadata)

    def raw_channel(self, topic: str, message_encoding: str, schema_name: str,
                    schema_encoding: str, schema_data: bytes, *,
                    metadata: dict[str, str] | None = None) -> int:
        """A channel of any encoding (e.g. ``protobuf`` with a descriptor set, or one copied
        from another file); returns its id. A topic registered twice returns the same id."""
        if topic in self._channels:
            return self._channels[topic]
        key = (schema_name, bytes(schema_data))
        if key == ("", b""):
            self._schemas[key] = 0  # a channel without a schema
        if key not in self._schemas:
            self._schemas[key] = self._w.register_schema(schema_name, schema_encoding,
                                                         bytes(schema_data))
        cid = self._w.register_channel(topic, message_encoding, self._schemas[key],
                                       metadata=dict(metadata or {}))
        self._channels[topic] = cid
        return cid

    def write_raw(self, channel_id: int, log_time_ns: int, publish_time_ns: int,
                  data: bytes, sequence: int) -> None:
        """One message whose bytes are already encoded."""
        self._w.add_message(channel_id=channel_id, log_time=int(log_time_ns), data=bytes(data),
                            publish_time=int(publish_time_ns), sequence=sequence & 0xFFFFFFFF)
        self.messages_written += 1

    def write(self, channel_id: int, log_time_ns: int, publish_time_ns: int | None,
              obj: Any, sequence: int | None = None) -> int:
        """One message: ``obj`` encoded as JSON (``codec.encode``). Returns its size in bytes.

        ``publish_time_ns`` None: same as ``log_time_ns``. ``sequence`` None: a counter per
        channel (0, 1, ...).
        """
        if sequence is None:
            sequence = self._seq.get(channel_id, 0)
        self._seq[channel_id] = sequence + 1
        data = codec.encode(obj)
        self._w.add_message(channel_id=channel_id, log_time=int(log_time_ns), data=data,
                            publish_time=int(log_time_ns if publish_time_ns is None
                                             else publish_time_ns),
                            sequence=sequence & 0xFFFFFFFF)
        self.messages_written += 1
        return len(data)

    # ---- state ---------------------------------------------------------------------------

    @property
    def bytes_written(self) -> int:
        return self._out.pos

    @property
    def chunks_written(self) -> int:
        return self._out.chunks

    def flush(self) -> None:
        """Finish the chunk in progress and push it to the file (e.g. once a second)."""
        self._w.flush()

    def close(self) -> None:
        """Summary, indexes, footer; then the file is closed. Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self._w.finish()
            self._out.flush()
        finally:
            self._out.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _git_revision() -> str:
    here = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=5)
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_metadata(extra: dict[str, Any] | None = None) -> dict[str, str]:
    """The "run" metadata the design asks for: versions, git revision, CPU, host, + ``extra``.

    Versions come from the installed distributions (numba is not imported).
    """
    md = {
        "simrt_version": __version__,
        "git_revision": _git_revision(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "numba": _version("numba"),
        "llvmlite": _version("llvmlite"),
        "mcap": _version("mcap"),
        "cpu_model": _cpu_model(),
        "cpu_count": str(os.cpu_count()),
        "platform": platform.platform(),
        "hostname": socket.gethostname(),
    }
    md.update({str(k): str(v) for k, v in (extra or {}).items()})
    return md
