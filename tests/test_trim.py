"""The hover trim error and the flare's correction for it (gcs.estimation.trim, issue 11)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation
from gcs.control.cascade import ControlState
from gcs.control.guidance import Flare, guide
from gcs.estimation.estimator import PoseSample, estimate_step
from gcs.estimation.trim import TRIM_MIN_SAMPLES, Trim, trim_offset, trim_update

from conftest import config_for

_, MODEL, GAINS = config_for("slope60")


def hover_trim(err_per_n: tuple[float, float], seed: int = 0, n: int = 300, noise_rad: float = math.radians(0.3)):
    """A hover hold at thrusts around the weight, measured attitude short of the command by
    ``err_per_n`` x thrust plus mocap noise."""
    rng = np.random.default_rng(seed)
    trim = Trim()
    for _ in range(n):
        thrust = 12.75 + rng.normal(0.0, 0.5)
        cmd = rng.normal(0.0, 0.01, 2)
        meas = cmd - np.asarray(err_per_n) * thrust + rng.normal(0.0, noise_rad, 2)
        trim = trim_update(trim, cmd[0], cmd[1], meas[0], meas[1], thrust, 0.05)
    return trim


def test_the_error_per_newton_is_recovered_from_a_noisy_hover():
    k = (math.radians(0.4) / 12.75, math.radians(-1.5) / 12.75)     # the lab's CG offsets give up to 1.8 deg
    trim = hover_trim(k)
    assert trim.per_newton == pytest.approx(k, abs=math.radians(0.05) / 12.75)
    # at twice the hover thrust, twice the hover's error is corrected
    assert trim_offset(trim, 25.5) == pytest.approx(2 * np.array(k) * 12.75, abs=math.radians(0.1))


def test_nothing_is_corrected_before_a_second_of_hover_or_when_moving():
    k = (0.0, math.radians(-1.5) / 12.75)
    assert trim_offset(hover_trim(k, n=TRIM_MIN_SAMPLES - 1), 20.0) == pytest.approx([0.0, 0.0])
    moving = Trim()
    for _ in range(300):
        moving = trim_update(moving, 0.0, 0.0, 0.0, 0.05, 12.75, 1.0)     # flying at 1 m/s: not a hover sample
    assert moving.n == 0
    assert trim_offset(None, 20.0) == pytest.approx([0.0, 0.0])


def test_the_flare_commands_past_its_pitch_by_the_error_its_thrust_causes():
    k = (math.radians(0.5) / 12.75, math.radians(-1.5) / 12.75)
    trim = hover_trim(k, noise_rad=0.0)
    rot = Rotation.from_euler("ZYX", [0.0, 0.3, 0.0])
    est = estimate_step(None, PoseSample("heli", 0.0, np.array([3.0, 0.0, -2.0]), q_wxyz_from_rotation(rot), 0.0))
    g = Flare(pitch_cmd_rad=0.8, yaw_rad=0.0, y_m=0.0, z_m=-2.0, thrust_n=25.5)
    plain, _ = guide(g, est, ControlState(), MODEL, GAINS, 0.01)
    trimmed, _ = guide(g, est, ControlState(), MODEL, GAINS, 0.01, trim)
    thrust = (trimmed.collective - MODEL.collective_zero_thrust) * MODEL.thrust_per_collective_n
    assert trimmed.pitch_rad - plain.pitch_rad == pytest.approx(k[1] * thrust, rel=1e-6)     # all of it: pitch is open loop
    assert trimmed.roll_rad - plain.roll_rad == pytest.approx(k[0] * (thrust - trim.hover_thrust_n), rel=1e-6)
    assert trimmed.collective == plain.collective
