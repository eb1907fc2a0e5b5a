"""A progress line every N seconds of vehicle time, for runs on a vehicle link.

A real mission takes hours of wall time; the operator should see that the backseat is alive,
where it thinks the vehicle is and what the link is doing, without opening the recording.
"""

from __future__ import annotations

import math
import sys
from typing import Any, TextIO

from autonomy.vehicles.base import DesiredCourse, VehicleState, link_counters


class ProgressPrinter:
    """A :class:`~autonomy.mission.Recorder` printing one line every ``every_s`` of vehicle time."""

    def __init__(self, every_s: float = 60.0, out: TextIO | None = None) -> None:
        self.every_s = every_s
        self.out = out
        self._next_t: float | None = None
        self._n_events = 0

    def on_start(self, run: Any) -> None:
        self._n_events = len(run.status.events)

    def on_tick(self, run: Any, state: VehicleState, course: DesiredCourse) -> None:
        if self._next_t is None:
            self._next_t = state.time_s
        if state.time_s < self._next_t:
            return
        self._next_t = state.time_s + self.every_s
        self._print(progress_line(run, state, course, since=self._n_events))
        self._n_events = len(run.status.events)

    def on_end(self, run: Any, summary: dict) -> None:
        return None

    def _print(self, line: str) -> None:
        print(line, file=self.out or sys.stdout, flush=True)


def progress_line(run: Any, state: VehicleState, course: DesiredCourse, since: int = 0) -> str:
    """One line: vehicle time, position, depth, heading, speed, battery, what the tree asks,
    the link's counters, the faults, and the newest of the safety events after the first
    ``since`` (the ones the previous line saw)."""
    battery = (f"{state.battery_wh:.0f} Wh" if math.isfinite(state.battery_wh)
               else f"{state.battery_pct:.0f} %" if math.isfinite(state.battery_pct) else "battery ?")
    link = link_counters(run.vehicle) or {}
    events = run.status.events
    new = events[since:]
    last = (f"; new event: {new[-1].detail}" + (f" (and {len(new) - 1} before it)" if len(new) > 1 else "")
            if new else "")
    return (f"{state.time_s:8.0f} s  ({state.x:.0f}, {state.y:.0f}) depth {state.depth:.1f} m "
            f"heading {round(math.degrees(state.heading)) % 360:.0f} deg speed {state.speed:.1f} m/s, {battery}; "
            f"asked depth {course.depth:.1f} m speed {course.speed:.1f} m/s; "
            f"link rx {link.get('received', 0)} tx {link.get('sent', 0)} refused {link.get('refused', 0)}"
            f"{'; faults ' + ','.join(state.faults) if state.faults else ''}{last}")
