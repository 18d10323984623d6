"""Numbers both ends of the wire agree on: MAVLink system and component ids, ArduPilot Copter
mode numbers, command magic values, SET_ATTITUDE_TARGET type-mask bits and mocap rigid bodies."""
from __future__ import annotations

from types import MappingProxyType

# MAVLink addresses
VEHICLE_SYSID = 1
AUTOPILOT_COMPID = 1                 # MAV_COMP_ID_AUTOPILOT1
GCS_SYSID = 255
GCS_COMPID = 190                     # MAV_COMP_ID_MISSIONPLANNER
MOCAP_SYSID = 250                    # the mocap bridge: one component id per rigid body

# ArduPilot Copter custom modes (ArduCopter/mode.h)
STABILIZE, LAND, GUIDED_NOGPS = 0, 9, 20
MODE_NAMES = MappingProxyType({STABILIZE: "STABILIZE", LAND: "LAND", GUIDED_NOGPS: "GUIDED_NOGPS"})

# Command values
MOTOR_INTERLOCK_AUX = 32             # RCx_OPTION / MAV_CMD_DO_AUX_FUNCTION: heli motor interlock
AUX_SWITCH_HIGH, AUX_SWITCH_LOW = 2, 0
FORCE_DISARM_MAGIC = 21196           # MAV_CMD_COMPONENT_ARM_DISARM param2

# SET_ATTITUDE_TARGET type_mask bits
RATE_IGNORE_BITS = 0b111             # body roll, pitch and yaw rates ignored
THRUST_IGNORE_BIT = 64
ATTITUDE_IGNORE_BIT = 128

# MAV_PARAM_TYPE (PARAM_VALUE.param_type): ArduPilot's AP_Int8/16/32 and AP_Float
PARAM_INT8, PARAM_INT16, PARAM_INT32, PARAM_REAL32 = 2, 4, 6, 9
INTEGER_PARAM_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 8})     # MAV_PARAM_TYPE_UINT8 .. INT64

# EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)
LANDED_ON_GROUND, LANDED_IN_AIR = 1, 2

# Mocap rigid bodies: component id of the ATT_POS_MOCAP sender <-> body name
BODY_HELI, BODY_PAD = 1, 2
BODY_NAMES = MappingProxyType({BODY_HELI: "heli", BODY_PAD: "pad"})
