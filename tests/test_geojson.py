"""The mission on a map: `nestsearch plan` and `run --geojson` write RFC 7946 GeoJSON whose
positions are the mission's own, back in the local frame to the centimetre."""

import json
import math

import numpy as np
import pytest
from conftest import ROOT

from autonomy.cli import main
from autonomy.config import load_mission
from autonomy.mission import prepare

MISSION = ROOT / "trees" / "chesapeake_2019.toml"


def by_kind(doc: dict) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for f in doc["features"]:
        assert f["type"] == "Feature" and set(f) == {"type", "geometry", "properties"}
        out.setdefault(f["properties"]["kind"], []).append(f)
    return out


def local(mission, coords) -> np.ndarray:
    """[lon, lat(, alt)] positions back to the mission's local metres."""
    c = np.asarray([p[:2] for p in coords], dtype=float)
    x, y = mission.frame.to_local(c[:, 1], c[:, 0])
    return np.column_stack([x, y])


def signed_area(ring) -> float:
    return sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(ring, ring[1:])) / 2


def test_plan_prints_the_mission_in_lat_lon_and_writes_the_spiral_a_flight_plans(tmp_path, capsys):
    out = tmp_path / "plan.geojson"
    assert main(["plan", str(MISSION), "--geojson", str(out)]) == 0
    text = capsys.readouterr().out
    m = load_mission(MISSION)
    assert "start: (750, 320) m = 38.697882 N, 76.518379 W, inside the region" in text
    assert "range: start to the region's far corner and on to recovery 3.06 km" in text
    assert "up to 21 surfacings before the timeout" in text and "(checked)" in text
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    kinds = by_kind(doc)
    ring = kinds["region"][0]["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and signed_area(ring) > 0          # closed, counter-clockwise
    assert np.allclose(local(m, ring[:-1]), m.region.vertices, atol=0.01)
    assert np.allclose(local(m, [kinds["start"][0]["geometry"]["coordinates"]]), [m.start], atol=0.01)
    assert np.allclose(local(m, [kinds["recovery"][0]["geometry"]["coordinates"]]), [m.recovery], atol=0.01)
    spiral = local(m, kinds["spiral_plan"][0]["geometry"]["coordinates"])
    planned = prepare(m).search.spiral.planned_path()
    assert len(spiral) == len(planned) > 100 and np.allclose(spiral, planned, atol=0.01)


def test_a_clockwise_region_is_written_counter_clockwise(tmp_path, capsys):
    text = MISSION.read_text().replace("region = [[0, 0], [1500, 0], [1500, 1500], [0, 1500]]",
                                       "region = [[0, 0], [0, 1500], [1500, 1500], [1500, 0]]")
    mission = tmp_path / "cw.toml"   # plan reads no plume, so the world file need not be beside it
    mission.write_text(text)
    out = tmp_path / "cw.geojson"
    assert main(["plan", str(mission), "--geojson", str(out)]) == 0, capsys.readouterr().err
    ring = by_kind(json.loads(out.read_text()))["region"][0]["geometry"]["coordinates"][0]
    assert signed_area(ring) > 0 and ring[0] == ring[-1] and len(ring) == 5


def test_run_geojson_holds_the_track_with_depth_and_the_summarys_candidates(tmp_path, capsys):
    out, summary = tmp_path / "flown.geojson", tmp_path / "s.json"
    assert main(["run", str(MISSION), "-q", "--geojson", str(out), "--summary", str(summary)]) == 0
    s = json.loads(summary.read_text())
    doc = json.loads(out.read_text())
    kinds = by_kind(doc)
    assert doc["properties"]["outcome"] == s["outcome"] == "localized"
    track = kinds["track"][0]["geometry"]["coordinates"]
    assert len(track) == s["ticks"] and all(len(p) == 3 for p in track)
    depths = -np.array([p[2] for p in track])
    assert depths.min() == 0.0 and 4.0 < depths.max() <= 6.8        # altitude is minus the depth (envelope 6.8 m)
    best = kinds["candidate"][0]
    assert best["properties"]["rank"] == 1
    lon, lat = best["geometry"]["coordinates"]
    assert math.isclose(lat, s["candidates"][0]["lat"], abs_tol=1e-6)   # the summary's own lat/lon
    assert math.isclose(lon, s["candidates"][0]["lon"], abs_tol=1e-6)
    m = load_mission(MISSION)
    assert np.allclose(local(m, [kinds["true_source"][0]["geometry"]["coordinates"]]), [(800, 900)], atol=0.01)
    assert len(kinds["gps_fix"]) == s["gps_fixes"] >= s["surfacings"] and kinds["survey_block"]


@pytest.mark.parametrize("command", [["plan", str(MISSION)], ["run", str(MISSION)]])
def test_a_geojson_path_that_cannot_be_written_is_refused_before_anything_flies(tmp_path, capsys, command):
    assert main([*command, "--geojson", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"--geojson {tmp_path}: is a folder; expected a file name for the GeoJSON" in err
    assert "Traceback" not in err


def test_a_mission_across_the_antimeridian_is_cut_there_as_the_rfc_asks(tmp_path):
    text = MISSION.read_text().replace("origin = { lat = 38.6950, lon = -76.5270 }", "origin = { lat = -17.0, lon = 179.995 }")
    mission = tmp_path / "fiji.toml"
    mission.write_text(text)
    out = tmp_path / "fiji.geojson"
    assert main(["plan", str(mission), "--geojson", str(out)]) == 0
    doc = json.loads(out.read_text())
    kinds = by_kind(doc)
    for f in doc["features"]:
        assert all(-180.0 <= c[0] <= 180.0 for c in _positions(f["geometry"]))
    region = kinds["region"][0]["geometry"]
    assert region["type"] == "MultiPolygon" and len(region["coordinates"]) == 2
    west, east = (poly[0] for poly in sorted(region["coordinates"], key=lambda poly: -poly[0][0][0]))
    assert max(p[0] for p in west) == 180.0 and min(p[0] for p in east) == -180.0
    m = load_mission(mission)
    whole = [[p[0] % 360.0, p[1]] for ring in (west, east) for p in ring[:-1]]
    for ring in (west, east):
        assert ring[0] == ring[-1] and signed_area(ring) > 0      # each piece closed, counter-clockwise
    unwrapped = [[[p[0] % 360.0, p[1]] for p in ring] for ring in (west, east)]
    x, y = np.asarray(m.region.vertices).T
    lat, lon = m.frame.to_geodetic(x, y)
    original = [[float(a) % 360.0, float(b)] for a, b in zip(lon, lat)]
    original += original[:1]
    assert sum(signed_area(r) for r in unwrapped) == pytest.approx(abs(signed_area(original)), rel=1e-5)
    back = local(m, whole)
    for v in m.region.vertices:                                    # every corner is in one piece
        assert np.min(np.hypot(*(back - v).T)) < 0.01
    spiral = kinds["spiral_plan"][0]["geometry"]
    assert spiral["type"] == "MultiLineString" and len(spiral["coordinates"]) >= 2
    for a, b in zip(spiral["coordinates"], spiral["coordinates"][1:]):   # the parts meet at the cut
        assert abs(a[-1][0]) == 180.0 and a[-1][0] == -b[0][0] and a[-1][1] == b[0][1]
    start = kinds["start"][0]["geometry"]["coordinates"]
    assert np.allclose(local(m, [[start[0] % 360.0, start[1]]]), [m.start], atol=0.01)


def _positions(geometry: dict) -> list[list[float]]:
    """Every position of a geometry, whatever its type."""
    c = geometry["coordinates"]
    depth = {"Point": 0, "LineString": 1, "Polygon": 2, "MultiLineString": 2, "MultiPolygon": 3}[geometry["type"]]
    items = [c]
    for _ in range(depth):
        items = [q for it in items for q in it]
    return items

def test_a_track_flown_across_the_antimeridian_is_cut_with_its_depths(tmp_path):
    text = MISSION.read_text().replace("origin = { lat = 38.6950, lon = -76.5270 }", "origin = { lat = -17.0, lon = 179.995 }")
    text = text.replace('world = "chesapeake_world.toml"', f'world = "{ROOT / "trees" / "chesapeake_world.toml"}"')
    mission = tmp_path / "fiji.toml"
    mission.write_text(text)
    out = tmp_path / "flown.geojson"
    assert main(["run", str(mission), "--geojson", str(out)]) == 0
    kinds = by_kind(json.loads(out.read_text()))
    track = kinds["track"][0]["geometry"]
    assert track["type"] == "MultiLineString" and len(track["coordinates"]) >= 2
    for part in track["coordinates"]:
        assert all(len(p) == 3 and -180.0 <= p[0] <= 180.0 and p[2] <= 0.0 for p in part)
    for a, b in zip(track["coordinates"], track["coordinates"][1:]):
        assert abs(a[-1][0]) == 180.0 and a[-1][0] == -b[0][0] and a[-1][2] == b[0][2]
    for kind in ("gps_fix", "candidate", "true_source"):
        assert all(-180.0 <= f["geometry"]["coordinates"][0] < 180.0 for f in kinds[kind])
