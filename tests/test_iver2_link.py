"""The Iver2 backseat driver against the frontseat emulator, over TCP and a pseudo-terminal."""

from __future__ import annotations

import itertools
import math
import random
import socket
import threading
import time
from pathlib import Path

import pytest
from conftest import tick_until, wait_wall
from hypothesis import given, settings
from hypothesis import strategies as st

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import nmea, units
from autonomy.vehicles.base import DesiredCourse
from autonomy.vehicles.clock import VehicleClock
from autonomy.vehicles.iver2 import Iver2Vehicle, TcpByteLink
from autonomy.vehicles.links import ModelSensor, open_vehicle
from sim.frontseat_iver2 import FrontseatRules, Iver2Frontseat
from sim.plume import AnalyticPlume, Blob
from sim.vehicle import SimVehicle

FRAME = LocalFrame(38.70, -76.54)
START = (750.0, 300.0)
WARP = 100.0
ROOT = Path(__file__).resolve().parent.parent


def emulator(transport: str = "tcp", warp: float = WARP, **kw) -> Iver2Frontseat:
    plume = kw.pop("plume", None)
    return Iver2Frontseat(SimVehicle(None, START, seed=3), frame=FRAME, time_warp=warp,
                          transport=transport, plume=plume, **kw).start()


@pytest.fixture
def link():
    """A running TCP emulator and a driver (vehicle sensor) connected to it."""
    em = emulator(rules=FrontseatRules(max_depth_m=20.0, on_timeout="park", park_time_s=20.0))
    # OMS timeout 15 s: 150 ms of wall time at 100x, slack for a busy machine
    drv = open_vehicle(em.url + "?oms_timeout=15", frame=FRAME, plume=None, sensor="vehicle")
    yield em, drv
    drv.close()
    em.stop()



