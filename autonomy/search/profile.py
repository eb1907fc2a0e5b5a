"""Vertical profiles: binning a yo-yo's readings by depth to find the plume height (Alg. 1).

"The height of the detected feature, p_h, is determined by binning the data from the vertical
profile at a 10 m resolution and selecting the bin with the largest average value."
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Profile:
    """The readings of one vertical profile: depth (m, down), value, and where (x, y m)."""

    depths: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    xs: list[float] = field(default_factory=list)
    ys: list[float] = field(default_factory=list)

    def add(self, x: float, y: float, depth: float, value: float) -> None:
        """Add a reading; NaN (no data) is skipped."""
        if value == value:
            self.depths.append(depth)
            self.values.append(value)
            self.xs.append(x)
            self.ys.append(y)

    def peak(self) -> tuple[float, float, float, float] | None:
        """(value, x, y, depth) of the strongest reading, or None for an empty profile."""
        if not self.values:
            return None
        k = max(range(len(self.values)), key=self.values.__getitem__)
        return self.values[k], self.xs[k], self.ys[k], self.depths[k]


def plume_height(depths: list[float], values: list[float], bin_size: float,
                 top: float = 0.0) -> tuple[float, list[tuple[float, float, int]]]:
    """Depth (m) of the centre of the ``bin_size`` bin with the highest mean reading.

    Bins start at ``top`` (m). Returns (depth, [(bin centre, mean, count), ...] shallow first).
    Ties go to the shallower bin. Raises ValueError on an empty profile or bin_size <= 0.
    """
    if bin_size <= 0:
        raise ValueError("profile bin size must be positive")
    sums: dict[int, list[float]] = {}
    for d, v in zip(depths, values):
        if v != v:
            continue
        k = math.floor((d - top) / bin_size)
        acc = sums.setdefault(k, [0.0, 0])
        acc[0] += v
        acc[1] += 1
    if not sums:
        raise ValueError("no valid readings in the profile")
    table = [(top + (k + 0.5) * bin_size, s / n, int(n)) for k, (s, n) in sorted(sums.items())]
    best = max(table, key=lambda row: (row[1], -row[0]))
    return best[0], table
