"""Recording: one MCAP file per run (JSON messages with JSON schemas; Foxglove opens them).

``Recorder`` writes, ``read`` reads (also a file whose writer was killed), ``check`` reports,
``topics`` holds the standard topics and schemas, ``codec`` the bit-exact float encoding.
"""

from simrt.record.check import check, render
from simrt.record.reader import Recording, RecordingError, read
from simrt.record.topics import TOPICS, keyframe, keyframe_array, schema
from simrt.record.writer import Recorder, available_compression, run_metadata

__all__ = ["TOPICS", "Recorder", "Recording", "RecordingError", "available_compression",
           "check", "keyframe", "keyframe_array", "read", "render", "run_metadata", "schema"]