# -- state, clock, commands ----------------------------------------------------------------------
def test_state_comes_from_the_frontseat_and_time_from_its_clock():
    warp = 10.0  # 100 ms of wall time a tick: slow enough that a loaded machine still turns each one around
    em = emulator(warp=warp)
    drv = open_vehicle(em.url, frame=FRAME, plume=None, sensor="vehicle")
    try:
        first = drv.wait_for_tick(1.0)
        assert math.hypot(first.x - START[0], first.y - START[1]) < 1.0
        assert first.depth == pytest.approx(0.0, abs=0.05) and first.accepts_commands
        assert first.battery_capacity_wh == pytest.approx(580.0, rel=0.02)
        assert first.state_age_s < 1.0 and first.faults == ()
        fixed = tick_until(drv, lambda s: s.gps_fix, max_ticks=40)  # GPS at the surface, after a delay
        assert fixed.gps_fix_age_s <= 1.5
        em_t0, wall0 = em.time_s, time.monotonic()
        times = [fixed.time_s] + [drv.wait_for_tick(1.0).time_s for _ in range(30)]
        wall = time.monotonic() - wall0
    finally:
        drv.close()
        em.stop()
    steps = sorted(b - a for a, b in zip(times, times[1:]))
    assert steps[0] >= 0.9  # never less than the period (less a 10 % tolerance)
    assert steps[len(steps) // 2] == pytest.approx(1.0, abs=0.3)
    # the autonomy follows the vehicle's (time-warped) clock, not the wall clock
    assert (times[-1] - times[0]) / wall > warp / 4
    assert abs((em.time_s - em_t0) - (times[-1] - times[0])) < 3.0


def test_a_course_reaches_the_frontseat_as_oms_in_its_units_and_is_kept_alive(link):
    em, drv = link
    drv.wait_for_tick(1.0)
    course = DesiredCourse(heading=math.radians(123.4), depth=4.0, speed=1.2)
    drv.command(course)
    wait_wall(lambda: em.mode == "A", 2.0)
    got = em._oms_course
    assert math.degrees(got.heading) == pytest.approx(123.4, abs=0.05)
    assert got.depth == pytest.approx(4.0, abs=0.02)   # 13.1 ft
    assert got.speed == pytest.approx(1.2, abs=0.03)   # 2.3 kn
    oms_before = em.stats["oms"]
    state = tick_until(drv, lambda s: s.time_s > 200.0)  # no more command() calls: the driver refreshes
    assert em.mode == "A" and em.stats["handovers"] == 0
    assert em.stats["oms"] - oms_before >= (state.time_s - 20.0) / 5.0 * 0.8  # every third of 15 s
    assert math.degrees(state.heading) == pytest.approx(123.4, abs=1.0)
    assert state.depth == pytest.approx(4.0, abs=0.5) and state.speed == pytest.approx(1.2, abs=0.1)
    assert not state.gps_fix and state.gps_fix_age_s > 60.0


def test_when_oms_stop_the_frontseat_parks_and_the_backseat_sends_nothing_until_it_takes_commands(link):
    em, drv = link
    drv.wait_for_tick(1.0)
    drv.command(DesiredCourse(math.radians(90.0), 2.0, 1.3))
    wait_wall(lambda: em.mode == "A", 2.0)
    # the backseat stops talking: the OMS timeout (15 s of vehicle time) hands control back
    wait_wall(lambda: em.mode == "P", 2.0)
    assert em.stats["handovers"] == 1
    parked = drv.wait_for_tick(1.0)
    assert not parked.accepts_commands
    oms = em.stats["oms"]
    messages = list(parked.messages)
    drv.command(DesiredCourse(math.radians(90.0), 2.5, 1.3))  # P: the frontseat is in control
    held = tick_until(drv, lambda s: messages.extend(s.messages) or s.time_s > parked.time_s + 10.0)
    # no $OMS sent, nor refreshed (every 5 s: two or more in these 10 s), while parked; one sent
    # before the driver heard of the park may still land after ``oms`` was read on a loaded machine
    assert em.mode == "P" and em.stats["oms"] - oms <= 1
    assert not held.accepts_commands and drv.link_status.rejected_commands == 0
    # after the park the frontseat runs its own mission (W): the course waiting goes out at once
    resumed = tick_until(drv, lambda s: messages.extend(s.messages) or em.mode == "A", max_ticks=60)
    assert resumed.time_s - parked.time_s >= 15.0 and resumed.accepts_commands
    assert em._oms_course.depth == pytest.approx(2.5, abs=0.05)
    assert em.stats["oms_ignored"] <= 1  # at most a refresh sent before the driver heard of the park
    assert any("frontseat in control (mode P): $OMS withheld" in m for m in messages)
    assert any("$OMS resumed" in m for m in messages)


def test_by_default_a_lapsed_oms_hands_the_vehicle_straight_to_the_frontseat_mission():
    em = emulator(rules=FrontseatRules(max_depth_m=20.0))   # what the Remote Helm notes describe
    drv = open_vehicle(em.url + "?oms_timeout=15", frame=FRAME, plume=None, sensor="vehicle")
    try:
        drv.wait_for_tick(1.0)
        drv.command(DesiredCourse(math.radians(90.0), 2.0, 1.3))
        wait_wall(lambda: em.mode == "A", 2.0)
        modes: set[str] = set()
        wait_wall(lambda: modes.add(em.mode) or em.mode == "W", 2.0)   # the backseat is silent
        assert "P" not in modes and em.stats["handovers"] == 1
        assert em._course().depth == 0.0                                 # its own mission, at the surface
        drv.command(DesiredCourse(0.0, 2.5, 1.3))                          # the backseat is back
        back = tick_until(drv, lambda s: em.mode == "A" and em._oms_course.depth == pytest.approx(2.5, abs=0.05),
                          max_ticks=20, course=DesiredCourse(0.0, 2.5, 1.3))
        assert back.accepts_commands
    finally:
        drv.close()
        em.stop()


def test_no_oms_goes_out_in_park_stopped_unknown_modes_or_on_the_safety_return_path():
    sent: list[bytes] = []
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    drv.link.write = lambda data: sent.append(bytes(data)) or len(data)  # type: ignore[method-assign]
    base = dict(lat=38.701, lon=-76.539, speed_kn=2.0, true_heading_deg=90.0, depth_ft=10.0)

    def oms_sent(osi: bytes, depth: float | None = None) -> list[float]:
        """Depths (ft) of the $OMS sent after ``osi``: for a new course, then for a due refresh."""
        drv.handle_bytes(osi, wall=0.0)
        sent.clear()
        if depth is not None:
            drv.command(DesiredCourse(0.0, depth, 1.0))
        drv._oms_t = drv._oms_wall = -math.inf  # the refresh is due
        drv._service(time.monotonic(), None)
        lines = b"".join(sent).split(b"\r\n")
        return [nmea.parse_sentence(ln).depth_ft for ln in lines if ln.startswith(b"$OMS,")]

    assert oms_sent(nmea.build_osi(mode="A", **base), 1.0) == [3.3, 3.3]  # sent, then refreshed
    assert oms_sent(nmea.build_osi(mode="A", srp_active=True, **base), 2.0) == []
    for mode, depth in (("P", 3.0), ("S", 3.5), ("X", 4.5), ("", 4.0)):
        assert oms_sent(nmea.build_osi(mode=mode, **base), depth) == [], mode
    assert oms_sent(nmea.build_osi(mode="W", **base)) == [13.1]  # the last course (4 m), at once
    # a safety rule that fired leaves the vehicle to the frontseat whatever the mode letter says
    for mode, error in (("W", "Srp"), ("N", "Sed"), ("A", "Stl")):
        assert oms_sent(nmea.build_osi(mode=mode, error=error, **base), 2.0) == [], error
        assert not drv._state(1.0, 0.0).accepts_commands
    assert oms_sent(nmea.build_osi(mode="A", **base)) == [6.6]  # error N again: the course goes out
    # an $OSI cut short after its mode cannot clear the error code it does not carry
    drv.handle_bytes(nmea.build_osi(mode="A", error="Sed", **base), wall=0.0)
    drv.handle_bytes(nmea.frame("OSI,8080808080,A"), wall=0.0)
    assert drv._frontseat_error == "Sed" and drv.link_status.garbled >= 1
    drv.handle_bytes(nmea.build_osi(mode="P", **base), wall=0.0)
    sent.clear()
    drv.safe_stop("test")  # the frontseat is in control already: nothing to send
    assert not any(b"$OMS" in data for data in sent)


def test_a_lagging_clock_estimate_cannot_stop_the_polls_nor_a_silent_frontseat_get_a_burst_of_oms():
    """After a frontseat stall its stamps come back behind the driver's extrapolated clock: the
    polls went by that clock alone, so none went out and no stamp came to correct it."""
    sent: list[bytes] = []
    drv = Iver2Vehicle(_NullLink(), frame=FRAME, oms_timeout_s=5)
    drv.link.write = lambda data: sent.append(bytes(data)) or len(data)  # type: ignore[method-assign]
    base = dict(lat=38.701, lon=-76.539, speed_kn=2.0, true_heading_deg=90.0, depth_ft=10.0)
    w0 = time.monotonic()                         # (the driver stamps its sends on the wall clock)
    drv.handle_bytes(nmea.build_osi(mode="A", **base), wall=w0 - 10.0)
    drv._replies, drv._last_reply_t = 10, 100.0
    drv.clock.now = lambda wall: 100.2            # type: ignore[method-assign]  # stuck behind
    drv.clock.wall_seconds = lambda s: s / 50.0   # type: ignore[method-assign]  # a 50x warp
    drv._poll_wall = w0
    assert not drv._poll_due(w0 + 0.5, None) and drv._poll_due(w0 + 1.01, None)   # a poll each wall second
    assert drv._next_service_in(w0 + 0.5, None) <= 0.5 + 1e-9
    drv.command(DesiredCourse(0.0, 2.0, 1.0))
    sent.clear()
    w1 = time.monotonic()
    for k in range(300):                          # 3 s of wall time, nothing heard for 10 s
        drv._service(w1 + 0.01 * k, None)
    oms = sum(data.count(b"$OMS,") for data in sent)
    assert 2 <= oms <= 4                          # at 50x the refresh would be every 33 ms: 90
    drv.handle_bytes(nmea.build_osi(mode="A", **base), wall=w1 + 3.0)
    sent.clear()
    for k in range(100):                          # heard again: the refresh runs at its own rate
        drv._service(w1 + 3.0 + 0.01 * k, None)
    assert sum(data.count(b"$OMS,") for data in sent) >= 20


def test_the_emulator_ignores_an_oms_while_in_control_and_refuses_one_after_a_safety_abort():
    em = emulator(rules=FrontseatRules(park_time_s=1e6))
    sock = socket.create_connection(("127.0.0.1", em.port))
    sock.settimeout(2.0)

    def answers(*lines: bytes) -> list[bytes]:
        """What the frontseat answers to ``lines`` and an $OSD after them, up to its $ACK,8."""
        sock.sendall(b"".join(lines) + nmea.build_osd(""))
        got = b""
        while b"$ACK,8," not in got:
            got += sock.recv(4096)
        return [ln for ln in got.split(b"\r\n") if ln.startswith(b"$ACK")]

    oms = nmea.build_oms(90.0, 6.0, 45.0, 2.0, 5)
    try:
        wait_wall(lambda: em.stats["clients"] == 1, 2.0)
        em.mode, em._park_until_s = "P", math.inf
        assert answers(oms) == [nmea.build_ack(8, 0, 0).strip()]  # not acted on, not answered
        assert em.mode == "P" and em._oms_course is None and em.stats["oms_ignored"] == 1
        em.mode = "W"
        assert answers(oms)[0] == nmea.build_ack(9, 0, 0).strip() and em.mode == "A"
        # a heading of 360.0 is outside the protocol's [0, 360): bad OMS values
        assert answers(nmea.frame("OMS,360.0,6.0,45.0,2.0,5"))[0] == nmea.build_ack(9, 1, 20).strip()
        em._abort("Stl")  # a safety rule stopped the mission: commands are refused with error 26
        assert answers(oms)[0] == nmea.build_ack(9, 1, 26).strip() and em.mode == "S"
    finally:
        sock.close()
        em.stop()


def test_frontseat_safety_rules_refuse_with_ack_26_and_report_their_error():
    em = emulator(rules=FrontseatRules(max_depth_m=5.0, time_limit_s=60.0))
    drv = open_vehicle(em.url + "?oms_timeout=15", frame=FRAME, plume=None, sensor="vehicle")
    try:
        drv.wait_for_tick(1.0)
        drv.command(DesiredCourse(0.0, depth=8.0, speed=1.0))  # deeper than the frontseat allows
        messages: list[str] = []
        s = tick_until(drv, lambda s: messages.extend(s.messages) or any("clamped to" in m for m in messages),
                       max_ticks=20, course=DesiredCourse(0.0, depth=8.0, speed=1.0))
        # refused (ACK 26) three times; nothing deeper than the surface was accepted, so the depths
        # in between were probed: the clamp is within half a metre of the frontseat's 5 m
        assert 4.5 <= drv.depth_ceiling <= 5.0 and "depth_clamped" in s.faults and s.accepts_commands
        assert em._oms_course.depth == pytest.approx(drv.depth_ceiling, abs=0.02)
        bans = drv.link_status.extra["depth_clamped"]  # each refused depth asked three times
        assert em.stats["oms_too_deep"] == drv.link_status.rejected_commands == 3 * bans
        drv.command(DesiredCourse(0.0, depth=3.0, speed=1.0))  # shallower than the refused 8 m: tried
        tick_until(drv, lambda s: "ack_error_26" not in s.faults and em.mode == "A"
                   and em._oms_course.depth == pytest.approx(3.0, abs=0.05), max_ticks=10)
        # the mission time limit aborts: the error code shows and commands stop being taken
        s = tick_until(drv, lambda s: "frontseat_error_Stl" in s.faults, max_ticks=200,
                       course=DesiredCourse(0.0, 3.0, 1.0))
        assert em.mode == "S" and not s.accepts_commands and s.time_s >= 55.0
    finally:
        drv.close()
        em.stop()


def test_a_refused_depth_is_asked_for_at_most_3_times_then_probed_clamped_and_logged():
    em = emulator(rules=FrontseatRules(max_depth_m=5.0))
    drv = open_vehicle(em.url + "?oms_timeout=15", frame=FRAME, plume=None, sensor="vehicle")
    try:
        drv.wait_for_tick(1.0)
        tick_until(drv, lambda s: em._oms_course is not None and em._oms_course.depth > 2.9,
                   course=DesiredCourse(0.0, depth=3.0, speed=1.0))  # 3 m accepted
        t0 = drv.wait_for_tick(1.0).time_s
        messages: list[str] = []
        s = tick_until(drv, lambda s: messages.extend(s.messages) or s.time_s > t0 + 120.0,
                       course=DesiredCourse(0.0, depth=8.0, speed=1.0))  # the tree keeps asking for 8 m
        # 8 m refused three times, then 5.5 m; 4.2 and 4.9 m accepted, 5.2 m refused three times
        assert any("refused depth 8.0 m 3 times: probing between 3.0 m, the deepest it accepted, and 8.0 m" in m
                   for m in messages)
        settled = [m for m in messages if "clamped to" in m]
        assert settled == ["frontseat refused depth 5.2 m 3 times: depths from 5.2 m clamped to 4.9 m, "
                           "the deepest it accepted"]
        assert em.stats["oms_too_deep"] == 3 * drv.link_status.extra["depth_clamped"] == 9  # never again
        assert drv.depth_ceiling == pytest.approx(4.875, abs=0.05) and "depth_clamped" in s.faults
        assert em._oms_course.depth == pytest.approx(4.875, abs=0.05)  # flying the clamp
        assert drv.link_status.extra["depth_commands_clamped"] > 10
    finally:
        drv.close()
        em.stop()


def test_a_first_deep_depth_refused_is_probed_down_to_the_limit_not_flown_at_the_surface():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    drv.handle_bytes(nmea.build_osi(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0), wall=0.0)
    fs = _InOrderFrontseat(drv, max_depth_m=4.0)  # nothing deeper than the surface accepted yet
    asked: dict[float, int] = {}
    messages: list[str] = []
    for _ in range(60):  # the tree asks for 8 m every tick; the driver re-asks and probes at once
        drv.command(DesiredCourse(0.0, 8.0, 1.0))
        drv._service(time.monotonic(), None)
        for line in b"".join(fs.sent).split(b"\r\n"):
            if line.startswith(b"$OMS,"):
                depth = round(units.feet_to_metres(nmea.parse_sentence(line).depth_ft), 2)
                asked[depth] = asked.get(depth, 0) + 1
        fs.answer()
        messages += drv._state(0.0, -1.0).messages
    refused = {d: n for d, n in asked.items() if d > 4.0}
    assert len(refused) >= 3 and all(n == 3 for n in refused.values())  # each refused depth: 3 times
    assert 3.5 <= drv.depth_ceiling <= 4.0 and drv._course.depth == drv.depth_ceiling
    assert min(refused) - drv.depth_ceiling < 0.5
    assert messages[0] == ("frontseat refused depth 8.0 m 3 times: probing between 0.0 m, the deepest it "
                           "accepted, and 8.0 m")
    assert messages[-1].endswith(f"clamped to {drv.depth_ceiling:.1f} m, the deepest it accepted")


def test_safe_stop_sends_a_surfacing_oms_then_lets_the_frontseat_take_over():
    em = emulator(rules=FrontseatRules())
    drv = open_vehicle(em.url + "?oms_timeout=5", frame=FRAME, plume=None, sensor="vehicle")
    try:
        tick_until(drv, lambda s: s.depth > 1.5, course=DesiredCourse(math.radians(90.0), 2.5, 1.2))
        oms = em.stats["oms"]
        drv.safe_stop("test")
        wait_wall(lambda: em.stats["oms"] == oms + 1, 2.0)
        assert em._oms_course.depth == 0.0 and em._oms_course.speed == 0.0
        drv.command(DesiredCourse(0.0, 3.0, 1.0))  # after the stop nothing more is sent
        wait_wall(lambda: em.mode == "W", 3.0)  # the OMS timeout passed: the frontseat's own mission
        assert em.stats["oms"] == oms + 1 and em.vehicle.body.depth < 1.5
    finally:
        drv.close()
        em.stop()


def test_iver_points_mp_osi_corrected_depth_srp_in_both_layouts_and_dvl_requested():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    base = dict(lat=38.701, lon=-76.539, speed_kn=2.0, true_heading_deg=90.0, depth_ft=10.0)
    for line in (nmea.build_osi(mode="Mp", **base), nmea.build_compass(80.0, 0.0, 0.0, 20.0, 13.0)):
        drv.handle_bytes(line, wall=0.0)
    s = _offline_state(drv)
    assert s.accepts_commands  # Mp is manual park, as mP
    assert s.depth == pytest.approx(units.feet_to_metres(10.0))  # OSI corrected depth, not the raw $C 13 ft
    drv.handle_bytes(nmea.build_osi(mode="A", **{**base, "lat": 0.0, "lon": 0.0}), wall=0.05)  # no nav solution
    assert _offline_state(drv).x == pytest.approx(s.x) and drv.link_status.extra["no_origin_positions"] == 1
    drv.handle_bytes(nmea.build_osi(mode="A", srp_active=True, **base), wall=0.1)
    s = _offline_state(drv)
    assert "frontseat_safety_return" in s.faults and not s.accepts_commands
    # the Iver3 layout: battery % at field 16, the flag at 17 ("1,0": 1 % left, no safety return)
    goby_body = nmea.build_osi(mode="A", **base)[1:-5].decode()  # ends in ",0", field 16
    drv.handle_bytes(nmea.frame(goby_body[:-2] + ",1,0"), wall=0.15)
    assert "frontseat_safety_return" not in _offline_state(drv).faults and _offline_state(drv).accepts_commands
    drv.handle_bytes(nmea.frame(goby_body[:-2] + ",85,1"), wall=0.2)
    assert "frontseat_safety_return" in _offline_state(drv).faults and not _offline_state(drv).accepts_commands
    sent: list[bytes] = []
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    drv.link.write = lambda data: sent.append(data) or len(data)  # type: ignore[method-assign]
    drv._service(0.2, None)
    assert any(b"$OSD,G,C,S,P,,D,,*" in data for data in sent)  # D: the $DVL it parses


def test_negative_speed_and_headings_out_of_range_never_reach_the_state():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    good = dict(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0, true_heading_deg=90.0, depth_ft=10.0)
    drv.handle_bytes(nmea.build_osi(**good), wall=0.0)
    before = _offline_state(drv)
    for bad in ({"speed_kn": -1.0}, {"true_heading_deg": 400.0}, {"true_heading_deg": -90.0}):
        drv.handle_bytes(nmea.build_osi(**{**good, "mode": "P", "lat": 38.71, **bad}), wall=0.0)
    drv.handle_bytes(nmea.build_compass(400.0, 0.0, 0.0, 20.0, 10.0), wall=0.0)
    assert drv.link_status.garbled == 4 and drv.link_status.sentences_ok == 1
    assert _offline_state(drv) == before  # not the speed, heading, mode nor position of those sentences
    assert before.speed == pytest.approx(units.knots_to_mps(2.0)) and before.accepts_commands


class _InOrderFrontseat:
    """Answers what a driver sent, in order, as the notes say a frontseat does: ``$ACK,8`` for
    each ``$OSD``, ``$ACK,9`` for each ``$OMS`` (status 1 with ``error`` deeper than
    ``max_depth_m``). ``lose`` names ACKs to corrupt on the way back (type, n-th of that type,
    from 1)."""

    def __init__(self, drv: Iver2Vehicle, max_depth_m: float, lose: tuple[tuple[int, int], ...] = (),
                 error: int = 26, acks_osd: bool = True) -> None:
        self.drv, self.max_depth_m, self.lose, self.error = drv, max_depth_m, set(lose), error
        self.acks_osd = acks_osd
        self.sent: list[bytes] = []
        self.counts = {8: 0, 9: 0}
        drv.link.write = lambda data: self.sent.append(bytes(data)) or len(data)  # type: ignore[method-assign]

    def answer(self, wall: float = 0.0) -> None:
        out = b""
        for line in b"".join(self.sent).split(b"\r\n"):
            if line.startswith(b"$OSD,") and not self.acks_osd:
                continue
            if line.startswith(b"$OSD,"):
                kind, ack = 8, nmea.build_ack(8, 0, 0)
            elif line.startswith(b"$OMS,"):
                deep = units.feet_to_metres(nmea.parse_sentence(line).depth_ft) > self.max_depth_m
                kind, ack = 9, nmea.build_ack(9, 1, self.error) if deep else nmea.build_ack(9, 0, 0)
            else:
                continue
            self.counts[kind] += 1
            out += ack.replace(b"*", b"X*") if (kind, self.counts[kind]) in self.lose else ack
        self.sent.clear()
        self.drv.handle_bytes(out, wall=wall)


def _learn_depth_limit(lose: tuple[tuple[int, int], ...], polls: bool) -> Iver2Vehicle:
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    drv.handle_bytes(nmea.build_osi(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0), wall=0.0)
    fs = _InOrderFrontseat(drv, max_depth_m=5.0, lose=lose)
    for depth in (2.0, 8.0, 3.0, 8.0, 3.0, 8.0, 3.0, 8.0, 3.0, 8.0):
        if polls:
            drv._send_osd(0.0)  # the driver's poll, about once a second
        drv.command(DesiredCourse(0.0, depth, 1.0))
        fs.answer()
    return drv


@pytest.mark.parametrize("lose, polls", [(((9, 1),), False), (((9, 4),), False), (((9, 3),), True),
                                         (((8, 2),), True), (((8, 2), (9, 6)), True)],
                         ids=["first-oms-ack", "an-accept", "a-refusal", "an-osd-ack", "both"])
def test_a_lost_ack_does_not_shift_the_pairing_of_acks_with_oms_depths(lose, polls):
    reference, drv = _learn_depth_limit((), polls), _learn_depth_limit(lose, polls)
    # what the driver learned of the frontseat's limit is what it learns with no ACK lost
    assert reference._max_accepted_depth == pytest.approx(3.0, abs=0.05)
    assert reference.banned_depth == pytest.approx(8.0, abs=0.05)
    assert (drv._max_accepted_depth, drv.banned_depth) == (reference._max_accepted_depth, reference.banned_depth)
    assert drv.link_status.checksum_errors == len(lose)
    extra = drv.link_status.extra
    assert extra.get("oms_ack_lost", 0) == sum(k == 9 for k, _ in lose)
    assert extra.get("osd_ack_lost", 0) == sum(k == 8 for k, _ in lose)
    assert not drv._awaiting  # every command answered or known lost


@pytest.mark.parametrize("lose, acks_osd", [(((9, 3),), False), (((9, 4), (9, 7)), False), (((9, 4), (8, 5)), True)],
                         ids=["no-osd-acks", "two-lost-no-osd-acks", "oms-and-the-osd-ack-after-it"])
def test_acks_pair_with_their_oms_by_time_when_no_osd_ack_can_resynchronise_them(monkeypatch, lose, acks_osd):
    """A frontseat that never acks $OSD, or loses an $ACK,9 and the $ACK,8 after it: the ACK that
    comes 20 ms after an $OMS answers that $OMS, not one sent a second and a half before it."""
    import autonomy.vehicles.iver2 as iver2

    waiting_after: list[int] = []   # $OMS still awaiting their ACK after each round of answers

    def learn(lose: tuple[tuple[int, int], ...]) -> Iver2Vehicle:
        waiting_after.clear()
        clock = [100.0]
        monkeypatch.setattr(iver2, "wall_clock", lambda: clock[0])
        drv = Iver2Vehicle(_NullLink(), frame=FRAME)
        drv.handle_bytes(nmea.build_osi(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0), wall=clock[0])
        fs = _InOrderFrontseat(drv, max_depth_m=5.0, lose=lose, acks_osd=acks_osd)
        for depth in (2.0, *(8.0, 3.0) * 12):  # long enough for the probing to settle
            clock[0] += 1.7                     # a refresh each third of the 5 s $OMS timeout
            drv._send_osd(clock[0])             # the poll
            drv.command(DesiredCourse(0.0, depth, 1.0))
            fs.answer(wall=clock[0] + 0.02)     # the frontseat's answers, 20 ms later
            waiting_after.append(sum(entry[0] == 9 for entry in drv._awaiting))
        return drv

    reference, drv = learn(()), learn(lose)
    assert 5.0 < reference.banned_depth <= 8.05 and 2.9 <= reference._max_accepted_depth <= 5.0  # the 5 m limit, probed
    assert (drv._max_accepted_depth, drv.banned_depth) == (reference._max_accepted_depth, reference.banned_depth)
    lost_oms = sum(k == 9 for k, _ in lose)
    assert drv.link_status.extra.get("oms_ack_lost", 0) == lost_oms
    # an $OMS whose ACK was lost waits only until the next one's ACK comes, a round later
    assert sum(waiting_after) == lost_oms


def test_an_ack_with_an_error_that_refuses_nothing_is_neither_an_accept_nor_a_depth_refusal():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    drv.handle_bytes(nmea.build_osi(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0), wall=0.0)
    fs = _InOrderFrontseat(drv, max_depth_m=5.0, error=99)  # status 1, an error outside 20 and 26
    for depth in (8.0, 2.0, 8.0, 2.0, 8.0, 2.0, 8.0):
        drv.command(DesiredCourse(0.0, depth, 1.0))
        fs.answer()
    assert drv.link_status.extra["oms_sent"] == 7 and drv.link_status.rejected_commands == 4
    assert drv._max_accepted_depth == pytest.approx(2.0, abs=0.05)  # the accepts (status 0) count
    assert drv.banned_depth == math.inf and not drv._refusals  # 8 m was never refused for its depth
    assert drv._state(0.0, -1.0).faults[0] == "ack_error_99"


def test_bad_oms_values_refuse_no_depth(link):
    """$ACK,9,1,20 ("bad OMS values") names no field. A speed over the frontseat's limit (the
    emulator's 5 kn) once made the driver ban the depth and bisect it to the surface."""
    em, drv = link
    drv.wait_for_tick(1.0)
    messages: list[str] = []
    for _ in range(40):
        drv.command(DesiredCourse(0.0, 3.0, 3.0))             # 3 m/s is 5.8 kn
        s = drv.wait_for_tick(1.0)
        messages += s.messages
    assert em.stats["oms_refused"] >= 3 and em.stats["oms_too_deep"] == 0
    assert "ack_error_20" in s.faults and "depth_clamped" not in s.faults
    assert drv.banned_depth == math.inf and drv.depth_ceiling == math.inf
    assert sum("refused $OMS for its values (ACK error 20" in m for m in messages) == 1
    s = tick_until(drv, lambda s: s.depth > 2.5, max_ticks=400, course=DesiredCourse(0.0, 3.0, 1.3))
    assert "ack_error_20" not in s.faults and em._oms_course is not None and em._oms_course.depth == pytest.approx(3.0, abs=0.05)


def test_a_leak_the_frontseat_reports_is_the_frontseat_leak_fault():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    base = dict(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0)
    drv.handle_bytes(nmea.build_osi(**base) + nmea.build_opi(80, 464.0, 50.0, 15.8, 3.2, 540, leak="0"), wall=0.0)
    assert "frontseat_leak" not in _offline_state(drv).faults
    drv.handle_bytes(nmea.build_opi(80, 464.0, 50.0, 15.8, 3.2, 540, leak="1"), wall=0.0)
    assert "frontseat_leak" in _offline_state(drv).faults
    drv.handle_bytes(nmea.build_opi(80, 464.0, 50.0, 15.8, 3.2, 540, leak="0"), wall=0.0)
    drv.handle_bytes(nmea.build_osi(**{**base, "mode": "S", "error": "Sle"}), wall=0.0)  # its leak rule tripped
    assert {"frontseat_leak", "frontseat_error_Sle"} <= set(_offline_state(drv).faults)


# -- link faults ----------------------------------------------------------------------------------
def test_a_silent_frontseat_goes_stale_without_blocking_the_tick(link):
    em, drv = link
    drv.wait_for_tick(1.0)
    tick_until(drv, lambda s: s.time_s > 5.0)
    em.silent = True
    ages, times = [], []
    for _ in range(8):
        w = time.monotonic()
        s = drv.wait_for_tick(1.0)
        assert time.monotonic() - w < 1.0  # bounded wall wait, never stuck
        ages.append(s.state_age_s)
        times.append(s.time_s)
    assert all(b > a for a, b in zip(ages, ages[1:])) and all(b > a for a, b in zip(times, times[1:]))
    assert ages[-1] > 10.0 and "link_stale" in s.faults and not s.accepts_commands
    em.silent = False
    back = tick_until(drv, lambda s: s.state_age_s < 1.0, max_ticks=20)
    assert "link_stale" not in back.faults and back.accepts_commands


def test_bad_checksums_garbled_and_partial_lines_are_dropped_and_counted(link):
    em, drv = link
    good = drv.wait_for_tick(1.0)
    bogus = nmea.build_osi(mode="S", lat=38.71, lon=-76.53, speed_kn=0.0)
    bad_checksum = bogus[:-4] + (b"00" if not bogus[-4:-2] == b"00" else b"01") + b"\r\n"
    garbled = nmea.frame("OSI,8080808080,W,1,abc,def,2.5")
    em.inject(b"\x00\xff noise " + bad_checksum + garbled + b"$OSI,80808080,S,1,38.71" + b"$GPRMC,1200")
    s = tick_until(drv, lambda s: drv.link_status.checksum_errors >= 1 and drv.link_status.garbled >= 2,
                   max_ticks=20)
    assert s.accepts_commands  # the bogus "S" never took effect
    assert math.hypot(s.x - good.x, s.y - good.y) < 5.0  # nor did the bogus position (~1 km away)
    assert drv.link_status.extra["noise_bytes"] >= 7
    assert s.state_age_s < 2.0


def test_a_flood_of_garbage_does_not_stall_the_tick():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    stop = threading.Event()

    def flood():
        conn, _ = server.accept()
        rng = random.Random(5)
        chunk = rng.randbytes(65536)
        with conn:
            while not stop.is_set():
                try:
                    conn.sendall(chunk)
                except OSError:
                    return

    th = threading.Thread(target=flood, daemon=True)
    th.start()
    link = TcpByteLink.connect("test", "127.0.0.1", server.getsockname()[1])
    drv = Iver2Vehicle(link, frame=FRAME, first_data_wall_s=0.5)
    try:
        w = time.monotonic()
        first = drv.wait_for_tick(1.0)
        assert time.monotonic() - w < 1.0
        w = time.monotonic()
        for _ in range(4):
            s = drv.wait_for_tick(0.25)
        assert time.monotonic() - w < 3.0  # each tick gives up after its wall limit
        noise, garbled = drv.link_status.extra["noise_bytes"], drv.link_status.garbled
        print(f"garbage flood: {noise / 1e6:.0f} MB of noise and {garbled} garbled lines "
              f"absorbed in {time.monotonic() - w:.1f} s of ticks")
        assert noise > 1_000_000 and garbled > 0 and math.isnan(s.x) and s.state_age_s == math.inf
        assert first.time_s < s.time_s
    finally:
        stop.set()
        drv.close()
        server.close()


class _NullLink:
    def fileno(self) -> int:
        raise OSError("offline")

    def read_available(self) -> bytes:
        return b""

    def write(self, data: bytes) -> int:
        return len(data)

    def reopen(self) -> bool:
        return False

    def close(self) -> None:
        pass


def _frontseat_stream(n: int = 5) -> bytes:
    out = b""
    for i in range(n):
        out += nmea.build_ack(8, 0, 0)
        out += nmea.build_gprmc(1559743200.0 + i, lat=38.7, lon=-76.54, valid=True)
        out += nmea.build_compass(100.0 + i, 0.0, 0.0, 20.0, 3.0 + i)
        out += nmea.build_osi(mode="A", lat=38.701 + i * 1e-4, lon=-76.539, speed_kn=2.5, true_heading_deg=111.0 + i,
                              depth_ft=3.0 + i, declination_deg=-11.0)
        out += nmea.build_opi(90, 520.0, 60.0, 16.0, 3.7, 500)
        out += nmea.build_sensor_value("PLUME", 7.5 + i)
    return out


def _offline_state(drv: Iver2Vehicle):
    return drv._state(drv.clock.now(0.0), -math.inf)


def test_byte_by_byte_delivery_gives_the_same_state_as_whole_sentences():
    stream = _frontseat_stream()
    a, b = Iver2Vehicle(_NullLink(), frame=FRAME), Iver2Vehicle(_NullLink(), frame=FRAME)
    a.handle_bytes(stream, wall=0.0)
    for i in range(len(stream)):
        b.handle_bytes(stream[i:i + 1], wall=0.0)
    sa, sb = _offline_state(a), _offline_state(b)
    assert sa == sb
    assert a.link_status.sentences_ok == 30 and a.link_status.checksum_errors == 0
    assert math.degrees(sa.heading) == pytest.approx(115.0) and sa.depth == pytest.approx(7.0 * 0.3048)
    assert sa.speed == pytest.approx(2.5 * 0.514444, abs=1e-5) and sa.reading == 11.5
    x, y = FRAME.to_local(38.7014, -76.539)
    assert (sa.x, sa.y) == pytest.approx((float(x), float(y)))
    assert sa.battery_wh == 520.0 and sa.battery_capacity_wh == pytest.approx(577.78, abs=0.01)


def test_cr_only_endings_and_blanks_after_the_checksum_read_as_crlf():
    stream = _frontseat_stream()
    # the same sentences ended by CR alone, every other one with blanks after its checksum
    odd = b"".join(line + (b"  \r" if k % 2 else b"\r") for k, line in enumerate(stream.split(b"\r\n")[:-1]))
    a, b = Iver2Vehicle(_NullLink(), frame=FRAME), Iver2Vehicle(_NullLink(), frame=FRAME)
    a.handle_bytes(stream, wall=0.0)
    for i in range(0, len(odd), 7):
        b.handle_bytes(odd[i:i + 7], wall=0.0)
    assert b.link_status.sentences_ok == a.link_status.sentences_ok == 30
    assert b.link_status.checksum_errors == b.link_status.garbled == 0
    assert _offline_state(a) == _offline_state(b)


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=400), st.lists(st.tuples(st.integers(0, 5000), st.integers(0, 255)), max_size=30),
       st.integers(1, 64))
