"""Beyond the paper: each option is a tree, the paper's with nodes added or replaced."""

import math

import pytest
from conftest import ROOT, analytic_mission

from autonomy.config import load_mission
from autonomy.mission import run_mission
from autonomy.search import steps
from autonomy.search.bins import SurveyBins
from autonomy.search.geometry import Region
from autonomy.search.params import SearchParams
from autonomy.search.plans import NESTED_LAWNMOWER, Observation
from autonomy.search.state import SearchState

TREES = ROOT / "trees"
REGION = Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500)))


def _kinds(tree: str) -> list[str]:
    """The class names of a shipped tree's nodes."""
    from autonomy.tree import load_tree

    return [type(n).__name__ for n in load_tree(TREES / tree).iterate()]


def test_each_variant_is_the_paper_tree_with_nodes_added_or_replaced():
    paper = _kinds("nested_search.xml")
    for tree, added, removed in (("nested_closed.xml", {"CloseContour"}, set()),
                                 ("nested_adaptive.xml", {"FollowPlumeDepth"}, set()),
                                 ("nested_timeaware.xml", {"PickRecentLocalMaximum"}, {"PickLocalMaximum"}),
                                 ("nested_multi.xml", {"PickUnexplainedMaximum", "SearchExhausted"},
                                  {"PickLocalMaximum", "Localized", "SearchFinished"})):
        variant = _kinds(tree)
        assert set(variant) - set(paper) == added, tree
        assert set(paper) - set(variant) == removed, tree
    assert not {"CloseContour", "FollowPlumeDepth"} & set(paper)


def test_strategy_switches_are_not_mission_keys():
    for key in ("closed_contours", "depth_adaptive", "multi_source", "bin_half_life_s"):
        assert key not in SearchParams.keys()


def test_aged_maxima_lose_to_live_ones():
    b = SurveyBins(150.0)
    b.add_sample(*b.centre((0, 2, 2)), 50.0, t=0.0)       # strong, two hours old
    b.add_sample(*b.centre((0, 8, 8)), 30.0, t=7200.0)    # weaker, live
    assert b.local_maxima(0)[0] == (0, 2, 2)
    assert b.local_maxima(0, now=7200.0, half_life_s=3600.0)[0] == (0, 8, 8)
    st = b.get((0, 2, 2))
    assert st.fresh_max(7200.0, 3600.0) == pytest.approx(12.5)
    # an aged neighbour no longer blocks a live maximum
    b.add_sample(*b.centre((0, 3, 2)), 40.0, t=7200.0)
    assert (0, 3, 2) in b.local_maxima(0, now=7200.0, half_life_s=3600.0)


def test_closed_contours_survey_unsampled_neighbours_before_refining():
    p = SearchParams(plume_t=10, profile_bin=0.66, profile_min_depth=0.5, profile_max_depth=5.5)
    s = SearchState(p, (750, 300), REGION)
    s.survey_depth = 3.0
    # a maximum on a survey edge: its west column of neighbours never sampled
    for (i, j), v in {(5, 5): 40.0, (6, 5): 20.0, (5, 4): 10.0, (5, 6): 15.0, (6, 4): 5.0, (6, 6): 5.0}.items():
        s.bins.add_sample(*s.bins.centre((0, i, j)), v)
    s.check_level = 0
    obs = Observation(10.0, 750.0, 450.0, 3.0, math.nan)
    assert steps.pick_local_maximum(s).status == steps.SUCCESS and s.selected == (0, 5, 5)
    assert steps.close_contour(s, obs, (0, 5, 5)).status == steps.RUNNING
    plan = s.nested
    assert plan.kind == NESTED_LAWNMOWER and plan.closing and plan.level == 0
    flown = {k for _, _, keys in plan.legs for k in keys}
    assert flown == {(0, 4, 4), (0, 4, 5), (0, 4, 6)}
    assert s.decisions[-1].kind == "close_contour"
    # the closing survey finds a stronger bin west: (5, 5) is no maximum once its contour is closed
    for (i, j), v in {(4, 4): 12.0, (4, 5): 60.0, (4, 6): 14.0}.items():
        s.bins.add_sample(*s.bins.centre((0, i, j)), v)
    plan.done = True
    plan.completed_rows = [keys for _, _, keys in plan.legs]
    assert steps.close_contour(s, obs, (0, 5, 5)).status == steps.RUNNING
    assert s.false_maxima_avoided == 1 and (0, 5, 5) in s.visited and s.selected is None
    assert any(d.kind == "not_a_maximum" for d in s.decisions)
    assert steps.pick_local_maximum(s).status == steps.SUCCESS
    assert s.selected == (0, 4, 5)   # the stronger bin, whose own contour is next


