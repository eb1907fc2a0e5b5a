"""Safety guards: conditions that preempt the search, and the actions that answer them.

Conditions only read (the vehicle state and the safety status, whose monitors ``UpdateState``
advances once per tick); actions write: they latch why the vehicle is going home, note events,
and steer. Every decision is made in :mod:`autonomy.safety`. Guards are checked every tick
(selectors without memory), so a guard that stops holding hands control straight back to the
search, which resumes where it stopped; an action's ``terminate`` notes that it let go.
"""

from __future__ import annotations

import math

from autonomy.linkwatch import Persistence
from autonomy.safety import MissionStatus
from autonomy.search.geometry import router_for
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

STATE = port(VehicleState, "navigated vehicle state")
STATUS = port(MissionStatus, "shared safety status")
COURSE = {"course": port(DesiredCourse, "desired heading, depth, speed")}


class Guard(Node):
    """A safety condition: SUCCESS while it holds; says why in ``feedback_message``."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS: dict = {}

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        raise NotImplementedError

    def update(self) -> S:
        holds, why = self.check(self.read("state"), self.read("status"))
        self.feedback_message = why
        return S.SUCCESS if holds else S.FAILURE


@node
class LinkLost(Guard):
    """SUCCESS while the vehicle state is older than the link's stale limit (link fault); after
    ``limit_s`` of it without a break the mission ends (the reason in ``status.abort_reason``),
    as a dead link's mission clock runs on past every guard below this one."""

    INPUT_PORTS = {**Guard.INPUT_PORTS,
                   "limit_s": port(float, "how long to hold at the surface before giving up, s", 600.0, above=0)}

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        age = f"vehicle state {state.state_age_s:.1f} s old"
        lost: Persistence = self.__dict__.setdefault("_lost", Persistence())
        stale = status.link_stale(state)
        for_s = lost.update(state.time_s, stale)
        if not stale:
            return False, f"{age} <= {status.link_stale_s:g} s"
        if for_s >= self.read("limit_s") and status.abort_reason is None:
            status.abort_reason = f"the link was lost for {for_s:.0f} s ({age})"
            status.note(state.time_s, "link_abort", status.abort_reason + ": ending the mission")
        return True, f"{age} > {status.link_stale_s:g} s, for {for_s:.0f} s"


@node
class MissionTimedOut(Guard):
    """SUCCESS once the mission clock passes the timeout (then stays so)."""

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        if state.time_s >= status.timeout_s:
            return True, f"mission time {state.time_s:.0f} s >= timeout {status.timeout_s:.0f} s"
        return False, f"{status.timeout_s - state.time_s:.0f} s to the timeout"


