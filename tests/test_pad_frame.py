"""gcs/estimation/pad_frame.py: the alignment the sequencer and the report read every tick."""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from gcs.estimation.pad_frame import alignment_rad, pad_normal


def test_alignment_is_the_angle_between_the_thrust_axis_and_the_pad_normal():
    """The body z axis as the rotation's third column equals SciPy's R e_z to the bit, and the
    angle is 0 square on the pad, the pitch difference when pitched about y alone."""
    rots = Rotation.random(500, random_state=3)
    for r in rots:
        assert np.array_equal(r.as_matrix()[:, 2], r.apply([0.0, 0.0, 1.0]))
    for pad_deg, body_deg in ((60.0, 60.0), (60.0, 45.0), (75.0, 80.0), (0.0, 10.0)):
        rot = Rotation.from_euler("y", math.radians(body_deg))
        got = alignment_rad(rot, pad_normal(math.radians(pad_deg)))
        assert math.isclose(got, math.radians(abs(pad_deg - body_deg)), abs_tol=1e-9)
