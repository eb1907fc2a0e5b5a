"""The MAVLink driver against the ArduSub-style emulator, directly and through MAVProxy."""

from __future__ import annotations

import json
import math
import random
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import tick_until, wait_wall
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autonomy.errors import ControlYielded, UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import units
from autonomy.vehicles.base import DesiredCourse, link_counters
from autonomy.vehicles.clock import wall_clock as wall_now
from autonomy.vehicles.links import open_vehicle
from autonomy.vehicles.mavlink import (
    DEPTH_ONLY_MASK,
    MODE_ALT_HOLD,
    MODE_GUIDED,
    MODE_MANUAL,
    MODE_SURFACE,
    VELOCITY_YAW_MASK,
    MavlinkVehicle,
)
from sim.frontseat_mavlink import MavlinkSubEmulator, SubRules
from sim.plume import AnalyticPlume, Blob
from sim.vehicle import SimVehicle

FRAME = LocalFrame(38.70, -76.54)
START = (750.0, 300.0)
WARP = 50.0
KEY = bytes(range(32))


def emulator(warp: float = WARP, **kw) -> MavlinkSubEmulator:
    plume = kw.pop("plume", None)
    return MavlinkSubEmulator(SimVehicle(None, START, seed=4), frame=FRAME, time_warp=warp, plume=plume,
                              **kw).start()



@pytest.fixture
def link():
    em = emulator(rules=SubRules(max_depth_m=20.0))
    drv = open_vehicle(em.url + "?arm=1&battery_wh=580&connect_timeout=5", frame=FRAME, plume=None,
                       sensor="vehicle", say=lambda text: None)
    yield em, drv
    drv.close()
    em.stop()


def test_heartbeat_state_and_taking_control_when_allowed(link):
    em, drv = link
    # ?arm=1: the driver selected ALT_HOLD and armed, once each, before returning
    assert em.armed and em.mode == MODE_ALT_HOLD and drv.armed and drv.custom_mode == MODE_ALT_HOLD
    assert em.stats["commands"] == 2
    s = drv.wait_for_tick(1.0)
    assert math.hypot(s.x - START[0], s.y - START[1]) < 1.0 and s.depth == pytest.approx(0.0, abs=0.01)
    assert s.battery_capacity_wh == 580.0 and s.battery_wh == pytest.approx(580.0, abs=0.5)
    assert s.accepts_commands and s.faults == () and s.state_age_s < 1.0
    fixed = tick_until(drv, lambda s: s.gps_fix, max_ticks=40)
    assert fixed.gps_fix_age_s <= 1.5 and fixed.depth <= 0.5


def test_in_alt_hold_the_driver_moves_the_vehicle_with_pilot_inputs(link):
    em, drv = link
    first = drv.wait_for_tick(1.0)
    course = DesiredCourse(heading=math.radians(250.0), depth=3.0, speed=1.1)
    s = tick_until(drv, lambda s: s.time_s > first.time_s + 150.0, course=course)
    assert em.stats["manual_control"] > 50 and em.stats["speed_commands"] == 0
    x, _, z, _ = em.pilot
    assert x == pytest.approx(1000 * 1.1 / 2.0, abs=1) and z == 500
    assert math.degrees(s.heading) == pytest.approx(250.0, abs=3.0)
    assert s.depth == pytest.approx(3.0, abs=0.5) and s.speed == pytest.approx(1.1, abs=0.1)
    travelled = math.hypot(s.x - first.x, s.y - first.y)
    assert travelled > 100.0 and s.x < first.x  # it went west-south-west, as asked
    assert s.battery_wh < 580.0 and not s.gps_fix and s.accepts_commands


def test_the_emulator_is_ardusub_do_change_speed_gives_no_thrust_and_no_failsafe_invented(link):
    em, drv = link
    first = drv.wait_for_tick(1.0)
    drv._command_long(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5, -1)
    s = tick_until(drv, lambda s: mavlink2.MAV_CMD_DO_CHANGE_SPEED in drv._acks)
    assert drv._acks[mavlink2.MAV_CMD_DO_CHANGE_SPEED] == mavlink2.MAV_RESULT_ACCEPTED
    drv._command_long(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 0.0, -1)
    tick_until(drv, lambda s: drv._acks[mavlink2.MAV_CMD_DO_CHANGE_SPEED] != mavlink2.MAV_RESULT_ACCEPTED)
    assert drv._acks[mavlink2.MAV_CMD_DO_CHANGE_SPEED] == mavlink2.MAV_RESULT_DENIED  # speed 0 refused, as ArduSub does
    # no MANUAL_CONTROL, no targets for a minute: ALT_HOLD holds still, no invented SURFACE failsafe
    s = tick_until(drv, lambda s: s.time_s > first.time_s + 60.0)
    assert math.hypot(s.x - first.x, s.y - first.y) < 2.0 and em.mode == MODE_ALT_HOLD and em.armed


@pytest.mark.parametrize("fs_pilot_input", [2, 1])
def test_pilot_input_times_out_after_3_s_in_alt_hold(fs_pilot_input):
    """ArduSub's pilot-input failsafe (failsafe.cpp): FS_PILOT_TIMEOUT after the last
    MANUAL_CONTROL it warns "Lost manual control", goes neutral and, with FS_PILOT_INPUT 2 (the
    default), disarms; the heartbeat says CRITICAL while it lasts. No SURFACE is invented."""
    em = emulator(rules=SubRules(max_depth_m=20.0, fs_pilot_input=fs_pilot_input))
    drv = open_vehicle(em.url + "?arm=1&battery_wh=580&connect_timeout=5", frame=FRAME, plume=None,
                       sensor="vehicle", say=lambda text: None)
    try:
        drv.wait_for_tick(1.0)
        tick_until(drv, lambda s: s.speed > 1.0, course=DesiredCourse(math.radians(90.0), 0.0, 1.5))
        assert em.stats["pilot_failsafes"] == 0 and not em.pilot_failsafe  # the driver's inputs kept it quiet
    finally:
        drv.close()  # the backseat dies: no safe stop, nothing more sent
    try:
        last_input, speed_then = em._pilot_t, em.vehicle.body.speed
        wait_wall(lambda: em.time_s > last_input + 2.0, 3.0)
        assert em.vehicle.body.speed >= speed_then - 0.02 and em.armed  # the last input holds for FS_PILOT_TIMEOUT...
        wait_wall(lambda: em.pilot_failsafe, 3.0)
        fired, last_input = em.pilot_failsafe_at   # (the emulator's own times: a busy machine may look late)
        assert 3.0 <= fired - last_input < 3.6 and "Lost manual control" in em.statustext
        assert em.armed == (fs_pilot_input == 1)                      # ...then the failsafe: disarm by default
        wait_wall(lambda: em.vehicle.body.speed < 0.1, 3.0)
        # neutral or motors off, the hull coasts down (speed_tau 4 s: about 11 s from 1.5 m/s)
        assert 3.0 + 8.0 < em.time_s - last_input < 3.0 + 16.0
        assert em.mode == MODE_ALT_HOLD and em.stats["pilot_failsafes"] == 1
    finally:
        em.stop()


class BareGcs:
    """A ground station of a few lines on UDP: frames from system 255 to the emulator, and its
    answers (the emulator replies to the last sender) parsed."""

    def __init__(self, em: MavlinkSubEmulator, component: int = 190) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=component)
        self.mav.robust_parsing = True
        self.addr = ("127.0.0.1", em.port)
        self.heard: list = []

    def send(self, msg) -> None:
        self.sock.sendto(bytes(msg.pack(self.mav)), self.addr)

    def listen(self, wall_s: float) -> None:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            try:
                data = self.sock.recv(65536)
            except OSError:
                continue
            self.heard += [m for m in (self.mav.parse_buffer(data) or []) if m is not None]

    def acks(self, command: int) -> list[int]:
        return [m.result for m in self.heard if m.get_type() == "COMMAND_ACK" and m.command == command]

    def close(self) -> None:
        self.sock.close()


