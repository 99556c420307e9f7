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

# a CAN process (bridge, reference ECU) prints this line on stdout once its bus is open
READY = "ready"

__all__ = ["DEFAULT_DBC", "READY", "REASONS", "Codec", "Decoded", "Signals", "crc8_sae_j1850",
           "frame_crc"]
