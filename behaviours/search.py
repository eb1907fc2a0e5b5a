"""The nested search as behaviours: one node per step of Algorithms 1 and 2 (and the baselines).

Each node is thin: it reads its ports, calls one step of :mod:`autonomy.search.steps` on the
search state (``{search}``), steers for the step's target and says in ``feedback_message`` what
it is doing. All progress lives in the search state, so a guard that preempts the search loses
nothing and the next tick the tree resumes the same step. The *order* of the steps is the tree's
(``trees/nested_search.xml``): no node looks at what another should be doing.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from autonomy.guidance import follow
from autonomy.search import steps
from autonomy.search.bins import BinKey
from autonomy.search.geometry import router_for
from autonomy.search.plans import Observation
from autonomy.search.state import SearchState
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

STATUS = {steps.RUNNING: S.RUNNING, steps.SUCCESS: S.SUCCESS, steps.FAILURE: S.FAILURE}
SEARCH = port(SearchState, "the search state: bins, detections, pending quadrants, maxima, sources")
STATE = port(VehicleState, "navigated vehicle state")
COURSE = {"course": port(DesiredCourse, "desired heading, depth, speed")}
MAXIMUM = port(tuple, "the local maximum (level, i, j) being refined")
DEPTH = port(float, "survey depth override, m, e.g. {undulation_depth} (NaN or unset: the survey's own)",
             math.nan, at_least=0, nan_ok=True)


class SearchCondition(Node):
    """A question about the search state: reads, never writes."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"search": SEARCH}
    OUTPUT_PORTS: dict = {}

    def answer(self, s: SearchState) -> steps.Step:
        raise NotImplementedError

    def update(self) -> S:
        result = self.answer(self.read("search"))
        self.feedback_message = result.feedback
        return STATUS[result.status]


class SearchStep(Node):
    """A step that flies: feeds this tick's observation to the search and steers.

    ``consumes_observations`` marks the nodes whose ticks ``--resume`` replays.
    """

    consumes_observations = True
    INPUT_PORTS = {"search": SEARCH, "state": STATE}
    OUTPUT_PORTS = COURSE

    def observation(self) -> Observation:
        st: VehicleState = self.read("state")
        return Observation(st.time_s, st.x, st.y, st.depth, st.reading, (st.current_east, st.current_north))

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        raise NotImplementedError

    def depth_override(self) -> float | None:
        """The ``depth`` port's value when this node has one and it is set (m), else None."""
        if "depth" not in self.INPUT_PORTS:
            return None
        d = self.read("depth")
        return None if d != d else float(d)

    def update(self) -> S:
        s: SearchState = self.read("search")
        obs = self.observation()
        result = self.step(s, obs)
        self.feedback_message = result.feedback
        if result.target is not None:
            target = result.target
            if target.a is None and s.region is not None:  # a transit: round the region's inward corners
                target = replace(target, b=router_for(s.region).next_point((obs.x, obs.y), target.b))
            self.steer(follow(target, obs.x, obs.y))
        elif result.status == steps.RUNNING:  # nothing to fly toward: hold depth, stop
            self.steer(DesiredCourse(self.read("state").heading, obs.depth, 0.0))
        return STATUS[result.status]


# -- conditions ---------------------------------------------------------------------------
@node
class PlumeDetected(SearchCondition):
    """SUCCESS while a plume detection's follow-up is pending (a quadrant still to fly)."""

    def answer(self, s: SearchState) -> steps.Step:
        return steps.plume_detected(s)


@node
class Localized(SearchCondition):
    """SUCCESS once a survey at or below final_spacing has completed (the source is localized)."""

    def answer(self, s: SearchState) -> steps.Step:
        return steps.localized(s)


@node
class SearchExhausted(SearchCondition):
    """SUCCESS once nothing is left to search: the spiral ended with nothing pending."""

    def answer(self, s: SearchState) -> steps.Step:
        return steps.search_exhausted(s)


@node
class SearchFinished(SearchCondition):
    """SUCCESS once the search is localized or exhausted."""

    def answer(self, s: SearchState) -> steps.Step:
        return steps.search_finished(s)


@node
class MaximumPending(SearchCondition):
    """SUCCESS while a local maximum is chosen or a completed survey left an unvisited one."""

    def answer(self, s: SearchState) -> steps.Step:
        return steps.maximum_pending(s)


@node
class Profiled(SearchCondition):
    """SUCCESS once the standalone profile tagged ``tag`` (e.g. ``{maximum}``) has been flown."""

    INPUT_PORTS = {"search": SEARCH, "tag": port(object, "what the profile is for (any value; its text names it)")}

    def answer(self, s: SearchState) -> steps.Step:
        return steps.profiled(s, _tag(self.read("tag")))


def _tag(value: Any) -> str:
    return "bin " + "/".join(str(int(v)) for v in value) if isinstance(value, tuple) else str(value)


# -- the paper's steps ---------------------------------------------------------------------
@node
class FlySpiralWithProfiles(SearchStep):
    """Spiral from the start with yo-yo profiles; SUCCESS when a profile detects the plume
    (writing the survey depth). RUNNING when the spiral has ended: the search is exhausted."""

    OUTPUT_PORTS = {**COURSE, "survey_depth": port(float, "survey depth fixed by the detection, m")}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        result = steps.fly_spiral(s, obs)
        if s.survey_depth is not None:
            self._set_output("survey_depth", s.survey_depth)
        return result