def test_mode_requests_are_answered_as_ardupilot_answers_them():
    # GCS_Common.cpp: only a base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED sets the custom mode,
    # otherwise DENIED; the SET_MODE message is answered by a COMMAND_ACK for "command" 11
    em = emulator()
    gcs = BareGcs(em)
    try:
        def ask(msg, command: int) -> int:
            gcs.heard.clear()
            gcs.send(msg)
            gcs.listen(0.3)
            assert len(gcs.acks(command)) == 1, gcs.heard
            return gcs.acks(command)[0]

        do_set_mode = mavlink2.MAV_CMD_DO_SET_MODE
        start_mode = em.mode
        assert ask(gcs.mav.command_long_encode(1, 1, do_set_mode, 0, 0, MODE_ALT_HOLD, 0, 0, 0, 0, 0),
                   do_set_mode) == mavlink2.MAV_RESULT_DENIED and em.mode == start_mode
        assert ask(gcs.mav.command_long_encode(1, 1, do_set_mode, 0, 1, MODE_ALT_HOLD, 0, 0, 0, 0, 0),
                   do_set_mode) == mavlink2.MAV_RESULT_ACCEPTED and em.mode == MODE_ALT_HOLD
        assert ask(gcs.mav.command_long_encode(1, 1, do_set_mode, 0, 1, 77, 0, 0, 0, 0, 0),
                   do_set_mode) == mavlink2.MAV_RESULT_FAILED and em.mode == MODE_ALT_HOLD  # no mode 77
        set_mode = mavlink2.MAVLINK_MSG_ID_SET_MODE
        assert ask(gcs.mav.set_mode_encode(1, 1, MODE_MANUAL), set_mode) == mavlink2.MAV_RESULT_ACCEPTED
        assert em.mode == MODE_MANUAL
        assert ask(gcs.mav.set_mode_encode(1, 0, MODE_ALT_HOLD), set_mode) == mavlink2.MAV_RESULT_DENIED
        assert em.mode == MODE_MANUAL
    finally:
        gcs.close()
        em.stop()


def test_manual_control_is_a_gcs_heartbeat_and_a_disarmed_vehicle_floats_up():
    em = emulator(rules=SubRules(max_depth_m=20.0))
    gcs = BareGcs(em)
    try:
        def fly_for(vehicle_s: float, x: int = 0) -> None:  # the pilot's input only, never a HEARTBEAT
            end = em.time_s + vehicle_s
            while em.time_s < end:
                gcs.send(gcs.mav.manual_control_encode(1, x, 0, 500, 0, 0))
                gcs.listen(0.005)

        fly_for(1.0)
        em.pilot_arm(MODE_ALT_HOLD)
        fly_for(1.0)  # armed: from now on a depth target holds
        gcs.send(gcs.mav.set_position_target_global_int_encode(
            0, 1, 1, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0xDFB, 0, 0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0))
        fly_for(30.0, x=500)  # down to 4 m
        assert em.armed and em.vehicle.body.depth > 3.5
        assert "GCS heartbeat lost" not in em.statustext  # ArduPilot counts MANUAL_CONTROL as one
        em.pilot_disarm()
        deep = em.vehicle.body.depth
        fly_for(10.0, x=500)  # the input goes on, but with the motors off nothing drives it
        assert 0.5 < deep - em.vehicle.body.depth < 1.5  # it rises (0.1 m/s)
    finally:
        gcs.close()
        em.stop()


def test_a_pause_after_arming_at_50x_keeps_the_pilot_input_flowing():
    # ArduSub's 3 s pilot-input timeout is 60 ms of wall time at 50x: building the tree and opening
    # the recorders after arming take longer, and the driver's thread must cover that pause from
    # the first moment, before it has measured how fast the vehicle's clock runs
    em = emulator(warp=50.0)  # the default rules: FS_PILOT_TIMEOUT 3 s, FS_PILOT_INPUT 2 (disarm)
    drv = open_vehicle(em.url + "?arm=1&connect_timeout=5", frame=FRAME, plume=None, sensor="vehicle",
                       say=lambda text: None)
    try:
        time.sleep(0.5)  # 25 s of vehicle time without a tick
        assert em.armed and em.stats["pilot_failsafes"] == 0
        s = drv.wait_for_tick(1.0)
        assert s.accepts_commands and s.faults == ()
    finally:
        drv.close()
        em.stop()


def test_a_vehicle_armed_with_the_joystick_off_is_cleared_not_an_emergency():
    """Booted with no pilot input, ArduSub's pilot-input failsafe has acted (disarmed: nothing to
    do) and holds the vehicle CRITICAL; the operator arms anyway. The backseat's neutral inputs
    clear it: that first CRITICAL heartbeat is no emergency, and the vehicle stays armed."""
    em = emulator(rules=SubRules(max_depth_m=20.0))
    try:
        wait_wall(lambda: em.pilot_failsafe, 3.0)
        em.pilot_arm(MODE_ALT_HOLD)
        wait_wall(lambda: em.armed, 3.0)
        drv = open_vehicle(em.url + "?connect_timeout=5", frame=FRAME, plume=None, sensor="vehicle",
                           say=lambda text: None)  # no ?arm: the operator armed
        try:
            faults: set[str] = set()
            first = drv.wait_for_tick(1.0)
            faults.update(first.faults)
            tick_until(drv, lambda s: faults.update(s.faults) or s.time_s > first.time_s + 30.0,
                       course=DesiredCourse(0.0, 1.0, 0.5))
            assert "vehicle_critical" not in faults and em.armed and not em.pilot_failsafe
            assert em.stats["pilot_failsafes"] == 1  # the one at boot, before the backseat
        finally:
            drv.close()
    finally:
        em.stop()


def test_a_critical_heartbeat_after_the_pilot_input_began_is_the_vehicles_emergency():
    """Only the failsafe the first inputs clear is forgiven: CRITICAL later (battery, EKF, GCS) is not."""
    vehicle = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    drv = MavlinkVehicle("mavlink+udpin://127.0.0.1:0", "udpin", "127.0.0.1", 0, frame=FRAME, say=lambda text: None)
    try:
        def heartbeat(status: int, boot_ms: int) -> None:
            drv.handle_bytes(bytes(vehicle.global_position_int_encode(boot_ms, 387000000, -765400000, 0, 0, 0, 0, 0,
                                                                      9000).pack(vehicle)), wall=boot_ms / 1000.0)
            drv.handle_bytes(bytes(vehicle.heartbeat_encode(
                mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | 1, MODE_ALT_HOLD, status).pack(vehicle)), wall=boot_ms / 1000.0)

        heartbeat(mavlink2.MAV_STATE_CRITICAL, 5000)
        assert "vehicle_critical" in drv._state(5.5, 5.0).faults   # no pilot input sent yet: it counts
        drv._note_pilot_input(5.2)                                  # the first neutral input goes out
        heartbeat(mavlink2.MAV_STATE_CRITICAL, 6000)                # sent before the vehicle heard it
        assert "vehicle_critical" not in drv._state(6.5, 6.0).faults
        heartbeat(mavlink2.MAV_STATE_ACTIVE, 7000)
        assert "vehicle_critical" not in drv._state(7.5, 7.0).faults
        heartbeat(mavlink2.MAV_STATE_CRITICAL, 20000)               # a failsafe of its own, much later
        assert "vehicle_critical" in drv._state(20.5, 20.0).faults
        heartbeat(mavlink2.MAV_STATE_EMERGENCY, 21000)
        assert "vehicle_critical" in drv._state(21.5, 21.0).faults
    finally:
        drv.close()


def test_guided_velocity_targets_fly_and_stop_3_s_after_they_stop_coming():
    em = emulator()
    drv = open_vehicle(em.url + "?arm=1&control=guided", frame=FRAME, plume=None, sensor="vehicle",
                       say=lambda text: None)
    try:
        assert em.mode == MODE_GUIDED and em.armed
        first = drv.wait_for_tick(1.0)
        s = tick_until(drv, lambda s: s.time_s > first.time_s + 60.0,
                       course=DesiredCourse(math.radians(0.0), 2.0, 1.0))
        assert s.y - first.y > 35.0 and abs(s.x - first.x) < 10.0 and s.depth == pytest.approx(2.0, abs=0.6)
        assert em.stats["targets"] > 50
        # GUIDED reads the pilot's yaw input too, and the pilot-input failsafe acts in every mode:
        # the driver's pilot input is neutral, about once a second
        assert em.stats["manual_control"] >= 40 and em.pilot == (0.0, 0.0, 500.0, 0.0)
        assert em.stats["pilot_failsafes"] == 0 and s.faults == ()
        drv.close()
        last_target, speed_then = em._velocity_t, em.vehicle.body.speed
        # (the last neutral pilot input may be up to 1 s older, and its failsafe acts 3 s after it)
        wait_wall(lambda: em.time_s > last_target + 1.5, 3.0)
        assert em.vehicle.body.speed >= speed_then - 0.02  # the velocity target holds for 3 s...
        wait_wall(lambda: em.vehicle.body.speed < 0.1, 3.0)
        assert 3.0 + 6.0 < em.time_s - last_target < 3.0 + 16.0  # ...then the vehicle stops
        assert em.mode == MODE_GUIDED and not em.armed  # and the pilot-input failsafe disarmed it
    finally:
        drv.close()
        em.stop()


