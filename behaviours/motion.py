"""Motion behaviours outside the search: go home, go back inside, surface and hold."""

from __future__ import annotations

import math

from autonomy.safety import MissionStatus
from autonomy.vehicles.base import DesiredCourse, VehicleState
from behaviours.base import Node, S, node, port

STATE = port(VehicleState, "navigated vehicle state")
STATUS = port(MissionStatus, "shared safety status")
COURSE = {"course": port(DesiredCourse, "desired heading, depth, speed")}


@node
class ReturnToRecovery(Node):
    """Transit at ``depth`` m to the recovery point; SUCCESS within ``arrive_m`` of it, surfaced."""

    INPUT_PORTS = {"state": STATE, "status": STATUS,
                   "depth": port(float, "transit depth, m (0 = surface)", 0.0),
                   "arrive_m": port(float, "arrival radius, m", 25.0)}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        state: VehicleState = self.read("state")
        status: MissionStatus = self.read("status")
        rx, ry = status.recovery
        d = math.hypot(rx - state.x, ry - state.y)
        if d <= self.read("arrive_m"):
            self.steer(DesiredCourse.stop())
            return S.SUCCESS if state.depth < 1.0 else S.RUNNING
        heading = math.atan2(rx - state.x, ry - state.y) % (2 * math.pi)
        self.steer(DesiredCourse(heading, self.read("depth"), status.return_speed))
        return S.RUNNING


@node
class SurfaceAndHold(Node):
    """All-stop at the surface (the abort path): RUNNING forever; the loop ends the mission."""

    INPUT_PORTS = {"state": STATE}
    OUTPUT_PORTS = COURSE

    def update(self) -> S:
        self.steer(DesiredCourse.stop())
        return S.RUNNING
