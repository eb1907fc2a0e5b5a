"""The nested search as three behaviours, one per plan kind on top of the planner's stack.

Each runs only while its kind of survey is on top of Algorithm 1's plan stack (else FAILURE,
so the selector tries the next); it feeds the tick's observation to the planner and steers
along the plan. The search state lives in the planner, so preemption by a safety branch loses
nothing: the survey resumes where it stopped.
"""

from __future__ import annotations

from autonomy.guidance import follow
from autonomy.search.baselines import LAWNMOWER, MOTH, TRANSIT
from autonomy.search.planner import STRATEGIES, NestedSearchPlanner
from autonomy.search.plans import DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER, SPIRAL, Observation
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

SEARCH_PORTS = {"state": port(VehicleState, "navigated vehicle state"),
                "planner": port(NestedSearchPlanner, "the nested-search planner (Algorithm 1)")}
COURSE_PORT = {"course": port(DesiredCourse, "desired heading, depth, speed")}


class _FlySearchPlan(Node):
    """Fly the planner's top plan while it is of kind ``plan_kind``."""

    plan_kind = ""
    INPUT_PORTS = SEARCH_PORTS
    OUTPUT_PORTS = COURSE_PORT

    def update(self) -> S:
        planner: NestedSearchPlanner = self.read("planner")
        if planner.active_kind != self.plan_kind:
            return S.FAILURE
        state: VehicleState = self.read("state")
        target = planner.step(Observation(state.time_s, state.x, state.y, state.depth, state.reading,
                                          (state.current_east, state.current_north)))
        if target is None:  # the search just ended: hold on; the completion branch takes over next tick
            self.steer(DesiredCourse(state.heading, state.depth, 0.0))
            return S.RUNNING
        self.steer(follow(target, state.x, state.y))
        return S.RUNNING


@node
class FlyNestedLawnmower(_FlySearchPlan):
    """Refine a local maximum: a lawnmower over its 9 x 9 nested bins."""

    plan_kind = NESTED_LAWNMOWER


@node
class FlyDynamicLawnmowers(_FlySearchPlan):
    """The four quadrant lawnmowers of Algorithm 2 around the detection."""

    plan_kind = DYNAMIC_LAWNMOWER


@node
class FlySpiralWithProfiles(_FlySearchPlan):
    """The spiral from the start with vertical profiles, until a plume detection."""

    plan_kind = SPIRAL


@node
class FlyExhaustiveLawnmower(_FlySearchPlan):
    """Baseline: a boustrophedon over the whole region at final_spacing."""

    plan_kind = LAWNMOWER


@node
class FlyToPoint(_FlySearchPlan):
    """Go straight to a point (the oracle's transit to the true source)."""

    plan_kind = TRANSIT


@node
class TracePlumeUpCurrent(_FlySearchPlan):
    """Baseline: moth-style plume tracing (surge up-current on contact, cast on loss)."""

    plan_kind = MOTH


@node
class ChooseStrategy(Node):
    """Names the search strategy this tree flies: nested (the paper's), lawnmower, oracle, moth,
    and switches on options beyond the paper (depth_adaptive, closed_contours, bin_half_life_s,
    multi_source) on top of the mission file's [search] table.

    The mission loop reads it when the tree is built and sets the planner up; ticking it only
    confirms the planner runs that strategy.
    """

    INPUT_PORTS = {"planner": SEARCH_PORTS["planner"],
                   "strategy": port(str, f"one of {', '.join(STRATEGIES)}", "nested"),
                   "depth_adaptive": port(bool, "re-profile at line ends and follow the plume's depth", False),
                   "closed_contours": port(bool, "survey a maximum's unsampled neighbours before refining", False),
                   "bin_half_life_s": port(float, "age bins: a max counts half per half-life, s (0: off)", 0.0),
                   "multi_source": port(bool, "after a localization, go on to the next unexplained maximum", False)}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        planner: NestedSearchPlanner = self.read("planner")
        return S.SUCCESS if planner.strategy == self.read("strategy") else S.FAILURE


@node
class SearchFinished(Node):
    """SUCCESS once the search has an outcome (localized or exhausted); records it."""

    INPUT_PORTS = {"planner": SEARCH_PORTS["planner"]}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        planner: NestedSearchPlanner = self.read("planner")
        return S.SUCCESS if planner.outcome else S.FAILURE