def test_the_emulator_takes_position_targets_as_ardusubs_handlers_do():
    """GCS_MAVLink_Sub.cpp: GLOBAL_INT in ALT_HOLD sets the depth whenever z is used, whatever
    else it holds; LOCAL_NED only in GUIDED; in GUIDED a group counts only with the acceleration
    ignored; an unknown frame drops the message. A driver leaning on looser rules fails here."""
    em = MavlinkSubEmulator(SimVehicle(None, START, seed=4), frame=FRAME)
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=191)
    try:
        def send(msg) -> None:
            em._handle(gcs.decode(bytearray(msg.pack(gcs))))

        def global_int(mask: int, alt: float, frame: int = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return gcs.set_position_target_global_int_encode(0, 1, 1, frame, mask, 387000000, -765400000, alt,
                                                             0, 0, 0, 0, 0, 0, 0, 0)

        def local_ned(mask: int, z: float = 0.0, vx: float = 0.0):
            return gcs.set_position_target_local_ned_encode(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask, 0, 0, z,
                                                            vx, 0, 0, 0, 0, 0, 0, 0)

        em.mode, em.armed, em._depth_target = MODE_ALT_HOLD, True, 0.0
        send(local_ned(DEPTH_ONLY_MASK, z=7.0))
        assert em._depth_target == 0.0                      # LOCAL_NED: GUIDED only
        send(global_int(0xDFE, -4.0))
        assert em._depth_target == 0.0                      # 0xdfe sets Z_IGNORE
        send(global_int(0b1101_1111_1000, -4.0))
        assert em._depth_target == 4.0                      # x, y and z given: z still sets the depth
        send(global_int(DEPTH_ONLY_MASK, -5.0, frame=mavlink2.MAV_FRAME_BODY_FRD))
        assert em._depth_target == 4.0 and em.stats["unknown_frame"] == 1
        send(global_int(DEPTH_ONLY_MASK, -5.0))
        assert em._depth_target == 5.0
        em.mode = MODE_GUIDED
        with_accel = VELOCITY_YAW_MASK & ~(mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE  # (one bit set ignores
                                           | mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE  # the group, as for
                                           | mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE)  # position)
        send(local_ned(with_accel, vx=1.0))
        assert em._velocity is None                         # an acceleration given: dropped
        send(local_ned(VELOCITY_YAW_MASK, vx=1.0))
        assert em._velocity == (1.0, 0.0, 0.0)
    finally:
        em.sock.close()


def test_guided_is_refused_without_a_position_source_with_the_autopilots_reason():
    em = emulator(position_source=False)
    try:
        with pytest.raises(UserError, match="selecting GUIDED refused.*GUIDED needs position"):
            open_vehicle(em.url + "?arm=1&control=guided", frame=FRAME, plume=None, sensor="vehicle",
                         say=lambda text: None)
        assert not em.armed and em.mode == MODE_MANUAL
    finally:
        em.stop()


def test_refused_arming_ends_the_run_with_the_autopilots_reason_after_one_try():
    em = emulator(prearm_failure="Compass not calibrated")
    try:
        with pytest.raises(UserError, match="arming refused by the autopilot.*PreArm: Compass not calibrated"):
            open_vehicle(em.url + "?arm=1", frame=FRAME, plume=None, sensor="vehicle", say=lambda text: None)
        time.sleep(0.3)
        assert em.stats["arm_refused"] == 1 and em.stats["commands"] == 2 and not em.armed
    finally:
        em.stop()


def test_without_arm_the_backseat_waits_for_the_operator_and_commands_nothing():
    em = emulator()
    said: list[str] = []
    result: dict = {}

    def connect() -> None:
        result["drv"] = open_vehicle(em.url, frame=FRAME, plume=None, sensor="vehicle", say=said.append)

    thread = threading.Thread(target=connect)
    thread.start()
    try:
        wait_wall(lambda: any("waiting for the operator to arm" in t for t in said), 5.0)
        time.sleep(0.5)
        assert thread.is_alive() and em.stats["commands"] == 0 and not em.armed and em.mode == MODE_MANUAL
        em.pilot_arm(MODE_ALT_HOLD)  # the operator arms in ALT_HOLD
        thread.join(5.0)
        drv = result["drv"]
        assert drv.wait_for_tick(1.0).accepts_commands and em.stats["commands"] == 0
        assert any("backseat steers now" in t for t in said)
        drv.close()
    finally:
        thread.join(5.0)
        em.stop()


@pytest.mark.parametrize("takeover", ["mode", "disarm"])
def test_a_pilot_takeover_ends_autonomy_control_with_no_fight(link, takeover):
    em, drv = link
    course = DesiredCourse(math.radians(90.0), 2.0, 1.2)
    tick_until(drv, lambda s: s.speed > 1.0, course=course)
    if takeover == "mode":
        em.pilot_set_mode(MODE_MANUAL)
    else:
        em.pilot_disarm()
    with pytest.raises(ControlYielded, match="pilot took control"):
        tick_until(drv, lambda s: False, course=course, max_ticks=50)
    time.sleep(0.5)  # what was sent before the takeover was seen may still be in flight
    commands, manual = em.stats["commands"], em.stats["manual_control"]
    for _ in range(3):  # the run is over; whatever the caller does, nothing is re-commanded
        drv.command(course)
        drv.safe_stop("after takeover")
    time.sleep(0.5)
    assert em.stats["commands"] == commands and em.stats["manual_control"] == manual
    assert (em.mode == MODE_MANUAL) if takeover == "mode" else (not em.armed)


def test_time_follows_time_boot_ms():
    warp = 25.0
    em = emulator(warp=warp)
    drv = open_vehicle(em.url + "?arm=1", frame=FRAME, plume=None, sensor="vehicle", say=lambda text: None)
    try:
        first = drv.wait_for_tick(1.0)
        t0, wall0 = em.time_s, time.monotonic()
        times = [first.time_s] + [drv.wait_for_tick(1.0).time_s for _ in range(30)]
        wall = time.monotonic() - wall0
    finally:
        drv.close()
        em.stop()
    steps = sorted(b - a for a, b in zip(times, times[1:]))
    assert steps[0] >= 0.9 and steps[len(steps) // 2] == pytest.approx(1.0, abs=0.3)
    assert (times[-1] - times[0]) / wall > warp / 4
    assert abs((em.time_s - t0) - (times[-1] - times[0])) < 3.0


def test_heartbeat_loss_is_a_link_fault_and_the_tick_does_not_block(link):
    em, drv = link
    tick_until(drv, lambda s: s.accepts_commands and s.time_s > 10.0, max_ticks=30)
    em.silent = True
    ages = []
    for _ in range(6):
        w = time.monotonic()
        s = drv.wait_for_tick(1.0)
        assert time.monotonic() - w < 1.0
        ages.append(s.state_age_s)
    assert all(b > a for a, b in zip(ages, ages[1:]))
    assert "heartbeat_lost" in s.faults and "link_stale" in s.faults and not s.accepts_commands
    em.silent = False
    back = tick_until(drv, lambda s: s.state_age_s < 1.0 and s.accepts_commands, max_ticks=20)
    assert back.faults == ()


def test_safe_stop_selects_surface_and_keeps_the_pilot_input_alive_until_the_surface(link):
    em, drv = link
    said: list[str] = []
    drv.say = said.append
    tick_until(drv, lambda s: s.depth > 2.0, course=DesiredCourse(0.0, 3.0, 1.0))
    failsafes = em.stats["pilot_failsafes"]
    drv.safe_stop("test")
    # it returns once the vehicle is up: the pilot-input failsafe (3 s, which disarms) never
    # acted on the way, so the vehicle was not left disarmed part-way up
    assert em.mode == MODE_SURFACE and em.armed and drv.yielded is None  # our own mode change
    assert em.vehicle.body.depth < 0.8 and em.stats["pilot_failsafes"] == failsafes
    assert any("at the surface after" in m for m in said), said


def test_a_safe_stop_on_a_silent_link_does_not_wait_for_a_surface_it_cannot_see(link):
    em, drv = link
    said: list[str] = []
    drv.say = said.append
    tick_until(drv, lambda s: s.depth > 2.0, course=DesiredCourse(0.0, 3.0, 1.0))
    em.silent = True                              # the vehicle stops being heard
    time.sleep(0.2)                               # 10 s of vehicle time at 50x: past the 3 s heartbeat
    w = time.monotonic()
    drv.safe_stop("test")
    assert time.monotonic() - w < 2.0 and any("the vehicle is not heard" in m for m in said), said


def test_without_arm_the_safe_stop_rises_in_the_operators_mode_with_its_input_kept_alive():
    em = emulator(rules=SubRules(max_depth_m=20.0, fs_pilot_input=2))   # the failsafe disarms
    em.pilot_arm_when_heard(MODE_ALT_HOLD)                               # the operator arms
    said: list[str] = []
    drv = open_vehicle(em.url + "?battery_wh=580&connect_timeout=5", frame=FRAME, plume=None,
                       sensor="vehicle", say=said.append)
    try:
        tick_until(drv, lambda s: s.depth > 2.0, course=DesiredCourse(0.0, 3.0, 1.0), max_ticks=200)
        drv.safe_stop("test")
        assert em.mode == MODE_ALT_HOLD and em.armed and em.stats["pilot_failsafes"] == 0
        assert em.vehicle.body.depth < 0.8 and any("at the surface after" in m for m in said), said
    finally:
        drv.close()
        em.stop()


def test_after_the_vehicle_stalls_its_fresh_frames_count_and_the_pilot_input_keeps_flowing():
    """A stalled vehicle (here the emulator, whose simulated time pauses with it) comes back with
    stamps behind the driver's clock, which never goes back: by that clock alone fresh frames
    looked old and the send budget, refilled on it, ran dry, so the pilot-input failsafe disarmed."""
    # a 20 s pilot timeout (400 ms of wall time at 50x): slack for a busy machine, far short of
    # the two seconds of wall time the starved budget sent nothing
    em = emulator(rules=SubRules(max_depth_m=20.0, pilot_timeout_s=20.0))
    drv = open_vehicle(em.url + "?arm=1&battery_wh=580&connect_timeout=5", frame=FRAME, plume=None,
                       sensor="vehicle", say=lambda text: None)
    try:
        _fly_through_a_stall(em, drv)
    finally:
        drv.close()
        em.stop()


def _fly_through_a_stall(em, drv) -> None:
    tick_until(drv, lambda s: s.depth > 1.0, course=DesiredCourse(0.0, 2.0, 1.0))
    failsafes = em.stats["pilot_failsafes"]
    real_io, stall = em._io, threading.Event()

    def io(wait: float) -> None:
        if stall.is_set():
            stall.clear()
            time.sleep(2.0)           # 100 s of vehicle time at 50x, frozen
        real_io(wait)

    em._io = io
    stall.set()
    wall0 = time.monotonic()
    tick_until(drv, lambda s: time.monotonic() - wall0 > 1.0, course=DesiredCourse(0.0, 2.0, 1.0))
    assert "heartbeat_lost" in drv.wait_for_tick(1.0).faults          # the stall is seen
    wait_wall(lambda: not stall.is_set() and time.monotonic() - wall0 > 2.2, 5.0)
    back = tick_until(drv, lambda s: not s.faults, max_ticks=40, course=DesiredCourse(0.0, 2.0, 1.0))
    for _ in range(20):                                               # the clock is still held
        s = drv.wait_for_tick(1.0)
        drv.command(DesiredCourse(0.0, 2.0, 1.0))
        assert not s.faults and s.accepts_commands, s.faults
    assert back.state_age_s < 1.0
    assert em.armed and em.stats["pilot_failsafes"] == failsafes and drv.yielded is None


def test_only_the_configured_ids_are_obeyed(link):
    em, drv = link
    first = drv.wait_for_tick(1.0)
    # an impostor (system 7) claims the vehicle is 5 km away and disarmed
    impostor = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    lat, lon = FRAME.to_geodetic(5000.0, 5000.0)
    fake_pos = impostor.global_position_int_encode(10**9, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                                   0, 0, 0, 0, 0, 0).pack(impostor)
    fake_hb = impostor.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 19, 0).pack(impostor)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for _ in range(5):
        sock.sendto(fake_pos + fake_hb, ("127.0.0.1", drv.local_port))
    sock.close()
    s = tick_until(drv, lambda s: link_counters(drv)["foreign"] >= 5, max_ticks=20)
    assert math.hypot(s.x - first.x, s.y - first.y) < 100.0 and s.time_s < 10**6 and drv.yielded is None
    # a driver configured for another vehicle hears no heartbeat: one clear error
    with pytest.raises(UserError, match="no heartbeat from MAVLink system 2"):
        open_vehicle(em.url + "?connect_timeout=0.5", frame=FRAME, plume=None, sensor="vehicle", system_id=2)


def test_a_spoofed_sender_with_the_vehicles_ids_is_counted_never_believed_never_answered():
    drv = MavlinkVehicle("mavlink+udpin://127.0.0.1:0", "udpin", "127.0.0.1", 0, frame=FRAME, arm=True,
                         battery_capacity_wh=580.0, say=lambda text: None)
    em = emulator(listen=False, port=drv.local_port)  # the vehicle sends to the backseat's udpin port
    try:
        assert drv.wait_connected(5.0)
        drv.take_control()
        first = drv.wait_for_tick(1.0)
        spoof = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)  # the vehicle's own ids
        lat, lon = FRAME.to_geodetic(5000.0, 5000.0)
        frames = b"".join(bytes(m.pack(spoof)) for m in (
            spoof.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 19, 0),
            spoof.global_position_int_encode(10**9, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                             -20000, -20000, 0, 0, 0, 0),
            spoof.sys_status_encode(0, 0, 0, 0, 12000, 0, 0, 0, 0, 0, 0, 0, 0)))
        spoofer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        spoofer.bind(("127.0.0.1", 0))
        spoofer.settimeout(0.05)
        heard = 0
        try:
            for _ in range(20):
                spoofer.sendto(frames, ("127.0.0.1", drv.local_port))
                s = drv.wait_for_tick(1.0)
                drv.command(DesiredCourse(0.0, 1.0, 1.0))
                try:
                    heard += len(spoofer.recv(65536))
                except OSError:
                    pass
        finally:
            spoofer.close()
        assert drv.link_status.extra["foreign_address"] >= 15 and heard == 0  # never replied to
        assert drv.yielded is None and s.accepts_commands and s.depth < 2.0  # not "disarmed at 20 m"
        # not moved to the spoofed 5 km, not a clock run on from its time_boot_ms of 10**9
        assert math.hypot(s.x - 5000.0, s.y - 5000.0) > 3000.0 and s.time_s - first.time_s < 1000.0
        assert s.battery_wh > 500.0 and em.armed and em.mode == MODE_ALT_HOLD
    finally:
        drv.close()
        em.stop()


