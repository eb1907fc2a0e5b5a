"""Algorithm 1: the plan stack, detection, quadrant order, maxima, resumption and the end."""

import math

import pytest

from autonomy.guidance import follow
from autonomy.search.geometry import Region
from autonomy.search.params import ParamError, SearchParams
from autonomy.search.planner import NestedSearchPlanner
from autonomy.search.plans import DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER, SPIRAL, Observation, Profile
from sim.plume import AnalyticPlume, Blob

REGION = Region(((0, 0), (1500, 0), (1500, 1500), (0, 1500)))


def params(**kw):
    base = dict(plume_t=10.0, profile_bin=0.66, profile_min_depth=0.5, profile_max_depth=5.5)
    base.update(kw)
    return SearchParams(**base)


def detect(pl, x, y, value=20.0):
    prof = Profile()
    for d, v in ((1.0, 2.0), (2.0, value * 0.5), (3.2, value), (4.5, value * 0.3)):
        prof.add(x, y, d, v)
    pl._on_profile(prof)


def fly(pl, plume, start, ticks, dt=1.0):
    """An ideal vehicle: turns and dives at once, moves at the commanded speed."""
    x, y = start
    depth = 0.0
    t = 0.0
    for _ in range(ticks):
        v = float(plume.sample(t, x, y, depth))
        target = pl.step(Observation(t, x, y, depth, v))
        if target is None:
            return t
        c = follow(target, x, y)
        x += c.speed * dt * math.sin(c.heading)
        y += c.speed * dt * math.cos(c.heading)
        depth += max(-0.5, min(0.5, c.depth - depth))
        t += dt
    return t


def test_detection_pushes_four_lawnmowers_in_the_paper_order_around_the_nearest_corner():
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    detect(pl, 790.0, 520.0)
    kinds = [p.kind for p in pl.stack]
    assert kinds == [SPIRAL] + [DYNAMIC_LAWNMOWER] * 4
    pairs = [(p.along_deg, p.across_deg) for p in pl.stack[1:]]
    assert pairs == [(90, 0), (-90, 0), (-90, 180), (90, 180)]  # the last pushed runs first
    assert all(p.corner == (750.0, 450.0) for p in pl.stack[1:])
    assert pl.survey_depth == pytest.approx(0.66 * 4 + 0.33)  # the 2.64-3.30 m bin holds the peak
    assert pl.decisions[-1].kind == "detection"


def test_a_profile_below_plume_t_does_not_start_the_lawnmowers():
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    detect(pl, 790.0, 520.0, value=9.9)
    assert len(pl.stack) == 1


def test_detection_inside_the_explored_area_is_ignored_and_outside_starts_a_new_set():
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    pl.explored.add(pl.bins.index(0, 790.0, 520.0))
    detect(pl, 790.0, 520.0)
    assert len(pl.stack) == 1 and pl.decisions[-1].kind == "detection_ignored"
    detect(pl, 1200.0, 1200.0)
    assert len(pl.stack) == 5


def test_lawnmowers_resume_when_maxima_run_out_then_the_spiral():
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    detect(pl, 790.0, 520.0)
    obs = Observation(0.0, 750.0, 450.0, 3.0, 0.0)
    pl.stack[-1].done = True  # the first lawnmower completes with no bins: no maxima
    pl.step(obs)
    assert pl.top.kind == DYNAMIC_LAWNMOWER and pl.top.along_deg == -90 and pl.top.across_deg == 180
    for _ in range(3):
        pl.stack[-1].done = True
        pl.step(obs)
    assert pl.top.kind == SPIRAL and pl.outcome is None
    pl.stack[-1].done = True
    assert pl.step(obs) is None and pl.outcome == "exhausted"


def test_a_completed_survey_refines_its_strongest_unvisited_maximum_once():
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    detect(pl, 790.0, 520.0)
    for (i, j), v in {(4, 4): 30.0, (7, 4): 50.0, (5, 6): 5.0}.items():
        pl.bins.add_sample(*pl.bins.centre((0, i, j)), v)
    obs = Observation(10.0, 750.0, 450.0, 3.0, math.nan)  # adds no sample of its own
    pl.stack[-1].done = True
    pl.step(obs)
    assert pl.top.kind == NESTED_LAWNMOWER and pl.top.maximum == (0, 7, 4)
    assert pl.top.spacing == pytest.approx(50.0)
    pl.stack[-1].done = True
    pl.step(obs)  # level-1 bins hold no samples: the next level-0 maximum is refined
    assert pl.top.kind == NESTED_LAWNMOWER and pl.top.maximum == (0, 4, 4)
    pl.stack[-1].done = True
    pl.step(obs)
    assert pl.top.kind == NESTED_LAWNMOWER and pl.top.maximum == (0, 5, 6)
    pl.stack[-1].done = True
    pl.step(obs)  # every maximum visited once: back to the next dynamic lawnmower
    assert pl.top.kind == DYNAMIC_LAWNMOWER
    assert pl.visited == {(0, 7, 4), (0, 4, 4), (0, 5, 6)}


def test_the_search_ends_when_a_survey_at_final_spacing_completes():
    plume = AnalyticPlume([Blob(800, 900, 3.3, 90, 150, 1.5)], max_depth=6.0)
    pl = NestedSearchPlanner(params(), (750, 300), REGION)
    t = fly(pl, plume, (750, 300), 20000)
    assert pl.outcome == "localized"
    assert pl.final_plan.spacing == pytest.approx(150 / 9)
    assert pl.final_plan.contains(800, 900)
    best = pl.candidates(1)[0]
    assert math.hypot(best["x"] - 800, best["y"] - 900) < 25.0
    kinds = [d.kind for d in pl.decisions]
    assert kinds.index("detection") < kinds.index("refine") < kinds.index("localized")
    assert t < 12600


def test_during_survey_option_refines_before_the_lawnmower_completes():
    plume = AnalyticPlume([Blob(800, 900, 3.3, 90, 150, 1.5)], max_depth=6.0)
    pl = NestedSearchPlanner(params(maxima_check="during_survey"), (750, 300), REGION)
    fly(pl, plume, (750, 300), 20000)
    first_refine = next(i for i, d in enumerate(pl.decisions) if d.kind == "refine")
    survey_ends = [i for i, d in enumerate(pl.decisions) if d.kind == "survey_end"]
    assert pl.outcome == "localized"
    assert not survey_ends or first_refine < survey_ends[0]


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
