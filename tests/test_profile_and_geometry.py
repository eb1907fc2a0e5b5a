"""Vertical profile binning, spiral geometry, regions and guidance."""

import math

import pytest

from autonomy.guidance import cross_track_error, follow
from autonomy.search.geometry import (
    InsideRouter,
    Region,
    inside_route,
    is_convex,
    pattern_to_compass,
    segment_inside,
    spiral_waypoints,
)
from autonomy.search.plans import Target
from autonomy.search.profile import Profile, plume_height


def test_highest_mean_bin_gives_the_plume_height():
    depths = [1, 3, 8, 12, 14, 18, 22, 25, 28]
    values = [0, 1, 2, 9, 9, 3, 20, 0, 0]  # one spike at 22 m, but 10-20 m has the higher mean
    h, table = plume_height(depths, values, 10.0)
    assert h == 15.0
    assert [row[0] for row in table] == [5.0, 15.0, 25.0]
    # a single strong reading can win when its bin's mean is highest
    h2, _ = plume_height([1, 12, 22], [0, 5, 20], 10.0)
    assert h2 == 25.0


def test_profile_bin_size_is_configurable_and_nan_is_skipped():
    h, table = plume_height([0.1, 0.7, 1.5, 2.1], [1, 5, math.nan, 2], 0.66)
    assert h == pytest.approx(0.99)
    assert sum(n for _, _, n in table) == 3
    with pytest.raises(ValueError):
        plume_height([1.0], [math.nan], 1.0)


def test_profile_peak_keeps_where_the_maximum_was():
    p = Profile()
    p.add(1, 2, 3.0, 4.0)
    p.add(5, 6, 4.0, 9.0)
    p.add(7, 8, 5.0, math.nan)
    assert p.peak() == (9.0, 5, 6, 4.0)


def test_spiral_arms_are_spiral_spacing_apart():
    pts = spiral_waypoints((0.0, 0.0), 200.0, 1000.0, step=5.0)
    # along the +x ray the spiral crosses at r = 0, 200, 400, ...
    crossings = [math.hypot(*p) for p in pts if abs(p[1]) < 3 and p[0] > 50]
    radii = sorted({round(r / 200) for r in crossings})
    assert radii[:4] == [1, 2, 3, 4]
    gaps = [math.hypot(*b) - math.hypot(*a) for a, b in zip(pts, pts[1:])]
    assert max(gaps) < 10.0
    steps = [math.dist(a, b) for a, b in zip(pts, pts[1:])]
    assert max(steps) < 8.0


def test_spiral_clipped_to_region():
    square = Region(((0, 0), (500, 0), (500, 500), (0, 500)))
    pts = spiral_waypoints((250.0, 100.0), 100.0, 800.0, region=square)
    assert pts and all(square.contains(*p) for p in pts)


L_SHAPE = ((0, 0), (1500, 0), (1500, 700), (700, 700), (700, 1500), (0, 1500))


@pytest.mark.parametrize("vertices", [L_SHAPE, L_SHAPE[::-1]])   # either winding
def test_a_spiral_in_a_region_that_is_not_convex_goes_round_its_inward_corner(vertices):
    region = Region(vertices)
    pts = spiral_waypoints((300.0, 300.0), 200.0, 2000.0, region=region)
    legs = list(zip(pts, pts[1:]))
    assert all(segment_inside(region, a, b) for a, b in legs)   # no leg crosses the notch
    assert sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in legs) > 15000
    inset = (700 - 30 / math.sqrt(2), 700 - 30 / math.sqrt(2))   # 30 m inside the corner (700, 700)
    assert sum(math.dist(p, inset) < 1e-6 for p in pts) >= 3      # turned at on several arms


def test_the_way_inside_a_region_is_straight_when_it_can_be_and_none_when_there_is_none():
    region = Region(L_SHAPE)
    assert inside_route(region, (100, 100), (1400, 600)) == []
    route = inside_route(region, (1400, 600), (600, 1400))
    assert route is not None and len(route) == 1 and math.dist(route[0], (700, 700)) == pytest.approx(30.0)
    assert inside_route(region, (100, 100), (1400, 1400)) is None     # (1400, 1400) lies outside
    square = Region(((0, 0), (500, 0), (500, 500), (0, 500)))
    assert inside_route(square, (10, 10), (490, 490)) == []


