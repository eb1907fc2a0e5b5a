"""Plane geometry for surveys: pattern angles, the operating region, spiral and lawnmower paths.

Pattern angles follow the paper's Algorithm 2: 0 deg = +x (east), 90 deg = +y (north),
counter-clockwise, in radians here. Compass headings (0 = north, clockwise) are converted with
:func:`pattern_to_compass`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Point = tuple[float, float]


def unit(angle: float) -> Point:
    """Unit vector of a pattern angle (rad, 0 = east, CCW)."""
    return math.cos(angle), math.sin(angle)


def pattern_to_compass(angle: float) -> float:
    """Pattern angle (rad, 0 = east, CCW) -> compass heading (rad, 0 = north, CW) in [0, 2 pi)."""
    return (math.pi / 2 - angle) % (2 * math.pi)


def bearing(a: Point, b: Point) -> float:
    """Compass heading (rad) from a to b."""
    return math.atan2(b[0] - a[0], b[1] - a[1]) % (2 * math.pi)


@dataclass(frozen=True)
class Region:
    """A simple polygon (m, local frame) the vehicle must stay inside; vertices in order."""

    vertices: tuple[Point, ...]

    def contains(self, x: float, y: float) -> bool:
        """Point-in-polygon by ray casting (boundary counts as inside for convex use)."""
        inside = False
        v = self.vertices
        n = len(v)
        for k in range(n):
            (x1, y1), (x2, y2) = v[k], v[(k + 1) % n]
            if (y1 > y) != (y2 > y):
                xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
                if x <= xc:
                    inside = not inside
        return inside

    def exit_distance(self, p: Point, u: Point) -> float:
        """Distance (m) from p along unit vector u to the first polygon edge (inf if none)."""
        best = math.inf
        v = self.vertices
        n = len(v)
        for k in range(n):
            (x1, y1), (x2, y2) = v[k], v[(k + 1) % n]
            ex, ey = x2 - x1, y2 - y1
            den = u[0] * ey - u[1] * ex
            if abs(den) < 1e-12:
                continue
            wx, wy = x1 - p[0], y1 - p[1]
            t = (wx * ey - wy * ex) / den
            s = (wx * u[1] - wy * u[0]) / den
            if t > 1e-9 and -1e-9 <= s <= 1 + 1e-9:
                best = min(best, t)
        return best

    def distance_inside(self, x: float, y: float) -> float:
        """Distance (m) to the nearest edge, positive inside, negative outside."""
        d = min(_segment_distance((x, y), self.vertices[k], self.vertices[(k + 1) % len(self.vertices)])
                for k in range(len(self.vertices)))
        return d if self.contains(x, y) else -d

    def nearest_inside(self, x: float, y: float, margin: float) -> Point:
        """A point at least ``margin`` m inside, near (x, y): toward the centroid until inside."""
        cx = sum(p[0] for p in self.vertices) / len(self.vertices)
        cy = sum(p[1] for p in self.vertices) / len(self.vertices)
        for f in (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0):
            px, py = x + (cx - x) * f, y + (cy - y) * f
            if self.contains(px, py) and self.distance_inside(px, py) >= margin:
                return px, py
        return cx, cy


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    L2 = ax * ax + ay * ay
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L2))
    return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)


def spiral_waypoints(centre: Point, arm_spacing: float, max_radius: float,
                     step: float = 20.0, region: Region | None = None) -> list[Point]:
    """Archimedean spiral r = arm_spacing * theta / (2 pi) outward from ``centre``.

    Waypoints every ~``step`` m of arc up to ``max_radius``; with a region, points outside it
    are dropped (the path then follows chords across the outside part).
    """
    pts: list[Point] = []
    b = arm_spacing / (2 * math.pi)
    theta = 0.0
    while True:
        r = b * theta
        if r > max_radius:
            break
        p = (centre[0] + r * math.cos(theta), centre[1] + r * math.sin(theta))
        if region is None or region.contains(*p):
            pts.append(p)
        # arc length per d(theta) is ~ sqrt(r^2 + b^2)
        theta += step / max(math.hypot(r, b), step / (2 * math.pi) * 4)
    return pts
