"""The robust search's ingredients (autonomy/search/robust.py), each on the situation it is for."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autonomy.search.geometry import Region
from autonomy.search.params import SearchParams
from autonomy.search.plans import line_should_end
from autonomy.search.robust import (
    Maximum,
    evidence_direction,
    line_should_end_relative,
    plan_fits,
    quadrant_direction,
    quadrant_order,
    rank_maxima,
    spacing_for_time_left,
    survey_time_s,
    unexplained_maxima,
)
from autonomy.search.state import QUADRANTS, SearchState


def test_quadrant_diagonals_point_into_their_quadrants():
    dirs = {q: quadrant_direction(q) for q in QUADRANTS}
    assert sorted((round(x, 3), round(y, 3)) for x, y in dirs.values()) == sorted(
        (sx * 0.707, sy * 0.707) for sx in (-1, 1) for sy in (-1, 1))


@pytest.mark.parametrize("readings, current, expect", [
    ([(950.0, 1020.0, 40.0), (900.0, 950.0, 12.0)], None, (1, 1)),          # strong readings NE of the corner
    ([(820.0, 780.0, 30.0)], None, (-1, -1)),                               # SW
    ([(905.0, 895.0, 6.0)], (0.05, 0.0), (-1, -1)),                        # weak SE hit, current east: source up-current (W)
])
def test_the_first_quadrant_is_the_one_the_evidence_points_to(readings, current, expect):
    corner = (900.0, 900.0)
    d = evidence_direction(corner, readings, plume_t=5.0, current=current, current_weight=2.0)
    first = quadrant_order(QUADRANTS, d)[0]
    qx, qy = quadrant_direction(first)
    assert (math.copysign(1, qx), math.copysign(1, qy)) == expect


def test_without_evidence_the_paper_order_is_kept():
    assert evidence_direction((0.0, 0.0), [(10.0, 10.0, 2.0)], plume_t=5.0) is None
    assert quadrant_order(QUADRANTS, None) == list(QUADRANTS)


def test_relative_line_end_stops_a_line_past_the_core_of_a_broad_plume():
    broad = [30.0, 45.0, 60.0, 48.0, 25.0, 18.0]       # all above plume_t = 5
    assert not line_should_end(broad, 5.0, 2, 2)       # the paper's rule never ends it
    assert line_should_end_relative(broad, 5.0, 60.0, 2, 2)
    assert not line_should_end_relative(broad[:4], 5.0, 60.0, 2, 2)   # still near the core
    # a weak plume: the same as the paper's rule
    weak = [8.0, 6.0, 4.0, 3.0]
    assert line_should_end_relative(weak, 5.0, 8.0, 2, 2) == line_should_end(weak, 5.0, 2, 2) is True
    assert not line_should_end_relative([float("nan"), float("nan")], 5.0, 60.0, 2, 2)


def test_a_survey_is_planned_only_when_it_and_the_way_home_fit():
    legs = [((0.0, 0.0), (130.0, 0.0)), ((130.0, 13.0), (0.0, 13.0))]
    t = survey_time_s(legs, (0.0, -100.0), 1.3)
    assert t == pytest.approx((100 + 130 + 13 + 130) / 1.3 + 60)
    assert plan_fits(1000.0, 1000.0 + t * 1.3 + 130, t, 100.0, 1.3)
    assert not plan_fits(1000.0, 1000.0 + t, t, 100.0, 1.3)


def test_a_coarse_survey_shrinks_when_time_runs_short():
    # a 450 m block at 50 m: 9 lines of 450 m = 3115 s + turns at 1.3 m/s
    assert spacing_for_time_left(50.0, 450.0, 4000.0, 1.3, 16.7) == 50.0
    assert spacing_for_time_left(50.0, 450.0, 1500.0, 1.3, 16.7) == 150.0
    assert spacing_for_time_left(50.0, 450.0, 100.0, 1.3, 16.7) is None


def test_unexplained_maxima_are_those_far_away_and_nearly_as_strong():
    ms = [Maximum(100, 100, 50, 30, 20), Maximum(130, 100, 70, 40, 20), Maximum(600, 700, 45, 20, 9),
          Maximum(900, 200, 20, 10, 9), Maximum(800, 800, 58, 35, 12)]
    out = unexplained_maxima(ms, (120.0, 100.0), 60.0, separation_m=150.0, fraction=0.7)
    assert [(m.x, m.y) for m in out] == [(800, 800), (600, 700)]


def test_maxima_within_the_noise_are_ranked_by_their_mean():
    a, b, c = Maximum(0, 0, 25.5, 12.0, 30), Maximum(100, 0, 25.2, 19.0, 30), Maximum(200, 0, 18.0, 17.0, 30)
    assert rank_maxima([a, b, c], noise_sd=0.3)[:2] == [b, a]          # a 0.3 difference is noise
    assert rank_maxima([a, b, c], noise_sd=0.01)[:2] == [a, b]         # with a quiet sensor it is not
    assert rank_maxima([a, b, c], noise_sd=0.3)[-1] == c               # a clear gap is never a tie


# -- the steps over the search state, and the tree --------------------------------------------
ROOT = Path(__file__).resolve().parent.parent


def _state() -> SearchState:
    p = SearchParams(plume_t=5.0, profile_bin=0.66, profile_min_depth=0.7, profile_max_depth=5.6)
    s = SearchState(p, (750.0, 300.0), Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500))))
    s.survey_depth = 3.0
    return s


def test_order_quadrants_puts_the_evidenced_quadrant_last_on_the_stack_once():
    from autonomy.search import robust

    s = _state()
    s.detections.append({"corner": (750.0, 600.0)})
    s.quadrants.extend(s.quadrant_lawnmowers((750.0, 600.0), 3.0))
    assert s.quadrants[-1].name == "DL(90,180)"                         # the paper flies this one first
    s.observations += [(10.0, 800.0, 650.0, 3.0, 30.0, 0.0, -0.05), (11.0, 700.0, 560.0, 3.0, 1.0, 0.0, -0.05)]
    robust.order_quadrants(s)
    qx, qy = quadrant_direction((s.quadrants[-1].along_deg, s.quadrants[-1].across_deg))
    assert qx > 0 and qy > 0                                           # NE: the strong reading, up-current (north)
    before = [q.name for q in s.quadrants]
    s.observations.append((12.0, 600.0, 500.0, 3.0, 90.0, 0.0, 0.0))
    robust.order_quadrants(s)
    assert [q.name for q in s.quadrants] == before                     # once per detection


def test_final_survey_is_committed_when_only_it_fits_before_the_timeout():
    from autonomy.search import robust

    s = _state()
    for x, y, v in ((700.0, 700.0, 20.0), (860.0, 700.0, 40.0), (1000.0, 700.0, 10.0)):
        s.bins.add_sample(x, y, v)
    need = robust.time_needed_s(robust.chain_length_m(3 * 25.0, 25.0), 1.3)
    assert robust.final_survey_due(s, 0.0, 12600.0).status == "failure"        # plenty of time
    step = robust.final_survey_due(s, 12600.0 - need * 1.2, 12600.0)
    assert step.status == "success" and s.robust["final_around"] == s.bins.centre((0, 5, 4))
    assert s.decisions[-1].kind == "commit_final"


def test_after_localizing_a_strong_unexplained_maximum_is_checked_if_it_fits():
    from autonomy.search import robust
    from autonomy.search.plans import NestedLawnmower

    s = _state()
    s.bins.add_sample(820.0, 920.0, 60.0)        # the localized source's level-0 bin
    s.bins.add_sample(300.0, 1200.0, 55.0)       # far away, nearly as strong: unexplained
    s.bins.add_sample(1300.0, 200.0, 10.0)       # far away, weak: explained away as a patch
    plan = NestedLawnmower((1, 16, 18), [(2, 49, 55)], (810.0, 910.0), 150.0, [], 3.0, 1.3, (0.0, 0.0))
    s.bins.partition((1, 16, 18))
    s.bins.add_sample(820.0, 920.0, 60.0)
    s.bins.add_sample(820.0, 920.0, 61.0)
    s.final_plans.append(plan)
    assert s.sources and robust.robust_finished(s, 3000.0, 12600.0).status == "failure"
    step = robust.pick_robust_maximum(s, 0.3, 3000.0, 12600.0)
    assert step.status == "success" and s.bins.centre(s.selected) == (375.0, 1275.0)
    s.selected = None
    assert robust.robust_finished(s, 12000.0, 12600.0).status == "success"     # no time left for it


def test_the_robust_tree_and_its_ablations_check_and_differ_by_one_ingredient():
    from autonomy.tree import check_tree

    trees = [ROOT / "trees" / "robust_search.xml", *sorted((ROOT / "trees" / "ablation").glob("robust_no_*.xml"))]
    assert len(trees) == 7
    base = trees[0].read_text()
    for t in trees:
        check_tree(t)
        if t is not trees[0]:
            assert t.read_text() != base
