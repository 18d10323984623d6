"""pymavlink, imported once for both sides, with MAVLink 2 framing selected before the import."""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402,F401
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402,F401
