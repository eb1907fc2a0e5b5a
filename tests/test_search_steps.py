"""Algorithm 1 as steps over one search state, and the tree that orders them.

The steps are tested on their own (no py_trees); the order -- spiral until detection, then the
quadrants, refining every completed survey's strongest unvisited maximum first -- is the default
tree's, tested by ticking trees/nested_search.xml.
"""

import math
from pathlib import Path

import py_trees
import pytest

from autonomy.safety import GpsSurfacing, MissionStatus, RegionMonitor
from autonomy.search import steps
from autonomy.search.geometry import Region
from autonomy.search.params import ParamError, SearchParams
from autonomy.search.plans import DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER, SPIRAL, Observation, Profile
from autonomy.search.state import SearchState
from autonomy.tree import load_tree
from autonomy.vehicles.base import DesiredCourse, VehicleState
from sim.plume import AnalyticPlume, Blob

REGION = Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500)))
TREES = Path(__file__).resolve().parent.parent / "trees"


def params(**kw):
    base = dict(plume_t=10.0, profile_bin=0.66, profile_min_depth=0.5, profile_max_depth=5.5)
    base.update(kw)
    return SearchParams(**base)


def detect(s, x, y, value=20.0):
    prof = Profile()
    for d, v in ((1.0, 2.0), (2.0, value * 0.5), (3.2, value), (4.5, value * 0.3)):
        prof.add(x, y, d, v)
    return steps._on_profile(s, prof)


class Flight:
    """A tree ticked against an ideal vehicle (turns and dives at once, moves at the commanded
    speed), with no guard ever holding: the search's own order, tick by tick."""

    def __init__(self, s: SearchState, tree: str = "nested_search.xml", plume=None, start=(750.0, 300.0)):
        py_trees.blackboard.Blackboard.clear()
        self.s, self.plume = s, plume
        self.root = load_tree(TREES / tree)
        self.bb = py_trees.blackboard.Client(name="test")
        for key in ("vehicle_state", "search", "status", "course"):
            self.bb.register_key(key=f"/{key}", access=py_trees.common.Access.WRITE)
        self.bb.set("/search", s)
        self.bb.set("/status", MissionStatus(gps=GpsSurfacing(1e9, 60.0), region=RegionMonitor(None, 0, 0, 0),
                                             timeout_s=1e9, recovery=start, reserve_wh=0.0, return_speed=1.0,
                                             link_stale_s=1e9))
        self.bb.set("/course", DesiredCourse.stop())
        self.x, self.y = start
        self.depth = 0.0
        self.t = 0.0

    def tick(self, value: float | None = None) -> DesiredCourse:
        if value is None:
            value = float(self.plume.sample(self.t, self.x, self.y, self.depth)) if self.plume else math.nan
        self.bb.set("/vehicle_state", VehicleState(time_s=self.t, x=self.x, y=self.y, depth=self.depth, reading=value))
        self.root.tick_once()
        c = self.bb.get("/course")
        self.x += c.speed * math.sin(c.heading)
        self.y += c.speed * math.cos(c.heading)
        self.depth += max(-0.5, min(0.5, c.depth - self.depth))
        self.t += 1.0
        return c

    def fly(self, ticks: int) -> float:
        for _ in range(ticks):
            self.tick()
            if self.s.outcome:
                return self.t
        return self.t


def test_detection_queues_four_lawnmowers_in_the_paper_order_around_the_nearest_corner():
    s = SearchState(params(), (750, 300), REGION)
    assert detect(s, 790.0, 520.0)
    pairs = [(p.along_deg, p.across_deg) for p in s.quadrants]
    assert pairs == [(90, 0), (-90, 0), (-90, 180), (90, 180)]  # the last queued is flown first
    assert all(p.corner == (750.0, 450.0) for p in s.quadrants)
    assert s.survey_depth == pytest.approx(0.66 * 4 + 0.33)  # the 2.64-3.30 m bin holds the peak
    assert s.decisions[-1].kind == "detection"
    assert steps.plume_detected(s).status == steps.SUCCESS


