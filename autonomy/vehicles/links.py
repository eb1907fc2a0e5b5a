"""Opening a real vehicle link from a URL, the vehicle clock, and the model plume sensor.

URL schemes (the query string sets link options; unknown options are an error):

* ``iver2+tcp://HOST:PORT`` -- Iver2 frontseat over TCP (ACFR Iver3s use port 10030)
* ``iver2+serial:///dev/ttyUSB0?baud=19200`` -- Iver2 frontseat over RS-232 (8N1)
* ``mavlink+udpin://127.0.0.1:14550`` -- listen for an ArduSub-style vehicle (or a ground station
  forwarding it) on a local UDP port
* ``mavlink+udpout://HOST:PORT`` -- send to a vehicle listening on UDP
* ``mavlink+tcp://HOST:PORT`` -- connect to a vehicle (or SITL/MAVProxy) over TCP

Iver2 options: ``oms_timeout`` (s, default 5), ``max_pitch`` (deg, 45), ``poll`` (s of vehicle
time between ``$OSD`` requests, 1), ``sensor_name`` (``$PNEST`` name for the vehicle sensor, any),
``baud`` (serial only, 19200). MAVLink options: ``sensor_name`` (NAMED_VALUE_FLOAT name, "PLUME"),
``battery_wh`` (capacity, Wh), ``take_control`` (1/0: arm and set ALT_HOLD, default 1),
``heartbeat_timeout`` (s, 3), ``connect_timeout`` (wall s to wait for the first heartbeat, 10).

The wall clock is used only inside the links (for socket timeouts); the autonomy sees vehicle
time, which :class:`VehicleClock` derives from the stamps the vehicle sends.
"""

from __future__ import annotations

import math
import time
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qsl, urlsplit

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles.base import DesiredCourse, VehicleInterface, VehicleState

if TYPE_CHECKING:  # pragma: no cover
    from sim.plume import PlumeField

SCHEMES = ("iver2+tcp", "iver2+serial", "mavlink+udpin", "mavlink+udpout", "mavlink+tcp")
SENSOR_MODES = ("model", "vehicle")


class VehicleClock:
    """Mission time (s, from 0 at the first observation) derived from vehicle time stamps.

    ``observe(stamp, wall)`` records a vehicle time stamp (any origin: UTC seconds, boot time)
    received at wall time ``wall``; ``now(wall)`` extrapolates from the latest stamp at the rate
    vehicle time has been running against the wall clock (1.0 until measured; a time-warped
    emulator runs K times faster). The output never goes backwards: a vehicle clock that jumps
    back (a reboot) is re-based so mission time continues.
    """

    def __init__(self, window_wall_s: float = 5.0) -> None:
        self.window_wall_s = window_wall_s
        self.rate = 1.0
        self.stamps_seen = 0
        self._offset: float | None = None
        self._anchor_t: float | None = None
        self._anchor_wall = 0.0
        self._last_out = 0.0
        self._samples: deque[tuple[float, float]] = deque()

    def observe(self, stamp: float, wall: float) -> float:
        """Record a vehicle stamp (s) received at ``wall`` (s); return mission time at ``wall``."""
        if self._offset is None:
            base = self.now(wall) if self._anchor_t is not None else 0.0
            self._offset = base - stamp
        elif self._samples and stamp < self._samples[-1][1] - 1.0:  # vehicle clock went back
            self._offset = self._last_out - stamp
            self._samples.clear()
        self._samples.append((wall, stamp))
        while len(self._samples) > 2 and wall - self._samples[0][0] > self.window_wall_s:
            self._samples.popleft()
        w0, s0 = self._samples[0]
        if wall - w0 >= 0.02 and stamp > s0:
            self.rate = min(1e5, max(0.01, (stamp - s0) / (wall - w0)))
        # the anchor is the vehicle's word; only the output is held monotonic
        self._anchor_t, self._anchor_wall = stamp + self._offset, wall
        self.stamps_seen += 1
        return self.now(wall)

    def now(self, wall: float) -> float:
        """Estimated mission time (s) at wall time ``wall``."""
        if self._anchor_t is None:
            self._anchor_t, self._anchor_wall = 0.0, wall
        t = self._anchor_t + max(0.0, wall - self._anchor_wall) * self.rate
        self._last_out = max(t, self._last_out)
        return self._last_out

    def wall_seconds(self, vehicle_s: float) -> float:
        """Wall seconds that ``vehicle_s`` of vehicle time take at the measured rate."""
        return vehicle_s / self.rate


class ModelSensor:
    """Wraps a link so ``reading`` is the mission's plume model sampled at the *navigated* state.

    This is the paper's field demonstration (Fig. 7): the vehicle is real, the plume simulated.
    A tick whose state is older than ``fresh_s`` of vehicle time reads NaN (no new sample).
    Other attributes (``link_status``, ...) pass through to the wrapped link.
    """

    def __init__(self, link: VehicleInterface, plume: "PlumeField", fresh_s: float = 2.0) -> None:
        self.link = link
        self.plume = plume
        self.fresh_s = fresh_s

    def wait_for_tick(self, period_s: float) -> VehicleState:
        """The link's state with the model reading at (time, navigated x, y, depth)."""
        state = self.link.wait_for_tick(period_s)
        fresh = state.state_age_s <= max(self.fresh_s, period_s)
        values = (state.time_s, state.x, state.y, state.depth)
        if fresh and all(math.isfinite(v) for v in values):
            state.reading = float(self.plume.sample(*values))
        else:
            state.reading = math.nan
        return state

    def command(self, course: DesiredCourse) -> None:
        """Pass the course to the link."""
        self.link.command(course)

    def close(self) -> None:
        """Close the link."""
        self.link.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.link, name)


