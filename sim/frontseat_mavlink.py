"""The simulated vehicle as an ArduSub-style MAVLink submarine on UDP.

It streams HEARTBEAT (MAV_TYPE_SUBMARINE, mode, armed), GLOBAL_POSITION_INT and ATTITUDE at
2 Hz and SYS_STATUS, BATTERY_STATUS, GPS_RAW_INT, SYSTEM_TIME and VFR_HUD at 1 Hz of simulated
time (NAMED_VALUE_FLOAT "PLUME" too in vehicle-sensor mode). With ``streams_on_request`` it
sends, beside HEARTBEAT, only what a client asked for with MAV_CMD_SET_MESSAGE_INTERVAL (an
interval of -1 stops a message) or REQUEST_DATA_STREAM, as ArduPilot does on a link whose SRn_
rates are zero. It moves the way ArduSub 4.x moves
(see ``../shared/reference/ardusub-control.md``):

* it boots disarmed in MANUAL; arming can be refused by a pre-arm check (``prearm_failure``:
  STATUSTEXT "PreArm: ..." and COMMAND_ACK FAILED); GUIDED, AUTO and POSHOLD are refused without
  a position source (``position_source=False``: no DVL, no USBL);
* MANUAL_CONTROL from the GCS system id (SYSID_MYGCS, 255) is the pilot's input: x forward,
  r yaw rate, z vertical (500 neutral). In MANUAL, STABILIZE and ALT_HOLD it is the only source
  of horizontal thrust. ``pilot_timeout_s`` (FS_PILOT_TIMEOUT, 3 s) after the last one (or
  after boot), in any mode, armed or not, the pilot-input failsafe acts once, as ArduSub's
  ``failsafe_pilot_input_check`` does on a real vehicle (it is compiled out of SITL): STATUSTEXT
  "Lost manual control", neutral inputs, and with ``fs_pilot_input`` 2 (FS_PILOT_INPUT's
  default) a disarm; while it lasts the heartbeat says MAV_STATE_CRITICAL. The next
  MANUAL_CONTROL clears it. In ALT_HOLD the autopilot holds depth (the target set by a z-only position target,
  or moved by z) and holds heading when r is neutral (or follows a SET_ATTITUDE_TARGET yaw for
  5 s);
* in GUIDED, SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT velocity targets hold for 3 s, then the
  vehicle stops; position targets are flown at the DO_CHANGE_SPEED waypoint speed;
* MAV_CMD_DO_CHANGE_SPEED only sets that waypoint speed (DENIED unless the speed is positive and
  param1 a ground or air speed); it gives no thrust in ALT_HOLD;
* SET_POSITION_TARGET_GLOBAL_INT is taken in GUIDED and ALT_HOLD (there any message with z used
  sets the depth target), _LOCAL_NED in GUIDED only; a frame ArduSub does not know drops it;
* SURFACE ascends and holds at the surface; there is no "companion targets lost" failsafe
  (ArduSub has none); the GCS heartbeat failsafe only warns (FS_GCS_ENABLE's default);
* the pilot can change the mode or disarm at any time (``pilot_set_mode``, ``pilot_disarm``),
  as a joystick or ground station would;
* depth targets deeper than ``max_depth_m`` are ignored with a STATUSTEXT: a guard of this
  emulator for rehearsals, not an ArduSub rule.

``--listen`` binds a UDP port and talks to whoever it hears from (the backseat connects with
``mavlink+udpout://``); the default sends to ``127.0.0.1:14550`` (``mavlink+udpin://`` on the
backseat). Simulated time runs ``time_warp`` times faster than wall time; ``time_boot_ms`` is
that clock. With a signing key, frames are signed and unsigned ones ignored.
"""

from __future__ import annotations

import argparse
import math
import select
import socket
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import units
from autonomy.vehicles.base import DesiredCourse
from autonomy.vehicles.mavlink import MODE_ALT_HOLD, MODE_GUIDED, MODE_MANUAL, MODE_SURFACE, quaternion_yaw
from sim.emulator import TimeWarpedEmulator
from sim.frontseat_iver2 import add_common_arguments, load_plume, run_until_interrupted
from sim.plume import PlumeField
from sim.vehicle import SimVehicle

ARDUSUB_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE",
                 9: "SURFACE", 16: "POSHOLD", 19: "MANUAL"}