def test_random_and_mutated_streams_never_raise_out_of_the_driver(junk, edits, chunk):
    stream = bytearray(_frontseat_stream(3))
    for pos, byte in edits:
        stream[pos % len(stream)] = byte
    data = junk + bytes(stream) + junk
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    for i in range(0, len(data), chunk):
        drv.handle_bytes(data[i:i + chunk], wall=i * 1e-4)
    s = _offline_state(drv)
    assert math.isnan(s.x) or math.isfinite(s.x)
    assert s.time_s >= 0.0


def test_vehicle_clock_measures_the_time_warp_and_never_runs_backwards():
    clock = VehicleClock()
    outs = [clock.observe(1000.0 + 50.0 * i, wall=0.01 * i) for i in range(50)]
    assert clock.rate == pytest.approx(5000.0, rel=1e-6) and outs[0] == 0.0
    assert clock.now(0.495) == pytest.approx(2475.0)


def test_whole_second_stamps_read_once_a_second_measure_the_rate_within_a_few_per_cent():
    # a frontseat's $GPRMC in whole seconds, cached and read at each $OSD poll (1 Hz, any phase)
    for seed in range(10):
        rng = random.Random(seed)
        clock = VehicleClock()
        phase = rng.random()
        rates = []
        for k in range(120):
            wall = k + phase + rng.uniform(0.0, 0.15)
            clock.observe(1000.0 + math.floor(wall), wall)
            if k >= 40:
                rates.append(clock.rate)
        assert max(abs(r - 1.0) for r in rates) < 0.05, seed


