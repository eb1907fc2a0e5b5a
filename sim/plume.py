"""Plume fields: what a sensor at (t, x, y, z) would read.

Every field implements :class:`PlumeField`. ``sample`` is vectorised: it takes scalars or arrays
(broadcast together) of time (s), x east (m), y north (m) and depth z (m, positive down) in the
mission's local frame and returns float values; NaN where the field has no data (outside the
model, below its bottom) -- never a guess, never a zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, SupportsFloat, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike


@runtime_checkable
class PlumeField(Protocol):
    """A scalar field sampled in the mission's local frame."""

    #: true source position (x, y) in the local frame, or None when unknown (real data)
    source_xy: tuple[float, float] | None
    #: name of the quantity (e.g. "DYE", "temp")
    variable: str

    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray | np.float64: ...


@dataclass(frozen=True)
class Blob:
    """One Gaussian patch of the analytic field.

    ``x``, ``y`` centre (m); ``depth`` of its core (m); ``peak`` value at the core;
    ``sigma_xy`` horizontal and ``sigma_z`` vertical e-folding scales (m);
    ``period_s``/``pulse`` make its strength breathe: peak * (1 + pulse*sin(2 pi t / period)).
    """

    x: float
    y: float
    depth: float
    peak: float
    sigma_xy: float
    sigma_z: float
    period_s: float = 0.0
    pulse: float = 0.0


