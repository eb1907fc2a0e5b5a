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
    survey_time_s,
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
    assert not plan_fits(1000.0, 1000.0 + t * 1.3 + 130, t, 100.0, 1.3, home_speed=0.5)   # 200 s home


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


def test_a_committed_final_survey_gives_up_the_refinement_it_interrupts():
    # Seed 1, world 3 before the fix: once the committed final survey localized, the interrupted
    # refinement still stood as "selected", read as an unexplained maximum's check under way, and
    # was flown on (explained or not) until the timeout struck.
    from autonomy.search import robust
    from autonomy.search.plans import NestedLawnmower

    s = _state()
    for x, y, v in ((700.0, 700.0, 20.0), (860.0, 700.0, 40.0), (1000.0, 700.0, 10.0)):
        s.bins.add_sample(x, y, v)
    s.selected = (0, 5, 4)                       # its 50 m refinement under way
    need = robust.time_needed_s(robust.chain_length_m(3 * 25.0, 25.0), 1.3)
    assert robust.final_survey_due(s, 12600.0 - need * 1.2, 12600.0).status == "success"
    assert s.selected is None and "given up" in s.decisions[-1].text
    s.final_plans.append(NestedLawnmower((1, 17, 13), [], (825.0, 625.0), 150.0, [], 3.0, 1.3, (0.0, 0.0)))
    s.bins.partition((1, 17, 13))
    s.bins.add_sample(860.0, 700.0, 41.0)
    assert robust.unexplained_key(s, 12600.0 - need * 0.2, 12600.0) is None
    assert robust.robust_finished(s, 12600.0 - need * 0.2, 12600.0).status == "success"


def test_a_final_survey_committed_while_its_bins_contour_is_closed_is_not_that_closing():
    # Seed 2, world 105, with two quadrants flown first: the final survey was committed while the
    # contour of its own 50 m bin was being closed; the closing survey (at 50 m) then completed
    # and was taken for the final survey: "localized" with no candidate.
    from autonomy.search import steps
    from autonomy.search.plans import Observation

    s = _state()
    for x, y, v in ((700.0, 700.0, 20.0), (860.0, 700.0, 40.0), (1000.0, 700.0, 10.0)):
        s.bins.add_sample(x, y, v)
    s.bins.partition((0, 5, 4))
    key = s.final_survey_key(825.0, 675.0)
    closing = s.nested = s.closing_survey(key, [(key[0], key[1] + 1, key[2] + dj) for dj in (-1, 0, 1)])
    assert closing.maximum == key and closing.closing
    step = steps.fly_final_survey(s, Observation(0.0, 825.0, 675.0, 3.0, 40.0), s.bins.centre(key))
    assert step.status == "running"
    assert s.nested is not closing and not s.nested.closing
    assert s.nested.spacing <= s.params.final_spacing and s.decisions[-1].kind == "refine"


def _localized_with_an_unexplained_maximum() -> SearchState:
    """Localized near (820, 920), with an unexplained maximum nearly as strong at (375, 1275)."""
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
    return s


def test_after_localizing_a_strong_unexplained_maximum_is_checked_if_it_fits():
    from autonomy.search import robust

    s = _localized_with_an_unexplained_maximum()
    s.bins.add_sample(980.0, 920.0, 62.0)        # stronger still, but 160 m from the source: explained
    assert s.sources and robust.robust_finished(s, 3000.0, 12600.0).status == "failure"
    step = robust.pick_robust_maximum(s, 0.3, 3000.0, 12600.0)
    assert step.status == "success" and s.bins.centre(s.selected) == (375.0, 1275.0)
    s.selected = None
    assert robust.robust_finished(s, 12000.0, 12600.0).status == "success"     # no time left for it
    # the check fits only if the way back to the recovery point fits after it (seed 2, world 159:
    # a check begun with time for itself alone came home 57 s after the timeout)
    far = robust.time_needed_s(robust.chain_length_m(s.bins.spacing(0), 25.0) + math.dist(s.xy, (375.0, 1275.0)), 1.3)
    now = 12600.0 - far - 100.0
    assert robust.unexplained_key(s, now, 12600.0) is not None
    assert robust.unexplained_key(s, now, 12600.0, home=(1200.0, 1275.0)) is None       # 100 s left, 825 m home
    assert robust.unexplained_key(s, now, 12600.0, home=(375.0, 1275.0 - 120.0)) is not None   # 92 s home
    assert robust.robust_finished(s, now, 12600.0, home=s.start).status == "success"    # 1,050 m home: no time
    # the way home is flown at the return speed, not the survey speed: 120 m at 0.5 m/s is 240 s
    assert robust.unexplained_key(s, now, 12600.0, home=(375.0, 1155.0), home_speed=0.5) is None
    assert robust.pick_robust_maximum(s, 0.3, now, 12600.0, home=(375.0, 1155.0), home_speed=0.5).status == "failure"