def test_only_a_real_reboot_rebases_the_vehicle_clock():
    clock = VehicleClock()
    for i in range(20):
        clock.observe(1000.0 + i, wall=float(i))
    # the vehicle reboots at wall 20: its stamps start again at 3 s and keep counting
    outs = [clock.observe(3.0 + k, wall=20.0 + k) for k in range(10)]
    assert clock.reboots == 1 and all(b > a for a, b in itertools.pairwise(outs))
    assert outs[-1] == pytest.approx(19.0 + 10.0, abs=0.5)  # mission time carried straight on
    assert clock.rate == pytest.approx(1.0, abs=0.01)


def test_a_stamp_leaping_ahead_moves_nothing_unless_the_vehicle_keeps_counting_from_it():
    clock = VehicleClock()
    for i in range(20):
        clock.observe(1000.0 + i, wall=float(i))
    # one corrupt stamp with a valid checksum, ten years on, then the stream goes on as before
    assert clock.observe(1000.0 + 20.0 + 3.15e8, wall=20.0) == pytest.approx(20.0, abs=0.5)
    outs = [clock.observe(1021.0 + k, wall=21.0 + k) for k in range(5)]
    assert clock.jumped_stamps == 1 and clock.jumps == 0
    assert outs[-1] == pytest.approx(25.0, abs=0.5)
    # time passing while the link was silent is not a leap: 200 s of wall, 200 s of stamps
    assert clock.observe(1225.0, wall=225.0) == pytest.approx(225.0, abs=0.5) and clock.jumped_stamps == 1
    # the vehicle's clock really is set forward by an hour and keeps counting: mission time goes on
    outs = [clock.observe(1225.0 + 3600.0 + k, wall=226.0 + k) for k in range(8)]
    assert clock.jumps == 1 and all(b >= a for a, b in itertools.pairwise(outs))
    assert outs[-1] == pytest.approx(233.0, abs=1.5)


