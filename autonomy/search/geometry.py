"""Plane geometry for surveys: pattern angles, the operating region, spiral and lawnmower paths.

Pattern angles follow the paper's Algorithm 2: 0 deg = +x (east), 90 deg = +y (north),
counter-clockwise, in radians here. Compass headings (0 = north, clockwise) are converted with
:func:`pattern_to_compass`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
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

    @functools.cached_property
    def convex(self) -> bool:
        """Whether the region has no inward (reflex) corner (worked out once)."""
        return not _reflex_corners(self)

    @functools.cached_property
    def router(self) -> InsideRouter:
        """Its :class:`InsideRouter`, made once."""
        return InsideRouter(self)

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
        """A point at least ``margin`` m inside, near (x, y). In a convex region: toward the
        centroid until inside. In one that is not (whose centroid may lie outside, in an L's
        notch or a U's gap): the nearest point of its edges, moved in square to that edge."""
        if not self.convex:
            return self._nearest_inside_by_edges(x, y, margin)
        cx = sum(p[0] for p in self.vertices) / len(self.vertices)
        cy = sum(p[1] for p in self.vertices) / len(self.vertices)
        for f in (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0):
            px, py = x + (cx - x) * f, y + (cy - y) * f
            if self.contains(px, py) and self.distance_inside(px, py) >= margin:
                return px, py
        return cx, cy

    def _nearest_inside_by_edges(self, x: float, y: float, margin: float) -> Point:
        """(x, y) itself when it is ``margin`` inside; else, edge by edge from the nearest, the
        foot of (x, y) on the edge moved ``margin`` + 5 m square to it, into the region (or along
        the corner's bisector when the foot is a corner), the first that is ``margin`` inside."""
        if self.contains(x, y) and self.distance_inside(x, y) >= margin:
            return x, y
        v = self.vertices
        n = len(v)
        ccw = signed_area_m2(v) > 0
        feet = []
        for k in range(n):
            (ax, ay), (bx, by) = v[k], v[(k + 1) % n]
            ex, ey = bx - ax, by - ay
            L2 = ex * ex + ey * ey or 1.0
            t = max(0.0, min(1.0, ((x - ax) * ex + (y - ay) * ey) / L2))
            fx, fy = ax + t * ex, ay + t * ey
            L = math.sqrt(L2)
            nx, ny = (-ey / L, ex / L) if ccw else (ey / L, -ex / L)  # the inward normal
            feet.append((math.hypot(x - fx, y - fy), fx, fy, nx, ny))
        feet.sort()
        for _, fx, fy, nx, ny in feet:
            for step in (margin + 5.0, 2 * margin + 10.0):
                px, py = fx + nx * step, fy + ny * step
                if self.contains(px, py) and self.distance_inside(px, py) >= margin:
                    return px, py
        return feet[0][1] + feet[0][3] * margin, feet[0][2] + feet[0][4] * margin


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    L2 = ax * ax + ay * ay
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L2))
    return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)


def signed_area_m2(vertices: Sequence[Point]) -> float:
    """The area (m2) a ring of vertices encloses: positive when they run counter-clockwise."""
    v = list(vertices)
    return sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(v, v[1:] + v[:1])) / 2.0


def _orient(p: Point, q: Point, r: Point) -> float:
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _on_segment(p: Point, q: Point, r: Point) -> bool:
    return min(p[0], r[0]) <= q[0] <= max(p[0], r[0]) and min(p[1], r[1]) <= q[1] <= max(p[1], r[1])


def segments_touch(p1: Point, p2: Point, q1: Point, q2: Point) -> bool:
    """Whether the segments p1-p2 and q1-q2 cross or touch (an end on the other, or overlap)."""
    d1, d2 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    d3, d4 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0) and d1 != 0 and d2 != 0) and ((d3 > 0) != (d4 > 0) and d3 != 0 and d4 != 0):
        return True
    return ((d1 == 0 and _on_segment(q1, p1, q2)) or (d2 == 0 and _on_segment(q1, p2, q2))
            or (d3 == 0 and _on_segment(p1, q1, p2)) or (d4 == 0 and _on_segment(p1, q2, p2)))


