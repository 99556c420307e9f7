"""zenoh side of the HIL bridge: telemetry, rig setpoints, commands, liveliness (``bridge``);
loopback-only session configs (``config``); the ``simrt ctl`` backend (``client``). The
commands themselves: ``hil_bridge.commands`` (shared with the Foxglove services)."""

from hil_bridge.commands import COMMANDS, MODEL_CHANGING

from .bridge import ZenohBridge, rig_key
from .client import NO_REPLY, Client, alive, ctl, subscribe
from .config import from_dict, local_config

__all__ = ["COMMANDS", "MODEL_CHANGING", "NO_REPLY", "Client", "ZenohBridge", "alive", "ctl",
           "from_dict", "local_config", "rig_key", "subscribe"]
