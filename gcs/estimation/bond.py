"""Bond recognition: does the vehicle, seen by mocap, sit on the pad, and is it still? Pure.

The Velcro either catches or it does not, and the vehicle does not say which. The sequencer
decides with a pull-off test (gcs.mission.sequencer, ABORT): while a modest thrust pulls the
vehicle away from the pad, a bonded vehicle stays on the touchdown plane and still, a missed
one moves away. What this module judges, from the estimate: the CG on the touchdown plane
and the thrust axis along the pad normal (``on_pad``; heights and angles from
gcs.estimation.pad_frame, computed once per tick by the sequencer), no motion (``is_still``,
on the windowed fit of gcs.estimation.motion), and motion away from the pad
(``moving_away``).

Thresholds, from the fit's noise (gcs.estimation.motion: slope sigma = 2.0 x the mocap sigma
per second, per axis, over 0.3 s at 100 Hz). The norm of three axes stays under 4.6 sigma
with probability 0.9999 (chi-square, 3 degrees of freedom):

* speed: the stress world's position noise (2 mm, worlds/stress.yaml; the lab's 0.3-0.8 mm,
  worlds/lab.yaml) gives a slope sigma of 4 mm/s per axis, 18 mm/s for the norm at 0.9999;
  ``STILL_SPEED_M_S`` 0.05 m/s is 2.7 times that. A vehicle that follows the pull-off leaves
  at metres per second.
* rate: the stress world's attitude noise (0.5 deg; the lab's 0.1 deg) gives 0.018 rad/s per
  axis, 0.08 rad/s for the norm at 0.9999; ``STILL_RATE_RAD_S`` 0.15 rad/s is 1.8 times that.
* moving away: the speed along the pad's outward normal, one axis: 4 mm/s sigma under stress
  noise; ``AWAY_SPEED_M_S`` 0.15 m/s is 37 sigma, and a vehicle lifted by the pull-off
  (0.3 weights net, 3 m/s^2 on a flat pad) passes it 0.05 s after it starts to move.
* sliding: the speed in the pad's plane, on a shorter fit (``SLIDE_WINDOW_S`` 0.1 s, N = 11 at
  100 Hz: S_tt = 0.011 s^2, slope sigma 9.5 x the mocap sigma per second), because a vehicle
  that the Velcro did not take slides down a steep plate at g (sin a - mu cos a), 6 m/s^2 on
  60 deg, and is off its lower edge within half a second. Stress noise gives 19 mm/s per axis,
  82 mm/s for the norm of the two in-plane axes at 0.9999 (chi-square, 2 degrees of freedom);
  ``SLIDE_SPEED_M_S`` 0.3 m/s is 3.7 times that, and a 60 deg slide passes it 0.05 s after it
  starts.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.estimation.estimator import Estimate
from gcs.estimation.motion import Motion, fit_motion, motion
from gcs.estimation.pad_frame import along_plane

BOND_HEIGHT_M = 0.08                     # |CG height above the touchdown plane| below this
BOND_ALIGNMENT_RAD = math.radians(15.0)  # thrust axis within this of the pad normal
STILL_SPEED_M_S = 0.05                   # still: |fitted velocity| below this
STILL_RATE_RAD_S = 0.15                  # and |fitted body rates| below this
AWAY_SPEED_M_S = 0.15                    # fitted speed along the outward normal above this: moving away
SLIDE_WINDOW_S = 0.1                     # the sliding test's fit: over this window,
SLIDE_MIN_SAMPLES = 6                    # of at least these samples (fewer: no fit, a dropout)
SLIDE_MIN_SPAN_S = 0.06                  # spanning at least this
SLIDE_SPEED_M_S = 0.3                    # fitted speed in the pad's plane above this: sliding


def on_pad(height_m: float | None, alignment_rad: float | None, in_plane_m: float = 0.0,
           half_size_m: float = math.inf) -> bool:
    """The CG on the touchdown plane (``height_m`` above it), over the plate (``in_plane_m`` from
    the touchdown point, in the plane, within ``half_size_m``: the plane goes on beyond the
    plate, and a vehicle hovering level beside a shallow pad lies in it) and the body z axis
    along the pad normal (``alignment_rad``); False without a pad or an estimate."""
    return (height_m is not None and alignment_rad is not None and abs(height_m) < BOND_HEIGHT_M
            and alignment_rad < BOND_ALIGNMENT_RAD and in_plane_m <= half_size_m)


def is_still(m: Motion) -> bool:
    return m.speed_m_s < STILL_SPEED_M_S and m.rate_rad_s < STILL_RATE_RAD_S


def moving_away(m: Motion, normal_ned: np.ndarray) -> bool:
    """Moving along the pad's outward normal faster than ``AWAY_SPEED_M_S``."""
    return float(m.vel_ned_m_s @ np.asarray(normal_ned)) > AWAY_SPEED_M_S


def looks_bonded(est: Estimate, height_m: float, alignment_rad: float, in_plane_m: float = 0.0,
                 half_size_m: float = math.inf) -> bool:
    """Still, on the pad surface, aligned. ``height_m`` is the CG's height above the touchdown
    plane and ``alignment_rad`` the body z axis against the pad normal (gcs.estimation.pad_frame)."""
    return on_pad(height_m, alignment_rad, in_plane_m, half_size_m) and is_still(motion(est))


def sliding(est: Estimate, normal_ned: np.ndarray, skid_depth_m: float = 0.0) -> bool:
    """The skids moving in the pad's plane faster than ``SLIDE_SPEED_M_S`` on a
    ``SLIDE_WINDOW_S`` fit: on the pad, not held. The point judged is the skid plane's, below
    the CG (``skid_depth_m`` along body +z): a vehicle that touched short of aligned pivots
    onto the plate about its skid ends, which swings the CG across the plate at up to
    ``skid_depth_m`` times the pitch rate (0.5 m/s at 3 rad/s) while the skids, held, barely move
    along it. False when there are too few samples to fit (a dropout): the other tests and the
    phase limits still decide."""
    m = fit_motion(est, SLIDE_WINDOW_S, SLIDE_MIN_SAMPLES, SLIDE_MIN_SPAN_S)
    if m is None:
        return False
    n = np.asarray(normal_ned, float)
    w = m.omega_frd_rad_s
    r = est.dcm                         # + R (w x (0, 0, d)), the lever's third component 0
    l0, l1 = float(w[1]) * skid_depth_m, -float(w[0]) * skid_depth_m
    v = m.vel_ned_m_s + np.array([r[0, 0] * l0 + r[0, 1] * l1, r[1, 0] * l0 + r[1, 1] * l1, r[2, 0] * l0 + r[2, 1] * l1])
    return along_plane(v, n) > SLIDE_SPEED_M_S
