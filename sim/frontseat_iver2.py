"""An Iver2 frontseat emulator: the simulated vehicle speaking Remote Helm over TCP or a pty.

It plays the OceanServer side: answers ``$OSD`` with ``$ACK,8`` and the requested ``$GPRMC``,
``$C``, ``$OSI`` (field 16: safety return path active, 0, as goby3 reads it), ``$OPI`` and ``$DVL`` (plus ``$PNEST`` plume values in vehicle-sensor mode), obeys
``$OMS`` while they keep arriving inside their timeout (OSI mode ``A``), and enforces its own
safety rules, which refuse commands with ``$ACK,9,1,26`` ("safety rule engaged"):

* a commanded depth beyond ``max_depth_m`` is refused; exceeding it aborts (error ``Sed``);
* after ``time_limit_s`` of mission the vehicle aborts (error ``Stl``): it surfaces and stops,
  and every later command is refused.

When ``$OMS`` stop arriving, control goes back to the frontseat's own mission (mode ``W``:
return to the launch point at the surface), as the public drivers read the protocol; or, with
``on_timeout="park"``, it first parks at the surface for ``park_time_s`` (mode ``P``), as a
frontseat mission with a park waypoint would. In ``P``, and in ``S`` without a safety
error, the frontseat is in control: an ``$OMS`` is not acted on and not answered (the notes give
no answer for it; error 26 is for safety rules only).

Simulated time runs ``time_warp`` times faster than wall time; GPRMC carries that clock (with
status V while there is no fix), which is the clock the backseat follows.

Run ``python -m sim.frontseat_iver2 --help`` (or ``nestsearch frontseat iver2``).
"""

from __future__ import annotations

import argparse
import calendar
import math
import os
import select
import socket
import sys
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

from autonomy.argtypes import bounded
from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles import nmea, units
from autonomy.vehicles.base import DesiredCourse
from sim.emulator import TimeWarpedEmulator
from sim.plume import PlumeField
from sim.vehicle import SimVehicle

#: the emulator's clock starts at the paper's second deployment day, 2019-06-05 14:00 UTC
DEFAULT_EPOCH_UTC_S = float(calendar.timegm((2019, 6, 5, 14, 0, 0, 0, 0, 0)))


def _default_mission_origin() -> tuple[float, float, tuple[float, float]]:
    """The default mission's origin (lat, lon deg) and start (x, y m): a rehearsal against an
    emulator started with no options begins where ``nestsearch run`` expects the vehicle."""
    import tomllib
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "trees" / "chesapeake_2019.toml"
    try:
        m = tomllib.loads(path.read_text(encoding="utf-8"))["mission"]
        start = m["start"]
        return float(m["origin"]["lat"]), float(m["origin"]["lon"]), (float(start[0]), float(start[1]))
    except (OSError, KeyError, TypeError, ValueError, tomllib.TOMLDecodeError):
        return 38.6950, -76.5270, (750.0, 320.0)  # the same values, should the file be missing


DEFAULT_LAT0, DEFAULT_LON0, DEFAULT_START = _default_mission_origin()
OUT_BUFFER_LIMIT = 256 * 1024



@dataclass(frozen=True)
class FrontseatRules:
    """The frontseat's own rules. Depth in m, times in s of vehicle time.

    ``on_timeout`` is what happens when ``$OMS`` lapse: "mission" (the frontseat's own mission
    at once: what the Remote Helm notes describe) or "park" (surface and hold for
    ``park_time_s``, then the frontseat mission).
    The frontseat mission returns to the launch point at ``home_speed_mps`` and holds there.
    """

    max_depth_m: float = 30.0
    time_limit_s: float = 4.0 * 3600.0
    on_timeout: str = "mission"
    park_time_s: float = 60.0
    home_speed_mps: float = 1.0
    max_speed_kn: float = 5.0