def test_signing_matching_keys_fly_and_mismatches_are_refused(tmp_path):
    key_file = tmp_path / "key.txt"
    key_file.write_text(KEY.hex())
    # FS_PILOT_INPUT warn only: the unsigned driver's pilot input never reaches the vehicle, so by
    # default its failsafe would disarm it (and end that driver's run as a pilot's takeover)
    em = emulator(signing_key=KEY, rules=SubRules(fs_pilot_input=1))
    try:
        drv = open_vehicle(em.url + "?connect_timeout=5&arm=1", frame=FRAME, plume=None, sensor="vehicle",
                           signing_key=key_file, say=lambda text: None)
        s = tick_until(drv, lambda s: s.accepts_commands, max_ticks=30)  # signed commands were obeyed
        assert em.armed and s.faults == ()
        drv.close()
        # an unsigned driver's commands are ignored by the signing vehicle
        plain = open_vehicle(em.url + "?connect_timeout=5", frame=FRAME, plume=None, sensor="vehicle",
                             say=lambda text: None)
        targets, manual = em.stats["targets"], em.stats["manual_control"]
        for _ in range(20):
            plain.wait_for_tick(1.0)
            plain.command(DesiredCourse(0.0, 3.0, 1.0))
        plain.close()
        assert plain.link_status.extra["targets_sent"] >= 5
        assert em.stats["targets"] == targets and em.stats["manual_control"] == manual
        wrong = tmp_path / "wrong.txt"
        wrong.write_text("a passphrase, not the key")
        with pytest.raises(UserError, match="no heartbeat"):
            open_vehicle(em.url + "?connect_timeout=0.5", frame=FRAME, plume=None, sensor="vehicle",
                         signing_key=wrong)
    finally:
        em.stop()
    unsigned_vehicle = emulator()
    try:
        with pytest.raises(UserError, match="no heartbeat"):  # an unsigned vehicle is not trusted
            open_vehicle(unsigned_vehicle.url + "?connect_timeout=0.5", frame=FRAME, plume=None,
                         sensor="vehicle", signing_key=key_file)
    finally:
        unsigned_vehicle.stop()


