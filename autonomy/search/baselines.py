"""Baseline strategies to measure the nested search against (``nestsearch bench``).

- :class:`ExhaustiveLawnmower`: a boustrophedon over the whole region at ``final_spacing`` — what
  a survey without autonomy costs; the candidate is its strongest bin.
- :class:`Transit`: straight to a point; with the final survey, the *oracle*: the lower bound on
  distance that no strategy can beat, since it knows where the source is.
- :class:`MothTracer`: a reactive plume tracer after Li, Farrell et al. (2006): search until
  contact, surge up-current while in contact, cast across the current when contact is lost,
  declare the source where contact keeps being lost at the same up-current point; then one final
  survey around it. It needs the local current the vehicle measures (``Observation.current``).
"""

from __future__ import annotations

import math

from autonomy.search.geometry import Point, Region, spiral_waypoints
from autonomy.search.plans import LegSurvey, Log, Observation, Plan, Target

LAWNMOWER = "lawnmower"
TRANSIT = "transit"
MOTH = "moth"


class Transit(Plan):
    """Go straight to ``goal`` at ``depth``; done within ``accept_m``."""

    kind = TRANSIT

    def __init__(self, goal: Point, depth: float, speed: float, accept_m: float = 10.0) -> None:
        super().__init__(0.0, -1, depth, speed)
        self.goal = goal
        self.accept_m = accept_m
        self.name = f"transit to ({goal[0]:.0f}, {goal[1]:.0f})"

    def update(self, obs: Observation, log: Log) -> None:
        if math.hypot(obs.x - self.goal[0], obs.y - self.goal[1]) < self.accept_m:
            self.done = True
            log("transit_done", f"arrived at ({self.goal[0]:.0f}, {self.goal[1]:.0f})", {})

    def target(self) -> Target:
        return Target(b=self.goal, depth=self.depth, speed=self.speed, label=self.name)

    def planned_path(self) -> list[Point]:
        return [self.goal]


class ExhaustiveLawnmower(LegSurvey):
    """East-west track lines ``spacing`` apart over the region's bounding box, clipped to it."""

    kind = LAWNMOWER

    def __init__(self, region: Region, spacing: float, depth: float, speed: float, start: Point,
                 margin_m: float = 10.0) -> None:
        xs = [v[0] for v in region.vertices]
        ys = [v[1] for v in region.vertices]
        rows: list[tuple[Point, Point, list]] = []
        y = min(ys) + spacing / 2
        while y < max(ys):
            # clip: walk in from each side until inside the region with the margin
            xw, xe = min(xs), max(xs)
            while xw < xe and not (region.contains(xw, y) and region.distance_inside(xw, y) >= margin_m):
                xw += spacing / 4
            while xe > xw and not (region.contains(xe, y) and region.distance_inside(xe, y) >= margin_m):
                xe -= spacing / 4
            if xe - xw > spacing / 2:
                rows.append(((xw, y), (xe, y), []))
            y += spacing
        super().__init__(spacing, 0, depth, speed, self.boustrophedon(rows, start))
        self.name = f"exhaustive lawnmower {spacing:g} m"
        self.region = region

    def contains(self, x: float, y: float) -> bool:
        return self.region.contains(x, y)


