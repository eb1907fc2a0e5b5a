"""The steps of Algorithms 1 and 2 (and of the baselines), each one behaviour's logic.

Every step takes the :class:`~autonomy.search.state.SearchState` and this tick's
:class:`~autonomy.search.plans.Observation` and answers with a :class:`Step`: a status
(``running`` / ``success`` / ``failure``, as a behaviour tree means them), where to go, and a
sentence saying what it is doing or why it failed. Each step first checks whether its goal already
holds (postcondition first), so ticked again after a preemption it skips what is done and resumes
what is not. The order of the steps is the tree's: nothing here calls another step.

Conditions (``plume_detected``, ``localized``, ...) only read the state; steps that fly write it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autonomy.search.baselines import ExhaustiveLawnmower, MothTracer, Transit
from autonomy.search.bins import BinKey, SurveyBins
from autonomy.search.geometry import Point
from autonomy.search.plans import NestedLawnmower, Observation, Target
from autonomy.search.profile import Profile, plume_height
from autonomy.search.state import ProfileInProgress, SearchState

RUNNING, SUCCESS, FAILURE = "running", "success", "failure"


@dataclass(frozen=True, slots=True)
class Step:
    """A step's answer for this tick: ``status``, the ``target`` to steer for (None: keep the
    course), and ``feedback``, what it is doing or why it failed, in words."""

    status: str
    feedback: str
    target: Target | None = None


# -- conditions ---------------------------------------------------------------------------
def plume_detected(s: SearchState) -> Step:
    """SUCCESS while a detection's follow-up (a quadrant, a maximum) is still to fly."""
    if s.plume_detected():
        what = f"{len(s.quadrants)} quadrant(s) pending" if s.quadrants else "a maximum to refine"
        return Step(SUCCESS, f"plume detected ({len(s.detections)} detection(s)); {what}")
    if s.detections:
        return Step(FAILURE, f"{len(s.detections)} detection(s) followed up; nothing pending: back to the spiral")
    return Step(FAILURE, "no plume detected yet")


def localized(s: SearchState) -> Step:
    """SUCCESS once a survey at the final spacing has completed."""
    if s.localized:
        best = s.best_in(s.final_plans[0])
        where = f" at ({best['x']:.0f}, {best['y']:.0f})" if best else ""
        return Step(SUCCESS, f"localized{where}: final survey at {s.final_plans[0].spacing:.1f} m complete")
    finest = min((p.spacing for p in s.completed if isinstance(p, NestedLawnmower) and not p.closing),
                 default=None)
    done = f"finest survey so far {finest:.1f} m" if finest else "no nested survey yet"
    return Step(FAILURE, f"not localized: {done}, final_spacing {s.params.final_spacing:g} m")


def search_finished(s: SearchState) -> Step:
    """SUCCESS once the search is localized or exhausted."""
    if s.outcome:
        return Step(SUCCESS, f"search {s.outcome}")
    return Step(FAILURE, "search under way")


def search_exhausted(s: SearchState) -> Step:
    """SUCCESS once nothing is left to search (the spiral ended with nothing pending)."""
    if s.exhausted:
        return Step(SUCCESS, f"search exhausted; {len(s.sources)} source(s) localized")
    return Step(FAILURE, "search not exhausted")


def maximum_pending(s: SearchState) -> Step:
    """SUCCESS while a chosen maximum awaits its survey, or a completed survey left one to choose."""
    if s.selected is not None:
        return Step(SUCCESS, f"{s.label(s.selected)} chosen")
    key = s.next_maximum()
    if key is not None:
        return Step(SUCCESS, f"{s.label(key)} is an unvisited local maximum")
    return Step(FAILURE, "no unvisited local maximum")


