"""The mission on a map: GeoJSON (RFC 7946) of the plan before a flight and of what was flown.

GIS tools, web maps and most ground stations read GeoJSON, where the local frame's metres mean
nothing. Positions are written as [longitude, latitude] in WGS 84 degrees, rounded to 1e-7 (about
1 cm); a track's third coordinate is the altitude, minus the depth (m). Longitudes run on
continuously from the origin's, so a mission across the antimeridian keeps its shapes whole
(179.99 is followed by 180.01, not -179.99). Polygons wind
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

import numpy as np

from autonomy.geo import LocalFrame, wrap_longitude
from autonomy.search.geometry import signed_area_m2

Point = tuple[float, float]

#: decimal places of a degree kept (1e-7 deg is about 1.1 cm of latitude)
DIGITS = 7


def _lonlat(frame: LocalFrame, pts: Sequence[Point]) -> list[list[float]]:
    """[lon, lat] of local points (m)."""
    if not pts:
        return []
    lat, lon = frame.to_geodetic([p[0] for p in pts], [p[1] for p in pts])
    lon0 = float(wrap_longitude(frame.lon0))
    lon = lon0 + wrap_longitude(np.asarray(lon) - lon0)  # continuous about the origin's longitude
    return [[round(float(a), DIGITS), round(float(b), DIGITS)] for a, b in zip(lon, lat)]


def _ring(frame: LocalFrame, vertices: Sequence[Point]) -> list[list[float]]:
    """A closed, counter-clockwise linear ring of local vertices (m), as [lon, lat]."""
    v = list(vertices)
    if signed_area_m2(v) < 0:
        v.reverse()
    ring = _lonlat(frame, v)
    return ring + ring[:1]


def _feature(geometry: dict, **props: Any) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": props}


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