@node
class FlyProfile(SearchStep):
    """One vertical profile (down to profile_max_depth and up), once per ``tag``: at the centre
    of the bin when ``tag`` is one (e.g. {maximum}), else where the vehicle is. A profile that
    reaches plume_t sets the survey depth to its highest-mean bin."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "tag": Profiled.INPUT_PORTS["tag"]}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        tag = self.read("tag")
        at = s.bins.centre(_key(tag)) if isinstance(tag, tuple) and len(tag) == 3 else None
        return steps.fly_profile(s, obs, _tag(tag), at)


@node
class FlyNextDynamicLawnmower(SearchStep):
    """Fly the next pending quadrant's dynamic lawnmower (Algorithm 2) to its end (SUCCESS)."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "depth": DEPTH}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.fly_next_quadrant(s, obs, self.depth_override())


@node
class PickLocalMaximum(Node):
    """Choose the strongest unvisited local maximum of the completed surveys (or keep the one
    chosen) and write it to ``maximum``; FAILURE when there is none. A condition that chooses:
    it writes the choice, nothing else."""

    INPUT_PORTS = {"search": SEARCH}
    OUTPUT_PORTS = {"maximum": MAXIMUM}

    def pick(self, s: SearchState) -> steps.Step:
        return steps.pick_local_maximum(s)

    def update(self) -> S:
        s: SearchState = self.read("search")
        result = self.pick(s)
        self.feedback_message = result.feedback
        if result.status == steps.SUCCESS:
            self._set_output("maximum", s.selected)
        return STATUS[result.status]


@node
class PickRecentLocalMaximum(PickLocalMaximum):
    """Beyond the paper: like PickLocalMaximum, but a bin's max counts half for every
    ``half_life_s`` since it was seen, so an old maximum does not outrank a live one."""

    INPUT_PORTS = {"search": SEARCH, "half_life_s": port(float, "half-life of a bin's max, s", 3600.0, above=0)}

    def pick(self, s: SearchState) -> steps.Step:
        return steps.pick_local_maximum(s, half_life_s=float(self.read("half_life_s")))


@node
class PickUnexplainedMaximum(PickLocalMaximum):
    """Beyond the paper (several sources): like PickLocalMaximum, skipping maxima within
    ``separation_m`` of a source already localized (0: 1.5 x spacing0)."""

    INPUT_PORTS = {"search": SEARCH, "separation_m": port(float, "maxima this near a localized source are "
                                                                  "explained by it, m (0: 1.5 x spacing0)", 0.0,
                                                          at_least=0)}

    def pick(self, s: SearchState) -> steps.Step:
        sep = float(self.read("separation_m")) or 1.5 * s.params.spacing0
        return steps.pick_local_maximum(s, separation_m=sep)


@node
class CloseContour(SearchStep):
    """Beyond the paper: before ``maximum`` is refined, survey its unsampled neighbours (once);
    SUCCESS when its contour is closed. A maximum that is none once closed is dropped."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "maximum": MAXIMUM, "depth": DEPTH}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.close_contour(s, obs, _key(self.read("maximum")), self.depth_override())


@node
class FlyNestedLawnmower(SearchStep):
    """Refine ``maximum``: a lawnmower over its 9 x 9 nested bins, a third the spacing (SUCCESS
    when complete; at or below final_spacing that localizes the source)."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "maximum": MAXIMUM, "depth": DEPTH}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.fly_nested_lawnmower(s, obs, _key(self.read("maximum")), self.depth_override())


def _key(value: Any) -> BinKey:
    level, i, j = (int(v) for v in value)
    return (level, i, j)


@node
class FollowPlumeDepth(SearchStep):
    """Beyond the paper: while a lawnmower flies, undulate through a band around the survey
    depth and move the survey depth toward the plume's core; writes ``undulation_depth``."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS,
                   "band_m": port(float, "half the band's height, m (0: three profile bins)", 0.0,
                                   at_least=0)}
    OUTPUT_PORTS = {"undulation_depth": port(float, "depth the lawnmower should fly now, m (NaN: its own)")}

    def update(self) -> S:
        s: SearchState = self.read("search")
        result, depth = steps.follow_plume_depth(s, self.observation(), float(self.read("band_m")))
        self.feedback_message = result.feedback
        self._set_output("undulation_depth", depth)
        return STATUS[result.status]


# -- baselines ------------------------------------------------------------------------------
@node
class FlyExhaustiveLawnmower(SearchStep):
    """Baseline: a boustrophedon over the whole region at final_spacing; its strongest bin is
    the candidate (SUCCESS when complete)."""

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.fly_exhaustive_lawnmower(s, obs)


@node
class FlyToPoint(SearchStep):
    """Go straight to ``point`` (x, y[, depth] m), e.g. the oracle's {true_source}."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "point": port(tuple, "where to go: (x, y) or (x, y, depth), m")}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.fly_to_point(s, obs, tuple(self.read("point")))


@node
class FlyFinalSurvey(SearchStep):
    """One nested survey at the final spacing around ``around`` (x, y m): localizes the source."""

    INPUT_PORTS = {**SearchStep.INPUT_PORTS, "around": port(tuple, "centre of the survey: (x, y[, depth]), m")}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return steps.fly_final_survey(s, obs, tuple(self.read("around")))


@node
class TracePlumeUpCurrent(SearchStep):
    """Baseline: moth-style plume tracing (surge up-current on contact, cast on loss) until it
    declares a source, written to ``declared``."""

    OUTPUT_PORTS = {**COURSE, "declared": port(tuple, "where the moth declared the source, (x, y) m")}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        result, declared = steps.trace_plume_up_current(s, obs)
        if declared is not None:
            self._set_output("declared", tuple(declared))
        return result
