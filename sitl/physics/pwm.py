"""The servo rail as a real ArduPilot drives it: PWM pulse widths (µs) per output channel to
the airframe's ``RotorControls``. Pure; one small state (the last valid pulse of each channel).

The mapping is the one `sitl/ardupilot/eolo-json.parm` sets up on the ArduPilot side
(docs/real-lab.md, "The servo mapping"): a non-CCPM swashplate (``H_SW_TYPE`` 1, H1), so each
swash servo moves one axis and nothing has to be un-mixed:

========  ==================  ========================  =========================================
output    ``SERVOn_FUNCTION``  ArduPilot writes          the airframe's input
========  ==================  ========================  =========================================
1         33 (Motor1)         1500 + 450 roll_out       roll cyclic (roll_out -1..1 at H_CYC_MAX 4500)
2         34 (Motor2)         1500 + 450 pitch_out      pitch cyclic (> 1500: disc tilts nose-up)
3         35 (Motor3)         H_COL_MIN..H_COL_MAX      collective 0..1 over 1000..2000 µs
4         36 (Motor4)         1500 + 500 yaw_out        tail-rotor pitch -1..1 (> 1500: nose right)
8         31 (HeliRSC)        1000 + 1000 throttle      governor throttle: full headspeed at the
                                                        setpoint pulse (H_RSC_SETPOINT 70: 1700 µs)
========  ==================  ========================  =========================================

(``AP_MotorsHeli_Swash``: in H1 servo 1 has the roll factor 0.45 and servo 2 the pitch factor
0.45, both offset by 0.5 and rescaled to -1..1, then written as 1500 + 500 x; servo 3 is the
collective alone. ``AP_MotorsHeli_Single::move_yaw`` writes the tail as an angle of +-4500 on a
1000..2000 µs servo, and the RSC writes its output 0..1 over the servo's range.)

A pulse outside 800..2200 µs is no pulse (ArduPilot sends 0 on an output it does not drive):
a swash or tail servo holds where it was, as digital servos do; the governor reads it as
throttle off. The rotor runs (``rotor_running``) while the RSC pulse is above
``rsc_run_min_us``, an ESC's arming threshold.
"""
from __future__ import annotations

from dataclasses import dataclass

from sitl.physics.rotor import RotorControls

PULSE_MIN_US = 800      # outside this band a channel carries no pulse
PULSE_MAX_US = 2200


@dataclass(frozen=True, slots=True)
class ServoMap:
    """Which output channel (1-based, as ``SERVOn``) drives what, and the pulse scales (µs)."""
    roll_ch: int = 1
    pitch_ch: int = 2
    collective_ch: int = 3
    tail_ch: int = 4
    rsc_ch: int = 8
    cyclic_full_us: float = 450.0      # pulse offset from 1500 for full cyclic (H1 at H_CYC_MAX 4500)
    tail_full_us: float = 500.0        # pulse offset from 1500 for full tail pitch
    rsc_governed_us: float = 1700.0    # the RSC pulse that asks the governor for full headspeed
    rsc_run_min_us: float = 1050.0     # the ESC runs above this pulse
    tail_gyro: bool = False            # True: the tail channel is a rate demand to an onboard gyro
                                       # (H_TAIL_TYPE 1, servo with external gyro)

    @property
    def channels(self) -> tuple[int, ...]:
        return (self.roll_ch, self.pitch_ch, self.collective_ch, self.tail_ch, self.rsc_ch)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class ServoRail:
    """PWM frames in, ``(RotorControls, rotor_running)`` out. The swash servos start level at
    the zero-thrust collective ``collective0`` (the vehicle on the ground at idle)."""

    __slots__ = ("map", "_roll", "_pitch", "_coll", "_tail")

    def __init__(self, servo_map: ServoMap = ServoMap(), collective0: float = 0.0):
        self.map = servo_map
        self._roll = self._pitch = self._tail = 0.0
        self._coll = collective0

    def controls(self, pwm_us) -> tuple[RotorControls, bool]:
        """``pwm_us``: the frame's pulse widths, channel 1 first (16 or 32 of them)."""
        m = self.map

        def pulse(ch: int) -> float | None:
            if ch > len(pwm_us):
                return None
            v = float(pwm_us[ch - 1])
            return v if PULSE_MIN_US <= v <= PULSE_MAX_US else None

        v = pulse(m.roll_ch)
        if v is not None:
            self._roll = _clip((v - 1500.0) / m.cyclic_full_us, -1.0, 1.0)
        v = pulse(m.pitch_ch)
        if v is not None:
            self._pitch = _clip((v - 1500.0) / m.cyclic_full_us, -1.0, 1.0)
        v = pulse(m.collective_ch)
        if v is not None:
            self._coll = _clip((v - 1000.0) / 1000.0, 0.0, 1.0)
        v = pulse(m.tail_ch)
        if v is not None:
            self._tail = _clip((v - 1500.0) / m.tail_full_us, -1.0, 1.0)
        rsc = pulse(m.rsc_ch)
        running = rsc is not None and rsc > m.rsc_run_min_us
        throttle = _clip((rsc - 1000.0) / (m.rsc_governed_us - 1000.0), 0.0, 1.0) if running else 0.0
        if m.tail_gyro:
            return RotorControls(self._coll, self._roll, self._pitch, rudder=self._tail, throttle=throttle), running
        return RotorControls(self._coll, self._roll, self._pitch, throttle=throttle, tail_pitch=self._tail), running