def segment_inside(region: Region, p: Point, q: Point) -> bool:
    """Whether the straight segment p-q (m) lies inside ``region``: both ends inside and no edge
    of the region touched on the way."""
    if not (region.contains(*p) and region.contains(*q)):
        return False
    v = region.vertices
    return not any(segments_touch(p, q, v[k], v[(k + 1) % len(v)]) for k in range(len(v)))


def _reflex_corners(region: Region) -> list[int]:
    """Indices of the region's reflex (inward-pointing) corners, from the turn at each vertex."""
    v = region.vertices
    n = len(v)
    ccw = signed_area_m2(v) > 0
    out = []
    for k in range(n):
        turn = _orient(v[k - 1], v[k], v[(k + 1) % n])
        if (turn < 0) if ccw else (turn > 0):  # a right turn on a counter-clockwise ring: reflex
            out.append(k)
    return out


def _corner_moved_in(region: Region, k: int, inset_m: float, signs: tuple[float, float] = (-1.0, 1.0)) -> Point | None:
    """Vertex ``k`` moved ``inset_m`` along its corner's bisector, into the region, trying the
    ways along it in the order of ``signs`` (-1: away from the edges' wedge, the way in at a
    reflex corner); None when neither lands inside."""
    v = region.vertices
    a, b, c = v[k - 1], v[k], v[(k + 1) % len(v)]
    ua, uc = (a[0] - b[0], a[1] - b[1]), (c[0] - b[0], c[1] - b[1])
    la, lc = math.hypot(*ua) or 1.0, math.hypot(*uc) or 1.0
    bx, by = ua[0] / la + uc[0] / lc, ua[1] / la + uc[1] / lc
    lb = math.hypot(bx, by) or 1.0
    for sign in signs:
        q = (b[0] + sign * inset_m * bx / lb, b[1] + sign * inset_m * by / lb)
        if region.contains(*q):
            return q
    return None


def _turning_points(region: Region, inset_m: float) -> list[Point]:
    """The region's reflex corners, each moved ``inset_m`` into the region: where a shortest way
    inside a simple polygon can bend."""
    moved = (_corner_moved_in(region, k, inset_m) for k in _reflex_corners(region))
    return [q for q in moved if q is not None]


def inside_route(region: Region, p: Point, q: Point, inset_m: float = 30.0) -> list[Point] | None:
    """The corners (m) to turn at on the shortest way from p to q that stays inside ``region``,
    bending ``inset_m`` inside its reflex corners: [] when the straight segment stays inside,
    None when no such way is found. In a convex region every segment stays inside."""
    if segment_inside(region, p, q):
        return []
    nodes = [p, *_turning_points(region, inset_m), q]
    n = len(nodes)
    dist = [math.inf] * n
    prev = [-1] * n
    dist[0] = 0.0
    done = [False] * n
    for _ in range(n):  # Dijkstra over the few corners; segments tested as they are reached
        k = min((i for i in range(n) if not done[i]), key=lambda i: dist[i])
        if dist[k] == math.inf or k == n - 1:
            break
        done[k] = True
        for j in range(n):
            if not done[j] and j != k:
                d = dist[k] + math.hypot(nodes[j][0] - nodes[k][0], nodes[j][1] - nodes[k][1])
                if d < dist[j] and segment_inside(region, nodes[k], nodes[j]):
                    dist[j], prev[j] = d, k
    if dist[n - 1] == math.inf:
        return None
    route = []
    k = prev[n - 1]
    while k > 0:
        route.append(nodes[k])
        k = prev[k]
    return route[::-1]


def inset_vertices(region: Region, margin_m: float) -> list[Point]:
    """Each vertex of the region moved ``margin_m`` into it (along its corner's bisector): the
    corners a vehicle keeping off the edge can reach. A vertex whose moved point is not inside
    is kept as it is."""
    return [_corner_moved_in(region, k, margin_m, (1.0, -1.0)) or v for k, v in enumerate(region.vertices)]


def is_convex(region: Region) -> bool:
    """Whether the region has no inward (reflex) corner."""
    return region.convex


