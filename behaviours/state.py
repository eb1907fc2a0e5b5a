"""Data ingestion, first in every tick: the vehicle's state onto the blackboard, sensor health."""

from __future__ import annotations

from autonomy.safety import MissionStatus
from autonomy.vehicles.base import VehicleState
from behaviours.base import Node, S, node, port


@node
class UpdateState(Node):
    """Publish the latest vehicle state; count sensor dropouts (NaN is missing, never zero)."""

    INPUT_PORTS = {"vehicle_state": port(VehicleState, "state the mission loop read from the vehicle"),
                   "status": port(MissionStatus, "shared safety status")}
    OUTPUT_PORTS = {"state": port(VehicleState, "state for the rest of the tree")}

    def update(self) -> S:
        state: VehicleState = self.read("vehicle_state")
        status: MissionStatus = self.read("status")
        if state.reading == state.reading:
            status.sensor_ok += 1
        else:
            status.sensor_nan += 1
        self._set_output("state", state)
        return S.SUCCESS
