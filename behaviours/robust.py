"""The robust search's nodes (trees/robust_search.xml): thin wrappers of autonomy/search/robust.py.

Each ingredient is one node, so a tree without it is the ablation that measures it (see
docs/benchmark.md). Like behaviours/search.py, they only read ports, call one step over the
search state and report what it did in ``feedback_message``.
"""

from __future__ import annotations

from autonomy.safety import MissionStatus
from autonomy.search import robust, steps
from autonomy.search.plans import Observation
from autonomy.search.state import SearchState
from autonomy.vehicles.base import VehicleState
from behaviours.base import Node, S, node, port
from behaviours.search import MAXIMUM, SEARCH, STATUS, SearchStep

STATE = port(VehicleState, "navigated vehicle state")
MSTATUS = port(MissionStatus, "shared safety status (its timeout)")
FRACTION = port(float, "an unexplained maximum is checked when it reads at least this fraction of the "
                       "strongest localized source's max", 0.8, at_least=0, at_most=1)


class _Step(Node):
    """Calls ``run`` and maps its Step to a status."""

    def run(self, s: SearchState) -> object:
        raise NotImplementedError

    def update(self) -> S:
        result = self.run(self.read("search"))
        self.feedback_message = result.feedback  # type: ignore[attr-defined]
        return STATUS[result.status]  # type: ignore[attr-defined]


@node
class OrderQuadrantsByEvidence(_Step):
    """Once per detection, before its first quadrant flies: fly first the quadrant the evidence
    points to (strong readings around the corner, up-current of the detection). SUCCESS always."""

    INPUT_PORTS: dict = {"search": SEARCH,
                   "current_weight": port(float, "weight of the up-current pull against the readings' pull", 0.5,
                                         at_least=0)}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        return robust.order_quadrants(s, current_weight=float(self.read("current_weight")))


@node
class EndLinesRelative(_Step):
    """Pending dynamic lawnmowers also end a line once its sections fall below ``fraction`` of the
    strongest section seen and keep falling (for plumes above plume_t everywhere). SUCCESS always."""

    INPUT_PORTS: dict = {"search": SEARCH, "fraction": port(float, "fraction of the strongest section mean seen", 0.5,
                                                                at_least=0, at_most=1)}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        return robust.end_lines_relative(s, float(self.read("fraction")))


@node
class FinalSurveyDue(_Step):
    """SUCCESS, writing ``around``, when only a final survey still fits before the timeout and the
    search has a candidate: the search commits to a final survey around its best maximum."""

    INPUT_PORTS: dict = {"search": SEARCH, "state": STATE, "status": MSTATUS}
    OUTPUT_PORTS: dict = {"around": port(tuple, "centre of the committed final survey, (x, y) m")}

    def run(self, s: SearchState) -> object:
        result = robust.final_survey_due(s, self.read("state").time_s, self.read("status").timeout_s)
        if "final_around" in s.robust:
            self._set_output("around", tuple(s.robust["final_around"]))
        return result


@node
class RobustSearchFinished(_Step):
    """SUCCESS once the search may end: exhausted, or localized with no unexplained maximum nearly
    as strong left that fits in the time. With ``report_strongest`` the summary reports the
    strongest localized source, not the first."""

    INPUT_PORTS: dict = {"search": SEARCH, "state": STATE, "status": MSTATUS, "fraction": FRACTION,
                   "check_unexplained": port(bool, "check unexplained maxima after the first localization", True)}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        if not self.read("check_unexplained"):
            return steps.search_finished(s)
        s.report_strongest = True
        status: MissionStatus = self.read("status")
        return robust.robust_finished(s, self.read("state").time_s, status.timeout_s,
                                      float(self.read("fraction")), status.recovery, status.return_speed)


@node
class PickRobustMaximum(Node):
    """Choose the maximum to refine, maxima within the sensor noise ranked by their mean; after the
    first localization, the strongest unexplained maximum. Writes ``maximum``; FAILURE when none."""

    INPUT_PORTS: dict = {"search": SEARCH, "state": STATE, "status": MSTATUS, "fraction": FRACTION,
                   "noise_sd": port(float, "sensor noise standard deviation (0: no tie-break)", 0.3,
                                                at_least=0)}
    OUTPUT_PORTS: dict = {"maximum": MAXIMUM}

    def update(self) -> S:
        s: SearchState = self.read("search")
        status: MissionStatus = self.read("status")
        result = robust.pick_robust_maximum(s, float(self.read("noise_sd")), self.read("state").time_s,
                                            status.timeout_s, float(self.read("fraction")), status.recovery,
                                            status.return_speed)
        self.feedback_message = result.feedback
        if result.status == "success":
            self._set_output("maximum", s.selected)
        return STATUS[result.status]


