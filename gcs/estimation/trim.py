"""The vehicle's attitude trim error, measured in the hover hold. Pure.

A vehicle whose onboard attitude loop has no integrator (the paper's proportional law, the
SITL's default) flies a steady attitude error wherever a steady moment acts on it: a CG ahead
of or beside the rotor shaft makes a moment proportional to the thrust. In the hover hold the
ground station sees that error from its own data: the attitude it commands against the
attitude mocap measures, at a known thrust. In the flare the thrust swings from nothing to
twice the weight within half a second, so the error swings with it, and the body rates it
stirs up (1-2 rad/s in the lab campaign) count against the Velcro's 2.5 rad/s. The flare
therefore adds the error the current thrust will cause to its attitude command
(gcs.control.guidance, ``Flare``): ``trim_offset``.

Assumed, and stated: the error is caused by a moment proportional to the thrust (a CG offset;
the estimate is a thrust-weighted mean, so other steady moments that scale otherwise are
mis-scaled by the ratio of thrusts). An autopilot with a rate integrator (ArduPilot's
``ATC_RAT_x_I``) trims a steady moment out: the measured error is then about zero, and so
is the correction. A constant mocap attitude bias reads as a trim error; the lab's bias is in
position only (worlds/lab.yaml).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TRIM_MIN_SAMPLES = 100            # 1 s of the hover hold at 100 Hz before it is used
TRIM_MAX_SPEED_M_S = 0.2          # samples taken only when the vehicle is this slow
TRIM_MAX_RAD = 0.1                # a larger error is not a trim (5.7 deg): not corrected


@dataclass(frozen=True, slots=True)
class Trim:
    """Sums over the accepted hover samples: attitude error (command - measured, roll and
    pitch, rad) times thrust, and thrust squared, for the least-squares error per newton."""
    n: int = 0
    err_thrust: tuple[float, float] = (0.0, 0.0)
    thrust_sq: float = 0.0
    thrust_sum: float = 0.0

    @property
    def hover_thrust_n(self) -> float:
        """The mean thrust of the samples (0 without any)."""
        return self.thrust_sum / self.n if self.n else 0.0

    @property
    def per_newton(self) -> tuple[float, float]:
        """(roll, pitch) error per newton of thrust, rad/N; zero until enough samples."""
        if self.n < TRIM_MIN_SAMPLES or self.thrust_sq <= 0.0:
            return (0.0, 0.0)
        return (self.err_thrust[0] / self.thrust_sq, self.err_thrust[1] / self.thrust_sq)


def trim_update(trim: Trim, cmd_roll_rad: float, cmd_pitch_rad: float, roll_rad: float, pitch_rad: float,
                thrust_n: float, speed_m_s: float) -> Trim:
    """One hover sample: the last command against this tick's measured attitude."""
    er, ep = cmd_roll_rad - roll_rad, cmd_pitch_rad - pitch_rad
    if speed_m_s > TRIM_MAX_SPEED_M_S or abs(er) > TRIM_MAX_RAD or abs(ep) > TRIM_MAX_RAD or thrust_n <= 0.0:
        return trim
    return Trim(trim.n + 1, (trim.err_thrust[0] + er * thrust_n, trim.err_thrust[1] + ep * thrust_n),
                trim.thrust_sq + thrust_n * thrust_n, trim.thrust_sum + thrust_n)


def trim_offset(trim: Trim | None, thrust_n: float) -> np.ndarray:
    """(roll, pitch) to add to an attitude command flown at ``thrust_n``, rad, so that the
    vehicle settles on the command and not short of it."""
    if trim is None:
        return np.zeros(2)
    kr, kp = trim.per_newton
    return np.clip(np.array([kr, kp]) * max(thrust_n, 0.0), -2.0 * TRIM_MAX_RAD, 2.0 * TRIM_MAX_RAD)