def test_a_profile_below_plume_t_does_not_start_the_lawnmowers():
    s = SearchState(params(), (750, 300), REGION)
    assert not detect(s, 790.0, 520.0, value=9.9)
    assert not s.quadrants and steps.plume_detected(s).status == steps.FAILURE


def test_detection_inside_the_explored_area_is_ignored_and_outside_starts_a_new_set():
    s = SearchState(params(), (750, 300), REGION)
    s.explored.add(s.bins.index(0, 790.0, 520.0))
    assert not detect(s, 790.0, 520.0)
    assert not s.quadrants and s.decisions[-1].kind == "detection_ignored"
    assert detect(s, 1200.0, 1200.0)
    assert len(s.quadrants) == 4


def test_a_completed_survey_refines_its_strongest_unvisited_maximum_once():
    s = SearchState(params(), (750, 300), REGION)
    for (i, j), v in {(4, 4): 30.0, (7, 4): 50.0, (5, 6): 5.0}.items():
        s.bins.add_sample(*s.bins.centre((0, i, j)), v)
    assert steps.pick_local_maximum(s).status == steps.FAILURE  # no survey completed yet
    s.check_level = 0
    order = []
    obs = Observation(10.0, 750.0, 450.0, 3.0, math.nan)  # adds no sample of its own
    while steps.pick_local_maximum(s).status == steps.SUCCESS:
        key = s.selected
        order.append(key)
        steps.fly_nested_lawnmower(s, obs, key)
        assert s.nested is not None and s.nested.kind == NESTED_LAWNMOWER and s.nested.spacing == pytest.approx(50.0)
        s.nested.done = True
        assert steps.fly_nested_lawnmower(s, obs, key).status == steps.SUCCESS
        assert s.selected is None and s.check_level == 1  # the 50 m level first, then coarser
    assert order == [(0, 7, 4), (0, 4, 4), (0, 5, 6)]
    assert s.visited == set(order) and s.check_level is None


def test_the_tree_flies_the_quadrants_in_order_then_resumes_the_spiral():
    s = SearchState(params(), (750, 300), REGION)
    f = Flight(s)
    f.tick(0.0)
    assert s.last_flown is s.spiral
    detect(s, 790.0, 520.0)
    flown = []
    for _ in range(4):
        f.tick(math.nan)
        top = s.last_flown
        assert top.kind == DYNAMIC_LAWNMOWER
        flown.append((top.along_deg, top.across_deg))
        top.done = True  # completes with no bins: no maxima
        f.tick(math.nan)
    assert flown == [(90, 180), (-90, 180), (-90, 0), (90, 0)]
    f.tick(math.nan)
    assert s.last_flown.kind == SPIRAL and s.outcome is None
    s.spiral.done = True
    f.tick(math.nan)
    assert s.outcome == "exhausted" and s.decisions[-1].kind == "exhausted"


def test_a_guard_that_preempts_the_search_resumes_the_same_step():
    s = SearchState(params(), (750, 300), REGION)
    f = Flight(s)
    detect(s, 790.0, 520.0)
    f.tick(math.nan)
    first = s.last_flown
    status = f.bb.get("/status")
    status.gps.period_s = 0.0  # a GPS fix is due: the guard holds
    for _ in range(5):
        f.tick(math.nan)
    assert s.last_flown is first and s.quadrants[-1] is first
    status.gps.period_s = 1e9
    status.gps.active = False
    f.tick(math.nan)
    assert s.last_flown is first


