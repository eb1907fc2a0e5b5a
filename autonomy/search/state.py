"""The search state: one object that every step of the nested search reads and writes.

It holds what the search has learned and what it has started -- the nested bins, the detections,
the quadrants still to fly, the maximum chosen and the survey over it, the maxima refined, the
localized sources -- and nothing about *order*: which step runs next is the behaviour tree's
decision (``trees/*.xml``), each step asking this state whether it is already done. Because all
progress lives here, a safety guard that preempts the search loses nothing: the next tick the
tree asks the same questions and resumes the same step.

Free of py_trees, so every rule can be tested on its own (see :mod:`autonomy.search.steps`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from autonomy.search.bins import BinKey, SurveyBins, bin_label
from autonomy.search.geometry import Point, Region, spiral_waypoints
from autonomy.search.params import SearchParams
from autonomy.search.plans import (
    DYNAMIC_LAWNMOWER,
    SPIRAL,
    Decision,
    DynamicLawnmower,
    LegSurvey,
    NestedLawnmower,
    Observation,
    Plan,
    SpiralWithProfiles,
    Target,
)
from autonomy.search.profile import Profile

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    from autonomy.search.baselines import ExhaustiveLawnmower

#: how far inside the region's edge (m) a survey keeps its line ends and spiral waypoints: room
#: to turn, and to drift, before the region guard sees the vehicle outside
EDGE_MARGIN_M = 15.0
#: the paper's four quadrants as (along-track, across-track) pattern angles, in push order: the
#: last is flown first (Algorithm 1 pushes them on a stack)
QUADRANTS: tuple[tuple[float, float], ...] = ((90.0, 0.0), (-90.0, 0.0), (-90.0, 180.0), (90.0, 180.0))


def estimate_from_top(points: ArrayLike, values: ArrayLike, up: tuple[float, float] | None, fraction: float,
                      up_current: float) -> tuple[float, float, int, float]:
    """A source estimate from readings ``values`` at ``points`` (n, 2; m): the centre of the top
    (the readings within ``fraction`` of the 99th percentile, the top's level), moved
    ``up_current`` (0..1) of the way to the top's up-current edge (the 90th percentile of the top
    along ``up``, a unit vector against the current; None: not moved). Returns (x m, y m,
    readings in the top, the top's level); ``points`` must not be empty."""
    import numpy as np

    pts, vals = np.asarray(points, dtype=float), np.asarray(values, dtype=float)
    level = float(np.percentile(vals, 99))
    top = pts[vals >= (1.0 - fraction) * level] if level > 0 else pts[vals >= level]
    centre = top.mean(axis=0)
    if up_current > 0 and up is not None:
        du = np.asarray(up)
        centre = centre + du * up_current * max(0.0, float(np.percentile((top - centre) @ du, 90)))
    return float(centre[0]), float(centre[1]), int(len(top)), level


@dataclass
class Undulation:
    """Progress of a depth-adaptive survey's undulation: the half-cycle being flown (a profile),
    the previous one, the depth it is heading for (m) and the depth last logged (m)."""

    profile: Profile | None = None
    last_half: Profile | None = None
    target: float = 0.0
    logged: float = 0.0


@dataclass
class ProfileInProgress:
    """A standalone vertical profile under way: its readings and whether it is still descending."""

    profile: Profile = field(default_factory=Profile)
    descending: bool = True
    arrived: bool = False  # at the point the profile is for


@dataclass
class SearchState:
    """Everything the nested search knows, on the blackboard as ``{search}``.

    ``params`` are the mission's ``[search]`` table; ``start`` and ``region`` (x/y m, local frame)
    the launch point and the operating region.
    """

    params: SearchParams
    start: Point
    region: Region | None = None
    bins: SurveyBins = field(init=False)
    spiral: SpiralWithProfiles = field(init=False)
    #: dynamic lawnmowers still to fly; the last one is flown next (it may be under way)
    quadrants: list[DynamicLawnmower] = field(default_factory=list)
    #: the local maximum chosen for refinement (or contour closing), until its survey completes
    selected: BinKey | None = None
    #: the survey over ``selected`` under way (a nested lawnmower, or a contour-closing one)
    nested: NestedLawnmower | None = None
    #: a baseline's own plan under way (exhaustive lawnmower, transit, moth tracer)
    baseline: Plan | None = None
    #: set when a survey completes: local maxima are looked for at this level and coarser
    check_level: int | None = None
    visited: set[BinKey] = field(default_factory=set)
    explored: set[tuple[int, int]] = field(default_factory=set)  # level-0 bins a dynamic lawnmower flew
    closing_tried: set[BinKey] = field(default_factory=set)
    detections: list[dict] = field(default_factory=list)
    refined: list[dict] = field(default_factory=list)  # every maximum refined: key, centre, value, time
    final_plans: list[NestedLawnmower | ExhaustiveLawnmower] = field(default_factory=list)  # every completed survey at the final spacing
    completed: list[Plan] = field(default_factory=list)
    finished_points: list[Point] = field(default_factory=list)  # transits completed (the oracle)
    profiled: set[str] = field(default_factory=set)  # tags of the standalone profiles flown
    decisions: list[Decision] = field(default_factory=list)
    #: every observation fed to the search, in order: replaying them through the same tree rebuilds
    #: this state exactly -- how ``--resume`` restores a mission
    observations: list[tuple[float, ...]] = field(default_factory=list)
    survey_depth: float | None = None
    exhausted: bool = False
    #: half the depth band (m) the lawnmowers undulate through (depth-adaptive trees; 0: fixed depth)
    depth_band_half: float = 0.0
    false_maxima_avoided: int = 0
    samples_binned: int = 0
    undulation: Undulation = field(default_factory=Undulation)
    profiles_in_progress: dict[str, ProfileInProgress] = field(default_factory=dict)
    last_flown: Plan | None = None
    spiral_flown: bool = False
    t: float = 0.0
    xy: Point = (0.0, 0.0)
    #: report the strongest localized source (its final survey's best bin by max) rather than the
    #: first (the robust search checks unexplained maxima after its first localization)
    report_strongest: bool = False
    #: the robust search's own bookkeeping (autonomy/search/robust.py): quadrant orderings done,
    #: a committed final survey, ...
    robust: dict = field(default_factory=dict)
    #: > 0: a final survey's source is estimated from its top, the readings within this fraction
    #: of its strongest (:meth:`top_estimate`); 0: the best bin itself (the paper's reading)
    top_fraction: float = 0.0
    #: with ``top_fraction``: how far (0..1) the estimate moves from the top's centre toward its
    #: up-current edge, against the mean current measured over the mission
    up_current: float = 0.0
    #: seconds of search time per kind of survey (:meth:`survey_kind`): from one search tick to
    #: the next, GPS surfacings in between included, counted to the survey flown
    time_by_survey: dict[str, float] = field(default_factory=dict)
    _clocked_t: float | None = None
    _ignored_logged: set[tuple[int, int]] = field(default_factory=set)
    _estimates: dict = field(default_factory=dict)  # top estimates of completed final surveys

    def __post_init__(self) -> None:
        p = self.params
        self.bins = SurveyBins(p.spacing0, p.grid_origin)
        self.xy = self.start
        radius = p.spiral_max_radius or self.far_radius()
        self.spiral = SpiralWithProfiles(spiral_waypoints(self.start, p.spiral_spacing, radius, region=self.region,
                                                          margin_m=EDGE_MARGIN_M),
                                         p.spiral_spacing, p.profile_min_depth, p.profile_max_depth, p.speed)

    def far_radius(self) -> float:
        """Distance (m) from the start to the region's farthest vertex (1.5 km without a region)."""
        if self.region is None:
            return 1500.0
        return max(math.hypot(v[0] - self.start[0], v[1] - self.start[1]) for v in self.region.vertices)

    # -- what the tree asks ----------------------------------------------------------------
    @property
    def localized(self) -> bool:
        """A survey at or below ``final_spacing`` (or a baseline's final survey) has completed."""
        return bool(self.final_plans)

    @property
    def final_plan(self) -> NestedLawnmower | ExhaustiveLawnmower | None:
        """The first final survey completed: where the source was localized (with
        ``report_strongest``, the one whose best bin reads highest)."""
        if not self.final_plans:
            return None
        if self.report_strongest and len(self.final_plans) > 1:
            return max(self.final_plans, key=self._strength)
        return self.final_plans[0]

    def _strength(self, plan: Plan) -> tuple[float, float]:
        """(max, mean) of a final survey's best bin: how strong the source it localized reads."""
        best = self.best_in(plan)
        return (best["value"], best["mean"]) if best else (-math.inf, -math.inf)

    @property
    def outcome(self) -> str | None:
        """``localized``, ``exhausted`` (nothing left to search, nothing localized) or None."""
        if self.localized:
            return "localized"
        return "exhausted" if self.exhausted else None

    def plume_detected(self) -> bool:
        """A detection's follow-up is pending: a quadrant, a maximum chosen, or one to choose."""
        return bool(self.quadrants) or self.selected is not None or self.next_maximum() is not None

    def next_maximum(self, half_life_s: float = 0.0, separation_m: float | None = None) -> BinKey | None:
        """The strongest unvisited local maximum to refine, or None.

        Looked for only after a survey completed (``check_level``): at that survey's level first,
        then coarser levels, strongest first; bins already at the final spacing are not refined
        further. ``half_life_s`` > 0 ages bins (a max counts half per half-life since seen);
        ``separation_m`` skips maxima that near an already localized source (multi-source).
        """
        if self.check_level is None:
            return None
        p = self.params
        for lvl in range(self.check_level, -1, -1):
            if p.is_final_spacing(self.bins.spacing(lvl)):
                continue
            for key in self.bins.local_maxima(lvl, p.require_closed_contour, self.t, half_life_s, p.maxima_priority):
                if key in self.visited:
                    continue
                if separation_m is not None and self.explained(*self.bins.centre(key), separation_m):
                    continue
                return key
        return None

    def explained(self, x: float, y: float, separation_m: float) -> bool:
        """Whether (x, y) lies within ``separation_m`` of a source already localized."""
        return any(math.hypot(x - s["x"], y - s["y"]) < separation_m for s in self.sources)

    # -- bookkeeping the steps share -------------------------------------------------------
    def log(self, kind: str, text: str, data: dict | None = None) -> None:
        """Record a decision with its reason at the current time."""
        self.decisions.append(Decision(self.t, kind, text, data or {}))

    def observe(self, obs: Observation) -> None:
        """Take this tick's observation (once per tick, however many steps read it)."""
        row = (obs.t, obs.x, obs.y, obs.depth, obs.value, *obs.current)
        if self.observations and self.observations[-1][:4] == row[:4]:
            return
        self.observations.append(row)
        self.t = obs.t
        self.xy = (obs.x, obs.y)

    def depth_tolerance(self) -> float:
        """Metres either side of the survey depth within which a reading is survey data."""
        return self.params.depth_tolerance + self.depth_band_half

    def fly(self, plan: Plan, obs: Observation, depth: float | None = None) -> Target:
        """Advance ``plan`` by this tick's observation, bin what it collects, return its target.

        A plan taken up again after another one flew is told so (it rejoins its line). A reading
        taken off the survey depth (diving back after a GPS fix, a depth excursion) still moves
        the survey along but is not survey data. ``depth`` (m) overrides the target's depth (an
        undulating, depth-adaptive survey).
        """
        self.observe(obs)
        self.clock(self.survey_kind(plan), obs.t)
        if plan is not self.last_flown:
            if self.last_flown is not None:  # taken up again (or first flown) after another plan
                plan.resume(obs)
            self.last_flown = plan
            self.spiral_flown = self.spiral_flown or plan is self.spiral
        if plan.kind != SPIRAL and plan.kind != "transit" and abs(obs.depth - plan.depth) > self.depth_tolerance():
            obs = Observation(obs.t, obs.x, obs.y, obs.depth, math.nan, obs.current)
        plan.update(obs, self.log)
        if plan.collecting() and obs.value == obs.value:
            self.bins.add_sample(obs.x, obs.y, obs.value, obs.t)
            self.samples_binned += 1
            if plan.kind == DYNAMIC_LAWNMOWER:
                self.explored.add(self.bins.index(0, obs.x, obs.y))
        if isinstance(plan, LegSurvey) and not plan.legs:  # nothing left to fly: it completes at once
            return Target(b=(obs.x, obs.y), depth=plan.depth, speed=plan.speed, label=f"{plan.name}: nothing to fly")
        target = plan.target()
        if depth is not None and not math.isnan(depth):
            target = dataclasses.replace(target, depth=depth)
        return target

    def survey_kind(self, plan: Plan) -> str:
        """What ``plan`` is, for the time accounting: its kind, with a nested lawnmower told apart
        as ``contour_closing``, ``nested`` (coarser than the final spacing) or ``final_survey``."""
        if isinstance(plan, NestedLawnmower):
            if plan.closing:
                return "contour_closing"
            return "final_survey" if self.params.is_final_spacing(plan.spacing) else "nested"
        return plan.kind

    def clock(self, kind: str, t: float) -> None:
        """Count the time since the last search tick (s) to ``kind``, the survey flown at ``t``."""
        if self._clocked_t is not None and t > self._clocked_t:
            self.time_by_survey[kind] = self.time_by_survey.get(kind, 0.0) + t - self._clocked_t
        self._clocked_t = t if self._clocked_t is None else max(self._clocked_t, t)

    def finish(self, plan: Plan) -> None:
        """A plan completed: keep it, and mark the rows a leg survey flew as surveyed."""
        self.completed.append(plan)
        if isinstance(plan, LegSurvey):
            for keys in plan.completed_rows:
                self.bins.mark_surveyed(keys)

    def finish_maximum_survey(self, plan: NestedLawnmower) -> None:
        """The survey over the chosen maximum completed (refining or closing its contour): the
        choice is spent, and its level's maxima are looked for next (then coarser levels)."""
        self.finish(plan)
        self.nested = None
        self.selected = None
        self.check_level = plan.level

    def label(self, key: BinKey) -> str:
        """The one notation for a bin (:func:`~autonomy.search.bins.bin_label`)."""
        return bin_label(key, self.bins.spacing(key[0]))

    def default_depth(self) -> float:
        """Survey depth for plans that do not measure it: the mission's fixed ``survey_depth``,
        else the middle of the profile range."""
        p = self.params
        return p.survey_depth if p.survey_depth >= 0 else (p.profile_min_depth + p.profile_max_depth) / 2

    def current_depth(self) -> float:
        """The survey depth measured so far, else :meth:`default_depth`."""
        return self.survey_depth if self.survey_depth is not None else self.default_depth()

    # -- plans built from the bins ----------------------------------------------------------
    def inside(self, x: float, y: float, margin_m: float = EDGE_MARGIN_M) -> bool:
        """Inside the region with room to turn (a line end this close to the edge overshoots it)."""
        return self.region is None or (self.region.contains(x, y) and self.region.distance_inside(x, y) >= margin_m)

    def _clip(self, xw: float, xe: float, y: float, step: float) -> tuple[float, float]:
        """Walk a west-east line's ends in until both are inside the region with room to turn."""
        if self.region is not None:
            while not self.inside(xw, y) and xw < xe:
                xw += step
            while not self.inside(xe, y) and xe > xw:
                xe -= step
        return xw, xe

    def nested_survey(self, key: BinKey) -> NestedLawnmower:
        """The nested lawnmower over ``key`` and its 8 neighbours split into bins a third the size:
        one line per row of nested bins not yet surveyed at that resolution, inside the region."""
        block = self.bins.partition(key)
        s = self.bins.spacing(block[0][0])
        return NestedLawnmower(key, block, self.bins.corner(block[0]), 9 * s, self.nested_rows(key),
                               self.current_depth(), self.params.speed, self.xy)

    def nested_rows(self, key: BinKey) -> list[tuple[Point, Point, list[BinKey]]]:
        """The rows :meth:`nested_survey` flies over ``key``: (west end, east end, bins) each."""
        block = self.bins.partition(key)
        s = self.bins.spacing(block[0][0])
        rows = []
        for r in range(9):
            keys = [k for k in block[r * 9:(r + 1) * 9]
                    if k not in self.bins.surveyed
                    and (self.region is None or self.region.contains(*self.bins.centre(k)))]
            if not keys:
                continue
            ys = self.bins.centre(keys[0])[1]
            for run in self._inside_runs(keys):
                xw, xe = self._clip(self.bins.corner(run[0])[0], self.bins.corner(run[-1])[0] + s, ys, s / 4)
                # a row that clips to nothing is not flown where the region is not convex: its
                # point lies at the edge, and the way to it outside (in a convex region it is
                # flown, as it always was)
                if xe - xw > s / 4 or (len(run) == len(keys) and (self.region is None or self.region.convex)):
                    rows.append(((xw, ys), (xe, ys), run))
        return rows

    def _inside_runs(self, keys: list[BinKey]) -> list[list[BinKey]]:
        """A row's bins (west to east) split where the way from one bin's centre to the next
        leaves the region (a notch or a bay across the row): each run is flown as a line of its
        own, and the way between runs is a transit, routed round the region's corners. One run in
        a convex region."""
        runs = [[keys[0]]]
        for k in keys[1:]:
            (xa, y), (xb, _) = self.bins.centre(runs[-1][-1]), self.bins.centre(k)
            steps = max(2, int(math.ceil((xb - xa) / 5.0)))  # every 5 m or less, ends excluded
            if self.region is None or all(self.region.contains(xa + (xb - xa) * i / steps, y) for i in range(1, steps)):
                runs[-1].append(k)
            else:
                runs.append([k])
        return runs

    def survey_under_way(self, key: BinKey, closing: bool = False) -> NestedLawnmower | None:
        """The nested survey under way over ``key``: its refinement, or with ``closing`` its
        contour's closing (the two share a bin, not a spacing); None when it is not the one flying."""
        nested = self.nested
        if nested is None or nested.maximum != key or nested.closing != closing:
            return None
        return nested

    def open_side(self, key: BinKey) -> list[BinKey]:
        """The neighbours of ``key`` (same level) that hold no sample and lie inside the region:
        what a closing survey of its contour flies."""
        return [nb for nb in self.bins.unsampled_neighbours(key)
                if self.region is None or self.region.contains(*self.bins.centre(nb))]

    def closing_survey(self, key: BinKey, keys: list[BinKey]) -> NestedLawnmower:
        """A survey of ``keys`` (unsampled neighbours of ``key``, same level): one line per row.
        Neighbours beyond the nested block ``key`` lies in are created, so its readings fill them."""
        self.bins.create(keys)
        level = key[0]
        s = self.bins.spacing(level)
        rows = []
        for j in sorted({k[2] for k in keys}):
            whole = sorted(k for k in keys if k[2] == j)
            yc = self.bins.centre(whole[0])[1]
            for row in self._inside_runs(whole):
                xw, xe = self._clip(self.bins.corner(row[0])[0], self.bins.corner(row[-1])[0] + s, yc, s / 4)
                if xe - xw > s / 4:
                    rows.append(((xw, yc), (xe, yc), row))
        x0, y0 = self.bins.corner((level, key[1] - 1, key[2] - 1))
        return NestedLawnmower(key, list(keys), (x0, y0), 3 * s, rows, self.current_depth(), self.params.speed,
                               self.xy, closing=True, spacing=s)

    def final_survey_key(self, x: float, y: float) -> BinKey:
        """The bin one level above the final spacing that holds (x, y): its nested survey is final."""
        parent_level = len(self.params.levels()) - 2
        return (parent_level, *self.bins.index(parent_level, x, y))

    def quadrant_lawnmowers(self, corner: Point, depth: float) -> list[DynamicLawnmower]:
        """The four dynamic lawnmowers around ``corner``, in Algorithm 1's push order."""
        p = self.params
        return [DynamicLawnmower(corner, depth, along_deg, across_deg, p.spacing0, p.plume_t, p.min_sections,
                                 p.sections_limit, p.speed, self.region) for along_deg, across_deg in QUADRANTS]

    # -- what the search concluded ----------------------------------------------------------
    def _rank(self, key: BinKey) -> tuple:
        """Order of final-survey bins, best first: by mean reading; when the survey undulated
        through a depth band (depth-adaptive) by max, since a mean then mixes depths."""
        st = self.bins.stats[key]
        return (-(st.max if self.depth_band_half > 0 else st.mean), key)

    def _candidate(self, key: BinKey) -> dict:
        x, y = self.bins.centre(key)
        st = self.bins.stats[key]
        return {"x": x, "y": y, "depth": self.survey_depth, "value": st.max, "mean": st.mean,
                "spacing": self.bins.spacing(key[0]), "level": key[0], "key": list(key)}

    def _pool(self, plan: Plan) -> list[BinKey]:
        """The bins a final survey covers (every level-0 bin for an exhaustive lawnmower)."""
        pool = plan.block if isinstance(plan, NestedLawnmower) else [k for k in self.bins.stats if k[0] == 0]
        keys = [k for k in pool if (st := self.bins.get(k)) is not None and st.count >= 2]
        keys.sort(key=self._rank)
        return keys

    @staticmethod
    def blocks_of(plan: Plan) -> tuple[NestedLawnmower, ...]:
        """The final survey blocks whose readings place ``plan``'s source: ``plan`` and the final
        surveys it re-centred, one after another (not those of another source localized)."""
        chain: list[NestedLawnmower] = []
        block = plan if isinstance(plan, NestedLawnmower) else None
        while block is not None:
            chain.append(block)
            block = block.replaces
        return tuple(chain)

    def best_in(self, plan: Plan) -> dict | None:
        """A final survey's source estimate, as a candidate: the bin with the highest mean reading,
        or with ``top_fraction`` the estimate from its top (:meth:`top_estimate`)."""
        keys = self._pool(plan)
        if not keys:
            return None
        best = self._candidate(keys[0])
        if self.top_fraction <= 0 or not isinstance(plan, NestedLawnmower):
            return best
        blocks = self.blocks_of(plan)
        cache_key = (tuple(id(p) for p in blocks), self.top_fraction, self.up_current)
        hit = self._estimates.get(cache_key) if plan.done else None
        if hit is None:
            hit = self.top_estimate(blocks)
            if plan.done:
                self._estimates[cache_key] = hit
        if hit is None:
            return best
        best.update({"x": hit[0], "y": hit[1], "top_readings": hit[2], "top_level": hit[3]})
        return best

    def up_current_direction(self, obs=None) -> tuple[float, float] | None:
        """Unit vector against the mean current measured over the mission (None: none measured,
        or slower than 1 mm/s). ``obs``: the observations as an array, when already made."""
        import numpy as np

        if obs is None:
            if not self.observations:
                return None
            obs = np.asarray([o[5:7] if len(o) >= 7 else (math.nan, math.nan) for o in self.observations], dtype=float)
        else:
            obs = obs[:, 5:7]
        current = obs[np.all(np.isfinite(obs), axis=1)]
        if not len(current):
            return None
        u = current.mean(axis=0)
        speed = float(np.hypot(u[0], u[1]))
        return None if speed <= 1e-3 else (float(-u[0] / speed), float(-u[1] / speed))

    def block_readings(self, blocks: tuple[NestedLawnmower, ...], obs: NDArray | None = None) -> NDArray:
        """The observations (rows t, x, y, depth, value, current east, north) taken inside any of
        ``blocks`` at its survey depth (within :meth:`depth_tolerance`) with a finite reading.
        ``obs``: every observation as such an array, when already made."""
        import numpy as np

        if obs is None:
            obs = self.observation_array()
        tol = self.depth_tolerance()
        inside = np.zeros(len(obs), dtype=bool)
        for b in blocks:
            (x0, y0), side = b.block_sw, b.block_side
            inside |= ((obs[:, 1] >= x0) & (obs[:, 1] <= x0 + side) & (obs[:, 2] >= y0) & (obs[:, 2] <= y0 + side)
                       & (np.abs(obs[:, 3] - b.depth) <= tol))
        return obs[inside & np.isfinite(obs[:, 4])]

    def observation_array(self) -> NDArray:
        """Every observation as an (n, 7) array: t s, x m, y m, depth m, value, current east and
        north m/s (NaN where not measured)."""
        import numpy as np

        return np.asarray([o[:7] if len(o) >= 7 else (*o[:5], math.nan, math.nan) for o in self.observations],
                          dtype=float).reshape(-1, 7)

    def top_estimate(self, blocks: tuple[NestedLawnmower, ...]) -> tuple[float, float, int, float] | None:
        """Where the source lies from the readings of final survey blocks (x m, y m, readings
        used, the top's level), None without readings: :func:`estimate_from_top` of the readings
        at the survey depth inside them (:meth:`block_readings`), ``top_fraction`` of the
        strongest, moved ``up_current`` toward the top's edge against the mean current measured
        over the mission.

        A plume's top is flat where it dilutes little or the sensor saturates, so the single
        best bin is a noisy pick along it; and its trail runs down-current from the source, so the
        source sits toward the top's up-current side."""
        if not self.observations:
            return None
        obs = self.observation_array()
        rows = self.block_readings(blocks, obs)
        if not len(rows):
            return None
        return estimate_from_top(rows[:, 1:3], rows[:, 4], self.up_current_direction(obs),
                                 self.top_fraction, self.up_current)

    @property
    def sources(self) -> list[dict]:
        """Every localized source: the best bin of each final survey, in the order found."""
        return [b for p in self.final_plans if (b := self.best_in(p)) is not None]

    def candidates(self, n: int = 5) -> list[dict]:
        """The best source candidates, best first: {x, y, depth, value, mean, spacing, level, key}.

        With several sources localized (and the first reported), those; with one reported, the
        source estimate of its final survey (:meth:`best_in`), then its bins ranked by mean reading (the max of a single bin is one noisy sample; the mean of a bin flown
        through is steadier); before any, the local maxima of the finest level that holds
        samples, strongest first.
        """
        if len(self.final_plans) > 1 and not self.report_strongest:
            return self.sources[:n]
        if self.final_plan is not None:
            keys = self._pool(self.final_plan)
            if self.top_fraction > 0 and keys:
                est = self.best_in(self.final_plan)
                return ([est] if est else []) + [self._candidate(k) for k in keys[1:n]]
        else:
            keys = []
            levels = sorted({k[0] for k, st in self.bins.stats.items() if st.count}, reverse=True)
            for lvl in levels:
                keys = self.bins.local_maxima(lvl)
                if keys:
                    break
        return [self._candidate(k) for k in keys[:n]]

    # -- for viewers -----------------------------------------------------------------------
    @property
    def stack(self) -> list[Plan]:
        """The plans started and not finished, oldest first (the last is flown now or next)."""
        plans: list[Plan] = ([self.spiral] if self.spiral_flown else []) + list(self.quadrants)
        plans += [p for p in (self.nested, self.baseline) if p is not None]
        return [p for p in plans if not p.done]

    @property
    def top(self) -> Plan | None:
        """The plan flown now (or next)."""
        stack = self.stack
        return stack[-1] if stack else None