class InsideRouter:
    """Straight transits kept inside a region that is not convex: :meth:`next_point` says where
    to head for now on the way to a goal (the goal itself whenever the straight way stays inside,
    so always in a convex region)."""

    def __init__(self, region: Region, inset_m: float = 30.0) -> None:
        self.region = region
        self.inset_m = inset_m
        self.convex = region.convex

    def next_point(self, here: Point, goal: Point) -> Point:
        """The goal, or the first corner (m) of the shortest way to it inside the region; from
        outside the region (convex or not), the nearest point inside it first, so a way home
        begun outside does not run on along the outside of an edge; the goal when no way is found."""
        if self._outside(here) and self.region.contains(*goal):  # back in, square to the edge
            return self.region._nearest_inside_by_edges(here[0], here[1], self.inset_m / 2)
        if self.convex or segment_inside(self.region, here, goal):
            return goal
        route = inside_route(self.region, here, goal, self.inset_m)
        return route[0] if route else goal

    def _outside(self, p: Point) -> bool:
        """Outside the region by more than a metre (a vertex or a point on an edge is not)."""
        return not self.region.contains(*p) and self.region.distance_inside(*p) < -1.0

    def distance_m(self, here: Point, goal: Point) -> float:
        """Length (m) of the way from here to the goal that :meth:`next_point` steers: back inside
        first from outside, then straight when that stays inside, else round the inward corners."""
        if self._outside(here) and self.region.contains(*goal):
            back = self.region._nearest_inside_by_edges(here[0], here[1], self.inset_m / 2)
            return math.dist(here, back) + self.distance_m(back, goal)
        if self.convex or segment_inside(self.region, here, goal):
            return math.dist(here, goal)
        route = inside_route(self.region, here, goal, self.inset_m) or []
        pts = [here, *route, goal]
        return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))


def way_m(region: Region | None, here: Point, goal: Point) -> float:
    """Distance (m) from here to the goal as the vehicle will go: straight, or round the inward
    corners of a region that is not convex."""
    return math.dist(here, goal) if region is None else router_for(region).distance_m(here, goal)


def far_corner_round_trip_m(region: Region, start: Point, recovery: Point, margin_m: float) -> float:
    """Metres from the start out to the region's farthest corner and on to recovery, as the
    vehicle would go: straight in a convex region; in one that is not, round its inward corners
    to the corners a vehicle keeping ``margin_m`` off the edge can reach."""
    corners = region.vertices if region.convex else inset_vertices(region, margin_m)
    return max(way_m(region, start, q) + way_m(region, q, recovery) for q in corners)


def router_for(region: Region) -> InsideRouter:
    """The region's router, made once (a mission's region does not change while it flies)."""
    return region.router


def spiral_waypoints(centre: Point, arm_spacing: float, max_radius: float,
                     step: float = 20.0, region: Region | None = None, margin_m: float = 0.0) -> list[Point]:
    """Archimedean spiral r = arm_spacing * theta / (2 pi) outward from ``centre``.

    Waypoints every ~``step`` m of arc up to ``max_radius``; with a region, points outside it
    (or within ``margin_m`` of its edge) are dropped and the path goes from the last point inside to the next one inside along the
    shortest way that stays inside the region (:func:`inside_route`; a straight chord in a convex
    region, round its inward corners in one that is not).
    """
    pts: list[Point] = []
    b = arm_spacing / (2 * math.pi)
    theta = 0.0
    dropped = False
    while True:
        r = b * theta
        if r > max_radius:
            break
        p = (centre[0] + r * math.cos(theta), centre[1] + r * math.sin(theta))
        if region is None or (region.contains(*p) and (margin_m <= 0 or region.distance_inside(*p) >= margin_m)):
            if dropped and pts:
                route = inside_route(region, pts[-1], p) if region is not None else []
                pts.extend(route or [])  # no way found inside: the chord, as a convex region has
            pts.append(p)
            dropped = False
        else:
            dropped = True
        # arc length per d(theta) is ~ sqrt(r^2 + b^2)
        theta += step / max(math.hypot(r, b), step / (2 * math.pi) * 4)
    return pts
