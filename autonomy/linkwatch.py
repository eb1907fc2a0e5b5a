"""Acting on what a vehicle link reports, free of py_trees: hold, give up on refusals, and a
watchdog for a vehicle that does not follow its commands.

A link can be healthy and still not move the vehicle: an ArduSub in ALT_HOLD ignores a speed
command, a frontseat refuses a depth, a pilot holds the sticks. These monitors read only the
vehicle state and the course the tree asked for on the previous tick; times are vehicle time (s).
"""

from __future__ import annotations

import math
from collections import deque

from autonomy.vehicles.base import DesiredCourse, VehicleState

#: ticks further apart than this (s) are a pause (a guard above held the tree), not a window
MAX_GAP_S = 5.0
#: faults that mean the vehicle cannot be steered right now (the link itself is alive): no
#: heartbeat, the link closed (being redialled), or no position to steer by (a MAVLink vehicle
#: whose estimator has no origin reports lat = lon = 0)
HOLD_FAULTS = ("heartbeat_lost", "link_down", "no_position")


def hold_reason(state: VehicleState) -> str | None:
    """Why the backseat should hold (None when it may steer): heartbeat lost, link down, or the
    vehicle not accepting commands (an Iver2 parked by its frontseat, a safety return path)."""
    for fault in HOLD_FAULTS:
        if fault in state.faults:
            return fault.replace("_", " ")
    if not state.accepts_commands:
        return "vehicle not accepting commands"
    return None


def refusal_faults(state: VehicleState) -> tuple[str, ...]:
    """The faults that say the vehicle refused a command (Iver2 ACK errors, MAVLink results)."""
    return tuple(f for f in state.faults if f.startswith(("ack_error_", "command_")))


#: faults that end the mission at once: the vehicle itself is in danger (an Iver2 frontseat's
#: leak; a MAVLink system status CRITICAL or EMERGENCY, which ArduSub reports while a failsafe of
#: its own, such as its leak detector, is active)
EMERGENCY_FAULTS = ("frontseat_leak", "vehicle_critical")


def emergency_faults(state: VehicleState) -> tuple[str, ...]:
    """The faults in the state that mean surface and end the mission now."""
    return tuple(f for f in state.faults if f in EMERGENCY_FAULTS)


class Persistence:
    """How long (s of vehicle time) a condition has held without a break."""

    def __init__(self) -> None:
        self.since: float | None = None

    def update(self, t: float, holds: bool) -> float:
        """Record the condition at ``t``; return for how long it has held (0 when it does not)."""
        if not holds:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = t
        return t - self.since


class FollowWatchdog:
    """No progress along the commanded heading for ``window_s``: the vehicle is not following.

    Each new report adds the distance the last course asked for (its speed times the time since
    the previous report) and the distance the vehicle actually made along that course's heading
    (a stale state adds nothing: a slow link is the link guards' business, not this one's). Over the last ``window_s``
    the vehicle must make at least ``min_fraction`` of what was asked, once at least
    ``min_expected_m`` was asked (turns, currents and surfacings pass; a vehicle that stays put
    does not). Depth is not judged: a frontseat may clamp it on purpose.
    """

    def __init__(self, window_s: float = 120.0, min_fraction: float = 0.25, min_expected_m: float = 40.0) -> None:
        self.window_s = window_s
        self.min_fraction = min_fraction
        self.min_expected_m = min_expected_m
        self._samples: deque[tuple[float, float, float]] = deque()  # (t, asked m, made m)
        self._asked = self._made = 0.0  # sums over the window
        self._prev: VehicleState | None = None

    def reset(self) -> None:
        """Forget the window (while holding, or after a pause)."""
        self._samples.clear()
        self._asked = self._made = 0.0
        self._prev = None

    def update(self, state: VehicleState, course: DesiredCourse) -> str | None:
        """Feed one tick (the state now, the course sent after the previous tick); the reason
        the vehicle is judged not to follow, or None."""
        if not (math.isfinite(state.x) and math.isfinite(state.y) and math.isfinite(state.state_age_s)):
            return None
        prev = self._prev
        if prev is None or state.time_s - prev.time_s > MAX_GAP_S:
            self.reset()  # first tick, or back after a guard above held the tree: start afresh
            self._prev = state
            return None
        # judge only what the vehicle reported: a tick that brought no new state asks nothing
        dt = (state.time_s - state.state_age_s) - (prev.time_s - prev.state_age_s)
        if not dt > 0:
            return None
        self._prev = state
        asked = max(0.0, course.speed) * dt
        along = (state.x - prev.x) * math.sin(course.heading) + (state.y - prev.y) * math.cos(course.heading)
        bound = 3.0 * asked + 1.0  # a navigation reset (a GPS fix) is not progress, nor a loss
        # through the water, by the vehicle's own speed and heading: a current stronger than the
        # vehicle stops the ground track of a vehicle that does follow (the region guard's business)
        water = state.speed * math.cos(state.heading - course.heading) * dt if math.isfinite(state.speed) else 0.0
        made = max(-bound, min(bound, max(along, water)))
        self._samples.append((state.time_s, asked, made))
        self._asked += asked
        self._made += made
        while self._samples[0][0] < state.time_s - self.window_s:
            _, a, m = self._samples.popleft()
            self._asked -= a
            self._made -= m
        if state.time_s - self._samples[0][0] < 0.9 * self.window_s:
            return None
        asked_m, made_m = self._asked, self._made
        if asked_m >= self.min_expected_m and made_m < self.min_fraction * asked_m:
            return (f"vehicle not following: {made_m:.0f} m made good of {asked_m:.0f} m asked "
                    f"in {self.window_s:.0f} s")
        return None
