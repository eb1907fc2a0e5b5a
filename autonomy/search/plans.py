"""The three surveys of the nested search as state machines fed one observation per tick.

Each plan answers two questions every tick: ``update(obs)`` -- what has the vehicle's latest
position and reading changed? -- and ``target()`` -- where should it go now? A plan keeps its
own progress, so a preempted plan (a GPS surfacing, a nested survey pushed on top of it) resumes
where it stopped when it is on top of the stack again.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autonomy.search.bins import BinKey, bin_label
from autonomy.search.geometry import Point, Region, unit
from autonomy.search.profile import Profile

SPIRAL = "spiral"
DYNAMIC_LAWNMOWER = "dynamic_lawnmower"
NESTED_LAWNMOWER = "nested_lawnmower"


@dataclass(slots=True)
class Observation:
    """One tick's navigated position and plume reading: time s, x/y m, depth m down, value."""

    t: float
    x: float
    y: float
    depth: float
    value: float
    current: tuple[float, float] = (math.nan, math.nan)  # measured water current, east/north m/s


@dataclass(frozen=True, slots=True)
class Target:
    """Where guidance should take the vehicle: along the track line a -> b (or straight to b
    when ``a`` is None) at ``depth`` (m) and ``speed`` (m/s)."""

    b: Point
    depth: float
    speed: float
    a: Point | None = None
    label: str = ""


@dataclass(slots=True)
class Decision:
    """A choice the planner made, with its reason, at simulation/vehicle time ``t`` (s)."""

    t: float
    kind: str
    text: str
    data: dict = field(default_factory=dict)


Log = Callable[[str, str, dict], None]


def along(p: Point, a: Point, u: Point) -> float:
    """Progress (m) of p along the line through a with unit direction u."""
    return (p[0] - a[0]) * u[0] + (p[1] - a[1]) * u[1]


class Plan:
    """Base of the surveys. ``level`` is the bin level its samples refine (0 for the first
    lawnmowers); ``depth`` its survey depth (m); ``done`` once finished."""

    kind = "plan"

    def __init__(self, spacing: float, level: int, depth: float, speed: float) -> None:
        self.spacing = spacing
        self.level = level
        self.depth = depth
        self.speed = speed
        self.done = False
        self.name = self.kind

    def update(self, obs: Observation, log: Log) -> None:
        raise NotImplementedError

    def target(self) -> Target:
        raise NotImplementedError

    def resume(self, obs: Observation) -> None:
        """Called when the plan is on top of the stack again after another ran."""

    def collecting(self) -> bool:
        """True while this tick's reading is survey data for the bins."""
        return False

    def planned_path(self) -> list[Point]:
        """The path this plan intends to fly (for display)."""
        return []


