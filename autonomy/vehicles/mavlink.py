"""MAVLink driver for an ArduSub-style vehicle (pymavlink's MAVLink 2 codec, own sockets).

State comes from HEARTBEAT (mode, armed), GLOBAL_POSITION_INT (position, depth, velocity,
heading and the vehicle clock ``time_boot_ms``), ATTITUDE (yaw), SYS_STATUS and BATTERY_STATUS
(battery), GPS_RAW_INT (fix) and NAMED_VALUE_FLOAT (the plume sensor in vehicle-sensor mode).
Only messages from the configured vehicle system/component ids are obeyed; everything else is
counted and ignored. The course is sent as ArduSub targets in ALT_HOLD: depth as
SET_POSITION_TARGET_GLOBAL_INT (z only, alt = -depth), heading as SET_ATTITUDE_TARGET (yaw
quaternion, throttle ignored) and speed as MAV_CMD_DO_CHANGE_SPEED, refreshed every second of
vehicle time. With ``take_control`` the driver arms the vehicle and selects ALT_HOLD when it has
a course to follow. A heartbeat older than ``heartbeat_timeout_s`` is the ``heartbeat_lost`` fault.
"""

from __future__ import annotations

import math
import select
import socket
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import units
from autonomy.vehicles.base import DesiredCourse, LinkStatus, VehicleState
from autonomy.vehicles.links import VehicleClock, wall_clock

MODE_ALT_HOLD, MODE_GUIDED, MODE_SURFACE, MODE_MANUAL = 2, 4, 9, 19
CONTROLLED_MODES = frozenset({MODE_ALT_HOLD, MODE_GUIDED})
ARMED_FLAG = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED  # 128
#: SET_POSITION_TARGET_* type_mask using only z (everything else ignored)
DEPTH_ONLY_MASK = 0b1101_1111_1011
#: SET_ATTITUDE_TARGET type_mask: ignore body rates and throttle, use the quaternion
ATTITUDE_YAW_MASK = 0b0100_0111
COMPANION_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


class _Sink:
    """The file pymavlink writes packed frames to; the driver sends them itself."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def yaw_quaternion(yaw: float) -> list[float]:
    """Quaternion [w, x, y, z] for level attitude at NED yaw (rad, = compass heading)."""
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def quaternion_yaw(q: Any) -> float:
    """NED yaw (rad) of a quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MavlinkSocket:
    """UDP (listen or send) or TCP client carrying MAVLink frames; never blocks after setup.

    ``udpin`` binds ``host:port`` and answers the address the vehicle was last heard from;
    ``udpout`` sends to ``host:port``; ``tcp`` connects to it.
    """

    def __init__(self, url: str, mode: str, host: str, port: int) -> None:
        self.url, self.mode, self.host, self.port = url, mode, host, port
        self.peer: tuple[str, int] | None = None
        try:
            if mode == "tcp":
                self.sock = socket.create_connection((host, port), timeout=3.0)
                self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            else:
                self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                if mode == "udpin":
                    self.sock.bind((host, port))
                else:
                    self.peer = (socket.gethostbyname(host), port)
        except OSError as exc:
            reason = exc.strerror or str(exc)
            action = "listen on" if mode == "udpin" else "reach"
            raise UserError(f"vehicle URL {url}: cannot {action} {host}:{port}: {reason}") from None
        self.sock.setblocking(False)

    @property
    def local_port(self) -> int:
        """The local port (useful with port 0)."""
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        return self.sock.fileno()

    def receive(self) -> tuple[bytes, tuple[str, int] | None]:
        """Bytes waiting (one datagram or a TCP chunk) and their sender; b"" if none."""
        try:
            if self.mode == "tcp":
                data = self.sock.recv(65536)
                if not data:
                    raise ConnectionError("peer closed")
                return data, None
            data, addr = self.sock.recvfrom(65536)
            return data, addr
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return b"", None

    def send(self, data: bytes) -> bool:
        """Send one frame; False when it could not go (no peer yet, buffer full, refused)."""
        try:
            if self.mode == "tcp":
                self.sock.send(data)
            elif self.peer is not None:
                self.sock.sendto(data, self.peer)
            else:
                return False
            return True
        except OSError:
            return False

    def close(self) -> None:
        self.sock.close()


