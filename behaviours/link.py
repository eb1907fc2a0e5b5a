"""Link guards: what the tree does when the vehicle link reports trouble.

The decisions are in :mod:`autonomy.linkwatch`; these nodes wire them to the blackboard. They
sit with the safety guards (selectors without memory, checked every tick, top first).
"""

# ruff: noqa: RUF012  (ports are class-level tables, as in every behaviours module)
from __future__ import annotations

from autonomy.linkwatch import FollowWatchdog, Persistence, emergency_faults, hold_reason, refusal_faults
from autonomy.safety import MissionStatus
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

STATE = port(VehicleState, "navigated vehicle state")
STATUS = port(MissionStatus, "shared safety status")
COURSE_IN = port(DesiredCourse, "the course sent after the previous tick")
COURSE = {"course": port(DesiredCourse, "desired heading, depth, speed")}


@node
class VehicleEmergency(Node):
    """SUCCESS once the vehicle reports a fault that puts it in danger (a leak): the mission
    ends at once (the reason in ``status.abort_reason``)."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        faults = emergency_faults(state)
        self.feedback_message = f"vehicle reports {', '.join(faults)}" if faults else "no vehicle emergency"
        if not faults:
            return S.FAILURE
        if status.abort_reason is None:
            status.abort_reason = f"the vehicle reports {', '.join(faults)}"
            status.note(state.time_s, "vehicle_emergency", status.abort_reason + ": surfacing, ending the mission")
        return S.SUCCESS


@node
class VehicleNotAccepting(Node):
    """SUCCESS while the vehicle cannot be steered (heartbeat lost, not accepting commands);
    after ``limit_s`` of it the mission ends (the reason in ``status.abort_reason``)."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "limit_s": port(float, "how long to hold before giving up, s", 600.0, above=0)}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        held: Persistence = self.__dict__.setdefault("_held", Persistence())
        why = hold_reason(state)
        was = held.since is not None
        for_s = held.update(state.time_s, why is not None)
        if why and not was:
            status.note(state.time_s, "link_hold", f"{why}: holding still")
        elif not why and was:
            status.note(state.time_s, "link_resumed", "the vehicle takes commands again; resuming")
        self.feedback_message = f"{why} for {for_s:.0f} s" if why else "the vehicle takes commands"
        if why and for_s >= self.read("limit_s") and status.abort_reason is None:
            status.abort_reason = f"{why} for {for_s:.0f} s"
            status.note(state.time_s, "link_abort", status.abort_reason + ": ending the mission")
        return S.SUCCESS if why else S.FAILURE


@node
class HoldStill(Node):
    """Hold heading and depth with no speed; SUCCESS (the mission ends) once a guard gave up."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        self.steer(DesiredCourse(state.heading, state.depth, 0.0))
        self.feedback_message = f"holding still at {state.depth:.1f} m"
        return S.SUCCESS if self.read("status").abort_reason else S.RUNNING


@node
class CommandsRefused(Node):
    """SUCCESS once the vehicle has refused commands without a break for ``limit_s`` (a link
    that stops asking for a refused value, such as the Iver2 depth clamp, clears it sooner)."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "limit_s": port(float, "how long refusals may last, s", 120.0, above=0)}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        refusing: Persistence = self.__dict__.setdefault("_refusing", Persistence())
        faults = refusal_faults(state)
        for_s = refusing.update(state.time_s, bool(faults))
        self.feedback_message = f"refusing for {for_s:.0f} s ({', '.join(faults)})" if faults else "no refusals"
        if for_s >= self.read("limit_s"):
            if status.abort_reason is None:
                status.abort_reason = (f"the vehicle refused commands for {self.read('limit_s'):.0f} s "
                                       f"({', '.join(faults)})")
                status.note(state.time_s, "commands_refused", status.abort_reason + ": surfacing, ending the mission")
            return S.SUCCESS
        return S.FAILURE


@node
class VehicleNotFollowing(Node):
    """SUCCESS once the vehicle has made too little way along the commanded heading over
    ``window_s`` (see :class:`autonomy.linkwatch.FollowWatchdog`)."""

    NODE_KIND = "Condition"

    INPUT_PORTS = {"state": STATE, "status": STATUS, "course": COURSE_IN,
                   "window_s": port(float, "watchdog window, s of vehicle time", 120.0, above=0),
                   "min_fraction": port(float, "least fraction of the asked distance to make good", 0.25,
                                       at_least=0, at_most=1)}
    OUTPUT_PORTS = {}

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        dog = self.__dict__.get("_dog")
        if dog is None:
            dog = self.__dict__["_dog"] = FollowWatchdog(self.read("window_s"), self.read("min_fraction"))
        if hold_reason(state) or status.link_stale(state):
            dog.reset()  # holding on purpose: not a failure to follow
            return S.FAILURE
        why = dog.update(state, self.read("course"))
        self.feedback_message = why or "following"
        if why:
            if status.abort_reason is None:
                status.abort_reason = why
                status.note(state.time_s, "not_following", why + ": surfacing, ending the mission")
            return S.SUCCESS
        return S.FAILURE


@node
class SurfaceAndAbort(Node):
    """Ask for the surface and end the mission (SUCCESS); the loop then stops the vehicle safely."""

    INPUT_PORTS = {"state": STATE, "status": STATUS}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        self.steer(DesiredCourse(state.heading, 0.0, 0.0))
        self.feedback_message = f"surfacing and ending the mission: {self.read('status').abort_reason}"
        return S.SUCCESS
