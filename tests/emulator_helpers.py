"""Shared helpers for the tests/test_emulator_*.py files: an ``Autopilot`` driven directly with
pymavlink-encoded messages (as the SITL hands them over) and stepped at 1 ms."""
from __future__ import annotations

import numpy as np

from contract.ids import GUIDED_NOGPS
from contract.mav import mavlink
from sitl.autopilot.emulator import Autopilot
from sitl.physics.world import Battery

MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
HOVER = 0.56
DT = 1e-3


def wire(msg, src: int = 255):
    """Pack as system ``src`` and decode, as the SITL receives it."""
    mav = mavlink.MAVLink(None, srcSystem=src, srcComponent=190)
    return mav.decode(bytearray(msg.pack(mav)))


def command(cmd, *params, src: int = 255):
    p = list(params) + [0.0] * (7 - len(params))
    return wire(MAV.command_long_encode(1, 1, cmd, 0, *p), src)


def heartbeat(src: int = 255):
    return wire(MAV.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0), src)


def interlock(high: bool, src: int = 255):
    return command(mavlink.MAV_CMD_DO_AUX_FUNCTION, 32, 2 if high else 0, src=src)


def setpoint(thrust: float, t_s: float, q=(1.0, 0.0, 0.0, 0.0), src: int = 255, time_boot_ms=None):
    ms = int(round(t_s * 1000)) if time_boot_ms is None else time_boot_ms
    return wire(MAV.set_attitude_target_encode(ms, 1, 1, 0b111, list(q), 0.0, 0.0, 0.0, thrust), src)


def autopilot(mode=GUIDED_NOGPS, **kw) -> Autopilot:
    ap = Autopilot(mavlink.MAVLink(None, srcSystem=1), hover_collective=HOVER, governed_rpm=2600.0, **kw)
    ap.handle(wire(MAV.set_mode_encode(1, 1, mode)), 0.0)
    return ap


class Sim:
    """The autopilot at 1 ms with a point-mass vertical model (thrust linear in collective,
    hover at HOVER, only when the rotor is at speed); the ground at height 0."""

    def __init__(self, ap: Autopilot, t_s: float = 0.0):
        self.ap, self.t, self.h, self.vd, self.out = ap, t_s, 0.0, 0.0, []
        self.spool = 0.0

    @property
    def on_ground(self) -> bool:
        return self.h <= 0.0

    def step(self, msgs=()):
        for m in msgs:
            self.ap.handle(m, self.t)
        c = self.ap.controls(self.t, np.eye(3), (0.0, 0.0, 0.0), np.array([0.0, 0.0, self.vd]), self.on_ground)
        self.spool = min(c.throttle, self.spool + DT / 3.0) if self.ap.rotor_running else max(0.0, self.spool - DT / 2.0)
        acc_up = 9.80665 * (self.spool ** 2 * max(0.0, c.collective - 0.2) / (HOVER - 0.2) - 1.0)
        self.vd -= acc_up * DT
        self.h = max(0.0, self.h - self.vd * DT)
        if self.h <= 0.0 and self.vd > 0.0:
            self.vd = 0.0
        self.out += self.ap.telemetry(self.t, None, self.spool, Battery(), False)
        self.t = round(self.t + DT, 6)
        return c

    def run_until(self, t_end: float, every=None):
        """Step to ``t_end``; ``every(t)`` returns the messages to hand over at time t."""
        cs = []
        while self.t < t_end - 1e-9:
            cs.append((self.t, self.step(every(self.t) if every else ())))
        return cs

    def texts(self) -> list[str]:
        return [m.text for m in self.out if m.get_type() == "STATUSTEXT"]

    def acks(self) -> list[tuple[int, int]]:
        return [(m.command, m.result) for m in self.out if m.get_type() == "COMMAND_ACK"]