# -- the spiral and its profiles ---------------------------------------------------------
def fly_spiral(s: SearchState, obs: Observation) -> Step:
    """Fly the spiral with yo-yo profiles until a profile detects the plume (SUCCESS).

    A profile whose maximum reaches ``plume_t`` outside the area already explored fixes the
    survey depth (the highest-mean profile bin, or the mission's fixed ``survey_depth``) and
    queues the four dynamic lawnmowers around the nearest bin corner. When the spiral ends the
    search is exhausted; the step keeps RUNNING (holding course) so the tree can conclude.
    """
    sp = s.spiral
    if sp.done:
        if not s.exhausted:
            s.exhausted = True
            s.log("exhausted", "spiral and every survey complete: no source localized" if not s.localized
                  else f"spiral and every survey complete: {len(s.sources)} source(s) localized")
        return Step(RUNNING, "spiral complete: nothing left to search")
    target = s.fly(sp, obs)
    if sp.finished_profile is not None and _on_profile(s, sp.finished_profile):
        return Step(SUCCESS, s.decisions[-1].text, target)
    if sp.done:
        return fly_spiral(s, obs)
    leg = f"waypoint {min(sp.k, len(sp.waypoints) - 1) + 1} of {len(sp.waypoints)}"
    return Step(RUNNING, f"spiral {leg}, profile {sp.profiles_done + 1} "
                         f"({'down' if sp.descending else 'up'}), no detection yet", target)


def _on_profile(s: SearchState, profile: Profile) -> bool:
    """Algorithm 1's detection test on a finished profile; True when it starts the lawnmowers."""
    peak = profile.peak()
    if peak is None:
        return False
    d, px, py, pdepth = peak
    p = s.params
    if d < p.plume_t:
        return False
    key0 = s.bins.index(0, px, py)
    if key0 in s.explored:
        if key0 not in s._ignored_logged:  # once per bin: the spiral crosses explored ground often
            s._ignored_logged.add(key0)
            s.log("detection_ignored", f"profile max {d:.2f} >= plume_t {p.plume_t:g} at ({px:.0f}, {py:.0f}) "
                  "is inside the explored area")
        return False
    table: list[tuple[float, float, int]]
    if p.survey_depth >= 0:
        ph, table = p.survey_depth, []
    else:
        ph, table = plume_height(profile.depths, profile.values, p.profile_bin, top=0.0)
    cx, cy = s.bins.nearest_vertex(px, py)
    s.survey_depth = ph
    s.detections.append({"t": s.t, "x": px, "y": py, "value": d, "depth": pdepth, "survey_depth": ph,
                         "corner": (cx, cy), "profile_bins": table})
    s.log("detection", f"plume detected: profile max {d:.2f} >= plume_t {p.plume_t:g} at ({px:.0f}, {py:.0f}); "
          f"survey depth {ph:.2f} m (highest mean bin); dynamic lawnmowers around corner ({cx:.0f}, {cy:.0f})",
          {"x": px, "y": py, "value": d, "depth": ph})
    s.quadrants.extend(s.quadrant_lawnmowers((cx, cy), ph))
    return True


def profiled(s: SearchState, tag: str) -> Step:
    """SUCCESS once the standalone profile tagged ``tag`` has been flown."""
    if tag in s.profiled:
        return Step(SUCCESS, f"profile for {tag} flown; survey depth {s.current_depth():.2f} m")
    return Step(FAILURE, f"no profile for {tag} yet")


