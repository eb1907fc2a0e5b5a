"""Survey bins: one fixed, nested grid for the whole mission (paper section V, Fig. 5).

Level 0 bins have side ``spacing0`` and tile the plane from ``origin``. A bin at level k splits
into 3 x 3 children at level k+1 of one third the side, so bin (i, j) at level k has children
(3i + a, 3j + b), a, b in {0, 1, 2}. Level-0 bins exist everywhere; finer bins exist only where a
local maximum and its neighbours were partitioned ("Partition bin and bin.neighbors()"), or where a
contour's closing survey flew them (:meth:`SurveyBins.create`).

Every survey sample adds to the level-0 bin under it and to every partitioned finer bin under it
(mean and max kept). A bin is a *local maximum* when each of its 8 same-level neighbours has a
smaller max value; a neighbour that does not exist or holds no sample counts as smaller (the
paper's reading) unless ``require_closed_contour`` is set (the "closed contours" extension).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

BinKey = tuple[int, int, int]  # (level, i, j)

NEIGHBOUR_OFFSETS = tuple((di, dj) for dj in (-1, 0, 1) for di in (-1, 0, 1) if (di, dj) != (0, 0))


def bin_label(key: BinKey | tuple | list, spacing: float) -> str:
    """One notation for a bin everywhere: ``bin L/i/j (S m)`` -- level, column, row and size."""
    level, i, j = (int(v) for v in key)
    return f"bin {level}/{i}/{j} ({spacing:.1f} m)"


def bin_slug(key: BinKey | tuple | list) -> str:
    """An entity-path/file-safe form of a bin key: ``L1_16_16`` (``m`` for minus)."""
    level, i, j = (int(v) for v in key)
    return f"L{level}_{i}_{j}".replace("-", "m")


@dataclass(slots=True)
class BinStats:
    """Running statistics of the samples in one bin (values in field units)."""

    count: int = 0
    total: float = 0.0
    max: float = -math.inf
    t_max: float = 0.0   # time (s) of the strongest sample
    t_last: float = 0.0  # time (s) of the latest sample

    @property
    def mean(self) -> float:
        """Mean of the samples (NaN when empty)."""
        return self.total / self.count if self.count else math.nan

    def add(self, value: float, t: float = 0.0) -> None:
        self.count += 1
        self.total += value
        self.t_last = t
        if value > self.max:
            self.max = value
            self.t_max = t

    def fresh_max(self, now: float, half_life_s: float) -> float:
        """The max, halved for every ``half_life_s`` since it was seen (0: not aged)."""
        if half_life_s <= 0 or now <= self.t_max:
            return self.max
        return self.max * 0.5 ** ((now - self.t_max) / half_life_s)


@dataclass
class SurveyBins:
    """The mission's nested bin grid. ``origin`` (m) is a level-0 bin corner; ``spacing0`` (m)."""

    spacing0: float
    origin: tuple[float, float] = (0.0, 0.0)
    stats: dict[BinKey, BinStats] = field(default_factory=dict)
    partitioned: set[BinKey] = field(default_factory=set)  # finer bins that exist (level >= 1)
    surveyed: set[BinKey] = field(default_factory=set)     # bins flown by a survey of their spacing
    max_level: int = 0

    def spacing(self, level: int) -> float:
        """Side (m) of a bin at ``level``."""
        return self.spacing0 / 3**level

    def index(self, level: int, x: float, y: float) -> tuple[int, int]:
        """(i, j) of the bin at ``level`` that holds the point (x, y)."""
        s = self.spacing(level)
        return math.floor((x - self.origin[0]) / s), math.floor((y - self.origin[1]) / s)

    def centre(self, key: BinKey) -> tuple[float, float]:
        """Centre (m) of a bin."""
        level, i, j = key
        s = self.spacing(level)
        return self.origin[0] + (i + 0.5) * s, self.origin[1] + (j + 0.5) * s

    def corner(self, key: BinKey) -> tuple[float, float]:
        """South-west corner (m) of a bin."""
        level, i, j = key
        s = self.spacing(level)
        return self.origin[0] + i * s, self.origin[1] + j * s

    def nearest_vertex(self, x: float, y: float) -> tuple[float, float]:
        """The level-0 grid vertex (bin corner) nearest to (x, y) (paper: the quadrant corner)."""
        s = self.spacing0
        return (self.origin[0] + round((x - self.origin[0]) / s) * s,
                self.origin[1] + round((y - self.origin[1]) / s) * s)

    def exists(self, key: BinKey) -> bool:
        """Level-0 bins always exist; finer ones once partitioned."""
        return key[0] == 0 or key in self.partitioned

    def add_sample(self, x: float, y: float, value: float, t: float = 0.0) -> None:
        """Add one reading at (x, y), taken at time t (s), to every existing bin that holds it.
        NaN is never added."""
        if math.isnan(value):  # NaN: data missing, not a zero reading
            return
        i, j = self.index(0, x, y)
        key: BinKey = (0, i, j)
        self._stat(key).add(value, t)
        for level in range(1, self.max_level + 1):
            i, j = self.index(level, x, y)
            key = (level, i, j)
            if key in self.partitioned:  # finer bins exist only where partitioned
                self._stat(key).add(value, t)

    def _stat(self, key: BinKey) -> BinStats:
        st = self.stats.get(key)
        if st is None:
            st = self.stats[key] = BinStats()
        return st

    def get(self, key: BinKey) -> BinStats | None:
        """Statistics of a bin, or None when it holds no sample."""
        st = self.stats.get(key)
        return st if st is not None and st.count else None

    def neighbours(self, key: BinKey) -> list[BinKey]:
        """The 8 same-level neighbours of a bin."""
        level, i, j = key
        return [(level, i + di, j + dj) for di, dj in NEIGHBOUR_OFFSETS]

    def is_local_maximum(self, key: BinKey, require_closed_contour: bool = False, now: float = 0.0,
                         half_life_s: float = 0.0) -> bool:
        """True when every same-level neighbour's max is smaller than this bin's max.

        With ``half_life_s`` > 0 (time-aware bins) the maxima compared are aged to ``now``, so a
        strong reading from hours ago does not outrank a live one.
        """
        st = self.get(key)
        if st is None:
            return False
        mine = st.fresh_max(now, half_life_s)
        for nb in self.neighbours(key):
            ns = self.get(nb) if self.exists(nb) else None
            if ns is None:
                if require_closed_contour:
                    return False
                continue
            if not ns.fresh_max(now, half_life_s) < mine:
                return False
        return True

    def unsampled_neighbours(self, key: BinKey) -> list[BinKey]:
        """The same-level neighbours of a bin that hold no sample (the open side of its contour)."""
        return [nb for nb in self.neighbours(key) if self.get(nb) is None]

    def local_maxima(self, level: int, require_closed_contour: bool = False, now: float = 0.0,
                     half_life_s: float = 0.0, priority: str = "max") -> list[BinKey]:
        """Local maxima at ``level``, strongest first (by their max, or with ``priority="mean"``
        by their mean reading); ties by key for determinism."""
        found = [k for k, st in self.stats.items()
                 if k[0] == level and st.count and self.exists(k)
                 and self.is_local_maximum(k, require_closed_contour, now, half_life_s)]
        if priority == "mean":
            found.sort(key=lambda k: (-self.stats[k].mean, k))
        else:
            found.sort(key=lambda k: (-self.stats[k].fresh_max(now, half_life_s), k))
        return found

    def create(self, keys: list[BinKey]) -> None:
        """Let finer bins exist outside any partitioned block (a contour's closing survey flies
        them), so that the samples over them fill them; level-0 bins exist already."""
        for key in keys:
            if key[0] > 0:
                self.partitioned.add(key)
                self.max_level = max(self.max_level, key[0])

    def partition(self, key: BinKey) -> list[BinKey]:
        """Split a bin and its 8 neighbours into 3 x 3 children each: the 9 x 9 block of Fig. 5.

        Samples already in the parent area are *not* redistributed (their positions are not
        kept here); the children fill from the nested survey. Returns the 81 child keys,
        row by row from the south-west.
        """
        level, i, j = key
        block = [(level + 1, 3 * (i - 1) + a, 3 * (j - 1) + b) for b in range(9) for a in range(9)]
        self.create(block)
        return block

    def mark_surveyed(self, keys: list[BinKey]) -> None:
        """Record that a survey of their spacing flew through these bins."""
        self.surveyed.update(keys)
