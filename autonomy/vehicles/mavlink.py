"""MAVLink driver for an ArduSub-style vehicle (pymavlink's MAVLink 2 codec, own sockets).

State comes from HEARTBEAT (mode, armed, system status), GLOBAL_POSITION_INT (position, depth,
velocity, heading and the vehicle clock ``time_boot_ms``), ATTITUDE (yaw), SYS_STATUS and
BATTERY_STATUS (battery), GPS_RAW_INT (fix), STATUSTEXT (warnings) and NAMED_VALUE_FLOAT (the
plume sensor in vehicle-sensor mode). Only the vehicle's system/component ids are obeyed, and
only from the address they were first heard from (or, with a signing key, only signed frames);
everything else is counted and never answered.

The course moves the vehicle the way ArduSub lets a companion computer move it:

* ``control="manual"`` (ALT_HOLD): MANUAL_CONTROL as the pilot's input from the GCS id (x
  forward thrust for the speed, r yaw rate from a heading controller here in the driver, z
  neutral), and the depth as a z-only SET_POSITION_TARGET_GLOBAL_INT (alt = -depth);
* ``control="guided"`` (GUIDED, needs a position source on the vehicle): SET_POSITION_TARGET_LOCAL_NED
  velocity targets (north, east from the course, down from the depth error) with the yaw.

Both are refreshed every ``refresh_s`` of vehicle time, well inside ArduSub's 3 s timeouts.
Whenever the driver is not steering with its own MANUAL_CONTROL (before it takes control, and in
the guided scheme) it sends a neutral one about once a second, from the first heartbeat on:
ArduSub's pilot-input failsafe otherwise disarms the vehicle 3 s after the last (by default) and
holds it MAV_STATE_CRITICAL (docs/real-vehicles.md).

The operator arms: without ``arm`` the driver never arms or changes the mode; it waits, saying
so, until the vehicle is armed in the scheme's mode. With ``arm`` it selects the mode and arms
once; a refusal ends the run with the autopilot's reason. From then on, a mode change or a
disarm the driver did not command is the pilot taking over: the driver stops sending anything
but its heartbeat and ``wait_for_tick`` raises :class:`~autonomy.errors.ControlYielded`.
``safe_stop`` selects SURFACE (when allowed to change modes) or sends depth 0 with neutral thrust.
"""

from __future__ import annotations

import math
import select
import socket
import sys
import threading
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autonomy.errors import ControlYielded, Terminated, UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import units
from autonomy.vehicles.base import DesiredCourse, LinkStatus, VehicleState
from autonomy.vehicles.clock import VehicleClock, wall_clock

MODE_ALT_HOLD, MODE_GUIDED, MODE_SURFACE, MODE_MANUAL = 2, 4, 9, 19
CONTROLLED_MODES = frozenset({MODE_ALT_HOLD, MODE_GUIDED})
MODE_NAMES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
              16: "POSHOLD", 19: "MANUAL"}
