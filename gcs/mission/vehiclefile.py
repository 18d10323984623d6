"""Vehicle files: the helicopter as its operator knows it (``vehicles/*.yaml``).

Mass, skid geometry, the collective map, drag and heave damping for the dynamic inversion,
the governed rotor speed, the attitude response the flare planner assumes, and the autopilot
parameters the ground station sets before arming (absolute values, and bits in bitmask
parameters whose other bits are kept). Every vehicle constant the ground station
uses comes from here; none is written in its code. The numbers are the operator's estimate
of the helicopter (identified or measured), not the SITL's truth: a world file may give the
simulated airframe different ones.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

from contract.schema import VEHICLE_KEYS, WORLD_KEYS, F, FileError, ParamCheck, check_section, load_yaml

GRAVITY_M_S2 = 9.80665

SCHEMA = MappingProxyType({
    "name": F("str", doc="the helicopter's name"),
    "mass_kg": F("float", lo=0.1, hi=20.0, unit="kg", doc="all-up mass"),
    "skid_depth_m": F("float", lo=0.0, hi=1.0, unit="m", doc="CG to the skid plane along body z"),
    "skid_half_length_m": F("float", lo=0.0, hi=1.0, unit="m",
                            doc="CG to the skid ends along body x: a skid end tilted towards the pad touches first "
                                "(the flare's contact); 0 for the skid plane alone"),
    "tail_length_m": F("float", lo=0.05, hi=5.0, unit="m", doc="CG to the tail end along body -x (crash detection)"),
    "collective": {
        "zero_thrust": F("float", lo=0.0, hi=0.9, doc="collective (0..1) giving zero thrust"),
        "thrust_per_unit_n": F("float", lo=1.0, hi=1000.0, unit="N", doc="k_coll: thrust per unit collective above zero thrust"),
    },
    "drag": {
        "u_n_s2_m2": F("float", lo=0.0, hi=10.0, unit="N s^2/m^2", doc="k_du: forward drag |u|u coefficient"),
        "v_n_s2_m2": F("float", lo=0.0, hi=10.0, unit="N s^2/m^2", doc="k_dv: lateral drag |v|v coefficient"),
        "heave_damping_n_s_m": F("float", lo=0.0, hi=100.0, unit="N s/m", doc="k_zdot: vertical damping"),
    },
    "rotor": {
        "governed_rpm": F("float", lo=100.0, hi=20000.0, unit="rpm", doc="head speed the governor holds"),
        "radius_m": F("float", lo=0.05, hi=5.0, unit="m", doc="main rotor radius (crash detection)"),
        "hub_height_m": F("float", lo=0.0, hi=2.0, unit="m", doc="rotor plane above the CG along -body z (crash detection)"),
    },
    "attitude_response": {
        "gain_per_s": F("float", lo=0.1, hi=100.0, unit="1/s", doc="pitch-rate demand per radian of attitude error"),
        "rate_lag_s": F("float", lo=0.001, hi=1.0, unit="s", doc="first-order lag from rate demand to body rate"),
        "pitch_rate_max_rad_s": F("float", lo=0.1, hi=20.0, unit="rad/s", doc="pitch-rate authority"),
        "delay_s": F("float", lo=0.0, hi=0.5, unit="s",
                     doc="from a command leaving the ground station to the measured response starting "
                         "(link, servo transport, mocap latency)"),
        "thrust_delay_s": F("float", lo=0.0, hi=0.5, unit="s",
                            doc="from a thrust command to the thrust, as the ground station's estimate sees it "
                                "(link, collective servo, the velocity estimate's lag)"),
        "drag_per_s": F("float", lo=0.0, hi=10.0, unit="1/s", doc="linear drag the flare planner assumes"),
        "rate_ff_gain": F("float", lo=0.0, hi=5.0,
                          doc="body-rate demand per rad/s of the shaped attitude target's rate (the rate feedforward)"),
    },
    "autopilot_params": F("params", doc="parameters set on the autopilot and verified before arming ({} for none)"),
    "autopilot_bits": F("bits",
                        doc="bits that must be set in a bitmask parameter, the others kept: read, OR-ed in, "
                            "written and read back before arming"),
    "autopilot_checks": F("checks",
                          doc="parameters read before arming and required in range, never written: "
                              "{NAME: {min, max, also: [values], why}}"),
})


ELSEWHERE = MappingProxyType({k: "is a world key: the simulated helicopter's truth goes in a world file for the SITL "
                                 "(worlds/*.yaml); a vehicle file is the operator's description"
                              for k in sorted(WORLD_KEYS - VEHICLE_KEYS)})


@dataclass(frozen=True, slots=True)
class Vehicle:
    file: str
    name: str
    mass_kg: float
    skid_depth_m: float
    skid_half_length_m: float
    tail_length_m: float
    rotor_radius_m: float
    hub_height_m: float
    collective_zero_thrust: float
    thrust_per_collective_n: float
    drag_u_n_s2_m2: float
    drag_v_n_s2_m2: float
    heave_damping_n_s_m: float
    governed_rpm: float
    attitude_gain_per_s: float
    rate_lag_s: float
    pitch_rate_max_rad_s: float
    drag_per_s: float
    response_delay_s: float
    thrust_delay_s: float
    rate_ff_gain: float
    autopilot_params: Mapping[str, float]
    autopilot_bits: Mapping[str, int]
    autopilot_checks: Mapping[str, ParamCheck]

    @property
    def thrust_max_n(self) -> float:
        return self.thrust_per_collective_n * (1.0 - self.collective_zero_thrust)


def load_vehicle(path: str | Path) -> Vehicle:
    file = str(path)
    _, raw = load_yaml(path, "vehicle file")
    d = check_section(file, "", SCHEMA, raw, elsewhere=ELSEWHERE)
    c, dr, ar = d["collective"], d["drag"], d["attitude_response"]
    v = Vehicle(file=file, name=d["name"], mass_kg=d["mass_kg"], skid_depth_m=d["skid_depth_m"],
                skid_half_length_m=d["skid_half_length_m"], tail_length_m=d["tail_length_m"], rotor_radius_m=d["rotor"]["radius_m"],
                hub_height_m=d["rotor"]["hub_height_m"],
                collective_zero_thrust=c["zero_thrust"], thrust_per_collective_n=c["thrust_per_unit_n"],
                drag_u_n_s2_m2=dr["u_n_s2_m2"], drag_v_n_s2_m2=dr["v_n_s2_m2"],
                heave_damping_n_s_m=dr["heave_damping_n_s_m"], governed_rpm=d["rotor"]["governed_rpm"],
                attitude_gain_per_s=ar["gain_per_s"], rate_lag_s=ar["rate_lag_s"],
                pitch_rate_max_rad_s=ar["pitch_rate_max_rad_s"], drag_per_s=ar["drag_per_s"],
                response_delay_s=ar["delay_s"], thrust_delay_s=ar["thrust_delay_s"], rate_ff_gain=ar["rate_ff_gain"],
                autopilot_params=d["autopilot_params"], autopilot_bits=d["autopilot_bits"],
                autopilot_checks=d["autopilot_checks"])
    both = sorted(set(v.autopilot_params) & set(v.autopilot_bits))
    if both:
        raise FileError(file, f"autopilot_bits.{both[0]}",
                        "is also in autopilot_params: give a parameter either an absolute value or required bits")
    written = sorted((set(v.autopilot_params) | set(v.autopilot_bits)) & set(v.autopilot_checks))
    if written:
        raise FileError(file, f"autopilot_checks.{written[0]}",
                        "is also written (autopilot_params or autopilot_bits): a checked parameter is only read")
    if v.thrust_max_n < 1.05 * v.mass_kg * GRAVITY_M_S2:
        raise FileError(file, "collective.thrust_per_unit_n",
                        f"full collective gives {v.thrust_max_n:.1f} N, less than the weight; the vehicle cannot hover")
    return v
