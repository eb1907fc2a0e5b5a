"""Track-line following: turn a :class:`Target` into a desired heading, depth and speed.

Line-of-sight guidance: on a track line a -> b the desired heading is the line's bearing plus
atan(cross-track error / lookahead), so the vehicle converges on the line instead of on a point;
with no line (a is None) it heads straight for b.
"""

from __future__ import annotations

import math

from autonomy.search.plans import Target
from autonomy.vehicles.base import DesiredCourse


def cross_track_error(x: float, y: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    """Signed distance (m) of (x, y) from the line a -> b: positive to the left of travel."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    L = math.hypot(dx, dy)
    if L == 0:
        return 0.0
    return (dx * (y - a[1]) - dy * (x - a[0])) / L


def follow(target: Target, x: float, y: float, lookahead_m: float = 15.0) -> DesiredCourse:
    """Desired course (compass heading rad, depth m, speed m/s) toward ``target`` from (x, y)."""
    bx, by = target.b
    if target.a is None:
        heading = math.atan2(bx - x, by - y)
    else:
        ax, ay = target.a
        path = math.atan2(bx - ax, by - ay)
        e = cross_track_error(x, y, target.a, target.b)
        heading = path + math.atan2(e, lookahead_m)
    return DesiredCourse(heading=heading % (2 * math.pi), depth=target.depth, speed=target.speed)