def test_a_finer_maximum_on_its_blocks_edge_has_its_contour_closed_by_what_the_closing_survey_reads():
    p = SearchParams(plume_t=10, profile_bin=0.66, profile_min_depth=0.5, profile_max_depth=5.5)
    s = SearchState(p, (750, 300), REGION)
    s.survey_depth = 3.0
    block = s.bins.partition((0, 5, 5))            # 50 m bins over 150 m bins (4..6, 4..6)
    for k in block:
        s.bins.add_sample(*s.bins.centre(k), 5.0)
    edge = (1, 12, 16)                             # the block's west column: its west neighbours lie beyond it
    assert edge in block and (1, 11, 16) not in block
    s.bins.add_sample(*s.bins.centre(edge), 40.0)
    assert s.bins.is_local_maximum(edge)
    obs = Observation(10.0, 750.0, 450.0, 3.0, math.nan)
    assert steps.close_contour(s, obs, edge).status == steps.RUNNING
    plan = s.nested
    flown = {k for _, _, keys in plan.legs for k in keys}
    assert flown == {(1, 11, 15), (1, 11, 16), (1, 11, 17)}
    # the readings over the open side are kept at 50 m (before, only the 150 m bin under them took them)
    s.bins.add_sample(*s.bins.centre((1, 11, 16)), 60.0)
    assert s.bins.get((1, 11, 16)) is not None and s.bins.get((1, 11, 16)).max == 60.0
    plan.done = True
    plan.completed_rows = [keys for _, _, keys in plan.legs]
    assert steps.close_contour(s, obs, edge).status == steps.RUNNING
    assert edge in s.visited and s.false_maxima_avoided == 1   # no maximum once its contour is closed


def test_paper_method_loses_a_tilted_plume_that_the_depth_adaptive_search_follows():
    m = load_mission(TREES / "tilted_2019.toml")
    fixed = run_mission(m)
    adaptive = run_mission(m, tree_path=TREES / "nested_adaptive.xml")
    assert not fixed["final_survey_contains_vent"]
    assert adaptive["outcome"] == "localized" and adaptive["final_survey_contains_vent"]
    assert adaptive["error_m"] <= 25.0
    assert any(d["kind"] == "depth_changed" for d in adaptive["decisions"])
    assert adaptive["survey_depth_m"] > fixed["survey_depth_m"] + 1.0  # the band deepens toward the source


def test_the_robust_tree_follows_the_plume_depth_and_its_ablation_does_not():
    robust, fixed = _kinds("robust_search.xml"), _kinds("ablation/robust_no_depth_following.xml")
    assert sorted(set(robust) - set(fixed)) == ["FollowPlumeDepth"] and not set(fixed) - set(robust)
    import xml.etree.ElementTree as ET

    def flying(tree: str) -> list:
        return [e for e in ET.parse(TREES / tree).getroot().iter()
                if e.tag in ("FlyNextDynamicLawnmower", "CloseContour", "FlyNestedLawnmower")]

    surveys = flying("robust_search.xml")
    assert len(surveys) == 3 and all(e.get("depth") == "{undulation_depth}" for e in surveys)
    assert not any(e.get("depth") for e in flying("ablation/robust_no_depth_following.xml"))


def test_the_robust_tree_localizes_a_tilted_plume_that_it_loses_at_a_fixed_depth():
    m = load_mission(TREES / "tilted_2019.toml")
    fixed = run_mission(m, tree_path=TREES / "ablation" / "robust_no_depth_following.xml")
    robust = run_mission(m, tree_path=TREES / "robust_search.xml")
    assert fixed["error_m"] > 100.0 and not fixed["final_survey_contains_vent"]
    assert robust["outcome"] == "localized" and robust["final_survey_contains_vent"]
    assert robust["error_m"] <= 2 * m.search.final_spacing  # the bench's success radius, 50 m
    assert robust["survey_depth_m"] > fixed["survey_depth_m"] + 1.0


def test_multi_source_goes_on_after_the_first_localization():
    blobs = [{"x": 820, "y": 930, "depth": 3.6, "peak": 95, "sigma_xy": 120, "sigma_z": 1.4},
             {"x": 330, "y": 1130, "depth": 3.4, "peak": 85, "sigma_xy": 90, "sigma_z": 1.4}]
    m = analytic_mission(blobs, safety={"timeout_s": 6 * 3600.0})
    m.plume_section["sources"] = 2
    s = run_mission(m, tree_path=TREES / "nested_multi.xml")
    assert s["outcome"] == "localized"
    assert len(s["sources"]) >= 2
    assert s["sources_found_fraction"] == 1.0
    kinds = [d["kind"] for d in s["decisions"]]
    assert kinds.count("localized") == 1 and kinds.count("source_localized") >= 1  # the first, then more
    one = run_mission(m)
    assert len(one["candidates"]) >= 1 and len(one["sources"]) == 1  # the paper's tree stops at the first
