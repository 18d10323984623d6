"""The emulated onboard autopilot: ArduPilot traditional-helicopter conventions.

What a ground station sees is what it would see from ArduPilot Copter (heli frame), with
ArduPilot's defaults: HEARTBEAT with MAV_TYPE_HELICOPTER, custom modes STABILIZE 0 / LAND 9 /
GUIDED_NOGPS 20, COMMAND_LONG with COMMAND_ACK from any ground station, the RC8 motor
interlock, the rotor speed controller's run-up estimate gating the take-off (``rsc.py``), the
arming checks and their texts (``arming.py``), DISARM_DELAY, SET_ATTITUDE_TARGET in GUIDED_NOGPS
(thrust a climb-rate demand with GUID_OPTIONS bit 3 clear, a collective demand with it set),
GUID_TIMEOUT (level and hold altitude), the GCS failsafe, the telemetry streams a ground
station asks for (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_DATA_STREAM) and the parameter
protocol with each parameter's real type. docs/autopilot.md tables every behaviour with its
ArduPilot source and its test. The attitude target is shaped as ArduPilot's (ATC_INPUT_TC,
ATC_ACCEL_x_MAX, ATC_RATE_x_MAX; sitl/autopilot/attitude.py) and flown by the paper's law with
its sign corrected, ``delta = -K vee(log(R_t^T R))`` plus a rate feedforward; ATC_RATE_FF_ENAB 0
gives the paper's own law on the command (docs/control.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy.spatial.transform import Rotation

from contract.frames import dcm_from_euler, dcm_from_q_wxyz, q_wxyz_from_rotation
from contract.ids import (ATTITUDE_IGNORE_BIT as _ATTITUDE_IGNORE, FORCE_DISARM_MAGIC, GUIDED_NOGPS, LAND,
                          MODE_NAMES, MOTOR_INTERLOCK_AUX, RATE_IGNORE_BITS as _RATE_BITS, STABILIZE,
                          THRUST_IGNORE_BIT as _THRUST_IGNORE)
from contract.mav import mavlink
from sitl.autopilot import arming
from sitl.autopilot.attitude import AttitudeGains, Shaping, Target, shape, track
from sitl.autopilot.extnav import ExtNav
from sitl.autopilot.rsc import DesiredSpool, RscState, SpoolState, motors_step
from sitl.physics.rotor import RotorControls

_Q_NORM_TOL = 1e-3

# What the emulator can stream, by MAVLink message id. HEARTBEAT is not here: it goes out at
# 1 Hz always. Nothing here is sent until a ground station asks (MAV_CMD_SET_MESSAGE_INTERVAL,
# MAV_CMD_REQUEST_MESSAGE or REQUEST_DATA_STREAM), as ArduPilot Copter, whose MAVn_* stream
# rates default to 0 (libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp).
STREAMABLE = MappingProxyType({getattr(mavlink, f"MAVLINK_MSG_ID_{n}"): n for n in (
    "SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET",
    "EXTENDED_SYS_STATE", "RPM", "SCALED_IMU", "SYSTEM_TIME")})
MIN_INTERVAL_S = 1e-3      # one copy per 1 ms step: faster requests are capped to this
# REQUEST_DATA_STREAM's groups: ArduPilot's STREAM_*_msgs (GCS_MAVLink_Parameters.cpp, 2025),
# cut to the messages the emulator can encode. RAW_SENSORS (RAW_IMU, SCALED_IMU2/3, pressures),
# RC_CHANNELS, RAW_CONTROLLER and EXTRA2 (VFR_HUD) hold none of them. MAV_DATA_STREAM_ALL sets
# every group but PARAMS (GCS_MAVLINK::handle_request_data_stream, GCS_Param.cpp).
STREAM_GROUPS = MappingProxyType({
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: (),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS",),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: (),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    mavlink.MAV_DATA_STREAM_POSITION: ("LOCAL_POSITION_NED",),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "RPM"),
    mavlink.MAV_DATA_STREAM_EXTRA2: (),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME",),
})
GROUND_IDLE_COLLECTIVE = 0.2    # (emulator) collective while held on the ground (H_COL_LAND_MIN-like)
LAND_DETECTOR_TRIGGER_S = 1.0   # ArduCopter land_detector.cpp LAND_DETECTOR_TRIGGER_SEC
EKF_READY_S = 2.0               # default world autopilot.ekf_ready_s (docs/autopilot.md, "EKF ready")


@dataclass(frozen=True, slots=True)
class Setpoint:
    t_s: float
    dcm_cmd: np.ndarray      # R_ned_from_frd commanded
    thrust: float
    q_wxyz: np.ndarray
    use_thrust: bool = False  # GUID_OPTIONS bit 3 when it arrived (ModeGuided::set_angle)


_I8, _I16, _I32, _F32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32,
                         mavlink.MAV_PARAM_TYPE_REAL32)
# name: (default, MAV_PARAM_TYPE), the types ArduPilot declares them with (AP_Int8/16/32, AP_Float)
PARAMS = MappingProxyType({
    "SYSID_THISMAV": (1.0, _I16),
    "FRAME_CLASS": (6.0, _I8),            # helicopter
    "GUID_OPTIONS": (0.0, _I32),          # ArduPilot's default; bit 3 (8): SET_ATTITUDE_TARGET thrust is collective
    "GUID_TIMEOUT": (3.0, _F32),
    "H_RSC_RAMP_TIME": (1.0, _I8),        # s, AP_MOTORS_HELI_RSC_RAMP_TIME
    "H_RSC_RUNUP_TIME": (10.0, _I8),      # s, AP_MOTORS_HELI_RSC_RUNUP_TIME: the owner's estimate, not the airframe's
    "H_RSC_CRITICAL": (50.0, _I8),        # %, AP_MOTORS_HELI_RSC_CRITICAL
    "DISARM_DELAY": (10.0, _I8),          # s, ArduCopter config.h AUTO_DISARMING_DELAY
    "MAV_GCS_SYSID": (255.0, _I16),       # whose HEARTBEAT feeds the GCS failsafe (GCS.cpp, was SYSID_MYGCS)
    "FS_GCS_ENABLE": (0.0, _I8),          # GCS failsafe off (FS_GCS_DISABLED)
    "FS_GCS_TIMEOUT": (5.0, _F32),        # s
    "RPM1_TYPE": (0.0, _I8),              # no RPM sensor: RPM is never sent (GCS_MAVLINK::send_rpm)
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
    # (emulator) 1: the lab helicopter's autopilot is set up for the mocap's external navigation
    # (VISION_POSITION_ESTIMATE, sitl/autopilot/extnav.py); ArduPilot's default 0 ignores them
    "VISO_TYPE": (1.0, _I8),
})
DEFAULT_PARAMS = MappingProxyType({k: v for k, (v, _) in PARAMS.items()})
PARAM_TYPES = MappingProxyType({k: t for k, (_, t) in PARAMS.items()})
_INT_RANGE = {_I8: (-128, 127), _I16: (-32768, 32767), _I32: (-2 ** 31, 2 ** 31 - 1)}
THRUST_AS_THRUST = 8       # GUID_OPTIONS bit 3
LOOP_PERIOD_S = 1.0 / 400.0   # ArduCopter's main loop (SCHED_LOOP_RATE, default 400 Hz): the attitude loop runs once per loop
CLIMB_GAIN = 0.08          # collective per m/s of climb-rate error (the LAND descent loop's gain)
CLIMB_I_GAIN = 0.15        # collective per m of integrated climb-rate error (AC_PosControl's PSC_ACCZ_I role)
CLIMB_I_LIMIT = 0.3        # its authority, collective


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
    produces the servo demands for the current truth (and runs the 1 Hz and 10 Hz checks);
    ``telemetry()`` the due outgoing messages. Boot is at t = 0.

    ``params`` are the owner's settings (the world's ``autopilot.params``), over ArduPilot's
    defaults; ``ekf_ready_s`` is when the EKF is ready to arm (the world's ``autopilot.ekf_ready_s``)."""

    def __init__(self, mav: mavlink.MAVLink, hover_collective: float, governed_rpm: float,
                 log=lambda text: None, params=None, ekf_ready_s: float = EKF_READY_S):
        self.mav = mav
        self.governed_rpm = governed_rpm      # the airframe's head speed: RPM reports spool x this
        self.sysid = mav.srcSystem
        self.mode = STABILIZE
        self.armed = False
        self.interlock_high = False           # the RC8 / aux-function switch (ap.motor_interlock_switch)
        self.setpoint: Setpoint | None = None
        self.hover_collective = hover_collective
        self.params = dict(DEFAULT_PARAMS)
        for name, value in (params or {}).items():
            self.params[name] = stored_value(value, PARAM_TYPES[name])
        self.ekf_ready_s = ekf_ready_s
        self.rc_override = {3: 1000}
        self.rejected_setpoints = 0
        self.accepted_setpoints = 0
        self.landed = True                    # ap.land_complete: true at boot
        self._landed_since_s: float | None = None
        self._climb_i = 0.0                   # the climb-rate loop's integrator, collective
        self._climb_used = False
        self._dt_s = 0.0
        self._timed_out = False
        self._log = log
        self._outbox: list = []
        self._command_from = (0, 0)        # (sysid, compid) of the message being handled: ACKs go back to it
        self._next_due: dict[str, float] = {}
        self.last_controls = RotorControls()
        self._attitude_from_params()
        self.att_target: Target | None = None           # the shaped attitude target (sitl/autopilot/attitude.py)
        self._att_t_s: float | None = None
        self.gcs_sysid: int | None = None     # the first ground station heard: lockstep pins its answers to it
        self.intervals_s: dict[str, float] = {}   # stream -> period, as requested (none by default)
        self._one_shot: list[str] = []            # MAV_CMD_REQUEST_MESSAGE copies due with the next telemetry
        self.silent_streams: frozenset[str] = frozenset()    # fault stream_refused: ACKed, never sent
        self.handler_errors = 0
        self.last_accepted_setpoint_t_s: float | None = None
        self.last_rot_cmd: np.ndarray | None = None      # the attitude the loop last flew to (ATTITUDE_TARGET)
        self.rsc = RscState()
        self.armed_at_s = 0.0
        self._use_thrust = False
        self._last_t_s: float | None = None
        self._next_loop_s = 0.0               # the next main-loop run (LOOP_PERIOD_S grid)
        self._prearm_second = -1
        self.prearm_ok = False                # copter.ap.pre_arm_check, refreshed at 1 Hz
        self._disarm_timer_s = 0.0            # auto_disarm_begin
        self.gcs_last_seen_s: float | None = None   # last HEARTBEAT from MAV_GCS_SYSID
        self.failsafe_gcs = False
        self._taking_off = False              # released, not yet off the ground
        self.extnav = ExtNav()                # VISION_POSITION_ESTIMATE and the EKF origin, counted

    # ------------------------------------------------------------------ incoming
    def _text(self, severity: int, text: str) -> None:
        self._outbox.append(self.mav.statustext_encode(severity, text.encode()[:50]))
        self._log(text)

    def _ack(self, command: int, result: int) -> None:
        """COMMAND_ACK addressed to the command's sender, as ArduPilot's ``handle_command_long``
        (``mavlink_msg_command_ack_send(chan, command, result, 0, 0, msg.sysid, msg.compid)``)."""
        sysid, compid = self._command_from
        self._outbox.append(self.mav.command_ack_encode(command, result, 0, 0, sysid, compid))

    @property
    def motor_interlock(self) -> bool:
        """``motors->get_interlock()`` (ArduCopter motors.cpp, ``motors_output``): armed, past the
        2 s arming delay, and the interlock switch high."""
        return self.armed and self.interlock_high and self._t_s() - self.armed_at_s >= arming.ARMING_DELAY_S

    @property
    def rotor_running(self) -> bool:
        """The governor is driven: the RSC is in its ACTIVE state (spooling up or at speed)."""
        return self.armed and self.rsc.active

    @property
    def rotor_throttle(self) -> float:
        """The RSC's throttle output to the governor: the ramp output (``AP_MotorsHeli_RSC::output``)."""
        return self.rsc.ramp

    def _t_s(self) -> float:
        return 0.0 if self._last_t_s is None else self._last_t_s

    def _is_gcs(self, msg) -> bool:
        """``GCS::sysid_is_gcs``: MAV_GCS_SYSID (MAV_GCS_SYSID_HI 0: that one system)."""
        return msg.get_srcSystem() == int(self.params["MAV_GCS_SYSID"])

    def handle(self, msg, t_s: float) -> None:
        """Commands are taken from any system (``GCS_MAVLINK::accept_packet`` with MAV_OPTIONS 0);
        MAV_GCS_SYSID matters only for the GCS failsafe's heartbeat and RC_CHANNELS_OVERRIDE."""
        kind = msg.get_type()
        target = getattr(msg, "target_system", self.sysid)
        if target not in (0, self.sysid):
            return
        self._command_from = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS and self.gcs_sysid is None:
                self.gcs_sysid = msg.get_srcSystem()
            if self._is_gcs(msg):
                self.gcs_last_seen_s = t_s          # GCS_MAVLINK::handle_heartbeat -> sysid_mygcs_seen
        elif kind == "COMMAND_LONG":
            self._command(msg, t_s)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode), None)
        elif kind == "SET_ATTITUDE_TARGET":
            self._setpoint(msg, t_s)
        elif kind == "VISION_POSITION_ESTIMATE":
            for text in self.extnav.position_estimate(msg, t_s, int(self.params["VISO_TYPE"]), self._ekf_ready(t_s)):
                self._text(mavlink.MAV_SEVERITY_INFO, text)
        elif kind == "SET_GPS_GLOBAL_ORIGIN":
            if self.extnav.set_origin(msg):       # GCS_MAVLINK::set_ekf_origin, then MSG_ORIGIN
                self._text(mavlink.MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
                self._outbox.append(self.mav.gps_global_origin_encode(msg.latitude, msg.longitude, msg.altitude))
        elif kind == "RC_CHANNELS_OVERRIDE":
            if not self._is_gcs(msg):
                return                              # GCS_MAVLINK::handle_rc_channels_override
            self.gcs_last_seen_s = t_s
            for ch in range(1, 9):
                v = getattr(msg, f"chan{ch}_raw")
                if v not in (0, 65535):
                    self.rc_override[ch] = v
            if 8 in self.rc_override:
                self._set_interlock(self.rc_override[8] > 1800)
        elif kind == "REQUEST_DATA_STREAM":
            self._request_data_stream(msg)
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
                self._arm(msg, t_s)
            else:
                self._disarm_command(force=int(msg.param2) == FORCE_DISARM_MAGIC)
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

    @property
    def _manual_throttle(self) -> bool:
        return self.mode == STABILIZE      # Mode::has_manual_throttle (STABILIZE yes; GUIDED_NOGPS, LAND no)

    def _ekf_ready(self, t_s: float) -> bool:
        return t_s >= self.ekf_ready_s

    def _arm(self, msg, t_s: float) -> None:
        """``GCS_MAVLINK::handle_command_component_arm_disarm`` -> ``AP_Arming_Copter::arm``: every
        failing check as "Arm: ..." (CRITICAL) and MAV_RESULT_FAILED; already armed: ACCEPTED."""
        cmd = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        if self.armed:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
            return
        ekf = self._ekf_ready(t_s)
        if arming.forced(msg.param2):
            fails = arming.mandatory_failures(ekf, self._manual_throttle)
        else:
            fails = arming.prearm_failures(self.interlock_high, ekf, self._manual_throttle, self.params)
        if fails:
            for f in fails:
                self._text(mavlink.MAV_SEVERITY_CRITICAL, f"Arm: {f}")
            self._ack(cmd, mavlink.MAV_RESULT_FAILED)
            return
        self.armed = True
        self.armed_at_s = t_s
        self._disarm_timer_s = t_s
        self._text(mavlink.MAV_SEVERITY_INFO, "Arming motors")     # SITL builds: send_arm_disarm_statustext
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _disarm_command(self, force: bool) -> None:
        """``AP_Arming_Copter::disarm`` from MAVLink: refused, silently (MAV_RESULT_FAILED, no text),
        unless landed (ap.land_complete) or forced (param2 21196); already disarmed: ACCEPTED."""
        cmd = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        if self.armed and not self.landed and not force:
            self._ack(cmd, mavlink.MAV_RESULT_FAILED)
            return
        self._disarm()
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _disarm(self) -> None:
        if self.armed:
            self._text(mavlink.MAV_SEVERITY_INFO, "Disarming motors")
            self.landed = True                 # AP_Arming_Copter::disarm: set_land_complete(true)
        self.armed = False

    def _set_mode(self, mode: int, cmd: int | None) -> None:
        if mode not in MODE_NAMES:
            if cmd is not None:
                self._ack(cmd, mavlink.MAV_RESULT_DENIED)
            return
        if mode != self.mode:
            self._text(mavlink.MAV_SEVERITY_INFO, f"Mode {MODE_NAMES[mode]}")
            if mode == GUIDED_NOGPS:
                self.setpoint = None           # ModeGuided::angle_control_start: level, hold, timer from now
                self._guided_since_s = self._t_s()
        self.mode = mode
        self._timed_out = False
        if cmd is not None:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _set_interlock(self, high: bool) -> None:
        if high != self.interlock_high:
            self._text(mavlink.MAV_SEVERITY_INFO, "RC8: MotorInterlock HIGH" if high else "RC8: MotorInterlock LOW")
        self.interlock_high = high

    def _setpoint(self, msg, t_s: float) -> None:
        """ArduPilot's GUIDED_NOGPS rules: attitude and thrust both required, unit quaternion,
        body-rate bits all-or-nothing, finite values, thrust in [0, 1]. No ordering check on
        time_boot_ms (``handle_message_set_attitude_target`` has none): a restarted ground
        station's setpoints count as any other."""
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
        self.last_accepted_setpoint_t_s = t_s
        if self.mode != GUIDED_NOGPS:
            return
        self.accepted_setpoints += 1
        if self._timed_out:
            self._log("guided: setpoints resumed")
            self._timed_out = False
        self.setpoint = Setpoint(t_s, dcm_from_q_wxyz(q / math.sqrt(float(q @ q))), float(msg.thrust), q,
                                 self.thrust_is_collective)

    # ------------------------------------------------------------------ control
    def controls(self, t_s: float, dcm: np.ndarray, euler_rad, vel_ned_m_s: np.ndarray,
                 on_ground: bool) -> RotorControls:
        """Servo demands for this physics step; ``dcm`` is R_ned_from_frd, ``euler_rad`` (roll, pitch, yaw).

        ``throttle`` is the RSC's output to the governor. While held on the ground (disarmed,
        landed without a climb demand, or landed waiting for the run-up: ModeGuided::
        angle_control_run's ``zero_throttle_and_relax_ac``) the attitude target is the current
        attitude, the cyclic zero and the collective at ground idle, whatever the setpoint says.

        The loop runs at ArduCopter's 400 Hz (``LOOP_PERIOD_S``): between its runs the servo
        demands hold, as the real outputs do between loops."""
        if t_s + 1e-9 < self._next_loop_s:
            return self.last_controls
        self._next_loop_s = max(self._next_loop_s + LOOP_PERIOD_S, t_s)
        dt = 0.0 if self._last_t_s is None else min(0.1, max(0.0, t_s - self._last_t_s))
        self._last_t_s = t_s
        self._dt_s = dt
        self._dcm_now = dcm
        self._climb_used = False
        self._update_land_detector(t_s, on_ground, vel_ned_m_s)
        self._prearm_update(t_s)
        self._failsafe_gcs_check(t_s)
        yaw = euler_rad[2]
        trim = math.radians(self.params["ATC_HOVR_ROL_TRM"] / 100.0)
        # "level" includes the hover roll trim that cancels the tail rotor's side force, as
        # ArduPilot's ATC_HOVR_ROL_TRM does; without it a levelled heli drifts sideways
        target_yaw = yaw if self.last_rot_cmd is None else math.atan2(self.last_rot_cmd[1, 0], self.last_rot_cmd[0, 0])
        ground = False
        desired = DesiredSpool.THROTTLE_UNLIMITED if self.armed else DesiredSpool.SHUT_DOWN
        if self.mode == GUIDED_NOGPS:
            rot_cmd, collective, desired, ground = self._guided(t_s, dcm_from_euler(trim, 0.0, target_yaw),
                                                                vel_ned_m_s)
        elif self.mode == LAND:
            # ModeLand::nogps_run: disarm once landed and the rotor is at ground idle; on the
            # ground make_safe_ground_handling() spools down (a heli too: no force_throttle_unlimited)
            if self.armed and self.landed and self.rsc.spool is SpoolState.GROUND_IDLE:
                self._disarm()
            if not self.armed or self.landed:
                desired, ground = DesiredSpool.GROUND_IDLE if self.armed else DesiredSpool.SHUT_DOWN, True
                rot_cmd, collective = dcm, GROUND_IDLE_COLLECTIVE
            else:
                rot_cmd = dcm_from_euler(trim, 0.0, yaw)
                collective = self._climb_collective(-self.params["LAND_SPEED"] / 100.0, vel_ned_m_s)
        else:  # STABILIZE: RC sticks, neutral unless overridden (ModeStabilize_Heli: spool unlimited when armed)
            rc = lambda ch, d=1500: self.rc_override.get(ch, d)  # noqa: E731
            roll = (rc(1) - 1500) / 500.0 * math.radians(45.0)
            pitch = -(rc(2) - 1500) / 500.0 * math.radians(45.0)
            rot_cmd = dcm_from_euler(roll, pitch, yaw)
            collective = min(1.0, max(0.0, (rc(3, 1000) - 1000) / 1000.0))
        if not self._climb_used:
            self._climb_i = 0.0                # the loop restarts from trim whenever it takes over again
        self.rsc = motors_step(self.rsc, self.armed, self.motor_interlock, desired, self.params["H_RSC_RAMP_TIME"],
                               self.params["H_RSC_RUNUP_TIME"], self.params["H_RSC_CRITICAL"], dt)
        self._auto_disarm_check(t_s)
        # ArduPilot shapes the target towards the command (AC_AttitudeControl::input_quaternion)
        # and flies the shaped target; relaxed on the ground, the target is reset to the attitude
        # with zero rates (AC_AttitudeControl::reset_target_and_rate). Across mode changes the
        # target carries on, as ArduPilot keeps it so that modes change without a jump.
        dt_s = 0.0 if self._att_t_s is None else min(0.02, max(0.0, t_s - self._att_t_s))
        self._att_t_s = t_s
        relaxed = ground or (on_ground and collective < self.hover_collective * 0.8)
        if relaxed or self.att_target is None:
            self.att_target = Target(dcm)
        self.att_target = shape(self.att_target, rot_cmd, self.shaping, dt_s)
        roll_c, pitch_c, rud = track(self.att_target, dcm, self.gains)
        if relaxed:
            roll_c, pitch_c, rud = 0.0, 0.0, 0.0   # no cyclic fighting the skids
        self.last_rot_cmd = self.att_target.dcm
        self.last_controls = RotorControls(collective, roll_c, pitch_c, rud, throttle=self.rotor_throttle)
        return self.last_controls

    def _guided(self, t_s: float, level_at_target_yaw: np.ndarray, vel_ned_m_s: np.ndarray):
        """``ModeGuided::angle_control_run`` -> (attitude target, collective, desired spool, held on ground).

        Timeout (no setpoint for GUID_TIMEOUT, at least 0.1 s): level at the current *target*
        yaw, zero rates, climb rate 0 (altitude hold), a thrust session switched to climb-rate
        control; never lands, never disarms. While landed, a positive climb (or thrust) demand
        starts the take-off only once the spool state is THROTTLE_UNLIMITED, i.e. the run-up
        is complete; until then the attitude controller is relaxed at ground idle."""
        sp = self.setpoint
        since = sp.t_s if sp is not None else getattr(self, "_guided_since_s", 0.0)
        timed_out = t_s - since > max(self.params["GUID_TIMEOUT"], 0.1)
        if sp is not None and timed_out:
            if not self._timed_out:
                self._log("guided: setpoint timeout, level and hold altitude")
                self._timed_out = True
            self._use_thrust = False
        if sp is None or timed_out:
            rot_cmd, use_thrust, demand = level_at_target_yaw, False, 0.0
        else:
            use_thrust = sp.use_thrust
            rot_cmd, demand = sp.dcm_cmd, (sp.thrust if use_thrust else self.climb_rate_demand_m_s(sp.thrust))
        positive = demand > 0.0
        if not self.armed or (self.landed and not positive):
            # make_safe_ground_handling(is_tradheli && get_interlock()): keep the rotor turning
            desired = DesiredSpool.THROTTLE_UNLIMITED if self.motor_interlock else DesiredSpool.GROUND_IDLE
            return self._relaxed(), GROUND_IDLE_COLLECTIVE, desired if self.armed else DesiredSpool.SHUT_DOWN, True
        if self.landed:
            if self.rsc.spool is not SpoolState.THROTTLE_UNLIMITED:
                return self._relaxed(), GROUND_IDLE_COLLECTIVE, DesiredSpool.THROTTLE_UNLIMITED, True
            self.landed = False                 # set_land_complete(false): the take-off is released
            self._landed_since_s, self._taking_off = None, True
            self._log("guided: run-up complete, take-off released")
        collective = demand if use_thrust else self._climb_collective(demand, vel_ned_m_s)
        return rot_cmd, collective, DesiredSpool.THROTTLE_UNLIMITED, False

    def _relaxed(self) -> np.ndarray:
        """relax_attitude_controllers: the target is where the vehicle is (None: the measured attitude)."""
        return self._dcm_now

    def _update_land_detector(self, t_s: float, on_ground: bool, vel_ned_m_s: np.ndarray) -> None:
        """(emulator) ap.land_complete from the truth: set after LAND_DETECTOR_TRIGGER_S still on
        the ground (not between a released take-off and the lift-off: ArduPilot's detector then
        sees the collective off its lower limit); cleared when airborne, by a released take-off,
        or by a take-off collective at full spool (land_detector.cpp ``update_land_detector``)."""
        if not on_ground:
            self.landed, self._landed_since_s, self._taking_off = False, None, False
            return
        if self.landed:
            if (self.last_controls.collective >= self.hover_collective * 0.8
                    and self.rsc.spool is SpoolState.THROTTLE_UNLIMITED):
                self.landed, self._landed_since_s = False, None
            return
        if float(np.linalg.norm(vel_ned_m_s)) < 0.3 and not self._taking_off:
            if self._landed_since_s is None:
                self._landed_since_s = t_s
            if t_s - self._landed_since_s >= LAND_DETECTOR_TRIGGER_S:
                self.landed = True
        else:
            self._landed_since_s = None

    def _prearm_update(self, t_s: float) -> None:
        """``AP_Arming_Copter::update`` at 1 Hz: the pre-arm state (SYS_STATUS PREARM_CHECK health),
        and every 30 s from 15 s after boot, while disarmed, each failure as "PreArm: ..."."""
        second = int(math.floor(t_s))
        if second == self._prearm_second:
            return
        self._prearm_second = second
        fails = [] if self.armed else arming.prearm_failures(self.interlock_high, self._ekf_ready(t_s),
                                                             self._manual_throttle, self.params)
        self.prearm_ok = not fails
        if (second >= arming.PREARM_FIRST_DISPLAY_S
                and (second - arming.PREARM_FIRST_DISPLAY_S) % arming.PREARM_DISPLAY_PERIOD_S == 0):
            for f in fails:
                self._text(mavlink.MAV_SEVERITY_CRITICAL, f"PreArm: {f}")

    def _auto_disarm_check(self, t_s: float) -> None:
        """ArduCopter motors.cpp ``auto_disarm_check`` for a heli: the timer restarts while disarmed,
        with DISARM_DELAY 0, or while the spool state is above GROUND_IDLE (a rotor still turning
        or about to); with the interlock off it runs whatever else (no halving for a heli),
        otherwise only while landed with the throttle stick low. It disarms after DISARM_DELAY."""
        delay_s = max(0, min(127, int(self.params["DISARM_DELAY"])))
        if not self.armed or delay_s == 0 or self.rsc.spool > SpoolState.GROUND_IDLE:
            self._disarm_timer_s = t_s
            return
        if self.motor_interlock:
            throttle_zero = self.rc_override.get(3, 1000) <= 1000
            if not (throttle_zero and self.landed):
                self._disarm_timer_s = t_s
        if t_s - self._disarm_timer_s >= delay_s:
            self._disarm()
            self._disarm_timer_s = t_s

    def _failsafe_gcs_check(self, t_s: float) -> None:
        """ArduCopter events.cpp ``failsafe_gcs_check``: with FS_GCS_ENABLE != 0 and a MAV_GCS_SYSID
        heartbeat once seen, none for FS_GCS_TIMEOUT starts the failsafe: disarm if landed
        (``should_disarm_on_failsafe``), else LAND (every FS_GCS_ENABLE action ends in LAND here:
        RTL and SmartRTL need a position this vehicle does not have)."""
        if int(self.params["FS_GCS_ENABLE"]) == 0 or self.gcs_last_seen_s is None:
            return
        late = t_s - self.gcs_last_seen_s > self.params["FS_GCS_TIMEOUT"]
        if not late and self.failsafe_gcs:
            self.failsafe_gcs = False
            self._text(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe Cleared")
        elif late and not self.failsafe_gcs:
            self.failsafe_gcs = True
            self._text(mavlink.MAV_SEVERITY_WARNING, "GCS Failsafe")
            if not self.armed:
                return
            if self.landed or t_s - self.armed_at_s < arming.ARMING_DELAY_S:
                self._disarm()
            elif self.mode != LAND:
                self._set_mode(LAND, None)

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

    def _climb_collective(self, climb_m_s: float, vel_ned_m_s: np.ndarray) -> float:
        """(emulator) a proportional-integral vertical-speed loop on the vehicle's own velocity
        estimate, from the hover collective. The integrator is AC_PosControl::update_z_controller's
        (its acceleration PID's I term): it finds the collective the vehicle really needs, so a
        descent in ground effect, where the hover collective still lifts, keeps descending."""
        err = float(vel_ned_m_s[2]) + climb_m_s          # NED down speed + demanded climb
        self._climb_used = True
        self._climb_i = min(CLIMB_I_LIMIT, max(-CLIMB_I_LIMIT, self._climb_i + CLIMB_I_GAIN * err * self._dt_s))
        return min(1.0, max(0.0, self.hover_collective + CLIMB_GAIN * err + self._climb_i))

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

    def _request_data_stream(self, msg) -> None:
        """REQUEST_DATA_STREAM (``GCS_MAVLINK::handle_request_data_stream``): start_stop 1 sets the
        group's rate (Hz; 0 stops), start_stop 0 stops it, another value is ignored;
        MAV_DATA_STREAM_ALL sets every group but PARAMS. Each message of the group gets the
        interval 1 / rate (``initialise_message_intervals_for_stream``)."""
        if msg.start_stop not in (0, 1):
            return
        rate_hz = float(msg.req_message_rate) if msg.start_stop == 1 else 0.0
        groups = list(STREAM_GROUPS) if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL else [msg.req_stream_id]
        for group in groups:
            for name in STREAM_GROUPS.get(group, ()):
                self._next_due.pop(name, None)
                if rate_hz > 0:
                    self.intervals_s[name] = max(MIN_INTERVAL_S, 1.0 / rate_hz)
                else:
                    self.intervals_s.pop(name, None)

    def _due(self, name: str, t_s: float, period_s: float) -> bool:
        nxt = self._next_due.get(name, 0.0)
        if t_s + 1e-9 >= nxt:
            self._next_due[name] = max(nxt + period_s, t_s)
            return True
        return False

    def telemetry(self, t_s: float, truth, spool: float, battery, world_bonded: bool,
                  specific_force_frd_m_s2=None) -> list:
        """Messages due at ``t_s``: the outbox (ACKs, texts, parameters), HEARTBEAT at 1 Hz, and
        the streams a ground station asked for (``intervals_s``, ``MAV_CMD_SET_MESSAGE_INTERVAL``)
        or one copy of (``MAV_CMD_REQUEST_MESSAGE``). Nothing else is sent unasked, as ArduPilot
        Copter with its ``MAVn_*`` stream rates at their default 0. The accelerometer
        (SCALED_IMU) reads ``specific_force`` (or what it returns, if a callable: computed only
        when the stream is due), which is 1 g upwards while held by the Velcro."""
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
            if name == "RPM" and int(self.params["RPM1_TYPE"]) == 0:
                continue                  # GCS_MAVLINK::send_rpm: no RPM sensor, nothing sent
            out.append(self._encode(name, t_s, truth, spool, battery, world_bonded, specific_force_frd_m_s2))
        return out

    def sensor_status_flags(self, battery) -> tuple[int, int, int]:
        """SYS_STATUS onboard_control_sensors_present/enabled/health as ArduPilot Copter fills them
        (``GCS::update_sensor_status_flags``, GCS.cpp, and ``GCS_Copter::
        update_vehicle_sensor_status_flags``): IMU, compass, baro, AHRS (healthy once the EKF is
        ready), motor outputs (enabled when armed), rate/attitude control, altitude control in a
        mode without manual throttle, battery (healthy above BATT_LOW_VOLT), PREARM_CHECK (healthy
        when armed or the pre-arm checks pass) and GEOFENCE: neither present nor enabled without
        a fence, but *healthy* unless breached (``!fence->sys_status_failed()``), so that a tool
        such as MAVProxy, which reports a breach when that bit goes 1 -> 0, reports none."""
        S = mavlink
        always = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL | S.MAV_SYS_STATUS_SENSOR_3D_MAG
                  | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | S.MAV_SYS_STATUS_AHRS
                  | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                  | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION | S.MAV_SYS_STATUS_SENSOR_BATTERY)
        present = always | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL \
            | S.MAV_SYS_STATUS_PREARM_CHECK
        enabled = always | S.MAV_SYS_STATUS_PREARM_CHECK
        if self.armed:
            enabled |= S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if not self._manual_throttle:
            enabled |= S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        health = (always | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                  | S.MAV_SYS_STATUS_GEOFENCE)
        if not self._ekf_ready(self._t_s()):
            health &= ~S.MAV_SYS_STATUS_AHRS
        if battery.voltage_v < self.params["BATT_LOW_VOLT"]:
            health &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
        if self.armed or self.prearm_ok:
            health |= S.MAV_SYS_STATUS_PREARM_CHECK
        return present, enabled, health

    def _encode(self, name: str, t_s: float, truth, spool: float, battery, world_bonded: bool,
                specific_force_frd_m_s2):
        ms = int(round(t_s * 1000))
        if name == "SYS_STATUS":
            present, enabled, health = self.sensor_status_flags(battery)
            return self.mav.sys_status_encode(present, enabled, health, 0, int(battery.voltage_v * 1000),
                                              int(battery.current_a * 100), battery.remaining_pct, 0, 0, 0, 0, 0, 0)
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
            acc = specific_force_frd_m_s2() if callable(specific_force_frd_m_s2) else specific_force_frd_m_s2
            acc = np.zeros(3) if acc is None else acc
            i16 = lambda v: max(-32768, min(32767, int(round(v))))  # noqa: E731  (an impact is > 32 g)
            mg = [i16(v / 9.80665 * 1000.0) for v in acc]
            gyro = [i16(v * 1000.0) for v in truth.omega_frd_rad_s]
            return self.mav.scaled_imu_encode(ms, *mg, *gyro, 0, 0, 0)
        assert name == "SYSTEM_TIME", name
        return self.mav.system_time_encode(0, ms)
