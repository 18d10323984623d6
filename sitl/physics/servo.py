"""Actuators between the autopilot's outputs and the rotor: a transport delay and a servo.

The swashplate servos (collective, roll and pitch cyclic) are a pure delay followed by a
second-order servo, x'' = wn^2 (u - x) - 2 zeta wn x' (the X-Cell simulator's servo model,
autopilot.sourceforge ``Heli.cpp``); the tail servo is a delay followed by a first-order lag
(``TailServo``). ArduPilot's own heli SITL has the delay alone (``libraries/SITL/SIM_Helicopter.cpp``,
50 ms). Constants and sources: docs/model.md, "Actuators".

Per step, pure Python on floats: the delay is a ring buffer of fixed length, no allocation,
no SciPy. A zero delay, a zero ``wn`` or a zero time constant switches that part off.
"""
from __future__ import annotations

from sitl.physics.airframe import HeliParams
from sitl.physics.rotor import RotorControls


class DelayLine:
    """A pure transport delay of ``n`` steps (n = round(delay / dt)); ``n = 0`` passes through."""

    __slots__ = ("_buf", "_i")

    def __init__(self, delay_s: float, dt_s: float, initial: float = 0.0):
        n = max(0, int(round(delay_s / dt_s)))
        self._buf = [initial] * n
        self._i = 0

    def push(self, x: float) -> float:
        """Put ``x`` in, return the value put in ``n`` steps ago."""
        buf = self._buf
        if not buf:
            return x
        out = buf[self._i]
        buf[self._i] = x
        self._i = (self._i + 1) % len(buf)
        return out


class SecondOrderServo:
    """x'' = wn^2 (u - x) - 2 zeta wn x', semi-implicit Euler (velocity first); wn = 0: x = u."""

    __slots__ = ("x", "v", "_wn2", "_2zwn", "_dt")

    def __init__(self, wn_rad_s: float, zeta: float, dt_s: float, initial: float = 0.0):
        self.x, self.v = initial, 0.0
        self._wn2, self._2zwn, self._dt = wn_rad_s * wn_rad_s, 2.0 * zeta * wn_rad_s, dt_s

    def step(self, u: float) -> float:
        if self._wn2 == 0.0:
            self.x = u
            return u
        self.v += (self._wn2 * (u - self.x) - self._2zwn * self.v) * self._dt
        self.x += self.v * self._dt
        return self.x


class Swashplate:
    """The three swashplate channels of ``RotorControls`` (collective, roll, pitch) through
    delay and servo; rudder (a rate demand to the onboard gyro), throttle and a direct tail
    pitch pass through (the tail servo is ``TailServo``, on the thrust)."""

    __slots__ = ("_d", "_s")

    def __init__(self, p: HeliParams, dt_s: float, collective0: float = 0.0):
        init = (collective0, 0.0, 0.0)
        self._d = tuple(DelayLine(p.servo_delay_s, dt_s, x) for x in init)
        self._s = tuple(SecondOrderServo(p.servo_wn_rad_s, p.servo_zeta, dt_s, x) for x in init)

    def step(self, u: RotorControls) -> RotorControls:
        (dc, dr, dp), (sc, sr, sp) = self._d, self._s
        return RotorControls(sc.step(dc.push(u.collective)), sr.step(dr.push(u.roll_cyclic)),
                             sp.step(dp.push(u.pitch_cyclic)), u.rudder, u.throttle, u.tail_pitch)


class TailServo:
    """Tail-rotor thrust demand (the gyro's output, N) to thrust: delay, then a first-order lag
    standing for the tail servo's slew and the tail rotor's thrust build-up."""

    __slots__ = ("_d", "y", "_a")

    def __init__(self, p: HeliParams, dt_s: float):
        self._d = DelayLine(p.tail_servo_delay_s, dt_s)
        self.y = 0.0
        tau = p.tail_servo_time_constant_s
        self._a = 1.0 if tau <= 0.0 else dt_s / (tau + dt_s)     # implicit Euler

    def __call__(self, demand_n: float) -> float:
        self.y += self._a * (self._d.push(demand_n) - self.y)
        return self.y