def test_a_gprmc_dated_years_ahead_is_counted_and_ignored():
    drv = Iver2Vehicle(_NullLink(), frame=FRAME)
    t0 = 1_560_000_000.0
    for k in range(10):
        drv.handle_bytes(nmea.build_gprmc(t0 + k, lat=None, lon=None, valid=False), wall=float(k))
    drv.handle_bytes(nmea.build_gprmc(t0 + 10.0 + 3.15e8, lat=38.7, lon=-76.5, valid=True), wall=10.0)
    drv.handle_bytes(nmea.build_gprmc(t0 + 11.0, lat=None, lon=None, valid=False), wall=11.0)
    assert drv.link_status.extra["clock_leaps"] == 1
    assert drv.clock.now(11.0) == pytest.approx(11.0, abs=0.5)
    assert not drv._gps_valid  # the corrupt sentence's fix was not taken either


def test_duplicated_and_late_stamps_never_move_the_mission_clock():
    rng = random.Random(5)
    clock = VehicleClock()
    arrivals = []  # (wall, stamp): 2 frames a second for 150 s, 30 % late by up to 20 s, 20 % twice
    for k in range(300):
        stamp = 50.0 + 0.5 * k
        for _ in range(2 if rng.random() < 0.2 else 1):
            delay = rng.uniform(0.0, 20.0) if rng.random() < 0.3 else rng.uniform(0.0, 0.05)
            arrivals.append((stamp - 50.0 + delay, stamp))
    arrivals.sort()
    newest = -math.inf
    for wall, stamp in arrivals:
        t = clock.observe(stamp, wall)
        newest = max(newest, stamp)
        # mission time follows the newest stamp (plus the time since it came), never a late one;
        # once the stream ends only late frames arrive and the clock runs on at its measured rate
        assert newest - 50.0 - 0.01 <= t <= wall + (1.0 if wall < 149.0 else 5.0)
    assert clock.reboots == 0 and clock.late_stamps > 80
    assert clock.rate == pytest.approx(1.0, abs=0.05)