def fly_profile(s: SearchState, obs: Observation, tag: str, at: Point | None = None) -> Step:
    """Profile once through the column (tagged ``tag``, flown once): at ``at`` (x, y m; the vehicle
    goes there first) or where the vehicle is. A profile that reaches ``plume_t`` sets the survey
    depth to its highest-mean bin; a later survey flies at it."""
    if tag in s.profiled:
        return Step(SUCCESS, f"profile for {tag} already flown")
    s.observe(obs)
    s.clock("profile", obs.t)
    p = s.params
    prof = s.profiles_in_progress.setdefault(tag, ProfileInProgress())
    if at is not None and not prof.arrived:
        d = math.hypot(at[0] - obs.x, at[1] - obs.y)
        if d > 15.0:
            go = Target(b=at, depth=s.current_depth(), speed=p.speed, label=f"to the profile for {tag}")
            return Step(RUNNING, f"going to profile for {tag}: {d:.0f} m to go", go)
        prof.arrived = True
    prof.profile.add(obs.x, obs.y, obs.depth, obs.value)
    tol = 0.15 * max(0.5, p.profile_max_depth - p.profile_min_depth)
    if prof.descending and obs.depth >= p.profile_max_depth - tol:
        prof.descending = False
    elif not prof.descending and obs.depth <= p.profile_min_depth + tol:
        s.profiled.add(tag)
        del s.profiles_in_progress[tag]
        peak = prof.profile.peak()
        if peak is not None and peak[0] >= p.plume_t:
            ph, _ = plume_height(prof.profile.depths, prof.profile.values, p.profile_bin, top=0.0)
            s.log("depth_changed", f"profile for {tag}: max {peak[0]:.2f} >= plume_t {p.plume_t:g}; survey depth "
                  f"{s.current_depth():.2f} m -> {ph:.2f} m (highest mean bin)", {"depth": ph})
            s.survey_depth = ph
        else:
            best = f"max {peak[0]:.2f}" if peak is not None else "no reading"
            s.log("profile", f"profile for {tag}: {best} below plume_t {p.plume_t:g}; survey depth stays "
                  f"{s.current_depth():.2f} m")
        return Step(SUCCESS, s.decisions[-1].text)
    depth = p.profile_max_depth if prof.descending else p.profile_min_depth
    here = at if at is not None else (obs.x, obs.y)
    hold = Target(b=here, depth=depth, speed=0.5 * p.speed, label=f"profile for {tag}")
    return Step(RUNNING, f"profiling for {tag}: {'descending' if prof.descending else 'ascending'}, "
                         f"{obs.depth:.1f} m", hold)


# -- the dynamic lawnmowers --------------------------------------------------------------
def fly_next_quadrant(s: SearchState, obs: Observation, depth: float | None = None) -> Step:
    """Fly the next pending dynamic lawnmower (Algorithm 2) until it completes (SUCCESS).

    With ``maxima_check = "during_survey"`` every track-line end also lets the tree look for a
    maximum, which preempts the lawnmower until it is refined; the lawnmower then resumes.
    """
    if not s.quadrants:
        return Step(FAILURE, "no quadrant pending")
    dl = s.quadrants[-1]
    target = s.fly(dl, obs, depth)
    if dl.line_just_ended and not dl.done and s.params.maxima_check == "during_survey":
        s.check_level = 0
    if dl.done:
        s.quadrants.pop()
        s.finish(dl)
        s.check_level = 0
        return Step(SUCCESS, f"{dl.name} complete after {dl.line + 1} track line(s); "
                             f"{len(s.quadrants)} quadrant(s) left", target)
    phase = {"transit": "to the corner", "cross": f"crossing to track {dl.line + 1}",
             "line": f"track {dl.line + 1}, section {len(dl.sections)}"}[dl.phase]
    return Step(RUNNING, f"{dl.name}: {phase}; {len(s.quadrants) - 1} quadrant(s) after this", target)


# -- local maxima and the nested lawnmower -----------------------------------------------
def pick_local_maximum(s: SearchState, half_life_s: float = 0.0, separation_m: float | None = None) -> Step:
    """Choose the maximum to refine (or keep the one chosen): SUCCESS with ``s.selected`` set.

    FAILURE when no survey has completed since the last choice, or none of its maxima is
    unvisited -- the tree then flies the next quadrant or the spiral.
    """
    if s.selected is not None:
        return Step(SUCCESS, f"refining {s.label(s.selected)}")
    if s.check_level is None:
        return Step(FAILURE, "no survey completed since the last maximum was chosen")
    key = s.next_maximum(half_life_s, separation_m)
    if key is None:
        s.check_level = None
        return Step(FAILURE, "no unvisited local maximum in the completed surveys")
    s.selected = key
    return Step(SUCCESS, f"chose {s.label(key)}: strongest unvisited local maximum")


