"""Algorithm 2's dynamic lawnmower (Fig. 4 section logic) and the nested lawnmower (Fig. 5)."""

import itertools
import math

import pytest

from autonomy.search.geometry import Region
from autonomy.search.params import SearchParams
from autonomy.search.plans import DynamicLawnmower, Observation, line_should_end
from autonomy.search.state import SearchState


def test_section_rule_needs_min_sections_then_limit_below_threshold_and_decreasing():
    # Fig. 4-like averages on one track line, plume_t = 10
    assert not line_should_end([20, 30], 10, min_sections=3, sections_limit=2)
    assert not line_should_end([20, 30, 8], 10, 3, 2)        # only one section below
    assert line_should_end([20, 30, 8, 3], 10, 3, 2)         # two below and decreasing
    assert not line_should_end([20, 30, 3, 8], 10, 3, 2)     # below but increasing
    assert not line_should_end([20, 3, 3], 10, 3, 2)         # equal is not decreasing
    assert not line_should_end([5, 4], 10, 3, 2)             # below min_sections
    assert line_should_end([5, 4, 2], 10, 3, 3)
    assert not line_should_end([5, 12, 2], 10, 3, 3)          # one of the last three above
    # sections without valid data are not read as low readings
    assert not line_should_end([20, math.nan, 5], 10, 3, 2)
    assert line_should_end([20, math.nan, 6, 5], 10, 3, 2)


def fly_line(dl, xs_ys_values, log):
    for k, (x, y, v) in enumerate(xs_ys_values):
        dl.update(Observation(float(k), x, y, 3.0, v), log)


def sections(values, spacing=150.0, step=1.0, x=75.0, y0=0.0, sign=1):
    """Points along a north(+)/south(-) line with a constant value per section."""
    out = []
    for s, v in enumerate(values):
        y = y0 + sign * s * spacing
        for k in range(int(spacing / step)):
            out.append((x, y + sign * (k + 0.5) * step, v))
    return out


def make_dl(**kw):
    args = {"corner": (0.0, 0.0), "depth": 3.0, "along_deg": 90.0, "across_deg": 0.0, "spacing": 150.0,
            "plume_t": 10.0, "min_sections": 3, "sections_limit": 2, "speed": 1.3}
    args.update(kw)
    return DynamicLawnmower(**args)


def test_dynamic_lawnmower_starts_half_a_spacing_across_from_the_corner():
    dl = make_dl()
    assert dl.origin == pytest.approx((75.0, 0.0))
    t = dl.target()
    assert t.b == pytest.approx((75.0, 0.0)) and t.a is None and t.depth == 3.0


def test_track_line_ends_by_the_section_rule_then_crosses_and_reverses():
    log = []
    dl = make_dl()
    dl.update(Observation(0, 75.0, 0.5, 3.0, 1.0), lambda *a: log.append(a))
    assert dl.phase == "line"
    fly_line(dl, sections([20, 30, 25, 8, 3, 1, 1]), lambda *a: log.append(a))
    assert dl.section_means_history[0] == [20, 30, 25, 8, 3]
    assert dl.phase == "cross" and not dl.done
    # next line starts one spacing across (east) from where the line ended, heading south
    assert dl.origin == pytest.approx((225.0, 750.0), abs=1.5)
    assert dl.direction == -1
    assert any("2 sections below plume_t=10 and decreasing" in a[1] for a in log)


def test_a_line_heading_back_ends_at_the_quadrant_edge_regardless():
    log = lambda *a: None
    dl = make_dl(min_sections=20)  # the section rule can never end a line here
    dl.update(Observation(0, 75.0, 0.5, 3.0, 1.0), log)
    fly_line(dl, sections([20, 30, 25]), log)  # no region, rule disabled: the line goes on
    assert dl.phase == "line"
    dl2 = make_dl(region=Region(((0, -500), (1000, -500), (1000, 470), (0, 470))), edge_margin_m=20.0)
    dl2.update(Observation(0, 75.0, 0.5, 3.0, 1.0), log)
    fly_line(dl2, sections([20, 30, 25, 25]), log)
    assert dl2.section_means_history[0][:3] == [20, 30, 25]
    assert dl2.lines_flown[0][1][1] == pytest.approx(450.0, abs=1.5)  # 470 m edge less the margin
    # the return line heads south and ends on the quadrant edge y = 0 although its plume is strong
    assert dl2.direction == -1
    dl2.phase = "line"
    back = sections([40, 40, 40, 40], x=225.0, y0=450.0, sign=-1)
    fly_line(dl2, back, log)
    assert len(dl2.section_means_history) == 2
    assert dl2.lines_flown[1][1][1] == pytest.approx(0.0, abs=1.5)


def test_a_track_line_whose_max_is_below_plume_t_ends_the_survey():
    logs = []
    dl = make_dl()
    dl.update(Observation(0, 75.0, 0.5, 3.0, 1.0), lambda *a: logs.append(a))
    fly_line(dl, sections([5, 6, 4, 2]), lambda *a: logs.append(a))
    assert dl.done
    assert logs[-1][0] == "survey_end"