# -- the serial path, sensors, bad input ------------------------------------------------------------
def test_the_serial_path_over_a_pseudo_terminal():
    em = emulator("pty")
    drv = open_vehicle(em.url, frame=FRAME, plume=None, sensor="vehicle")
    try:
        assert em.url.startswith("iver2+serial:///dev/")
        s = drv.wait_for_tick(1.0)
        assert math.hypot(s.x - START[0], s.y - START[1]) < 1.0 and s.accepts_commands
        drv.command(DesiredCourse(math.radians(45.0), 1.5, 1.0))
        s = tick_until(drv, lambda s: s.depth > 1.0 and em.mode == "A", max_ticks=100)
        assert drv.link_status.checksum_errors == 0 and drv.link_status.sentences_ok > 20
    finally:
        drv.close()
        em.stop()


PLUME = AnalyticPlume([Blob(x=760.0, y=320.0, depth=1.0, peak=50.0, sigma_xy=80.0, sigma_z=2.0)])


def test_model_sensor_samples_the_plume_at_the_navigated_state():
    em = emulator()  # the frontseat carries no plume
    drv = open_vehicle(em.url, frame=FRAME, plume=PLUME, sensor="model")
    try:
        assert isinstance(drv, ModelSensor)
        s = drv.wait_for_tick(1.0)
        for _ in range(5):
            s = drv.wait_for_tick(1.0)
            assert s.reading == pytest.approx(float(PLUME.sample(s.time_s, s.x, s.y, s.depth)))
        assert s.reading > 1.0 and drv.link_status.sentences_ok > 0  # attributes pass through
        em.silent = True
        stale = tick_until(drv, lambda s: s.state_age_s > 5.0, max_ticks=20)
        assert math.isnan(stale.reading)
    finally:
        drv.close()
        em.stop()