def test_an_unsigned_driver_told_why_a_signing_vehicle_does_not_answer():
    em = emulator(signing_key=KEY)
    try:
        with pytest.raises(UserError, match="refused by the autopilot .no answer; the vehicle signs its frames and "
                                            "ignores unsigned commands: give its key with --signing-key"):
            open_vehicle(em.url + "?connect_timeout=5&arm=1", frame=FRAME, plume=None, sensor="vehicle",
                         say=lambda text: None)
    finally:
        em.stop()


def test_vehicle_sensor_reads_named_value_float():
    plume = AnalyticPlume([Blob(x=760.0, y=320.0, depth=1.0, peak=50.0, sigma_xy=80.0, sigma_z=2.0)])
    em = emulator(plume=plume)
    drv = open_vehicle(em.url + "?arm=1", frame=FRAME, plume=None, sensor="vehicle", say=lambda text: None)
    try:
        drv.wait_for_tick(1.0)
        s = drv.wait_for_tick(1.0)
        assert s.reading > 1.0
        b = em.vehicle.body
        assert s.reading == pytest.approx(float(plume.sample(em.time_s, b.x, b.y, b.depth)), rel=0.2)
    finally:
        drv.close()
        em.stop()


@pytest.mark.parametrize("url, words", [
    ("mavlink+udpin://192.0.2.1:14550", ["cannot listen", "192.0.2.1"]),
    ("mavlink+tcp://127.0.0.1:{free}", ["cannot reach"]),
    ("mavlink+udp://127.0.0.1:14550", ["unknown scheme"]),
    ("mavlink+udpin://127.0.0.1:14550?arm=maybe", ["arm"]),
    ("mavlink+udpin://127.0.0.1:14550?control=auto", ["control", "manual, guided"]),
    ("mavlink+udpout://127.0.0.1:{free}?connect_timeout=0.3", ["no heartbeat"]),
])
def test_bad_mavlink_urls_are_one_clear_user_error(url, words):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    url = url.format(free=free)
    with pytest.raises(UserError) as err:
        open_vehicle(url, frame=FRAME, plume=None, sensor="vehicle")
    assert url in str(err.value) and all(w in str(err.value) for w in words), str(err.value)


def test_missing_signing_key_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="signing key"):
        open_vehicle("mavlink+udpin://127.0.0.1:14551", frame=FRAME, plume=None, sensor="vehicle",
                     signing_key=tmp_path / "none.key")


# -- hostile bytes -----------------------------------------------------------------------------------
def _offline_driver() -> MavlinkVehicle:
    return MavlinkVehicle("mavlink+udpin://127.0.0.1:0", "udpin", "127.0.0.1", 0, frame=FRAME)


def _vehicle_frames() -> bytes:
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    lat, lon = FRAME.to_geodetic(*START)
    msgs = [m.heartbeat_encode(12, 3, 129, 2, 4),
            m.global_position_int_encode(1000, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                         -2000, -2000, 100, 0, 0, 9000),
            m.attitude_encode(1000, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0),
            m.sys_status_encode(0, 0, 0, 0, 16000, 300, 90, 0, 0, 0, 0, 0, 0),
            m.gps_raw_int_encode(1000, 3, 0, 0, 0, 0, 0, 0, 0, 9),
            m.named_value_float_encode(1000, b"PLUME", 3.5),
            m.command_ack_encode(176, 4, 0, 0, 255, 191)]
    return b"".join(bytes(x.pack(m)) for x in msgs)


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300), st.lists(st.tuples(st.integers(0, 2000), st.integers(0, 255)), max_size=20),
       st.integers(1, 80))
def test_random_and_mutated_mavlink_bytes_never_raise_out_of_the_driver(junk, edits, chunk):
    data = bytearray(junk + _vehicle_frames() + junk)
    for pos, byte in edits:
        data[pos % len(data)] = byte
    drv = _offline_driver()
    try:
        for i in range(0, len(data), chunk):
            drv.handle_bytes(bytes(data[i:i + chunk]), wall=i * 1e-4)
        s = drv._state(drv.clock.now(1.0), -math.inf)
        assert math.isnan(s.x) or math.isfinite(s.x)
    finally:
        drv.close()


int32 = st.integers(-2**31, 2**31 - 1)


@settings(max_examples=150, deadline=None)
@given(int32, int32, int32, st.integers(-2**15, 2**15 - 1), st.integers(0, 65535),
       st.floats(allow_nan=True, allow_infinity=True, width=32), st.integers(0, 2**32 - 1))
def test_well_formed_frames_with_wild_values_never_raise(lat, lon, alt, vx, hdg, yaw, boot_ms):
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [m.global_position_int_encode(boot_ms, lat, lon, alt, alt, vx, vx, vx, hdg),
              m.attitude_encode(boot_ms, yaw, yaw, yaw, yaw, yaw, yaw),
              m.named_value_float_encode(boot_ms, b"PLUME", yaw),
              m.battery_status_encode(0, 0, 0, 0, [65535] * 10, -1, -1, lat, -1)]
    drv = _offline_driver()
    try:
        drv.handle_bytes(b"".join(bytes(f.pack(m)) for f in frames), wall=0.0)
        s = drv._state(drv.clock.now(0.0), -math.inf)
        for v in (s.x, s.y, s.heading, s.reading):
            assert math.isnan(v) or math.isfinite(v)
        assert 0.0 <= s.heading < 2 * math.pi
    finally:
        drv.close()


def test_a_frame_dropped_for_its_values_does_not_move_the_vehicle_clock():
    """A GLOBAL_POSITION_INT with latitude 214 deg, stamped 50 s ahead, set mission time before its
    values were refused: the good frames after it were then dropped as late."""
    vehicle = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    drv = MavlinkVehicle("mavlink+udpin://127.0.0.1:0", "udpin", "127.0.0.1", 0, frame=FRAME, say=lambda text: None)
    try:
        def position(boot_ms: int, lat: int, wall: float) -> None:
            drv.handle_bytes(bytes(vehicle.global_position_int_encode(boot_ms, lat, -765400000, 0, -2000, 0, 0, 0,
                                                                      9000).pack(vehicle)), wall=wall)

        for i in range(20):
            position(100_000 + 200 * i, 387000000, 0.2 * i)
        before = drv.clock.now(3.8)
        position(100_000 + 3800 + 50_000, 2**31 - 1, 3.8)               # 214 deg north, 50 s ahead
        drv.handle_bytes(bytes(vehicle.attitude_encode(100_000 + 3800 + 50_000, 0.0, 0.0, float("nan"),
                                                       0.0, 0.0, 0.0).pack(vehicle)), wall=3.8)
        assert drv.link_status.garbled == 2 and drv.clock.now(3.8) == pytest.approx(before, abs=1e-6)
        position(100_000 + 4000, 387000000, 4.0)
        assert drv.link_status.extra.get("late_frames", 0) == 0 and drv._position_stamp == 104.0  # the next good one counts
    finally:
        drv.close()


def test_only_answers_to_the_drivers_own_commands_count_as_refusals():
    drv = _offline_driver()
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def ack(command: int, result: int, target: tuple[int, int]) -> None:
        drv.handle_bytes(bytes(m.command_ack_encode(command, result, 0, 0, *target).pack(m)), wall=1.0)

    try:
        drv.handle_bytes(bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m)), wall=0.0)
        drv._command_long(mavlink2.MAV_CMD_DO_SET_MODE, 1, MODE_ALT_HOLD)  # asked by the driver
        denied = mavlink2.MAV_RESULT_DENIED
        # MAVProxy (255/230) asked for the home position and was refused: not the driver's question
        ack(mavlink2.MAV_CMD_GET_HOME_POSITION, mavlink2.MAV_RESULT_UNSUPPORTED, (255, 230))
        # the same command the driver sent, but asked and answered for MAVProxy's component
        ack(mavlink2.MAV_CMD_DO_SET_MODE, denied, (255, 230))
        assert drv._command_errors == {} and drv.link_status.rejected_commands == 0
        assert drv.link_status.extra["others_acks"] == 2
        ack(mavlink2.MAV_CMD_DO_SET_MODE, denied, (255, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER))  # ours
        ack(mavlink2.MAV_CMD_DO_SET_MODE, denied, (0, 0))  # MAVLink 1 names no target: taken as ours
        assert drv._command_errors == {mavlink2.MAV_CMD_DO_SET_MODE: denied}
        assert drv.link_status.rejected_commands == 2
    finally:
        drv.close()


