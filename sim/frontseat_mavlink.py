"""The simulated vehicle as an ArduSub-style MAVLink submarine on UDP.

It streams HEARTBEAT (MAV_TYPE_SUBMARINE, mode, armed), GLOBAL_POSITION_INT and ATTITUDE at
2 Hz and SYS_STATUS, BATTERY_STATUS, GPS_RAW_INT, SYSTEM_TIME and VFR_HUD at 1 Hz of simulated
time (NAMED_VALUE_FLOAT "PLUME" too in vehicle-sensor mode), and obeys DO_SET_MODE / SET_MODE,
arming, DO_CHANGE_SPEED, SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED (depth) and
SET_ATTITUDE_TARGET (heading) addressed to its system id. Its own rules:

* targets must keep coming: after ``command_timeout_s`` without one, an armed vehicle in
  ALT_HOLD/GUIDED fails safe to SURFACE (speed 0, surface);
* depth targets beyond ``max_depth_m`` are refused; exceeding it, or the mission time limit,
  sends the vehicle to SURFACE and disarms it.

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
from autonomy.vehicles.mavlink import (MODE_ALT_HOLD, MODE_GUIDED, MODE_MANUAL, MODE_SURFACE,
                                       quaternion_yaw)
from sim.frontseat_iver2 import add_common_arguments, load_plume, run_until_interrupted
from sim.plume import PlumeField
from sim.emulator import TimeWarpedEmulator
from sim.vehicle import SimVehicle

ARDUSUB_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE",
                 9: "SURFACE", 16: "POSHOLD", 19: "MANUAL"}
#: SYS_STATUS sensor bits claimed present, enabled and healthy (gyro, accel, mag, pressure, GPS, battery)
SENSOR_BITS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
               | mavlink2.MAV_SYS_STATUS_SENSOR_GPS | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY)

#: most simulated seconds the emulator catches up after its process was stalled


@dataclass(frozen=True)
class SubRules:
    """The vehicle's own rules: depth (m) and times (s of simulated time)."""

    max_depth_m: float = 30.0
    time_limit_s: float = 4.0 * 3600.0
    command_timeout_s: float = 5.0
    max_speed_mps: float = 2.0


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
                 sensor_name: str = "PLUME", battery_voltage: float = 16.0) -> None:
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
        self.mode = MODE_MANUAL
        self.armed = False
        self.silent = False
        self.stats: dict[str, int] = {"targets": 0, "commands": 0, "refused": 0, "failsafes": 0,
                                      "foreign": 0, "bad": 0, "sent": 0}
        self.statustext: list[str] = []
        self._target_heading = 0.0
        self._target_depth = 0.0
        self._target_speed = 0.0
        self._last_target_s = -math.inf
        self._mission_start_s = vehicle.time_s
        self._next_slow_s = vehicle.time_s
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

    @property
    def mode_name(self) -> str:
        """ArduSub name of the current mode."""
        return ARDUSUB_MODES.get(self.mode, str(self.mode))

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

    # -- vehicle logic ------------------------------------------------------------------------------
    def _step(self) -> None:
        v, r = self.vehicle, self.rules
        t = v.time_s
        controlled = self.armed and self.mode in (MODE_ALT_HOLD, MODE_GUIDED)
        if self.armed and t - self._mission_start_s >= r.time_limit_s:
            self._surface("Time limit reached: surfacing", disarm=True)
        elif self.armed and v.body.depth > r.max_depth_m + 0.5:
            self._surface("Max depth exceeded: surfacing", disarm=True)
        elif controlled and t - self._last_target_s > r.command_timeout_s:
            self.stats["failsafes"] += 1
            self._surface("Failsafe: companion targets lost, surfacing", disarm=False)
        if self.armed and self.mode in (MODE_ALT_HOLD, MODE_GUIDED):
            course = DesiredCourse(self._target_heading, self._target_depth, self._target_speed)
        else:
            course = DesiredCourse.stop(0.0)
        v.command(course)
        v.wait_for_tick(self.step_s)
        self._stream()

    def _surface(self, why: str, disarm: bool) -> None:
        self.mode = MODE_SURFACE
        if disarm:
            self.armed = False
        self._text(mavlink2.MAV_SEVERITY_WARNING, why)

    def _stream(self) -> None:
        v, m = self.vehicle, self.mav
        s, b = v.state(), v.body
        boot_ms = int(round(v.time_s * 1000.0)) & 0xFFFFFFFF
        lat, lon = self.frame.to_geodetic(s.x, s.y)
        north, east = b.speed * math.cos(b.heading), b.speed * math.sin(b.heading)
        depth_mm = int(round(b.depth * 1000.0))
        self._emit(m.global_position_int_encode(
            boot_ms, units.deg_to_degE7(float(lat)), units.deg_to_degE7(float(lon)), -depth_mm, -depth_mm,
            int(round(north * 100)), int(round(east * 100)), 0, units.rad_to_cdeg(b.heading)))
        yaw = math.atan2(math.sin(b.heading), math.cos(b.heading))
        self._emit(m.attitude_encode(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))
        if self.report_plume:
            value = v.read_sensor()
            if math.isfinite(value):
                self._emit(m.named_value_float_encode(boot_ms, self.sensor_name.encode("ascii")[:10], value))
        if v.time_s + 1e-9 < self._next_slow_s:
            return
        self._next_slow_s = v.time_s + 1.0
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self._emit(m.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                      base, self.mode, mavlink2.MAV_STATE_ACTIVE if self.armed
                                      else mavlink2.MAV_STATE_STANDBY))
        pct = max(0.0, 100.0 * s.battery_wh / s.battery_capacity_wh)
        p = v.params
        watts = p.hotel_w + p.propulsion_w_per_m3s3 * b.speed ** 3
        millivolts = int(self.battery_voltage * 1000)
        centiamps = int(round(100.0 * watts / self.battery_voltage))
        self._emit(m.sys_status_encode(SENSOR_BITS, SENSOR_BITS, SENSOR_BITS, 200, millivolts, centiamps,
                                       int(pct), 0, 0, 0, 0, 0, 0))
        used_wh = v.body.energy_used_wh
        cells = [millivolts] + [65535] * 9
        self._emit(m.battery_status_encode(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LION,
                                           2000, cells, centiamps, int(used_wh / self.battery_voltage * 1000),
                                           units.wh_to_hectojoules(used_wh), int(pct)))
        fixed = b.depth < v.nav.gps_depth_m and s.gps_fix_age_s <= 1.0
        tlat, tlon = self.frame.to_geodetic(b.x, b.y)
        fix_type = mavlink2.GPS_FIX_TYPE_3D_FIX if fixed else mavlink2.GPS_FIX_TYPE_NO_FIX
        self._emit(m.gps_raw_int_encode(int(v.time_s * 1e6), fix_type, units.deg_to_degE7(float(tlat)),
                                        units.deg_to_degE7(float(tlon)), 0, 120 if fixed else 65535,
                                        65535, int(b.speed * 100), units.rad_to_cdeg(b.heading),
                                        9 if fixed else 0))
        self._emit(m.system_time_encode(int(time.time() * 1e6), boot_ms))
        self._emit(m.vfr_hud_encode(0.0, b.speed, int(units.heading_rad_to_deg(b.heading)), 0, -b.depth, 0.0))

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
        if not self._for_me(msg):
            self.stats["foreign"] += 1
            return
        if kind == "COMMAND_LONG":
            self._command(msg)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode))
        elif kind in ("SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED"):
            self.stats["targets"] += 1
            z_ignored = msg.type_mask & mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE
            if not z_ignored:
                depth = -msg.alt if kind == "SET_POSITION_TARGET_GLOBAL_INT" else msg.z
                if not math.isfinite(depth) or depth > self.rules.max_depth_m:
                    self.stats["refused"] += 1
                    self._text(mavlink2.MAV_SEVERITY_ERROR, f"Depth target {depth:.1f} m refused")
                    return
                self._target_depth = max(0.0, depth)
            self._last_target_s = self.vehicle.time_s
        elif kind == "SET_ATTITUDE_TARGET":
            self.stats["targets"] += 1
            if not msg.type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
                yaw = quaternion_yaw(msg.q)
                if math.isfinite(yaw):
                    self._target_heading = units.wrap_heading(yaw)
            self._last_target_s = self.vehicle.time_s
        elif kind == "PARAM_REQUEST_LIST":
            self._emit(self.mav.param_value_encode(b"SYSID_THISMAV", float(self.system_id),
                                                   mavlink2.MAV_PARAM_TYPE_INT8, 1, 0))
        elif kind == "PARAM_REQUEST_READ":
            self._emit(self.mav.param_value_encode(b"SYSID_THISMAV", float(self.system_id),
                                                   mavlink2.MAV_PARAM_TYPE_INT8, 1, 0))
        elif kind == "MISSION_REQUEST_LIST":
            self._emit(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                     getattr(msg, "mission_type", 0)))

    def _ack(self, msg: Any, result: int) -> None:
        self._emit(self.mav.command_ack_encode(msg.command, result, 0, 0, msg.get_srcSystem(),
                                               msg.get_srcComponent()))

    def _set_mode(self, mode: int) -> bool:
        if mode not in ARDUSUB_MODES:
            return False
        if mode != self.mode:
            self.mode = mode
            if mode in (MODE_ALT_HOLD, MODE_GUIDED):
                self._last_target_s = self.vehicle.time_s  # the companion gets a full timeout
        return True

    def _command(self, msg: Any) -> None:
        self.stats["commands"] += 1
        c = msg.command
        if c == mavlink2.MAV_CMD_DO_SET_MODE:
            ok = self._set_mode(int(msg.param2))
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED if ok else mavlink2.MAV_RESULT_DENIED)
        elif c == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = msg.param1 >= 0.5
            if arm and self.vehicle.time_s - self._mission_start_s >= self.rules.time_limit_s:
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)  # the time limit stays in force
                return
            if arm and not self.armed:
                self._last_target_s = self.vehicle.time_s
            self.armed = arm
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        elif c == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            speed = float(msg.param2)
            if not math.isfinite(speed) or speed < 0 or speed > self.rules.max_speed_mps:
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            self._target_speed = speed
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        elif c in (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_REQUEST_MESSAGE):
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
    args = parser.parse_args(argv)
    try:
        from pathlib import Path

        from autonomy.vehicles.links import read_signing_key

        key = read_signing_key(Path(args.signing_key)) if args.signing_key else None
        plume = load_plume(args.plume_mission)
        rules = SubRules(max_depth_m=args.max_depth, time_limit_s=args.time_limit)
        emulator = MavlinkSubEmulator(SimVehicle(plume, args.start, seed=args.seed),
                                      frame=LocalFrame(args.lat0, args.lon0), time_warp=args.time_warp,
                                      listen=args.listen, host=args.host, port=args.port,
                                      system_id=args.system_id, component_id=args.component_id,
                                      signing_key=key, rules=rules, plume=plume, sensor_name=args.sensor_name)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:  # the port is taken, the address is not this machine's
        print(f"error: cannot serve on {args.host}:{args.port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"mavlink submarine emulator: connect with --vehicle {emulator.url} "
          f"(time warp {args.time_warp:g}x, {'plume on board' if plume else 'no plume'})", flush=True)
    run_until_interrupted(emulator, args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(cli_main(sys.argv[1:]))