def test_vehicle_sensor_takes_the_value_the_frontseat_reports():
    em = emulator(plume=PLUME)
    drv = open_vehicle(em.url + "?sensor_name=PLUME", frame=FRAME, plume=None, sensor="vehicle")
    try:
        drv.wait_for_tick(1.0)
        s = drv.wait_for_tick(1.0)
        assert s.reading > 1.0
        b = em.vehicle.body
        assert s.reading == pytest.approx(float(PLUME.sample(em.time_s, b.x, b.y, b.depth)), rel=0.2)
    finally:
        drv.close()
        em.stop()
    bare = emulator()
    drv = open_vehicle(bare.url, frame=FRAME, plume=None, sensor="vehicle")
    try:
        assert math.isnan(drv.wait_for_tick(1.0).reading)
    finally:
        drv.close()
        bare.stop()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("url, words", [
    ("iver2+tcp://127.0.0.1:{free}", ["cannot connect", "127.0.0.1"]),
    ("iver2+udp://127.0.0.1:10030", ["unknown scheme", "iver2+udp"]),
    ("tcp://127.0.0.1:10030", ["unknown scheme"]),
    ("iver2+serial:///dev/ttyNOPE0?baud=19200", ["does not exist", "/dev/ttyNOPE0"]),
    ("iver2+tcp://127.0.0.1", ["HOST:PORT"]),
    ("iver2+tcp://127.0.0.1:99999", ["HOST:PORT"]),
    ("iver2+tcp://127.0.0.1:10030?bogus=1", ["unknown option", "bogus"]),
    ("iver2+serial:///dev/null?baud=fast", ["baud", "int"]),
])
def test_bad_vehicle_urls_are_one_clear_user_error(url, words):
    url = url.format(free=_free_port())
    with pytest.raises(UserError) as err:
        open_vehicle(url, frame=FRAME, plume=None, sensor="vehicle")
    text = str(err.value)
    assert url in text and all(w in text for w in words), text
    assert err.value.exit_status == 2


def test_model_sensor_without_a_plume_and_unknown_sensor_are_user_errors():
    with pytest.raises(UserError, match="plume"):
        open_vehicle("iver2+tcp://127.0.0.1:10030", frame=FRAME, plume=None, sensor="model")
    with pytest.raises(UserError, match="sensor"):
        open_vehicle("iver2+tcp://127.0.0.1:10030", frame=FRAME, plume=PLUME, sensor="sonar")


