"""The mission's local frame: x east, y north (m) about a lat/lon origin, through pymap3d."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import ArrayLike


def wrap_longitude(lon: ArrayLike) -> np.ndarray:
    """Longitude in degrees folded into [-180, 180) (FVCOM files may use 0-360)."""
    return (np.asarray(lon, dtype=float) + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class LocalFrame:
    """East-north tangent plane at (``lat0``, ``lon0``) degrees, on the WGS84 ellipsoid."""

    lat0: float
    lon0: float

    def to_local(self, lat: ArrayLike, lon: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(lat, lon) degrees -> (x east, y north) metres."""
        lon = wrap_longitude(lon)
        e, n, _ = pymap3d.geodetic2enu(np.asarray(lat, dtype=float), lon, 0.0, self.lat0,
                                       float(wrap_longitude(self.lon0)), 0.0)
        return np.asarray(e), np.asarray(n)

    def to_geodetic(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(x east, y north) metres -> (lat, lon) degrees."""
        lat, lon, _ = pymap3d.enu2geodetic(np.asarray(x, dtype=float), np.asarray(y, dtype=float), 0.0,
                                           self.lat0, float(wrap_longitude(self.lon0)), 0.0)
        return np.asarray(lat), np.asarray(lon)

    def to_geodetic_continuous(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`to_geodetic`, with longitudes run on continuously about the origin's (179.99
        is followed by 180.01, not -179.99), so shapes across the antimeridian stay whole."""
        lat, lon = self.to_geodetic(x, y)
        lon0 = float(wrap_longitude(self.lon0))
        return lat, lon0 + wrap_longitude(lon - lon0)
