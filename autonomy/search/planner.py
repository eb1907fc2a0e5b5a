"""Algorithm 1, the autonomous nested search: a plan stack fed one observation per tick.

The stack starts with the spiral. A profile whose maximum reaches ``plume_t`` outside the area
already explored fixes the survey depth (highest-mean profile bin) and pushes four dynamic
lawnmowers around the nearest bin corner, pushed (90,0), (-90,0), (-90,180), (90,180) so the
last runs first. When a survey completes, local maxima are looked for (strongest first, each
refined once): at the completed survey's level, then coarser levels; the first unvisited one
and its 8 neighbours are partitioned and flown as a nested lawnmower one third the spacing.
When no maximum is left, the interrupted dynamic lawnmowers resume, then the spiral. The search
is *localized* when a survey at or below ``final_spacing`` completes; *exhausted* when the stack
empties.
"""

from __future__ import annotations

import dataclasses
import math

from autonomy.search.baselines import LAWNMOWER, MOTH, TRANSIT, ExhaustiveLawnmower, MothTracer, Transit
from autonomy.search.bins import BinKey, SurveyBins
from autonomy.search.geometry import Point, Region, spiral_waypoints
from autonomy.search.params import SearchParams
from autonomy.search.plans import (DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER, SPIRAL, Decision,
                                   DynamicLawnmower, NestedLawnmower, Observation, Plan,
                                   SpiralWithProfiles, Target)
from autonomy.search.profile import Profile, plume_height

STRATEGIES = ("nested", "lawnmower", "oracle", "moth")

#: the paper's four quadrants as (along-track, across-track) pattern angles, in push order
QUADRANTS: tuple[tuple[float, float], ...] = ((90.0, 0.0), (-90.0, 0.0), (-90.0, 180.0), (90.0, 180.0))