class SpiralWithProfiles(Plan):
    """Archimedean spiral from the start with continuous yo-yo profiles through the column.

    A profile is one descent or one ascent between ``min_depth`` and ``max_depth`` (m). When a
    profile ends, :attr:`finished_profile` holds it for the planner (detection test of Alg. 1).
    """

    kind = SPIRAL

    def __init__(self, waypoints: list[Point], spacing: float, min_depth: float, max_depth: float,
                 speed: float, accept_m: float = 15.0, profile_timeout_s: float = 600.0) -> None:
        super().__init__(spacing, -1, min_depth, speed)
        self.waypoints = waypoints
        self.k = 0
        self.min_depth = min_depth
        self.max_depth = max_depth
        self.descending = True
        self.profile = Profile()
        self.profile_started_s: float | None = None
        self.profile_timeout_s = profile_timeout_s
        self.finished_profile: Profile | None = None
        self.profiles_done = 0
        self.accept_m = accept_m
        self._direct = False
        if not waypoints:
            self.done = True

    def update(self, obs: Observation, log: Log) -> None:
        self.finished_profile = None
        if self.done:
            return
        p = (obs.x, obs.y)
        while self.k < len(self.waypoints):
            wp = self.waypoints[self.k]
            reached = math.hypot(wp[0] - p[0], wp[1] - p[1]) < self.accept_m
            if not reached and self.k > 0 and not self._direct:
                a = self.waypoints[self.k - 1]
                L = math.hypot(wp[0] - a[0], wp[1] - a[1])
                if L > 0:
                    u = ((wp[0] - a[0]) / L, (wp[1] - a[1]) / L)
                    reached = along(p, a, u) >= L
            if not reached:
                break
            self.k += 1
            self._direct = False
        if self.k >= len(self.waypoints):
            self.done = True
            log("spiral_done", f"spiral complete after {self.profiles_done} profiles", {})
            return
        # the yo-yo
        if self.profile_started_s is None:
            self.profile_started_s = obs.t
        self.profile.add(obs.x, obs.y, obs.depth, obs.value)
        tol = 0.15 * max(0.5, self.max_depth - self.min_depth) if self.max_depth - self.min_depth < 20 else 2.0
        turned = (self.descending and obs.depth >= self.max_depth - tol) or \
                 (not self.descending and obs.depth <= self.min_depth + tol)
        if turned or obs.t - self.profile_started_s > self.profile_timeout_s:
            self.finished_profile = self.profile
            self.profiles_done += 1
            self.profile = Profile()
            self.profile_started_s = obs.t
            self.descending = not self.descending

    def resume(self, obs: Observation) -> None:
        self._direct = True
        self.profile = Profile()
        self.profile_started_s = None

    def target(self) -> Target:
        k = min(self.k, len(self.waypoints) - 1)
        a = None if (k == 0 or self._direct) else self.waypoints[k - 1]
        depth = self.max_depth if self.descending else self.min_depth
        return Target(b=self.waypoints[k], a=a, depth=depth, speed=self.speed, label=f"spiral wp {k}")

    def planned_path(self) -> list[Point]:
        return list(self.waypoints)


@dataclass(slots=True)
class Section:
    """Readings of one track-line section: running sum, count and max."""

    total: float = 0.0
    count: int = 0
    max: float = -math.inf

    @property
    def mean(self) -> float:
        return self.total / self.count if self.count else math.nan


def line_should_end(means: list[float], plume_t: float, min_sections: int, sections_limit: int) -> bool:
    """Algorithm 2's section rule for the sections completed so far on one track line.

    After at least ``min_sections`` sections, the line ends when the last ``sections_limit``
    section averages are all below ``plume_t`` and strictly decreasing. Sections without valid
    data (NaN mean) are left out: missing data is not a low reading.
    """
    valid = [m for m in means if not math.isnan(m)]
    if len(means) < min_sections or len(valid) < sections_limit:
        return False
    last = valid[-sections_limit:]
    if any(m >= plume_t for m in last):
        return False
    return all(b < a for a, b in itertools.pairwise(last))