#: modes ArduSub refuses without a position estimate
NEEDS_POSITION = frozenset({3, 4, 16})
#: REQUEST_DATA_STREAM groups -> the messages of each this emulator sends (ArduPilot's grouping)
STREAM_GROUPS = {
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT),
    mavlink2.MAV_DATA_STREAM_POSITION: (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    mavlink2.MAV_DATA_STREAM_EXTRA1: (mavlink2.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink2.MAV_DATA_STREAM_EXTRA2: (mavlink2.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink2.MAV_DATA_STREAM_EXTRA3: (mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS, mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME),
}
#: MANUAL_CONTROL x, y, z, r at rest (ArduSub's set_neutral_controls)
NEUTRAL_PILOT = (0.0, 0.0, 500.0, 0.0)
#: coordinate frames ArduSub's SET_POSITION_TARGET handlers know (others drop the message)
GLOBAL_FRAMES = frozenset({mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                           mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
LOCAL_FRAMES = frozenset({mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_OFFSET_NED, mavlink2.MAV_FRAME_BODY_NED,
                          mavlink2.MAV_FRAME_BODY_OFFSET_NED})
#: SYS_STATUS sensor bits claimed present, enabled and healthy (gyro, accel, mag, pressure, GPS, battery)
SENSOR_BITS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
               | mavlink2.MAV_SYS_STATUS_SENSOR_GPS | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY)



@dataclass(frozen=True)
class SubRules:
    """The vehicle's parameters. Depth m, speeds m/s, rates deg/s, times s of simulated time.

    ``max_speed_mps`` is the forward speed at full pilot thrust (x = 1000); ``yaw_rate_dps`` the
    yaw rate at full r; ``climb_rate_mps`` the vertical rate at full z. ``wp_speed_mps`` is the
    GUIDED waypoint speed until DO_CHANGE_SPEED sets another (WPNAV_SPEED). ``gcs_sysid`` is
    SYSID_MYGCS, the only system whose MANUAL_CONTROL is the pilot's.
    """

    max_depth_m: float = 30.0
    max_speed_mps: float = 2.0
    yaw_rate_dps: float = 30.0
    climb_rate_mps: float = 0.5
    wp_speed_mps: float = 1.0
    pilot_timeout_s: float = 3.0
    velocity_timeout_s: float = 3.0
    attitude_timeout_s: float = 5.0
    gcs_timeout_s: float = 5.0
    battery_low_pct: float = 20.0
    gcs_sysid: int = 255
    #: FS_PILOT_INPUT: 0 disabled, 1 warn only, 2 disarm (ArduSub's default)
    fs_pilot_input: int = 2
    #: how fast a disarmed vehicle rises, motors off (m/s): the emulator's choice of an ROV trimmed
    #: slightly buoyant, so that it floats up when its power or its autopilot stops
    disarmed_rise_mps: float = 0.1


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class MavlinkSubEmulator(TimeWarpedEmulator):
    """The emulator; ``start()`` runs it in a thread, ``stop()`` ends it.

    ``listen`` True binds ``host:port`` (0 picks one; see ``port``) and answers the last
    sender; False sends to ``host:port``. ``plume`` set means vehicle-sensor mode.
    """

    def __init__(self, vehicle: SimVehicle, *, frame: LocalFrame, time_warp: float = 1.0,
                 listen: bool = True, host: str = "127.0.0.1", port: int = 0,
                 system_id: int = 1, component_id: int = 1, signing_key: bytes | None = None,
                 rules: SubRules = SubRules(), step_s: float = 0.5, plume: PlumeField | None = None,
                 sensor_name: str = "PLUME", battery_voltage: float = 16.0,
                 position_source: bool = True, prearm_failure: str | None = None,
                 battery_status: bool = True, streams_on_request: bool = False) -> None:
        if not time_warp > 0 or not math.isfinite(time_warp):
            raise UserError(f"--time-warp must be a positive number, got {time_warp}")
        self.vehicle = vehicle
        self.frame = frame
        self.time_warp = float(time_warp)
        self.listen = listen
        self.rules = rules
        self.step_s = step_s
        self.system_id, self.component_id = system_id, component_id
        self.sensor_name = sensor_name
        self.battery_voltage = battery_voltage
        if plume is not None:
            vehicle.plume = plume
        self.report_plume = vehicle.plume is not None
        self.position_source = position_source
        self.prearm_failure = prearm_failure
        self.battery_status = battery_status
        self.streams_on_request = streams_on_request
        self.requested: set[int] = set()  # message ids a client asked for
        self.mode = MODE_MANUAL  # ArduSub boots disarmed in MANUAL
        self.armed = False
        self.silent = False
        self.stats: dict[str, int] = {"targets": 0, "commands": 0, "telemetry_requests": 0, "refused": 0, "manual_control": 0,
                                      "arm_refused": 0, "foreign": 0, "bad": 0, "sent": 0,
                                      "speed_commands": 0, "mode_changes": 0, "pilot_failsafes": 0,
                                      "unknown_frame": 0, "unemulated_frame": 0}
        self.statustext: list[str] = []
        t0 = vehicle.time_s
        self.pilot = NEUTRAL_PILOT  # MANUAL_CONTROL x, y, z, r as last received
        self._pilot_t = -math.inf
        self._pilot_input_t = t0  # failsafe.last_pilot_input_ms: boot, then each MANUAL_CONTROL
        self.pilot_failsafe = False  # failsafe.pilot_input
        self.pilot_failsafe_at: tuple[float, float] | None = None
        self._arm_when_heard: int | None = None
        self._depth_target = 0.0
        self._heading_hold = vehicle.body.heading
        self._attitude_yaw: float | None = None
        self._attitude_t = -math.inf
        self._velocity: tuple[float, float, float] | None = None  # GUIDED NED m/s
        self._velocity_t = -math.inf
        self._position: tuple[float, float] | None = None  # GUIDED target, local x east, y north
        self._guided_yaw: float | None = None
        self._wp_speed = rules.wp_speed_mps
        self._gcs_heard_t = -math.inf
        self._gcs_warned = False
        self._battery_warned = False
        self._next_slow_s = t0
        self._pending_pilot: list[tuple[str, int]] = []
        self._sink = _Sink()
        self.mav = mavlink2.MAVLink(self._sink, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = bytes(signing_key)
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = int(max(0.0, time.time() - 1420070400.0) * 1e5)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.peer: tuple[str, int] | None = None
        try:
            if listen:
                self.sock.bind((host, port))
            else:
                self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "", 0))
                self.peer = (socket.gethostbyname(host), port)
        except OSError as exc:
            self.sock.close()
            raise UserError(f"mavlink emulator: cannot use {host}:{port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.port: int
        self.host, self.port = (host, self.sock.getsockname()[1]) if listen else (host, port)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._inject: list[bytes] = []
        self._lock = threading.Lock()

    # -- public ----------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """The vehicle URL a backseat uses to reach this emulator."""
        if self.listen:
            return f"mavlink+udpout://{self.host}:{self.port}"
        return f"mavlink+udpin://{self.host}:{self.port}"

    @property
    def time_s(self) -> float:
        """Simulation time (s)."""
        return self.vehicle.time_s

    thread_name = "mavlink-sub"

    def _close(self) -> None:
        """Close the socket."""
        self.sock.close()

    # -- loop ----------------------------------------------------------------------------------------
    def _deliver(self, data: bytes) -> None:
        self._sendto(data)

    def _io(self, wait: float) -> None:
        try:
            readable, _, _ = select.select([self.sock], [], [], wait)
        except (OSError, ValueError):
            return
        if readable:
            self._receive()

    def _receive(self) -> None:
        for _ in range(64):
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            except OSError:
                return
            if self.listen:
                self.peer = addr
            try:
                messages = self.mav.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - hostile bytes must not stop the vehicle
                self.mav.buf, self.mav.buf_index = bytearray(), 0
                self.stats["bad"] += 1
                continue
            for msg in messages:
                try:
                    self._handle(msg)
                except (ValueError, ArithmeticError, TypeError, AttributeError):
                    self.stats["bad"] += 1

    def _sendto(self, data: bytes) -> None:
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
            self.stats["sent"] += 1
        except OSError:
            pass

    def _emit(self, msg: Any) -> None:
        self.mav.send(msg)
        frames, self._sink.frames = self._sink.frames, []
        if self.silent:
            return
        for frame_bytes in frames:
            self._sendto(frame_bytes)

    def _text(self, severity: int, text: str) -> None:
        self.statustext.append(text)
        self._emit(self.mav.statustext_encode(severity, text.encode("ascii")[:50]))

    # -- the pilot (a joystick or ground station) ----------------------------------------------------
    def pilot_set_mode(self, mode: int) -> None:
        """The pilot selects a flight mode (as from QGroundControl or a joystick button)."""
        with self._lock:
            self._pending_pilot.append(("mode", int(mode)))

    def pilot_disarm(self) -> None:
        """The pilot disarms the vehicle."""
        with self._lock:
            self._pending_pilot.append(("disarm", 0))

    def pilot_arm(self, mode: int | None = None) -> None:
        """The operator arms the vehicle (and selects ``mode`` first, when given)."""
        with self._lock:
            if mode is not None:
                self._pending_pilot.append(("mode", int(mode)))
            self._pending_pilot.append(("arm", 0))

    def pilot_arm_when_heard(self, mode: int) -> None:
        """The operator arms in ``mode`` once a ground station's pilot input is heard (arming
        before would only see the pilot-input failsafe disarm it again)."""
        with self._lock:
            self._arm_when_heard = int(mode)

    # -- vehicle logic ------------------------------------------------------------------------------
    def _step(self) -> None:
        v, r = self.vehicle, self.rules
        t, dt = v.time_s, self.step_s
        with self._lock:
            pending, self._pending_pilot = self._pending_pilot, []
        for what, value in pending:
            if what == "mode":
                self._set_mode(value)
            elif what == "disarm":
                self.armed = False
            elif what == "arm":
                self._arm()
        self._check_pilot_input(t)
        if t - self._gcs_heard_t > r.gcs_timeout_s and self._gcs_heard_t > -math.inf and not self._gcs_warned:
            self._gcs_warned = True  # FS_GCS_ENABLE default: warn only
            self._text(mavlink2.MAV_SEVERITY_WARNING, "GCS heartbeat lost")
        x, _, z, yaw_in = self.pilot if t - self._pilot_t <= r.pilot_timeout_s else NEUTRAL_PILOT
        b = v.body
        heading, speed = b.heading, 0.0
        if not self.armed:  # motors off: it drifts where it is and floats up
            self._depth_target = max(0.0, b.depth - r.disarmed_rise_mps * dt)
            self._heading_hold = b.heading
            course = DesiredCourse(b.heading, self._depth_target, 0.0)
        elif self.mode == MODE_SURFACE:
            self._depth_target = 0.0
            course = DesiredCourse(self._heading_hold, 0.0, 0.0)
        elif self.mode == MODE_GUIDED:
            course = self._guided_course(t, dt)
        else:  # MANUAL, STABILIZE, ACRO, ALT_HOLD: the pilot's thrust
            speed = max(0.0, min(1.0, x / 1000.0)) * r.max_speed_mps
            climb = (z - 500.0) / 500.0 if abs(z - 500.0) > 50.0 else 0.0
            if abs(yaw_in) > 50.0:
                heading = b.heading + math.radians(r.yaw_rate_dps) * (yaw_in / 1000.0) * dt
                self._heading_hold = units.wrap_heading(heading)
                self._attitude_yaw = None
            elif self._attitude_yaw is not None and t - self._attitude_t <= r.attitude_timeout_s \
                    and self.mode == MODE_ALT_HOLD:
                self._heading_hold = self._attitude_yaw
            if self.mode == MODE_ALT_HOLD:
                self._depth_target = max(0.0, self._depth_target - climb * r.climb_rate_mps * dt)
            else:  # no depth hold: the vertical thrust moves it, otherwise it stays
                self._depth_target = max(0.0, b.depth - climb * r.climb_rate_mps * dt)
            course = DesiredCourse(self._heading_hold, self._depth_target, speed)
        v.command(course)
        v.wait_for_tick(dt)
        pct = 100.0 * v.state().battery_wh / v.params.battery_capacity_wh
        if pct < r.battery_low_pct and not self._battery_warned:
            self._battery_warned = True
            self._text(mavlink2.MAV_SEVERITY_CRITICAL, "Battery low")
        self._stream()

    def _check_pilot_input(self, t: float) -> None:
        """ArduSub's pilot-input failsafe: cleared while MANUAL_CONTROL comes within the timeout;
        when it lapses, acts once (a warning, neutral inputs, a disarm with FS_PILOT_INPUT 2)."""
        r = self.rules
        if r.fs_pilot_input == 0 or t < self._pilot_input_t + r.pilot_timeout_s:
            self.pilot_failsafe = False
            return
        if self.pilot_failsafe:
            return  # only act once
        self.pilot_failsafe = True
        self.pilot_failsafe_at = (t, self._pilot_input_t)  # (when, the last input before it), s
        self.stats["pilot_failsafes"] += 1
        self._text(mavlink2.MAV_SEVERITY_CRITICAL, "Lost manual control")
        self.pilot = NEUTRAL_PILOT
        if r.fs_pilot_input == 2 and self.armed:
            self.armed = False

    def _guided_course(self, t: float, dt: float) -> DesiredCourse:
        """GUIDED: a fresh velocity target, else the position target, else hold."""
        v, r = self.vehicle, self.rules
        b = v.body
        if self._velocity is not None and t - self._velocity_t <= r.velocity_timeout_s:
            vn, ve, vd = self._velocity
            self._depth_target = max(0.0, self._depth_target + vd * dt)
            speed = min(r.max_speed_mps, math.hypot(vn, ve))
            heading = math.atan2(ve, vn) if speed > 0.05 else b.heading
            if self._guided_yaw is not None:
                heading = self._guided_yaw
            self._heading_hold = units.wrap_heading(heading)
            return DesiredCourse(self._heading_hold, self._depth_target, speed)
        self._velocity = None
        if self._position is not None:
            dx, dy = self._position[0] - v.nav_x, self._position[1] - v.nav_y
            if math.hypot(dx, dy) > 2.0:
                self._heading_hold = math.atan2(dx, dy) % (2 * math.pi)
                return DesiredCourse(self._heading_hold, self._depth_target, min(self._wp_speed, r.max_speed_mps))
        return DesiredCourse(self._heading_hold, self._depth_target, 0.0)

    def _stream(self) -> None:
        v, m = self.vehicle, self.mav
        s, b = v.state(), v.body
        boot_ms = int(round(v.time_s * 1000.0)) & 0xFFFFFFFF
        lat, lon = self.frame.to_geodetic(s.x, s.y)
        north, east = b.speed * math.cos(b.heading), b.speed * math.sin(b.heading)
        depth_mm = int(round(b.depth * 1000.0))
        if self._wanted(mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT):
            self._emit(m.global_position_int_encode(
                boot_ms, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)), -depth_mm, -depth_mm,
                int(round(north * 100)), int(round(east * 100)), 0, units.rad_to_cdeg(b.heading)))
        yaw = math.atan2(math.sin(b.heading), math.cos(b.heading))
        if self._wanted(mavlink2.MAVLINK_MSG_ID_ATTITUDE):
            self._emit(m.attitude_encode(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))
        if self.report_plume:
            value = v.read_sensor()
            if math.isfinite(value):
                self._emit(m.named_value_float_encode(boot_ms, self.sensor_name.encode("ascii")[:10], value))
        if v.time_s + 1e-9 < self._next_slow_s:
            return
        self._next_slow_s = v.time_s + 1.0
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = (mavlink2.MAV_STATE_CRITICAL if self.pilot_failsafe  # any failsafe: ArduSub's vehicle_system_status
                  else mavlink2.MAV_STATE_ACTIVE if self.armed else mavlink2.MAV_STATE_STANDBY)
        self._emit(m.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                      base, self.mode, status))
        pct = max(0.0, 100.0 * s.battery_wh / s.battery_capacity_wh)
        p = v.params
        watts = p.hotel_w + p.propulsion_w_per_m3s3 * b.speed ** 3
        millivolts = int(self.battery_voltage * 1000)
        centiamps = int(round(100.0 * watts / self.battery_voltage))
        if self._wanted(mavlink2.MAVLINK_MSG_ID_SYS_STATUS):
            # as ArduPilot: the geofence present and healthy (not breached) though not enabled
            # (FENCE_ENABLE 0), the pre-arm checks enabled and healthy unless one fails
            present = SENSOR_BITS | mavlink2.MAV_SYS_STATUS_GEOFENCE | mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            enabled = SENSOR_BITS | mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            health = SENSOR_BITS | mavlink2.MAV_SYS_STATUS_GEOFENCE | (
                0 if self.prearm_failure else mavlink2.MAV_SYS_STATUS_PREARM_CHECK)
            self._emit(m.sys_status_encode(present, enabled, health, 200, millivolts, centiamps,
                                           int(pct), 0, 0, 0, 0, 0, 0))
        used_wh = v.body.energy_used_wh
        cells = [millivolts] + [65535] * 9
        if self.battery_status and self._wanted(mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS):
            self._emit(m.battery_status_encode(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LION,
                                               2000, cells, centiamps, int(used_wh / self.battery_voltage * 1000),
                                               units.wh_to_hectojoules(used_wh), int(pct)))
        fixed = b.depth < v.nav.gps_depth_m and s.gps_fix_age_s <= 1.0
        tlat, tlon = self.frame.to_geodetic(b.x, b.y)
        fix_type = mavlink2.GPS_FIX_TYPE_3D_FIX if fixed else mavlink2.GPS_FIX_TYPE_NO_FIX
        if self._wanted(mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT):
            self._emit(m.gps_raw_int_encode(int(v.time_s * 1e6), fix_type, units.deg_to_degE7(float(tlat)),
                                            units.deg_to_degE7(float(tlon)), 0, 120 if fixed else 65535,
                                            65535, int(b.speed * 100), units.rad_to_cdeg(b.heading),
                                            9 if fixed else 0))
        if self._wanted(mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME):
            self._emit(m.system_time_encode(int(time.time() * 1e6), boot_ms))
        if self._wanted(mavlink2.MAVLINK_MSG_ID_VFR_HUD):
            self._emit(m.vfr_hud_encode(0.0, b.speed, int(units.heading_rad_to_deg(b.heading)), 0, -b.depth, 0.0))

    def _wanted(self, msg_id: int) -> bool:
        """Whether a telemetry message goes out: always, or only once asked for."""
        return not self.streams_on_request or msg_id in self.requested

    # -- commands --------------------------------------------------------------------------------------
    def _for_me(self, msg: Any) -> bool:
        target_system = getattr(msg, "target_system", None)
        if target_system is None:
            return True
        target_component = getattr(msg, "target_component", 0)
        return target_system == self.system_id and target_component in (0, self.component_id)

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.stats["bad"] += 1
            return
        if kind == "HEARTBEAT" and msg.get_srcSystem() == self.rules.gcs_sysid:
            self._gcs_heard_t, self._gcs_warned = self.vehicle.time_s, False
            return
        if not self._for_me(msg):
            self.stats["foreign"] += 1
            return
        if kind == "MANUAL_CONTROL":
            if msg.get_srcSystem() != self.rules.gcs_sysid or msg.target != self.system_id:
                self.stats["foreign"] += 1
                return
            self.stats["manual_control"] += 1
            self.pilot = (float(msg.x), float(msg.y), float(msg.z), float(msg.r))
            # ArduPilot takes the GCS's MANUAL_CONTROL as a heartbeat for the GCS failsafe too
            self._gcs_heard_t, self._gcs_warned = self.vehicle.time_s, False
            self._pilot_t = self._pilot_input_t = self.vehicle.time_s
            if self._arm_when_heard is not None:
                mode, self._arm_when_heard = self._arm_when_heard, None
                self.pilot_arm(mode)
        elif kind == "COMMAND_LONG":
            self._command(msg)
        elif kind == "SET_MODE":
            # ArduPilot answers the message with a COMMAND_ACK for "command" 11 (the message's
            # id), with no target ids, and like DO_SET_MODE takes only custom modes
            result = self._mode_result(float(msg.base_mode), int(msg.custom_mode))
            self._emit(self.mav.command_ack_encode(mavlink2.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, 0, 0))
        elif kind in ("SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED"):
            self._position_target(kind, msg)
        elif kind == "SET_ATTITUDE_TARGET":
            self.stats["targets"] += 1
            # ALT_HOLD takes an attitude target only with the thrust ignored (it holds the depth itself)
            if (self.mode == MODE_ALT_HOLD and not msg.type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
                    and msg.type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE):
                yaw = quaternion_yaw(msg.q)
                if math.isfinite(yaw):
                    self._attitude_yaw, self._attitude_t = units.wrap_heading(yaw), self.vehicle.time_s
        elif kind == "REQUEST_DATA_STREAM":
            ids = STREAM_GROUPS.get(msg.req_stream_id, ())
            if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_ALL:
                ids = tuple(i for group in STREAM_GROUPS.values() for i in group)
            if msg.start_stop and msg.req_message_rate > 0:
                self.requested.update(ids)
            else:
                self.requested.difference_update(ids)
        elif kind == "PARAM_REQUEST_LIST" or kind == "PARAM_REQUEST_READ":
            self._emit(self.mav.param_value_encode(b"SYSID_THISMAV", float(self.system_id),
                                                   mavlink2.MAV_PARAM_TYPE_INT8, 1, 0))
        elif kind == "MISSION_REQUEST_LIST":
            self._emit(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                     getattr(msg, "mission_type", 0)))

    def _position_target(self, kind: str, msg: Any) -> None:
        """ArduSub's SET_POSITION_TARGET_* handlers (GCS_MAVLink_Sub.cpp). GLOBAL_INT is taken in
        GUIDED and ALT_HOLD; in ALT_HOLD any message whose z is not ignored sets the depth target
        (alt = -depth), whatever else it holds. LOCAL_NED is taken in GUIDED only. In GUIDED a
        group (position, velocity) is used only when none of its three axes is ignored, and only
        with the acceleration ignored: position and velocity, velocity alone or position alone.
        A frame ArduSub does not know drops the message; of the frames it knows, the emulator flies
        LOCAL_NED and the global ones, and ignores (counting) the body and offset frames."""
        self.stats["targets"] += 1
        m = msg.type_mask

        def ignore(*bits: int) -> bool:
            return any(m & b for b in bits)

        pos_ignore = ignore(mavlink2.POSITION_TARGET_TYPEMASK_X_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_Y_IGNORE,
                            mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE)
        vel_ignore = ignore(mavlink2.POSITION_TARGET_TYPEMASK_VX_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_VY_IGNORE,
                            mavlink2.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
        acc_ignore = ignore(mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE,
                            mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
        z_ignore = ignore(mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE)
        global_frame = kind == "SET_POSITION_TARGET_GLOBAL_INT"
        if global_frame:
            if self.mode not in (MODE_GUIDED, MODE_ALT_HOLD):
                return
        elif self.mode != MODE_GUIDED:
            return
        frame = int(msg.coordinate_frame)
        if frame not in (GLOBAL_FRAMES if global_frame else LOCAL_FRAMES):
            self.stats["unknown_frame"] += 1
            return
        depth = (-float(msg.alt) if global_frame else float(msg.z)) if not z_ignore else None
        if depth is not None:
            if not math.isfinite(depth) or depth > self.rules.max_depth_m:
                self.stats["refused"] += 1
                self._text(mavlink2.MAV_SEVERITY_ERROR, f"Depth target {depth:.1f} m beyond fence")
                return
            depth = max(0.0, depth)
        if self.mode == MODE_ALT_HOLD:
            if depth is not None:
                self._depth_target = depth
            return
        if not self.armed or not acc_ignore or (pos_ignore and vel_ignore):
            return
        if not global_frame and frame != mavlink2.MAV_FRAME_LOCAL_NED:
            self.stats["unemulated_frame"] += 1
            return
        t = self.vehicle.time_s
        if not pos_ignore and depth is not None:
            self._depth_target = depth
        self._guided_yaw = None if m & mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE else units.wrap_heading(msg.yaw)
        if not vel_ignore:
            vals = (float(msg.vx), float(msg.vy), float(msg.vz))
            if all(math.isfinite(x) for x in vals):
                self._velocity, self._velocity_t = (vals[0], vals[1], vals[2] if pos_ignore else 0.0), t
        if not pos_ignore:
            if global_frame:
                east, north = self.frame.to_local(units.degE7_to_deg(msg.lat_int), units.degE7_to_deg(msg.lon_int))
                self._position = (float(east), float(north))
            else:  # NED from the EKF origin (our frame's origin)
                self._position = (float(msg.y), float(msg.x))
            if vel_ignore:
                self._velocity = None

    def _ack(self, msg: Any, result: int) -> None:
        self._emit(self.mav.command_ack_encode(msg.command, result, 0, 0, msg.get_srcSystem(),
                                               msg.get_srcComponent()))

    def _mode_result(self, base_mode: float, custom_mode: int) -> int:
        """ArduPilot's answer to a mode request: only with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in
        the base mode (param1 = 1) is the custom mode set (FAILED if it cannot be); without
        it the request is DENIED."""
        if not int(base_mode) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink2.MAV_RESULT_DENIED
        return mavlink2.MAV_RESULT_ACCEPTED if self._set_mode(custom_mode) else mavlink2.MAV_RESULT_FAILED

    def _set_mode(self, mode: int) -> bool:
        if mode not in ARDUSUB_MODES:
            return False
        if mode in NEEDS_POSITION and not self.position_source:
            self._text(mavlink2.MAV_SEVERITY_WARNING, f"Flight mode change failed: {ARDUSUB_MODES[mode]} needs position")
            return False
        if mode != self.mode:
            self.stats["mode_changes"] += 1
            self.mode = mode
            b = self.vehicle.body
            self._depth_target, self._heading_hold = b.depth, b.heading
            self._velocity = self._position = self._attitude_yaw = None
        return True

    def _arm(self) -> bool:
        if self.prearm_failure:
            self.stats["arm_refused"] += 1
            self._text(mavlink2.MAV_SEVERITY_CRITICAL, f"PreArm: {self.prearm_failure}")
            return False
        if not self.armed:
            b = self.vehicle.body
            self._depth_target, self._heading_hold = b.depth, b.heading
        self.armed = True
        return True

    def _command(self, msg: Any) -> None:
        c = msg.command
        # "commands" counts what acts on the vehicle; asking for telemetry does not
        telemetry = c in (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_REQUEST_MESSAGE)
        self.stats["telemetry_requests" if telemetry else "commands"] += 1
        if c == mavlink2.MAV_CMD_DO_SET_MODE:
            self._ack(msg, self._mode_result(msg.param1, int(msg.param2)))
        elif c == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 >= 0.5:
                ok = self._arm()
            else:
                self.armed, ok = False, True
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED if ok else mavlink2.MAV_RESULT_FAILED)
        elif c == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            self.stats["speed_commands"] += 1
            speed = float(msg.param2)
            # ArduSub's handle_MAV_CMD_DO_CHANGE_SPEED: DENIED unless positive and a ground (or air) speed
            if not math.isfinite(speed) or speed <= 0 or float(msg.param1) not in (0.0, 1.0):
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            self._wp_speed = min(speed, self.rules.max_speed_mps)  # waypoint speed only
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        elif c == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = int(msg.param1)
            (self.requested.discard if msg.param2 < 0 else self.requested.add)(msg_id)
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        elif c == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        else:
            self._ack(msg, mavlink2.MAV_RESULT_UNSUPPORTED)


def cli_main(argv: list[str]) -> int:
    """``nestsearch frontseat mavlink [options]``: run the MAVLink submarine until interrupted."""
    parser = argparse.ArgumentParser(prog="nestsearch frontseat mavlink", description=__doc__.split("\n")[0])
    add_common_arguments(parser, default_port=14550)
    parser.add_argument("--listen", action="store_true",
                        help="bind --port and answer whoever talks to it (backseat uses mavlink+udpout://)")
    parser.add_argument("--system-id", type=int, default=1, help="vehicle MAVLink system id")
    parser.add_argument("--component-id", type=int, default=1, help="vehicle MAVLink component id")
    parser.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file")
    parser.add_argument("--no-position-source", action="store_true",
                        help="no DVL or USBL: GUIDED, AUTO and POSHOLD are refused")
    parser.add_argument("--prearm-failure", metavar="TEXT",
                        help="refuse arming with this pre-arm check failure (\"PreArm: TEXT\")")
    parser.add_argument("--streams-on-request", action="store_true",
                        help="send telemetry only once asked for (SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM), "
                             "as ArduPilot on a link whose SRn_ rates are zero")
    parser.add_argument("--start-armed", metavar="MODE", choices=("ALT_HOLD", "GUIDED"),
                        help="arm in MODE as soon as a ground station's MANUAL_CONTROL is heard, as an operator "
                             "arms once the companion runs (else it stays disarmed in MANUAL)")
    parser.add_argument("--fs-pilot-input", type=int, choices=(0, 1, 2), default=2,
                        help="FS_PILOT_INPUT: what 3 s without MANUAL_CONTROL does: 0 nothing, 1 warn, 2 disarm "
                             "(ArduSub's default)")
    parser.add_argument("--pilot-timeout", type=float, default=3.0, metavar="S",
                        help="FS_PILOT_TIMEOUT, s of vehicle time (ArduSub's default 3; at a high --time-warp on a "
                             "busy machine, more gives the backseat slack)")
    args = parser.parse_args(argv)
    if not args.pilot_timeout > 0:
        parser.error(f"--pilot-timeout {args.pilot_timeout}: expected seconds > 0")
    try:
        from pathlib import Path

        from autonomy.vehicles.links import read_signing_key

        key = read_signing_key(Path(args.signing_key)) if args.signing_key else None
        plume = load_plume(args.plume_mission)
        rules = SubRules(max_depth_m=args.max_depth, fs_pilot_input=args.fs_pilot_input,
                         pilot_timeout_s=args.pilot_timeout)
        emulator = MavlinkSubEmulator(SimVehicle(plume, args.start, seed=args.seed),
                                      frame=LocalFrame(args.lat0, args.lon0), time_warp=args.time_warp,
                                      listen=args.listen, host=args.host, port=args.port,
                                      system_id=args.system_id, component_id=args.component_id,
                                      signing_key=key, rules=rules, plume=plume, sensor_name=args.sensor_name,
                                      position_source=not args.no_position_source,
                                      prearm_failure=args.prearm_failure,
                                      streams_on_request=args.streams_on_request)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:  # the port is taken, the address is not this machine's
        print(f"error: cannot serve on {args.host}:{args.port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if args.start_armed:
        emulator.pilot_arm_when_heard(MODE_ALT_HOLD if args.start_armed == "ALT_HOLD" else MODE_GUIDED)
    print(f"mavlink submarine emulator: connect with --vehicle {emulator.url} "
          f"(time warp {args.time_warp:g}x, {'plume on board' if plume else 'no plume'})", flush=True)
    run_until_interrupted(emulator, args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(sys.argv[1:]))
