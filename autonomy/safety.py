"""Safety logic above the search, free of py_trees: each monitor decides from the vehicle state.

Modelled on the MOOS-IvP behaviours the paper's vehicle ran: BHV_PeriodicSurface (GPS fix every
``period``), BHV_OpRegion (polygon, trigger times, depth envelope), a battery gate on a return
behaviour, and a mission timeout. Times are vehicle time (s), never the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autonomy.search.geometry import Point, Region, way_m
from autonomy.vehicles.base import VehicleState


@dataclass(slots=True)
class SafetyEvent:
    """A safety action for the summary and the log: time s, kind, detail."""

    t: float
    kind: str
    detail: str

    def as_dict(self) -> dict:
        return {"t": round(self.t, 1), "kind": self.kind, "detail": self.detail}


class GpsSurfacing:
    """Surface for a GPS fix every ``period_s``: waiting -> surfacing -> (fix | max time) -> waiting.

    The timer restarts at every fix, so a surfaced transit keeps it reset. ``max_surface_s``
    bounds the time waiting at the surface for a fix (GPS denied): then the vehicle dives again
    and the next attempt is due ``period_s`` later.
    """

    def __init__(self, period_s: float, max_surface_s: float, surface_depth: float = 0.5) -> None:
        self.period_s = period_s
        self.max_surface_s = max_surface_s
        self.surface_depth = surface_depth
        self.last_fix_s = 0.0
        self.last_try_s = -math.inf  # when a surfacing last gave up without a fix
        self.active = False
        self.started_s = 0.0
        self.at_surface_since: float | None = None
        self.surfacings = 0
        self.failed = 0
        self.fixes = 0  # fixes taken after the start, in a surfacing for GPS or not (at the end, say)
        self._had_fix = True  # (the start's own fix is not counted)

    def observe(self, state: VehicleState) -> None:
        """Take this tick's state: a fix restarts the period."""
        if state.gps_fix:
            self.last_fix_s = state.time_s
            self.fixes += not self._had_fix
        self._had_fix = state.gps_fix

    def is_due(self, state: VehicleState) -> bool:
        """True while a surfacing is needed or under way (reads only): a period after the last
        fix, or after the last surfacing that gave up without one."""
        return self.active or state.time_s >= self.next_due_s()

    def next_due_s(self) -> float:
        """Mission time (s) of the next surfacing: a period after the last fix, or after the last
        surfacing that gave up without one."""
        return max(self.last_fix_s, self.last_try_s) + self.period_s

    def start(self, state: VehicleState, events: list[SafetyEvent]) -> None:
        """Begin a surfacing (once per period)."""
        if self.active:
            return
        self.active = True
        self.started_s = state.time_s
        self.at_surface_since = None
        self.surfacings += 1
        events.append(SafetyEvent(state.time_s, "gps_surfacing",
                                  f"surfacing for GPS: {state.time_s - self.last_fix_s:.0f} s since last fix"))

    def progress(self, state: VehicleState, events: list[SafetyEvent]) -> str:
        """Advance an active surfacing: "ascending", "waiting", "fixed" or "gave_up"."""
        if state.depth > self.surface_depth:
            self.at_surface_since = None
            return "ascending"
        if self.at_surface_since is None:
            self.at_surface_since = state.time_s
        if state.gps_fix:
            self.active = False
            self.last_fix_s = state.time_s
            events.append(SafetyEvent(state.time_s, "gps_fix",
                                      f"GPS fix after {state.time_s - self.started_s:.0f} s; diving to resume the survey"))
            return "fixed"
        if state.time_s - self.at_surface_since >= self.max_surface_s:
            self.active = False
            self.failed += 1
            self.last_try_s = state.time_s  # try again one period later (the fix is still as old)
            events.append(SafetyEvent(state.time_s, "gps_denied",
                                      f"no GPS fix in {self.max_surface_s:.0f} s at the surface; resuming without one"))
            return "gave_up"
        return "waiting"


