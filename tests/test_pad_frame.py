"""gcs/estimation/pad_frame.py: the geometry the sequencer and the report read every tick, in
float arithmetic, against NumPy and SciPy's forms."""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from gcs.estimation.pad_frame import alignment_rad, along_plane, pad_normal


def test_alignment_is_the_angle_between_the_thrust_axis_and_the_pad_normal():
    """From the attitude's matrix: SciPy's R e_z against the normal, and the angle is 0 square
    on the pad, the pitch difference when pitched about y alone."""
    rng = np.random.default_rng(3)
    for r in Rotation.random(500, random_state=3):
        n = pad_normal(rng.uniform(0.0, math.pi / 2))
        want = math.acos(max(-1.0, min(1.0, float(-n @ r.apply([0.0, 0.0, 1.0])))))
        assert math.isclose(alignment_rad(r.as_matrix(), n), want, abs_tol=1e-12)
    for pad_deg, body_deg in ((60.0, 60.0), (60.0, 45.0), (75.0, 80.0), (0.0, 10.0)):
        rot = Rotation.from_euler("y", math.radians(body_deg))
        got = alignment_rad(rot.as_matrix(), pad_normal(math.radians(pad_deg)))
        assert math.isclose(got, math.radians(abs(pad_deg - body_deg)), abs_tol=1e-9)


def test_along_plane_is_the_norm_of_the_part_in_the_plane():
    rng = np.random.default_rng(4)
    for _ in range(500):
        v, n = rng.normal(0.0, 2.0, 3), pad_normal(rng.uniform(0.0, math.pi / 2))
        assert math.isclose(along_plane(v, n), float(np.linalg.norm(v - (v @ n) * n)), rel_tol=1e-12, abs_tol=1e-15)
    n = pad_normal(math.radians(60.0))
    assert along_plane(3.0 * n, n) < 1e-15                  # along the normal: nothing in the plane
    t_up = np.array([math.cos(math.radians(60.0)), 0.0, -math.sin(math.radians(60.0))])
    assert math.isclose(along_plane(2.0 * t_up + 5.0 * n, n), 2.0)