#: control scheme -> the mode it flies in
SCHEMES = {"manual": MODE_ALT_HOLD, "guided": MODE_GUIDED}
#: SET_POSITION_TARGET_LOCAL_NED type_mask: velocity and yaw used; position, acceleration, yaw rate ignored
VELOCITY_YAW_MASK = (mavlink2.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_Y_IGNORE
                     | mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE
                     | mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                     | mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
#: a fix counts only this close to the surface (m)
GPS_SURFACE_DEPTH_M = 0.5
#: positions implying more than this speed (m/s) are rejected (a few in a row are taken as a reset)
MAX_PLAUSIBLE_SPEED_MPS = 6.0
JUMPS_BEFORE_RESET = 5
ARMED_FLAG = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED  # 128
#: SET_POSITION_TARGET_* type_mask using only z (everything else ignored)
DEPTH_ONLY_MASK = 0b1101_1111_1011
COMPANION_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
#: reported depths (m) or speeds (m/s) beyond these are garbage, not the vehicle
MAX_PLAUSIBLE_DEPTH_M = 1000.0
MAX_REPORTED_SPEED_MPS = 10.0
#: the telemetry the driver asks for (MAV_CMD_SET_MESSAGE_INTERVAL): message id -> interval (us)
TELEMETRY_INTERVALS_US = {
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 200_000,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: 200_000,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: 1_000_000,
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: 1_000_000,
    mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: 1_000_000,
}
#: ... and the same through the older REQUEST_DATA_STREAM groups: stream id -> rate (Hz)
TELEMETRY_STREAMS_HZ = {mavlink2.MAV_DATA_STREAM_POSITION: 5, mavlink2.MAV_DATA_STREAM_EXTRA1: 5,
                        mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: 1}
#: telemetry silent this long (wall s) while heartbeats arrive: ask for it again
TELEMETRY_ASK_AGAIN_S = 3.0
#: neutral MANUAL_CONTROL (x, y, z, r) the driver sends as the pilot's input whenever it is not
#: steering with its own: ArduSub's pilot-input failsafe acts after FS_PILOT_TIMEOUT (3 s) without
#: one, in every mode, armed or not (default FS_PILOT_INPUT: disarm), and holds the vehicle
#: MAV_STATE_CRITICAL while it lasts
NEUTRAL_INPUTS = (0, 0, 500, 0)
#: how often (s, vehicle and wall) the neutral input goes out: well inside the 3 s timeout
PILOT_KEEPALIVE_S = 1.0
#: a CRITICAL heartbeat this soon (s of vehicle time) after the first pilot input the driver sent
#: is the pilot-input failsafe it was sent to clear (the operator armed with the joystick off)
PILOT_FAILSAFE_CLEAR_S = 2.5
#: a thread sends the neutral input too, looking every this many wall seconds at most, when the
#: tick loop has sent none for PILOT_KEEPALIVE_S (a slow start, a long pause between ticks)...
BRIDGE_PERIOD_WALL_S = 0.25
#: until the vehicle clock's rate is measured, the neutral input goes out this often (wall s),
#: and the thread looks this often: an emulator's clock may run 50 times the wall clock, and
#: its 3 s pilot-input timeout is then 60 ms of wall time
UNMEASURED_KEEPALIVE_WALL_S = 0.02
#: ...but only while the tick loop called the driver within this many wall seconds: a backseat
#: that hangs longer lets the vehicle's own failsafe act
MAX_BRIDGE_WALL_S = 10.0
#: after a safe stop below the surface, the driver keeps the pilot input alive (and without
#: ``arm`` the depth-0 targets) for at most this much vehicle time (s) while the vehicle rises, so
#: ArduSub's pilot-input failsafe does not disarm it part-way up; 300 s is 100 m at 0.33 m/s
SURFACE_WAIT_S = 300.0
#: a dropped TCP link is redialled this often (wall s)
RECONNECT_EVERY_S = 1.0


class _Sink:
    """The file pymavlink writes packed frames to; the driver sends them itself."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


def quaternion_yaw(q: Any) -> float:
    """NED yaw (rad) of a quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MavlinkSocket:
    """UDP (listen or send) or TCP client carrying MAVLink frames; never blocks after setup.

    ``udpin`` binds ``host:port`` and answers the address the vehicle was first heard from
    (``lock(addr)``); ``udpout`` sends to ``host:port``; ``tcp`` connects to it. Once the peer
    is locked, datagrams from any other address are not the vehicle's (``from_peer``).
    """

    def __init__(self, url: str, mode: str, host: str, port: int) -> None:
        self.url, self.mode, self.host, self.port = url, mode, host, port
        self.peer: tuple[str, int] | None = None
        self.locked = mode != "udpin"  # udpout and tcp know their peer from the start
        self.down = False  # a TCP link the vehicle closed, until it is redialled
        self._dialled_wall = -math.inf
        try:
            if mode == "tcp":
                self.sock = self._dial(3.0)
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

    def _dial(self, timeout_s: float) -> socket.socket:
        sock = socket.create_connection((self.host, self.port), timeout=timeout_s)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return sock

    def redial(self, now_wall: float) -> bool:
        """A TCP link the vehicle closed: dial again, at most every ``RECONNECT_EVERY_S``. True
        when it is up again."""
        if not self.down or now_wall - self._dialled_wall < RECONNECT_EVERY_S:
            return not self.down
        self._dialled_wall = now_wall
        try:
            sock = self._dial(0.2)
        except OSError:
            return False
        sock.setblocking(False)
        self.sock, self.down = sock, False
        return True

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

    def lock(self, addr: tuple[str, int]) -> None:
        """Answer ``addr`` from now on, and only believe it."""
        self.peer, self.locked = addr, True

    def from_peer(self, addr: tuple[str, int] | None) -> bool:
        """Whether bytes from ``addr`` may be the vehicle's (always, before the peer is locked)."""
        return addr is None or not self.locked or self.peer is None or addr == self.peer

    def send(self, data: bytes) -> bool:
        """Send one frame; False when it could not go (no peer yet, buffer full, refused)."""
        try:
            if self.mode == "tcp":
                if self.down:
                    return False
                self.sock.send(data)
            elif self.peer is not None:
                self.sock.sendto(data, self.peer)
            else:
                return False
            return True
        except OSError:
            return False

    def drop(self) -> None:
        """The vehicle closed a TCP link (or it broke): close our end, redial later."""
        self.sock.close()
        self.down = True

    def close(self) -> None:
        self.sock.close()




def _check_values(kind: str, m: Any) -> None:
    """ValueError when a time-stamped frame holds values no vehicle reports (a position off the
    globe or out of depth and speed range, a yaw that is not a number): checked before its
    ``time_boot_ms`` is believed."""
    if kind == "GLOBAL_POSITION_INT":
        depth = -units.mm_to_m(m.relative_alt)
        speed = math.hypot(units.cms_to_mps(m.vx), units.cms_to_mps(m.vy))
        lat, lon = units.degE7_to_deg(m.lat), units.degE7_to_deg(m.lon)
        if not (depth <= MAX_PLAUSIBLE_DEPTH_M and speed <= MAX_REPORTED_SPEED_MPS
                and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise ValueError("position, depth or speed out of range")
    elif kind == "ATTITUDE" and not math.isfinite(m.yaw):
        raise ValueError("yaw is not a number")


class MavlinkVehicle:
    """An ArduSub-style vehicle behind :class:`VehicleInterface`.

    ``system_id``/``component_id`` are the vehicle's ids (the only ones obeyed); the driver
    itself speaks as ``own_system_id``/``own_component_id`` (255 is ArduSub's SYSID_MYGCS,
    whose MANUAL_CONTROL is the pilot's input). With a ``signing_key`` (32 bytes) outgoing
    frames are signed and unsigned or badly signed frames are dropped, from any address.
    ``battery_capacity_wh`` (Wh) turns the reported percent into Wh. ``control`` is the scheme
    ("manual" or "guided", see the module docstring); ``arm`` lets the driver arm and select
    the mode once. ``full_speed_mps`` is the speed at full forward thrust (x = 1000) and
    ``yaw_gain`` the yaw input per degree of heading error. ``max_send_per_s`` bounds what is
    sent per second of vehicle time (a token bucket; the excess is dropped and counted).
    ``say`` receives the driver's messages to the operator (waiting for arming, ...).
    """

    def __init__(self, url: str, mode: str, host: str, port: int, *, frame: LocalFrame,
                 stale_after_s: float = 10.0, signing_key: bytes | None = None, system_id: int = 1,
                 component_id: int = 1, sensor_name: str = "PLUME",
                 battery_capacity_wh: float | None = None, control: str = "manual", arm: bool = False,
                 heartbeat_timeout_s: float = 3.0, own_system_id: int = 255,
                 own_component_id: int = COMPANION_COMPONENT, min_silence_wall_s: float = 0.2,
                 full_speed_mps: float = 2.0, yaw_gain: float = 40.0, refresh_s: float = 0.5,
                 max_send_per_s: float = 40.0, say: Callable[[str], None] | None = None) -> None:
        if control not in SCHEMES:
            raise UserError(f"vehicle URL {url}: control={control!r}: expected one of {', '.join(SCHEMES)}")
        self.url = url
        self.frame = frame
        self.stale_after_s = stale_after_s
        self.system_id, self.component_id = system_id, component_id
        self.own_system_id, self.own_component_id = own_system_id, own_component_id
        self.sensor_name = sensor_name
        self.battery_capacity_wh = battery_capacity_wh
        self.control = control
        self.flight_mode = SCHEMES[control]
        self.arm = arm
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.min_silence_wall_s = min_silence_wall_s
        self.full_speed_mps = full_speed_mps
        self.yaw_gain = yaw_gain
        self.refresh_s = refresh_s
        self.max_send_per_s = max_send_per_s
        self.say = say or (lambda text: print(f"nestsearch: {text}", file=sys.stderr, flush=True))
        self.signed = signing_key is not None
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
        self._system_status = -1
        self._heartbeats = 0
        self._last_hb_t = -math.inf
        self._last_heard_t = -math.inf
        self._hb_wall = self._heard_wall = -math.inf  # wall times of the last heartbeat and frame
        self._position_stamp = -math.inf
        self._position_t = -math.inf  # vehicle time (s) of the last real position (-inf: none yet)
        self._position_wall = -math.inf
        self._telemetry_wall = -math.inf  # wall time of the last telemetry frame
        self._asked_wall = -math.inf  # wall time telemetry was last asked for
        self._jumps = 0
        self._acks: dict[int, int] = {}
        self._command_errors: dict[int, int] = {}
        self._commands_sent: set[int] = set()  # the COMMAND_LONG ids this driver has sent
        self.statustext: list[str] = []
        self._messages: list[str] = []
        # control
        self._in_control = False
        self._yielded: str | None = None
        self._stopped = False
        self._vehicle_signs = False  # signed frames heard while this driver has no key
        self._surfacing = False  # the safe stop waits for the surface: neutral input still goes out
        # scheduling
        self._tick_t: float | None = None
        self._returned_t = -math.inf
        self._course: DesiredCourse | None = None
        self._targets_t = -math.inf
        self._targets_wall = -math.inf
        self._hb_sent_t = -math.inf
        self._hb_sent_wall = -math.inf
        self._pilot_sent_t = self._pilot_sent_wall = -math.inf  # the last neutral input sent
        self._pilot_since_t: float | None = None  # vehicle time of the first pilot input sent
        self._tokens = max_send_per_s
        self._tokens_t: float | None = None
        self._tokens_wall = 0.0
        # the pilot-input bridge (a thread): the tick loop's last call, and the lock every send takes
        self._send_lock = threading.RLock()
        self._main_wall = wall_clock()
        self._closing = threading.Event()
        self._bridge = threading.Thread(target=self._bridge_pilot_input, name="mavlink-pilot-input", daemon=True)
        self._bridge.start()

    # -- connection and hand-over ------------------------------------------------------------------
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
        self._keep_pilot_input(wall_clock())  # at once: the pilot-input failsafe may be holding it CRITICAL
        self._ask_for_telemetry(wall_clock())
        return True

    def take_control(self, ready_timeout_s: float = 600.0, ack_timeout_s: float = 3.0) -> None:
        """Start steering. With ``arm``: select the scheme's mode and arm, once each; a refusal
        raises UserError with the autopilot's reason. Without: wait (wall ``ready_timeout_s``),
        saying so, until the operator has armed the vehicle in that mode."""
        want = MODE_NAMES[self.flight_mode]
        if self.arm:
            if self._custom_mode != self.flight_mode:
                self._command_once(mavlink2.MAV_CMD_DO_SET_MODE, ack_timeout_s, f"selecting {want}",
                                   1, self.flight_mode)
            if not self._armed:
                self._command_once(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, ack_timeout_s, "arming", 1)
            self._wait_state(ack_timeout_s + 2.0, f"the vehicle to report armed in {want}", quiet=True)
        elif not (self._armed and self._custom_mode == self.flight_mode):
            self._wait_state(ready_timeout_s, f"the operator to arm the vehicle and select {want} "
                             "(add ?arm=1 to the URL to let the backseat do it)")
        self._in_control = True
        self.say(f"vehicle armed in {want}: the backseat steers now (a mode change or disarm by the "
                 "pilot ends the run)")

    def _command_once(self, command: int, timeout_s: float, doing: str, *params: float) -> None:
        self._acks.pop(command, None)
        self._command_long(command, *params)
        end = wall_clock() + timeout_s
        while command not in self._acks and wall_clock() < end:
            now = wall_clock()
            self._send_heartbeat(now)
            self._keep_pilot_input(now)
            self._pump(0.05)
        result = self._acks.get(command)
        if result in (mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_IN_PROGRESS):
            return
        self._pump(0.1)  # the STATUSTEXT saying why may follow the ACK
        why = "no answer" if result is None else _result_name(result)
        said = [t for t in self.statustext if t.lower().startswith(("prearm", "arm", "flight mode"))]
        if said:
            why += f": {said[-1]}"
        if result is None and self._vehicle_signs:
            why += "; the vehicle signs its frames and ignores unsigned commands: give its key with --signing-key"
        raise UserError(f"vehicle URL {self.url}: {doing} refused by the autopilot ({why})")

    def _wait_state(self, timeout_s: float, what: str, quiet: bool = False) -> None:
        end = wall_clock() + timeout_s
        said = None
        while not (self._armed and self._custom_mode == self.flight_mode):
            now = wall_clock()
            if now >= end:
                raise UserError(f"vehicle URL {self.url}: gave up waiting {timeout_s:g} s for {what}; "
                                f"the vehicle is {self._describe()}")
            now_state = self._describe()
            if now_state != said and not quiet:
                self.say(f"waiting for {what}; the vehicle is {now_state}")
                said = now_state
            self._send_heartbeat(now)
            self._keep_pilot_input(now)
            self._pump(0.05)

    def _describe(self) -> str:
        mode = MODE_NAMES.get(self._custom_mode, str(self._custom_mode))
        return f"{'armed' if self._armed else 'disarmed'} in {mode}"

    # -- VehicleInterface ----------------------------------------------------------------------
    def wait_for_tick(self, period_s: float) -> VehicleState:
        """Read until the vehicle clock is ``period_s`` past the previous tick, or until a
        wall-clock limit passes (then the last state with a growing ``state_age_s``).
        Raises ControlYielded once the pilot has taken control."""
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
            if self._yielded:
                raise ControlYielded(self._yielded)
            now = wall_clock()
            if self._has_position and self._last_heard_t > prev_t and (
                    target is None or self._last_heard_t >= target - tolerance):
                t = self._last_heard_t
                break
            if now >= limit:
                if target is None:
                    t = self._last_heard_t if self._has_position else self.clock.now(now)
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
        """Steer: send new targets now if the course changed (they are refreshed in between)."""
        if not all(math.isfinite(v) for v in (course.heading, course.depth, course.speed)):
            self._count("bad_course")
            return
        changed = course != self._course
        self._course = course
        now = wall_clock()
        if changed:
            self._send_targets(now)
        self._service(now)

    def safe_stop(self, reason: str = "") -> None:
        """Leave the vehicle safe: SURFACE when the driver may change modes (``arm``), else
        depth 0 with neutral thrust. Nothing when the pilot has control or the driver never had it."""
        if self._stopped or self._yielded or not self._in_control:
            return
        self._stopped = True
        now = wall_clock()
        self._course = DesiredCourse(self._heading if math.isfinite(self._heading) else 0.0, 0.0, 0.0)
        self._tokens = self.max_send_per_s  # the last frames must go out
        self._send_targets(now)
        if self.arm:
            self._in_control = False  # from here on a mode change is ours, not the pilot's
            self._command_long(mavlink2.MAV_CMD_DO_SET_MODE, 1, MODE_SURFACE)
            end = now + 1.0
            while self._custom_mode != MODE_SURFACE and wall_clock() < end:
                self._pump(0.05)
        what = "SURFACE selected" if self.arm else "depth 0 and neutral thrust sent"
        self.say(f"safe stop ({reason or 'end of run'}): {what}; the vehicle is {self._describe()}")
        if self._armed and math.isfinite(self._depth) and self._depth > GPS_SURFACE_DEPTH_M:
            self.say(f"safe stop: {self._wait_for_surface(SURFACE_WAIT_S)}")
        self._in_control = False

    def _wait_for_surface(self, limit_s: float) -> str:
        """Keep the link alive while the vehicle rises: heartbeats and neutral pilot input (so the
        pilot-input failsafe does not disarm it at depth) and, without ``arm``, the depth-0
        targets. Until it is within :data:`GPS_SURFACE_DEPTH_M` of the surface, disarmed or
        taken over, for at most ``limit_s`` of vehicle (and wall) time, or a second Ctrl-C or
        SIGTERM; returns how it ended."""
        wall0 = wall_clock()
        t0, depth0, mode = self.clock.now(wall0), self._depth, self._custom_mode
        self._surfacing = True
        try:
            while True:
                now = wall_clock()
                vehicle_now = self.clock.now(now)
                waited = vehicle_now - t0
                if self._depth <= GPS_SURFACE_DEPTH_M:
                    return f"at the surface after {waited:.0f} s (from {depth0:.1f} m)"
                if not self._armed or self._yielded or self._custom_mode != mode:
                    return f"stopped waiting for the surface at {self._depth:.1f} m: the vehicle is {self._describe()}"
                if self._age(vehicle_now, self._last_hb_t, self._hb_wall) > self.heartbeat_timeout_s:
                    return (f"the vehicle is not heard (last at {self._depth:.1f} m): not waiting for it to surface; "
                            "it is left to its own failsafes")
                if waited >= limit_s or now - wall0 >= limit_s:
                    return f"still {self._depth:.1f} m deep after {limit_s:.0f} s: pilot input stops, the vehicle is left to its failsafes"
                self._service(now)
                self._pump(0.02)
        except (KeyboardInterrupt, Terminated):
            return f"interrupted again: left at {self._depth:.1f} m, {self._describe()}"
        finally:
            self._surfacing = False

    def close(self) -> None:
        """Close the socket (without ``safe_stop`` the vehicle keeps its last targets until
        ArduSub's own timeouts: 3 s of pilot input, 3 s of GUIDED velocity)."""
        self._closing.set()
        if self._bridge.is_alive() and self._bridge is not threading.current_thread():
            self._bridge.join(1.0)
        with self._send_lock:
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

    def handle_datagram(self, data: bytes, wall: float | None = None) -> None:
        """A UDP datagram, which holds whole frames. Clean, it is parsed as a stream is. Where a
        frame is bad (a CRC or signature that fails, junk, a stray 0xFD 0xFF, a cut frame), its
        claimed length would swallow the good frames after it: the damage is counted as the
        stream parser saw it, and the good frames are found again by trying every frame start."""
        wall = wall_clock() if wall is None else wall
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        try:
            messages = self.mav.parse_buffer(data) or []
            left = len(self.mav.buf) - self.mav.buf_index
        except Exception:  # noqa: BLE001 - pymavlink may raise on hostile input
            messages, left = [], 1
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        bad = [m for m in messages if m.get_type() == "BAD_DATA"]
        if not bad and left <= 0:
            for msg in messages:
                self.handle_message(msg, wall)
            return
        for msg in bad:
            self.handle_message(msg, wall)  # counted: checksum, signature or garbled
        if left > 0:
            self.link_status.garbled += 1   # a frame start whose length ran past the datagram
        for msg in self._frames_resynchronised(data):
            self.handle_message(msg, wall)

    def _frames_resynchronised(self, data: bytes) -> list[Any]:
        """Every frame in a damaged datagram that decodes whole (its CRC and, with signing, its
        signature good), tried at each 0xFD / 0xFE byte; a frame found is stepped over."""
        found, i, n = [], 0, len(data)
        while i < n:
            if data[i] == 0xFD and i + 3 <= n:
                length = 12 + data[i + 1] + (13 if data[i + 2] & mavlink2.MAVLINK_IFLAG_SIGNED else 0)
            elif data[i] == 0xFE and i + 2 <= n:
                length = 8 + data[i + 1]
            else:
                i += 1
                continue
            if i + length <= n:
                try:
                    msg = self.mav.decode(bytearray(data[i:i + length]))
                except Exception:  # noqa: BLE001 - not a frame: a CRC, signature or id that fails
                    msg = None
                # (an unknown id has no CRC seed to check it by: junk decodes as one, so it is
                # not stepped over)
                if msg is not None and msg.get_type() != "BAD_DATA" and not isinstance(msg, mavlink2.MAVLink_unknown):
                    found.append(msg)
                    i += length
                    continue
            i += 1
        return found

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
        header = getattr(msg, "_header", None)
        if not self.signed and getattr(header, "incompat_flags", 0) & mavlink2.MAVLINK_IFLAG_SIGNED:
            self._vehicle_signs = True  # it will ignore this driver's unsigned commands
        try:
            self._apply(kind, msg, wall)
        except (ValueError, ArithmeticError, TypeError, AttributeError, IndexError):
            self.link_status.garbled += 1
            return
        self.link_status.sentences_ok += 1

    def _apply(self, kind: str, m: Any, wall: float) -> None:
        stamp_ms = getattr(m, "time_boot_ms", None) if kind in ("GLOBAL_POSITION_INT", "ATTITUDE",
                                                                 "SYSTEM_TIME") else None
        late = False
        if stamp_ms is not None:
            _check_values(kind, m)  # a frame dropped for its values must not move the clock either
            late_before, leaps_before = self.clock.late_stamps, self.clock.jumped_stamps
            t = self.clock.observe(stamp_ms / 1000.0, wall)
            if self.clock.jumped_stamps > leaps_before:
                # a stamp far ahead of the clock: a corrupt frame, its values are not trusted
                self._count("clock_leaps")
                late = True
            late = late or self.clock.late_stamps > late_before
        else:
            t = self.clock.now(wall)
        if kind == "HEARTBEAT":
            if m.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
                return  # a ground station or companion sharing the ids, not the autopilot
            self._hb_wall = wall
            self._heartbeat(bool(m.base_mode & ARMED_FLAG), int(m.custom_mode), int(m.system_status), t)
            return
        if kind == "GLOBAL_POSITION_INT":
            if late:
                self._count("late_frames")  # an older position than the one we have
                return
            self._position(m, t, wall)
        elif kind == "ATTITUDE":
            if math.isfinite(m.yaw) and not late:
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
            fixed = m.fix_type >= mavlink2.GPS_FIX_TYPE_3D_FIX
            if fixed and not self._depth <= GPS_SURFACE_DEPTH_M:
                self._count("fix_below_surface")  # a fix at depth is no fix: GPS does not reach there
                fixed = False
            self._gps_fix = fixed
            if fixed:
                self._last_fix_t = t
        elif kind == "NAMED_VALUE_FLOAT":
            name = m.name.decode("ascii", "replace") if isinstance(m.name, bytes) else str(m.name)
            if name.rstrip("\x00") == self.sensor_name and math.isfinite(m.value):
                self._reading, self._reading_t = float(m.value), t
            return
        elif kind == "COMMAND_ACK":
            if not self._ack_is_ours(m):
                self._count("others_acks")  # a ground station beside us asked: its answer, not ours
                return
            self._acks[m.command] = m.result
            if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                if m.result != mavlink2.MAV_RESULT_ACCEPTED:
                    self._count("interval_refused")  # a message it cannot send: the rest still come
                return
            if m.result in (mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_IN_PROGRESS):
                self._command_errors.pop(m.command, None)
            else:
                self._command_errors[m.command] = m.result
                self.link_status.rejected_commands += 1
            return
        elif kind == "STATUSTEXT":
            text = m.text.decode("ascii", "replace") if isinstance(m.text, bytes) else str(m.text)
            text = text.rstrip("\x00")
            self.statustext = (self.statustext + [text])[-20:]
            if m.severity <= mavlink2.MAV_SEVERITY_WARNING:
                self._messages.append(f"vehicle: {text}")
            return
        else:
            return
        self._last_heard_t = max(self._last_heard_t, t)
        self._heard_wall = wall
        self._telemetry_wall = wall

    def _ack_is_ours(self, m: Any) -> bool:
        """A COMMAND_ACK answers this driver: its command is one the driver sent, and the target
        ids ArduPilot fills in (the asker's system and component; 0 0 in MAVLink 1, where the
        fields do not exist) are the driver's own. A ground station on the same link (MAVProxy
        asks for the home position, command 410) gets its answers forwarded here too."""
        if m.command not in self._commands_sent:
            return False
        target = (int(getattr(m, "target_system", 0) or 0), int(getattr(m, "target_component", 0) or 0))
        return target == (0, 0) or target == (self.own_system_id, self.own_component_id)

    def _heartbeat(self, armed: bool, mode: int, system_status: int, t: float) -> None:
        """A vehicle heartbeat: an uncommanded disarm or mode change while steering is the pilot."""
        self._heartbeats += 1
        self._last_hb_t = t
        if self._last_heard_t == -math.inf:
            self._last_heard_t = t
        if self._in_control and not self._yielded and not (armed and mode == self.flight_mode):
            if not armed:
                why = "the vehicle was disarmed"
            else:
                why = f"the mode changed to {MODE_NAMES.get(mode, str(mode))}"
            with self._send_lock:  # the pilot-input bridge sends nothing once this is seen
                self._yielded = f"pilot took control: {why}"
                self._in_control = False
        self._armed, self._custom_mode, self._system_status = armed, mode, system_status

    def _position(self, m: Any, t: float, wall: float) -> None:
        """A GLOBAL_POSITION_INT whose values :func:`_check_values` passed, at mission time ``t``
        (received at ``wall``)."""
        depth = -units.mm_to_m(m.relative_alt)
        speed = math.hypot(units.cms_to_mps(m.vx), units.cms_to_mps(m.vy))
        if m.lat == 0 and m.lon == 0:
            # an EKF without an origin: not a position, but depth and heading are still measured
            self._count("no_origin_positions")
            self._depth = max(0.0, depth)
            if m.hdg != 65535:
                self._heading = units.cdeg_to_rad(m.hdg)
            return
        lat, lon = units.degE7_to_deg(m.lat), units.degE7_to_deg(m.lon)
        x, y = (float(v) for v in self.frame.to_local(lat, lon))
        stamp = m.time_boot_ms / 1000.0
        if self._has_position:
            dt = max(0.0, stamp - self._position_stamp)
            if math.hypot(x - self._x, y - self._y) > 5.0 + MAX_PLAUSIBLE_SPEED_MPS * dt:
                self._jumps += 1
                self._count("implausible_jumps")
                if self._jumps < JUMPS_BEFORE_RESET:
                    return
                self._messages.append(f"position reset by the vehicle: {math.hypot(x - self._x, y - self._y):.0f} m "
                                      f"jump held for {self._jumps} reports")
        self._jumps = 0
        self._x, self._y, self._position_stamp, self._position_t = x, y, stamp, t
        self._position_wall = wall
        self._depth = max(0.0, depth)
        self._speed = speed
        if m.hdg != 65535:
            self._heading = units.cdeg_to_rad(m.hdg)

    # -- bytes out and timing -------------------------------------------------------------------
    def _pump(self, timeout: float) -> None:
        if self.socket.down and not self.socket.redial(wall_clock()):
            _pause(timeout)  # a closed TCP link: nothing to read until it is redialled
            return
        try:
            readable, _, _ = select.select([self.socket.fileno()], [], [], timeout)
        except (OSError, ValueError):
            return
        if not readable:
            return
        for _ in range(64):  # drain what is there, bounded
            try:
                data, addr = self.socket.receive()
            except ConnectionError:
                if self.socket.mode == "tcp":
                    self.socket.drop()
                    self._count("link_drops")
                    self._messages.append(f"vehicle link {self.url} closed by the vehicle: redialling")
                else:
                    self._count("receive_errors")
                return
            except OSError:
                self._count("receive_errors")
                return
            if not data:
                return
            if not self.signed and not self.socket.from_peer(addr):
                self._count("foreign_address")  # the vehicle's ids from another address: not believed
                continue
            before = self._heartbeats
            if self.socket.mode == "tcp":
                self.handle_bytes(data)
            else:
                self.handle_datagram(data)
            if addr is not None and self._heartbeats > before and (self.signed or not self.socket.locked):
                self.socket.lock(addr)  # the vehicle's address (with signing: its latest)

    def _service(self, now: float) -> None:
        self._main_wall = now
        self._send_heartbeat(now)
        self._keep_pilot_input(now)
        if (self._heartbeats and now - self._telemetry_wall >= TELEMETRY_ASK_AGAIN_S
                and now - self._asked_wall >= TELEMETRY_ASK_AGAIN_S):
            self._ask_for_telemetry(now)
        if self._course is None or not self._in_control:
            return
        vehicle_now = self.clock.now(now)
        wall_refresh = min(self.refresh_s, self.clock.wall_seconds(self.refresh_s)) if self.clock.rate_measured \
            else self.refresh_s  # in wall time too, at the measured rate (a held clock after a stall)
        if vehicle_now - self._targets_t >= self.refresh_s or now - self._targets_wall >= wall_refresh:
            self._send_targets(now)

    def _send_heartbeat(self, now: float, force: bool = False) -> None:
        if force or self.clock.now(now) - self._hb_sent_t >= 1.0 or now - self._hb_sent_wall >= 1.0:
            self._hb_sent_t, self._hb_sent_wall = self.clock.now(now), now
            self._emit(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                                 mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                                 mavlink2.MAV_STATE_ACTIVE))

    def _keep_pilot_input(self, now: float, bridging: bool = False) -> None:
        """Neutral MANUAL_CONTROL every :data:`PILOT_KEEPALIVE_S` while the vehicle is heard and
        the driver does not steer with its own pilot input (before it takes control, and all along
        in the guided scheme), so ArduSub's pilot-input failsafe neither disarms the vehicle nor
        holds it CRITICAL. Neutral is what that failsafe itself would set. Not once the pilot has
        taken control, nor after the safe stop: the pilot's own joystick is then the input.
        ``bridging``: called by the thread between the tick loop's calls, which sends neutral input
        for at most :data:`MAX_BRIDGE_WALL_S` of the loop's silence, whatever scheme it steers."""
        with self._send_lock:  # the check and the send, atomic against the other caller's thread
            if not self._heartbeats or self._yielded or (self._stopped and not self._surfacing):
                return
            if bridging:
                if now - self._main_wall > MAX_BRIDGE_WALL_S or self.socket.down:
                    return
            elif self._in_control and self.control == "manual" and self._course is not None:
                return  # _send_targets sends the driver's own MANUAL_CONTROL every refresh_s
            # a keepalive of vehicle time in wall time (20 ms at 50x), once the rate is known
            wall_keepalive = (min(PILOT_KEEPALIVE_S, self.clock.wall_seconds(PILOT_KEEPALIVE_S))
                              if self.clock.rate_measured else UNMEASURED_KEEPALIVE_WALL_S)
            if self._vehicle_now(now) - self._pilot_sent_t < PILOT_KEEPALIVE_S and \
                    now - self._pilot_sent_wall < wall_keepalive:
                return
            self._emit(self.mav.manual_control_encode(self.system_id, *NEUTRAL_INPUTS, 0))
            self._note_pilot_input(now)
            self._count("neutral_inputs_bridged" if bridging else "neutral_inputs")

    def _bridge_pilot_input(self) -> None:
        """The thread behind :meth:`_keep_pilot_input`: between the tick loop's calls (building the
        tree, opening recorders, a slow tick) the neutral input still goes out in wall time."""
        while not self._closing.wait(self._bridge_period()):
            self._keep_pilot_input(wall_clock(), bridging=True)

    def _bridge_period(self) -> float:
        """How long (wall s) the bridging thread waits between looks: half a keepalive of vehicle
        time in wall time (a vehicle clock that runs fast: an emulator), at most
        :data:`BRIDGE_PERIOD_WALL_S`; :data:`UNMEASURED_KEEPALIVE_WALL_S` while the rate is unknown."""
        if not self.clock.rate_measured:
            return UNMEASURED_KEEPALIVE_WALL_S
        return max(0.005, min(BRIDGE_PERIOD_WALL_S, self.clock.wall_seconds(0.5 * PILOT_KEEPALIVE_S)))

    def _vehicle_now(self, now: float) -> float:
        """Mission time (s) by the vehicle's clock, never behind the newest stamp heard: before its
        rate is measured, the clock runs at one vehicle second a wall second, which an emulator's
        faster clock outruns; the stamps themselves do not."""
        return max(self.clock.now(now), self._last_heard_t)

    def _note_pilot_input(self, now: float) -> None:
        self._pilot_sent_t, self._pilot_sent_wall = self._vehicle_now(now), now
        if self._pilot_since_t is None:
            self._pilot_since_t = self._pilot_sent_t

    def _ask_for_telemetry(self, now: float) -> None:
        """Ask the vehicle for what the driver reads, as a ground station does: ArduPilot sends
        on a link only the streams asked for (or its SRn_ defaults, which may be none)."""
        self._asked_wall = now
        self._count("telemetry_requests")
        for msg_id, interval_us in TELEMETRY_INTERVALS_US.items():
            self._command_long(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)
        for stream, hz in TELEMETRY_STREAMS_HZ.items():
            self._emit(self.mav.request_data_stream_encode(self.system_id, self.component_id, stream, hz, 1))

    def manual_inputs(self, course: DesiredCourse) -> tuple[int, int, int, int]:
        """MANUAL_CONTROL x, y, z, r for a course: x from the speed, r from the heading error
        (the driver's heading controller), y 0, z 500 (neutral: ALT_HOLD holds the depth)."""
        x = round(1000.0 * max(0.0, min(1.0, course.speed / self.full_speed_mps)))
        r = 0
        if math.isfinite(self._heading):
            error = math.degrees(math.atan2(math.sin(course.heading - self._heading),
                                            math.cos(course.heading - self._heading)))
            r = round(max(-1000.0, min(1000.0, self.yaw_gain * error)))
        return x, 0, 500, r

    def _send_targets(self, now: float) -> None:
        course = self._course
        if course is None or not self._in_control:
            return
        boot_ms = int(self.clock.now(now) * 1000.0) & 0xFFFFFFFF
        depth = max(0.0, course.depth)
        if self.control == "manual":
            x, y, z, r = self.manual_inputs(course)
            self._emit(self.mav.manual_control_encode(self.system_id, x, y, z, r, 0))
            self._note_pilot_input(now)
            self._emit(self.mav.set_position_target_global_int_encode(
                boot_ms, self.system_id, self.component_id, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                DEPTH_ONLY_MASK, 0, 0, -depth, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        else:
            speed = max(0.0, course.speed)
            error = depth - self._depth if math.isfinite(self._depth) else 0.0
            vz = max(-0.5, min(0.5, 0.3 * error))  # NED: down is positive
            self._emit(self.mav.set_position_target_local_ned_encode(
                boot_ms, self.system_id, self.component_id, mavlink2.MAV_FRAME_LOCAL_NED, VELOCITY_YAW_MASK,
                0.0, 0.0, 0.0, speed * math.cos(course.heading), speed * math.sin(course.heading), vz,
                0.0, 0.0, 0.0, math.atan2(math.sin(course.heading), math.cos(course.heading)), 0.0))
        self._targets_t, self._targets_wall = self.clock.now(now), now
        self._count("targets_sent")

    def _command_long(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._commands_sent.add(command)
        self._emit(self.mav.command_long_encode(self.system_id, self.component_id, command, 0, *p))

    def _emit(self, msg: Any) -> None:
        with self._send_lock:  # the pilot-input bridge sends from its thread
            if not self._take_token():
                self._count("send_rate_limited")
                return
            try:
                self.mav.send(msg)
            except Exception:  # noqa: BLE001 - a packing error must not reach the tick loop
                self._count("send_errors")
                return
            frames, self._sink.frames = self._sink.frames, []
            for frame_bytes in frames:
                if self.socket.send(frame_bytes):
                    self._count("sent")
                else:
                    self._count("send_dropped")

    def _take_token(self) -> bool:
        """Token bucket over vehicle time (and wall time before the clock runs): at most
        ``max_send_per_s`` frames a second, bursts of as many."""
        wall = wall_clock()
        now = self.clock.now(wall)
        if self._tokens_t is not None:
            # by the wall clock at the measured rate too: a clock held at its highest reading
            # after a vehicle stall must not starve the heartbeat and the pilot input
            elapsed = max(now - self._tokens_t, (wall - self._tokens_wall) * self.clock.rate)
            self._tokens = min(self.max_send_per_s, self._tokens + elapsed * self.max_send_per_s)
        self._tokens_t, self._tokens_wall = now, wall
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True

    def _count(self, key: str) -> None:
        self.link_status.extra[key] = self.link_status.extra.get(key, 0) + 1

    # -- state out ------------------------------------------------------------------------------
    @property
    def _has_position(self) -> bool:
        """A real position has arrived (lat = lon = 0 is none)."""
        return self._position_t > -math.inf

    @property
    def armed(self) -> bool:
        """The vehicle reports its motors armed."""
        return self._armed

    @property
    def custom_mode(self) -> int:
        """The vehicle's ArduSub flight mode number (-1 before a heartbeat)."""
        return self._custom_mode

    @property
    def yielded(self) -> str | None:
        """Why the pilot has control (None while the backseat steers)."""
        return self._yielded

    def _age(self, t: float, heard_t: float, heard_wall: float) -> float:
        """Vehicle seconds since something was heard: by the mission clock, or by the wall clock
        at the measured rate if that is less. After a vehicle stall its stamps come back behind
        the clock, which never goes back: fresh frames then look old by the clock alone."""
        if heard_t == -math.inf:
            return math.inf
        return min(t - heard_t, max(0.0, wall_clock() - heard_wall) * self.clock.rate)

    def _pilot_failsafe_clearing(self) -> bool:
        """The last heartbeat's CRITICAL may be only the pilot-input failsafe the driver's first
        inputs are clearing: it came within :data:`PILOT_FAILSAFE_CLEAR_S` of them (or before them).
        Later, CRITICAL is a failsafe of the vehicle's own (battery, EKF, GCS, ...)."""
        since = self._pilot_since_t  # (the first goes out as soon as the vehicle is heard: wait_connected)
        return since is not None and self._last_hb_t < since + PILOT_FAILSAFE_CLEAR_S

    def _state(self, t: float, prev_t: float) -> VehicleState:
        age = self._age(t, self._last_heard_t, self._heard_wall)
        hb_age = self._age(t, self._last_hb_t, self._hb_wall)
        faults = [f"command_{cmd}_result_{res}" for cmd, res in sorted(self._command_errors.items())]
        if hb_age > self.heartbeat_timeout_s:
            faults.append("heartbeat_lost")
        if age > self.stale_after_s:
            faults.append("link_stale")
        if self._system_status == mavlink2.MAV_STATE_EMERGENCY or (
                self._system_status == mavlink2.MAV_STATE_CRITICAL and not self._pilot_failsafe_clearing()):
            faults.append("vehicle_critical")
        if self.socket.down:
            faults.append("link_down")
        position_age = self._age(t, self._position_t, self._position_wall)
        if self._heartbeats and not position_age <= self.stale_after_s:
            faults.append("no_position")  # none yet, or lat = lon = 0 / silence since: cannot navigate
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
        messages, self._messages = tuple(self._messages), []
        return VehicleState(
            time_s=t, x=self._x, y=self._y, depth=self._depth,
            heading=self._heading if math.isfinite(self._heading) else 0.0,
            speed=self._speed if math.isfinite(self._speed) else 0.0,
            reading=self._reading if self._reading_t > prev_t else math.nan,
            battery_wh=battery, battery_capacity_wh=capacity_out, battery_pct=self._battery_pct,
            gps_fix=self._gps_fix and fix_age <= 1.5, gps_fix_age_s=fix_age, state_age_s=age,
            accepts_commands=(self._in_control and self._armed and self._custom_mode == self.flight_mode
                              and hb_age <= self.heartbeat_timeout_s),
            faults=tuple(faults), messages=messages)


def _result_name(result: int) -> str:
    entry = mavlink2.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"result {result}"


def _pause(seconds: float) -> None:
    """Wait while a real link is down (vehicle links run on the wall clock, never in simulation)."""
    import time

    time.sleep(max(0.0, seconds))


def _unix_time() -> float:
    import time

    return time.time()
