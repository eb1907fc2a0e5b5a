"""The tree acting on link faults: hold while the vehicle cannot be steered, give up on refusals,
and the not-following watchdog, in whole simulated missions and against the MAVLink emulator."""

from __future__ import annotations

import dataclasses
import math

import pytest

from autonomy.config import load_mission
from autonomy.linkwatch import FollowWatchdog, hold_reason
from autonomy.mission import make_sim_vehicle, run_mission
from autonomy.vehicles.base import DesiredCourse, VehicleState
from sim.worlds import attach_world


class Faulty:
    """The simulated vehicle, with the state changed by ``change(state)`` from ``start_s`` to ``end_s``."""

    def __init__(self, mission, start_s: float, end_s: float, change) -> None:
        self.sim = make_sim_vehicle(mission, attach_world(mission))
        self.start_s, self.end_s, self.change = start_s, end_s, change
        self.courses: list[tuple[float, DesiredCourse]] = []
        self.t = 0.0

    def wait_for_tick(self, period_s: float) -> VehicleState:
        s = self.sim.wait_for_tick(period_s)
        self.t = s.time_s
        return self.change(s) if self.start_s <= s.time_s < self.end_s else s

    def command(self, course: DesiredCourse) -> None:
        self.courses.append((self.t, course))
        self.sim.command(course)

    def close(self) -> None:
        self.sim.close()


@pytest.fixture(scope="module")
def mission():
    return load_mission(None)


def _kinds(summary: dict) -> list[str]:
    return [e["kind"] for e in summary["events"]]


def test_the_watchdog_judges_way_made_along_the_commanded_heading():
    def run(step_m: float, speed: float = 1.0, heading: float = 0.0) -> str | None:
        dog, why = FollowWatchdog(window_s=60.0), None
        for k in range(100):
            why = why or dog.update(VehicleState(time_s=float(k), x=0.0, y=step_m * k, depth=2.0),
                                    DesiredCourse(heading, 2.0, speed))
        return why

    assert run(0.0) is not None and "not following" in run(0.0)  # asked 1 m/s north, stayed put
    assert run(1.0) is None and run(0.4) is None  # following, or slowed by a current
    assert run(0.0, speed=0.0) is None  # holding still on purpose
    assert run(1.0, heading=math.pi) is not None  # going the wrong way is not following

    # held back by a current: no ground progress, but it reports the speed and heading asked
    dog = FollowWatchdog(window_s=60.0)
    assert not any(dog.update(VehicleState(time_s=float(k), x=0.0, y=0.0, depth=2.0, speed=1.0, heading=0.0),
                              DesiredCourse(0.0, 2.0, 1.0)) for k in range(100))


def test_while_the_vehicle_does_not_accept_commands_the_tree_holds_then_resumes(mission):
    vehicle = Faulty(mission, 1000.0, 1100.0, lambda s: dataclasses.replace(s, accepts_commands=False))
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "localized"
    kinds = _kinds(summary)
    assert "link_hold" in kinds and "link_resumed" in kinds
    held = [c for t, c in vehicle.courses if 1000.0 <= t < 1100.0]
    assert held and all(c.speed == 0.0 for c in held)
    assert any(c.speed > 0.5 for t, c in vehicle.courses if t >= 1101.0)


def test_a_vehicle_that_never_takes_commands_again_ends_the_mission(mission):
    vehicle = Faulty(mission, 1000.0, math.inf, lambda s: dataclasses.replace(s, faults=("heartbeat_lost",)))
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "aborted" and summary["abort_reason"] == "heartbeat lost for 600 s"
    assert 1600.0 <= summary["sim_time_s"] < 1610.0


def test_a_link_that_stays_dead_ends_the_mission_after_600_s_at_the_surface(mission):
    """A dead link's state goes stale while mission time runs on: LinkLost sits above every guard
    that ends a mission, so without its own limit it held at the surface until the hard stop."""
    def stale(s: VehicleState) -> VehicleState:
        return dataclasses.replace(s, state_age_s=s.time_s - 1000.0, faults=("link_stale",))

    vehicle = Faulty(mission, 1000.0, math.inf, stale)
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "aborted" and summary["abort_reason"].startswith("the link was lost for 600 s")
    assert 1600.0 <= summary["sim_time_s"] < 1620.0
    kinds = _kinds(summary)
    assert kinds.index("link_lost") < kinds.index("link_abort")
    held = [c for t, c in vehicle.courses if t >= 1000.0 + mission.safety.link_stale_s + 2.0]
    assert held and all(c.speed == 0.0 and c.depth == 0.0 for c in held)


def test_a_link_that_comes_back_within_the_limit_resumes_the_search(mission):
    def stale(s: VehicleState) -> VehicleState:
        return dataclasses.replace(s, state_age_s=s.time_s - 1000.0, faults=("link_stale",))

    summary = run_mission(mission, Faulty(mission, 1000.0, 1500.0, stale))
    assert summary["outcome"] == "localized"
    assert "link_restored" in _kinds(summary) and "link_abort" not in _kinds(summary)


def test_refusals_that_never_stop_end_the_mission_with_the_reason(mission):
    vehicle = Faulty(mission, 2000.0, math.inf, lambda s: dataclasses.replace(s, faults=("ack_error_26",)))
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "aborted" and "refused commands for 120 s (ack_error_26)" in summary["abort_reason"]
    assert "commands_refused" in _kinds(summary) and vehicle.courses[-1][1].depth == 0.0


@pytest.mark.parametrize("fault", ["frontseat_leak", "vehicle_critical"])
def test_a_leak_the_vehicle_reports_surfaces_and_ends_the_mission_at_once(mission, fault):
    vehicle = Faulty(mission, 1500.0, math.inf, lambda s: dataclasses.replace(s, faults=(fault,)))
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "aborted" and summary["abort_reason"] == f"the vehicle reports {fault}"
    assert 1500.0 <= summary["sim_time_s"] < 1503.0 and "vehicle_emergency" in _kinds(summary)
    assert vehicle.courses[-1][1].depth == 0.0 and vehicle.courses[-1][1].speed == 0.0  # surfacing


def test_a_vehicle_that_stops_moving_is_caught_by_the_watchdog(mission):
    frozen: dict = {}

    def stuck(s: VehicleState) -> VehicleState:  # the position stays where it was at 1500 s
        frozen.setdefault("xy", (s.x, s.y))
        return dataclasses.replace(s, x=frozen["xy"][0], y=frozen["xy"][1], speed=0.0)

    vehicle = Faulty(mission, 1500.0, math.inf, stuck)
    summary = run_mission(mission, vehicle)
    assert summary["outcome"] == "aborted" and summary["abort_reason"].startswith("vehicle not following")
    assert 1500.0 + 60.0 <= summary["sim_time_s"] <= 1500.0 + 150.0  # within the 120 s window
    assert "not_following" in _kinds(summary)


def test_hold_reasons():
    s = VehicleState(time_s=0.0, x=0.0, y=0.0, depth=0.0)
    assert hold_reason(s) is None
    assert hold_reason(dataclasses.replace(s, accepts_commands=False)) == "vehicle not accepting commands"
    assert hold_reason(dataclasses.replace(s, faults=("heartbeat_lost",))) == "heartbeat lost"
