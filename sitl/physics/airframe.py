"""The true airframe of the simulated helicopter: the Robbe Eolo Pro by default.
Sources and reasoning for every default: docs/model.md.

Everything is SI and radians. A world file (``airframe:``) can override any field. The mass
properties and contact geometry go to JSBSim too: sitl/physics/fdm.py writes them into the
aircraft file it loads (the shipped sitl/physics/aircraft/eolo/eolo.xml holds the defaults;
``tests/test_model.py`` checks it against this file).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AIR_DENSITY_KG_M3 = 1.225


@dataclass(frozen=True, slots=True)
class HeliParams:
    mass_kg: float = 1.3                     # paper, all-up weight 1300 g
    inertia_kg_m2: tuple[float, float, float] = (0.0090, 0.0170, 0.0140)  # X-Cell scaled, docs/model.md
    rotor_radius_m: float = 0.435            # paper, 870 mm diameter
    tail_rotor_radius_m: float = 0.089       # paper, 178 mm diameter
    tail_arm_m: float = 0.47                 # CG to tail-rotor hub, estimate from the 725 mm length
    hub_height_m: float = 0.096              # CG to rotor hub, estimate from the 256 mm height
    headspeed_rad_s: float = 2600.0 * 2.0 * math.pi / 60.0  # governed, estimate (450-class electric)
    thrust_to_weight: float = 2.2            # issue spec; Gavrilets: 2-3 for aerobatic minis
    blade_pitch_min_rad: float = math.radians(-3.0)   # collective range, estimate
    blade_pitch_max_rad: float = math.radians(12.0)
    heave_damping_per_s: float = 0.6         # -Zw, Blade 360 ID (ArduPilot SIM_Helicopter): 0.591
    flap_time_constant_s: float = 0.05       # blade flap lag (the bar is its own state), docs/model.md
    cyclic_max_flap_rad: float = math.radians(12.0)   # TPP tilt at full cyclic, estimate
    pitch_flap_moment_per_s2: float = 600.0  # Ma1s, ArduPilot conventional heli SITL: 617.5
    speed_flap_rad_per_m_s: float = 0.0035   # flap-back, Blade 360 Mu/Ma1s = 2.75/796.7
    figure_of_merit: float = 0.55            # small rotors, REFERENCES derived figure
    profile_power_w: float = 15.0            # estimate, docs/model.md
    tail_thrust_max_n: float = 3.0           # estimate, about 5x the hover anti-torque need
    yaw_rate_max_rad_s: float = 4.0          # gyro full-stick rate, estimate (~230 deg/s)
    gyro_kp_n_per_rad_s: float = 1.5         # heading-hold gyro PI, estimate
    gyro_ki_n_per_rad: float = 6.0
    drag_area_frd_m2: tuple[float, float, float] = (0.02, 0.06, 0.08)  # flat-plate estimates
    runup_time_s: float = 3.0                # ArduPilot H_RSC_RUNUP_TIME-like, estimate
    spooldown_time_s: float = 2.0
    skid_half_length_m: float = 0.15         # skid ends ahead of / behind the CG (0.30 m skids)
    skid_half_track_m: float = 0.09          # 0.18 m track
    skid_depth_m: float = 0.16               # skid plane below the CG
    tail_length_m: float = 0.55              # CG to the tail tip (structure point)
    contact_spring_n_m: float = 1500.0       # skid contact, floor (JSBSim) and pad (pad.py): stiffness per point
    contact_damping_n_s_m: float = 40.0      # and damping per point (one set for both, docs/model.md)
    static_friction: float = 0.8
    dynamic_friction: float = 0.5
    # Actuators, the Bell-Hillier bar, ground effect, CG (docs/model.md, "Actuators" and on).
    # A zero value switches each effect off.
    servo_delay_s: float = 0.010             # half a 20 ms servo frame (analog servos, ~50 updates/s)
    servo_wn_rad_s: float = 38.2             # X-Cell simulator servos (autopilot.sourceforge Heli.cpp)
    servo_zeta: float = 0.51                 # same source
    tail_servo_delay_s: float = 0.010        # the same frame
    tail_servo_time_constant_s: float = 0.02 # tail servo 0.12 s/60 deg over a 10 deg pitch step, estimate
    flybar_time_constant_s: float = 0.21     # X-Cell bar 0.36 s at 1500 rpm, scaled by headspeed (16/(gamma Omega))
    flybar_mixing: float = 0.086             # Hiller share: quasi-steady TPP lag 0.068 s (ArduPilot SIM_Helicopter)
    ground_effect_gain: float = 1.0          # 1: Cheeseman-Bennett in full; 0: off
    cg_offset_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # CG relative to the shaft/skid datum

    @property
    def governed_rpm(self) -> float:
        return self.headspeed_rad_s * 60.0 / (2.0 * math.pi)

    @property
    def disk_area_m2(self) -> float:
        return math.pi * self.rotor_radius_m ** 2

    @property
    def thrust_max_n(self) -> float:
        return self.thrust_to_weight * self.mass_kg * 9.80665

    @property
    def roll_flap_moment_per_s2(self) -> float:
        """Lb1s: the same hub moment per radian of flap, divided by the roll inertia."""
        return self.pitch_flap_moment_per_s2 * self.inertia_kg_m2[1] / self.inertia_kg_m2[0]

    def collective_for_thrust(self, thrust_n: float) -> float:
        """Collective in [0, 1] that gives ``thrust_n`` in hover at full headspeed (still air)."""
        pitch = thrust_n / self.thrust_max_n * self.blade_pitch_max_rad
        return (pitch - self.blade_pitch_min_rad) / (self.blade_pitch_max_rad - self.blade_pitch_min_rad)

    @property
    def hover_collective(self) -> float:
        """Trim collective in hover, the number docs/model.md predicts (about 0.564)."""
        return self.collective_for_thrust(self.mass_kg * 9.80665)

    @property
    def hub_frd_m(self) -> np.ndarray:
        """The rotor hub from the CG (FRD): on the shaft, ``hub_height_m`` above the datum."""
        return np.array([0.0, 0.0, -self.hub_height_m]) - np.asarray(self.cg_offset_frd_m, dtype=float)

    def structure_points_frd_m(self) -> dict[str, np.ndarray]:
        """Named body points used by the contact models (FRD, metres from the CG). They are
        placed on the shaft/skid datum; a CG offset moves every one of them by -offset."""
        points = self._datum_points_frd_m()
        c = np.asarray(self.cg_offset_frd_m, dtype=float)
        return {k: v - c for k, v in points.items()}

    def _datum_points_frd_m(self) -> dict[str, np.ndarray]:
        h, r = self.hub_height_m, self.rotor_radius_m
        sx, sy, sz = self.skid_half_length_m, self.skid_half_track_m, self.skid_depth_m
        return {
            "SKID_LF": np.array([sx, -sy, sz]),
            "SKID_RF": np.array([sx, sy, sz]),
            "SKID_LA": np.array([-sx, -sy, sz]),
            "SKID_RA": np.array([-sx, sy, sz]),
            "ROTOR_HEAD": np.array([0.0, 0.0, -h]),
            "ROTOR_FWD": np.array([r, 0.0, -h]),
            "ROTOR_AFT": np.array([-r, 0.0, -h]),
            "ROTOR_LEFT": np.array([0.0, -r, -h]),
            "ROTOR_RIGHT": np.array([0.0, r, -h]),
            "TAIL": np.array([-self.tail_length_m, 0.0, 0.0]),
        }


SKIDS = ("SKID_LF", "SKID_RF", "SKID_LA", "SKID_RA")
