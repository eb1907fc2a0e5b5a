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
``baud`` (serial only, 19200). MAVLink options: ``control`` (``manual``: ALT_HOLD steered by
MANUAL_CONTROL, the default; ``guided``: GUIDED velocity targets, needs a position source),
``arm`` (1: the backseat selects the mode and arms, once; default 0: the operator does, and the
backseat waits), ``sensor_name`` (NAMED_VALUE_FLOAT name, "PLUME"), ``battery_wh`` (capacity,
Wh), ``full_speed`` (m/s at full forward thrust, 2), ``yaw_gain`` (yaw input per degree of
heading error, 40), ``heartbeat_timeout`` (s, 3), ``connect_timeout`` (wall s to wait for the
first heartbeat, 10), ``ready_timeout`` (wall s to wait for the operator to arm, 600).

The wall clock is used only inside the links (for socket timeouts); the autonomy sees vehicle
time, which :class:`autonomy.vehicles.clock.VehicleClock` derives from the stamps the vehicle
sends. The drivers (``iver2``, ``mavlink``) import only ``base``, ``clock``, ``units`` and
``nmea``; this module imports them, never the other way round.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import parse_qsl, urlsplit

from autonomy.errors import UserError
from autonomy.geo import LocalFrame
from autonomy.vehicles.base import (
    DesiredCourse,
    VehicleInterface,
    VehicleState,
    safe_stop,
)


class PlumeField(Protocol):
    """What the model sensor needs of a plume field (the simulator's, handed in by the shell)."""

    def sample(self, t: Any, x: Any, y: Any, depth: Any) -> Any: ...

SCHEMES = ("iver2+tcp", "iver2+serial", "mavlink+udpin", "mavlink+udpout", "mavlink+tcp")
SENSOR_MODES = ("model", "vehicle")


class ModelSensor:
    """Wraps a link so ``reading`` is the mission's plume model sampled at the *navigated* state.

    This is the paper's field demonstration (Fig. 7): the vehicle is real, the plume simulated.
    A tick whose state is older than ``fresh_s`` of vehicle time reads NaN (no new sample).
    Other attributes (``link_status``, ...) pass through to the wrapped link.
    """

    def __init__(self, link: VehicleInterface, plume: PlumeField, fresh_s: float = 2.0) -> None:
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

    def safe_stop(self, reason: str = "") -> None:
        """Pass the safe stop to the link."""
        safe_stop(self.link, reason)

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


def open_vehicle(url: str, *, frame: LocalFrame, plume: PlumeField | None, sensor: str = "model",
                 stale_after_s: float = 10.0, signing_key: Path | None = None, system_id: int = 1,
                 component_id: int = 1, say: Callable[[str], None] | None = None) -> VehicleInterface:
    """Open the vehicle link ``url`` (see the module docstring for schemes and options).

    ``sensor`` "model" samples ``plume`` at the navigated state (a :class:`ModelSensor`);
    "vehicle" takes the value the vehicle reports. ``stale_after_s`` (vehicle s) is when the
    driver flags ``link_stale``. ``signing_key`` (MAVLink only) turns MAVLink 2 signing on;
    ``system_id``/``component_id`` are the vehicle's MAVLink ids, the only ones obeyed. A
    MAVLink link returns once the vehicle is armed in the scheme's mode (see ``arm``); ``say``
    gets what the driver tells the operator meanwhile (default: stderr).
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

        opts = _options(url, parts.query, {"sensor_name": str, "battery_wh": float, "arm": bool,
                                           "control": str, "full_speed": float, "yaw_gain": float,
                                           "heartbeat_timeout": float, "connect_timeout": float,
                                           "ready_timeout": float})
        host, port = _host_port(url, parts)
        key = read_signing_key(signing_key) if signing_key is not None else None
        mav = mavlink.MavlinkVehicle(
            url, scheme.split("+", 1)[1], host, port, frame=frame, stale_after_s=stale_after_s,
            signing_key=key, system_id=system_id, component_id=component_id,
            sensor_name=opts.get("sensor_name", "PLUME"), battery_capacity_wh=opts.get("battery_wh"),
            control=opts.get("control", "manual"), arm=opts.get("arm", False),
            full_speed_mps=opts.get("full_speed", 2.0), yaw_gain=opts.get("yaw_gain", 40.0),
            heartbeat_timeout_s=opts.get("heartbeat_timeout", 3.0), say=say)
        timeout = opts.get("connect_timeout", 10.0)
        try:
            if not mav.wait_connected(timeout):
                raise UserError(f"vehicle URL {url}: no heartbeat from MAVLink system {system_id} "
                                f"component {component_id} within {timeout:g} s")
            mav.take_control(opts.get("ready_timeout", 600.0))
        except BaseException:
            mav.close()
            raise
        vehicle = mav
    if sensor == "model":
        assert plume is not None
        return ModelSensor(vehicle, plume)
    return vehicle