def test_plausibility_no_origin_jumps_a_fix_at_depth_battery_percent_and_warnings():
    drv = _offline_driver()
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def send(wall: float, *msgs) -> None:
        drv.handle_bytes(b"".join(bytes(x.pack(m)) for x in msgs), wall=wall)

    def at(x: float, y: float, ms: int):
        lat, lon = FRAME.to_geodetic(x, y)
        return m.global_position_int_encode(ms, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                            -3000, -3000, 0, 0, 0, 0)
    try:
        send(0.0, m.heartbeat_encode(12, 3, 129, 2, mavlink2.MAV_STATE_ACTIVE), at(*START, 1000))
        send(1.0, m.global_position_int_encode(2000, 0, 0, -3000, -3000, 0, 0, 0, 0))  # EKF without origin
        send(2.0, at(START[0] + 3000.0, START[1], 3000))  # 3 km in a second
        send(2.5, m.gps_raw_int_encode(3_000_000, 3, 0, 0, 0, 0, 0, 0, 0, 9))  # a "fix" at 3 m depth
        send(3.0, m.sys_status_encode(0, 0, 0, 0, 14000, 300, 12, 0, 0, 0, 0, 0, 0),
             m.statustext_encode(mavlink2.MAV_SEVERITY_WARNING, b"Battery low"),
             m.statustext_encode(mavlink2.MAV_SEVERITY_INFO, b"just chatter"),
             m.heartbeat_encode(12, 3, 129, 2, mavlink2.MAV_STATE_CRITICAL))
        s = drv._state(drv.clock.now(3.0), -math.inf)
        assert math.hypot(s.x - START[0], s.y - START[1]) < 1.0 and s.depth == pytest.approx(3.0)
        extra = drv.link_status.extra
        assert extra["no_origin_positions"] == 1 and extra["implausible_jumps"] == 1
        assert extra["fix_below_surface"] == 1 and not s.gps_fix
        assert s.battery_pct == 12.0 and math.isnan(s.battery_wh) and "vehicle_critical" in s.faults
        assert s.messages == ("vehicle: Battery low",)
        from autonomy.config import load_mission
        from autonomy.mission import new_status

        assert new_status(load_mission(None)).battery_low(s)  # 12 % is below the reserve
        # a jump the vehicle keeps reporting is a reset of its estimate: taken after a few reports
        for k in range(5):
            send(4.0 + k, at(START[0] + 3000.0, START[1], 4000 + 1000 * k))
        s = drv._state(drv.clock.now(9.0), -math.inf)
        assert s.x == pytest.approx(START[0] + 3000.0, abs=1.0) and "position reset" in s.messages[0]
    finally:
        drv.close()


def test_the_emulator_uses_a_target_group_only_when_all_its_axes_are_given():
    """ArduSub's rules (ardusub-control.md): in GUIDED a position group counts only with x, y and z
    all given; in ALT_HOLD an attitude target counts only with the thrust ignored."""
    em = MavlinkSubEmulator(SimVehicle(None, START, seed=4), frame=FRAME)
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=191)

    def handle(enc) -> None:
        em._handle(gcs.decode(bytearray(enc.pack(gcs))))
    try:
        em.mode, em.armed = MODE_GUIDED, True
        ignore_xy_only = 0b0000_1111_1111_1100  # x, y used; z, velocities, accelerations, yaw ignored
        handle(gcs.set_position_target_local_ned_encode(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, ignore_xy_only,
                                                        100.0, 50.0, 4.0, 0, 0, 0, 0, 0, 0, 0, 0))
        assert em._position is None
        xyz = ignore_xy_only & ~mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE
        handle(gcs.set_position_target_local_ned_encode(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, xyz,
                                                        100.0, 50.0, 4.0, 0, 0, 0, 0, 0, 0, 0, 0))
        assert em._position == (50.0, 100.0) and em._depth_target == 4.0
        em.mode = MODE_ALT_HOLD
        yaw_q = [math.cos(0.5), 0.0, 0.0, math.sin(0.5)]  # yaw 1 rad
        no_thrust_ignore = mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        handle(gcs.set_attitude_target_encode(0, 1, 1, no_thrust_ignore, yaw_q, 0, 0, 0, 0.5))
        assert em._attitude_yaw is None
        handle(gcs.set_attitude_target_encode(0, 1, 1, no_thrust_ignore | mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE,
                                              yaw_q, 0, 0, 0, 0.5))
        assert em._attitude_yaw == pytest.approx(1.0)
    finally:
        em.sock.close()


def test_telemetry_is_asked_for_from_a_vehicle_that_streams_nothing_unasked():
    """ArduPilot sends on a link only what was asked for (its SRn_ rates may all be zero): the
    driver must ask, as a ground station does, or it sees heartbeats and nothing else."""
    em = emulator(streams_on_request=True)
    drv = open_vehicle(em.url + "?arm=1&battery_wh=580&connect_timeout=5", frame=FRAME, plume=None,
                       sensor="vehicle", say=lambda text: None)
    try:
        s = tick_until(drv, lambda s: math.isfinite(s.x), max_ticks=10)
        assert math.hypot(s.x - START[0], s.y - START[1]) < 1.0 and "no_position" not in s.faults
        assert {mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink2.MAVLINK_MSG_ID_ATTITUDE,
                mavlink2.MAVLINK_MSG_ID_SYS_STATUS} <= em.requested
        assert tick_until(drv, lambda s: s.battery_pct > 0, max_ticks=10).battery_pct <= 100.0
        assert drv.link_status.extra["telemetry_requests"] >= 1
    finally:
        drv.close()
        em.stop()


def test_no_position_from_the_vehicle_is_a_hold_fault_and_depth_still_reads():
    """lat = lon = 0 is an estimator without an origin: not a position. The driver must not fly on
    the last one it had, and must still read the depth and heading the frame carries."""
    from autonomy.linkwatch import hold_reason

    drv = _offline_driver()
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    lat, lon = FRAME.to_geodetic(*START)
    good = m.global_position_int_encode(1000, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                        -2000, -2000, 100, 0, 0, 9000)
    try:
        drv.handle_bytes(bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m)) + bytes(good.pack(m)), wall=0.0)
        assert "no_position" not in drv._state(drv.clock.now(0.0), -math.inf).faults
        for k in range(1, 13):  # 12 s of positions without an origin, the depth going down
            drv.handle_bytes(bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m))
                             + bytes(m.global_position_int_encode(1000 + 1000 * k, 0, 0, -2000 - 100 * k,
                                                                  -2000 - 100 * k, 100, 0, 0, 18000).pack(m)),
                             wall=float(k))
        s = drv._state(drv.clock.now(12.0), -math.inf)
        assert "no_position" in s.faults and hold_reason(s) == "no position"
        assert s.depth == pytest.approx(3.2) and s.heading == pytest.approx(math.pi)
        assert math.hypot(s.x - START[0], s.y - START[1]) < 1.0  # the last real one, kept for the log
        # a vehicle that has never sent a position cannot be steered either
        fresh = _offline_driver()
        fresh.handle_bytes(bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m)), wall=0.0)
        assert "no_position" in fresh._state(fresh.clock.now(0.0), -math.inf).faults
        fresh.close()
    finally:
        drv.close()


def test_impossible_depths_and_speeds_are_garbage_not_state():
    drv = _offline_driver()
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    lat, lon = FRAME.to_geodetic(*START)
    e7 = units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon))
    try:
        drv.handle_bytes(bytes(m.global_position_int_encode(1000, *e7, -2000, -2000, 100, 0, 0, 0).pack(m)), wall=0.0)
        before = drv.link_status.garbled
        drv.handle_bytes(bytes(m.global_position_int_encode(2000, *e7, -2**31, -2**31, 100, 0, 0, 0).pack(m)), wall=1.0)
        drv.handle_bytes(bytes(m.global_position_int_encode(3000, *e7, -2000, -2000, 32767, 0, 0, 0).pack(m)), wall=2.0)
        s = drv._state(drv.clock.now(2.0), -math.inf)
        assert drv.link_status.garbled == before + 2
        assert s.depth == pytest.approx(2.0) and s.speed == pytest.approx(1.0)
    finally:
        drv.close()


