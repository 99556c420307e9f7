"""CAN side of the HIL bridge: DBC codec with E2E checks and reference ECUs (``ecu``)."""

from .codec import (
    DEFAULT_DBC,
    REASONS,
    Codec,
    Decoded,
    Signals,
    crc8_sae_j1850,
    frame_crc,
)

__all__ = ["DEFAULT_DBC", "REASONS", "Codec", "Decoded", "Signals", "crc8_sae_j1850", "frame_crc"]