class MothTracer(Plan):
    """Search, surge up-current on contact, cast across on loss (Li, Farrell et al. 2006).

    ``plume_t`` defines contact; contact is lost ``lost_after_s`` after the last reading at or
    above it. Each loss starts a cast: legs across the current of growing half-width
    (``cast_width_m`` x 1, 2, 3 ...), centred on the last contact point. The source is declared at
    the most up-current loss point once ``declare_after`` consecutive losses fall within
    ``declare_radius_m`` of each other, or a cast of ``max_casts`` legs finds nothing. In still
    water (current below 0.05 m/s) the surge keeps the heading that made the contact.
    """

    kind = MOTH

    def __init__(self, start: Point, depth: float, speed: float, plume_t: float, region: Region | None,
                 search_spacing: float, search_radius: float, lost_after_s: float = 12.0,
                 cast_width_m: float = 40.0, max_casts: int = 6, declare_after: int = 3,
                 declare_radius_m: float = 40.0) -> None:
        super().__init__(0.0, -1, depth, speed)
        self.name = "moth"
        self.plume_t = plume_t
        self.region = region
        self.search = spiral_waypoints(start, search_spacing, search_radius, region=region)
        self.k = 0
        self.phase = "search"
        self.lost_after_s = lost_after_s
        self.cast_width_m = cast_width_m
        self.max_casts = max_casts
        self.declare_after = declare_after
        self.declare_radius_m = declare_radius_m
        self.last_contact: tuple[float, float, float] | None = None  # t, x, y
        self.heading = 0.0
        self.upflow = 0.0  # compass heading (rad) up-current
        self.losses: list[Point] = []
        self.cast_leg = 0
        self.cast_goal: Point | None = None
        self.declared: Point | None = None
        self._pos: Point = start
        if not self.search:
            self.done = True

    def _contact(self, obs: Observation) -> bool:
        return obs.value == obs.value and obs.value >= self.plume_t

    def update(self, obs: Observation, log: Log) -> None:
        if self.done:
            return
        self._pos = (obs.x, obs.y)
        ce, cn = obs.current
        if ce == ce and cn == cn and math.hypot(ce, cn) >= 0.05:
            self.upflow = math.atan2(-ce, -cn) % (2 * math.pi)
        still = not (ce == ce and cn == cn and math.hypot(ce, cn) >= 0.05)
        contact = self._contact(obs)
        if contact:
            if self.phase != "surge":
                if still:
                    self.upflow = self.heading
                log("moth_contact", f"moth: plume contact {obs.value:.2f} >= plume_t at ({obs.x:.0f}, {obs.y:.0f}); "
                    "surging up-current", {})
            self.phase = "surge"
            self.last_contact = (obs.t, obs.x, obs.y)
            return
        if self.phase == "search":
            wp = self.search[self.k]
            if math.hypot(wp[0] - obs.x, wp[1] - obs.y) < 15.0:
                self.k += 1
                if self.k >= len(self.search):
                    self.done = True
                    log("moth_give_up", "moth: search pattern complete without contact", {})
            return
        if self.phase == "surge" and self.last_contact and obs.t - self.last_contact[0] > self.lost_after_s:
            loss = (self.last_contact[1], self.last_contact[2])
            self.losses.append(loss)
            recent = self.losses[-self.declare_after:]
            if len(recent) == self.declare_after and all(math.dist(p, recent[-1]) <= self.declare_radius_m for p in recent):
                self._declare(log, "contact lost at the same place "
                                   f"{self.declare_after} times", recent)
                return
            self.phase = "cast"
            self.cast_leg = 0
            self._next_cast()
            return
        if self.phase == "cast" and self.cast_goal is not None:
            if math.hypot(self.cast_goal[0] - obs.x, self.cast_goal[1] - obs.y) < 8.0:
                self.cast_leg += 1
                if self.cast_leg >= self.max_casts:
                    last = [(self.last_contact[1], self.last_contact[2])] if self.last_contact else []
                    self._declare(log, f"{self.max_casts} cast legs without contact", last)
                    return
                self._next_cast()

    def _next_cast(self) -> None:
        assert self.last_contact is not None
        cx, cy = self.last_contact[1], self.last_contact[2]
        across = self.upflow + math.pi / 2
        side = 1 if self.cast_leg % 2 == 0 else -1
        w = self.cast_width_m * (1 + self.cast_leg // 2)
        gx, gy = cx + side * w * math.sin(across), cy + side * w * math.cos(across)
        if self.region is not None and not self.region.contains(gx, gy):
            gx, gy = self.region.nearest_inside(gx, gy, 10.0)
        self.cast_goal = (gx, gy)

    def _declare(self, log: Log, why: str, where: list[Point]) -> None:
        """The source is the most up-current of ``where`` (the recent loss points)."""
        ux, uy = math.sin(self.upflow), math.cos(self.upflow)
        pts = where or [self._pos]
        self.declared = max(pts, key=lambda p: p[0] * ux + p[1] * uy)
        self.done = True
        log("moth_declare", f"moth: source declared at ({self.declared[0]:.0f}, {self.declared[1]:.0f}): {why}", {})

    def target(self) -> Target:
        if self.phase == "search":
            wp = self.search[min(self.k, len(self.search) - 1)]
            return Target(b=wp, depth=self.depth, speed=self.speed, label="moth search")
        if self.phase == "surge":
            x, y = self._pos
            self.heading = self.upflow
            goal = (x + 100 * math.sin(self.upflow), y + 100 * math.cos(self.upflow))
            if self.region is not None and not self.region.contains(*goal):
                goal = self.region.nearest_inside(goal[0], goal[1], 10.0)
            return Target(b=goal, depth=self.depth, speed=self.speed, label="moth surge")
        goal = self.cast_goal or self._pos
        return Target(b=goal, depth=self.depth, speed=self.speed, label=f"moth cast {self.cast_leg + 1}")