@node
class MissionTimePassed(Node):
    """SUCCESS once the mission clock has reached ``seconds`` (s since the mission started),
    FAILURE before: a phase bounded in mission time, which no preemption restarts (a Timeout
    starts again when a GPS fix interrupts its branch)."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "seconds": port(float, "mission time at which this succeeds, s", at_least=0)}
    OUTPUT_PORTS: dict = {}

    def update(self) -> S:
        t, limit = self.read("state").time_s, self.read("seconds")
        if t >= limit:
            self.feedback_message = f"mission time {t:.0f} s >= {limit:g} s"
            return S.SUCCESS
        self.feedback_message = f"{limit - t:.0f} s to mission time {limit:g} s"
        return S.FAILURE


@node
class BatteryBelowReserve(Guard):
    """SUCCESS once the energy left, less the reserve, would no longer get the vehicle home
    (then stays so: the return it starts is not undone by a better estimate)."""

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        if status.returning == "battery":
            return True, "returning on the battery reserve"
        if status.battery_low(state):
            if math.isnan(state.battery_wh):  # the vehicle reports only a percentage
                return True, f"{state.battery_pct:.0f} % left <= the {status.reserve_pct:g} % reserve"
            return True, (f"{state.battery_wh:.0f} Wh left is near what the way home needs plus the "
                          f"{status.reserve_wh:g} Wh reserve")
        left = "unknown" if state.battery_wh != state.battery_wh else f"{state.battery_wh:.0f} Wh"
        return False, f"battery {left}, reserve {status.reserve_wh:g} Wh"


@node
class OutsideRegion(Guard):
    """SUCCESS while the vehicle must go back inside the operating region (after the exit
    trigger time, until it has been inside for the entry trigger time)."""

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        if status.region.reentering:
            return True, f"outside the operating region at ({state.x:.0f}, {state.y:.0f})"
        return False, "inside the operating region"


@node
class DepthEnvelopeViolated(Guard):
    """SUCCESS while the depth or altitude limit is broken."""

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        why = status.region.depth_violation(state)
        return (True, why) if why else (False, f"depth {state.depth:.1f} m within the envelope")


@node
class GpsFixDue(Guard):
    """SUCCESS while a periodic GPS surfacing is due or under way."""

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        gps = status.gps
        since = state.time_s - gps.last_fix_s
        if gps.is_due(state):
            return True, f"GPS fix due: {since:.0f} s since last (period {gps.period_s:.0f} s)"
        return False, f"next GPS fix in {gps.next_due_s() - state.time_s:.0f} s"


@node
class SensorSilent(Guard):
    """SUCCESS while the plume sensor has given no valid reading for ``for_s`` seconds."""

    INPUT_PORTS = {**Guard.INPUT_PORTS, "for_s": port(float, "how long without a reading, s", 120.0, above=0)}

    def check(self, state: VehicleState, status: MissionStatus) -> tuple[bool, str]:
        silent = status.sensor_silent_s(state)
        if silent >= self.read("for_s"):
            return True, f"no plume reading for {silent:.0f} s (limit {self.read('for_s'):g} s)"
        return False, f"last plume reading {silent:.0f} s ago"


# -- actions ------------------------------------------------------------------------------
@node
class ReturnToRecovery(Node):
    """Transit at ``depth`` m to the recovery point; SUCCESS within ``arrive_m`` of it, surfaced.
    ``reason`` (battery, timeout; empty for a completed search) is latched as why it went home."""

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "reason": port(str, "why the vehicle goes home: battery, timeout, or empty", ""),
                   "depth": port(float, "transit depth, m (0 = surface)", 0.0, at_least=0),
                   "arrive_m": port(float, "arrival radius, m", 25.0, above=0)}
    OUTPUT_PORTS = COURSE
    DETAIL = {"battery": "energy near the way home plus the reserve: returning to recovery",
              "timeout": "mission timeout reached: returning to recovery"}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        reason = self.read("reason")
        if reason:
            status.start_return(state, reason, self.DETAIL.get(reason, f"{reason}: returning to recovery"))
        rx, ry = status.recovery
        d = math.hypot(rx - state.x, ry - state.y)
        if d <= self.read("arrive_m"):
            self.steer(DesiredCourse.stop())
            self.feedback_message = f"at the recovery point, surfacing ({state.depth:.1f} m)"
            return S.SUCCESS if state.depth < 1.0 else S.RUNNING
        region = status.region.region
        tx, ty = router_for(region).next_point((state.x, state.y), (rx, ry)) if region is not None else (rx, ry)
        heading = math.atan2(tx - state.x, ty - state.y) % (2 * math.pi)  # round the region's inward corners
        self.steer(DesiredCourse(heading, self.read("depth"), status.return_speed))
        self.feedback_message = f"returning{' (' + reason + ')' if reason else ''}: {d:.0f} m to the recovery point"
        return S.RUNNING


@node
class SurfaceAndHold(Node):
    """All-stop at the surface while the guard above holds (a lost link): notes ``link_lost``
    when the hold starts and ``link_restored`` when the guard lets go; SUCCESS (the mission
    ends) once a guard gave up."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = COURSE

    def initialise(self) -> None:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        status.link_faults += 1
        status.note(state.time_s, "link_lost", f"vehicle state {state.state_age_s:.1f} s old > "
                    f"{status.link_stale_s:g} s: holding at the surface")

    def update(self) -> S:
        self.steer(DesiredCourse.stop())
        self.feedback_message = "holding at the surface"
        return S.SUCCESS if self.read("status").abort_reason else S.RUNNING  # a guard gave up: end

    def terminate(self, new_status: S) -> None:
        if new_status == S.INVALID and self.status == S.RUNNING:  # the guard let go
            state: VehicleState = self.read("state")
            self.read("status").note(state.time_s, "link_restored", "vehicle state fresh again; resuming")


@node
class ReenterRegion(Node):
    """Head for the nearest point inside the region, at the current depth."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        tx, ty = status.region.reentry_point(state)
        self.steer(DesiredCourse(math.atan2(tx - state.x, ty - state.y) % (2 * math.pi),
                                 state.depth, status.return_speed))
        self.feedback_message = f"going back inside toward ({tx:.0f}, {ty:.0f})"
        return S.RUNNING


@node
class RiseToSafeDepth(Node):
    """Climb: hold heading, command a depth ``rise_m`` shallower than now; notes the event."""

    INPUT_PORTS = {"state": STATE, "status": STATUS, "rise_m": port(float, "how far to rise, m", 2.0, above=0)}
    OUTPUT_PORTS = COURSE

    def initialise(self) -> None:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        why = status.region.depth_violation(state) or "depth envelope"
        status.note(state.time_s, "depth_envelope", why + ": rising")

    def update(self) -> S:
        state: VehicleState = self.read("state")
        target = max(0.0, state.depth - self.read("rise_m"))
        self.steer(DesiredCourse(state.heading, target, 0.8))
        self.feedback_message = f"rising from {state.depth:.1f} m toward {target:.1f} m"
        return S.RUNNING


@node
class SurfaceForFix(Node):
    """Start a GPS surfacing, ascend and wait at the surface for a fix (bounded). RUNNING: once
    the fix is in (or the wait gives up), GpsFixDue stops holding and the survey resumes."""

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "speed": port(float, "speed while ascending and at the surface, m/s", 0.6, above=0)}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        status.gps.start(state, status.events)
        phase = status.gps.progress(state, status.events)
        speed = self.read("speed") if phase == "ascending" else 0.0
        self.steer(DesiredCourse(state.heading, 0.0, speed))
        self.feedback_message = f"GPS surfacing: {phase}"
        return S.RUNNING