def test_the_command_line_exits_2_for_an_unreachable_frontseat(capsys):
    from autonomy.cli import main

    url = f"iver2+tcp://127.0.0.1:{_free_port()}"
    assert main(["run", "--vehicle", url]) == 2
    err = capsys.readouterr().err
    assert url in err and err.count("\n") == 1


def test_a_second_backseat_replaces_the_first_and_the_emulator_says_so():
    said: list[str] = []
    em = emulator(say=said.append)
    first = socket.create_connection(("127.0.0.1", em.port))
    try:
        wait_wall(lambda: em.stats["clients"] == 1, 2.0)
        second = socket.create_connection(("127.0.0.1", em.port))
        wait_wall(lambda: em.stats["clients"] == 2, 2.0)
        assert em.stats["backseats_replaced"] == 1
        assert any("the one before it is dropped" in t for t in said), said
        first.settimeout(2.0)
        assert first.recv(100) == b""                  # the first is closed
        second.close()
    finally:
        first.close()
        em.stop()


def test_frontseat_emulator_command_line_reports_a_busy_port(capsys):
    from sim.frontseat_iver2 import cli_main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        assert cli_main(["--port", str(busy.getsockname()[1]), "--duration", "0"]) == 2
    assert "cannot listen" in capsys.readouterr().err


# -- whole missions ----------------------------------------------------------------------------------
COMPACT_MISSION = """
[mission]
name = "compact link rehearsal"
origin = { lat = 38.70, lon = -76.54 }
region = [[0, 0], [450, 0], [450, 450], [0, 450]]
start = [220, 30]
recovery = [220, 10]
timeout_s = 5400
tick_s = 1.0
seed = 7

[search]
spiral_spacing = 100.0
spacing0 = 90.0
final_spacing = 30.0
plume_t = 10.0
min_sections = 2
sections_limit = 2
profile_bin = 0.66
profile_min_depth = 0.7
profile_max_depth = 5.6
speed = 1.3

[safety]
gps_period_s = 600
gps_max_surface_s = 120
max_depth = 6.8
battery_reserve_wh = 60

[vehicle]
drift_fraction = 0.01
random_walk_m_per_sqrt_s = 0.02
sensor_noise = 0.3

[plume]
kind = "analytic"
max_depth = 6.0
blobs = [{ x = 250, y = 260, depth = 3.4, peak = 95, sigma_xy = 110, sigma_z = 1.4 }]
"""


@pytest.fixture(scope="module")
def compact_mission(tmp_path_factory):
    pytest.importorskip("autonomy.mission")
    from autonomy.config import load_mission

    path = tmp_path_factory.mktemp("missions") / "compact.toml"
    path.write_text(COMPACT_MISSION)
    from sim.worlds import attach_world

    mission = load_mission(path)
    attach_world(mission)
    return mission


def fly_through_iver2(mission, transport: str, warp: float, during=None) -> tuple[dict, Iver2Frontseat]:
    """The whole mission: emulator (simulated hull, no plume on board) <- link -> tick loop."""
    from autonomy.mission import make_sim_vehicle, run_mission

    em = Iver2Frontseat(make_sim_vehicle(mission, None), frame=mission.frame, time_warp=warp,
                        transport=transport).start()
    sep = "&" if "?" in em.url else "?"
    # at K x the OMS timeout is K times shorter in wall time: give the tick loop some slack
    drv = open_vehicle(em.url + sep + "oms_timeout=20", frame=mission.frame, plume=mission.plume(),
                       sensor="model", stale_after_s=mission.safety.link_stale_s)
    watcher = None
    if during is not None:
        watcher = threading.Thread(target=during, args=(em,), daemon=True)
        watcher.start()
    try:
        summary = run_mission(mission, drv)
    finally:
        em.stop()
    if watcher is not None:
        watcher.join(timeout=1.0)
    return summary, em


@pytest.fixture(scope="module")
def in_process_summary(compact_mission):
    from autonomy.mission import run_mission

    return run_mission(compact_mission)


@pytest.mark.parametrize("transport", ["tcp", "pty"])
def test_a_whole_mission_through_the_iver2_link_localizes_the_source(compact_mission, in_process_summary, transport):
    summary, em = fly_through_iver2(compact_mission, transport, warp=400.0)
    ref = in_process_summary
    assert ref["outcome"] == "localized"
    assert summary["outcome"] == "localized", summary["events"][-5:]
    assert summary["final_survey_contains_vent"] is True
    assert summary["error_m"] <= 30.0
    assert summary["sim_time_s"] == pytest.approx(ref["sim_time_s"], rel=0.25)
    assert summary["surfacings"] >= 1 and em.stats["oms"] > 100


def test_the_link_goes_silent_mid_mission_and_the_tree_takes_its_safe_branch(compact_mission):
    def silence(em: Iver2Frontseat) -> None:
        wait_wall(lambda: em.time_s > 400.0, 30.0)
        em.silent = True
        wait_wall(lambda: em.time_s > 700.0, 30.0)
        em.silent = False

    summary, em = fly_through_iver2(compact_mission, "tcp", warp=400.0, during=silence)
    kinds = [e["kind"] for e in summary["events"]]
    assert "link_lost" in kinds and "link_restored" in kinds
    assert kinds.index("link_lost") < kinds.index("link_restored")
    lost = next(e for e in summary["events"] if e["kind"] == "link_lost")
    assert 400.0 <= lost["t"] <= 760.0
    # the backseat kept the vehicle under command (hold at the surface) through the outage
    assert summary["outcome"] == "localized"


def test_ctrl_c_to_a_run_on_the_iver2_link_sends_a_surfacing_oms_and_writes_the_summary(tmp_path):
    import json
    import signal
    import subprocess
    import sys

    mission = tmp_path / "compact.toml"
    mission.write_text(COMPACT_MISSION)
    em = Iver2Frontseat(SimVehicle(None, (220.0, 30.0), seed=3), frame=LocalFrame(38.70, -76.54), time_warp=20.0,
                        rules=FrontseatRules(park_time_s=600.0)).start()
    summary = tmp_path / "s.json"
    proc = subprocess.Popen([sys.executable, "-m", "autonomy.cli", "run", str(mission), "--vehicle",
                             em.url + "?oms_timeout=15", "--summary", str(summary), "--quiet"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        # under way, and the backseat heard: the emulator's clock runs on its own thread, so on a
        # loaded machine it can pass 60 s before the backseat has sent much
        wait_wall(lambda: em.mode == "A" and em.vehicle.body.depth > 0.5 and em.time_s > 60.0
                  and em.stats["osd"] + em.stats["oms"] > 10, 30.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
        assert proc.returncode == 130, err.decode()[-2000:]
        data = json.loads(summary.read_text())
        assert data["outcome"] == "aborted" and "Ctrl-C" in data["abort_reason"] and data["link"]["sent"] > 10
        assert em._oms_course is not None and em._oms_course.depth == 0.0 and em._oms_course.speed == 0.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        em.stop()