def test_the_search_ends_when_a_survey_at_final_spacing_completes():
    plume = AnalyticPlume([Blob(800, 900, 3.3, 90, 150, 1.5)], max_depth=6.0)
    s = SearchState(params(), (750, 300), REGION)
    t = Flight(s, plume=plume).fly(20000)
    assert s.outcome == "localized"
    assert s.final_plan.spacing == pytest.approx(150 / 9)
    assert s.final_plan.contains(800, 900)
    best = s.candidates(1)[0]
    assert math.hypot(best["x"] - 800, best["y"] - 900) < 25.0
    kinds = [d.kind for d in s.decisions]
    assert kinds.index("detection") < kinds.index("refine") < kinds.index("localized")
    assert t < 12600


def test_during_survey_option_refines_before_the_lawnmower_completes():
    plume = AnalyticPlume([Blob(800, 900, 3.3, 90, 150, 1.5)], max_depth=6.0)
    s = SearchState(params(maxima_check="during_survey"), (750, 300), REGION)
    Flight(s, plume=plume).fly(20000)
    first_refine = next(i for i, d in enumerate(s.decisions) if d.kind == "refine")
    survey_ends = [i for i, d in enumerate(s.decisions) if d.kind == "survey_end"]
    assert s.outcome == "localized"
    assert not survey_ends or first_refine < survey_ends[0]


def test_the_steps_say_what_they_are_doing():
    s = SearchState(params(), (750, 300), REGION)
    f = Flight(s)
    f.tick(0.0)
    spiral = next(n for n in f.root.iterate() if type(n).__name__ == "FlySpiralWithProfiles")
    assert spiral.feedback_message.startswith("spiral waypoint 2 of") and "no detection yet" in spiral.feedback_message
    detect(s, 790.0, 520.0)
    f.tick(math.nan)
    dl = next(n for n in f.root.iterate() if type(n).__name__ == "FlyNextDynamicLawnmower")
    assert dl.feedback_message.startswith("DL(90,180): to the corner; 3 quadrant(s) after this")


@pytest.mark.parametrize("key,kw", [
    ("spacing0", {"spacing0": -150.0}),
    ("final_spacing", {"final_spacing": 150.0}),
    ("final_spacing", {"final_spacing": 200.0}),
    ("min_sections", {"min_sections": 0}),
    ("maxima_check", {"maxima_check": "sometimes"}),
    ("profile_max_depth", {"profile_min_depth": 5.0, "profile_max_depth": 2.0}),
])
def test_nonsensical_parameters_are_refused_naming_the_key(key, kw):
    with pytest.raises(ParamError) as e:
        SearchParams(**kw)
    assert e.value.key == key


def test_survey_levels_run_from_spacing0_to_final_spacing():
    assert SearchParams().levels() == pytest.approx([150.0, 50.0, 150 / 9])
    assert SearchParams(spacing0=150, final_spacing=50).levels() == pytest.approx([150.0, 50.0])


def test_the_search_counts_its_time_to_the_survey_it_flies():
    from autonomy.search.plans import NestedLawnmower

    s = SearchState(params(final_spacing=25.0), (750, 300), REGION)
    def nested(closing=False, spacing=50.0):
        return NestedLawnmower((0, 5, 6), [], (750.0, 900.0), 3 * spacing, [], 3.0, 1.3, (750.0, 300.0),
                               closing=closing, spacing=spacing)
    assert s.survey_kind(s.spiral) == SPIRAL
    assert s.survey_kind(nested()) == "nested"
    assert s.survey_kind(nested(spacing=16.7)) == "final_survey"
    assert s.survey_kind(nested(closing=True, spacing=150.0)) == "contour_closing"
    s.clock("spiral", 0.0)                 # the first tick starts the clock
    s.clock("spiral", 1.0)
    s.clock("dynamic_lawnmower", 2.0)
    s.clock("dynamic_lawnmower", 2.0)      # a second plan flown in the same tick adds nothing
    s.clock("dynamic_lawnmower", 122.0)    # after a 2 min GPS fix: counted to the survey taken up again
    s.clock("spiral", 100.0)               # a stale time never runs the clock back
    assert s.time_by_survey == {"spiral": 1.0, "dynamic_lawnmower": 121.0}