class MavlinkVehicle:
    """An ArduSub-style vehicle behind :class:`VehicleInterface`.

    ``system_id``/``component_id`` are the vehicle's ids (the only ones obeyed); the driver
    itself speaks as ``own_system_id``/``own_component_id`` (a companion computer). With a
    ``signing_key`` (32 bytes) outgoing frames are signed and unsigned or badly signed frames
    are dropped. ``battery_capacity_wh`` (Wh) turns the reported percent into Wh.
    """

    def __init__(self, url: str, mode: str, host: str, port: int, *, frame: LocalFrame,
                 stale_after_s: float = 10.0, signing_key: bytes | None = None, system_id: int = 1,
                 component_id: int = 1, sensor_name: str = "PLUME",
                 battery_capacity_wh: float | None = None, take_control: bool = True,
                 heartbeat_timeout_s: float = 3.0, own_system_id: int = 255,
                 own_component_id: int = COMPANION_COMPONENT, min_silence_wall_s: float = 0.2) -> None:
        self.url = url
        self.frame = frame
        self.stale_after_s = stale_after_s
        self.system_id, self.component_id = system_id, component_id
        self.sensor_name = sensor_name
        self.battery_capacity_wh = battery_capacity_wh
        self.take_control = take_control
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.min_silence_wall_s = min_silence_wall_s
        self.link_status = LinkStatus()
        self.clock = VehicleClock()
        self.socket = MavlinkSocket(url, mode, host, port)
        self._sink = _Sink()
        self.mav = mavlink2.MAVLink(self._sink, srcSystem=own_system_id, srcComponent=own_component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            if len(signing_key) != 32:
                raise UserError(f"vehicle URL {url}: a MAVLink signing key is 32 bytes, got {len(signing_key)}")
            self.mav.signing.secret_key = bytes(signing_key)
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int(max(0.0, _unix_time() - 1420070400.0) * 1e5)
        # vehicle state
        self._x = self._y = self._depth = math.nan
        self._heading = self._speed = math.nan
        self._battery_pct = math.nan
        self._energy_used_wh = math.nan
        self._gps_fix = False
        self._last_fix_t = -math.inf
        self._reading, self._reading_t = math.nan, -math.inf
        self._armed = False
        self._custom_mode = -1
        self._heartbeats = 0
        self._last_hb_t = -math.inf
        self._last_heard_t = -math.inf
        self._have_position = False
        self._command_errors: dict[int, int] = {}
        self.statustext: list[str] = []
        # scheduling
        self._tick_t: float | None = None
        self._returned_t = -math.inf
        self._course: DesiredCourse | None = None
        self._targets_t = -math.inf
        self._targets_wall = -math.inf
        self._speed_sent: float | None = None
        self._speed_refresh = 0
        self._control_wall = -math.inf
        self._hb_sent_t = -math.inf
        self._hb_sent_wall = -math.inf

    # -- connection --------------------------------------------------------------------------------
    @property
    def local_port(self) -> int:
        """Local UDP/TCP port of the link."""
        return self.socket.local_port

    def wait_connected(self, timeout_s: float) -> bool:
        """Send heartbeats and read until the vehicle's heartbeat arrives (wall ``timeout_s``)."""
        end = wall_clock() + timeout_s
        while self._heartbeats == 0:
            now = wall_clock()
            if now >= end:
                return False
            self._send_heartbeat(now, force=now - self._hb_sent_wall >= 0.5)
            self._pump(min(0.1, end - now))
        return True

    # -- VehicleInterface ----------------------------------------------------------------------
    def wait_for_tick(self, period_s: float) -> VehicleState:
        """Read until the vehicle clock is ``period_s`` past the previous tick, or until a
        wall-clock limit passes (then the last state with a growing ``state_age_s``)."""
        period_s = max(0.0, float(period_s)) if math.isfinite(period_s) else 1.0
        start = wall_clock()
        prev_t = self._returned_t
        tolerance = min(0.1 * period_s, 0.1)
        if self._tick_t is None:
            target, limit = None, start + 5.0
        else:
            target = self._returned_t + period_s
            limit = start + max(self.min_silence_wall_s, min(2.0 * self.clock.wall_seconds(period_s),
                                                             2.0 * period_s + 1.0))
        while True:
            now = wall_clock()
            if self._have_position and self._last_heard_t > prev_t and (
                    target is None or self._last_heard_t >= target - tolerance):
                t = self._last_heard_t
                break
            if now >= limit:
                if target is None:
                    t = self._last_heard_t if self._have_position else self.clock.now(now)
                else:
                    t = max(target, self.clock.now(now))
                break
            self._service(now)
            wait = min(limit - now, 0.02, self.clock.wall_seconds(0.5))
            self._pump(max(0.0, wait))
        self._tick_t = t
        self._returned_t = t
        return self._state(t, prev_t)

    def command(self, course: DesiredCourse) -> None:
        """Steer: send new targets now if the course changed (they are refreshed each second)."""
        if not all(math.isfinite(v) for v in (course.heading, course.depth, course.speed)):
            self._count("bad_course")
            return
        changed = course != self._course
        self._course = course
        now = wall_clock()
        if changed:
            self._send_targets(now)
        self._service(now)

    def close(self) -> None:
        """Close the socket (the vehicle's own failsafe takes over when targets stop)."""
        self.socket.close()

    # -- bytes in ------------------------------------------------------------------------------
    def handle_bytes(self, data: bytes, wall: float | None = None) -> None:
        """Parse received bytes and apply every accepted message. Never raises."""
        wall = wall_clock() if wall is None else wall
        try:
            messages = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink may raise on hostile input
            self.link_status.garbled += 1
            self.mav.buf = bytearray()
            self.mav.buf_index = 0
            return
        for msg in messages:
            self.handle_message(msg, wall)

    def handle_message(self, msg: Any, wall: float) -> None:
        """One decoded message: filter by ids, apply. Never raises."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(msg, "reason", "")).lower()
            if "crc" in reason:
                self.link_status.checksum_errors += 1
            elif "signature" in reason:
                self._count("bad_signature")
            else:
                self.link_status.garbled += 1
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (self.system_id, self.component_id):
            self._count("foreign_ids")
            return
        try:
            self._apply(kind, msg, wall)
        except (ValueError, ArithmeticError, TypeError, AttributeError, IndexError):
            self.link_status.garbled += 1
            return
        self.link_status.sentences_ok += 1

    def _apply(self, kind: str, m: Any, wall: float) -> None:
        stamp_ms = getattr(m, "time_boot_ms", None) if kind in ("GLOBAL_POSITION_INT", "ATTITUDE",
                                                                 "SYSTEM_TIME") else None
        t = self.clock.observe(stamp_ms / 1000.0, wall) if stamp_ms is not None else self.clock.now(wall)
        if kind == "HEARTBEAT":
            if m.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
                return  # a ground station or companion sharing the ids, not the autopilot
            self._armed = bool(m.base_mode & ARMED_FLAG)
            self._custom_mode = int(m.custom_mode)
            self._heartbeats += 1
            self._last_hb_t = t
            if self._last_heard_t == -math.inf:
                self._last_heard_t = t
            return
        if kind == "GLOBAL_POSITION_INT":
            lat, lon = units.degE7_to_deg(m.lat), units.degE7_to_deg(m.lon)
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise ValueError("position out of range")
            x, y = self.frame.to_local(lat, lon)
            self._x, self._y = float(x), float(y)
            self._depth = max(0.0, -units.mm_to_m(m.relative_alt))
            self._speed = math.hypot(units.cms_to_mps(m.vx), units.cms_to_mps(m.vy))
            if m.hdg != 65535:
                self._heading = units.cdeg_to_rad(m.hdg)
            self._have_position = True
        elif kind == "ATTITUDE":
            if math.isfinite(m.yaw):
                self._heading = units.wrap_heading(m.yaw)
        elif kind == "SYS_STATUS":
            if 0 <= m.battery_remaining <= 100:
                self._battery_pct = float(m.battery_remaining)
        elif kind == "BATTERY_STATUS":
            if 0 <= m.battery_remaining <= 100:
                self._battery_pct = float(m.battery_remaining)
            if m.energy_consumed >= 0:
                self._energy_used_wh = units.hectojoules_to_wh(m.energy_consumed)
        elif kind == "GPS_RAW_INT":
            self._gps_fix = m.fix_type >= mavlink2.GPS_FIX_TYPE_3D_FIX
            if self._gps_fix:
                self._last_fix_t = t
        elif kind == "NAMED_VALUE_FLOAT":
            name = m.name.decode("ascii", "replace") if isinstance(m.name, bytes) else str(m.name)
            if name.rstrip("\x00") == self.sensor_name and math.isfinite(m.value):
                self._reading, self._reading_t = float(m.value), t
            return
        elif kind == "COMMAND_ACK":
            if m.result in (mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_IN_PROGRESS):
                self._command_errors.pop(m.command, None)
            else:
                self._command_errors[m.command] = m.result
                self.link_status.rejected_commands += 1
            return
        elif kind == "STATUSTEXT":
            text = m.text.decode("ascii", "replace") if isinstance(m.text, bytes) else str(m.text)
            self.statustext = (self.statustext + [text.rstrip("\x00")])[-20:]
            return
        else:
            return
        self._last_heard_t = max(self._last_heard_t, t)

    # -- bytes out and timing -------------------------------------------------------------------
    def _pump(self, timeout: float) -> None:
        try:
            readable, _, _ = select.select([self.socket.fileno()], [], [], timeout)
        except (OSError, ValueError):
            return
        if not readable:
            return
        for _ in range(64):  # drain what is there, bounded
            try:
                data, addr = self.socket.receive()
            except OSError:
                self._count("receive_errors")
                return
            if not data:
                return
            before = self.link_status.sentences_ok
            self.handle_bytes(data)
            if self.socket.mode == "udpin" and addr is not None and self.link_status.sentences_ok > before:
                self.socket.peer = addr  # answer where the vehicle is heard from

    def _service(self, now: float) -> None:
        self._send_heartbeat(now)
        if self._course is None:
            if not (self.take_control and self._heartbeats):
                return
            self._course = DesiredCourse.stop(0.0)  # taking control: hold at the surface
            self._send_targets(now)
        vehicle_now = self.clock.now(now)
        if vehicle_now - self._targets_t >= 1.0 or now - self._targets_wall >= 1.0:
            self._send_targets(now)
        if self.take_control and self._heartbeats and now - self._control_wall >= 0.25 and \
                vehicle_now - self._last_hb_t <= self.heartbeat_timeout_s and \
                (not self._armed or self._custom_mode not in CONTROLLED_MODES):
            self._control_wall = now
            if self._custom_mode not in CONTROLLED_MODES:
                self._command_long(mavlink2.MAV_CMD_DO_SET_MODE, 1, MODE_ALT_HOLD)
            if not self._armed:
                self._command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def _send_heartbeat(self, now: float, force: bool = False) -> None:
        if force or self.clock.now(now) - self._hb_sent_t >= 1.0 or now - self._hb_sent_wall >= 1.0:
            self._hb_sent_t, self._hb_sent_wall = self.clock.now(now), now
            self._emit(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                                 mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                                 mavlink2.MAV_STATE_ACTIVE))

    def _send_targets(self, now: float) -> None:
        course = self._course
        if course is None:
            return
        boot_ms = int(self.clock.now(now) * 1000.0) & 0xFFFFFFFF
        depth = max(0.0, course.depth)
        self._emit(self.mav.set_position_target_global_int_encode(
            boot_ms, self.system_id, self.component_id, mavlink2.MAV_FRAME_GLOBAL_INT, DEPTH_ONLY_MASK,
            0, 0, -depth, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        self._emit(self.mav.set_attitude_target_encode(
            boot_ms, self.system_id, self.component_id, ATTITUDE_YAW_MASK,
            yaw_quaternion(course.heading % (2.0 * math.pi)), 0.0, 0.0, 0.0, 0.5))
        speed = max(0.0, course.speed)
        self._speed_refresh += 1
        if speed != self._speed_sent or self._speed_refresh >= 5:
            self._speed_sent, self._speed_refresh = speed, 0
            self._command_long(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, speed, -1)
        self._targets_t, self._targets_wall = self.clock.now(now), now
        self._count("targets_sent")

    def _command_long(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._emit(self.mav.command_long_encode(self.system_id, self.component_id, command, 0, *p))

    def _emit(self, msg: Any) -> None:
        try:
            self.mav.send(msg)
        except Exception:  # noqa: BLE001 - a packing error must not reach the tick loop
            self._count("send_errors")
            return
        frames, self._sink.frames = self._sink.frames, []
        for frame_bytes in frames:
            if not self.socket.send(frame_bytes):
                self._count("send_dropped")

    def _count(self, key: str) -> None:
        self.link_status.extra[key] = self.link_status.extra.get(key, 0) + 1

    # -- state out ------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        """The vehicle reports its motors armed."""
        return self._armed

    @property
    def custom_mode(self) -> int:
        """The vehicle's ArduSub flight mode number (-1 before a heartbeat)."""
        return self._custom_mode

    def _state(self, t: float, prev_t: float) -> VehicleState:
        age = t - self._last_heard_t if self._last_heard_t > -math.inf else math.inf
        hb_age = t - self._last_hb_t
        faults = [f"command_{cmd}_result_{res}" for cmd, res in sorted(self._command_errors.items())]
        if hb_age > self.heartbeat_timeout_s:
            faults.append("heartbeat_lost")
        if age > self.stale_after_s:
            faults.append("link_stale")
        capacity = self.battery_capacity_wh
        if capacity is None and math.isfinite(self._energy_used_wh) and self._energy_used_wh > 0 \
                and self._battery_pct <= 95.0:
            capacity = self._energy_used_wh / (1.0 - self._battery_pct / 100.0)
        if capacity is None:
            battery = capacity_out = math.nan
        else:
            capacity_out = capacity
            battery = capacity - self._energy_used_wh if math.isfinite(self._energy_used_wh) \
                else capacity * self._battery_pct / 100.0
        fix_age = t - self._last_fix_t
        return VehicleState(
            time_s=t, x=self._x, y=self._y, depth=self._depth,
            heading=self._heading if math.isfinite(self._heading) else 0.0,
            speed=self._speed if math.isfinite(self._speed) else 0.0,
            reading=self._reading if self._reading_t > prev_t else math.nan,
            battery_wh=battery, battery_capacity_wh=capacity_out,
            gps_fix=self._gps_fix and fix_age <= 1.5, gps_fix_age_s=fix_age, state_age_s=age,
            accepts_commands=(self._armed and self._custom_mode in CONTROLLED_MODES
                              and hb_age <= self.heartbeat_timeout_s),
            faults=tuple(faults))


def _unix_time() -> float:
    import time

    return time.time()