@dataclass
class AnalyticPlume:
    """Sum of Gaussian blobs: the true source first, then any decoys.

    The test and default field until FVCOM-format worlds replace it. ``max_depth`` is the model
    bottom: below it the field returns NaN (the paper's day-2 run dipped below the model).
    ``drift`` (m/s, east, north) advects every blob with time, a crude tide.
    """

    blobs: list[Blob]
    source_xy: tuple[float, float] | None = None
    max_depth: float = np.inf
    drift: tuple[float, float] = (0.0, 0.0)
    variable: str = "DYE"
    tide_amplitude_m: float = 0.0
    tide_period_s: float = 44714.0
    tilt: tuple[float, float] = (0.0, 0.0)  # m of depth per m east, per m north: a tilted plume layer
    n_sources: int = 1  # the first n blobs are sources; the rest are decoys
    _arrays: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.blobs:
            raise ValueError("an analytic plume needs at least one blob")
        if self.source_xy is None:
            self.source_xy = (self.blobs[0].x, self.blobs[0].y)
        self._ref = (self.blobs[0].x, self.blobs[0].y)
        cols = [np.array([getattr(b, k) for b in self.blobs], dtype=float)
                for k in ("x", "y", "depth", "peak", "sigma_xy", "sigma_z", "period_s", "pulse")]
        self._arrays = tuple(cols)

    @property
    def sources_xy(self) -> list[tuple[float, float]]:
        """Every true source (the first ``n_sources`` blobs)."""
        return [(b.x, b.y) for b in self.blobs[: self.n_sources]]

    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray | np.float64:
        """Field value at (t s, x m, y m, z m down); NaN above the surface or below ``max_depth``."""
        if all(isinstance(a, (int, float)) for a in (t, x, y, z)):
            # all four are int/float here (mypy does not narrow through all())
            tf, xf, yf, zf = cast("tuple[SupportsFloat, SupportsFloat, SupportsFloat, SupportsFloat]", (t, x, y, z))
            return np.float64(self._sample_scalar(float(tf), float(xf), float(yf), float(zf)))
        t, x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (t, x, y, z)))
        bx, by, bz, peak, sxy, sz, per, pulse = self._arrays
        shift = self.tide_amplitude_m * np.sin(2 * np.pi * t / self.tide_period_s)
        cx = bx + self.drift[0] * t[..., None] + shift[..., None]
        cy = by + self.drift[1] * t[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            strength = peak * (1 + pulse * np.where(per > 0, np.sin(2 * np.pi * t[..., None] / np.where(per > 0, per, 1)), 0))
        layer = (self.tilt[0] * (x - self._ref[0]) + self.tilt[1] * (y - self._ref[1]))[..., None]
        d2 = ((x[..., None] - cx) ** 2 + (y[..., None] - cy) ** 2) / (2 * sxy**2) + \
            (z[..., None] - bz - layer) ** 2 / (2 * sz**2)
        value = np.sum(strength * np.exp(-d2), axis=-1)
        value = np.minimum(value, 100.0)
        return np.where((z < 0) | (z > self.max_depth), np.nan, value)

    def _sample_scalar(self, t: float, x: float, y: float, z: float) -> float:
        """The same field for one point, in plain floats (the simulator's per-tick call)."""
        if z < 0 or z > self.max_depth:
            return math.nan
        shift = self.tide_amplitude_m * math.sin(2 * math.pi * t / self.tide_period_s)
        layer = self.tilt[0] * (x - self._ref[0]) + self.tilt[1] * (y - self._ref[1])
        total = 0.0
        for b in self.blobs:
            cx = b.x + self.drift[0] * t + shift
            cy = b.y + self.drift[1] * t
            strength = b.peak * (1 + (b.pulse * math.sin(2 * math.pi * t / b.period_s) if b.period_s > 0 else 0.0))
            d2 = ((x - cx) ** 2 + (y - cy) ** 2) / (2 * b.sigma_xy**2) + (z - b.depth - layer) ** 2 / (2 * b.sigma_z**2)
            total += strength * math.exp(-d2)
        return min(total, 100.0)


class ShiftedField:
    """Any field moved by (``dx``, ``dy``) m and read ``dt`` s later: the benchmark's way of moving
    a world's origin (the paper moved its model's origin each day) and offsetting its time."""

    def __init__(self, base: PlumeField, dx: float = 0.0, dy: float = 0.0, dt: float = 0.0) -> None:
        self.base, self.dx, self.dy, self.dt = base, dx, dy, dt
        self.variable = base.variable
        src = base.source_xy
        self.source_xy = None if src is None else (src[0] + dx, src[1] + dy)
        many = getattr(base, "sources_xy", None)
        self.sources_xy = None if many is None else [(sx + dx, sy + dy) for sx, sy in many]

    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray | np.float64:
        if isinstance(x, (int, float)) and isinstance(y, (int, float)) and isinstance(t, (int, float)):
            return self.base.sample(t + self.dt, x - self.dx, y - self.dy, z)
        return self.base.sample(np.asarray(t, dtype=float) + self.dt, np.asarray(x, dtype=float) - self.dx,
                                np.asarray(y, dtype=float) - self.dy, z)

    def current(self, t: float, x: float, y: float, z: float) -> tuple[float, float]:
        fn = getattr(self.base, "current", None)
        return fn(t + self.dt, x - self.dx, y - self.dy, z) if fn else (0.0, 0.0)


class FieldWithDecoys:
    """A field plus Gaussian decoy patches (``blobs``) that are not the source (NaN stays NaN)."""

    def __init__(self, base: PlumeField, blobs: list[Blob]) -> None:
        self.base = base
        self.decoys = AnalyticPlume(blobs, source_xy=(math.nan, math.nan))
        self.variable = base.variable
        self.source_xy = base.source_xy
        self.sources_xy = getattr(base, "sources_xy", None)

    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray | np.float64:
        v = self.base.sample(t, x, y, z)
        return np.minimum(v + self.decoys.sample(t, x, y, z), 100.0)

    def current(self, t: float, x: float, y: float, z: float) -> tuple[float, float]:
        fn = getattr(self.base, "current", None)
        return fn(t, x, y, z) if fn else (0.0, 0.0)


class DeclaredSources:
    """Any field with its true sources named: ``sources`` (local x, y m), the first the primary.

    The ``[plume] sources = [[x, y], ...]`` key of every plume kind; the field's values and
    currents are the base field's, unchanged.
    """

    def __init__(self, base: PlumeField, sources: list[tuple[float, float]]) -> None:
        if not sources:
            raise ValueError("DeclaredSources needs at least one source")
        self.base = base
        self.variable = base.variable
        self.sources_xy = [(float(x), float(y)) for x, y in sources]
        self.source_xy: tuple[float, float] | None = self.sources_xy[0]
        self.notes: list[str] = list(getattr(base, "notes", []))

    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray | np.float64:
        return self.base.sample(t, x, y, z)

    def current(self, t: float, x: float, y: float, z: float) -> tuple[float, float]:
        fn = getattr(self.base, "current", None)
        return fn(t, x, y, z) if fn else (0.0, 0.0)


def peak_reading(field: PlumeField, x: float, y: float, depth_range: tuple[float, float], t_end_s: float,
                 step_s: float = 600.0) -> float:
    """The largest value at (x, y) over 21 depths in ``depth_range`` (m) and times 0..``t_end_s``
    every ``step_s`` (s); -inf when every sample is missing (NaN)."""
    t = np.arange(0.0, t_end_s + 1.0, step_s)
    z = np.linspace(depth_range[0], depth_range[1], 21)
    tt, zz = np.meshgrid(t, z, indexing="ij")
    vals = np.asarray(field.sample(tt, x, y, zz), dtype=float)
    with np.errstate(all="ignore"):
        return float(np.nanmax(vals, initial=-np.inf)) if np.isfinite(vals).any() else -math.inf


def time_mean_top(field: PlumeField, bbox: tuple[float, float, float, float], depth_range: tuple[float, float],
                  t_end_s: float, step_m: float = 12.5, depth_step_m: float = 0.66,
                  times: int = 13) -> tuple[float, float, float, float]:
    """Where a plume's time-mean is highest: (x m, y m, depth m, value) over a ``step_m`` grid of
    ``bbox`` (x0, y0, x1, y1), depths every ``depth_step_m`` in ``depth_range`` and the mean of
    ``times`` instants over 0..``t_end_s``.

    A concentration-maximum search can only find a source lying near this top; where pulsing and
    tides fold a weakly diffusing plume's trail, the top lies away from every source."""
    xs = np.arange(bbox[0], bbox[2] + 1e-9, step_m)
    ys = np.arange(bbox[1], bbox[3] + 1e-9, step_m)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    ts = np.linspace(0.0, t_end_s, times)
    best = (math.nan, math.nan, math.nan, -math.inf)
    for z in np.arange(depth_range[0], depth_range[1] + 1e-9, depth_step_m):
        with np.errstate(all="ignore"):
            mean = np.nanmean([np.asarray(field.sample(np.full(X.shape, t), X, Y, np.full(X.shape, z)), dtype=float)
                               for t in ts], axis=0)
        if not np.isfinite(mean).any():
            continue
        i = np.unravel_index(int(np.nanargmax(mean)), mean.shape)
        if mean[i] > best[3]:
            best = (float(X[i]), float(Y[i]), float(z), float(mean[i]))
    return best
