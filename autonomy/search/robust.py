"""Ingredients of a robust nested search, as pure functions (no py_trees, no planner state).

Each answers one question the paper's rules answer badly on worlds they were not tuned on
(issue 12's failures), from the physics of a plume rather than from any world's draws:

* :func:`quadrant_order` -- which dynamic lawnmower to fly first: the quadrant the evidence points
  to (where the strong readings lie around the corner, and up-current of the detection, since a
  plume is carried away from its source), not always the one the paper pushed last.
* :func:`line_should_end_relative` -- a section rule for a plume above ``plume_t`` everywhere: a
  line also ends once its sections fall below a fraction of the strongest section seen and keep
  falling, i.e. it has passed the plume's core.
* :func:`survey_time_s`, :func:`plan_fits`, :func:`time_needed_s` -- planning to the time left:
  a re-centring or an unexplained maximum's check is only begun when it and the way home fit
  before the timeout, and :func:`final_survey_due` commits a final survey around the best maximum
  when only that still fits.
* :func:`trail_head` -- where to refine a coarse maximum from: the up-current head of its plume,
  where the source sits, not wherever a burst passing down the trail read highest.
* :func:`unexplained_key` -- after localizing, the strongest maximum seen that no localized
  source explains (far from them, and nearly as strong), to check with the time left.
* :func:`rank_maxima` -- an order of maxima robust to sensor noise: maxima whose difference is
  within the noise of a bin maximum are a tie, broken by the bins' means (many samples, not one).

Angles follow :func:`autonomy.search.geometry.unit`: pattern angles in degrees, 0 = east, CCW.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autonomy.search.geometry import Point, unit, way_m
from autonomy.search.params import reaches_final
from autonomy.search.plans import NestedLawnmower

if TYPE_CHECKING:
    from autonomy.search.bins import BinKey
    from autonomy.search.state import SearchState

Quadrant = tuple[float, float]  # (along_deg, across_deg) of a dynamic lawnmower


def quadrant_direction(q: Quadrant) -> Point:
    """Unit vector from the corner into quadrant ``q`` (its diagonal)."""
    a, c = unit(math.radians(q[0])), unit(math.radians(q[1]))
    x, y = a[0] + c[0], a[1] + c[1]
    n = math.hypot(x, y) or 1.0
    return x / n, y / n


def evidence_direction(corner: Point, readings: Sequence[tuple[float, float, float]], plume_t: float,
                       current: Point | None = None, current_weight: float = 0.5) -> Point | None:
    """Where the source most likely lies from ``corner``, as a unit vector (None: no evidence).

    ``readings``: (x m, y m, value) seen so far (the spiral's profiles and tracks). The readings at
    or above ``plume_t`` pull toward themselves, each by how far it exceeds ``plume_t`` (the
    plume's core is where it reads highest). ``current`` (east, north m/s, measured) adds an
    up-current pull of ``current_weight``: the plume detected here came from up-current.
    """
    sx = sy = total = 0.0
    for x, y, v in readings:
        if not v >= plume_t:
            continue
        w = v - plume_t + 1e-9
        dx, dy = x - corner[0], y - corner[1]
        d = math.hypot(dx, dy)
        if d < 1e-6:
            continue
        sx, sy, total = sx + w * dx / d, sy + w * dy / d, total + w
    ex, ey = (sx / total, sy / total) if total > 0 else (0.0, 0.0)
    if current is not None and all(math.isfinite(c) for c in current):
        speed = math.hypot(*current)
        if speed > 1e-3:
            ex -= current_weight * current[0] / speed
            ey -= current_weight * current[1] / speed
    n = math.hypot(ex, ey)
    return None if n < 1e-9 else (ex / n, ey / n)


def quadrant_order(quadrants: Sequence[Quadrant], direction: Point | None) -> list[Quadrant]:
    """``quadrants`` best first: by how well their diagonal points along ``direction``; the given
    order when there is no evidence. Ties keep the given order (deterministic)."""
    if direction is None:
        return list(quadrants)
    score = {q: quadrant_direction(q)[0] * direction[0] + quadrant_direction(q)[1] * direction[1]
             for q in quadrants}
    return sorted(quadrants, key=lambda q: (-round(score[q], 9), list(quadrants).index(q)))


def line_should_end_relative(means: Sequence[float], plume_t: float, seen_max: float, min_sections: int,
                             sections_limit: int, fraction: float = 0.5) -> bool:
    """The paper's section rule with its threshold raised to ``fraction`` of the strongest section
    mean seen (``seen_max``) when that is above ``plume_t``.

    After ``min_sections`` sections, the line ends when its last ``sections_limit`` valid section
    means are all below max(``plume_t``, ``fraction`` x ``seen_max``) and strictly decreasing. In a
    plume that reads above ``plume_t`` along whole lines this ends a line past the core instead
    of at the region's edge; where the plume is weak it is the paper's rule.
    """
    valid = [m for m in means if not math.isnan(m)]
    if len(means) < min_sections or len(valid) < sections_limit:
        return False
    threshold = max(plume_t, fraction * seen_max if math.isfinite(seen_max) else plume_t)
    last = valid[-sections_limit:]
    return all(m < threshold for m in last) and all(b < a for a, b in itertools.pairwise(last))


#: share of a survey's time spent surfacing for GPS fixes: up to 2 min every 10 min
GPS_FRACTION = 0.2


def survey_time_s(legs: Sequence[tuple[Point, Point]], start: Point, speed: float, turn_s: float = 30.0) -> float:
    """Seconds to fly ``legs`` in order from ``start`` at ``speed`` m/s, ``turn_s`` per line."""
    if speed <= 0:
        raise ValueError("speed must be positive")
    dist, here = 0.0, start
    for a, b in legs:
        dist += math.dist(here, a) + math.dist(a, b)
        here = b
    return dist / speed + turn_s * len(legs)


def plan_fits(now_s: float, timeout_s: float, survey_s: float, home_m: float, speed: float,
              margin: float = 1.15, surface_fraction: float = GPS_FRACTION, home_speed: float | None = None) -> bool:
    """Whether a survey of ``survey_s`` seconds, then the way home (``home_m`` at ``home_speed``
    m/s; None: ``speed``), fit before ``timeout_s``, with a ``margin`` factor on the survey and
    ``surface_fraction`` of the time spent at GPS surfacings."""
    need = survey_s * margin * (1 + surface_fraction) + home_m / (home_speed or speed)
    return now_s + need <= timeout_s


@dataclass(frozen=True)
class Maximum:
    """A local maximum seen: bin centre (m), its max and mean readings, samples in it."""

    x: float
    y: float
    max: float
    mean: float
    count: int


def rank_maxima(maxima: Sequence[Maximum], noise_sd: float, k: float = 2.0) -> list[Maximum]:
    """Maxima best first, treating maxima within the noise as ties.

    A bin's max is one noisy sample: two maxima differing by less than ``k * noise_sd * sqrt(2)``
    are not told apart by it. Maxima are grouped greedily from the strongest down by that
    tolerance; within a group the higher mean (a steadier estimate from many samples) wins, then
    the larger max, then position (deterministic).
    """
    tol = k * noise_sd * math.sqrt(2.0)
    ordered = sorted(maxima, key=lambda m: (-m.max, m.x, m.y))
    out: list[Maximum] = []
    i = 0
    while i < len(ordered):
        top = ordered[i].max
        group = [m for m in ordered[i:] if top - m.max <= tol]
        i += len(group)
        out.extend(sorted(group, key=lambda m: (-m.mean, -m.max, m.x, m.y)))
    return out


# -- the robust search's steps over the search state (thin nodes in behaviours/robust.py) ----------
# They follow autonomy/search/steps.py: each takes the SearchState, answers with a Step, and checks
# first whether its goal already holds. Bookkeeping lives in ``s.robust``.

def _steps():  # late import: steps imports state, which this module must not need at import time
    from autonomy.search import steps

    return steps


def order_quadrants(s, current_window_s: float = 1800.0, current_weight: float = 0.5):
    """Reorder a fresh detection's four dynamic lawnmowers so the one the evidence points to flies
    first (once per detection; SUCCESS always). Evidence: the readings at or above ``plume_t`` seen
    so far, and the mean current measured over the last ``current_window_s``."""
    st = _steps()
    n = len(s.detections)
    done = s.robust.setdefault("ordered", set())
    if not s.quadrants or n in done:
        return st.Step(st.SUCCESS, "quadrant order kept")
    done.add(n)
    if any(q.phase != "transit" or q.line > 0 for q in s.quadrants):
        return st.Step(st.SUCCESS, "a quadrant is under way: order kept")
    corner = s.detections[-1]["corner"]
    obs = s.observations
    readings = [(o[1], o[2], o[4]) for o in obs if o[4] == o[4]]
    recent = [o for o in obs if len(o) >= 7 and o[0] >= s.t - current_window_s and o[5] == o[5] and o[6] == o[6]]
    current = ((sum(o[5] for o in recent) / len(recent), sum(o[6] for o in recent) / len(recent))
               if recent else None)
    direction = evidence_direction(corner, readings, s.params.plume_t, current, current_weight)
    quads = [(q.along_deg, q.across_deg) for q in s.quadrants]
    best_first = quadrant_order(quads, direction)
    by_key = {(q.along_deg, q.across_deg): q for q in s.quadrants}
    s.quadrants[:] = [by_key[k] for k in reversed(best_first)]  # the last is flown first
    first = s.quadrants[-1].name
    where = "no evidence" if direction is None else f"evidence toward ({direction[0]:+.2f}, {direction[1]:+.2f})"
    s.log("quadrant_order", f"quadrants ordered by the evidence ({where}): {first} first")
    return st.Step(st.SUCCESS, f"{first} first ({where})")


def end_lines_relative(s, fraction: float = 0.5):
    """Give every pending dynamic lawnmower the relative line-ending rule (SUCCESS always)."""
    st = _steps()
    for q in s.quadrants:
        q.relative_fraction = fraction
    return st.Step(st.SUCCESS, f"lines also end below {fraction:.0%} of the strongest section seen")


def chain_length_m(spacing_m: float, final_spacing_m: float) -> float:
    """Track length (m) to refine a maximum of bins ``spacing_m`` down to the final survey: each
    nested survey flies 9 lines over a block 3 bins wide plus the crossings (about 27.9 bins)."""
    total, s = 0.0, spacing_m
    while not reaches_final(s, final_spacing_m):
        total += 27.9 * s
        s /= 3.0
    return total


def time_needed_s(length_m: float, speed: float, gps_overhead: float = 0.35) -> float:
    """Seconds to fly ``length_m`` at ``speed`` m/s with ``gps_overhead`` of it spent surfacing and
    turning (a 2 min GPS fix every 10 min is 20 %)."""
    return length_m / speed * (1 + gps_overhead)


def final_survey_due(s, now_s: float, timeout_s: float):
    """SUCCESS (with ``s.robust["final_around"]`` set) when the search has a candidate, is not
    localized, and only a final survey still fits before the timeout: the search then commits to
    a final survey around its best maximum instead of timing out with a candidate."""
    st = _steps()
    p = s.params
    if s.localized:
        return st.Step(st.FAILURE, "localized")
    if "final_around" in s.robust:
        return st.Step(st.SUCCESS, "final survey committed before the timeout")
    nested = s.nested
    if nested is not None and not nested.closing and p.is_final_spacing(nested.spacing):
        return st.Step(st.FAILURE, "the final survey is under way")
    final_s = time_needed_s(chain_length_m(3 * p.final_spacing, p.final_spacing), p.speed)
    left = timeout_s - now_s
    if left > final_s * 1.5:
        return st.Step(st.FAILURE, f"{left:.0f} s to the timeout; a final survey needs about {final_s:.0f} s")
    best = _best_maximum(s)
    if best is None:
        return st.Step(st.FAILURE, "no candidate yet")
    s.robust["final_around"] = best
    # the refinement it interrupts is given up, not resumed once localized (it would read as an
    # unexplained maximum's check under way and fly on into the timeout)
    dropped = "" if s.selected is None else f"; the refinement of {s.label(s.selected)} is given up"
    s.selected = None
    s.log("commit_final", f"{left:.0f} s to the timeout: a final survey around ({best[0]:.0f}, {best[1]:.0f}), "
          f"the strongest maximum at the finest level flown, before it strikes{dropped}")
    return st.Step(st.SUCCESS, "final survey committed before the timeout")


def _best_maximum(s) -> tuple[float, float] | None:
    """Centre of the strongest local maximum at the finest level that holds samples."""
    levels = sorted({k[0] for k, stt in s.bins.stats.items() if stt.count}, reverse=True)
    for lvl in levels:
        keys = s.bins.local_maxima(lvl)
        if keys:
            return s.bins.centre(keys[0])
    return None


def strongest_localized(s) -> float:
    """The strongest localized source's best-bin max (inf before any is localized): what the
    unexplained check and the exploration measure other maxima against."""
    return max((b["value"] for b in s.sources), default=math.inf)


def robust_finished(s, now_s: float, timeout_s: float, fraction: float = 0.8, home: Point | None = None,
                    home_speed: float | None = None):
    """SUCCESS when the search may end: exhausted, or localized and no unexplained maximum nearly
    as strong as the localized source is left that could be refined to the final survey, and the
    vehicle brought back to ``home`` (the recovery point; None: not timed) at ``home_speed`` m/s
    (None: the survey speed), before the timeout. FAILURE keeps searching (the tree then checks
    that maximum)."""
    st = _steps()
    if s.exhausted:
        return st.Step(st.SUCCESS, "search exhausted")
    if not s.localized:
        return st.Step(st.FAILURE, "not localized")
    key = unexplained_key(s, now_s, timeout_s, fraction, home, home_speed)
    if key is None:
        return st.Step(st.SUCCESS, f"localized; no unexplained maximum to check ({len(s.final_plans)} localized)")
    return st.Step(st.FAILURE, f"localized; checking the unexplained maximum {key} first")


def trail_head(s: SearchState, maximum: BinKey, fraction: float = 0.5, reach_bins: int = 0) -> BinKey:
    """Where a coarse ``maximum`` is best refined from: the most up-current bin of its plume's
    strong core (the same-level bins reading at least ``fraction`` of its max, and ``plume_t``,
    that connect to it through one another, 8 ways) not refined already. Up-current is against
    the mean current measured over the mission. ``maximum`` itself when no such bin lies half a bin
    or more further up-current, or no current was measured.

    A plume is carried away from its source, and where it pulses, a burst passing down its trail
    outreads the source's own bin: the strongest bin lies anywhere along the trail, while the
    source sits at its up-current head. Bins at half the maximum still belong to the trail's
    core; a weaker plume joined to it only by its faint edges (a decoy's) does not."""
    up = s.up_current_direction()
    if up is None:
        return maximum
    floor = max(s.params.plume_t, fraction * s.bins.stats[maximum].max)
    refined = {tuple(r["key"]) for r in s.refined}
    core, todo = {maximum}, [maximum]
    while todo:
        for n in s.bins.neighbours(todo.pop()):
            b = s.bins.get(n)
            if n not in core and b is not None and b.max >= floor:
                core.add(n)
                todo.append(n)

    def along(k: BinKey) -> float:
        x, y = s.bins.centre(k)
        return x * up[0] + y * up[1]

    def within_reach(k: BinKey) -> bool:
        return reach_bins <= 0 or max(abs(k[1] - maximum[1]), abs(k[2] - maximum[2])) <= reach_bins

    heads = [k for k in core if k == maximum or (k not in refined and within_reach(k))]
    head = max(heads, key=lambda k: (along(k), s.bins.stats[k].max, k))
    return head if along(head) - along(maximum) >= 0.5 * s.bins.spacing(maximum[0]) else maximum


def refine_from_trail_head(s: SearchState, maximum: BinKey, fraction: float = 0.5, reach_bins: int = 0,
                           levels: int = 1):
    """Before the first source is localized, a ``maximum`` chosen for refinement on one of the
    ``levels`` coarsest levels (1: the coarsest only) is refined from its plume's
    :func:`trail_head` (decided once per maximum; the maximum then counts as visited). SUCCESS
    always, with ``s.robust["refine_at"][maximum]`` the bin to refine."""
    st = _steps()
    chosen = s.robust.setdefault("refine_at", {})
    if maximum not in chosen:
        head = maximum
        if maximum[0] < levels and not s.localized and s.bins.get(maximum) is not None:
            head = trail_head(s, maximum, fraction, reach_bins)
        chosen[maximum] = head
        if head != maximum:
            s.visited.add(maximum)
            s.log("trail_head", f"{s.label(maximum)} (max {s.bins.stats[maximum].max:.2f}): its plume runs on "
                  f"up-current to {s.label(head)} (max {s.bins.stats[head].max:.2f}); refining from there",
                  {"key": maximum, "head": head})
    head = chosen[maximum]
    if head == maximum:
        return st.Step(st.SUCCESS, f"refining {s.label(maximum)} itself")
    return st.Step(st.SUCCESS, f"refining {s.label(maximum)} from its trail's head {s.label(head)}")


def unexplained_key(s, now_s: float, timeout_s: float, fraction: float = 0.8, home: Point | None = None,
                    home_speed: float | None = None):
    """The strongest unvisited maximum (any level) that no localized source explains (none lies
    within 1.5 of its own level's bins of it: 225 m for a 150 m bin, 75 m for a 50 m one, beyond the
    final block a 50 m maximum's source was surveyed in), reading at
    least ``fraction`` of the strongest localized source's max, whose refinement and then the way
    from it to ``home`` (the recovery point; None: not timed, flown at ``home_speed`` m/s; None:
    the survey speed) fit in the time left; None when there is none. While a check is under way,
    the maximum being refined."""
    p = s.params
    if s.selected is not None or s.nested is not None:  # a check under way
        return s.selected or s.nested.maximum
    strongest = strongest_localized(s)
    left = timeout_s - now_s
    for lvl in sorted({k[0] for k in s.bins.stats}, reverse=True):
        spacing = s.bins.spacing(lvl)
        if p.is_final_spacing(spacing):
            continue
        sep = 1.5 * spacing
        for key in s.bins.local_maxima(lvl, p.require_closed_contour, s.t):
            centre = s.bins.centre(key)
            if key in s.visited or s.explained(*centre, sep) or s.bins.stats[key].max < fraction * strongest:
                continue
            back_s = 0.0 if home is None else way_m(s.region, centre, home) / (home_speed or p.speed)
            if time_needed_s(chain_length_m(spacing, p.final_spacing) + math.dist(s.xy, centre), p.speed) + back_s <= left:
                return key
    return None


def pick_robust_maximum(s: SearchState, noise_sd: float, now_s: float, timeout_s: float, fraction: float = 0.8,
                        home: Point | None = None, home_speed: float | None = None):
    """Choose the maximum to refine. Before localizing: the strongest unvisited local maximum with
    maxima within the noise ranked by their mean (:func:`rank_maxima`). After: the unexplained
    maximum :func:`unexplained_key` names (``home``: the recovery point its time counts the way
    back to, at ``home_speed`` m/s). SUCCESS with ``s.selected`` set, else FAILURE."""
    st = _steps()
    from autonomy.search.bins import bin_label

    if s.selected is not None:
        return st.Step(st.SUCCESS, f"refining {bin_label(s.selected, s.bins.spacing(s.selected[0]))}")
    if s.localized:
        key = unexplained_key(s, now_s, timeout_s, fraction, home, home_speed)
        if key is None:
            return st.Step(st.FAILURE, "no unexplained maximum to check")
        s.selected = key
        s.log("check_unexplained", f"localized, but {bin_label(key, s.bins.spacing(key[0]))} (max "
              f"{s.bins.stats[key].max:.2f}) is unexplained: refining it before reporting the strongest")
        return st.Step(st.SUCCESS, f"checking unexplained {bin_label(key, s.bins.spacing(key[0]))}")
    if s.check_level is None:
        return st.Step(st.FAILURE, "no survey completed since the last maximum was chosen")
    p = s.params
    for lvl in range(s.check_level, -1, -1):
        if p.is_final_spacing(s.bins.spacing(lvl)):
            continue
        found = [k for k in s.bins.local_maxima(lvl, p.require_closed_contour, s.t) if k not in s.visited]
        if not found:
            continue
        ms = [Maximum(*s.bins.centre(k), s.bins.stats[k].max, s.bins.stats[k].mean, s.bins.stats[k].count)
              for k in found]
        order = rank_maxima(ms, noise_sd)
        key = found[ms.index(order[0])]
        s.selected = key
        tie = "" if order[0] is ms[0] else f" (within the noise of {bin_label(found[0], s.bins.spacing(lvl))}; higher mean)"
        return st.Step(st.SUCCESS, f"chose {bin_label(key, s.bins.spacing(lvl))}: strongest unvisited maximum{tie}")
    s.check_level = None
    return st.Step(st.FAILURE, "no unvisited local maximum in the completed surveys")


def estimate_margin_m(s: SearchState) -> float | None:
    """How far (m) the reported source estimate lies inside its final survey's block (negative:
    outside); None when nothing is localized or the final survey is not a block."""
    found = _estimate_and_margin(s)
    return None if found is None else found[1]


def _estimate_and_margin(s: SearchState) -> tuple[dict, float] | None:
    """The reported source estimate and its margin inside the final block (:func:`estimate_margin_m`)."""
    plan = s.final_plan
    est = s.best_in(plan) if plan is not None else None
    sw, side = getattr(plan, "block_sw", None), getattr(plan, "block_side", None)
    if est is None or sw is None or side is None:
        return None
    x, y = est["x"], est["y"]
    return est, min(x - sw[0], sw[0] + side - x, y - sw[1], sw[1] + side - y)


def estimate_inside(s: SearchState, now_s: float, timeout_s: float, home: Point | None,
                    edge_bins: float = 1.5, max_recentres: int = 2, home_speed: float | None = None):
    """SUCCESS when the final survey is centred enough on the source estimate: the estimate lies at
    least ``edge_bins`` final bins inside its block, or re-centring is spent (``max_recentres``
    done) or no longer fits before the timeout with the way home (from the survey's last line to
    ``home``, the recovery point; None: not timed; at ``home_speed`` m/s, None: the survey speed).
    FAILURE asks for a final survey re-centred on the estimate: readings still high at a block's
    edge say the top of the plume may lie beyond it."""
    st = _steps()
    p = s.params
    if "recentre" in s.robust:
        return st.Step(st.FAILURE, "re-centred final survey under way")
    found = _estimate_and_margin(s)
    if found is None:
        return st.Step(st.SUCCESS, "no final block to centre")
    est, margin = found
    need = edge_bins * s.final_plan.block_side / 9  # type: ignore[union-attr]  # a margin means a block
    if margin >= need:
        return st.Step(st.SUCCESS, f"estimate {margin:.0f} m inside the final block")
    done = s.robust.get("recentres", 0)
    if done >= max_recentres:
        return st.Step(st.SUCCESS, f"estimate {margin:.0f} m from the block edge; re-centred {done} times already")
    # this runs every tick of the way home: the rows are rebuilt only when the block or the
    # bins surveyed change (the set only grows), their order and time from where the vehicle is
    key = s.final_survey_key(est["x"], est["y"])
    cached = s.robust.get("recentre_rows")
    if cached is None or cached[:2] != (key, len(s.bins.surveyed)):
        cached = s.robust["recentre_rows"] = (key, len(s.bins.surveyed), s.nested_rows(key))
    legs = NestedLawnmower.boustrophedon(cached[2], s.xy)
    if not legs:
        return st.Step(st.SUCCESS, f"estimate {margin:.0f} m from the block edge; its block is all surveyed")
    survey_s = survey_time_s([(a, b) for a, b, _ in legs], s.xy, p.speed)
    home_m = 0.0 if home is None else way_m(s.region, legs[-1][1], home)
    if not plan_fits(now_s, timeout_s, survey_s, home_m, p.speed, home_speed=home_speed):
        return st.Step(st.SUCCESS, f"estimate {margin:.0f} m from the block edge; no time to re-centre "
                                   f"({len(legs)} lines, {survey_s:.0f} s)")
    return st.Step(st.FAILURE, f"estimate {margin:.0f} m from the block edge (< {need:.0f} m): re-centre "
                               f"({len(legs)} lines, {survey_s:.0f} s)")


def recentre_final_survey(s: SearchState, obs):
    """Fly a final survey centred on the source estimate (only the rows not surveyed yet at that
    resolution); when it completes it replaces the final survey it re-centres (whose bins still
    count in the estimate): the reported source's when it began, even if another source reads
    strongest by then. RUNNING while flying, SUCCESS when done."""
    st = _steps()
    plan = s.robust.get("recentre")
    old = s.robust.get("recentre_of") if plan is not None else s.final_plan
    if plan is None:
        if old is None:
            return st.Step(st.SUCCESS, "nothing localized to re-centre")
        est = s.best_in(old)
        if est is None:
            return st.Step(st.SUCCESS, "no estimate to re-centre on")
        key = s.final_survey_key(est["x"], est["y"])
        plan = s.nested_survey(key)
        s.robust["recentres"] = s.robust.get("recentres", 0) + 1
        s.robust["recentre"], s.robust["recentre_of"] = plan, old
        found = _estimate_and_margin(s)
        inside = f", {found[1]:.0f} m inside its block's edge" if found is not None else ""
        s.log("recentre", f"source estimate ({est['x']:.0f}, {est['y']:.0f}){inside}: final "
              f"survey re-centred on {s.label(key)}, {len(plan.legs)} new track lines", {"key": key})
    target = None if plan.done else s.fly(plan, obs)
    if not plan.done:
        return st.Step(st.RUNNING, f"re-centred final survey: line {plan.leg + 1} of {len(plan.legs)}", target)
    s.finish(plan)
    del s.robust["recentre"], s.robust["recentre_of"]
    if old is not None and old in s.final_plans:
        s.final_plans[s.final_plans.index(old)] = plan
        plan.replaces = old if isinstance(old, NestedLawnmower) else None
    est = s.best_in(plan)
    where = f": estimate ({est['x']:.0f}, {est['y']:.0f})" if est else ""
    s.log("recentred", f"re-centred final survey complete{where}")
    return st.Step(st.SUCCESS, "re-centred final survey complete", target)


def refines_to_final_survey(s: SearchState, maximum):
    """SUCCESS when the nested survey of ``maximum`` (a bin key) is a final survey: its bins, a
    third of the maximum's, at or below ``final_spacing``; FAILURE for a coarser refinement."""
    st = _steps()
    spacing = s.bins.spacing(maximum[0]) / 3.0
    if s.params.is_final_spacing(spacing):
        return st.Step(st.SUCCESS, f"{s.label(maximum)} refines to the final survey ({spacing:.1f} m bins)")
    return st.Step(st.FAILURE, f"{s.label(maximum)} refines to {spacing:.1f} m bins, not yet the final survey")


def open_edge_bins(s: SearchState, fraction: float) -> list:
    """Coarsest-level bins where the plume runs on past the map's edge, strongest first: bins that
    read at least ``fraction`` of the strongest localized source's max (and ``plume_t``), lie more
    than a coarse bin from every localized source (nearer, the plume is that source's own), and
    have a neighbour inside the region that holds no sample."""
    strongest = strongest_localized(s)
    floor = max(s.params.plume_t, fraction * strongest)
    found = []
    for key, stats in s.bins.stats.items():
        if key[0] != 0 or not stats.count or stats.max < floor or s.explained(*s.bins.centre(key), s.params.spacing0):
            continue
        if s.open_side(key):
            found.append(key)
    return sorted(found, key=lambda k: (-s.bins.stats[k].max, k))


def _strongest_reading_in(s: SearchState, key) -> Point:
    """Where the strongest survey-depth reading inside coarse bin ``key`` was taken (its centre
    when no observation is kept there)."""
    (x0, y0), side = s.bins.corner(key), s.bins.spacing(key[0])
    tol = s.depth_tolerance()
    inside = [o for o in s.observations if x0 <= o[1] < x0 + side and y0 <= o[2] < y0 + side
              and o[4] == o[4] and abs(o[3] - s.survey_depth) <= tol] if s.survey_depth is not None else []
    if not inside:
        return s.bins.centre(key)
    best = max(inside, key=lambda o: o[4])
    return best[1], best[2]


def explore_open_edges(s: SearchState, obs, now_s: float, timeout_s: float, home: Point | None,
                       fraction: float = 0.5, check_fraction: float = 0.8, max_closings: int = 4,
                       home_speed: float | None = None):
    """After localizing, with the time left: survey beyond the map's edge where the plume runs on
    past it (:func:`open_edge_bins`, the strongest first), and when that shows a coarse maximum
    that no localized source explains and reads at least ``check_fraction`` of the strongest
    localized, fly a final survey on its strongest reading: a stronger source whose plume was
    never mapped (the first plume met can be a weaker vent's). Each survey is begun only when it,
    a final survey after it and the way to ``home`` fit before the timeout. SUCCESS when nothing
    is left to explore in the time; RUNNING while flying."""
    st = _steps()
    p = s.params
    if not s.localized:
        return st.Step(st.SUCCESS, "nothing localized")
    ex = s.robust.setdefault("explore", {"closed": set(), "checked": set(), "plan": None, "final": False,
                                         "done": False})
    if ex["done"]:  # time only runs out: once nothing fits, nothing will (the way home asks every tick)
        return st.Step(st.SUCCESS, "explored what the time allowed")
    plan = ex["plan"]
    if plan is not None:
        target = s.fly(plan, obs)
        if not plan.done:
            what = "final survey of" if ex["final"] else "surveying beyond"
            return st.Step(st.RUNNING, f"exploring: {what} {s.label(ex['key'])}, line {plan.leg + 1} of "
                                       f"{len(plan.legs)}", target)
        s.finish(plan)
        ex["plan"] = None
        if ex["final"]:
            st._localize(s, plan)
        return st.Step(st.RUNNING, f"exploring: {s.label(ex['key'])} done; choosing again", target)
    final_s = time_needed_s(chain_length_m(3 * p.final_spacing, p.final_spacing), p.speed)
    strongest = strongest_localized(s)
    sep = 1.5 * p.spacing0
    for key in s.bins.local_maxima(0, p.require_closed_contour, s.t):
        centre = s.bins.centre(key)
        if key in ex["checked"] or key in s.visited or s.explained(*centre, sep) \
                or s.bins.stats[key].max < check_fraction * strongest:
            continue
        ex["checked"].add(key)
        at = _strongest_reading_in(s, key)
        final_key = s.final_survey_key(*at)
        final = s.nested_survey(final_key)
        legs = [(a, b) for a, b, _ in final.legs]
        home_m = 0.0 if home is None or not legs else way_m(s.region, legs[-1][1], home)
        if not legs or not plan_fits(now_s, timeout_s, survey_time_s(legs, s.xy, p.speed), home_m, p.speed,
                                     home_speed=home_speed):
            continue
        s.visited.add(final_key)
        ex.update(plan=final, final=True, key=key)
        s.log("explore_final", f"exploring: {s.label(key)} (max {s.bins.stats[key].max:.2f}) is a maximum no "
              f"localized source explains: final survey around its strongest reading ({at[0]:.0f}, {at[1]:.0f})",
              {"key": key})
        return st.Step(st.RUNNING, f"exploring: final survey of {s.label(key)}", s.fly(final, obs))
    if len(ex["closed"]) >= max_closings:
        ex["done"] = True
        return st.Step(st.SUCCESS, f"explored {len(ex['closed'])} open edges, the most allowed")
    for key in open_edge_bins(s, fraction):
        if key in ex["closed"]:
            continue
        open_side = s.open_side(key)
        closing = s.closing_survey(key, open_side)
        legs = [(a, b) for a, b, _ in closing.legs]
        if not legs:
            ex["closed"].add(key)
            continue
        far_m = 0.0 if home is None else way_m(s.region, legs[-1][1], home)
        if not plan_fits(now_s, timeout_s, survey_time_s(legs, s.xy, p.speed) + final_s, far_m, p.speed,
                         home_speed=home_speed):
            continue
        ex["closed"].add(key)
        ex.update(plan=closing, final=False, key=key)
        s.log("explore_edge", f"exploring: the plume runs on past {s.label(key)} (max {s.bins.stats[key].max:.2f}); "
              f"surveying its {len(open_side)} unsampled neighbours", {"key": key})
        return st.Step(st.RUNNING, f"exploring beyond {s.label(key)}", s.fly(closing, obs))
    ex["done"] = True
    return st.Step(st.SUCCESS, "no open edge left to explore in the time")
