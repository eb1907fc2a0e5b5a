"""Data ingestion, first in every tick: the vehicle's state onto the blackboard, the monitors."""

from __future__ import annotations

from autonomy.safety import MissionStatus
from autonomy.vehicles.base import VehicleState
from behaviours.base import Node, S, node, port


@node
class UpdateState(Node):
    """Publish the latest vehicle state and advance the safety monitors that keep time (GPS fix
    age, region trigger timers, sensor dropouts: NaN is missing, never zero)."""

    INPUT_PORTS = {"vehicle_state": port(VehicleState, "state the mission loop read from the vehicle"),
                   "status": port(MissionStatus, "shared safety status")}
    OUTPUT_PORTS = {"state": port(VehicleState, "state for the rest of the tree")}

    def update(self) -> S:
        state: VehicleState = self.read("vehicle_state")
        status: MissionStatus = self.read("status")
        status.observe(state)
        self._set_output("state", state)
        self.feedback_message = f"t {state.time_s:.0f} s at ({state.x:.0f}, {state.y:.0f}), {state.depth:.1f} m"
        return S.SUCCESS