def test_a_cut_udp_datagram_does_not_swallow_the_frames_after_it():
    """Each UDP datagram holds whole frames: what a bad one leaves in the parser must not eat the
    next good ones (a trailing 0xFD makes pymavlink wait for a frame's worth of bytes)."""
    drv = _offline_driver()
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    beat = bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m))
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for bad in (beat[:7], b"\x00\x01\xfd"):
            n = drv._heartbeats
            out.sendto(bad, ("127.0.0.1", drv.local_port))
            out.sendto(beat, ("127.0.0.1", drv.local_port))
            out.sendto(beat, ("127.0.0.1", drv.local_port))
            wait_wall(lambda n=n: (drv._pump(0.05), drv._heartbeats >= n + 2)[1], timeout_s=2.0)
    finally:
        out.close()
        drv.close()


@pytest.mark.parametrize("damage", ["stray magic", "cut frame", "bad crc", "junk with magic bytes"])
def test_a_damaged_frame_inside_a_datagram_does_not_swallow_the_good_frames_after_it(damage):
    """A frame start whose claimed length runs on past the frames after it (a stray 0xFD 0xFF, a
    cut frame) took them with it, uncounted; they are found again and the damage is counted."""
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    lat, lon = FRAME.to_geodetic(*START)
    beat = bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m))
    pos = bytes(m.global_position_int_encode(2000, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                             -2000, -2000, 100, 0, 0, 9000).pack(m))
    rng = random.Random(3)
    junk = bytes(rng.randrange(256) for _ in range(300)) + b"\xfd\x05\xfe\x09"
    bad = bytearray(pos)
    bad[-1] ^= 0xFF
    datagram = {"stray magic": b"\xfd\xff" + beat + pos, "cut frame": beat + pos[:15] + pos,
                "bad crc": beat + bytes(bad) + pos, "junk with magic bytes": junk + beat + junk + pos + junk}[damage]
    drv = _offline_driver()
    try:
        drv.handle_datagram(datagram, wall=0.0)
        assert drv._heartbeats == 1 and drv._has_position and drv.link_status.sentences_ok == 2
        damaged = drv.link_status.garbled + drv.link_status.checksum_errors
        assert damaged >= 1
        drv.handle_datagram(beat + pos, wall=0.1)            # a clean one: parsed as a stream, nothing counted
        assert drv.link_status.sentences_ok == 4 and drv.link_status.garbled + drv.link_status.checksum_errors == damaged
    finally:
        drv.close()


def test_a_tcp_link_the_vehicle_closes_is_a_hold_fault_and_is_redialled():
    from autonomy.linkwatch import hold_reason

    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(2)
    port = server.getsockname()[1]
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    beat = bytes(m.heartbeat_encode(12, 3, 129, 2, 4).pack(m))
    drv = MavlinkVehicle(f"mavlink+tcp://127.0.0.1:{port}", "tcp", "127.0.0.1", port, frame=FRAME,
                         say=lambda text: None)
    try:
        first, _ = server.accept()
        first.sendall(beat)
        wait_wall(lambda: (drv._pump(0.05), drv._heartbeats >= 1)[1], timeout_s=2.0)
        first.close()  # the vehicle side goes away
        start = time.process_time()
        wait_wall(lambda: (drv._pump(0.05), drv.socket.down)[1], timeout_s=2.0)
        s = drv._state(drv.clock.now(wall_now()), -math.inf)
        assert "link_down" in s.faults and hold_reason(s) is not None
        for _ in range(10):
            drv._pump(0.05)  # down: waits, does not spin
        assert time.process_time() - start < 0.3
        server.settimeout(3.0)
        second, _ = server.accept()  # redialled within RECONNECT_EVERY_S of a pump
        second.sendall(beat)
        wait_wall(lambda: (drv._pump(0.05), drv._heartbeats >= 2)[1], timeout_s=3.0)
        assert not drv.socket.down and drv.link_status.extra["link_drops"] == 1
        second.close()
    finally:
        drv.close()
        server.close()


def _position_frames():
    """``at(x, ms)``: a packed GLOBAL_POSITION_INT from the vehicle, at east ``x`` (m) on the
    start's northing, stamped ``ms`` of boot time."""
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def at(x: float, ms: int) -> bytes:
        lat, lon = FRAME.to_geodetic(x, START[1])
        return bytes(m.global_position_int_encode(ms, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)),
                                                  0, 0, 0, 0, 0, 0).pack(m))
    return at


def test_late_positions_never_replace_newer_ones_and_sends_are_rate_limited():
    drv = _offline_driver()
    at = _position_frames()
    try:
        drv.handle_bytes(at(START[0], 10_000) + at(START[0] + 10.0, 12_000), wall=0.0)
        t = drv.clock.now(0.0)
        drv.handle_bytes(at(START[0] + 5.0, 11_000) + at(START[0] + 10.0, 12_000), wall=0.01)  # late, duplicate
        s = drv._state(drv.clock.now(0.01), -math.inf)
        assert s.x == pytest.approx(START[0] + 10.0, abs=0.01) and drv.link_status.extra["late_frames"] == 2
        assert drv.clock.now(0.01) - t < 0.05  # the late frames did not move mission time
        drv.max_send_per_s = drv._tokens = 10.0
        for _ in range(100):  # a burst of frames within one second of vehicle time
            drv._send_heartbeat(0.0, force=True)
        assert drv.link_status.extra["send_rate_limited"] >= 85
    finally:
        drv.close()


def test_a_frame_stamped_far_ahead_is_dropped_and_does_not_move_mission_time():
    drv = _offline_driver()
    at = _position_frames()
    try:
        for k in range(10):
            drv.handle_bytes(at(START[0] + k, 10_000 + 1000 * k), wall=float(k))
        drv.handle_bytes(at(START[0] + 500.0, 0xFFFFFFFF), wall=10.0)  # a valid CRC, a corrupt stamp
        drv.handle_bytes(at(START[0] + 11.0, 21_000), wall=11.0)
        s = drv._state(drv.clock.now(11.0), -math.inf)
        assert drv.link_status.extra["clock_leaps"] == 1
        assert s.x == pytest.approx(START[0] + 11.0, abs=0.01)
        assert drv.clock.now(11.0) == pytest.approx(11.0, abs=0.5)
    finally:
        drv.close()


def test_mavlink_parse_rate():
    data = _vehicle_frames() * 300
    drv = _offline_driver()
    try:
        t0 = time.perf_counter()
        drv.handle_bytes(data, wall=0.0)
        rate = drv.link_status.sentences_ok / (time.perf_counter() - t0)
    finally:
        drv.close()
    print(f"mavlink: {rate:,.0f} messages/s")
    assert drv.link_status.sentences_ok == 7 * 300 and rate > 2_000


# -- MAVProxy as a real ground station in the middle -------------------------------------------------
MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavproxyBridge:
    """``mavproxy.py`` headless: master = the emulator (udpout to its port), out = the driver's port."""

    def __init__(self, emulator_port: int, driver_port: int, workdir: Path, as_installed: bool = False) -> None:
        # as_installed: MAVProxy's default modules and stream rates, as the guide runs it; they ask
        # the vehicle things of their own (home position, parameters) and its answers reach the driver
        quiet = [] if as_installed else ["--default-modules=", "--streamrate=-1"]
        self.proc = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpout:127.0.0.1:{emulator_port}",
             f"--out=udpout:127.0.0.1:{driver_port}", "--non-interactive", *quiet,
             f"--state-basedir={workdir}"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=workdir)

    def close(self) -> str:
        self.proc.terminate()
        try:
            out, _ = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return out.decode(errors="replace")


needs_mavproxy = pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy (PyPI) is not installed")


@needs_mavproxy
def test_through_mavproxy_heartbeats_positions_and_commands_pass(tmp_path):
    em = emulator(warp=20.0)
    drv = MavlinkVehicle("mavlink+udpin://127.0.0.1:0", "udpin", "127.0.0.1", 0, frame=FRAME,
                         battery_capacity_wh=580.0, arm=True, say=lambda text: None)
    bridge = MavproxyBridge(em.port, drv.local_port, tmp_path)
    try:
        assert drv.wait_connected(30.0), "no heartbeat through MAVProxy"
        drv.take_control()
        s = drv.wait_for_tick(1.0)
        assert math.hypot(s.x - START[0], s.y - START[1]) < 5.0
        s = tick_until(drv, lambda s: s.accepts_commands and s.speed > 0.8, max_ticks=120,
                       course=DesiredCourse(math.radians(90.0), 2.0, 1.2))
        assert em.armed and em.mode == MODE_ALT_HOLD and em._depth_target == pytest.approx(2.0)
        assert s.x > START[0]  # heading east
    finally:
        out = bridge.close()
        drv.close()
        em.stop()
    assert "Detected vehicle 1:1" in out or "ALT_HOLD" in out, out[-2000:]