class RegionMonitor:
    """BHV_OpRegion-style: outside for ``trigger_exit_s`` starts a re-entry; inside again for
    ``trigger_entry_s`` ends it. Depth envelope: ``max_depth`` and ``min_altitude`` (0 disables)."""

    def __init__(self, region: Region | None, margin_m: float, trigger_exit_s: float,
                 trigger_entry_s: float, max_depth: float = 0.0, min_altitude: float = 0.0) -> None:
        self.region = region
        self.margin_m = margin_m
        self.trigger_exit_s = trigger_exit_s
        self.trigger_entry_s = trigger_entry_s
        self.max_depth = max_depth
        self.min_altitude = min_altitude
        self.outside_since: float | None = None
        self.inside_since: float | None = None
        self.reentering = False
        self.violations = 0

    def outside(self, state: VehicleState, events: list[SafetyEvent]) -> bool:
        """Update the trigger timers with this tick's state; True while the vehicle must go back
        inside the region (also kept in :attr:`reentering`)."""
        if self.region is None:
            return False
        inside = self.region.contains(state.x, state.y)
        t = state.time_s
        if not self.reentering:
            if inside:
                self.outside_since = None
                return False
            if self.outside_since is None:
                self.outside_since = t
            if t - self.outside_since >= self.trigger_exit_s:
                self.reentering = True
                self.inside_since = None
                self.violations += 1
                events.append(SafetyEvent(t, "region_exit",
                                          f"outside the operating region at ({state.x:.0f}, {state.y:.0f}); going back in"))
            return self.reentering
        if inside and self.region.distance_inside(state.x, state.y) >= min(self.margin_m, 5.0):
            if self.inside_since is None:
                self.inside_since = t
            if t - self.inside_since >= self.trigger_entry_s:
                self.reentering = False
                self.outside_since = None
                events.append(SafetyEvent(t, "region_entry", "back inside the operating region; resuming"))
                return False
        else:
            self.inside_since = None
        return True

    def reentry_point(self, state: VehicleState) -> Point:
        """Where to go to be back inside with margin."""
        assert self.region is not None
        return self.region.nearest_inside(state.x, state.y, self.margin_m)

    def depth_violation(self, state: VehicleState) -> str | None:
        """Why the depth envelope is broken, or None."""
        if self.max_depth > 0 and state.depth > self.max_depth:
            return f"depth {state.depth:.1f} m > max_depth {self.max_depth:g} m"
        if self.min_altitude > 0 and state.altitude == state.altitude and state.altitude < self.min_altitude:
            return f"altitude {state.altitude:.1f} m < min_altitude {self.min_altitude:g} m"
        return None


def energy_to_return_wh(state: VehicleState, recovery: Point, speed: float, hotel_w: float,
                        propulsion_w_per_m3s3: float, region: Region | None = None) -> float:
    """Energy (Wh) to transit from the navigated position to ``recovery`` at ``speed`` m/s (the
    way round the inward corners of a ``region`` that is not convex)."""
    d = way_m(region, (state.x, state.y), recovery)
    power = hotel_w + propulsion_w_per_m3s3 * speed**3
    return d / max(speed, 0.1) * power / 3600.0


@dataclass
class MissionStatus:
    """Mutable state shared by the tree's behaviours: monitors, events, counters, end reason."""

    gps: GpsSurfacing
    region: RegionMonitor
    timeout_s: float
    recovery: Point
    reserve_wh: float
    return_speed: float
    link_stale_s: float
    hotel_w: float = 40.0
    propulsion_w_per_m3s3: float = 22.8
    events: list[SafetyEvent] = field(default_factory=list)
    end_reason: str | None = None   # "localized" | "exhausted" | "timeout" | "battery" | "aborted"
    returning: str | None = None    # why the vehicle is heading home
    sensor_nan: int = 0
    sensor_ok: int = 0
    link_faults: int = 0
    abort_reason: str | None = None  # set by a guard that ends the mission early
    reserve_pct: float = 20.0        # battery reserve when only a percentage is known
    last_reading_s: float | None = None  # vehicle time of the last valid plume reading

    def observe(self, state: VehicleState) -> None:
        """Data ingestion, once per tick before any guard: the monitors that keep time."""
        self.gps.observe(state)
        self.region.outside(state, self.events)
        if state.reading == state.reading:
            self.sensor_ok += 1
            self.last_reading_s = state.time_s
        else:
            self.sensor_nan += 1

    def sensor_silent_s(self, state: VehicleState) -> float:
        """Seconds since the plume sensor last gave a valid reading (since the start if never)."""
        return state.time_s - (self.last_reading_s if self.last_reading_s is not None else 0.0)

    def note(self, t: float, kind: str, detail: str) -> None:
        self.events.append(SafetyEvent(t, kind, detail))

    def battery_low(self, state: VehicleState) -> bool:
        """True when what is left, less the reserve, no longer covers the way home. A vehicle
        that reports only a percentage (no capacity known) is low at ``reserve_pct``."""
        if state.battery_wh != state.battery_wh:
            return state.battery_pct <= self.reserve_pct  # False for NaN: nothing reported
        need = energy_to_return_wh(state, self.recovery, self.return_speed, self.hotel_w, self.propulsion_w_per_m3s3,
                                   self.region.region)
        return state.battery_wh - self.reserve_wh <= need * 1.1

    def link_stale(self, state: VehicleState) -> bool:
        """True when the vehicle state is older than the link's stale limit."""
        return state.state_age_s > self.link_stale_s

    def start_return(self, state: VehicleState, reason: str, detail: str) -> None:
        """Latch why the vehicle is heading home (the first reason wins) and note it; a second
        reason met on the way (the battery reserve during a timeout's return) is noted once too."""
        kind = reason if reason != "battery" else "battery_reserve"
        if self.returning is None:
            self.returning = reason
            self.note(state.time_s, kind, detail)
        elif reason != self.returning and not any(e.kind == kind for e in self.events):
            self.note(state.time_s, kind, f"{detail.split(':')[0]} while already returning ({self.returning})")
