"""The ground station's configuration, built once from the mission: what every layer below is handed."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from contract.frames import GRAVITY_M_S2
from contract.schema import ParamCheck
from gcs.control.cascade import Gains, VehicleModel
from gcs.control.corridor import Corridor
from gcs.control.excitation import schedule as excite_schedule
from gcs.control.probe import ProbeParams
from gcs.control.flare import FlareModel
from gcs.estimation.approach_frame import ApproachFrame
from gcs.estimation.extnav import ExtNavConfig
from gcs.estimation.impact import ImpactConfig
from gcs.control.shaping import AttitudeShaping
from gcs.mission.missionfile import SURVEY_TOL_DEG, SURVEY_TOL_M, Mission, excite_params, vec
from gcs.mission.sequencer import SequencerConfig
from gcs.mission.vehiclefile import Vehicle

LINK_STALE_S = 0.3            # no vehicle telemetry for this long: do not start or continue a landing


@dataclass(frozen=True, slots=True)
class StationConfig:
    mission_name: str
    mission_text: str                  # the file as flown (written to the log)
    seq: SequencerConfig               # in the approach frame
    frame: ApproachFrame               # the approach frame: the runner turns mocap in and commands out
    model: VehicleModel
    gains: Gains
    vehicle_params: Mapping[str, float]   # set on the vehicle and verified before arming
    vehicle_bits: Mapping[str, int]       # bits set (others kept) in these bitmask parameters before arming
    vehicle_checks: Mapping[str, ParamCheck]   # read before arming, required in range, never written
    impact: ImpactConfig                  # the crash detector's geometry: the vehicle file's and the pad's
    governed_rpm: float
    link_stale_s: float
    mocap_timeout_s: float
    mocap_min_rate_hz: float
    battery_reserve_v: float
    extnav: ExtNavConfig = ExtNavConfig()   # the pose forwarded to the autopilot's estimator


def planner_shaping(known_params: Mapping[str, float]) -> AttitudeShaping:
    """The vehicle's attitude shaping as the flare planner assumes it: ArduPilot's defaults
    (AttitudeShaping()), overlaid by the ATC_* values the ground station sets on the vehicle
    itself (the vehicle file's autopilot_params). Values read back from the vehicle go through
    the same AttitudeShaping.from_params."""
    return AttitudeShaping.from_params(known_params)


def flare_model(v: Vehicle, pitch_filter_tau_s: float) -> FlareModel:
    """The flare planner's model of vehicle ``v`` (its file's constants and the shaping its
    parameters give), with the mission's pitch filter: the one place the vehicle file becomes a
    FlareModel (the flare, gcs identify and tools/identify_attitude.py start from it)."""
    return FlareModel(v.mass_kg, v.thrust_max_n, pitch_filter_tau_s, v.attitude_gain_per_s, v.rate_lag_s,
                      v.pitch_rate_max_rad_s, v.drag_per_s, shaping=planner_shaping(v.autopilot_params),
                      delay_s=v.response_delay_s, thrust_delay_s=v.thrust_delay_s, rate_ff_gain=v.rate_ff_gain,
                      rotor_radius_m=v.rotor_radius_m, hub_height_m=v.hub_height_m,
                      skid_half_length_m=v.skid_half_length_m)


def build_config(mission: Mission) -> StationConfig:
    v, g, lim = mission.vehicle, mission.section("gains"), mission.section("limits")
    model = VehicleModel(v.mass_kg, v.collective_zero_thrust, v.thrust_per_collective_n,
                         v.drag_u_n_s2_m2, v.drag_v_n_s2_m2, v.heave_damping_n_s_m)
    gains = Gains(g["lambda_p"], g["lambda_z"], g["v_max_m_s"], g["vz_max_m_s"], g["lambda_u"], g["lambda_v"],
                  g["ki_u"], g["ki_v"], g["lambda_vz"], g["ki_vz"], math.radians(lim["tilt_max_deg"]),
                  lim["integrator_max_m_s"])
    hv, c, ap, fl, ab = (mission.section(k) for k in ("hover", "corridor", "approach", "flare", "abort"))
    pad = mission.section("pad")
    # the sequencer and everything below it fly in the approach frame (gcs.estimation.approach_frame):
    # the mission's lab positions and headings are turned into it here, once
    frame = mission.frame
    hover = frame.vec_in(vec(hv["position_ned_m"]))
    hover_yaw = frame.yaw_in(mission.hover_yaw_rad)
    cfg = SequencerConfig(
        hover_pos_ned_m=hover, hover_yaw_rad=hover_yaw, hold_s=hv["hold_s"],
        tolerance_m=hv["tolerance_m"],
        recover_pos_ned_m=(frame.vec_in(vec(ab["recover_position_ned_m"])) if ab["recover_position_ned_m"] is not None
                           else hover),
        corridor=Corridor(c["x_min_m"], c["x_max_m"], c["half_width_start_m"], c["half_width_end_m"], c["ceiling_m"]),
        pad_nominal_center_ned_m=None if pad is None else frame.vec_in(vec(pad["center_ned_m"])),
        pad_nominal_pitch_rad=None if pad is None else math.radians(pad["pitch_deg"]),
        pad_half_size_m=0.6 if pad is None else 0.5 * pad["size_m"],
        approach_speed_m_s=ap["speed_m_s"], x_switch_m=ap["x_switch_m"],
        closed_loop_flare=fl["mode"] == "closed_loop", flare_tau_s=fl["pitch_time_constant_s"],
        flare_max_s=fl["max_duration_s"],
        flare_model=flare_model(v, fl["pitch_time_constant_s"]),
        skid_depth_m=v.skid_depth_m, zero_thrust_collective=v.collective_zero_thrust,
        takeoff_timeout_s=lim["takeoff_timeout_s"],
        preflight_timeout_s=lim["preflight_timeout_s"],
        hover_collective=model.collective_from_thrust(v.mass_kg * GRAVITY_M_S2),
        glide_rad=None if ap["glide_deg"] is None else math.radians(ap["glide_deg"]),
        survey_tolerance_m=SURVEY_TOL_M if pad is None else pad["survey_tolerance_m"],
        survey_tolerance_rad=math.radians(SURVEY_TOL_DEG if pad is None else pad["survey_tolerance_deg"]),
        probe=(ProbeParams(math.radians(fl["probe_step_deg"]), fl["probe_step_s"]) if fl["probe_step_deg"] > 0.0
               else None),
        excitation=() if not mission.has_excite else excite_schedule(
            hover, hover_yaw, excite_params(mission.section("excite"))),
    )
    return StationConfig(mission_name=mission.name, mission_text=mission.raw_text, seq=cfg, frame=frame,
                         model=model, gains=gains,
                         vehicle_params=v.autopilot_params,
                         vehicle_bits=v.autopilot_bits, vehicle_checks=v.autopilot_checks,
                         impact=ImpactConfig.for_vehicle(v, 0.0 if pad is None else pad["size_m"]),
                         governed_rpm=v.governed_rpm, link_stale_s=LINK_STALE_S,
                         mocap_timeout_s=lim["mocap_timeout_s"], mocap_min_rate_hz=lim["mocap_min_rate_hz"],
                         battery_reserve_v=lim["battery_reserve_v"], extnav=extnav_config(mission.section("extnav")))


def extnav_config(x) -> ExtNavConfig:
    """The mission's ``extnav`` section in SI."""
    return ExtNavConfig(enabled=x["enabled"], rate_hz=x["rate_hz"], position_sigma_m=x["position_sigma_m"],
                        attitude_sigma_rad=math.radians(x["attitude_sigma_deg"]), origin_lat_deg=x["origin_lat_deg"],
                        origin_lon_deg=x["origin_lon_deg"], origin_alt_m=x["origin_alt_m"])