class NestedSearchPlanner:
    """The plan stack of Algorithm 1 with its bins, visited set and decision log."""

    def __init__(self, params: SearchParams, start: Point, region: Region | None = None) -> None:
        self.params = params
        self.region = region
        self.bins = SurveyBins(params.spacing0, params.grid_origin)
        self.visited: set[BinKey] = set()
        self.explored: set[tuple[int, int]] = set()  # level-0 bins flown by dynamic lawnmowers
        self.decisions: list[Decision] = []
        self.outcome: str | None = None  # "localized" | "exhausted"
        self.final_plan: NestedLawnmower | ExhaustiveLawnmower | None = None
        self.truth: tuple[float, float, float] | None = None  # (x, y, depth) of the source, simulation only
        self._reprofile: Profile | None = None
        self._reprofile_target = 0.0
        self._last_half: Profile | None = None
        self._depth_logged = 0.0
        self.closing_tried: set[BinKey] = set()
        self._ignored_logged: set[tuple[int, int]] = set()
        self.false_maxima_avoided = 0
        self.refined: list[dict] = []            # every maximum refined: key, centre, value, time
        self.sources: list[dict] = []            # multi-source: every localized source
        self.final_plans: list[NestedLawnmower] = []
        self.survey_depth: float | None = None
        self.completed: list[Plan] = []
        self.detections: list[dict] = []
        self.samples_binned = 0
        #: every observation fed to :meth:`step`, in order: replaying them rebuilds this planner
        #: exactly (bins, visited maxima, plan stack) -- how ``--resume`` restores a mission
        self.observations: list[tuple[float, ...]] = []
        self.strategy = "nested"
        self.start = start

        self._t = 0.0
        self._xy: Point = start
        radius = params.spiral_max_radius or self._far_radius(start)
        spiral = SpiralWithProfiles(spiral_waypoints(start, params.spiral_spacing, radius, region=region),
                                    params.spiral_spacing, params.profile_min_depth, params.profile_max_depth,
                                    params.speed)
        self.stack: list[Plan] = [spiral]
        self._top_id = id(spiral)

    def _far_radius(self, start: Point) -> float:
        if self.region is None:
            return 1500.0
        return max(math.hypot(v[0] - start[0], v[1] - start[1]) for v in self.region.vertices)

    # ------------------------------------------------------------------------------------
    def log(self, kind: str, text: str, data: dict | None = None) -> None:
        """Record a decision with its reason at the current time."""
        self.decisions.append(Decision(self._t, kind, text, data or {}))

    @property
    def top(self) -> Plan | None:
        return self.stack[-1] if self.stack else None

    @property
    def active_kind(self) -> str | None:
        """Kind of the plan being flown (spiral / dynamic_lawnmower / nested_lawnmower), or None."""
        return None if self.outcome or not self.stack else self.stack[-1].kind

    def step(self, obs: Observation) -> Target | None:
        """Feed this tick's observation to the plan on top; return where to go (None when over)."""
        if self.outcome:
            return None
        self.observations.append((obs.t, obs.x, obs.y, obs.depth, obs.value, *obs.current))
        self._t = obs.t
        self._xy = (obs.x, obs.y)
        top = self.stack[-1]
        if id(top) != self._top_id:
            top.resume(obs)
            self._top_id = id(top)
        if self._reprofile is not None:
            self._reprofile.add(obs.x, obs.y, obs.depth, obs.value)
        tol = self.params.depth_tolerance + (self.reprofile_half() if self.params.depth_adaptive else 0.0)
        if top.kind not in (SPIRAL, TRANSIT) and abs(obs.depth - top.depth) > tol:
            # off the survey depth (diving back after a GPS fix, a depth excursion): the position
            # still moves the survey along, the reading is not survey data for sections or bins
            obs = Observation(obs.t, obs.x, obs.y, obs.depth, math.nan, obs.current)
        top.update(obs, self.log)
        if top.collecting() and obs.value == obs.value:
            self.bins.add_sample(obs.x, obs.y, obs.value, obs.t)
            self.samples_binned += 1
            if top.kind == DYNAMIC_LAWNMOWER:
                self.explored.add(self.bins.index(0, obs.x, obs.y))
        if isinstance(top, SpiralWithProfiles) and top.finished_profile is not None:
            self._on_profile(top.finished_profile)
        if isinstance(top, DynamicLawnmower) and top.line_just_ended and not top.done \
                and self.params.maxima_check == "during_survey":
            self._refine_next(0)
        if self.params.depth_adaptive:
            self._adapt_depth(obs, self.stack[-1] if self.stack else top)
        while self.stack and self.stack[-1].done:
            finished = self.stack.pop()
            self.completed.append(finished)
            self._on_complete(finished)
            if self.outcome:
                return None
        if not self.stack:
            if self.sources:
                self.outcome = "localized"
                self.log("localized", f"plan stack empty: {len(self.sources)} source(s) localized")
            else:
                self.outcome = "exhausted"
                self.log("exhausted", "plan stack empty: spiral and every survey complete, no source localized")
            return None
        new_top = self.stack[-1]
        if id(new_top) != self._top_id:
            new_top.resume(obs)
            self._top_id = id(new_top)
            new_top.update(obs, self.log)
        target = new_top.target()
        if self._reprofile is not None and new_top.kind in (DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER):
            # depth-adaptive: undulate through the band around the estimated plume depth
            target = dataclasses.replace(target, depth=self._reprofile_target)
        return target

    # -- depth-adaptive search ---------------------------------------------------------------
    def _adapt_depth(self, obs: Observation, top: Plan) -> None:
        """Undulate across the survey depth during the lawnmowers and follow the plume's depth.

        The paper fixes the survey depth once, at the first contact, and names the failure that
        follows ("the vehicle is not guaranteed to maintain contact with the strongest depth
        band"). Here the track lines undulate within ``reprofile_range`` of the current estimate;
        every descent or ascent is a profile whose highest-mean bin (when it saw the plume)
        becomes the new estimate, and the band moves with it. The bins take every reading within
        the band, so each bin's max is the band's, wherever the band has moved.
        """
        p = self.params
        if top.kind not in (DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER) or self.survey_depth is None:
            self._reprofile = None
            return
        half = self.reprofile_half()
        lo = max(p.profile_min_depth, self.survey_depth - half)
        hi = min(p.profile_max_depth, self.survey_depth + half)
        if self._reprofile is None:
            self._reprofile = Profile()
            self._last_half = None
            self._depth_logged = self.survey_depth
            self._reprofile_target = hi if obs.depth <= self.survey_depth else lo
            return
        tol = 0.15 * max(0.2, hi - lo)
        turned = (self._reprofile_target >= self.survey_depth and obs.depth >= self._reprofile_target - tol) or \
                 (self._reprofile_target < self.survey_depth and obs.depth <= self._reprofile_target + tol)
        if not turned:
            return
        going_down = self._reprofile_target >= self.survey_depth
        # the last two half-cycles (one descent and one ascent) make one profile across the band
        prev, this = self._last_half, self._reprofile
        self._last_half, self._reprofile = this, Profile()
        depths = (prev.depths if prev else []) + this.depths
        values = (prev.values if prev else []) + this.values
        if values and max(values) >= p.plume_t * 0.5:
            peak = max(values)
            core = [(d, v) for d, v in zip(depths, values) if v >= 0.8 * peak]
            est = sum(d * v for d, v in core) / sum(v for _, v in core)
            new = self.survey_depth + 0.5 * (est - self.survey_depth)  # smoothed: one noisy cycle moves it half way
            self.survey_depth = new
            for plan in self.stack:
                if plan.kind in (DYNAMIC_LAWNMOWER, NESTED_LAWNMOWER):
                    plan.depth = new
            if abs(new - self._depth_logged) >= p.profile_bin:
                self.log("depth_changed", f"plume height re-estimated: survey depth {self._depth_logged:.2f} m -> "
                         f"{new:.2f} m (core of the last undulation, max {peak:.2f})", {"depth": new})
                self._depth_logged = new
            lo = max(p.profile_min_depth, new - half)
            hi = min(p.profile_max_depth, new + half)
        self._reprofile_target = lo if going_down else hi

    def reprofile_half(self) -> float:
        """Half the depth band (m) a depth-adaptive survey undulates through."""
        return self.params.reprofile_range or 3 * self.params.profile_bin

    # ------------------------------------------------------------------------------------
    def _on_profile(self, profile: Profile) -> None:
        peak = profile.peak()
        if peak is None:
            return
        d, px, py, pdepth = peak
        if d < self.params.plume_t:
            return
        key0 = self.bins.index(0, px, py)
        if key0 in self.explored:
            if key0 not in self._ignored_logged:  # once per bin: the spiral crosses explored ground often
                self._ignored_logged.add(key0)
                self.log("detection_ignored", f"profile max {d:.2f} >= plume_t {self.params.plume_t:g} at "
                         f"({px:.0f}, {py:.0f}) is inside the explored area")
            return
        if self.params.survey_depth >= 0:
            ph, table = self.params.survey_depth, []
        else:
            ph, table = plume_height(profile.depths, profile.values, self.params.profile_bin,
                                     top=0.0)
        cx, cy = self.bins.nearest_vertex(px, py)
        self.survey_depth = ph
        self.detections.append({"t": self._t, "x": px, "y": py, "value": d, "depth": pdepth,
                                "survey_depth": ph, "corner": (cx, cy), "profile_bins": table})
        self.log("detection", f"plume detected: profile max {d:.2f} >= plume_t {self.params.plume_t:g} at "
                 f"({px:.0f}, {py:.0f}); survey depth {ph:.2f} m (highest mean bin); "
                 f"dynamic lawnmowers around corner ({cx:.0f}, {cy:.0f})",
                 {"x": px, "y": py, "value": d, "depth": ph})
        p = self.params
        for along_deg, across_deg in QUADRANTS:
            self.stack.append(DynamicLawnmower((cx, cy), ph, along_deg, across_deg, p.spacing0, p.plume_t,
                                               p.min_sections, p.sections_limit, p.speed, self.region))

    def _on_complete(self, plan: Plan) -> None:
        if plan.kind in (SPIRAL, TRANSIT):
            return
        if plan.kind == LAWNMOWER:
            self.outcome = "localized"
            self.final_plan = plan  # type: ignore[assignment]
            self.log("localized", f"{plan.name} complete; candidate: its strongest bin")
            return
        if plan.kind == MOTH:
            assert isinstance(plan, MothTracer)
            if plan.declared is not None:
                self.stack.append(self._final_survey_at(*plan.declared))
                self.log("refine", f"final survey around the moth's declared source ({plan.declared[0]:.0f}, "
                         f"{plan.declared[1]:.0f})")
            return
        if plan.kind == NESTED_LAWNMOWER:
            assert isinstance(plan, NestedLawnmower)
            for keys in plan.completed_rows:
                self.bins.mark_surveyed(keys)
            if plan.closing:
                key = plan.maximum
                if not self.bins.is_local_maximum(key, False, self._t, self.params.bin_half_life_s):
                    self.visited.add(key)
                    self.false_maxima_avoided += 1
                    self.log("not_a_maximum", f"bin {key[1:]} (level {key[0]}) is not a maximum once its contour "
                             "is closed: not refined", {"key": key})
            if not plan.closing and plan.spacing <= self.params.final_spacing * (1 + 1e-9):
                self._localized(plan)
                if self.outcome:
                    return
        self._refine_next(plan.level)

    def _localized(self, plan: NestedLawnmower) -> None:
        """A final survey completed: the search is localized (or, multi-source, goes on)."""
        if self.final_plan is None:
            self.final_plan = plan
        self.final_plans.append(plan)
        best = self._best_in(plan)
        where = f" best bin at ({best['x']:.0f}, {best['y']:.0f}) value {best['value']:.2f}" if best else ""
        if not self.params.multi_source:
            self.outcome = "localized"
            self.log("localized", f"final survey at {plan.spacing:.1f} m <= final_spacing "
                     f"{self.params.final_spacing:g} m complete;{where}")
            return
        if best:
            self.sources.append(best)
        self.log("source_localized", f"source {len(self.sources)} localized: final survey at {plan.spacing:.1f} m "
                 f"complete;{where}; going on to the next unexplained maximum")

    def explained(self, x: float, y: float) -> bool:
        """Multi-source: whether (x, y) lies near a source already localized."""
        sep = self.params.source_separation_m or 1.5 * self.params.spacing0
        return any(math.hypot(x - s["x"], y - s["y"]) < sep for s in self.sources)

    def _refine_next(self, level: int) -> bool:
        """Push a nested lawnmower on the strongest unvisited maximum, finest level first.

        With ``closed_contours`` a candidate whose neighbours are not all sampled first gets a
        survey of those neighbours at its own level; it is refined only if it is still a
        maximum once its contour is closed.
        """
        p = self.params
        for lvl in range(level, -1, -1):
            if self.bins.spacing(lvl) <= p.final_spacing * (1 + 1e-9):
                continue  # already at the final resolution
            for key in self.bins.local_maxima(lvl, p.require_closed_contour, self._t, p.bin_half_life_s,
                                              p.maxima_priority):
                if key in self.visited:
                    continue
                cx, cy = self.bins.centre(key)
                if p.multi_source and self.explained(cx, cy):
                    continue
                if p.closed_contours:
                    open_side = [nb for nb in self.bins.unsampled_neighbours(key)
                                 if self.region is None or self.region.contains(*self.bins.centre(nb))]
                    if open_side and key not in self.closing_tried:
                        self.closing_tried.add(key)
                        plan = self._closing_for(key, open_side)
                        if plan.legs:
                            self.log("close_contour", f"closing the contour of bin {key[1:]} (level {lvl}): "
                                     f"{len(open_side)} neighbours unsampled; surveying them first", {"key": key})
                            self.stack.append(plan)
                            return True
                self.visited.add(key)
                plan = self._nested_for(key)
                st = self.bins.stats[key]
                nb = [self.bins.get(n) for n in self.bins.neighbours(key)]
                nb_max = max((s.max for s in nb if s is not None), default=float("nan"))
                self.refined.append({"key": list(key), "x": cx, "y": cy, "value": st.max, "t": self._t})
                self.log("refine", f"refining maximum at bin {key[1:]} (level {lvl}, {self.bins.spacing(lvl):.1f} m): "
                         f"max {st.max:.2f} > neighbours' {nb_max:.2f}; nested survey at {plan.spacing:.1f} m, "
                         f"{len(plan.legs)} track lines", {"key": key, "value": st.max})
                self.stack.append(plan)
                return True
        return False

    def _closing_for(self, key: BinKey, keys: list[BinKey]) -> NestedLawnmower:
        """A survey of ``keys`` (same level as ``key``): one line per row of them."""
        level = key[0]
        s = self.bins.spacing(level)
        rows = []
        for j in sorted({k[2] for k in keys}):
            row = sorted(k for k in keys if k[2] == j)
            xw = self.bins.corner(row[0])[0]
            xe = self.bins.corner(row[-1])[0] + s
            yc = self.bins.centre(row[0])[1]
            if self.region is not None:
                while not self._inside(xw, yc) and xw < xe:
                    xw += s / 4
                while not self._inside(xe, yc) and xe > xw:
                    xe -= s / 4
            if xe - xw > s / 4:
                rows.append(((xw, yc), (xe, yc), row))
        x0, y0 = self.bins.corner((level, key[1] - 1, key[2] - 1))
        depth = self.survey_depth if self.survey_depth is not None else self.params.profile_min_depth
        return NestedLawnmower(key, list(keys), (x0, y0), 3 * s, rows, depth, self.params.speed, self._xy,
                               closing=True, spacing=s)

    def _nested_for(self, key: BinKey) -> NestedLawnmower:
        block = self.bins.partition(key)
        child = block[0][0]
        s = self.bins.spacing(child)
        x0, y0 = self.bins.corner(block[0])
        rows = []
        for r in range(9):
            keys = [k for k in block[r * 9:(r + 1) * 9]
                    if k not in self.bins.surveyed
                    and (self.region is None or self.region.contains(*self.bins.centre(k)))]
            if not keys:
                continue
            ys = self.bins.centre(keys[0])[1]
            xw = self.bins.corner(keys[0])[0]
            xe = self.bins.corner(keys[-1])[0] + s
            if self.region is not None:  # keep the line ends inside the region
                while not self._inside(xw, ys) and xw < xe:
                    xw += s / 4
                while not self._inside(xe, ys) and xe > xw:
                    xe -= s / 4
            rows.append(((xw, ys), (xe, ys), keys))
        depth = self.survey_depth if self.survey_depth is not None else self.params.profile_min_depth
        here = self._last_xy()
        return NestedLawnmower(key, block, (x0, y0), 9 * s, rows, depth, self.params.speed, here)

    def _inside(self, x: float, y: float, margin_m: float = 15.0) -> bool:
        """Inside the region with room to turn (a line end this close to the edge overshoots it)."""
        return self.region is None or (self.region.contains(x, y) and self.region.distance_inside(x, y) >= margin_m)

    def _last_xy(self) -> Point:
        return self._xy

    def replay(self, observations: list[tuple[float, ...]]) -> None:
        """Feed recorded observations (t, x, y, depth, value[, current east, north]) again, in order."""
        for o in observations:
            cur = (o[5], o[6]) if len(o) >= 7 else (math.nan, math.nan)
            self.step(Observation(o[0], o[1], o[2], o[3], o[4], cur))

    # -- strategies -----------------------------------------------------------------------
    def default_depth(self) -> float:
        """Survey depth for strategies that do not measure it: the mission's fixed
        ``survey_depth``, else the middle of the profile range."""
        p = self.params
        return p.survey_depth if p.survey_depth >= 0 else (p.profile_min_depth + p.profile_max_depth) / 2

    def use_strategy(self, strategy: str, truth: tuple[float, float, float] | None = None) -> None:
        """Replace the plan stack by another strategy's: ``nested`` (the paper's), ``lawnmower``
        (exhaustive at final_spacing), ``oracle`` (straight to ``truth`` = (x, y, depth), then
        one final survey), ``moth`` (reactive plume tracing, then one final survey)."""
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; known: {', '.join(STRATEGIES)}")
        if self.observations:
            raise RuntimeError("choose the strategy before the first observation")
        self.strategy = strategy
        p = self.params
        if strategy == "nested":
            return
        if strategy == "lawnmower":
            if self.region is None:
                raise ValueError("the lawnmower strategy needs an operating region to cover")
            self.bins = SurveyBins(p.final_spacing, p.grid_origin)
            self.survey_depth = self.default_depth()
            self.stack = [ExhaustiveLawnmower(self.region, p.final_spacing, self.survey_depth, p.speed, self.start)]
        elif strategy == "oracle":
            if truth is None:
                raise ValueError("the oracle strategy needs the true source, known only in simulation")
            x, y, depth = truth
            self.survey_depth = depth if depth == depth else self.default_depth()
            final = self._final_survey_at(x, y)
            self.stack = [final, Transit((x, y), self.survey_depth, p.speed)]
        else:
            self.survey_depth = self.default_depth()
            self.stack = [MothTracer(self.start, self.survey_depth, p.speed, p.plume_t, self.region,
                                     p.spiral_spacing, p.spiral_max_radius or self._far_radius(self.start))]
        self._top_id = id(self.stack[-1])
        self.log("strategy", f"strategy {strategy}: {self.stack[-1].name}")

    def _final_survey_at(self, x: float, y: float) -> NestedLawnmower:
        """One nested survey at the final resolution around (x, y)."""
        parent_level = len(self.params.levels()) - 2
        key = (parent_level, *self.bins.index(parent_level, x, y))
        self.visited.add(key)
        return self._nested_for(key)

    # ------------------------------------------------------------------------------------
    def _rank(self, key: BinKey) -> tuple:
        """Order of final-survey bins, best first: by mean reading; when the survey undulated
        through a depth band (depth-adaptive) by max, since a mean then mixes depths."""
        st = self.bins.stats[key]
        return (-(st.max if self.params.depth_adaptive else st.mean), key)

    def _best_in(self, plan: NestedLawnmower) -> dict | None:
        """The bin of a final survey with the highest mean reading."""
        keys = [k for k in plan.block if (st := self.bins.get(k)) is not None and st.count >= 2]
        if not keys:
            return None
        k = min(keys, key=self._rank)
        x, y = self.bins.centre(k)
        st = self.bins.stats[k]
        return {"x": x, "y": y, "depth": self.survey_depth, "value": st.max, "mean": st.mean,
                "spacing": self.bins.spacing(k[0]), "level": k[0], "key": list(k)}

    def candidates(self, n: int = 5) -> list[dict]:
        """The best source candidates, best first: {x, y, depth, value, mean, spacing, level, key}.

        When localized, the bins of the final survey ranked by their mean reading (the max of a
        single bin is one noisy sample; the mean of a bin flown through is steadier); otherwise
        the local maxima of the finest level that holds samples, strongest first.
        """
        if self.sources:
            return [dict(s) for s in self.sources[:n]]
        if self.final_plan is not None:
            fp = self.final_plan
            pool = fp.block if isinstance(fp, NestedLawnmower) else [k for k in self.bins.stats if k[0] == 0]
            keys = [k for k in pool if (st := self.bins.get(k)) is not None and st.count >= 2]
            keys.sort(key=self._rank)
        else:
            keys = []
            levels = sorted({k[0] for k, st in self.bins.stats.items() if st.count}, reverse=True)
            for lvl in levels:
                keys = self.bins.local_maxima(lvl)
                if keys:
                    break
        out = []
        for k in keys[:n]:
            x, y = self.bins.centre(k)
            st = self.bins.stats[k]
            out.append({"x": x, "y": y, "depth": self.survey_depth, "value": st.max, "mean": st.mean,
                        "spacing": self.bins.spacing(k[0]), "level": k[0], "key": list(k)})
        return out