class Iver2Frontseat(TimeWarpedEmulator):
    """The emulator; ``start()`` runs it in a thread, ``stop()`` ends it.

    ``transport`` "tcp" listens on ``host:port`` (0 picks a free port; see ``port``);
    "pty" opens a pseudo-terminal whose device is ``pty_path`` (the serial path).
    ``plume`` set means vehicle-sensor mode: ``$PNEST,<sensor_name>,value`` in every reply.
    """

    def __init__(self, vehicle: SimVehicle, *, frame: LocalFrame, time_warp: float = 1.0,
                 transport: str = "tcp", host: str = "127.0.0.1", port: int = 0,
                 rules: FrontseatRules = FrontseatRules(), step_s: float = 0.5,
                 epoch_utc_s: float = DEFAULT_EPOCH_UTC_S, plume: PlumeField | None = None,
                 sensor_name: str = "PLUME", declination_deg: float = -11.0,
                 start_mode: str = "W", say: Callable[[str], None] | None = None) -> None:
        self.say = say or (lambda text: None)  # the command line prints what happens to the link
        if transport not in ("tcp", "pty"):
            raise ValueError(f"transport must be tcp or pty, not {transport!r}")
        if not time_warp > 0 or not math.isfinite(time_warp):
            raise UserError(f"--time-warp must be a positive number, got {time_warp}")
        self.vehicle = vehicle
        self.frame = frame
        self.time_warp = float(time_warp)
        self.transport = transport
        self.rules = rules
        self.step_s = step_s
        self.epoch_utc_s = epoch_utc_s
        self.declination_deg = declination_deg
        self.sensor_name = sensor_name
        if plume is not None:
            self.vehicle.plume = plume
        self.report_plume = self.vehicle.plume is not None
        self.home_xy = (vehicle.body.x, vehicle.body.y)
        self.mode = start_mode
        self.error = "N"
        self.silent = False
        self.stats: dict[str, int] = {"osd": 0, "oms": 0, "oms_refused": 0, "oms_too_deep": 0, "oms_ignored": 0,
                                      "bad_checksum": 0,
                                      "handovers": 0, "clients": 0, "dropped_out_bytes": 0,
                                      "backseats_replaced": 0}
        self._mission_start_s = vehicle.time_s
        self._oms_course: DesiredCourse | None = None
        self._oms_deadline_s = -math.inf
        self._park_until_s = -math.inf
        self._framer = nmea.LineFramer()
        self._out = bytearray()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._inject: list[bytes] = []
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self.pty_path: str | None = None
        self.port = 0
        if transport == "tcp":
            listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                listener.bind((host, port))
            except OSError as exc:
                listener.close()
                raise UserError(f"frontseat emulator: cannot listen on {host}:{port}: {exc.strerror}") from None
            listener.listen(1)
            listener.setblocking(False)
            self._listener = listener
            self.host, self.port = listener.getsockname()[:2]
        else:
            master, slave = os.openpty()
            tty.setraw(slave)  # no echo, no line editing: a clean byte pipe like RS-232
            os.set_blocking(master, False)
            self._master_fd, self._slave_fd = master, slave
            self.pty_path = os.ttyname(slave)
            self.host = ""

    # -- public ----------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """The vehicle URL a backseat connects with."""
        if self.transport == "tcp":
            return f"iver2+tcp://{self.host}:{self.port}"
        return f"iver2+serial://{self.pty_path}?baud=19200"

    @property
    def time_s(self) -> float:
        """Simulation time (s)."""
        return self.vehicle.time_s

    thread_name = "iver2-frontseat"

    def _close(self) -> None:
        """Close the listener / pty."""
        for sock in (self._client, self._listener):
            if sock is not None:
                sock.close()
        for fd in (self._master_fd, self._slave_fd):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._client = self._listener = None
        self._master_fd = self._slave_fd = None

    # -- loop -----------------------------------------------------------------------------------
    def _deliver(self, data: bytes) -> None:
        self._queue(data, force=True)

    def _io(self, wait: float) -> None:
        readers: list[int] = []
        if self._listener is not None:
            readers.append(self._listener.fileno())
        conn = self._conn_fd()
        if conn is not None:
            readers.append(conn)
        writers = [conn] if conn is not None and self._out else []
        try:
            readable, writable, _ = select.select(readers, writers, [], wait)
        except (OSError, ValueError):
            return
        if self._listener is not None and self._listener.fileno() in readable:
            self._accept()
        if conn is not None and conn in readable:
            data = self._read(conn)
            if data:
                for line in self._framer.feed(data):
                    self._handle(line)
        if conn is not None and (conn in writable or self._out):
            self._write()

    def _conn_fd(self) -> int | None:
        if self._client is not None:
            return self._client.fileno()
        return self._master_fd

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            client, addr = self._listener.accept()
        except OSError:
            return
        if self._client is not None:  # one backseat at a time, as on the serial port
            self.stats["backseats_replaced"] += 1
            self.say(f"iver2 frontseat emulator: a backseat connected from {addr[0]}:{addr[1]}; the one "
                     "before it is dropped (one backseat at a time)")
            self._client.close()
        else:
            self.say(f"iver2 frontseat emulator: backseat connected from {addr[0]}:{addr[1]}")
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = client
        self._out.clear()
        self._framer = nmea.LineFramer()
        self.stats["clients"] += 1

    def _read(self, fd: int) -> bytes:
        try:
            data = os.read(fd, 65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data and self._client is not None:  # the backseat hung up
            self._client.close()
            self._client = None
            self._out.clear()
        return data

    def _write(self) -> None:
        fd = self._conn_fd()
        if fd is None or not self._out:
            return
        try:
            sent = os.write(fd, bytes(self._out))
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._out.clear()
            return
        del self._out[:sent]

    def _queue(self, data: bytes, force: bool = False) -> None:
        if self._conn_fd() is None or (self.silent and not force):
            return
        if len(self._out) + len(data) > OUT_BUFFER_LIMIT:  # nobody reads: the line overflows
            self.stats["dropped_out_bytes"] += len(data)
            return
        self._out += data

    # -- vehicle logic -----------------------------------------------------------------------------
    def _step(self) -> None:
        v, r = self.vehicle, self.rules
        t = v.time_s
        if self.error == "N":
            if t - self._mission_start_s >= r.time_limit_s and self.mode != "S":
                self._abort("Stl")
            elif v.body.depth > r.max_depth_m + 0.5:
                self._abort("Sed")
        if self.mode == "A" and t > self._oms_deadline_s:
            self.stats["handovers"] += 1
            self._oms_course = None
            if r.on_timeout == "park":
                self.mode, self._park_until_s = "P", t + r.park_time_s
            else:
                self.mode = "W"
        if self.mode == "P" and t >= self._park_until_s:
            self.mode = "W"
        v.command(self._course())
        v.wait_for_tick(self.step_s)

    def _course(self) -> DesiredCourse:
        if self.mode == "A" and self._oms_course is not None:
            return self._oms_course
        if self.mode == "W":  # the frontseat's own mission: home at the surface, then hold
            v = self.vehicle
            dx, dy = self.home_xy[0] - v.nav_x, self.home_xy[1] - v.nav_y
            if math.hypot(dx, dy) > 15.0:
                return DesiredCourse(math.atan2(dx, dy) % (2 * math.pi), 0.0, self.rules.home_speed_mps)
        return DesiredCourse.stop(0.0)

    def _abort(self, code: str) -> None:
        self.error, self.mode = code, "S"
        self._oms_course = None

    def _handle(self, line: bytes) -> None:
        try:
            rec = nmea.parse_sentence(line)
        except nmea.ChecksumError:
            self.stats["bad_checksum"] += 1
            return
        except nmea.NmeaError:
            return
        if isinstance(rec, nmea.Osd):
            self.stats["osd"] += 1
            self._queue(nmea.build_ack(8, 0, 0))
            self._reply(rec.flags)
        elif isinstance(rec, nmea.Oms):
            self._handle_oms(rec)
        elif isinstance(rec, nmea.Omstop):
            self.mode, self._oms_course = "S", None
            self._queue(nmea.build_ack(1, 0, 0))
        elif isinstance(rec, nmea.Omstart):
            if self.error != "N":
                self._queue(nmea.build_ack(3, 1, 26))
            else:
                self.mode, self._mission_start_s = "W", self.vehicle.time_s
                self._queue(nmea.build_ack(3, 0, 0))

    def _handle_oms(self, rec: nmea.Oms) -> None:
        self.stats["oms"] += 1
        if self.mode not in ("W", "A", "N") and self.error == "N":  # parked or stopped: in control
            self.stats["oms_ignored"] += 1
            return
        valid = (0.0 <= rec.heading_deg < 360.0 and rec.depth_ft >= 0.0 and 0.0 <= rec.speed_kn
                 <= self.rules.max_speed_kn and 0.0 < rec.max_pitch_deg <= 90.0 and rec.timeout_s > 0)
        if not valid:
            self.stats["oms_refused"] += 1
            self._queue(nmea.build_ack(9, 1, 20))
            return
        depth_m = units.feet_to_metres(rec.depth_ft)
        if self.error != "N" or depth_m > self.rules.max_depth_m:
            self.stats["oms_refused"] += 1
            if depth_m > self.rules.max_depth_m:
                self.stats["oms_too_deep"] += 1
            self._queue(nmea.build_ack(9, 1, 26))
            return
        self._oms_course = DesiredCourse(units.heading_deg_to_rad(rec.heading_deg), depth_m,
                                         units.knots_to_mps(rec.speed_kn))
        self._oms_deadline_s = self.vehicle.time_s + rec.timeout_s
        self.mode = "A"
        self._queue(nmea.build_ack(9, 0, 0))

    def _reply(self, flags: frozenset[str]) -> None:
        v = self.vehicle
        s, b = v.state(), v.body
        heading_true = units.heading_rad_to_deg(b.heading)
        depth_ft = units.metres_to_feet(b.depth)
        if "G" in flags:
            fixed = b.depth < v.nav.gps_depth_m and s.gps_fix_age_s <= 1.0
            lat, lon = self.frame.to_geodetic(b.x, b.y)
            self._queue(nmea.build_gprmc(self.epoch_utc_s + v.time_s, lat=float(lat), lon=float(lon),
                                         valid=fixed, speed_kn=units.mps_to_knots(b.speed),
                                         course_deg=heading_true))
        if "C" in flags:
            magnetic = (heading_true - self.declination_deg) % 360.0
            self._queue(nmea.build_compass(magnetic, 0.0, 0.0, 20.0, depth_ft))
        if "S" in flags:
            lat, lon = self.frame.to_geodetic(s.x, s.y)
            park = max(0.0, self._park_until_s - v.time_s) if self.mode == "P" else None
            remaining = max(0.0, self.rules.time_limit_s - (v.time_s - self._mission_start_s))
            self._queue(nmea.build_osi(
                mode=self.mode, lat=float(lat), lon=float(lon), speed_kn=units.mps_to_knots(b.speed),
                error=self.error, park_time_s=park, declination_deg=self.declination_deg,
                mission="nestsearch-backseat", remaining_time=remaining,
                true_heading_deg=heading_true, depth_ft=depth_ft, srp_active=False))
        if "P" in flags:
            p = v.params
            watts = p.hotel_w + p.propulsion_w_per_m3s3 * b.speed ** 3
            percent = 100.0 * max(0.0, s.battery_wh) / s.battery_capacity_wh
            volts = 13.0 + 3.8 * percent / 100.0
            self._queue(nmea.build_opi(percent, max(0.0, s.battery_wh), watts, volts, watts / volts,
                                       60.0 * max(0.0, s.battery_wh) / watts, "D", "0"))
        if "D" in flags:  # water-relative velocity (ft/s, body x forward), depth and altitude (ft)
            ft_s = units.metres_to_feet(b.speed)
            self._queue(nmea.build_dvl(ft_s, 0.0, 0.0, 0.0, 0.0, depth_ft, 0.0))
        if self.report_plume:
            value = v.read_sensor()
            if math.isfinite(value):
                self._queue(nmea.build_sensor_value(self.sensor_name, value))


# -- command line ---------------------------------------------------------------------------------
def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    return a, b


#: a TCP/UDP port number, 0 (any free port) to 65535
_port = bounded(int, lambda v: 0 <= v <= 65535, "a port number 0..65535")
#: a time warp: a positive, finite factor
_warp = bounded(float, lambda v: math.isfinite(v) and v > 0, "a positive number")


def add_common_arguments(parser: argparse.ArgumentParser, default_port: int) -> None:
    """Arguments both frontseat emulators take."""
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    parser.add_argument("--port", type=_port, default=default_port, help=f"port (default {default_port})")
    parser.add_argument("--time-warp", type=_warp, default=1.0, metavar="K",
                        help="run simulated time K times faster than wall time")
    parser.add_argument("--start", type=_pair, default=DEFAULT_START, metavar="X,Y",
                        help="launch point in the local frame, m (default: the default mission's start)")
    parser.add_argument("--lat0", type=float, default=DEFAULT_LAT0,
                        help="local origin latitude, deg (default: the default mission's origin)")
    parser.add_argument("--lon0", type=float, default=DEFAULT_LON0,
                        help="local origin longitude, deg (default: the default mission's origin)")
    parser.add_argument("--plume-mission", metavar="MISSION.toml",
                        help="report this mission's plume as the vehicle's sensor (vehicle-sensor mode)")
    parser.add_argument("--sensor-name", default="PLUME", help="name of the reported sensor value")
    parser.add_argument("--max-depth", type=float, default=30.0, help="safety rule: max depth, m")
    parser.add_argument("--seed", type=int, default=0, help="simulation random seed")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many wall seconds (default: run until interrupted)")


def load_plume(mission_path: str | None) -> PlumeField | None:
    """The plume world of a mission file, for vehicle-sensor mode (None without a file)."""
    if mission_path is None:
        return None
    try:
        from autonomy.config import load_mission  # the lead's mission loader
    except ImportError:
        raise UserError(f"{mission_path}: this build cannot load mission files yet") from None
    from sim.worlds import attach_world

    return attach_world(load_mission(mission_path))


def run_until_interrupted(emulator: TimeWarpedEmulator, duration: float | None) -> None:
    """Start the emulator and block until Ctrl-C / SIGTERM or ``duration`` wall seconds."""
    emulator.start()
    try:
        end = math.inf if duration is None else time.monotonic() + duration
        while time.monotonic() < end:
            time.sleep(min(0.5, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()


def cli_main(argv: list[str]) -> int:
    """``nestsearch frontseat iver2 [options]``: run the emulator until interrupted."""
    parser = argparse.ArgumentParser(prog="nestsearch frontseat iver2", description=__doc__.split("\n")[0])
    add_common_arguments(parser, default_port=10030)
    parser.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal instead of TCP")
    parser.add_argument("--on-timeout", choices=("mission", "park"), default="mission",
                        help="what the frontseat does when $OMS stop arriving: its own mission at once "
                             "(as the Remote Helm notes say), or park first (default: mission)")
    parser.add_argument("--park-time", type=float, default=60.0, help="park duration with --on-timeout park, s")
    parser.add_argument("--time-limit", type=float, default=4 * 3600.0, help="safety rule: mission time limit, s")
    args = parser.parse_args(argv)
    try:
        plume = load_plume(args.plume_mission)
        frame = LocalFrame(args.lat0, args.lon0)
        rules = FrontseatRules(max_depth_m=args.max_depth, time_limit_s=args.time_limit,
                               on_timeout=args.on_timeout, park_time_s=args.park_time)
        emulator = Iver2Frontseat(SimVehicle(plume, args.start, seed=args.seed), frame=frame,
                                  time_warp=args.time_warp, transport="pty" if args.pty else "tcp",
                                  host=args.host, port=args.port, rules=rules, plume=plume,
                                  sensor_name=args.sensor_name, say=lambda text: print(text, file=sys.stderr, flush=True))
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:  # the port is taken, the address is not this machine's
        print(f"error: cannot serve on {args.host}:{args.port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"iver2 frontseat emulator: connect with --vehicle {emulator.url} "
          f"(time warp {args.time_warp:g}x, {'plume on board' if plume else 'no plume'})", flush=True)
    run_until_interrupted(emulator, args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(sys.argv[1:]))