def close_contour(s: SearchState, obs: Observation, maximum: BinKey, depth: float | None = None) -> Step:
    """Before refining ``maximum``, survey its neighbours that hold no sample (once).

    SUCCESS when its contour is closed (or closing was tried); when the closing survey completes
    the maximum is dropped if it no longer is one, and the step holds RUNNING for a tick so that
    the tree chooses again among the maxima, the new readings included.
    """
    nested = s.survey_under_way(maximum, closing=True)
    if nested is None:
        if maximum in s.closing_tried:
            return Step(SUCCESS, f"contour of {s.label(maximum)} closed")
        open_side = s.open_side(maximum)
        s.closing_tried.add(maximum)
        if not open_side:
            return Step(SUCCESS, f"contour of {s.label(maximum)} already closed")
        nested = s.closing_survey(maximum, open_side)
        if not nested.legs:
            return Step(SUCCESS, f"the open side of {s.label(maximum)} "
                                 "lies outside the region")
        s.log("close_contour", f"closing the contour of {s.label(maximum)}: "
              f"{len(open_side)} neighbours unsampled; surveying them first", {"key": maximum})
        s.nested = nested
    target = s.fly(nested, obs, depth)
    if not nested.done:
        return Step(RUNNING, f"closing the contour of {s.label(maximum)}: "
                             f"line {nested.leg + 1} of {len(nested.legs)}", target)
    s.finish_maximum_survey(nested)
    if not s.bins.is_local_maximum(maximum, False, s.t):
        s.visited.add(maximum)
        s.false_maxima_avoided += 1
        s.log("not_a_maximum", f"{s.label(maximum)} is not a maximum once its "
              "contour is closed: not refined", {"key": maximum})
    return Step(RUNNING, f"contour of {s.label(maximum)} closed; choosing again")


def fly_nested_lawnmower(s: SearchState, obs: Observation, maximum: BinKey, depth: float | None = None) -> Step:
    """Refine ``maximum``: a lawnmower over it and its 8 neighbours split into bins a third the
    size (Fig. 5), until it completes (SUCCESS). At the final spacing it localizes the source."""
    nested = s.survey_under_way(maximum)
    if nested is None:
        nested = s.nested_survey(maximum)
        s.visited.add(maximum)
        st = s.bins.stats[maximum]
        nb = [s.bins.get(n) for n in s.bins.neighbours(maximum)]
        nb_max = max((b.max for b in nb if b is not None), default=float("nan"))
        cx, cy = s.bins.centre(maximum)
        s.refined.append({"key": list(maximum), "x": cx, "y": cy, "value": st.max, "t": s.t})
        s.log("refine", f"refining maximum {s.label(maximum)}: max {st.max:.2f} > "
              f"neighbours' {nb_max:.2f}; nested survey at {nested.spacing:.1f} m, {len(nested.legs)} track lines",
              {"key": maximum, "value": st.max})
        s.nested = nested
    target = s.fly(nested, obs, depth)
    if not nested.done:
        return Step(RUNNING, f"nested {nested.spacing:.1f} m survey of {s.label(maximum)}"
                             f": line {nested.leg + 1} of {len(nested.legs)}", target)
    s.finish_maximum_survey(nested)
    if s.params.is_final_spacing(nested.spacing):
        _localize(s, nested)
    return Step(SUCCESS, f"nested {nested.spacing:.1f} m survey of {s.label(maximum)} "
                         "complete", target)


def _localize(s: SearchState, plan: NestedLawnmower | ExhaustiveLawnmower) -> None:
    """A final survey completed: record it as a localized source."""
    s.final_plans.append(plan)
    best = s.best_in(plan)
    where = f" best bin at ({best['x']:.0f}, {best['y']:.0f}) value {best['value']:.2f}" if best else ""
    if len(s.final_plans) == 1:
        s.log("localized", f"final survey at {plan.spacing:.1f} m <= final_spacing {s.params.final_spacing:g} m "
              f"complete;{where}")
    else:
        s.log("source_localized", f"source {len(s.final_plans)} localized: final survey at {plan.spacing:.1f} m "
              f"complete;{where}")