@pytest.mark.parametrize("along,across,first_dir,shift", [
    (90, 0, (0, 1), (1, 0)), (-90, 0, (0, -1), (1, 0)),
    (-90, 180, (0, -1), (-1, 0)), (90, 180, (0, 1), (-1, 0))])
def test_the_four_quadrants_point_along_and_across_as_in_the_paper(along, across, first_dir, shift):
    dl = make_dl(along_deg=along, across_deg=across)
    assert dl.u_al == pytest.approx(first_dir, abs=1e-12)
    assert dl.u_ac == pytest.approx(shift, abs=1e-12)
    assert dl.origin == pytest.approx((shift[0] * 75.0, shift[1] * 75.0), abs=1e-9)


def search_state():
    p = SearchParams(plume_t=10, profile_bin=0.66, profile_min_depth=0.5, profile_max_depth=5.5)
    return SearchState(p, (750.0, 300.0), Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500))))


def test_nested_lawnmower_flies_one_line_per_row_of_nested_bins_at_one_third_spacing():
    s = search_state()
    s.survey_depth = 3.0
    plan = s.nested_survey((0, 4, 7))
    assert plan.spacing == pytest.approx(50.0)
    assert len(plan.legs) == 9
    ys = sorted(a[1] for a, b, _ in plan.legs)
    assert ys == pytest.approx([6 * 150 + 25 + 50 * r for r in range(9)])  # row centres
    for a, b, keys in plan.legs:
        assert abs(a[0] - b[0]) == pytest.approx(450.0)      # covers the maximum and its neighbours
        assert len(keys) == 9
    # boustrophedon: consecutive lines run opposite ways
    dirs = [math.copysign(1, b[0] - a[0]) for a, b, _ in plan.legs]
    assert all(d1 != d2 for d1, d2 in itertools.pairwise(dirs))
    assert plan.contains(600.0, 1000.0) and not plan.contains(400.0, 1000.0)


def test_bins_already_surveyed_at_that_resolution_are_not_flown_again():
    s = search_state()
    s.survey_depth = 3.0
    first = s.nested_survey((0, 4, 7))
    for _, _, keys in first.legs:
        s.bins.mark_surveyed(keys)
    # the neighbouring maximum's block overlaps two thirds of the first one
    second = s.nested_survey((0, 5, 7))
    flown = {k for _, _, keys in second.legs for k in keys}
    assert flown and not flown & s.bins.surveyed
    assert all(abs(a[0] - b[0]) == pytest.approx(150.0) for a, b, _ in second.legs)


def test_nested_rows_are_clipped_to_the_region():
    s = search_state()
    s.survey_depth = 3.0
    plan = s.nested_survey((0, 0, 4))  # on the west edge: a third of the block is outside
    for a, b, keys in plan.legs:
        assert min(a[0], b[0]) >= 0.0
        assert len(keys) == 6


def test_a_vent_exactly_on_the_final_blocks_edge_is_inside_despite_float_corners():
    pl = search_state()
    pl.survey_depth = 3.0
    pl.bins.partition((0, -2, 3))           # level-1 bins around (-300, 450)
    plan = pl.nested_survey((1, -4, 10))     # level-2 block: its west edge is -15 x 16.67 m
    x0, y0 = plan.block_sw
    assert x0 != -250.0 and x0 == pytest.approx(-250.0)   # the corner carries the float error
    assert plan.contains(-250.0, y0 + 10.0)               # a vent on that edge counts as inside
    east = pl.bins.corner((2, -6, 30))[0]                 # the nominal east edge, -6 x 16.67 m
    assert east == -100.0 and x0 + plan.block_side < -100.0   # the float east edge falls short of it
    assert plan.contains(-100.0, y0 + 10.0)               # a vent on that edge counts as inside
    assert not plan.contains(-250.01, y0 + 10.0)          # a centimetre outside does not
    assert not plan.contains(-99.99, y0 + 10.0)


def test_with_the_relative_rule_a_line_in_a_broad_plume_ends_past_its_core():
    log = lambda *a: None
    broad = sections([40, 60, 80, 50, 30, 20, 15, 12])       # above plume_t = 10 everywhere
    paper = make_dl()
    paper.update(Observation(0, 75.0, 0.5, 3.0, 1.0), log)
    fly_line(paper, broad, log)
    assert paper.phase == "line" and not paper.section_means_history     # the paper's rule never ends it
    robust = make_dl()
    robust.relative_fraction = 0.5
    robust.update(Observation(0, 75.0, 0.5, 3.0, 1.0), log)
    fly_line(robust, broad, log)
    assert robust.section_means_history[0] == [40, 60, 80, 50, 30, 20]   # 30, 20 < 40 = half of 80, falling
    assert robust.phase == "cross"