class DynamicLawnmower(Plan):
    """Algorithm 2: a lawnmower whose track lines end by the section rules.

    Lines run on ``along_deg`` from a start ``spacing/2`` across-track from the quadrant corner,
    i.e. centred on the column of bins next to the corner (ALGORITHM-NOTES #4: the across-track
    reading, which fills bins evenly). A line ends at the quadrant's shared edge or the region
    boundary regardless, or by :func:`line_should_end`; a line whose maximum stays below
    ``plume_t`` ends the survey. Between lines: ``spacing`` on ``across_deg``, then the next
    line runs the other way.
    """

    kind = DYNAMIC_LAWNMOWER

    def __init__(self, corner: Point, depth: float, along_deg: float, across_deg: float, spacing: float,
                 plume_t: float, min_sections: int, sections_limit: int, speed: float,
                 region: Region | None = None, max_lines: int = 40, max_line_m: float = 5000.0,
                 edge_margin_m: float = 20.0) -> None:
        super().__init__(spacing, 0, depth, speed)
        self.corner = corner
        self.along_deg, self.across_deg = along_deg, across_deg
        self.u_al = unit(math.radians(along_deg))
        self.u_ac = unit(math.radians(across_deg))
        self.plume_t = plume_t
        self.min_sections = min_sections
        self.sections_limit = sections_limit
        self.region = region
        self.max_lines = max_lines
        self.max_line_m = max_line_m
        self.edge_margin_m = edge_margin_m
        self.name = f"DL({along_deg:g},{across_deg:g})"
        self.line = 0
        self.direction = 1.0
        self.origin = (corner[0] + self.u_ac[0] * spacing / 2, corner[1] + self.u_ac[1] * spacing / 2)
        self.phase = "transit"
        self.sections: list[Section] = []
        self.section_means_history: list[list[float]] = []
        self.line_max = -math.inf
        #: > 0: lines also end below this fraction of the strongest section seen (robust search)
        self.relative_fraction = 0.0
        self.seen_section_max = -math.inf
        self.line_limit = self._limit(self.origin, 1.0)
        self.line_end: Point | None = None
        self.line_just_ended = False
        self.lines_flown: list[tuple[Point, Point]] = []
        if self.line_limit <= spacing * 0.25:
            self.done = True

    # geometry ---------------------------------------------------------------------------
    def _dir(self) -> Point:
        return self.u_al[0] * self.direction, self.u_al[1] * self.direction

    def _limit(self, origin: Point, direction: float) -> float:
        """Length (m) available to a line from ``origin``: the quadrant edge and the region."""
        if self.region is not None and (not self.region.contains(*origin)
                                        or self.region.exit_distance(origin, self.u_ac) < self.edge_margin_m):
            return 0.0  # outside, or the line would run along the region's side edge
        L = self.max_line_m
        if direction < 0:  # heading back toward the corner's across-track edge
            L = min(L, along(origin, self.corner, self.u_al))
        if self.region is not None:
            d = (self.u_al[0] * direction, self.u_al[1] * direction)
            L = min(L, self.region.exit_distance(origin, d) - self.edge_margin_m)
        return max(0.0, L)

    # state machine ----------------------------------------------------------------------
    def collecting(self) -> bool:
        return self.phase in ("line", "cross")

    def update(self, obs: Observation, log: Log) -> None:
        self.line_just_ended = False
        if self.done:
            return
        p = (obs.x, obs.y)
        if self.phase == "transit":
            if math.hypot(p[0] - self.origin[0], p[1] - self.origin[1]) < 10.0 or \
                    along(p, self.origin, self._dir()) >= 0 and abs(self._xte(p)) < 10.0:
                self.phase = "line"
                log("line_start", f"{self.name}: track 1 starts at ({self.origin[0]:.0f}, {self.origin[1]:.0f})", {})
            return
        if self.phase == "cross":
            assert self.line_end is not None  # set where the line ended, before "cross"
            u = self.u_ac
            if along(p, self.line_end, u) >= self.spacing - 3.0 or \
                    math.hypot(p[0] - self.origin[0], p[1] - self.origin[1]) < 8.0:
                self.phase = "line"
            return
        # on a track line
        prog = along(p, self.origin, self._dir())
        if prog < 0:
            return
        k = int(prog // self.spacing)
        boundary = prog >= self.line_limit
        while len(self.sections) <= min(k, int((self.line_limit - 1e-6) // self.spacing)):
            if self.sections and self._section_rule([s.mean for s in self.sections]):
                self._end_line(obs, prog, log, "sections")
                return
            self.sections.append(Section())
        if obs.value == obs.value:
            s = self.sections[-1]
            s.total += obs.value
            s.count += 1
            s.max = max(s.max, obs.value)
            self.line_max = max(self.line_max, obs.value)
        if boundary:
            self._end_line(obs, prog, log, "boundary")

    def _section_rule(self, means: list[float]) -> bool:
        """Algorithm 2's rule; with ``relative_fraction`` > 0 the robust search's relative rule
        (autonomy/search/robust.py), against the strongest section mean this survey has seen."""
        if self.relative_fraction <= 0:
            return line_should_end(means, self.plume_t, self.min_sections, self.sections_limit)
        from autonomy.search.robust import line_should_end_relative

        seen = max([m for m in means if not math.isnan(m)] + [self.seen_section_max], default=-math.inf)
        self.seen_section_max = seen
        return line_should_end_relative(means, self.plume_t, seen, self.min_sections, self.sections_limit,
                                        self.relative_fraction)

    def _xte(self, p: Point) -> float:
        d = self._dir()
        return d[0] * (p[1] - self.origin[1]) - d[1] * (p[0] - self.origin[0])

    def _end_line(self, obs: Observation, prog: float, log: Log, why: str) -> None:
        means = [round(s.mean, 2) for s in self.sections if s.count]
        self.section_means_history.append(means)
        end = (self.origin[0] + self._dir()[0] * prog, self.origin[1] + self._dir()[1] * prog)
        self.lines_flown.append((self.origin, end))
        self.line_just_ended = True
        n = self.line + 1
        if why == "sections":
            tail = ", ".join(f"{m:.1f}" for m in means[-self.sections_limit:])
            reason = f"{self.sections_limit} sections below plume_t={self.plume_t:g} and decreasing ({tail})"
        else:
            reason = "survey boundary reached"
        log("line_end", f"{self.name}: track {n} ended after {len(self.sections)} sections: {reason}",
            {"sections": means, "line": n})
        self.sections = []
        if self.line_max < self.plume_t:
            self.done = True
            seen = (f"max {self.line_max:.2f}" if math.isfinite(self.line_max)
                    else "no valid reading (sensor silent)")
            log("survey_end", f"{self.name}: complete, track {n} {seen} < plume_t {self.plume_t:g}", {})
            return
        self.line += 1
        if self.line >= self.max_lines:
            self.done = True
            log("survey_end", f"{self.name}: complete, {self.max_lines} track lines flown", {})
            return
        self.line_max = -math.inf
        self.line_end = end
        self.origin = (end[0] + self.u_ac[0] * self.spacing, end[1] + self.u_ac[1] * self.spacing)
        self.direction = -self.direction
        self.line_limit = self._limit(self.origin, self.direction)
        if self.line_limit <= self.spacing * 0.25:
            self.done = True
            log("survey_end", f"{self.name}: complete, next track {n + 1} would leave the survey area", {})
            return
        self.phase = "cross"

    def target(self) -> Target:
        if self.phase == "transit":
            return Target(b=self.origin, depth=self.depth, speed=self.speed, label=f"{self.name} transit")
        if self.phase == "cross":
            return Target(b=self.origin, a=self.line_end, depth=self.depth, speed=self.speed,
                          label=f"{self.name} cross to track {self.line + 1}")
        d = self._dir()
        L = min(self.line_limit, self.max_line_m) + self.spacing
        b = (self.origin[0] + d[0] * L, self.origin[1] + d[1] * L)
        return Target(b=b, a=self.origin, depth=self.depth, speed=self.speed, label=f"{self.name} track {self.line + 1}")

    def planned_path(self) -> list[Point]:
        pts: list[Point] = []
        for a, b in self.lines_flown:
            pts += [a, b]
        t = self.target()
        if t.a is not None:
            pts += [t.a]
        pts.append(t.b)
        return pts


class LegSurvey(Plan):
    """A survey flown as straight legs in order: reach each leg's start, fly it to its end.

    ``legs`` are (start, end, bin keys) — the keys are the bins the leg flies through, marked
    surveyed when it is done. :meth:`boustrophedon` orders rows from the end nearest the vehicle,
    alternating direction.
    """

    def __init__(self, spacing: float, level: int, depth: float, speed: float,
                 legs: list[tuple[Point, Point, list[BinKey]]]) -> None:
        super().__init__(spacing, level, depth, speed)
        self.legs = legs
        self.leg = 0
        self.on_line = False  # False: going to the start of the leg's line
        self.completed_rows: list[list[BinKey]] = []
        self.leg_just_completed = False
        if not self.legs:
            self.done = True

    @staticmethod
    def boustrophedon(rows: list[tuple[Point, Point, list[BinKey]]], start_from: Point) -> list[tuple[Point, Point, list[BinKey]]]:
        """West-east rows as legs, from the row nearest ``start_from``, alternating direction."""
        if rows and abs(start_from[1] - rows[-1][0][1]) < abs(start_from[1] - rows[0][0][1]):
            rows = rows[::-1]
        legs = []
        west_first = bool(rows) and abs(start_from[0] - rows[0][0][0]) <= abs(start_from[0] - rows[0][1][0])
        for w, e, keys in rows:
            legs.append((w, e, keys) if west_first else (e, w, keys))
            west_first = not west_first
        return legs

    def collecting(self) -> bool:
        return True

    def update(self, obs: Observation, log: Log) -> None:
        self.leg_just_completed = False
        if self.done:
            return
        p = (obs.x, obs.y)
        a, b, keys = self.legs[self.leg]
        L = math.hypot(b[0] - a[0], b[1] - a[1])
        u = ((b[0] - a[0]) / L, (b[1] - a[1]) / L) if L > 0 else (1.0, 0.0)
        if not self.on_line:
            if math.hypot(p[0] - a[0], p[1] - a[1]) < max(4.0, self.spacing * 0.4) or \
                    (along(p, a, u) >= 0 and abs(u[0] * (p[1] - a[1]) - u[1] * (p[0] - a[0])) < self.spacing * 0.5):
                self.on_line = True
            return
        if along(p, a, u) >= L:
            self.completed_rows.append(keys)
            self.leg += 1
            self.on_line = False
            self.leg_just_completed = True
            if self.leg >= len(self.legs):
                self.done = True
                log("survey_end", f"{self.name}: complete, {len(self.legs)} track lines flown", {})

    def target(self) -> Target:
        a, b, _ = self.legs[min(self.leg, len(self.legs) - 1)]
        if not self.on_line:
            return Target(b=a, depth=self.depth, speed=self.speed, label=f"{self.name} to line {self.leg + 1}")
        return Target(b=b, a=a, depth=self.depth, speed=self.speed, label=f"{self.name} line {self.leg + 1}")

    def planned_path(self) -> list[Point]:
        return [p for a, b, _ in self.legs for p in (a, b)]


class NestedLawnmower(LegSurvey):
    """A lawnmower over the 9 x 9 block of bins one third the size around a local maximum.

    One track line along the centre of each row of nested bins, west-east alternating, starting
    from the block edge nearest the vehicle; rows (or row ends) whose bins were already surveyed
    at this resolution, or that lie outside the region, are not flown (Fig. 5).
    """

    kind = NESTED_LAWNMOWER

    def __init__(self, maximum: BinKey, block: list[BinKey], block_sw: Point, block_side: float,
                 rows: list[tuple[Point, Point, list[BinKey]]], depth: float, speed: float,
                 start_from: Point, closing: bool = False, spacing: float | None = None) -> None:
        spacing = spacing or block_side / 9
        super().__init__(spacing, maximum[0] if closing else maximum[0] + 1, depth, speed,
                         self.boustrophedon(rows, start_from))
        self.maximum = maximum
        self.block = block
        self.block_sw = block_sw
        self.block_side = block_side
        #: a contour-closing survey flies a maximum's unsampled neighbours at their own level
        self.closing = closing
        #: a final survey re-centred on its estimate: the final survey it replaced, whose bins
        #: still place the source (None: not a re-centring)
        self.replaces: NestedLawnmower | None = None
        label = bin_label(maximum, block_side / 3)
        self.name = f"closing the contour of {label}" if closing else f"nested {spacing:.1f} m over {label}"

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) lies inside the block this survey covers, its edges included.

        The corner is ``i * spacing`` in floating point (-15 x 16.67 m = -250.00000000000003), so a
        point on an edge is compared with a tolerance of a micrometre per kilometre of block.
        """
        x0, y0 = self.block_sw
        tol = 1e-9 * max(1.0, self.block_side, abs(x0), abs(y0))
        side = self.block_side
        return x0 - tol <= x <= x0 + side + tol and y0 - tol <= y <= y0 + side + tol