def _options(url: str, query: str, allowed: dict[str, type]) -> dict[str, Any]:
    """Query string -> typed options; unknown keys or bad values raise UserError naming ``url``."""
    out: dict[str, Any] = {}
    for key, text in parse_qsl(query, keep_blank_values=True):
        if key not in allowed:
            names = ", ".join(sorted(allowed)) or "none"
            raise UserError(f"vehicle URL {url}: unknown option {key!r} (allowed: {names})")
        kind = allowed[key]
        try:
            if kind is bool:
                if text.lower() not in ("1", "0", "true", "false", "yes", "no"):
                    raise ValueError(text)
                value: Any = text.lower() in ("1", "true", "yes")
            else:
                value = kind(text)
        except ValueError:
            raise UserError(f"vehicle URL {url}: option {key}={text!r} is not a {kind.__name__}") from None
        if kind in (int, float) and (not math.isfinite(value) or value <= 0):
            raise UserError(f"vehicle URL {url}: option {key} must be positive, got {text!r}")
        out[key] = value
    return out


def _host_port(url: str, parts: Any) -> tuple[str, int]:
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or not 0 < port < 65536:
        raise UserError(f"vehicle URL {url}: expected HOST:PORT, e.g. {parts.scheme}://127.0.0.1:10030")
    return parts.hostname, port


def read_signing_key(path: Path) -> bytes:
    """MAVLink 2 signing key from a file: 64 hex digits, or else a passphrase hashed with SHA-256
    (as MAVProxy's ``signing setup`` does). Raises UserError for a missing or empty file."""
    import hashlib

    try:
        text = Path(path).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"signing key {path}: cannot read: {exc}") from None
    if not text:
        raise UserError(f"signing key {path}: the file is empty")
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def open_vehicle(url: str, *, frame: LocalFrame, plume: "PlumeField | None", sensor: str = "model",
                 stale_after_s: float = 10.0, signing_key: Path | None = None, system_id: int = 1,
                 component_id: int = 1) -> VehicleInterface:
    """Open the vehicle link ``url`` (see the module docstring for schemes and options).

    ``sensor`` "model" samples ``plume`` at the navigated state (a :class:`ModelSensor`);
    "vehicle" takes the value the vehicle reports. ``stale_after_s`` (vehicle s) is when the
    driver flags ``link_stale``. ``signing_key`` (MAVLink only) turns MAVLink 2 signing on;
    ``system_id``/``component_id`` are the vehicle's MAVLink ids, the only ones obeyed.
    Raises UserError for a bad scheme, option, unreachable host or missing device.
    """
    if sensor not in SENSOR_MODES:
        raise UserError(f"sensor {sensor!r}: expected one of {', '.join(SENSOR_MODES)}")
    if sensor == "model" and plume is None:
        raise UserError(f"vehicle URL {url}: the model sensor needs a plume world in the mission")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in SCHEMES:
        raise UserError(f"vehicle URL {url}: unknown scheme {parts.scheme or '(none)'!r}; "
                        f"expected sim or one of {', '.join(s + '://' for s in SCHEMES)}")
    vehicle: VehicleInterface
    if scheme.startswith("iver2+"):
        from autonomy.vehicles import iver2

        allowed: dict[str, type] = {"oms_timeout": int, "max_pitch": float, "poll": float, "sensor_name": str}
        if scheme == "iver2+serial":
            allowed["baud"] = int
        opts = _options(url, parts.query, allowed)
        if signing_key is not None:
            raise UserError(f"vehicle URL {url}: signing applies to MAVLink links only")
        if scheme == "iver2+tcp":
            host, port = _host_port(url, parts)
            link: iver2.ByteLink = iver2.TcpByteLink.connect(url, host, port)
        else:
            device = parts.path or parts.netloc
            if not device:
                raise UserError(f"vehicle URL {url}: no serial device, e.g. iver2+serial:///dev/ttyUSB0?baud=19200")
            link = iver2.SerialByteLink.open(url, device, opts.pop("baud", 19200))
        vehicle = iver2.Iver2Vehicle(
            link, frame=frame, stale_after_s=stale_after_s,
            oms_timeout_s=opts.get("oms_timeout", 5), max_pitch_deg=opts.get("max_pitch", 45.0),
            poll_interval_s=opts.get("poll", 1.0), sensor_name=opts.get("sensor_name"))
    else:
        from autonomy.vehicles import mavlink

        opts = _options(url, parts.query, {"sensor_name": str, "battery_wh": float, "take_control": bool,
                                           "heartbeat_timeout": float, "connect_timeout": float})
        host, port = _host_port(url, parts)
        key = read_signing_key(signing_key) if signing_key is not None else None
        mav = mavlink.MavlinkVehicle(
            url, scheme.split("+", 1)[1], host, port, frame=frame, stale_after_s=stale_after_s,
            signing_key=key, system_id=system_id, component_id=component_id,
            sensor_name=opts.get("sensor_name", "PLUME"), battery_capacity_wh=opts.get("battery_wh"),
            take_control=opts.get("take_control", True),
            heartbeat_timeout_s=opts.get("heartbeat_timeout", 3.0))
        timeout = opts.get("connect_timeout", 10.0)
        if not mav.wait_connected(timeout):
            mav.close()
            raise UserError(f"vehicle URL {url}: no heartbeat from MAVLink system {system_id} "
                            f"component {component_id} within {timeout:g} s")
        vehicle = mav
    if sensor == "model":
        assert plume is not None
        return ModelSensor(vehicle, plume)
    return vehicle


def wall_clock() -> float:
    """The wall clock the links use for their timeouts (monotonic seconds)."""
    return time.monotonic()