# -- baselines ---------------------------------------------------------------------------
def fly_exhaustive_lawnmower(s: SearchState, obs: Observation) -> Step:
    """Baseline: a boustrophedon over the whole region at ``final_spacing``; its strongest bin is
    the candidate (SUCCESS when complete)."""
    if s.localized:
        return Step(SUCCESS, "exhaustive lawnmower complete")
    if s.baseline is None:
        if s.region is None:
            return Step(FAILURE, "the exhaustive lawnmower needs an operating region to cover")
        if s.samples_binned:
            return Step(FAILURE, "the exhaustive lawnmower bins at final_spacing: it must fly first")
        s.bins = SurveyBins(s.params.final_spacing, s.params.grid_origin)
        s.survey_depth = s.default_depth()
        s.baseline = ExhaustiveLawnmower(s.region, s.params.final_spacing, s.survey_depth, s.params.speed, s.start)
        s.log("strategy", f"{s.baseline.name}: {len(s.baseline.legs)} track lines")
    plan = s.baseline
    assert isinstance(plan, ExhaustiveLawnmower)
    target = s.fly(plan, obs)
    if plan.done:
        s.finish(plan)
        s.final_plans.append(plan)
        s.log("localized", f"{plan.name} complete; candidate: its strongest bin")
        return Step(SUCCESS, f"{plan.name} complete")
    return Step(RUNNING, f"{plan.name}: line {plan.leg + 1} of {len(plan.legs)}", target)


def fly_to_point(s: SearchState, obs: Observation, point: tuple[float, ...]) -> Step:
    """Go straight to ``point`` (x, y[, depth]) at its depth (else the default survey depth)."""
    goal: Point = (float(point[0]), float(point[1]))
    if goal in s.finished_points:
        return Step(SUCCESS, f"at ({goal[0]:.0f}, {goal[1]:.0f})")
    plan = s.baseline
    if not isinstance(plan, Transit) or plan.goal != goal:
        depth = float(point[2]) if len(point) > 2 and point[2] == point[2] else s.default_depth()
        s.survey_depth = depth
        plan = s.baseline = Transit(goal, depth, s.params.speed)
        s.log("strategy", f"{plan.name}")
    target = s.fly(plan, obs)
    if plan.done:
        s.finish(plan)
        s.baseline = None
        s.finished_points.append(goal)
        return Step(SUCCESS, f"arrived at ({goal[0]:.0f}, {goal[1]:.0f})")
    d = math.hypot(goal[0] - obs.x, goal[1] - obs.y)
    return Step(RUNNING, f"{plan.name}: {d:.0f} m to go", target)


def fly_final_survey(s: SearchState, obs: Observation, around: tuple[float, ...]) -> Step:
    """One nested survey at the final spacing around ``around`` (x, y): localizes (SUCCESS)."""
    key = s.final_survey_key(float(around[0]), float(around[1]))
    if s.localized:
        return Step(SUCCESS, "final survey complete")
    # a closing of the same bin's contour under way (a committed final survey interrupts it) is
    # not the final survey: it is replaced
    nested = s.survey_under_way(key)
    if nested is None:
        s.visited.add(key)
        nested = s.nested = s.nested_survey(key)
        s.log("refine", f"final survey around ({around[0]:.0f}, {around[1]:.0f}): nested {nested.spacing:.1f} m "
              f"over {s.label(key)}", {"key": key})
    target = s.fly(nested, obs)
    if not nested.done:
        return Step(RUNNING, f"final {nested.spacing:.1f} m survey: line {nested.leg + 1} of {len(nested.legs)}",
                    target)
    s.finish(nested)
    s.nested = None
    _localize(s, nested)
    return Step(SUCCESS, "final survey complete")