def test_a_transit_heads_for_the_inward_corner_until_the_goal_is_in_sight():
    router = InsideRouter(Region(L_SHAPE))
    corner = (700 - 30 / math.sqrt(2), 700 - 30 / math.sqrt(2))
    assert router.next_point((1200, 300), (300, 1300)) == pytest.approx(corner)   # across the notch
    assert router.next_point((650, 650), (300, 1300)) == (300, 1300)             # round it: straight on
    assert router.next_point((1200, 300), (300, 300)) == (300, 300)              # inside all the way
    square = InsideRouter(Region(((0, 0), (500, 0), (500, 500), (0, 500))))
    assert square.convex and square.next_point((10, 10), (490, 490)) == (490, 490)


def test_the_way_home_is_timed_round_the_inward_corner():
    from autonomy.safety import energy_to_return_wh
    from autonomy.search.geometry import way_m
    from autonomy.vehicles.base import VehicleState

    region = Region(L_SHAPE)
    corner = (700 - 30 / math.sqrt(2), 700 - 30 / math.sqrt(2))
    here, home = (1200.0, 300.0), (300.0, 1300.0)
    assert way_m(region, here, home) == pytest.approx(math.dist(here, corner) + math.dist(corner, home))
    assert way_m(region, here, (300.0, 300.0)) == pytest.approx(900.0)     # in sight: straight
    assert way_m(None, here, home) == pytest.approx(math.dist(here, home))
    st = VehicleState(time_s=0.0, x=here[0], y=here[1], depth=0.0)
    straight = energy_to_return_wh(st, home, 1.3, 40.0, 22.8)
    round_corner = energy_to_return_wh(st, home, 1.3, 40.0, 22.8, region)
    assert round_corner / straight == pytest.approx(way_m(region, here, home) / math.dist(here, home))
    far, near = VehicleState(time_s=0.0, x=1400.0, y=650.0, depth=0.0), (650.0, 1400.0)   # across the notch
    assert energy_to_return_wh(far, near, 1.3, 40.0, 22.8, region) > 1.3 * energy_to_return_wh(far, near, 1.3, 40.0, 22.8)


U_SHAPE = ((0, 0), (1500, 0), (1500, 1500), (1100, 1500), (1100, 400), (400, 400), (400, 1500), (0, 1500))
RIVER = ((0, 0), (3000, 0), (3000, 2000), (2700, 2000), (2700, 300), (0, 300))   # a bend, 300 m wide


def test_going_back_in_aims_inside_a_region_whose_centroid_is_outside():
    u = Region(U_SHAPE)
    assert not u.contains(750, 850)   # the centroid lies in the gap
    for p in [(750, 850), (1090, 900), (-20, 700), (1550, 1200)]:
        q = u.nearest_inside(*p, 10.0)
        assert u.contains(*q) and u.distance_inside(*q) >= 10.0 and math.dist(p, q) < 400
    assert u.nearest_inside(1090, 900, 10.0) == pytest.approx((1115.0, 900.0))   # square to the edge
    river = Region(RIVER)
    assert river.nearest_inside(2698, 1759, 10.0) == pytest.approx((2715.0, 1759.0))


def test_a_reflex_corner_is_found_by_its_turn_whatever_the_point_test_says_of_the_vertex():
    river = Region(RIVER)
    assert not is_convex(river) and is_convex(Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500))))
    corner = (2700 + 30 / math.sqrt(2), 300 - 30 / math.sqrt(2))
    assert InsideRouter(river).next_point((2744, 1789), (150, 150)) == pytest.approx(corner)


