"""Reference ECUs that speak only CAN through ``config/can/simrt_rig.dbc``.

``wsp`` and ``traction`` are pure control logic (no I/O); ``run`` puts the WSP controller on
a python-can bus (``python -m hil_bridge.can.ecu.run``). A user's ECU can replace them.
"""

from .traction import TractionController, TractionParams
from .wsp import VALVE_HOLD, VALVE_NONE, VALVE_VENT, WspController, WspParams

__all__ = ["VALVE_HOLD", "VALVE_NONE", "VALVE_VENT", "TractionController", "TractionParams",
           "WspController", "WspParams"]
