"""The Iver2 backseat driver: Remote Helm sentences over TCP or RS-232.

The driver asks the frontseat for data with ``$OSD`` about once a second of vehicle time, reads
``$OSI`` (mode, navigated position, speed, error code, heading, depth, safety return path in
goby3's or the Iver3's layout), ``$C`` (compass, depth), ``$OPI`` (battery; a leak is the
``frontseat_leak`` fault, as is OSI error ``Sle``), ``$GPRMC`` (GPS fix and the vehicle clock),
``$ACK`` and ``$DVL``, and steers with ``$OMS`` (true heading deg, depth ft, max pitch deg,
speed kn, timeout s), re-sent well inside its timeout so control never lapses while the autonomy
is alive. When the autonomy stops, the frontseat's own timeout hands control back to the
frontseat mission. While the frontseat is in control (an OSI mode not in
:data:`ACCEPTING_MODES`, or its safety return path active) no ``$OMS`` is sent; the last course
goes out again as soon as it takes commands.

The vehicle clock is the frontseat's GPRMC time (sent with status V when there is no fix); without
it the driver falls back to wall time. A frontseat that goes quiet shows as a growing
``state_age_s`` and the ``link_stale`` fault; nothing here raises into the tick loop.
"""

from __future__ import annotations

import errno
import math
import os
import select
import socket
from collections import deque
from typing import Protocol

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import nmea, units
from autonomy.vehicles.base import DesiredCourse, LinkStatus, VehicleState
from autonomy.vehicles.clock import VehicleClock, wall_clock

#: OSI modes in which the frontseat takes backseat commands (goby3's reading): normal, manual
#: override, manual park (written ``mP`` and ``Mp`` by different frontseats), servo, mission.
#: P (park) means the frontseat is in control; S stopped.
ACCEPTING_MODES = frozenset({"N", "M", "mP", "Mp", "A", "W"})
#: the ACK error that refuses a command by a frontseat safety rule (max depth among them): only it
#: counts as a refused depth. Error 20, "bad OMS values", names no field (a speed over the
#: vehicle's limit is one), so it is reported, not read as a depth
DEPTH_REFUSAL_ERRORS = frozenset({26})
ACK_BAD_OMS_VALUES = 20
#: how often a refused depth is asked for before the driver stops asking (clamps below it)
MAX_REFUSALS = 3
#: after a refusal, depths between the deepest accepted and the refused are probed (bisection)
#: until the two are closer than this (m)
PROBE_GAP_M = 0.5
#: a GPS fix counts only this close to the surface (m)
GPS_SURFACE_DEPTH_M = 0.5
ACK_OSD, ACK_OMS = 8, 9
#: most commands remembered while their ACK is awaited
MAX_AWAITING = 64
#: a command whose ACK has not come this long (wall s, or 4 round trips if longer) is taken as
#: lost once a later one of its kind is waiting: its ACK is then the later one's
ACK_LATE_WALL_S = 0.5
READ_CHUNK = 65536
TX_BUFFER_LIMIT = 8192
PRIME_REPLIES = 3
PRIME_GAP_WALL_S = 0.06


class LinkClosed(Exception):
    """The byte link ended (peer closed, device unplugged)."""


class ByteLink(Protocol):
    """A bidirectional byte stream with a selectable file descriptor."""

    def fileno(self) -> int: ...

    def read_available(self) -> bytes: ...

    def write(self, data: bytes) -> int: ...

    def reopen(self) -> bool: ...

    def close(self) -> None: ...