def test_a_finer_maximum_is_explained_only_within_its_own_levels_reach():
    """A 50 m maximum 100 m from the localized source lies beyond the 150 m final block its source
    was surveyed in: unexplained, where the coarse level's 225 m had explained it. At 50 m it is
    the source's own."""
    from autonomy.search import robust

    s = _localized_with_an_unexplained_maximum()
    s.bins.stats.pop((0, 2, 8))                     # only the finer maximum is left to check
    s.bins.partition((0, 5, 6))                     # 50 m bins around the source's coarse bin
    for x, v in ((825.0, 61.0), (875.0, 20.0), (925.0, 58.0), (975.0, 20.0)):
        s.bins.add_sample(x, 925.0, v)
    key = robust.unexplained_key(s, 3000.0, 12600.0)
    assert key == (1, 18, 18) and s.bins.centre(key) == (925.0, 925.0)
    s.visited.add(key)
    s.bins.add_sample(875.0, 975.0, 59.0)           # another, 71 m from the source: its own
    assert robust.unexplained_key(s, 3000.0, 12600.0) is None


@pytest.mark.parametrize("return_speed, expect", [(1.3, "SUCCESS"), (0.5, "FAILURE")])
def test_the_tree_times_the_way_home_at_the_missions_return_speed(tmp_path, return_speed, expect):
    # the check is begun only if the way home fits after it, flown as ReturnToRecovery flies it
    import py_trees

    from autonomy.safety import GpsSurfacing, MissionStatus, RegionMonitor
    from autonomy.search import robust
    from autonomy.tree import load_tree
    from autonomy.vehicles.base import VehicleState

    s = _localized_with_an_unexplained_maximum()
    home = (375.0, 1155.0)                        # 120 m from the maximum: 92 s at 1.3 m/s, 240 s at 0.5
    far = robust.time_needed_s(robust.chain_length_m(s.bins.spacing(0), 25.0) + math.dist(s.xy, (375.0, 1275.0)), 1.3)
    xml = tmp_path / "pick.xml"
    xml.write_text('<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
                   '<PickRobustMaximum search="{search}" state="{vehicle_state}" status="{status}" '
                   'maximum="{maximum}"/></BehaviorTree></root>')
    py_trees.blackboard.Blackboard.clear()
    root = load_tree(xml)
    bb = py_trees.blackboard.Client(name="test")
    for key in ("vehicle_state", "search", "status"):
        bb.register_key(key=f"/{key}", access=py_trees.common.Access.WRITE)
    bb.set("/search", s)
    bb.set("/status", MissionStatus(gps=GpsSurfacing(1e9, 60.0), region=RegionMonitor(None, 0, 0, 0),
                                    timeout_s=12600.0, recovery=home, reserve_wh=0.0,
                                    return_speed=return_speed, link_stale_s=1e9))
    bb.set("/vehicle_state", VehicleState(time_s=12600.0 - far - 200.0, x=s.xy[0], y=s.xy[1], depth=3.0))
    root.tick_once()
    assert root.status.name == expect