@node
class RefineFromTrailHead(Node):
    """Before the first source is localized: refine a coarse ``maximum`` from the up-current head
    of its plume (the most up-current bin of it reading ``fraction`` of its max), where the source
    sits, rather than from wherever the trail read highest. Writes ``refine_at`` (``maximum``
    itself when the plume does not run on up-current). SUCCESS always."""

    INPUT_PORTS: dict = {"search": SEARCH, "maximum": MAXIMUM,
                         "fraction": port(float, "a bin of the plume is its head when it reads at least this "
                                                 "fraction of the maximum's max", 0.5, at_least=0, at_most=1),
                         "reach_bins": port(int, "the head lies at most this many bins from the maximum (0: "
                                                 "anywhere on the core)", 0, at_least=0),
                         "levels": port(int, "the levels it acts on, from the coarsest (1: the coarsest only)", 1,
                                        at_least=1)}
    OUTPUT_PORTS: dict = {"refine_at": port(tuple, "the bin (level, i, j) to refine the maximum from")}

    def update(self) -> S:
        s: SearchState = self.read("search")
        maximum = tuple(int(v) for v in self.read("maximum"))
        result = robust.refine_from_trail_head(s, maximum, float(self.read("fraction")),  # type: ignore[arg-type]
                                               int(self.read("reach_bins")), int(self.read("levels")))
        self.feedback_message = result.feedback
        self._set_output("refine_at", s.robust["refine_at"][maximum])
        return STATUS[result.status]


@node
class EstimateSourceFromTop(_Step):
    """A final survey's source is estimated from its top (the readings within ``fraction`` of its
    strongest): their centre, moved ``up_current`` of the way to the top's up-current edge, not
    whichever bin read highest. SUCCESS always."""

    INPUT_PORTS: dict = {"search": SEARCH,
                         "fraction": port(float, "readings within this fraction of the strongest are the top", 0.1,
                                                   at_least=0, at_most=1),
                         "up_current": port(float, "how far (0..1) toward the top's up-current edge", 0.75,
                                                     at_least=0, at_most=1)}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        s.top_fraction = float(self.read("fraction"))
        s.up_current = float(self.read("up_current"))
        return steps.Step(steps.SUCCESS, f"source estimated from the final survey's top {s.top_fraction:.0%}, "
                                         f"{s.up_current:.0%} of the way to its up-current edge")


@node
class RefinesToFinalSurvey(_Step):
    """SUCCESS when the nested survey of ``maximum`` is a final survey (bins at or below
    final_spacing); FAILURE before a coarser one. Lets a tree do something only before the last
    refinement, such as a profile for the plume's depth there."""

    INPUT_PORTS: dict = {"search": SEARCH, "maximum": MAXIMUM}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        return robust.refines_to_final_survey(s, tuple(self.read("maximum")))


@node
class EstimateInsideFinalSurvey(_Step):
    """SUCCESS when the source estimate lies ``edge_bins`` final bins or more inside its final
    survey's block, or re-centring is spent or no longer fits in the time; FAILURE: re-centre."""

    INPUT_PORTS: dict = {"search": SEARCH, "state": STATE, "status": MSTATUS,
                         "edge_bins": port(float, "final bins the estimate must lie inside the block", 1.5,
                                                    at_least=0),
                         "max_recentres": port(int, "re-centred final surveys at most", 2, at_least=0)}
    OUTPUT_PORTS: dict = {}

    def run(self, s: SearchState) -> object:
        st: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        return robust.estimate_inside(s, st.time_s, status.timeout_s, status.recovery,
                                      float(self.read("edge_bins")), int(self.read("max_recentres")),
                                      status.return_speed)


@node
class RecentreFinalSurvey(SearchStep):
    """Fly a final survey centred on the source estimate (the rows not yet flown at that
    resolution); it then stands for the final survey it re-centred. SUCCESS when complete."""

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        return robust.recentre_final_survey(s, obs)  # type: ignore[no-any-return]


@node
class OpenEdgesExplored(SearchStep):
    """After localizing, with the time left: survey beyond the map's edge where the plume runs on
    past it, and fly a final survey on any maximum that shows which no localized source explains
    (the strongest localized is reported). SUCCESS when nothing is left to explore in the time."""

    INPUT_PORTS: dict = {"search": SEARCH, "state": STATE, "status": MSTATUS,
                         "fraction": port(float, "an edge bin is explored when it reads at least this fraction "
                                                 "of the strongest localized source's max", 0.5, at_least=0, at_most=1),
                         "check_fraction": FRACTION,
                         "max_closings": port(int, "open edges surveyed beyond at most", 4, at_least=0)}

    def step(self, s: SearchState, obs: Observation) -> steps.Step:
        status: MissionStatus = self.read("status")
        return robust.explore_open_edges(s, obs, obs.t, status.timeout_s, status.recovery,
                                         float(self.read("fraction")), float(self.read("check_fraction")),
                                         int(self.read("max_closings")), status.return_speed)
