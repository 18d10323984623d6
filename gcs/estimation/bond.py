"""Bond recognition: does the vehicle, seen by mocap alone, look stuck to the pad? Pure.

The Velcro either catches or it does not, and the vehicle does not say which. The sequencer
decides from the estimate: the CG on the touchdown plane, the thrust axis along the pad
normal, and no motion. The heights and angles come from gcs.estimation.pad_frame, computed
once per tick by the sequencer.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.estimation.estimator import Estimate

BOND_HEIGHT_M = 0.08                     # |CG height above the touchdown plane| below this
BOND_ALIGNMENT_RAD = math.radians(15.0)  # thrust axis within this of the pad normal
BOND_SPEED_M_S = 0.1                     # still: |velocity| below this
BOND_RATE_RAD_S = 0.3                    # and |body rates| below this


def looks_bonded(est: Estimate, height_m: float, alignment_rad: float) -> bool:
    """Still, on the pad surface, aligned. ``height_m`` is the CG's height above the touchdown
    plane and ``alignment_rad`` the body z axis against the pad normal (gcs.estimation.pad_frame)."""
    return (abs(height_m) < BOND_HEIGHT_M and alignment_rad < BOND_ALIGNMENT_RAD
            and float(np.linalg.norm(est.vel_ned_m_s)) < BOND_SPEED_M_S
            and float(np.linalg.norm(est.omega_frd_rad_s)) < BOND_RATE_RAD_S)