def test_the_robust_tree_and_its_ablations_check_and_differ_by_one_ingredient():
    import importlib.util

    from autonomy.tree import check_tree

    spec = importlib.util.spec_from_file_location("make_ablations", ROOT / "bench" / "make_ablations.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    robust = (ROOT / "trees" / "robust_search.xml").read_text()
    trees = sorted((ROOT / "trees" / "ablation").glob("robust_no_*.xml"))
    assert {t.stem.removeprefix("robust_no_") for t in trees} == set(gen.ABLATIONS)
    check_tree(ROOT / "trees" / "robust_search.xml")
    for t in trees:
        check_tree(t)
        text = t.read_text()
        assert text == gen.ablation(t.stem.removeprefix("robust_no_"), robust), \
            f"{t.name} is stale: run python bench/make_ablations.py"
        assert len(text.splitlines()) < len(robust.splitlines()) or "=\"0\"" in text or "false" in text
    variant = ROOT / "trees" / "robust_trail_head.xml"
    unbound = variant.read_text()
    assert unbound == gen.trail_head_variant(robust), \
        "robust_trail_head.xml is stale: run python bench/make_ablations.py"
    check_tree(variant)
    assert 'reach_bins="1"' in robust and 'maximum="{refine_at}"' in robust     # the bound head refines
    assert "<RefineFromTrailHead" in unbound and "reach_bins=" not in unbound
    without = (ROOT / "trees" / "ablation" / "robust_no_trail_head.xml").read_text()
    assert "<RefineFromTrailHead" not in without and "{refine_at}" not in without


def _final_survey(s: SearchState, x: float, y: float):
    """A completed final survey (level 2, 16.7 m bins) over the level-1 bin holding (x, y)."""
    key = s.final_survey_key(x, y)
    s.bins.partition(key)
    plan = s.nested_survey(key)
    s.final_plans.append(plan)
    return plan


def _fill(s: SearchState, plan, top: dict[tuple[int, int], float], background: float = 40.0,
          current: tuple[float, float] = (math.nan, math.nan)) -> None:
    """Two readings at the survey depth in every bin of ``plan``'s block, binned and observed:
    ``top`` (block column, row) -> value, else ``background``; ``current`` measured with each."""
    side = plan.block_side / 9
    for c in range(9):
        for r in range(9):
            x, y = plan.block_sw[0] + (c + 0.5) * side, plan.block_sw[1] + (r + 0.5) * side
            v = top.get((c, r), background)
            for k in range(2):
                s.bins.add_sample(x, y, v)
                s.observations.append((float(len(s.observations)), x + 2.0 * k, y, plan.depth, v, *current))
    plan.done = True


def test_the_source_is_estimated_from_the_top_moved_toward_its_up_current_edge():
    s = _state()
    plan = _final_survey(s, 810.0, 910.0)
    flat = {(c, 4): 99.0 + 0.2 * c for c in range(2, 7)}                    # a flat top, columns 2..6
    _fill(s, plan, {**flat, (7, 4): 60.0}, current=(0.05, 0.0))             # the water flows east
    side = plan.block_side / 9
    col = lambda c: plan.block_sw[0] + (c + 0.5) * side                     # noqa: E731
    assert s.best_in(plan)["x"] == pytest.approx(col(6))                    # the paper's reading: the best bin
    s.top_fraction, s.up_current = 0.1, 0.0
    s._estimates.clear()
    est = s.best_in(plan)
    assert est["x"] == pytest.approx(col(4) + 1.0, abs=1.0) and est["y"] == pytest.approx(plan.block_sw[1] + 4.5 * side)
    assert est["top_readings"] == 10 and est["value"] == pytest.approx(99.0 + 0.2 * 6)
    s.up_current = 0.5
    s._estimates.clear()
    moved = s.best_in(plan)["x"]
    assert col(2) < moved < col(4) - 0.25 * side                             # west: up-current of the centre
    assert s.candidates()[0]["x"] == pytest.approx(moved)                   # the summary's first candidate
    still = SearchState(s.params, s.start, s.region)                         # no current measured: no move
    still.survey_depth, still.top_fraction, still.up_current = 3.0, 0.1, 0.5
    calm = _final_survey(still, 810.0, 910.0)
    _fill(still, calm, {**flat, (7, 4): 60.0})
    assert still.best_in(calm)["x"] == pytest.approx(col(4) + 1.0, abs=1.0)


def test_a_re_centred_block_places_only_its_own_source():
    """Two sources localized far apart; the first's final survey is re-centred. The readings of
    the block it replaced still place the first source, and never the second."""
    s = _state()
    s.top_fraction = 0.1
    first = _final_survey(s, 810.0, 910.0)
    _fill(s, first, {(8, 4): 100.0}, background=30.0)
    again = _final_survey(s, 860.0, 910.0)        # the block re-centred one 50 m bin east
    s.final_plans.remove(again)
    s.final_plans[s.final_plans.index(first)] = again
    again.replaces = first
    second = _final_survey(s, 310.0, 310.0)       # another source, 850 m away, weaker
    _fill(s, second, {(4, 4): 60.0}, background=20.0)
    assert s.blocks_of(again) == (again, first) and s.blocks_of(second) == (second,)
    est = s.best_in(second)
    assert second.contains(est["x"], est["y"])
    assert s.best_in(again)["x"] == pytest.approx(first.block_sw[0] + 8.5 * first.block_side / 9, abs=3.0)


def test_a_top_at_the_block_edge_is_surveyed_again_centred_when_time_allows():
    from autonomy.search import robust
    from autonomy.search.plans import Observation

    s = _state()
    HOME = (900.0, 1450.0)                        # the recovery point, about 450 m from the block
    s.top_fraction = 0.1
    plan = _final_survey(s, 810.0, 910.0)
    _fill(s, plan, {(8, 4): 100.0, (8, 5): 99.0, (7, 4): 70.0})
    assert robust.estimate_margin_m(s) < plan.block_side / 9
    assert robust.estimate_inside(s, 12500.0, 12600.0, HOME).status == "success"   # no time left
    assert robust.estimate_inside(s, 6000.0, 12600.0, HOME).status == "failure"
    # the time asked for is that of the lines to fly from where the vehicle is (here all 9 rows of
    # the new block, 150 m each: about 1,450 s), not the 2,200 s guessed for any final survey:
    # with the way home, 2,600 s before the timeout fit, 1,600 s do not
    s.xy = (900.0, 1000.0)
    assert robust.estimate_inside(s, 10000.0, 12600.0, HOME).status == "failure"
    assert robust.estimate_inside(s, 11000.0, 12600.0, HOME).status == "success"
    assert robust.estimate_inside(s, 10000.0, 12600.0, (900.0, -500.0)).status == "success"  # 1.5 km home
    # ... and timed at the return speed: about 450 m at 0.3 m/s no longer fit in 2,600 s
    assert robust.estimate_inside(s, 10000.0, 12600.0, HOME, home_speed=0.3).status == "success"
    est = s.best_in(plan)
    step = robust.recentre_final_survey(s, Observation(6000.0, 800.0, 900.0, 3.0, 40.0))
    again = s.robust["recentre"]
    assert step.status == "running" and again.contains(est["x"], est["y"])
    assert min(est["x"] - again.block_sw[0], again.block_sw[0] + again.block_side - est["x"]) >= again.block_side / 3
    assert all(k not in s.bins.surveyed for leg in again.legs for k in leg[2])      # only rows not flown yet
    again.done = True
    assert robust.recentre_final_survey(s, Observation(6100.0, 900.0, 900.0, 3.0, 40.0)).status == "success"
    assert s.final_plan is again and s.blocks_of(again) == (again, plan) and s.decisions[-1].kind == "recentred"
    assert s.best_in(again) is not None                                    # the old block's bins still count
    s.robust["recentres"] = 2
    assert robust.estimate_inside(s, 6200.0, 12600.0, HOME).status == "success"   # spent


def test_a_re_centred_block_replaces_the_source_it_began_for_even_if_another_reads_strongest_by_then():
    """The reported source's final survey is re-centred; while it is flown, another source's
    readings grow stronger, so the strongest source reported changes. The new block still
    replaces the survey it was begun for, never the other source's."""
    from autonomy.search import robust
    from autonomy.search.plans import Observation

    s = _state()
    s.top_fraction, s.report_strongest = 0.1, True
    first = _final_survey(s, 810.0, 910.0)
    _fill(s, first, {(8, 4): 100.0, (8, 5): 99.0})           # its top at the block's east edge
    second = _final_survey(s, 310.0, 310.0)
    _fill(s, second, {(4, 4): 90.0})
    assert s.final_plan is first
    assert robust.recentre_final_survey(s, Observation(6000.0, 800.0, 900.0, 3.0, 40.0)).status == "running"
    again = s.robust["recentre"]
    _fill(s, second, {(4, 4): 120.0})                         # meanwhile the other source reads stronger
    assert s.final_plan is second
    again.done = True
    assert robust.recentre_final_survey(s, Observation(6100.0, 900.0, 900.0, 3.0, 40.0)).status == "success"
    assert s.final_plans == [again, second]
    assert s.blocks_of(again) == (again, first) and s.blocks_of(second) == (second,)


def test_the_second_look_recentres_an_estimate_off_the_centre_but_not_one_at_it():
    from autonomy.search import robust

    HOME = (900.0, 1450.0)
    s = _state()
    s.top_fraction = 0.1
    plan = _final_survey(s, 810.0, 910.0)
    _fill(s, plan, {(6, 4): 100.0, (6, 5): 99.0})          # the top two bins in from the east edge
    margin = robust.estimate_margin_m(s)
    assert plan.block_side / 9 * 1.5 < margin < plan.block_side / 2
    assert robust.estimate_inside(s, 6000.0, 12600.0, HOME).status == "success"           # not near the edge
    assert robust.estimate_inside(s, 6000.0, 12600.0, HOME, edge_bins=4.5).status == "failure"  # a second look
    assert robust.estimate_inside(s, 6000.0, 12600.0, HOME, edge_bins=4.5, max_recentres=0).status == "success"
    centred = _state()
    centred.top_fraction = 0.1
    middle = _final_survey(centred, 810.0, 910.0)
    _fill(centred, middle, {(4, 4): 100.0})                 # the top in the centre bin: the block is centred
    centred.bins.mark_surveyed([k for leg in middle.legs for k in leg[2]])   # as flying it marks them
    step = robust.estimate_inside(centred, 6000.0, 12600.0, HOME, edge_bins=4.5)
    assert step.status == "success" and "all surveyed" in step.feedback    # nothing new to fly there


def test_a_nested_survey_with_nothing_left_to_fly_completes_at_once():
    from autonomy.search import steps
    from autonomy.search.plans import Observation

    s = _state()
    key = s.final_survey_key(810.0, 910.0)
    s.bins.partition((0, *s.bins.index(0, 810.0, 910.0)))
    for k in s.bins.partition(key):
        s.bins.surveyed.add(k)
    s.bins.add_sample(810.0, 910.0, 50.0)
    step = steps.fly_nested_lawnmower(s, Observation(100.0, 800.0, 900.0, 3.0, 10.0), key)
    assert step.status == "success" and s.localized


def test_only_a_refinement_to_the_final_spacing_counts_as_the_final_survey():
    from autonomy.search import robust

    s = _state()                                                 # 150 m, 50 m, then 16.7 m <= 25 m
    assert [round(x, 1) for x in s.params.levels()] == [150.0, 50.0, 16.7]
    assert robust.refines_to_final_survey(s, (0, 5, 4)).status == "failure"   # 150 m -> 50 m bins
    step = robust.refines_to_final_survey(s, (1, 15, 12))                       # 50 m -> 16.7 m bins
    assert step.status == "success" and "16.7 m" in step.feedback


def _localized_state() -> SearchState:
    """A state with one source localized around (810, 910), reading 100 at its top."""
    s = _state()
    s.top_fraction = 0.1
    plan = _final_survey(s, 810.0, 910.0)
    _fill(s, plan, {(4, 4): 100.0}, background=50.0)
    s.report_strongest = True
    return s


def _read(s: SearchState, x: float, y: float, value: float) -> None:
    """Two survey-depth readings at (x, y), binned and observed."""
    for k in range(2):
        s.bins.add_sample(x + k, y, value)
        s.observations.append((float(len(s.observations)), x + k, y, 3.0, value, math.nan, math.nan))


def test_open_edges_are_the_plumes_run_on_past_the_map_far_from_the_localized_source():
    from autonomy.search import robust

    s = _localized_state()
    _read(s, 375.0, 375.0, 60.0)     # bin 0/2/2: 60 >= half the localized 100, its neighbours never sampled
    _read(s, 1275.0, 225.0, 80.0)    # bin 0/8/1: stronger still
    _read(s, 375.0, 1275.0, 30.0)    # bin 0/2/8: below half of 100
    _read(s, 825.0, 825.0, 90.0)     # bin 0/5/5: beside the localized source, its own plume
    assert robust.open_edge_bins(s, 0.5) == [(0, 8, 1), (0, 2, 2)]
    assert robust.open_edge_bins(s, 0.7) == [(0, 8, 1)]


def test_exploring_surveys_beyond_an_open_edge_then_finals_a_stronger_maximum_there():
    from autonomy.search import robust
    from autonomy.search.plans import Observation

    s = _localized_state()
    _read(s, 375.0, 375.0, 60.0)
    s.xy = (800.0, 900.0)
    home = (750.0, 300.0)
    here = Observation(5000.0, 800.0, 900.0, 3.0, 50.0)
    late = _localized_state()
    _read(late, 375.0, 375.0, 60.0)
    late.xy = s.xy
    assert robust.explore_open_edges(late, here, 12300.0, 12600.0, home).status == "success"   # no time left
    assert robust.explore_open_edges(late, here, 12400.0, 12600.0, home).status == "success"   # nor later
    step = robust.explore_open_edges(s, here, 5000.0, 12600.0, home)
    ex = s.robust["explore"]
    assert step.status == "running" and s.decisions[-1].kind == "explore_edge" and not ex["final"]
    beyond = {k for leg in ex["plan"].legs for k in leg[2]}
    assert beyond == set(s.bins.unsampled_neighbours((0, 2, 2))) and (0, 1, 1) in beyond
    # the survey beyond it meets a stronger plume in bin 0/1/1
    _read(s, 200.0, 210.0, 120.0)
    ex["plan"].done = True
    assert robust.explore_open_edges(s, here, 6000.0, 12600.0, home).status == "running"   # choosing again
    step = robust.explore_open_edges(s, here, 6000.0, 12600.0, home)
    final = ex["plan"]
    assert step.status == "running" and ex["final"] and s.decisions[-1].kind == "explore_final"
    assert final.contains(200.0, 210.0) and final.spacing <= s.params.final_spacing
    _fill(s, final, {(4, 4): 120.0}, background=60.0)
    assert robust.explore_open_edges(s, here, 7000.0, 12600.0, home).status == "running"
    assert len(s.final_plans) == 2 and s.final_plan is final                 # the stronger is reported
    assert s.final_plans[0].contains(*(s.sources[0]["x"], s.sources[0]["y"]))  # each source its own block
    assert robust.explore_open_edges(s, here, 12500.0, 12600.0, home).status == "success"
    assert s.robust["explore"]["done"]


def test_no_exploring_before_a_source_is_localized():
    from autonomy.search import robust
    from autonomy.search.plans import Observation

    s = _state()
    _read(s, 375.0, 375.0, 60.0)
    assert robust.explore_open_edges(s, Observation(10.0, 0.0, 0.0, 3.0, 1.0), 10.0, 12600.0, None).status == "success"
    assert "explore" not in s.robust


def _trail(s: SearchState, readings: dict[tuple[int, int], float], current: tuple[float, float]) -> None:
    """Coarse bins (i, j) read ``readings`` at survey depth with ``current`` (east, north m/s) measured."""
    for (i, j), v in readings.items():
        x, y = 150.0 * i + 75.0, 150.0 * j + 75.0
        s.bins.add_sample(x, y, v)
        s.observations.append((float(len(s.observations)), x, y, 3.0, v, *current))


def test_a_maximum_on_a_trail_is_refined_from_the_trails_up_current_head():
    from autonomy.search import robust

    s = _state()
    # a trail carried east: the source's bin (2, 4) reads 45, a burst 300 m down it 80
    _trail(s, {(1, 4): 1.0, (2, 4): 45.0, (3, 4): 60.0, (4, 4): 80.0, (5, 4): 50.0, (6, 4): 2.0}, (0.03, 0.0))
    assert robust.trail_head(s, (0, 4, 4)) == (0, 2, 4)
    assert robust.trail_head(s, (0, 4, 4), fraction=0.6) == (0, 3, 4)    # 45 is under 0.6 of 80
    assert robust.trail_head(s, (0, 5, 4)) == (0, 2, 4)                   # from anywhere on the core
    assert robust.trail_head(s, (0, 5, 4), reach_bins=1) == (0, 4, 4)     # ... or at most a bin away
    # the same readings in a current toward the west: the maximum is at the head already
    w = _state()
    _trail(w, {(1, 4): 1.0, (2, 4): 45.0, (3, 4): 60.0, (4, 4): 80.0, (5, 4): 50.0, (6, 4): 2.0}, (-0.03, 0.0))
    assert robust.trail_head(w, (0, 4, 4)) == (0, 5, 4)
    still = _state()
    _trail(still, {(2, 4): 45.0, (3, 4): 60.0, (4, 4): 80.0}, (0.0, 0.0))
    assert robust.trail_head(still, (0, 4, 4)) == (0, 4, 4)               # no current: no head to tell


def test_the_trail_head_stays_on_the_maximums_own_plume():
    from autonomy.search import robust

    s = _state()
    # a second plume up-current, joined to the maximum's only by its faint edge (20, under half
    # of 80): not its head
    _trail(s, {(1, 4): 70.0, (2, 4): 20.0, (3, 4): 60.0, (4, 4): 80.0}, (0.03, 0.0))
    assert robust.trail_head(s, (0, 4, 4)) == (0, 3, 4)
    assert robust.trail_head(s, (0, 4, 4), fraction=0.2) == (0, 1, 4)    # counted as core, it is
    # a bin already refined is not chosen again
    s.refined.append({"key": [0, 3, 4]})
    assert robust.trail_head(s, (0, 4, 4)) == (0, 4, 4)


def test_refining_from_the_trail_head_is_decided_once_and_only_before_localizing():
    from autonomy.search import robust

    s = _state()
    _trail(s, {(2, 4): 45.0, (3, 4): 60.0, (4, 4): 80.0}, (0.03, 0.0))
    step = robust.refine_from_trail_head(s, (0, 4, 4))
    assert step.status == "success" and s.robust["refine_at"][(0, 4, 4)] == (0, 2, 4)
    assert (0, 4, 4) in s.visited and any(d.kind == "trail_head" for d in s.decisions)
    _trail(s, {(1, 4): 60.0}, (0.03, 0.0))                               # the head moves on later:
    robust.refine_from_trail_head(s, (0, 4, 4))
    assert s.robust["refine_at"][(0, 4, 4)] == (0, 2, 4)                   # the choice made stands
    loc = _localized_state()
    _trail(loc, {(2, 1): 45.0, (3, 1): 60.0, (4, 1): 80.0}, (0.03, 0.0))
    robust.refine_from_trail_head(loc, (0, 4, 1))
    assert loc.robust["refine_at"][(0, 4, 1)] == (0, 4, 1)                 # an unexplained check: as it is


def test_the_trail_head_acts_at_finer_levels_only_when_asked():
    from autonomy.search import robust

    s = _state()
    s.bins.partition((0, 2, 4))                          # the 50 m bins over coarse (1..3, 3..5)
    for (i, j), v in {(6, 13): 40.0, (7, 13): 70.0, (8, 13): 90.0}.items():   # a trail carried east
        x, y = 50.0 * i + 25.0, 50.0 * j + 25.0
        s.bins.add_sample(x, y, v)
        s.observations.append((float(len(s.observations)), x, y, 3.0, v, 0.03, 0.0))
    robust.refine_from_trail_head(s, (1, 8, 13))
    assert s.robust["refine_at"][(1, 8, 13)] == (1, 8, 13)                  # the coarsest level only
    robust.refine_from_trail_head(s, (1, 8, 12), levels=2)                  # a bin that read nothing
    assert s.robust["refine_at"][(1, 8, 12)] == (1, 8, 12)
    s.robust["refine_at"].clear()
    robust.refine_from_trail_head(s, (1, 8, 13), reach_bins=1, levels=2)
    assert s.robust["refine_at"][(1, 8, 13)] == (1, 7, 13)                  # one 50 m bin up the trail
