"""``nestsearch plan``: what a mission will ask of the vehicle, read before it goes to sea.

Everything here follows from the mission file alone (no plume is read, no vehicle opened): the
region and the points in latitude and longitude, the spiral the search starts with, the time
and GPS budget, the depth envelope against the profiles, and the range the region needs. The
same geometry can be written as GeoJSON (:mod:`autonomy.geojson`) to check on a chart.
"""

from __future__ import annotations

import math
from typing import Any

from autonomy.geo import wrap_longitude
from autonomy.search.geometry import far_corner_round_trip_m, signed_area_m2
from autonomy.search.state import EDGE_MARGIN_M, SearchState

Point = tuple[float, float]


def spiral_plan(mission: Any) -> list[Point]:
    """The spiral's waypoints (m), the very ones a flight's search state plans from the start."""
    return SearchState(mission.search, mission.start, mission.region).spiral.planned_path()


def _length_m(pts: list[Point]) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:]))


def _latlon(mission: Any, p: Point) -> str:
    lat, lon = mission.frame.to_geodetic([p[0]], [p[1]])
    la, lo = float(lat[0]), float(wrap_longitude(lon[0]))
    return f"{abs(la):.6f} {'N' if la >= 0 else 'S'}, {abs(lo):.6f} {'E' if lo >= 0 else 'W'}"


def describe_plan(mission: Any, tree: str, endurance_m: float | None, max_speed: float | None = None) -> str:
    """The plan as text: one fact a line, units said."""
    p, s = mission.search, mission.safety
    out = [f"{mission.name} ({mission.path})",
           f"  origin (0, 0): {_latlon(mission, (0.0, 0.0))}"]
    if mission.region is not None:
        v = mission.region.vertices
        xs, ys = [q[0] for q in v], [q[1] for q in v]
        out.append(f"  region: {len(v)} vertices, {(max(xs) - min(xs)) / 1000:.3g} x {(max(ys) - min(ys)) / 1000:.3g} km "
                   f"across, {abs(signed_area_m2(v)) / 1e6:.3g} km2")
        out += [f"    ({q[0]:.0f}, {q[1]:.0f}) m = {_latlon(mission, q)}" for q in v]
    else:
        out.append("  region: none (no operating-region guard)")
    for name, q in (("start", mission.start), ("recovery", mission.recovery)):
        inside = "" if mission.region is None else (", inside the region" if mission.region.contains(*q)
                                                    else ", OUTSIDE the region")
        out.append(f"  {name}: ({q[0]:.0f}, {q[1]:.0f}) m = {_latlon(mission, q)}{inside}")
    spiral = spiral_plan(mission)
    reach = max((math.hypot(x - mission.start[0], y - mission.start[1]) for x, y in spiral), default=0.0)
    length = _length_m([mission.start, *spiral])
    where = ("inside the region" if mission.region is not None
             else "(no region: spiral_max_radius, else 1500 m)")
    out.append(f"  spiral: arms {p.spiral_spacing:g} m apart, out to {reach:.0f} m from the start {where}, "
               f"{length / 1000:.3g} km of track, {length / p.speed / 3600:.2f} h at {p.speed:g} m/s "
               "(before its profiles and GPS fixes; it stops at the first detection)")
    if length / p.speed > s.timeout_s:
        out.append(f"    longer than the {s.timeout_s / 3600:.2f} h timeout: at most {s.timeout_s * p.speed / 1000:.3g} km "
                   "of it fits (less with profiles and GPS fixes), so a plume beyond that is not met")
    envelope = [f"max depth {s.max_depth:g} m" if s.max_depth else "no max depth",
                f"min altitude {s.min_altitude:g} m" if s.min_altitude else "no min altitude"]
    out.append(f"  profiles {p.profile_min_depth:g}-{p.profile_max_depth:g} m; depth envelope: {', '.join(envelope)}"
               + (" (the profiles reach below it)" if s.max_depth and p.profile_max_depth > s.max_depth else ""))
    surfacings = int(s.timeout_s // s.gps_period_s) if s.gps_period_s else 0
    out.append(f"  timeout {s.timeout_s / 3600:.2f} h; a GPS fix every {s.gps_period_s / 60:g} min "
               f"(up to {surfacings} surfacings before the timeout, each up to {s.gps_max_surface_s:g} s)")
    out.append(f"  search: plume_t {p.plume_t:g}; lawnmowers {p.spacing0:g} m, final survey {p.final_spacing:g} m")
    if mission.region is not None:
        convex = mission.region.convex
        far = far_corner_round_trip_m(mission.region, mission.start, mission.recovery, EDGE_MARGIN_M)
        line = f"  range: start to the region's far corner and on to recovery {far / 1000:.3g} km"
        if not convex:
            line += " (round its inward corners)"
        if endurance_m:
            line += f", of the simulated Iver2's {endurance_m / 1000:.3g} km on a full battery"
        out.append(line)
    fast = [f"{key} {v:g} m/s" for key, v in (("speed", p.speed), ("return_speed", s.return_speed))
            if max_speed is not None and v > max_speed]
    if fast:
        out.append(f"  note: {' and '.join(fast)} above the simulated Iver2's max_speed {max_speed:g} m/s: "
                   "`run` on the simulator refuses it; a real vehicle must be able to fly it")
    out.append(f"  tree: {tree} (checked)")
    return "\n".join(out)