def trace_plume_up_current(s: SearchState, obs: Observation) -> tuple[Step, Point | None]:
    """Baseline: moth-style tracing (surge up-current on contact, cast on loss) until it declares
    a source (SUCCESS, with the declared point); exhausted if it ends without one."""
    plan = s.baseline
    if not isinstance(plan, MothTracer):
        flown = next((p for p in reversed(s.completed) if isinstance(p, MothTracer)), None)
        if flown is not None:
            declared = flown.declared
            if declared is not None:
                return Step(SUCCESS, f"source declared at ({declared[0]:.0f}, {declared[1]:.0f})"), declared
            return Step(RUNNING, "moth ended without declaring a source"), None
        p = s.params
        s.survey_depth = s.default_depth()
        plan = s.baseline = MothTracer(s.start, s.survey_depth, p.speed, p.plume_t, s.region, p.spiral_spacing,
                                       p.spiral_max_radius or s.far_radius())
        s.log("strategy", "moth: reactive plume tracing")
    target = s.fly(plan, obs)
    if plan.done:
        s.finish(plan)
        s.baseline = None
        if plan.declared is None:
            s.exhausted = True
            s.log("exhausted", "moth search ended without declaring a source")
            return Step(RUNNING, "moth ended without declaring a source"), None
        return Step(SUCCESS, f"source declared at ({plan.declared[0]:.0f}, {plan.declared[1]:.0f})"), plan.declared
    return Step(RUNNING, f"moth: {plan.phase}", target), None


# -- beyond the paper: the depth-adaptive survey -------------------------------------------
def follow_plume_depth(s: SearchState, obs: Observation, band_half_m: float) -> tuple[Step, float]:
    """Undulate the lawnmowers through ``band_half_m`` either side of the survey depth and follow
    the plume's depth: the depth (m) the survey should fly now (NaN: its own).

    The paper fixes the survey depth once, at the first contact, and names the failure that
    follows ("the vehicle is not guaranteed to maintain contact with the strongest depth band").
    Here every descent or ascent is a profile; the last two together (one down, one up) give the
    depth of the strongest readings (those within 80 % of the cycle's max, value-weighted), and
    the survey depth moves half way toward it. Readings anywhere in the band are survey data, and
    final-survey bins are then ranked by max, since a mean would mix depths.
    """
    p = s.params
    u = s.undulation
    half = band_half_m or 3 * p.profile_bin
    s.depth_band_half = half
    if u.profile is not None:
        u.profile.add(obs.x, obs.y, obs.depth, obs.value)
    active = s.last_flown
    if active is None or active.done or active.kind not in ("dynamic_lawnmower", "nested_lawnmower") \
            or s.survey_depth is None:
        u.profile = None
        return Step(SUCCESS, "not in a lawnmower: holding no depth band"), math.nan
    lo = max(p.profile_min_depth, s.survey_depth - half)
    hi = min(p.profile_max_depth, s.survey_depth + half)
    if u.profile is None:
        u.profile, u.last_half, u.logged = Profile(), None, s.survey_depth
        u.target = hi if obs.depth <= s.survey_depth else lo
        return Step(SUCCESS, f"undulating {lo:.1f}-{hi:.1f} m around {s.survey_depth:.2f} m"), u.target
    tol = 0.15 * max(0.2, hi - lo)
    going_down = u.target >= s.survey_depth
    turned = (going_down and obs.depth >= u.target - tol) or (not going_down and obs.depth <= u.target + tol)
    if turned:
        prev, this = u.last_half, u.profile
        u.last_half, u.profile = this, Profile()
        depths = (prev.depths if prev else []) + this.depths
        values = (prev.values if prev else []) + this.values
        if values and max(values) >= p.plume_t * 0.5:
            peak = max(values)
            core = [(d, v) for d, v in zip(depths, values) if v >= 0.8 * peak]
            est = sum(d * v for d, v in core) / sum(v for _, v in core)
            new = s.survey_depth + 0.5 * (est - s.survey_depth)  # one noisy cycle moves it half way
            s.survey_depth = new
            for plan in [*s.quadrants, s.nested]:
                if plan is not None:
                    plan.depth = new
            if abs(new - u.logged) >= p.profile_bin:
                s.log("depth_changed", f"plume height re-estimated: survey depth {u.logged:.2f} m -> {new:.2f} m "
                      f"(core of the last undulation, max {peak:.2f})", {"depth": new})
                u.logged = new
            lo = max(p.profile_min_depth, new - half)
            hi = min(p.profile_max_depth, new + half)
        u.target = lo if going_down else hi
    return Step(SUCCESS, f"undulating {lo:.1f}-{hi:.1f} m around {s.survey_depth:.2f} m, "
                         f"heading for {u.target:.1f} m"), u.target
