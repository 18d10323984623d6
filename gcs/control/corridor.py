"""The flight corridor (paper: 6 m deep, 1 m wide at inception, > 3 m wide near the pad, ~3 m high)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Corridor:
    x_min_m: float
    x_max_m: float
    half_width_start_m: float
    half_width_end_m: float
    ceiling_m: float

    def half_width_m(self, x_m: float) -> float:
        f = min(1.0, max(0.0, (x_m - self.x_min_m) / (self.x_max_m - self.x_min_m)))
        return self.half_width_start_m + f * (self.half_width_end_m - self.half_width_start_m)

    def margin_m(self, pos_ned_m: np.ndarray, ends: bool = True) -> float:
        """Distance to the nearest corridor wall, end or ceiling; negative outside.
        ``ends=False`` ignores the two ends (the approach heads for the far end on purpose)."""
        x, y, z = float(pos_ned_m[0]), float(pos_ned_m[1]), float(pos_ned_m[2])
        side = min(self.half_width_m(x) - abs(y), self.ceiling_m + z)
        return min(side, x - self.x_min_m, self.x_max_m - x) if ends else side