# -- whole missions ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compact_mission(tmp_path_factory):
    pytest.importorskip("autonomy.mission")
    from test_iver2_link import COMPACT_MISSION

    from autonomy.config import load_mission

    path = tmp_path_factory.mktemp("missions") / "compact.toml"
    path.write_text(COMPACT_MISSION)
    from sim.worlds import attach_world

    mission = load_mission(path)
    attach_world(mission)
    return mission


def fly(mission, warp: float, via_mavproxy: Path | None = None, control: str = "manual",
        mavproxy_as_installed: bool = False) -> tuple[dict, MavlinkSubEmulator]:
    from autonomy.mission import make_sim_vehicle, run_mission

    em = MavlinkSubEmulator(make_sim_vehicle(mission, None), frame=mission.frame, time_warp=warp,
                            # ArduSub's 3 s pilot-input timeout is 10 ms of wall time at 300x: slack
                            # for a loaded machine, as oms_timeout gives the Iver2 rehearsals
                            rules=SubRules(max_depth_m=mission.safety.max_depth, pilot_timeout_s=20.0)).start()
    bridge = None
    try:
        if via_mavproxy is None:
            drv = open_vehicle(em.url + f"?battery_wh=580&arm=1&control={control}", frame=mission.frame,
                               plume=mission.plume(),
                               sensor="model", stale_after_s=mission.safety.link_stale_s, say=lambda text: None)
        else:
            port = _free_udp_port()
            bridge = MavproxyBridge(em.port, port, via_mavproxy, as_installed=mavproxy_as_installed)
            drv = open_vehicle(f"mavlink+udpin://127.0.0.1:{port}?battery_wh=580&connect_timeout=30&arm=1"
                               f"&control={control}",
                               frame=mission.frame, plume=mission.plume(), sensor="model",
                               stale_after_s=mission.safety.link_stale_s, say=lambda text: None)
        summary = run_mission(mission, drv)
    finally:
        if bridge is not None:
            bridge.close()
        em.stop()
    return summary, em


def test_a_whole_mission_through_the_mavlink_link_localizes_the_source(compact_mission):
    summary, em = fly(compact_mission, warp=300.0)
    assert summary["outcome"] == "localized", summary["events"][-5:]
    # the bench's success: the final block holds the vent and the estimate is within two final
    # spacings (60 m). At 300x the link's timing follows the machine's load, and so does the
    # flight: 12-35 m seen, the larger on a loaded machine
    assert summary["final_survey_contains_vent"] is True and summary["error_m"] <= 2 * 30.0
    assert summary["surfacings"] >= 1 and em.stats["manual_control"] > 1000
    assert summary["link"]["received"] > 1000 and summary["link"]["foreign"] == 0
    assert em.mode == MODE_SURFACE  # the end of the mission left it surfacing


@needs_mavproxy
@pytest.mark.slow
def test_a_whole_mission_still_flies_with_mavproxy_in_the_middle(compact_mission, tmp_path):
    # 60x: MAVProxy's tens of ms of wall latency stay under a second of vehicle time, which the
    # driver's ALT_HOLD heading loop and the 3 s heartbeat timeout tolerate (at 150x they do not)
    # MAVProxy as installed: its modules ask the vehicle for its home position (command 410), and
    # the refusal ArduPilot sends back to MAVProxy's ids reaches the driver, which must not take it
    # for a refusal of its own
    summary, em = fly(compact_mission, warp=60.0, via_mavproxy=tmp_path, mavproxy_as_installed=True)
    assert summary["outcome"] == "localized", summary["events"][-5:]
    assert summary["final_survey_contains_vent"] is True
    assert summary["link"]["refused"] == 0


def test_a_pilot_takeover_mid_mission_ends_the_run_cleanly(compact_mission, tmp_path):
    from autonomy.mission import run_mission
    from autonomy.missionlog import MissionLog

    em = MavlinkSubEmulator(SimVehicle(None, compact_mission.start, seed=3), frame=compact_mission.frame,
                            time_warp=200.0,
                            # ArduSub's 3 s pilot-input timeout is 15 ms of wall time at 200x: slack
                            # for a loaded machine, as in fly()
                            rules=SubRules(pilot_timeout_s=20.0)).start()
    drv = open_vehicle(em.url + "?battery_wh=580&arm=1", frame=compact_mission.frame,
                       plume=compact_mission.plume(), sensor="model", say=lambda text: None)
    commands = em.stats["commands"]

    def pilot() -> None:
        wait_wall(lambda: em.time_s > 400.0, 30.0)
        em.pilot_set_mode(MODE_MANUAL)

    thread = threading.Thread(target=pilot, daemon=True)
    thread.start()
    log = tmp_path / "m.jsonl"
    try:
        summary = run_mission(compact_mission, drv, recorder=MissionLog(log))
        time.sleep(0.1)  # what was on the wire when the pilot's mode change came lands first
        inputs = em.stats["manual_control"]
        time.sleep(0.3)
        assert summary["outcome"] == "aborted" and summary["abort_reason"].startswith("pilot took control")
        assert 300.0 < summary["sim_time_s"] < 600.0  # mission time starts after the emulator's
        # no fight: no command and no pilot input from the backseat once the pilot has the vehicle
        # (this emulated pilot sends no joystick input of its own, so the failsafe may disarm it)
        assert em.mode == MODE_MANUAL and em.stats["commands"] == commands and em.stats["manual_control"] == inputs
        lines = [json.loads(line) for line in log.read_text().splitlines()]
        assert any(r["type"] == "event" and "pilot took control" in r["detail"] for r in lines)
        assert lines[-1]["type"] == "end" and lines[-1]["outcome"] == "aborted"
    finally:
        thread.join(5.0)
        em.stop()


@pytest.mark.parametrize("sig, status, why", [(signal.SIGINT, 130, "Ctrl-C"), (signal.SIGTERM, 143, "SIGTERM")])
def test_ctrl_c_or_sigterm_leaves_the_vehicle_surfacing_with_the_summary_written(tmp_path, sig, status, why):
    from test_iver2_link import COMPACT_MISSION

    mission = tmp_path / "compact.toml"
    mission.write_text(COMPACT_MISSION)
    em = MavlinkSubEmulator(SimVehicle(None, (220.0, 30.0), seed=3), frame=LocalFrame(38.70, -76.54),
                            time_warp=20.0,
                            # the 3 s pilot-input timeout is 150 ms of wall time at 20x, before the
                            # driver has measured the emulator's clock rate: slack, as in fly()
                            rules=SubRules(pilot_timeout_s=20.0)).start()
    summary, log = tmp_path / "s.json", tmp_path / "m.jsonl"
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.Popen([sys.executable, "-m", "autonomy.cli", "run", str(mission), "--vehicle",
                             em.url + "?arm=1&battery_wh=580", "--summary", str(summary), "--log", str(log),
                             "--progress", "20"], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)
    try:
        wait_wall(lambda: em.armed and em.vehicle.body.depth > 0.5 and em.time_s > 60.0, 30.0)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20)
        assert proc.returncode == status, err.decode()[-2000:]
        data = json.loads(summary.read_text())
        assert data["outcome"] == "aborted" and why in data["abort_reason"]
        assert data["link"]["received"] > 100
        assert em.mode == MODE_SURFACE  # the backseat left it surfacing
        assert "link rx" in out.decode()  # progress lines were printed
        from autonomy.missionlog import read_log

        assert read_log(log).ended is None  # interrupted, not ended: --resume may continue it
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        em.stop()


def test_a_vehicle_that_does_not_move_is_surfaced_and_the_mission_aborted(compact_mission):
    from autonomy.mission import run_mission

    # thrusters that give nothing: the link is healthy, the vehicle stays put (issue 13's 200 s)
    # (a modest time warp: the emulator runs on the wall clock, so a loaded machine must not eat the 200 s)
    em = MavlinkSubEmulator(SimVehicle(None, compact_mission.start, seed=3), frame=compact_mission.frame,
                            # (and the 3 s pilot-input timeout, 60 ms of wall time at 50x: slack, as in fly())
                            time_warp=50.0, rules=SubRules(max_speed_mps=0.0, pilot_timeout_s=20.0)).start()
    try:
        drv = open_vehicle(em.url + "?battery_wh=580&arm=1", frame=compact_mission.frame,
                           plume=compact_mission.plume(), sensor="model", say=lambda text: None)
        summary = run_mission(compact_mission, drv)
        assert summary["outcome"] == "aborted" and summary["abort_reason"].startswith("vehicle not following")
        assert summary["sim_time_s"] < 200.0 and em.mode == MODE_SURFACE
    finally:
        em.stop()