def test_nested_rows_are_split_where_they_would_cross_a_notch():
    from autonomy.config import load_mission
    from autonomy.search.state import SearchState

    notch = Region(((0, 0), (1500, 0), (1500, 1500), (850, 1500), (850, 500), (750, 500), (750, 1500), (0, 1500)))
    params = load_mission(__import__("conftest").ROOT / "trees" / "chesapeake_2019.toml").search
    s = SearchState(params, (600.0, 1000.0), notch)
    key = (0, *s.bins.index(0, 800.0, 1000.0))      # a 150 m bin over the 100 m notch
    rows = s.nested_rows(key)
    assert rows and all(segment_inside(notch, a, b) for a, b, _ in rows)
    assert len({round(a[1]) for a, _, _ in rows}) < len(rows)   # some rows are two lines, one each side
    # a block whose east side lies in the notch, its wall on a bin's centre: no piece of a row is
    # left that clips to nothing beyond the wall (the vehicle was sent there, and back in, until
    # the not-following guard ended the mission)
    wall = Region(((0, 0), (1500, 0), (1500, 1500), (875, 1500), (875, 500), (725, 500), (725, 1500), (0, 1500)))
    s2 = SearchState(params, (550.0, 900.0), wall)
    fine = (1, *s2.bins.index(1, 700.0, 1000.0))
    for a, b, _ in s2.nested_rows(fine):
        assert wall.distance_inside(*a) >= 15.0 - 1e-9 and wall.distance_inside(*b) >= 15.0 - 1e-9, (a, b)
    # a star's narrow tip, where a row has no point 15 m inside: the row is not flown (its end lay
    # on the edge, and the way to it outside)
    star = Region(((800.0, 1550.0), (707.3, 1085.3), (359.2, 1406.8), (557.3, 976.3), (86.7, 1031.8), (500.0, 800.0),
                   (86.7, 568.2), (557.3, 623.7), (359.2, 193.2), (707.3, 514.7), (800.0, 50.0), (892.7, 514.7),
                   (1240.8, 193.2), (1042.7, 623.7), (1513.3, 568.2), (1100.0, 800.0), (1513.3, 1031.8),
                   (1042.7, 976.3), (1240.8, 1406.8), (892.7, 1085.3)))
    s3 = SearchState(params, (800.0, 1400.0), star)
    tip = (1, *s3.bins.index(1, 287.5, 1000.0))
    rows = s3.nested_rows(tip)
    assert rows and all(star.distance_inside(*a) >= 15.0 - 1e-9 and star.distance_inside(*b) >= 15.0 - 1e-9
                        for a, b, _ in rows)
    square = SearchState(params, (600.0, 1000.0), Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500))))
    assert len(square.nested_rows(key)) == 9                  # one line a row where nothing is in the way


def test_region_exit_distance_and_containment():
    square = Region(((0, 0), (100, 0), (100, 100), (0, 100)))
    assert square.contains(50, 50) and not square.contains(150, 50)
    assert square.exit_distance((50, 50), (1, 0)) == pytest.approx(50)
    assert square.exit_distance((50, 50), (0, -1)) == pytest.approx(50)
    assert square.distance_inside(10, 50) == pytest.approx(10)
    assert square.distance_inside(-10, 50) == pytest.approx(-10)


def test_pattern_angles_map_to_compass_headings():
    assert pattern_to_compass(0.0) == pytest.approx(math.pi / 2)   # east
    assert pattern_to_compass(math.pi / 2) == pytest.approx(0.0)   # north
    assert pattern_to_compass(math.pi) == pytest.approx(3 * math.pi / 2)  # west


def test_guidance_steers_back_onto_the_track_line():
    line = Target(b=(0.0, 100.0), a=(0.0, 0.0), depth=3.0, speed=1.3)
    on = follow(line, 0.0, 50.0)
    assert on.heading == pytest.approx(0.0) and on.depth == 3.0 and on.speed == 1.3
    west = follow(line, -20.0, 50.0)  # left of a northbound line: steer right (east of north)
    assert 0 < west.heading < math.pi / 2
    east = follow(line, 20.0, 50.0)
    assert 3 * math.pi / 2 < east.heading < 2 * math.pi
    assert cross_track_error(-20.0, 50.0, (0, 0), (0, 100)) == pytest.approx(20.0)
    direct = follow(Target(b=(100.0, 0.0), depth=1.0, speed=1.0), 0.0, 0.0)
    assert direct.heading == pytest.approx(math.pi / 2)


def test_the_range_check_counts_the_way_round_a_u_to_its_far_arm():
    from types import SimpleNamespace

    from autonomy.errors import UserError
    from autonomy.mission import check_range
    from autonomy.search.geometry import far_corner_round_trip_m

    u = Region(U_SHAPE)
    start = (200.0, 1400.0)                        # the top of the west arm; (1500, 1500) tops the east arm
    straight = 2 * max(math.dist(start, v) for v in U_SHAPE)
    way = far_corner_round_trip_m(u, start, start, 15.0)
    assert way > 1.5 * straight                    # to (1500, 1500): down the west arm, along the base, up the east
    mission = SimpleNamespace(region=u, start=start, recovery=start, path="u.toml")
    check_range(mission, way + 1.0, 40.0)          # in range
    with pytest.raises(UserError, match="out to its far corner and back to recovery is 5"):
        check_range(mission, 0.5 * (straight + way), 40.0)   # straight lines would fit; the way round does not
    square = Region(((0, 0), (500, 0), (500, 500), (0, 500)))
    assert far_corner_round_trip_m(square, (0.0, 0.0), (0.0, 0.0), 15.0) == pytest.approx(2 * math.hypot(500, 500))
