"""sitl/physics/servo.py: the actuators between the autopilot and the rotor."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sitl.physics.airframe import HeliParams
from sitl.physics.rotor import RotorControls
from sitl.physics.servo import DelayLine, SecondOrderServo, Swashplate, TailServo

P = HeliParams()
DT = 0.001


def test_delay_line_is_a_pure_delay_of_n_steps():
    d = DelayLine(0.010, DT)
    out = [d.push(float(i)) for i in range(30)]
    assert out[:10] == [0.0] * 10 and out[10:] == [float(i) for i in range(20)]
    assert DelayLine(0.0, DT).push(3.5) == 3.5          # zero delay: off


def test_second_order_servo_step_matches_the_analytic_response():
    wn, z = P.servo_wn_rad_s, P.servo_zeta
    s = SecondOrderServo(wn, z, DT / 10)
    wd = wn * math.sqrt(1 - z * z)
    for k in range(1, 2001):
        x = s.step(1.0)
        if k % 250 == 0:
            t = k * DT / 10
            exact = 1 - math.exp(-z * wn * t) * (math.cos(wd * t) + z / math.sqrt(1 - z * z) * math.sin(wd * t))
            assert x == pytest.approx(exact, abs=2e-3)
    assert SecondOrderServo(0.0, z, DT).step(0.7) == 0.7  # wn = 0: off


def test_swashplate_delays_the_three_swash_channels_and_passes_rudder():
    sw = Swashplate(P, DT, collective0=0.2)
    u = RotorControls(collective=0.6, roll_cyclic=0.5, pitch_cyclic=-0.5, rudder=0.3, throttle=0.9)
    outs = [sw.step(u) for _ in range(600)]
    n = int(round(P.servo_delay_s / DT))
    assert all(o.collective == 0.2 and o.roll_cyclic == 0.0 for o in outs[:n])   # dead time
    assert outs[n + 1].collective > 0.2
    assert all(o.rudder == 0.3 and o.throttle == 0.9 for o in outs)
    assert outs[-1].collective == pytest.approx(0.6, abs=1e-3)
    assert outs[-1].pitch_cyclic == pytest.approx(-0.5, abs=1e-3)
    # effective lag: delay plus the servo's 2 zeta / wn, inside the 20-50 ms the issue asks for
    eff = P.servo_delay_s + 2 * P.servo_zeta / P.servo_wn_rad_s
    assert 0.020 <= eff <= 0.050
    resp = np.array([o.collective for o in outs]) - 0.2
    centroid = float(np.sum((0.4 - resp) * DT)) / 0.4   # mean dead time of the step response
    assert centroid == pytest.approx(eff, abs=0.002)
    off = Swashplate(replace(P, servo_delay_s=0.0, servo_wn_rad_s=0.0), DT)
    assert off.step(u).collective == 0.6


def test_tail_servo_is_a_delay_and_a_first_order_lag():
    ts = TailServo(P, DT)
    n = int(round(P.tail_servo_delay_s / DT))
    out = [ts(1.0) for _ in range(n + int(round(P.tail_servo_time_constant_s / DT)))]
    assert all(x == 0.0 for x in out[:n])
    assert out[-1] == pytest.approx(1.0 - math.exp(-1.0), abs=0.02)
    assert TailServo(replace(P, tail_servo_delay_s=0.0, tail_servo_time_constant_s=0.0), DT)(2.0) == 2.0
