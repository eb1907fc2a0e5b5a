"""The mission on a map: GeoJSON (RFC 7946) of the plan before a flight and of what was flown.

GIS tools, web maps and most ground stations read GeoJSON, where the local frame's metres mean
nothing. Positions are written as [longitude, latitude] in WGS 84 degrees, rounded to 1e-7 (about
1 cm) in [-180, 180]; a track's third coordinate is the altitude, minus the depth (m). A line or
polygon that crosses the antimeridian is cut there in two (a MultiLineString or MultiPolygon
whose parts meet at 180 and -180), as RFC 7946 section 3.1.9 asks. Polygons wind
counter-clockwise, closed, as the RFC asks. Every feature's ``kind`` property says what it is
(region, start, recovery, spiral_plan, track, gps_fix, survey_block, detection, candidate,
true_source), so a map can style by it. See docs/recording.md ("On a map: GeoJSON").
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from autonomy.geo import LocalFrame
from autonomy.search.geometry import signed_area_m2

Point = tuple[float, float]

#: decimal places of a degree kept (1e-7 deg is about 1.1 cm of latitude)
DIGITS = 7


def _lonlat(frame: LocalFrame, pts: Sequence[Point]) -> list[list[float]]:
    """[lon, lat] of local points (m)."""
    if not pts:
        return []
    lat, lon = frame.to_geodetic_continuous([p[0] for p in pts], [p[1] for p in pts])
    return [[round(float(a), DIGITS), round(float(b), DIGITS)] for a, b in zip(lon, lat)]


def _ring(frame: LocalFrame, vertices: Sequence[Point]) -> list[list[float]]:
    """A closed, counter-clockwise linear ring of local vertices (m), as [lon, lat]."""
    v = list(vertices)
    if signed_area_m2(v) < 0:
        v.reverse()
    ring = _lonlat(frame, v)
    return ring + ring[:1]


def _window(lon: float) -> int:
    """Which 360-degree window a continuous longitude lies in: ``lon - 360 * k`` is in [-180, 180)."""
    return math.floor((lon + 180.0) / 360.0)


def _shifted(pts: list[list[float]], k: int) -> list[list[float]]:
    return [[round(p[0] - 360.0 * k, DIGITS) + 0.0, *p[1:]] for p in pts]


def _crossing(a: list[float], b: list[float], meridian: float) -> list[float]:
    """The point where segment a-b meets a meridian (all coordinates interpolated, altitude too)."""
    t = (meridian - a[0]) / (b[0] - a[0])
    return [meridian, *(round(u + t * (v - u), DIGITS if i == 0 else 2) for i, (u, v) in
                        enumerate(zip(a[1:], b[1:])))]


def _cut_line(coords: list[list[float]]) -> list[list[list[float]]]:
    """A line of continuous longitudes cut where it crosses the antimeridian, each part folded into
    [-180, 180] (a km-scale mission's segment spans far less than 360 degrees)."""
    parts: list[list[list[float]]] = [[coords[0]]]
    for a, b in zip(coords, coords[1:]):
        wa, wb = _window(a[0]), _window(b[0])
        if wa != wb:
            c = _crossing(a, b, 180.0 + 360.0 * min(wa, wb))
            parts[-1].append(c)
            parts.append([c])
        parts[-1].append(b)
    out = []
    for part in parts:
        if len(part) >= 2:
            mid = [(u + v) / 2 for u, v in zip(part[0], part[1])]
            out.append(_shifted(part, _window(mid[0])))
    return out


def _clip_ring(ring: list[list[float]], west: float, east: float) -> list[list[float]]:
    """Sutherland-Hodgman: the open ring's part with west <= lon <= east (still open). A ring that
    crosses a bound more than twice keeps its parts on one side joined along the bound."""
    for inside, edge in ((lambda p: p[0] >= west, west), (lambda p: p[0] <= east, east)):
        if not ring:
            break
        out = []
        for a, b in zip(ring, ring[1:] + ring[:1]):
            if inside(b):
                if not inside(a):
                    out.append(_crossing(a, b, edge))
                out.append(b)
            elif inside(a):
                out.append(_crossing(a, b, edge))
        ring = out
    return ring


def _fold(geometry: dict) -> dict:
    """A geometry of continuous longitudes folded into [-180, 180], cut at the antimeridian."""
    kind, coords = geometry["type"], geometry["coordinates"]
    if kind == "Point":
        return {"type": kind, "coordinates": _shifted([coords], _window(coords[0]))[0]}
    if kind == "LineString":
        parts = _cut_line(coords)
        return ({"type": "LineString", "coordinates": parts[0]} if len(parts) == 1
                else {"type": "MultiLineString", "coordinates": parts})
    if kind == "Polygon":
        ring = coords[0][:-1]
        lo, hi = _window(min(p[0] for p in ring)), _window(max(p[0] for p in ring))
        pieces = []
        for k in range(lo, hi + 1):
            piece = _clip_ring(ring, -180.0 + 360.0 * k, 180.0 + 360.0 * k) if lo != hi else ring
            if len({(p[0], p[1]) for p in piece}) >= 3:
                piece = _shifted(piece, k)
                pieces.append([piece + piece[:1]])
        return ({"type": "Polygon", "coordinates": pieces[0]} if len(pieces) == 1
                else {"type": "MultiPolygon", "coordinates": pieces})
    return geometry


def _feature(geometry: dict, **props: Any) -> dict:
    return {"type": "Feature", "geometry": _fold(geometry), "properties": props}


def _point(frame: LocalFrame, p: Point, **props: Any) -> dict:
    return _feature({"type": "Point", "coordinates": _lonlat(frame, [p])[0]}, **props)


def _base(mission: Any) -> list[dict]:
    """The region, the start and the recovery point."""
    f = mission.frame
    out = []
    if mission.region is not None:
        out.append(_feature({"type": "Polygon", "coordinates": [_ring(f, mission.region.vertices)]},
                            kind="region", name="operating region"))
    out.append(_point(f, mission.start, kind="start", name="start"))
    out.append(_point(f, mission.recovery, kind="recovery", name="recovery point"))
    return out


def collection(features: list[dict], **props: Any) -> dict:
    """A FeatureCollection; ``props`` go in a ``properties`` member (foreign members are allowed)."""
    return {"type": "FeatureCollection", "properties": props, "features": features}


def plan_features(mission: Any, spiral: Sequence[Point]) -> dict:
    """What is known before a flight: region, start, recovery and the spiral's planned path (m)."""
    f = mission.frame
    feats = _base(mission)
    if len(spiral) >= 2:
        feats.append(_feature({"type": "LineString", "coordinates": _lonlat(f, spiral)}, kind="spiral_plan",
                              name="spiral (planned; it stops at the first detection)",
                              arm_spacing_m=mission.search.spiral_spacing))
    return collection(feats, mission=mission.name, origin={"lat": f.lat0, "lon": f.lon0})


def flown_features(summary: dict, mission: Any, track: Any = None, search: Any = None) -> dict:
    """What was flown: the plan's geometry, the track (with depth), GPS fixes, the nested survey
    blocks, detections, candidates (ranked) and, in simulation, the true sources."""
    f = mission.frame
    feats = _base(mission)
    if track is not None and len(track.x) >= 2:
        coords = _lonlat(f, list(zip(track.x, track.y)))
        for c, d in zip(coords, track.depth):
            c.append(round(-float(d), 2) + 0.0 if math.isfinite(d) else 0.0)  # + 0.0: no -0.0
        feats.append(_feature({"type": "LineString", "coordinates": coords}, kind="track", name="path flown",
                              start_time_s=track.t[0], end_time_s=track.t[-1]))
        for k, p in enumerate(track.gps):
            feats.append(_point(f, p, kind="gps_fix", name=f"GPS fix {k + 1}"))
    if search is not None:
        for plan in [p for p in search.completed + search.stack if p.kind == "nested_lawnmower"]:
            x0, y0 = plan.block_sw
            s = plan.block_side
            feats.append(_feature({"type": "Polygon",
                                   "coordinates": [_ring(f, [(x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s)])]},
                                  kind="survey_block", name=f"nested survey at {plan.spacing:.3g} m",
                                  spacing_m=plan.spacing, side_m=s))
        for d in search.detections:
            feats.append(_point(f, (d["x"], d["y"]), kind="detection", name="plume detected"))
    for rank, c in enumerate(summary.get("candidates") or [], start=1):
        feats.append(_point(f, (c["x"], c["y"]), kind="candidate", name=f"candidate {rank}", rank=rank,
                            value=c.get("value"), depth_m=c.get("depth")))
    for k, s in enumerate(summary.get("true_sources") or [], start=1):
        feats.append(_point(f, (s["x"], s["y"]), kind="true_source", name=f"true source {k} (simulation)"))
    return collection(feats, mission=summary.get("mission", mission.name), outcome=summary.get("outcome"),
                      error_m=summary.get("error_m"), origin={"lat": f.lat0, "lon": f.lon0})


def write(doc: dict, path: str | Path) -> Path:
    """Write a GeoJSON document, making its folder (atomically: a reader never sees half a file).
    UserError naming the file if it cannot be written."""
    from autonomy.errors import UserError

    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        tmp.replace(p)
    except OSError as e:
        raise UserError(f"{p}: cannot write the GeoJSON: {e.strerror}") from None
    return p
