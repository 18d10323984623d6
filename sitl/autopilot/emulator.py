"""The emulated onboard autopilot: ArduPilot traditional-helicopter conventions.

What a ground station sees is what it would see from ArduPilot Copter (heli frame):
HEARTBEAT with MAV_TYPE_HELICOPTER, custom modes STABILIZE 0 / LAND 9 / GUIDED_NOGPS 20,
COMMAND_LONG with COMMAND_ACK, the RC8 motor interlock, SET_ATTITUDE_TARGET in
GUIDED_NOGPS (thrust a climb-rate demand with GUID_OPTIONS bit 3 clear, ArduPilot's default,
and a collective demand with it set), GUID_TIMEOUT, and the parameter protocol with each
parameter's real type. The attitude target is shaped as ArduPilot's (ATC_INPUT_TC, ATC_ACCEL_x_MAX,
ATC_RATE_x_MAX; sitl/autopilot/attitude.py) and flown by the paper's law with its sign
corrected, ``delta = -K vee(log(R_t^T R))`` plus a rate feedforward; ATC_RATE_FF_ENAB 0 gives
the paper's own law on the command (docs/control.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler, q_wxyz_from_rotation, rotation_from_q_wxyz
from contract.ids import (ATTITUDE_IGNORE_BIT as _ATTITUDE_IGNORE, FORCE_DISARM_MAGIC, GUIDED_NOGPS, LAND,
                          MODE_NAMES, MOTOR_INTERLOCK_AUX, RATE_IGNORE_BITS as _RATE_BITS, STABILIZE,
                          THRUST_IGNORE_BIT as _THRUST_IGNORE)
from contract.mav import mavlink
from sitl.autopilot.attitude import AttitudeGains, Shaping, Target, shape, track
from sitl.physics.rotor import RotorControls

_Q_NORM_TOL = 1e-3

# What the emulator can stream, by MAVLink message id. HEARTBEAT is not here: it goes out at
# 1 Hz always. Nothing here is sent until a ground station asks (MAV_CMD_SET_MESSAGE_INTERVAL
# or MAV_CMD_REQUEST_MESSAGE), as ArduPilot Copter, whose MAVn_* stream rates default to 0.
STREAMABLE = MappingProxyType({getattr(mavlink, f"MAVLINK_MSG_ID_{n}"): n for n in (
    "SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET",
    "EXTENDED_SYS_STATE", "RPM", "SCALED_IMU", "SYSTEM_TIME")})
MIN_INTERVAL_S = 1e-3      # one copy per 1 ms step: faster requests are capped to this


@dataclass(frozen=True, slots=True)
class Setpoint:
    t_s: float
    dcm_cmd: np.ndarray      # R_ned_from_frd commanded
    thrust: float
    q_wxyz: np.ndarray


_I8, _I16, _I32, _F32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32,
                         mavlink.MAV_PARAM_TYPE_REAL32)
# name: (default, MAV_PARAM_TYPE), the types ArduPilot declares them with (AP_Int8/16/32, AP_Float)
PARAMS = MappingProxyType({
    "SYSID_THISMAV": (1.0, _I16),
    "FRAME_CLASS": (6.0, _I8),            # helicopter
    "GUID_OPTIONS": (0.0, _I32),          # ArduPilot's default; bit 3 (8): SET_ATTITUDE_TARGET thrust is collective
    "GUID_TIMEOUT": (3.0, _F32),
    "H_RSC_RUNUP_TIME": (3.0, _I8),       # s; the airframe's run-up time replaces it
    "RC8_OPTION": (32.0, _I16),           # motor interlock
    "ATC_ANG_RLL_P": (AttitudeGains().k_roll, _F32),
    "ATC_ANG_PIT_P": (AttitudeGains().k_pitch, _F32),
    "ATC_ANG_YAW_P": (AttitudeGains().k_yaw, _F32),
    # attitude shaping, ArduPilot's firmware defaults (AC_AttitudeControl.cpp var_info; the heli
    # SITL's copter-heli.parm sets ATC_INPUT_TC 0.20): sitl/autopilot/attitude.py
    "ATC_INPUT_TC": (0.15, _F32),         # s
    "ATC_ACCEL_R_MAX": (110000.0, _F32),  # cdeg/s^2
    "ATC_ACCEL_P_MAX": (110000.0, _F32),  # cdeg/s^2
    "ATC_ACCEL_Y_MAX": (27000.0, _F32),   # cdeg/s^2
    "ATC_RATE_R_MAX": (0.0, _F32),        # deg/s, 0 = unlimited
    "ATC_RATE_P_MAX": (0.0, _F32),
    "ATC_RATE_Y_MAX": (0.0, _F32),
    "ATC_RATE_FF_ENAB": (1.0, _I8),       # 0: no shaping, the target is the command (the paper's law)
    # rate feedforward, cyclic per rad/s of target rate (AC_AttitudeControl_Heli rate PIDs' FF;
    # firmware default 0.15 or 0.06 by version): (emulator) tuned to the nominal rotor,
    # flap_time_constant_s / cyclic_max_flap_rad = 0.05 / 0.2094, and the gyro's 4 rad/s at full rudder
    "ATC_RAT_RLL_FF": (0.24, _F32),
    "ATC_RAT_PIT_FF": (0.24, _F32),
    "ATC_RAT_YAW_FF": (0.25, _F32),
    "WPNAV_SPEED_UP": (250.0, _F32),      # cm/s, ArduPilot's default: climb at thrust 1 (bit 3 clear)
    "WPNAV_SPEED_DN": (150.0, _F32),      # cm/s, ArduPilot's default: descent at thrust 0 (bit 3 clear)
    "LAND_SPEED": (50.0, _I16),           # cm/s, ArduPilot's default
    "ATC_HOVR_ROL_TRM": (300.0, _I16),    # centidegrees, ArduPilot heli hover roll trim (default 250)
    "BATT_LOW_VOLT": (10.5, _F32),
})
DEFAULT_PARAMS = MappingProxyType({k: v for k, (v, _) in PARAMS.items()})
PARAM_TYPES = MappingProxyType({k: t for k, (_, t) in PARAMS.items()})
_INT_RANGE = {_I8: (-128, 127), _I16: (-32768, 32767), _I32: (-2 ** 31, 2 ** 31 - 1)}
THRUST_AS_THRUST = 8       # GUID_OPTIONS bit 3
CLIMB_GAIN = 0.08          # collective per m/s of climb-rate error (the LAND descent loop's gain)


def stored_value(value: float, param_type: int) -> float:
    """What ArduPilot stores for a PARAM_SET value (``AP_Param::set_float``): a float as float32;
    an integer type gets 0.01 added away from zero, is clamped to its range and truncated."""
    v = float(np.float32(value))
    if param_type not in _INT_RANGE:
        return v
    lo, hi = _INT_RANGE[param_type]
    v = v + (0.01 if v >= 0 else -0.01)
    return float(int(min(float(hi), max(float(lo), v))))


class Autopilot:
    """Vehicle-side MAVLink state machine. ``handle()`` consumes decoded messages; ``controls()``
    produces the servo demands for the current truth; ``telemetry()`` the due outgoing messages."""

    def __init__(self, mav: mavlink.MAVLink, hover_collective: float, runup_time_s: float,
                 governed_rpm: float, log=lambda text: None):
        self.mav = mav
        self.governed_rpm = governed_rpm      # the airframe's head speed: RPM reports spool x this
        self.sysid = mav.srcSystem
        self.mode = STABILIZE
        self.armed = False
        self.interlock_high = False
        self.setpoint: Setpoint | None = None
        self.hover_collective = hover_collective
        self.params = dict(DEFAULT_PARAMS)
        self.params["H_RSC_RUNUP_TIME"] = stored_value(runup_time_s, PARAM_TYPES["H_RSC_RUNUP_TIME"])
        self.rc_override = {3: 1000}
        self.rejected_setpoints = 0
        self.accepted_setpoints = 0
        self.landed = True
        self._landed_since_s: float | None = None
        self._timed_out = False
        self._log = log
        self._outbox: list = []
        self._next_due: dict[str, float] = {}
        self.last_controls = RotorControls()
        self._attitude_from_params()
        self.att_target: Target | None = None           # the shaped attitude target (sitl/autopilot/attitude.py)
        self._att_t_s: float | None = None
        self.gcs_sysid: int | None = None
        self.last_setpoint_ms: int | None = None
        self.intervals_s: dict[str, float] = {}   # stream -> period, as requested (none by default)
        self._one_shot: list[str] = []            # MAV_CMD_REQUEST_MESSAGE copies due with the next telemetry
        self.silent_streams: frozenset[str] = frozenset()    # fault stream_refused: ACKed, never sent
        self.ignored_data_stream_requests = 0
        self.stale_setpoints = 0
        self.handler_errors = 0
        self.foreign_commands = 0
        self.last_accepted_setpoint_t_s: float | None = None
        self.last_rot_cmd: np.ndarray | None = None      # the attitude the loop last flew to (ATTITUDE_TARGET)

    # ------------------------------------------------------------------ incoming
    def _text(self, severity: int, text: str) -> None:
        self._outbox.append(self.mav.statustext_encode(severity, text.encode()[:50]))
        self._log(text)

    def _ack(self, command: int, result: int) -> None:
        self._outbox.append(self.mav.command_ack_encode(command, result))

    @property
    def rotor_running(self) -> bool:
        return self.armed and self.interlock_high

    COMMANDS = {"COMMAND_LONG", "SET_MODE", "SET_ATTITUDE_TARGET", "RC_CHANNELS_OVERRIDE", "PARAM_SET"}

    def handle(self, msg, t_s: float) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", self.sysid)
        if target not in (0, self.sysid):
            return
        if kind in self.COMMANDS and self.gcs_sysid is not None and msg.get_srcSystem() != self.gcs_sysid:
            self.foreign_commands += 1     # only the owning ground station commands (as SYSID_MYGCS)
            return
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS and self.gcs_sysid is None:
                self.gcs_sysid = msg.get_srcSystem()   # the first ground station owns the vehicle
        elif kind == "COMMAND_LONG":
            self._command(msg, t_s)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode), None)
        elif kind == "SET_ATTITUDE_TARGET":
            self._setpoint(msg, t_s)
        elif kind == "RC_CHANNELS_OVERRIDE":
            for ch in range(1, 9):
                v = getattr(msg, f"chan{ch}_raw")
                if v not in (0, 65535):
                    self.rc_override[ch] = v
            if 8 in self.rc_override:
                self._set_interlock(self.rc_override[8] > 1800)
        elif kind == "REQUEST_DATA_STREAM":
            # (emulator) the legacy stream groups are not emulated: say so, change nothing
            self.ignored_data_stream_requests += 1
            if self.ignored_data_stream_requests <= 3:
                self._text(mavlink.MAV_SEVERITY_WARNING, "Use SET_MESSAGE_INTERVAL, not REQUEST_DATA_STREAM")
        elif kind == "PARAM_REQUEST_LIST":
            for i, (name, value) in enumerate(self.params.items()):
                self._outbox.append(self._param_value(name, value, i))
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            names = list(self.params)
            if msg.param_index >= 0 and msg.param_index < len(names):
                name = names[msg.param_index]
            if name in self.params:
                self._outbox.append(self._param_value(name, self.params[name], names.index(name)))
        elif kind == "PARAM_SET":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            if name in self.params and math.isfinite(msg.param_value):
                self.params[name] = stored_value(msg.param_value, PARAM_TYPES[name])
                self._attitude_from_params()
                self._outbox.append(self._param_value(name, self.params[name], list(self.params).index(name)))

    def _attitude_from_params(self) -> None:
        p = self.params
        self.gains = AttitudeGains(p["ATC_ANG_RLL_P"], p["ATC_ANG_PIT_P"], p["ATC_ANG_YAW_P"],
                                   p["ATC_RAT_RLL_FF"], p["ATC_RAT_PIT_FF"], p["ATC_RAT_YAW_FF"])
        self.shaping = Shaping.from_params(p)

    def _param_value(self, name: str, value: float, index: int):
        """PARAM_VALUE: the value as a float (as MAVLink sends every type), the real type beside it."""
        return self.mav.param_value_encode(name.encode(), float(value), PARAM_TYPES[name], len(self.params), index)

    def _command(self, msg, t_s: float) -> None:
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 > 0.5:
                self._arm(t_s)
            else:
                self._disarm(force=int(msg.param2) == FORCE_DISARM_MAGIC)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            self._set_mode(int(msg.param2), cmd)
        elif cmd == mavlink.MAV_CMD_DO_AUX_FUNCTION:
            if int(msg.param1) == MOTOR_INTERLOCK_AUX:
                self._set_interlock(int(msg.param2) == 2)
                self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
            else:
                self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)
        elif cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE):
            self._stream_command(msg)
        else:
            self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def _arm(self, t_s: float) -> None:
        cmd = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        if self.armed:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
            return
        if self.interlock_high:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "PreArm: Motor Interlock Enabled")
            self._ack(cmd, mavlink.MAV_RESULT_FAILED)
            return
        self.armed = True
        self._text(mavlink.MAV_SEVERITY_INFO, "Arming motors")
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _disarm(self, force: bool) -> None:
        cmd = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        if self.armed and not self.landed and not force:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
            self._ack(cmd, mavlink.MAV_RESULT_DENIED)
            return
        if self.armed:
            self._text(mavlink.MAV_SEVERITY_INFO, "Disarming motors")
        self.armed = False
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _set_mode(self, mode: int, cmd: int | None) -> None:
        if mode not in MODE_NAMES:
            if cmd is not None:
                self._ack(cmd, mavlink.MAV_RESULT_DENIED)
            return
        if mode != self.mode:
            self._text(mavlink.MAV_SEVERITY_INFO, f"Mode {MODE_NAMES[mode]}")
        self.mode = mode
        self._timed_out = False
        if cmd is not None:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _set_interlock(self, high: bool) -> None:
        if high != self.interlock_high:
            self._text(mavlink.MAV_SEVERITY_INFO, "RC8: MotorInterlock HIGH" if high else "RC8: MotorInterlock LOW")
            if high and self.armed:
                self._text(mavlink.MAV_SEVERITY_INFO, "RSC: rotor run-up started")
        self.interlock_high = high

    def _setpoint(self, msg, t_s: float) -> None:
        """ArduPilot's GUIDED_NOGPS rules: attitude and thrust both required, unit quaternion,
        body-rate bits all-or-nothing, finite values, thrust in [0, 1]."""
        q = np.array(msg.q, dtype=float)
        mask = int(msg.type_mask)
        ok = (np.all(np.isfinite(q)) and math.isfinite(msg.thrust)
              and abs(float(np.linalg.norm(q)) - 1.0) <= _Q_NORM_TOL
              and not (mask & _ATTITUDE_IGNORE) and not (mask & _THRUST_IGNORE)
              and (mask & _RATE_BITS) in (0, _RATE_BITS)
              and 0.0 <= msg.thrust <= 1.0)
        if not ok:
            self.rejected_setpoints += 1
            return
        ms = int(msg.time_boot_ms)
        if self.last_setpoint_ms is not None and 0 <= self.last_setpoint_ms - ms < 2 ** 31:
            self.stale_setpoints += 1      # duplicate or out of order: never acted on
            return
        self.last_setpoint_ms = ms
        self.last_accepted_setpoint_t_s = t_s
        if self.mode != GUIDED_NOGPS:
            return
        self.accepted_setpoints += 1
        if self._timed_out:
            self._text(mavlink.MAV_SEVERITY_INFO, "Guided: setpoints resumed")
            self._timed_out = False
        self.setpoint = Setpoint(t_s, rotation_from_q_wxyz(q).as_matrix(), float(msg.thrust), q)

    # ------------------------------------------------------------------ control
    def controls(self, t_s: float, dcm: np.ndarray, euler_rad, vel_ned_m_s: np.ndarray,
                 on_ground: bool) -> RotorControls:
        """Servo demands for this 1 ms step; ``dcm`` is R_ned_from_frd, ``euler_rad`` (roll, pitch, yaw)."""
        self._update_landed(t_s, on_ground, vel_ned_m_s)
        yaw = euler_rad[2]
        # "level" includes the hover roll trim that cancels the tail rotor's side force, as
        # ArduPilot's ATC_HOVR_ROL_TRM does; without it a levelled heli drifts sideways
        level = dcm_from_euler(math.radians(self.params["ATC_HOVR_ROL_TRM"] / 100.0), 0.0, yaw)
        if self.mode == GUIDED_NOGPS:
            sp = self.setpoint
            fresh = sp is not None and t_s - sp.t_s <= self.params["GUID_TIMEOUT"]
            if fresh:
                rot_cmd, collective = sp.dcm_cmd, self._guided_collective(sp.thrust, vel_ned_m_s, on_ground)
            else:
                if not self._timed_out and sp is not None:
                    self._text(mavlink.MAV_SEVERITY_WARNING, "Guided: setpoint timeout, levelling and descending")
                    self._timed_out = True
                rot_cmd, collective = level, self._descend_collective(vel_ned_m_s, on_ground)
                self._disarm_if_landed(t_s)
        elif self.mode == LAND:
            rot_cmd, collective = level, self._descend_collective(vel_ned_m_s, on_ground)
            self._disarm_if_landed(t_s)
        else:  # STABILIZE: RC sticks, neutral unless overridden
            rc = lambda ch, d=1500: self.rc_override.get(ch, d)  # noqa: E731
            roll = (rc(1) - 1500) / 500.0 * math.radians(45.0)
            pitch = -(rc(2) - 1500) / 500.0 * math.radians(45.0)
            rot_cmd = dcm_from_euler(roll, pitch, yaw)
            collective = min(1.0, max(0.0, (rc(3, 1000) - 1000) / 1000.0))
        # ArduPilot shapes the target towards the command (AC_AttitudeControl::input_quaternion)
        # and flies the shaped target; relaxed on the ground, the target is reset to the attitude
        # with zero rates (AC_AttitudeControl::reset_target_and_rate). Across mode changes the
        # target carries on, as ArduPilot keeps it so that modes change without a jump.
        dt_s = 0.0 if self._att_t_s is None else min(0.02, max(0.0, t_s - self._att_t_s))
        self._att_t_s = t_s
        relaxed = on_ground and collective < self.hover_collective * 0.8
        if relaxed or self.att_target is None:
            self.att_target = Target(dcm)
        self.att_target = shape(self.att_target, rot_cmd, self.shaping, dt_s)
        roll_c, pitch_c, rud = track(self.att_target, dcm, self.gains)
        if relaxed:
            roll_c, pitch_c, rud = 0.0, 0.0, 0.0   # no cyclic fighting the skids
        self.last_rot_cmd = self.att_target.dcm
        self.last_controls = RotorControls(collective, roll_c, pitch_c, rud)
        return self.last_controls

    def _disarm_if_landed(self, t_s: float) -> None:
        """LAND and the setpoint-timeout descent disarm one second after touchdown."""
        if self.armed and self.landed and self._landed_since_s is not None and t_s - self._landed_since_s > 1.0:
            self._text(mavlink.MAV_SEVERITY_INFO, "Land complete, disarming")
            self.armed = False

    @property
    def thrust_is_collective(self) -> bool:
        return bool(int(self.params["GUID_OPTIONS"]) & THRUST_AS_THRUST)

    def climb_rate_demand_m_s(self, thrust: float) -> float:
        """ArduPilot's SET_ATTITUDE_TARGET thrust with GUID_OPTIONS bit 3 clear: 0.5 holds
        altitude, above it climbs at up to WPNAV_SPEED_UP, below it descends at up to WPNAV_SPEED_DN."""
        t = min(1.0, max(0.0, thrust))
        if t >= 0.5:
            return (t - 0.5) * 2.0 * self.params["WPNAV_SPEED_UP"] / 100.0
        return (t - 0.5) * 2.0 * self.params["WPNAV_SPEED_DN"] / 100.0

    def _guided_collective(self, thrust: float, vel_ned_m_s: np.ndarray, on_ground: bool) -> float:
        """Collective for a GUIDED_NOGPS setpoint: the thrust itself with GUID_OPTIONS bit 3 set;
        otherwise a climb-rate loop around the hover collective (on the ground, until the
        demand is a climb, the collective stays at its ground idle)."""
        if self.thrust_is_collective:
            return thrust
        climb = self.climb_rate_demand_m_s(thrust)
        if on_ground and climb <= 0.0:
            return 0.2
        return self._climb_collective(climb, vel_ned_m_s)

    def _climb_collective(self, climb_m_s: float, vel_ned_m_s: np.ndarray) -> float:
        """(emulator) a proportional vertical-speed loop on the vehicle's own velocity estimate."""
        err = float(vel_ned_m_s[2]) + climb_m_s          # NED down speed + demanded climb
        return min(1.0, max(0.0, self.hover_collective + CLIMB_GAIN * err))

    def _descend_collective(self, vel_ned_m_s: np.ndarray, on_ground: bool) -> float:
        """Climb-rate hold at -LAND_SPEED (cm/s) from the vehicle's own velocity estimate."""
        if on_ground:
            return 0.2
        return self._climb_collective(-self.params["LAND_SPEED"] / 100.0, vel_ned_m_s)

    def _update_landed(self, t_s: float, on_ground: bool, vel_ned_m_s: np.ndarray) -> None:
        still = on_ground and float(np.linalg.norm(vel_ned_m_s)) < 0.3
        if still:
            if self._landed_since_s is None:
                self._landed_since_s = t_s
            self.landed = t_s - self._landed_since_s > 0.5
        else:
            self._landed_since_s = None
            self.landed = False

    # ------------------------------------------------------------------ outgoing
    def _stream_command(self, msg) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL (param1 message id, param2 interval in us: -1 stop, 0 the
        default, which is off for every stream as in ArduPilot Copter with its MAVn_* rates at 0)
        and MAV_CMD_REQUEST_MESSAGE (param1 message id: one copy, with the next telemetry)."""
        cmd = msg.command
        if not math.isfinite(msg.param1) or not math.isfinite(msg.param2):
            self._ack(cmd, mavlink.MAV_RESULT_DENIED)
            return
        name = STREAMABLE.get(int(msg.param1))
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            if name is None:
                self._ack(cmd, mavlink.MAV_RESULT_FAILED)     # as ArduPilot for an id it cannot send
                return
            self._one_shot.append(name)
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
            return
        interval_us = int(msg.param2)
        if name is None or interval_us < -1 or int(msg.param3) != 0:
            self._ack(cmd, mavlink.MAV_RESULT_DENIED)         # ArduPilot: unknown id, or param3 set
            return
        if interval_us in (-1, 0):
            self.intervals_s.pop(name, None)                  # stop; the default is off
            self._next_due.pop(name, None)
        else:
            # a rate faster than the 1 ms loop is capped to one per step (ArduPilot caps at its
            # scheduler's rate, cap_message_interval, and ACKs ACCEPTED)
            self.intervals_s[name] = max(MIN_INTERVAL_S, min(60.0, interval_us * 1e-6))
            self._next_due.pop(name, None)                    # first copy with the next telemetry
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _due(self, name: str, t_s: float, period_s: float) -> bool:
        nxt = self._next_due.get(name, 0.0)
        if t_s + 1e-9 >= nxt:
            self._next_due[name] = max(nxt + period_s, t_s)
            return True
        return False

    def telemetry(self, t_s: float, truth, spool: float, battery, world_bonded: bool,
                  specific_force_frd_m_s2: np.ndarray | None = None) -> list:
        """Messages due at ``t_s``: the outbox (ACKs, texts, parameters), HEARTBEAT at 1 Hz, and
        the streams a ground station asked for (``intervals_s``, ``MAV_CMD_SET_MESSAGE_INTERVAL``)
        or one copy of (``MAV_CMD_REQUEST_MESSAGE``). Nothing else is sent unasked, as ArduPilot
        Copter with its ``MAVn_*`` stream rates at their default 0. The accelerometer
        (SCALED_IMU) reads ``specific_force``, which is 1 g upwards while held by the Velcro."""
        out, self._outbox = self._outbox, []
        if self._due("HEARTBEAT", t_s, 1.0):
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
            out.append(self.mav.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                 base, self.mode, status))
        due = [name for name, period in self.intervals_s.items() if self._due(name, t_s, period)]
        if self._one_shot:
            due += [n for n in dict.fromkeys(self._one_shot) if n not in due]
            self._one_shot = []
        for name in due:
            if name in self.silent_streams:
                continue                  # fault stream_refused: requested and ACKed, never sent
            out.append(self._encode(name, t_s, truth, spool, battery, world_bonded, specific_force_frd_m_s2))
        return out

    def _encode(self, name: str, t_s: float, truth, spool: float, battery, world_bonded: bool,
                specific_force_frd_m_s2):
        ms = int(round(t_s * 1000))
        if name == "SYS_STATUS":
            return self.mav.sys_status_encode(0, 0, 0, 0, int(battery.voltage_v * 1000), int(battery.current_a * 100),
                                              battery.remaining_pct, 0, 0, 0, 0, 0, 0)
        p, q, r = (float(v) for v in truth.omega_frd_rad_s)
        if name == "ATTITUDE":
            roll, pitch, yaw = (float(v) for v in truth.euler_rad)
            yaw = math.remainder(yaw, 2.0 * math.pi)       # ArduPilot sends the signed Euler yaw, -pi..pi
            return self.mav.attitude_encode(ms, roll, pitch, yaw, p, q, r)
        if name == "ATTITUDE_QUATERNION":
            qw = q_wxyz_from_rotation(truth.rot_ned_from_frd)
            return self.mav.attitude_quaternion_encode(ms, *(float(v) for v in qw), p, q, r)
        if name == "LOCAL_POSITION_NED":
            pos, vel = truth.pos_ned_m, truth.vel_ned_m_s
            return self.mav.local_position_ned_encode(ms, *(float(v) for v in pos), *(float(v) for v in vel))
        if name == "ATTITUDE_TARGET":
            rot = truth.dcm_ned_from_frd if self.last_rot_cmd is None else self.last_rot_cmd
            q_cmd = q_wxyz_from_rotation(Rotation.from_matrix(rot))
            return self.mav.attitude_target_encode(ms, _RATE_BITS, [float(v) for v in q_cmd], 0, 0, 0,
                                                   float(self.last_controls.collective))
        if name == "EXTENDED_SYS_STATE":
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND if (self.landed or world_bonded) else mavlink.MAV_LANDED_STATE_IN_AIR
            return self.mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
        if name == "RPM":
            return self.mav.rpm_encode(float(spool * self.governed_rpm), 0.0)
        if name == "SCALED_IMU":
            acc = specific_force_frd_m_s2 if specific_force_frd_m_s2 is not None else np.zeros(3)
            i16 = lambda v: max(-32768, min(32767, int(round(v))))  # noqa: E731  (an impact is > 32 g)
            mg = [i16(v / 9.80665 * 1000.0) for v in acc]
            gyro = [i16(v * 1000.0) for v in truth.omega_frd_rad_s]
            return self.mav.scaled_imu_encode(ms, *mg, *gyro, 0, 0, 0)
        assert name == "SYSTEM_TIME", name
        return self.mav.system_time_encode(0, ms)
