"""Safety guards: conditions that preempt the search, and the actions that answer them.

Every decision is made in :mod:`autonomy.safety`; these nodes only wire it to the blackboard.
Guards are checked every tick (selectors without memory), so a guard that stops holding hands
control straight back to the search, which resumes where it stopped.
"""

from __future__ import annotations

import math

from autonomy.safety import MissionStatus
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

STATE = port(VehicleState, "navigated vehicle state")
STATUS = port(MissionStatus, "shared safety status")
COURSE = {"course": port(DesiredCourse, "desired heading, depth, speed")}


@node
class LinkLost(Node):
    """SUCCESS when the vehicle state is older than the link's stale limit (link fault)."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        stale = status.link_stale(state)
        if stale and not status.link_lost:
            status.link_faults += 1
            status.note(state.time_s, "link_lost", f"vehicle state {state.state_age_s:.1f} s old "
                        f"> {status.link_stale_s:g} s: holding at the surface")
        elif not stale and status.link_lost:
            status.note(state.time_s, "link_restored", "vehicle state fresh again; resuming")
        status.link_lost = stale
        return S.SUCCESS if stale else S.FAILURE


@node
class MissionTimedOut(Node):
    """SUCCESS once the mission clock passes the timeout (then stays so)."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        if status.returning == "timeout":
            return S.SUCCESS
        if state.time_s >= status.timeout_s and status.returning is None:
            status.returning = "timeout"
            status.note(state.time_s, "timeout", f"mission timeout {status.timeout_s:.0f} s reached: returning to recovery")
            return S.SUCCESS
        return S.FAILURE


@node
class BatteryBelowReserve(Node):
    """SUCCESS once the energy left, less the reserve, would no longer get the vehicle home."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        if status.returning == "battery":
            return S.SUCCESS
        if status.returning is None and status.battery_low(state):
            status.returning = "battery"
            if math.isnan(state.battery_wh):
                why = f"{state.battery_pct:.0f} % left <= the {status.reserve_pct:g} % reserve"
            else:
                why = (f"{state.battery_wh:.0f} Wh left is near what the way home needs plus the "
                       f"{status.reserve_wh:g} Wh reserve")
            status.note(state.time_s, "battery_reserve", f"{why}: returning to recovery")
            return S.SUCCESS
        return S.FAILURE


@node
class OutsideRegion(Node):
    """SUCCESS while the vehicle is outside the operating region (after the exit trigger time)."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        status: MissionStatus = self.read("status")
        return S.SUCCESS if status.region.outside(self.read("state"), status.events) else S.FAILURE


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
        return S.RUNNING


@node
class DepthEnvelopeViolated(Node):
    """SUCCESS while the depth or altitude limit is broken."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        why = status.region.depth_violation(state)
        if why:
            if not status.events or status.events[-1].kind != "depth_envelope":
                status.note(state.time_s, "depth_envelope", why + ": rising")
            return S.SUCCESS
        return S.FAILURE


@node
class RiseToSafeDepth(Node):
    """Climb: hold heading, command a depth ``rise_m`` shallower than now."""

    INPUT_PORTS = {"state": STATE, "rise_m": port(float, "how far to rise, m", 2.0)}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        self.steer(DesiredCourse(state.heading, max(0.0, state.depth - self.read("rise_m")), 0.8))
        return S.RUNNING


@node
class GpsFixDue(Node):
    """SUCCESS while a periodic GPS surfacing is due or under way."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        status: MissionStatus = self.read("status")
        return S.SUCCESS if status.gps.due(self.read("state"), status.events) else S.FAILURE


@node
class SurfaceForFix(Node):
    """Ascend and wait at the surface for a fix (bounded). Always RUNNING: once the fix is in,
    :class:`GpsFixDue` stops holding and the interrupted survey resumes on the next tick."""

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "speed": port(float, "speed while ascending and at the surface, m/s", 0.6)}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        phase = status.gps.progress(state, status.events)
        speed = self.read("speed") if phase == "ascending" else 0.0
        self.steer(DesiredCourse(state.heading, 0.0, speed))
        return S.RUNNING