class TcpByteLink:
    """TCP client to the frontseat; non-blocking after connect."""

    def __init__(self, sock: socket.socket, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.sock: socket.socket | None = sock
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    @classmethod
    def connect(cls, url: str, host: str, port: int, timeout_s: float = 3.0) -> TcpByteLink:
        """Connect or raise UserError naming ``url``."""
        try:
            sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            reason = exc.strerror or str(exc) or type(exc).__name__
            raise UserError(f"vehicle URL {url}: cannot connect to {host}:{port}: {reason}") from None
        return cls(sock, host, port)

    def fileno(self) -> int:
        if self.sock is None:
            raise LinkClosed("not connected")
        return self.sock.fileno()

    def read_available(self) -> bytes:
        if self.sock is None:
            raise LinkClosed("not connected")
        try:
            data = self.sock.recv(READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            self.close()
            raise LinkClosed(str(exc)) from None
        if not data:
            self.close()
            raise LinkClosed("peer closed the connection")
        return data

    def write(self, data: bytes) -> int:
        if self.sock is None:
            raise LinkClosed("not connected")
        try:
            return self.sock.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError as exc:
            self.close()
            raise LinkClosed(str(exc)) from None

    def reopen(self) -> bool:
        """One quick reconnection attempt (0.2 s); True when connected."""
        self.close()
        try:
            sock = socket.create_connection((self.host, self.port), timeout=0.2)
        except OSError:
            return False
        self.__init__(sock, self.host, self.port)  # type: ignore[misc]
        return True

    def close(self) -> None:
        if self.sock is not None:
            try:
                self.sock.close()
            finally:
                self.sock = None


class SerialByteLink:
    """RS-232 link (8N1) through pyserial; reads and writes never block."""

    def __init__(self, port: object, device: str, baud: int) -> None:
        self.serial = port
        self.device, self.baud = device, baud

    @classmethod
    def open(cls, url: str, device: str, baud: int) -> SerialByteLink:
        """Open ``device`` at ``baud`` or raise UserError naming ``url``."""
        import serial

        if not os.path.exists(device):
            raise UserError(f"vehicle URL {url}: serial device {device} does not exist")
        try:
            port = serial.Serial(device, baudrate=baud, bytesize=8, parity="N", stopbits=1,
                                 timeout=0, write_timeout=0, exclusive=True)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise UserError(f"vehicle URL {url}: cannot open serial device {device}: {exc}") from None
        return cls(port, device, baud)

    def fileno(self) -> int:
        if self.serial is None:
            raise LinkClosed("not open")
        return self.serial.fileno()  # type: ignore[attr-defined]

    def read_available(self) -> bytes:
        import serial

        if self.serial is None:
            raise LinkClosed("not open")
        try:
            waiting = self.serial.in_waiting  # type: ignore[attr-defined]
            return bytes(self.serial.read(max(1, min(waiting, READ_CHUNK))))  # type: ignore[attr-defined]
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise LinkClosed(str(exc)) from None

    def write(self, data: bytes) -> int:
        import serial

        if self.serial is None:
            raise LinkClosed("not open")
        try:
            return int(self.serial.write(data) or 0)  # type: ignore[attr-defined]
        except serial.SerialTimeoutException:
            return 0
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise LinkClosed(str(exc)) from None

    def reopen(self) -> bool:
        """One reopen attempt; True when open."""
        import serial

        self.close()
        try:
            self.serial = serial.Serial(self.device, baudrate=self.baud, bytesize=8, parity="N", stopbits=1,
                                        timeout=0, write_timeout=0, exclusive=True)
        except (serial.SerialException, ValueError, OSError):
            return False
        return True

    def close(self) -> None:
        if self.serial is not None:
            try:
                self.serial.close()  # type: ignore[attr-defined]
            except Exception:  # noqa: BLE001 - closing a dead port must not raise
                pass
            self.serial = None


def oms_for_course(course: DesiredCourse, max_pitch_deg: float, timeout_s: int) -> bytes:
    """A DesiredCourse (compass rad, m, m/s) as an ``$OMS`` sentence (deg true, ft, kn)."""
    heading = float(units.heading_deg_text(course.heading))
    depth_ft = units.metres_to_feet(max(0.0, course.depth))
    speed_kn = units.mps_to_knots(max(0.0, course.speed))
    return nmea.build_oms(heading, depth_ft, max_pitch_deg, speed_kn, timeout_s)


class Iver2Vehicle:
    """Backseat side of the Remote Helm protocol behind :class:`VehicleInterface`.

    ``oms_timeout_s`` is the timeout written into each ``$OMS`` (the frontseat takes control
    back when it passes); the command is refreshed every third of it. ``poll_interval_s`` is
    vehicle time between ``$OSD`` requests. ``stale_after_s`` flags ``link_stale``.
    ``sensor_name`` selects which ``$PNEST`` value is the vehicle's plume reading (None: any).
    """

    def __init__(self, link: ByteLink, *, frame: LocalFrame, stale_after_s: float = 10.0,
                 oms_timeout_s: int = 5, max_pitch_deg: float = 45.0, poll_interval_s: float = 1.0,
                 sensor_name: str | None = None, first_data_wall_s: float = 5.0,
                 min_silence_wall_s: float = 0.2, resend_wall_s: float = 1.0) -> None:
        self.link = link
        self.frame = frame
        self.stale_after_s = stale_after_s
        self.oms_timeout_s = max(1, int(oms_timeout_s))
        self.max_pitch_deg = max_pitch_deg
        self.poll_interval_s = poll_interval_s
        self.sensor_name = sensor_name
        self.first_data_wall_s = first_data_wall_s
        self.min_silence_wall_s = min_silence_wall_s
        self.resend_wall_s = resend_wall_s
        self.link_status = LinkStatus()
        self.clock = VehicleClock()
        self.framer = nmea.LineFramer()
        self._connected = True
        self._tx = bytearray()
        self._next_reconnect_wall = 0.0
        # navigated state as last reported
        self._x = self._y = math.nan
        self._depth = math.nan
        self._heading = math.nan
        self._declination = 0.0
        self._speed = math.nan
        self._altitude = math.nan
        self._battery_wh = math.nan
        self._battery_capacity_wh = math.nan
        self._mode = ""
        self._frontseat_error = ""
        self._gps_valid = False
        self._last_fix_t = -math.inf
        self._reading = math.nan
        self._reading_t = -math.inf
        self._ack_errors: dict[int, int] = {}
        self._bad_values_said = False  # error 20 reported since the last accept
        self._osi_depth = False
        self._srp_active = False
        self._leak = False  # the last $OPI reported a leak
        self._paused = False  # $OMS withheld: the frontseat is in control
        # what was sent and awaits its ACK, oldest first:
        # (ACK type, $OMS depth m or NaN for $OSD, wall time sent s)
        self._awaiting: deque[tuple[int, float, float]] = deque()
        self._ack_round_trip_wall = math.nan  # s, smoothed over ACKs that could answer only one command
        self._max_accepted_depth = 0.0
        self._refusals: dict[float, int] = {}  # refused depth (m, to 0.1) -> times refused
        self.banned_depth = math.inf  # a depth refused MAX_REFUSALS times: this deep or deeper is not asked
        self.depth_ceiling = math.inf  # what such commands are clamped to: a probe, then the deepest accepted
        self._wanted: DesiredCourse | None = None  # the course asked for, before any clamp
        self._messages: list[str] = []
        self._stopped = False
        self._last_heard_t = -math.inf
        self._have_position = False
        # scheduling (mission time t, wall w)
        self._tick_t: float | None = None
        self._returned_t = -math.inf
        self._poll_outstanding = False
        self._poll_wall = -math.inf
        self._last_rx_wall = -math.inf  # wall time of the last good sentence
        self._last_reply_t = -math.inf
        self._replies = 0
        self._course: DesiredCourse | None = None
        self._oms: bytes | None = None
        self._oms_t = -math.inf
        self._oms_wall = -math.inf

    # -- VehicleInterface ----------------------------------------------------------------------
    def wait_for_tick(self, period_s: float) -> VehicleState:
        """Read the frontseat until its clock is ``period_s`` past the previous tick, or until a
        wall-clock limit passes (then the last state is returned with a growing ``state_age_s``)."""
        period_s = max(0.0, float(period_s)) if math.isfinite(period_s) else 1.0
        start = wall_clock()
        if self._tick_t is None:
            target = None
            limit = start + self.first_data_wall_s
        else:
            target = self._returned_t + period_s
            limit = start + max(self.min_silence_wall_s, min(2.0 * self.clock.wall_seconds(period_s),
                                                             2.0 * period_s + 1.0))
        prev_t = self._returned_t
        tolerance = min(0.1 * period_s, 0.1)
        while True:
            now = wall_clock()
            if self._have_position and self._last_heard_t > prev_t and (
                    self._last_heard_t >= target - tolerance if target is not None
                    else self._replies >= PRIME_REPLIES):
                t = self._last_heard_t
                break
            if now >= limit:
                if target is None and self._have_position:
                    t = self._last_heard_t  # the first tick: take what has arrived
                else:
                    t = self.clock.now(now) if target is None else max(target, self.clock.now(now))
                break
            self._service(now, target)
            self._pump(min(limit - now, self._next_service_in(now, target), 0.05))
        self._tick_t = t
        self._returned_t = t
        return self._state(t, prev_t)

    def command(self, course: DesiredCourse) -> None:
        """Steer: send ``$OMS`` now if the course changed; it is refreshed inside its timeout."""
        if not all(math.isfinite(v) for v in (course.heading, course.depth, course.speed)):
            self.link_status.extra["bad_course"] = self.link_status.extra.get("bad_course", 0) + 1
            return
        if self._stopped:
            return
        self._wanted = course
        if course.depth >= self.banned_depth - 0.05:
            self._count("depth_commands_clamped")
            course = DesiredCourse(course.heading, self.depth_ceiling, course.speed)
        self._course = course
        sentence = oms_for_course(course, self.max_pitch_deg, self.oms_timeout_s)
        now = wall_clock()
        if sentence != self._oms:
            self._oms = sentence
            self._send_oms(now)
        else:
            self._service(now, None)

    def safe_stop(self, reason: str = "") -> None:
        """Send one surfacing ``$OMS`` (depth 0, speed 0, current heading) and stop refreshing
        it: when its timeout passes the frontseat takes control back (its own mission or park).
        A frontseat already in control is sent nothing."""
        if self._stopped or not self._connected:
            return
        self._stopped = True
        if not self._may_command():
            return
        heading = self._heading if math.isfinite(self._heading) else 0.0
        self._oms = oms_for_course(DesiredCourse(heading, 0.0, 0.0), self.max_pitch_deg, self.oms_timeout_s)
        self._send_oms(wall_clock())
        self._oms = None  # no refresh: the frontseat's timeout hands control back
        self._flush()

    def close(self) -> None:
        """Close the link (the frontseat takes control back when the ``$OMS`` timeout passes)."""
        self._flush()
        self.link.close()
        self._connected = False

    # -- bytes in --------------------------------------------------------------------------------
    def handle_bytes(self, data: bytes, wall: float | None = None) -> None:
        """Feed received bytes; every complete sentence updates the state. Never raises."""
        wall = wall_clock() if wall is None else wall
        before = (self.framer.truncated, self.framer.overlong)
        for line in self.framer.feed(data):
            self.handle_line(line, wall)
        self.link_status.garbled += (self.framer.truncated - before[0]) + (self.framer.overlong - before[1])
        self.link_status.extra["noise_bytes"] = self.framer.noise_bytes

    def handle_line(self, line: bytes, wall: float) -> None:
        """One framed line: parse, count, apply. Never raises."""
        try:
            record = nmea.parse_sentence(line)
        except nmea.ChecksumError:
            self.link_status.checksum_errors += 1
            return
        except nmea.NmeaError:
            self.link_status.garbled += 1
            return
        try:
            self._apply(record, wall)
        except (ValueError, ArithmeticError):  # a value in range for the parser but not for us
            self.link_status.garbled += 1
            return
        self.link_status.sentences_ok += 1
        self._last_rx_wall = wall

    def _apply(self, rec: nmea.Sentence, wall: float) -> None:
        if isinstance(rec, nmea.Gprmc):
            if rec.utc_s is not None:
                leaps_before = self.clock.jumped_stamps
                self.clock.observe(rec.utc_s, wall)
                if self.clock.jumped_stamps > leaps_before:
                    # dated far ahead of the frontseat's clock: a corrupt sentence, not time passing
                    self._count("clock_leaps")
                    return
            t = self.clock.now(wall)
            self._gps_valid = rec.valid
            if rec.valid:
                self._last_fix_t = t
            self._heard(t)
            return
        t = self.clock.now(wall)
        if isinstance(rec, nmea.Osi):
            self._mode = rec.mode
            self._frontseat_error = rec.error
            if rec.lat == 0.0 and rec.lon == 0.0:
                self._count("no_origin_positions")  # 0/0: no navigation solution, not a position
            elif rec.lat is not None and rec.lon is not None:
                x, y = self.frame.to_local(rec.lat, rec.lon)
                if math.isfinite(float(x)) and math.isfinite(float(y)):
                    self._x, self._y = float(x), float(y)
                    self._have_position = True
            if rec.speed_kn is not None:
                self._speed = units.knots_to_mps(rec.speed_kn)
            if rec.declination_deg is not None:
                self._declination = rec.declination_deg
            if rec.true_heading_deg is not None:
                self._heading = units.heading_deg_to_rad(rec.true_heading_deg)
            if rec.depth_ft is not None:  # corrected depth from surface, as goby3 reads it
                self._depth = units.feet_to_metres(rec.depth_ft)
                self._osi_depth = True
            self._srp_active = rec.safety_return_active  # field 16 (goby3) or 17 (Iver3)
            self._note_control()
            if rec.altimeter_ft is not None and rec.altimeter_ft > 0:
                self._altitude = units.feet_to_metres(rec.altimeter_ft)
            self._poll_outstanding = False
            self._last_reply_t = t
            self._replies += 1
            self._heard(t)
        elif isinstance(rec, nmea.Compass):
            if rec.depth_ft is not None and not self._osi_depth:  # raw depth only until OSI gives one
                self._depth = units.feet_to_metres(rec.depth_ft)
            if rec.heading_deg is not None and math.isnan(self._heading):
                self._heading = units.heading_deg_to_rad(rec.heading_deg + self._declination)
            self._heard(t)
        elif isinstance(rec, nmea.Opi):
            self._leak = rec.leaking
            if rec.wh_remaining is not None:
                self._battery_wh = rec.wh_remaining
                if rec.percent is not None and rec.percent > 0:
                    self._battery_capacity_wh = rec.wh_remaining * 100.0 / rec.percent
            self._heard(t)
        elif isinstance(rec, nmea.Dvl):
            if rec.altitude is not None and rec.altitude > 0:
                self._altitude = units.feet_to_metres(rec.altitude)
        elif isinstance(rec, nmea.Ack):
            answered = self._answered(rec.msg_type, wall)
            if rec.msg_type == ACK_OMS and answered is not None:
                self._oms_answered(answered, rec.status, rec.error)
            if rec.status == 0:
                self._ack_errors.pop(rec.msg_type, None)
            else:
                self._ack_errors[rec.msg_type] = rec.error
                self.link_status.rejected_commands += 1
        elif isinstance(rec, nmea.SensorValue):
            if self.sensor_name is None or rec.name == self.sensor_name:
                self._reading, self._reading_t = rec.value, t

    def _answered(self, msg_type: int, wall: float) -> float | None:
        """Which command an ACK of ``msg_type`` arriving at ``wall`` answers (its depth, m; NaN
        for an ``$OSD``), None when none awaits one. The frontseat answers in order, so it is the
        oldest of that type still waiting, and the commands sent before it lost their ACK. A
        command of that type waiting longer than an ACK takes (:data:`ACK_LATE_WALL_S`, or four
        round trips) while a later one waits too lost its ACK as well: this keeps the pairing
        when the ``$ACK,8`` that would resynchronise it is lost, or never sent. The lost are
        forgotten and counted (``oms_ack_lost``, ``osd_ack_lost``)."""
        if msg_type not in (ACK_OSD, ACK_OMS):
            return None
        waiting = sum(kind == msg_type for kind, _, _ in self._awaiting)
        if not waiting:
            self._count("acks_unmatched")
            return None
        rtt = self._ack_round_trip_wall
        late_s = max(ACK_LATE_WALL_S, 4.0 * rtt) if math.isfinite(rtt) else ACK_LATE_WALL_S
        while True:
            kind, depth, sent = self._awaiting.popleft()
            if kind == msg_type:
                waiting -= 1
                if waiting and wall - sent > late_s:
                    self._count_lost_ack(kind)
                    continue
                if not waiting and wall >= sent:  # only this one could be answered: time the trip
                    trip = wall - sent
                    self._ack_round_trip_wall = trip if not math.isfinite(rtt) else 0.75 * rtt + 0.25 * trip
                return depth
            self._count_lost_ack(kind)

    def _await(self, kind: int, now: float, depth: float = math.nan) -> None:
        if len(self._awaiting) >= MAX_AWAITING:
            lost, _, _ = self._awaiting.popleft()
            self._count_lost_ack(lost)
        self._awaiting.append((kind, depth, now))

    def _count_lost_ack(self, kind: int) -> None:
        self._count("oms_ack_lost" if kind == ACK_OMS else "osd_ack_lost")

    def _oms_answered(self, depth: float, status: int, error: int) -> None:
        """Learn the frontseat's depth limit from its answers (only status 0 accepts, and only
        errors in :data:`DEPTH_REFUSAL_ERRORS` refuse a depth). A depth deeper than any it accepted and
        refused :data:`MAX_REFUSALS` times is not asked again: commands that deep or deeper are
        clamped. The depths between the deepest accepted (0 m if none) and the refused one are
        then probed by bisection, each probe accepted once or refused three times, until the two
        are within :data:`PROBE_GAP_M`; from then on the clamp is the deepest accepted.
        Shallower commands are still tried, and may be refused three times in their turn. A
        refused depth, and each new probe, is asked at once, so the limit is found in a few
        round trips, before the last accepted ``$OMS`` times out."""
        if status == 0:
            self._bad_values_said = False
            if self._max_accepted_depth < depth < self.banned_depth - 0.05:
                self._max_accepted_depth = depth
                if self.banned_depth < math.inf:
                    self._clamp_again(f"frontseat accepted {depth:.1f} m", refused=False)
            return
        if error == ACK_BAD_OMS_VALUES and not self._bad_values_said:
            self._bad_values_said = True
            self._count("oms_bad_values")
            self._messages.append("frontseat refused $OMS for its values (ACK error 20, bad OMS values; it names no "
                                  "field: a speed above the vehicle's limit is one): the course is not flown")
        if error not in DEPTH_REFUSAL_ERRORS:
            return  # refused, but not for its depth
        if depth <= self._max_accepted_depth + 0.05 or depth >= self.banned_depth - 0.05:
            return  # refused for another reason (mode, a safety stop), or sent before the clamp
        key = round(depth, 1)
        self._refusals[key] = times = self._refusals.get(key, 0) + 1
        if times >= MAX_REFUSALS:
            self.banned_depth = depth
            self._count("depth_clamped")
            self._clamp_again(f"frontseat refused depth {depth:.1f} m {times} times", refused=True)
        self._oms_t = self._oms_wall = -math.inf  # ask again at once

    def _clamp_again(self, why: str, refused: bool) -> None:
        """The limit moved (``why``; ``refused``: a new banned depth, else a deeper accept): the
        next probe, half way between the deepest accepted and the banned depth, or once they are
        close the deepest accepted. Say so (not for every accepted probe) and fly it at once."""
        low, high = self._max_accepted_depth, self.banned_depth
        if high - low >= PROBE_GAP_M:
            self.depth_ceiling = 0.5 * (low + high)
            self._count("depth_probes")
            if refused:
                self._messages.append(f"{why}: probing between {low:.1f} m, the deepest it accepted, "
                                      f"and {high:.1f} m")
        else:
            self.depth_ceiling = low
            self._messages.append(f"{why}: depths from {high:.1f} m clamped to {low:.1f} m, the deepest it accepted")
        wanted = self._wanted
        if wanted is not None and self._oms is not None and not self._stopped \
                and wanted.depth >= high - 0.05:
            self._course = DesiredCourse(wanted.heading, self.depth_ceiling, wanted.speed)
            self._oms = oms_for_course(self._course, self.max_pitch_deg, self.oms_timeout_s)
            self._oms_t = self._oms_wall = -math.inf

    def _may_command(self) -> bool:
        """True while the frontseat takes ``$OMS``: an accepting OSI mode, no safety return path
        and no safety error code (a rule that fired, such as ``Srp`` or ``Sed``, leaves the
        vehicle to the frontseat whatever its mode letter says)."""
        return self._mode in ACCEPTING_MODES and not self._srp_active and not self._safety_error

    @property
    def _safety_error(self) -> str:
        """The OSI error code of a frontseat safety rule that fired ("" for none: N or empty)."""
        return "" if self._frontseat_error in ("", "N") else self._frontseat_error

    def _note_control(self) -> None:
        """After an OSI: pause ``$OMS`` when the frontseat took control, resume when it hands back."""
        if self._may_command() == (not self._paused):
            return
        self._paused = not self._paused
        why = (f"mode {self._mode or '(none)'}" + (", safety return path" if self._srp_active else "")
               + (f", error {self._safety_error}" if self._safety_error else ""))
        if self._paused:
            self._count("oms_paused")
            self._messages.append(f"frontseat in control ({why}): $OMS withheld")
        else:
            self._oms_t = self._oms_wall = -math.inf  # the last course goes out at once
            self._messages.append(f"frontseat takes commands again ({why}): $OMS resumed")

    def _heard(self, t: float) -> None:
        self._last_heard_t = max(self._last_heard_t, t)

    # -- bytes out and timing --------------------------------------------------------------------
    def _pump(self, timeout: float) -> None:
        """Wait up to ``timeout`` wall seconds for bytes, then read what is there."""
        if not self._connected:
            return _sleep(timeout)
        try:
            fd = self.link.fileno()
            readable, _, _ = select.select([fd], [], [], max(0.0, timeout))
            if readable:
                self.handle_bytes(self.link.read_available())
        except (LinkClosed, OSError, ValueError) as exc:
            if isinstance(exc, OSError) and exc.errno == errno.EINTR:
                return
            self._link_lost()

    def _service(self, now: float, target: float | None) -> None:
        """Reconnect, poll with $OSD and refresh $OMS when due."""
        if not self._connected:
            if now >= self._next_reconnect_wall:
                self._next_reconnect_wall = now + 1.0
                if self.link.reopen():
                    self._connected = True
                    self._tx.clear()
                    self._awaiting.clear()
                    self._poll_outstanding = False
                    self._count("reconnects")
            if not self._connected:
                return
        self._flush()
        if self._poll_due(now, target):
            self._send_osd(now)
        if self._oms is not None and self._may_command():
            refresh = self.oms_timeout_s / 3.0
            due = (self.clock.now(now) - self._oms_t >= refresh
                   or now - self._oms_wall >= self.clock.wall_seconds(refresh))
            if due and now - self._last_rx_wall >= self.resend_wall_s:
                # the frontseat has not answered for a second: refresh no faster than the polls,
                # so a stalled frontseat is not handed a burst of stale commands when it wakes
                due = now - self._oms_wall >= self.resend_wall_s
            if due:
                self._send_oms(now)

    def _poll_due(self, now: float, target: float | None) -> bool:
        if self._poll_outstanding:
            return now - self._poll_wall >= self.resend_wall_s  # reply lost: ask again
        if self._replies < PRIME_REPLIES:  # a few quick polls measure the clock rate
            return now - self._poll_wall >= PRIME_GAP_WALL_S
        if now - self._poll_wall >= self.resend_wall_s:
            return True  # on the wall clock too: a clock estimate that lags cannot stop the polls
        due_t = self._last_reply_t + self.poll_interval_s
        if target is not None:
            due_t = min(due_t, target)
        return self.clock.now(now) >= due_t

    def _next_service_in(self, now: float, target: float | None) -> float:
        """Wall seconds until the next poll or refresh may be due (a bound for select)."""
        if self._poll_outstanding or self._replies < PRIME_REPLIES:
            return 0.02
        due_t = self._last_reply_t + self.poll_interval_s
        if target is not None:
            due_t = min(due_t, target)
        if self._oms is not None and self._may_command():
            due_t = min(due_t, self._oms_t + self.oms_timeout_s / 3.0)
        wait = min(self.clock.wall_seconds(due_t - self.clock.now(now)), self._poll_wall + self.resend_wall_s - now)
        return max(0.0005, wait)

    def _send_osd(self, now: float) -> None:
        self._poll_outstanding = True
        self._poll_wall = now
        if self._send(nmea.build_osd("GCSPD")):  # D: the $DVL this driver reads
            self._await(ACK_OSD, now)
        self._count("osd_sent")

    def _send_oms(self, now: float) -> None:
        """Send the current ``$OMS``. If an earlier one still awaits its ACK, an ``$OSD`` goes
        first: its ``$ACK,8`` tells which of the two a lost ACK belonged to."""
        if self._oms is None or not self._connected or not self._may_command():
            return
        if any(kind == ACK_OMS for kind, _, _ in self._awaiting):
            self._send_osd(now)
        if self._send(self._oms):
            fields = self._oms.split(b"*")[0].split(b",")
            self._await(ACK_OMS, now, units.feet_to_metres(float(fields[2])))
        self._oms_t, self._oms_wall = self.clock.now(now), now
        self._count("oms_sent")

    def _send(self, data: bytes) -> bool:
        if len(self._tx) + len(data) > TX_BUFFER_LIMIT:
            self._count("tx_dropped")
            return False
        self._tx += data
        self._count("sent")
        self._flush()
        return True

    def _flush(self) -> None:
        if not self._tx or not self._connected:
            return
        try:
            sent = self.link.write(bytes(self._tx))
            del self._tx[:sent]
        except (LinkClosed, OSError):
            self._link_lost()

    def _link_lost(self) -> None:
        if self._connected:
            self._count("disconnects")
        self._connected = False
        self._poll_outstanding = False
        self.link.close()

    def _count(self, key: str) -> None:
        self.link_status.extra[key] = self.link_status.extra.get(key, 0) + 1

    # -- state out -------------------------------------------------------------------------------
    def _state(self, t: float, prev_t: float) -> VehicleState:
        age = t - self._last_heard_t if self._last_heard_t > -math.inf else math.inf
        fix_age = t - self._last_fix_t
        faults = [f"ack_error_{err}" for err in sorted(set(self._ack_errors.values()))]
        if self._safety_error:
            faults.append(f"frontseat_error_{self._safety_error}")
        if age > self.stale_after_s:
            faults.append("link_stale")
        if not self._connected:
            faults.append("link_down")
        if self._srp_active:
            faults.append("frontseat_safety_return")
        if self._leak or self._frontseat_error == "Sle":
            faults.append("frontseat_leak")
        if self.depth_ceiling < math.inf:
            faults.append("depth_clamped")
        messages, self._messages = tuple(self._messages), []
        return VehicleState(
            time_s=t, x=self._x, y=self._y, depth=self._depth,
            heading=self._heading if math.isfinite(self._heading) else 0.0,
            speed=self._speed if math.isfinite(self._speed) else 0.0, altitude=self._altitude,
            reading=self._reading if self._reading_t > prev_t else math.nan,
            battery_wh=self._battery_wh, battery_capacity_wh=self._battery_capacity_wh,
            gps_fix=self._gps_valid and fix_age <= 1.5 and self._depth <= GPS_SURFACE_DEPTH_M,
            gps_fix_age_s=fix_age, state_age_s=age,
            accepts_commands=self._may_command() and age <= self.stale_after_s,
            faults=tuple(faults), messages=messages)

    @property
    def mode(self) -> str:
        """The frontseat's last reported OSI mode ("" before any)."""
        return self._mode


def _sleep(seconds: float) -> None:
    if seconds > 0:
        select.select([], [], [], seconds)
