"""The vehicle interface every link implements: the simulator, the Iver2 backseat, MAVLink.

Units are SI throughout (m, s, m/s, rad, Wh); the local frame is x east, y north, z depth
positive down. Heading is compass: 0 = north, clockwise, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable


@dataclass(slots=True)
class VehicleState:
    """What the autonomy knows of the vehicle at one instant (its *navigated* estimate).

    ``time_s`` is the vehicle's clock (simulation time in simulation), never the wall clock.
    ``reading`` is the plume sensor value at the vehicle (NaN when there is none this tick).
    ``state_age_s`` is how long ago the link last heard from the vehicle (0 for the simulator).
    ``battery_pct`` is the charge the vehicle reports (%, NaN when it reports none).
    ``messages`` are what the link has to tell since the previous tick (vehicle warnings such as
    STATUSTEXT, commands it stopped asking for); the tree turns them into events.
    """

    time_s: float
    x: float
    y: float
    depth: float
    heading: float = 0.0
    speed: float = 0.0
    altitude: float = math.nan
    reading: float = math.nan
    battery_wh: float = math.nan
    battery_capacity_wh: float = math.nan
    gps_fix: bool = False
    gps_fix_age_s: float = math.inf
    state_age_s: float = 0.0
    current_east: float = math.nan
    current_north: float = math.nan
    accepts_commands: bool = True
    true_x: float = math.nan
    true_y: float = math.nan
    faults: tuple[str, ...] = ()
    battery_pct: float = math.nan
    messages: tuple[str, ...] = ()


@dataclass(slots=True, frozen=True)
class DesiredCourse:
    """The helm's output: compass heading (rad), depth (m, down) and speed (m/s)."""

    heading: float
    depth: float
    speed: float

    @staticmethod
    def stop(depth: float = 0.0) -> DesiredCourse:
        """All-stop at a depth (0 = surface)."""
        return DesiredCourse(heading=0.0, depth=depth, speed=0.0)


@dataclass(slots=True)
class LinkStatus:
    """Counters a real link keeps; the simulator keeps them at zero."""

    sentences_ok: int = 0
    checksum_errors: int = 0
    garbled: int = 0
    rejected_commands: int = 0
    extra: dict[str, int] = field(default_factory=dict)


@runtime_checkable
class VehicleInterface(Protocol):
    """One tick of the mission loop talks to a vehicle through these three calls.

    ``wait_for_tick(period_s)`` returns the state ``period_s`` of *vehicle* time after the
    previous one: the simulator integrates that long with the last command; a real link
    reads sentences until its clock has advanced that far (or a wall-clock limit expires,
    in which case the returned state carries a growing ``state_age_s``).
    ``command(course)`` sends the desired course; ``close()`` releases the link.
    A link may also have ``safe_stop(reason)``: at the end of a run, however it ends, command
    the vehicle's safe state (surface, or hand control back to the vehicle) before ``close()``.
    ``wait_for_tick`` raises :class:`autonomy.errors.ControlYielded` when the pilot has taken
    control; the run then ends without commanding anything more.
    """

    def wait_for_tick(self, period_s: float) -> VehicleState: ...

    def command(self, course: DesiredCourse) -> None: ...

    def close(self) -> None: ...


def safe_stop(vehicle: object, reason: str) -> None:
    """Call ``vehicle.safe_stop(reason)`` when the vehicle has one (the simulator has none)."""
    stop = getattr(vehicle, "safe_stop", None)
    if callable(stop):
        stop(reason)


def is_simulated(vehicle: object) -> bool:
    """Whether the vehicle is the in-process simulator (it has no link, so no link counters),
    whose plume reading is the mission's plume: the truth is known."""
    return not isinstance(getattr(vehicle, "link_status", None), LinkStatus)


def link_counters(vehicle: object) -> dict[str, int] | None:
    """A link's counters for the summary (None for the simulator): frames sent and received,
    refused commands, checksum errors, garbled input, foreign frames and the rest of ``extra``."""
    status = getattr(vehicle, "link_status", None)
    if not isinstance(status, LinkStatus):
        return None
    extra = status.extra
    out = {"received": status.sentences_ok, "sent": extra.get("sent", 0), "refused": status.rejected_commands,
           "checksum_errors": status.checksum_errors, "garbled": status.garbled,
           "foreign": extra.get("foreign_ids", 0) + extra.get("foreign_address", 0)}
    out.update((k, v) for k, v in sorted(extra.items()) if k not in out)
    return out
