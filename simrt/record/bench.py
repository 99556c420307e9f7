"""Recorder throughput: typical ``/simrt/state`` messages (40 named float64 values).

``python -m simrt.record.bench [N]`` prints the result as JSON. The values are a random walk
at full float64 precision (17 significant digits each), so the size per message is that of
real telemetry, not of round numbers that compress well.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from simrt.record.writer import CHUNK_SIZE, Recorder


def bench(n_messages: int = 20_000, path: str | os.PathLike | None = None, *,
          n_fields: int = 40, chunk_size: int = CHUNK_SIZE, compression: str = "auto",
          dt: float = 1e-3) -> dict[str, Any]:
    """Write ``n_messages`` state messages; messages/s (dict building, JSON, MCAP) and size.

    ``path`` None: a temporary file, removed afterwards. Times include building each message
    from a row of numbers, as the recorder process does from a ring slot.
    """
    names = [f"q{i:02d}" for i in range(n_fields)]
    rng = np.random.default_rng(0)
    rows = np.cumsum(rng.normal(0.0, 1e-3, (n_messages, n_fields)), axis=0)
    tmp = None
    if path is None:
        fd, tmp = tempfile.mkstemp(suffix=".mcap")
        os.close(fd)
        path = tmp
    try:
        t0 = time.perf_counter()
        with Recorder(path, chunk_size=chunk_size, compression=compression) as rec:
            ch = rec.channel("/simrt/state")
            for k in range(n_messages):
                t_ns = round(k * dt * 1e9)
                rec.write(ch, t_ns, t_ns, {"step": k, "t": k * dt,
                                           "values": dict(zip(names, rows[k].tolist(),
                                                              strict=True))})
            chunks = rec.chunks_written
            used = rec.compression
        seconds = time.perf_counter() - t0
        size = Path(path).stat().st_size
    finally:
        if tmp is not None:
            os.unlink(tmp)
    return {"messages": n_messages, "fields": n_fields, "seconds": seconds,
            "messages_per_s": n_messages / seconds, "bytes": size,
            "bytes_per_message": size / n_messages,
            "mb_per_1000_messages": size / n_messages * 1000 / 1e6,
            "chunks": chunks, "chunk_size": chunk_size, "compression": used}


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
    print(json.dumps(bench(n), indent=2))
