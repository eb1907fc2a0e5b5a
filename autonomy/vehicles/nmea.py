"""NMEA-style framing and the Iver2 Remote Helm sentences, as typed records.

A sentence is ``$BODY*CS\\r\\n`` where ``CS`` is the XOR of every byte of ``BODY`` written as two
uppercase, zero-padded hex digits. :class:`LineFramer` cuts a byte stream into candidate lines
(dropping noise between them, truncated fragments and over-long runs); :func:`parse_sentence`
checks one line and turns it into a record, raising only :class:`NmeaError` subclasses.
The ``build_*`` functions write sentences; they take protocol units (feet, knots, degrees) --
conversion from SI lives in :mod:`autonomy.vehicles.units`.

``$PNEST,<name>,<value>`` is this project's own proprietary sentence: the frontseat emulator uses
it to report a plume sensor value in vehicle-sensor mode.
"""

from __future__ import annotations

import calendar
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass

MAX_LINE_BYTES = 256

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_COMPASS = re.compile(r"C([^PRTD]*)P([^RTD]*)R([^TD]*)T([^D]*)D(.*)")
_PRINTABLE = re.compile(r"[\x20-\x7e]*")
_LINE_END = re.compile(rb"[\r\n]")
_CR, _LF = 0x0D, 0x0A


class NmeaError(ValueError):
    """A line that is not a usable sentence."""


class ChecksumError(NmeaError):
    """The checksum is missing, malformed or does not match the body."""


class SentenceError(NmeaError):
    """The line is framed correctly but its fields make no sense."""


# -- framing ---------------------------------------------------------------------------------
def checksum(body: str) -> str:
    """XOR of the body's bytes as two uppercase, zero-padded hex digits."""
    value = 0
    for byte in body.encode("ascii"):
        value ^= byte
    return f"{value:02X}"


def frame(body: str) -> bytes:
    """``body`` (without ``$`` and ``*``) as a complete sentence ``$body*CS\\r\\n``."""
    return f"${body}*{checksum(body)}\r\n".encode("ascii")


class LineFramer:
    """Cuts a byte stream into candidate sentence lines (``$...`` without the line ending).

    A line ends at CR LF (the protocol's ending), at LF, or at CR alone (some frontseats); a CR LF
    split between two reads is still one ending. Bytes before a ``$`` are noise. A ``$`` that
    arrives before the line ended means the previous line was cut short: the fragment is
    dropped (``truncated``). A run longer than ``max_line`` bytes without an end is dropped
    (``overlong``). Work per byte is bounded.
    """

    def __init__(self, max_line: int = MAX_LINE_BYTES) -> None:
        self.max_line = max_line
        self._pending = b""
        self._after_cr = False  # the last line ended at a CR that ended the data: skip one LF
        self.noise_bytes = 0
        self.truncated = 0
        self.overlong = 0

    def feed(self, data: bytes) -> list[bytes]:
        """Add received bytes; return the complete lines they finish, oldest first."""
        buf = self._pending + data if self._pending else bytes(data)
        self._pending = b""
        lines: list[bytes] = []
        pos, n, limit = 0, len(buf), self.max_line
        if self._after_cr and n:
            self._after_cr = False
            if buf[0] == _LF:
                pos = 1
        while pos < n:
            start = buf.find(b"$", pos)
            if start < 0:
                self.noise_bytes += n - pos
                break
            self.noise_bytes += start - pos
            window_end = min(n, start + limit + 2)
            end_match = _LINE_END.search(buf, start + 1, window_end)
            end = end_match.start() if end_match else -1
            dollar = buf.find(b"$", start + 1, window_end)
            if dollar >= 0 and (end < 0 or dollar < end):
                self.truncated += 1
                pos = dollar
            elif end >= 0:
                if end - start > limit:
                    self.overlong += 1
                else:
                    lines.append(buf[start:end])
                pos = end + 1
                if buf[end] == _CR:
                    if pos < n and buf[pos] == _LF:
                        pos += 1
                    elif pos == n:
                        self._after_cr = True
            elif n - start > limit:
                self.overlong += 1
                pos = start + limit + 1
            else:
                self._pending = buf[start:]
                break
        return lines


def split_sentence(line: bytes | str) -> list[str]:
    """Check framing and checksum of one line; return its comma-separated fields.

    Raises :class:`ChecksumError` or :class:`SentenceError`.
    """
    if isinstance(line, bytes):
        try:
            text = line.decode("ascii")
        except UnicodeDecodeError:
            raise SentenceError("non-ASCII bytes in sentence") from None
    else:
        text = line
    text = text.rstrip(" \t\r\n")  # blanks after the checksum are not part of it
    if not text.startswith("$"):
        raise SentenceError("sentence does not start with '$'")
    star = text.rfind("*")
    if star < 0:
        raise ChecksumError("no checksum")
    body, given = text[1:star], text[star + 1:]
    if len(given) != 2 or any(c not in "0123456789ABCDEFabcdef" for c in given):
        raise ChecksumError(f"malformed checksum {given!r}")
    if not body or "$" in body or "*" in body or not _PRINTABLE.fullmatch(body):
        raise SentenceError("empty body, unprintable characters, or a '$' or '*' inside it")
    if checksum(body) != given.upper():
        raise ChecksumError(f"checksum {given} does not match {checksum(body)}")
    return body.split(",")


# -- field helpers -----------------------------------------------------------------------------
def _num(text: str, what: str) -> float | None:
    """A decimal number field; None when empty. Rejects nan/inf/exponents/underscores."""
    text = text.strip()
    if not text:
        return None
    if not _NUMBER.fullmatch(text):
        raise SentenceError(f"{what}: not a number: {text!r}")
    value = float(text)
    if not math.isfinite(value):  # hundreds of digits: no instrument's reading
        raise SentenceError(f"{what}: out of range: {text[:20]!r}...")
    return value


def _int(text: str, what: str) -> int | None:
    value = _num(text, what)
    if value is None:
        return None
    if value != int(value):
        raise SentenceError(f"{what}: not an integer: {text!r}")
    return int(value)


def _field(fields: list[str], i: int) -> str:
    return fields[i] if i < len(fields) else ""


def _lat(value: float | None) -> float | None:
    if value is not None and not -90.0 <= value <= 90.0:
        raise SentenceError(f"latitude out of range: {value}")
    return value


def _lon(value: float | None) -> float | None:
    if value is not None and not -180.0 <= value <= 360.0:
        raise SentenceError(f"longitude out of range: {value}")
    return value


def _flag(text: str) -> bool | None:
    """A yes/no field (1/0, Y/N, T/F, TRUE/FALSE); None when it is anything else."""
    text = text.strip().upper()
    if text in ("1", "Y", "T", "TRUE"):
        return True
    if text in ("0", "N", "F", "FALSE"):
        return False
    return None


def _heading(value: float | None, what: str) -> float | None:
    """A heading (deg) in [0, 360); 360 itself (a rounding of 359.95 and up) is north."""
    if value is not None and not 0.0 <= value <= 360.0:
        raise SentenceError(f"{what}: out of range: {value}")
    return 0.0 if value == 360.0 else value


def _not_negative(value: float | None, what: str) -> float | None:
    if value is not None and value < 0.0:
        raise SentenceError(f"{what}: out of range: {value}")
    return value


#: what a frontseat can truly report: speeds (kn; an Iver2 makes about 4) and depths (ft; a
#: pressure sensor offset reads a little above the surface, and no Iver dives near 1,000 m)
MAX_SPEED_KN = 20.0
#: an altimeter reading beyond the deepest ocean (11 km) is no reading (negative ones: no bottom lock)
MAX_ALTITUDE_FT = 36_200.0
DEPTH_RANGE_FT = (-10.0, 3300.0)


def _within(value: float | None, lo: float, hi: float, what: str) -> float | None:
    if value is not None and not lo <= value <= hi:
        raise SentenceError(f"{what}: out of range: {value}")
    return value


# -- records: frontseat -> backseat --------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Osi:
    """``$OSI`` state: mode letter(s), navigated lat/lon (deg), speed (kn, not negative), error
    code, altimeter (ft), park time (s), declination (deg), mission name, remaining time, true
    heading (deg, [0, 360)), corrected depth (ft). Fields 16+ are model dependent and kept raw in ``extra``
    (see :attr:`safety_return_active`)."""

    servo: str
    mode: str
    next_waypoint: int | None
    lat: float | None
    lon: float | None
    speed_kn: float | None
    dist_to_next_m: float | None
    error: str
    altimeter_ft: float | None
    park_time_s: float | None
    declination_deg: float | None
    mission: str
    remaining_time: float | None
    true_heading_deg: float | None
    depth_ft: float | None
    extra: tuple[str, ...] = ()

    @property
    def safety_return_active(self) -> bool:
        """Whether the safety return path is active. goby3 reads it at field 16; an Iver3 puts
        its battery % there and the flag at 17. So a flag at field 17 is the Iver3's (``1,0``:
        1 % battery, no safety return), else a flag at field 16 (a number there that is not
        0 or 1, with no field 17, is an Iver3 battery %: no flag)."""
        later = _flag(self.extra[1]) if len(self.extra) > 1 else None
        if later is not None:
            return later
        return bool(self.extra) and _flag(self.extra[0]) is True


@dataclass(frozen=True, slots=True)
class Compass:
    """``$C...`` compass and depth: heading (deg), pitch, roll (deg), temperature (C), depth (ft)."""

    heading_deg: float | None
    pitch_deg: float | None
    roll_deg: float | None
    temp_c: float | None
    depth_ft: float | None


@dataclass(frozen=True, slots=True)
class Opi:
    """``$OPI`` power: percent, Wh remaining, W, V, A, minutes to full/empty, C|D|F, leak."""

    percent: float | None
    wh_remaining: float | None
    watts: float | None
    volts: float | None
    amps: float | None
    minutes: float | None
    charge_state: str
    leak: str

    @property
    def leaking(self) -> bool:
        """The leak field reports a leak: a yes flag (1, Y, T) or any number other than 0."""
        flag = _flag(self.leak)
        if flag is not None:
            return flag
        return bool(_NUMBER.fullmatch(self.leak)) and float(self.leak) != 0.0


@dataclass(frozen=True, slots=True)
class Gprmc:
    """``$GPRMC`` (any talker): UTC time (s since 1970, None if absent), fix valid, lat/lon (deg),
    speed over ground (kn), course (deg)."""

    utc_s: float | None
    valid: bool
    lat: float | None
    lon: float | None
    speed_kn: float | None
    course_deg: float | None


@dataclass(frozen=True, slots=True)
class Ack:
    """``$ACK,msg_type,status,error``: status 0 ok, 1 error; error 26 = a safety rule refused it."""

    msg_type: int
    status: int
    error: int
    extra: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Dvl:
    """``$DVL`` velocities, distances, depth from surface and altitude (raw frontseat units)."""

    vx: float | None
    vy: float | None
    vz: float | None
    x_dist: float | None
    y_dist: float | None
    depth_from_surface: float | None
    altitude: float | None


@dataclass(frozen=True, slots=True)
class SensorValue:
    """``$PNEST,name,value``: a science sensor value reported by the vehicle."""

    name: str
    value: float


# -- records: backseat -> frontseat ----------------------------------------------------------------
OSD_FLAGS = ("G", "C", "S", "P", "Y", "D", "T", "I")


@dataclass(frozen=True, slots=True)
class Osd:
    """``$OSD`` data request: which of G(PS) C(ompass) S(tate) P(ower) Y(SI) D(VL) T (CTD) I(NS)."""

    flags: frozenset[str]


@dataclass(frozen=True, slots=True)
class Oms:
    """``$OMS`` servo command: true heading (deg), depth (ft), max pitch (deg), speed (kn), timeout (s)."""

    heading_deg: float
    depth_ft: float
    max_pitch_deg: float
    speed_kn: float
    timeout_s: float


@dataclass(frozen=True, slots=True)
class Omstop:
    """``$OMSTOP,n``: stop the frontseat mission."""

    code: str


@dataclass(frozen=True, slots=True)
class Omstart:
    """``$OMSTART,ign_gps,ign_sounder,ign_press,type,mission[,srp]``: start a frontseat mission."""

    fields: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Unknown:
    """A well-formed sentence this module does not interpret."""

    talker: str
    fields: tuple[str, ...]


Sentence = Osi | Compass | Opi | Gprmc | Ack | Dvl | SensorValue | Osd | Oms | Omstop | Omstart | Unknown


# -- parsing ------------------------------------------------------------------------------------------
def parse_sentence(line: bytes | str) -> Sentence:
    """One framed line -> a typed record. Raises only :class:`NmeaError` subclasses."""
    fields = split_sentence(line)
    talker, args = fields[0], fields[1:]
    parser = _PARSERS.get(talker)
    if parser is not None:
        return parser(args)
    if talker.endswith("RMC") and len(talker) == 5:
        return _parse_rmc(args)
    if talker.startswith("C") and _COMPASS.fullmatch(talker) and not args:
        return _parse_compass(talker)
    return Unknown(talker, tuple(args))


#: an ``$OSI`` carries at least the fields up to its error code (8: servo, mode, waypoint,
#: lat, lon, speed, distance, error); the rest may be empty or missing
OSI_MIN_FIELDS = 8


def _parse_osi(a: list[str]) -> Osi:
    if len(a) < OSI_MIN_FIELDS:  # a mode without its error code could clear a safety stop
        raise SentenceError(f"OSI: {len(a)} fields; at least {OSI_MIN_FIELDS} expected (servo to error code)")
    park = _field(a, 9).strip()
    park_s = _num(park[1:], "OSI park time") if park.upper().startswith("P") else _num(park, "OSI park time")
    return Osi(
        servo=a[0], mode=a[1].strip(), next_waypoint=_int(_field(a, 2), "OSI next waypoint"),
        lat=_lat(_num(_field(a, 3), "OSI lat")), lon=_lon(_num(_field(a, 4), "OSI lon")),
        speed_kn=_within(_num(_field(a, 5), "OSI speed"), 0.0, MAX_SPEED_KN, "OSI speed"), dist_to_next_m=_num(_field(a, 6), "OSI distance"),
        error=_field(a, 7).strip(),
        altimeter_ft=_within(_num(_field(a, 8), "OSI altimeter"), -math.inf, MAX_ALTITUDE_FT, "OSI altimeter"),
        park_time_s=park_s, declination_deg=_num(_field(a, 10), "OSI declination"),
        mission=_field(a, 11), remaining_time=_num(_field(a, 12), "OSI remaining time"),
        true_heading_deg=_heading(_num(_field(a, 13), "OSI true heading"), "OSI true heading"),
        depth_ft=_within(_num(_field(a, 14), "OSI depth"), *DEPTH_RANGE_FT, "OSI depth"), extra=tuple(a[15:]),
    )


def _parse_compass(talker: str) -> Compass:
    m = _COMPASS.fullmatch(talker)
    assert m is not None
    h, p, r, t, d = (_num(g, "C field") for g in m.groups())
    return Compass(heading_deg=_heading(h, "C heading"), pitch_deg=p, roll_deg=r, temp_c=t,
                   depth_ft=_within(d, *DEPTH_RANGE_FT, "C depth"))


def _parse_opi(a: list[str]) -> Opi:
    return Opi(
        percent=_within(_num(_field(a, 0), "OPI percent"), 0.0, 100.0, "OPI percent"),
        wh_remaining=_within(_num(_field(a, 1), "OPI Wh"), 0.0, math.inf, "OPI Wh"),
        watts=_num(_field(a, 2), "OPI W"), volts=_num(_field(a, 3), "OPI V"),
        amps=_num(_field(a, 4), "OPI A"), minutes=_num(_field(a, 5), "OPI minutes"),
        charge_state=_field(a, 6).strip(), leak=_field(a, 7).strip(),
    )


def _nmea_angle(value: str, hemi: str, degree_digits: int, what: str) -> float | None:
    """``ddmm.mmmm`` (lat) or ``dddmm.mmmm`` (lon) and a hemisphere letter -> signed degrees."""
    value, hemi = value.strip(), hemi.strip().upper()
    if not value:
        return None
    number = _num(value, what)
    assert number is not None
    degrees = int(number // 100)
    minutes = number - 100 * degrees
    if minutes >= 60.0 or degrees > (90 if degree_digits == 2 else 180):
        raise SentenceError(f"{what}: bad ddmm value {value!r}")
    signed = degrees + minutes / 60.0
    if hemi in ("S", "W"):
        signed = -signed
    elif hemi not in ("N", "E"):
        raise SentenceError(f"{what}: bad hemisphere {hemi!r}")
    return signed


def _parse_rmc(a: list[str]) -> Gprmc:
    time_text, date_text = _field(a, 0).strip(), _field(a, 8).strip()
    utc_s = None
    if time_text and date_text:
        if not re.fullmatch(r"\d{6}(?:\.\d{1,3})?", time_text) or not re.fullmatch(r"\d{6}", date_text):
            raise SentenceError("RMC: bad time or date")
        hh, mm, ss = int(time_text[0:2]), int(time_text[2:4]), float(time_text[4:])
        day, month, yy = int(date_text[0:2]), int(date_text[2:4]), int(date_text[4:6])
        if hh > 23 or mm > 59 or ss >= 61 or not 1 <= month <= 12 \
                or not 1 <= day <= calendar.monthrange(2000 + yy, month)[1]:
            raise SentenceError("RMC: time or date out of range")  # (31 Feb is not 3 March)
        utc_s = calendar.timegm((2000 + yy, month, day, hh, mm, 0, 0, 0, 0)) + ss
    valid = _field(a, 1).strip().upper() == "A"
    lat = _lat(_nmea_angle(_field(a, 2), _field(a, 3), 2, "RMC lat"))
    lon = _lon(_nmea_angle(_field(a, 4), _field(a, 5), 3, "RMC lon"))
    return Gprmc(utc_s=utc_s, valid=valid and lat is not None and lon is not None, lat=lat, lon=lon,
                 speed_kn=_num(_field(a, 6), "RMC speed"), course_deg=_num(_field(a, 7), "RMC course"))


def _parse_ack(a: list[str]) -> Ack:
    msg_type = _int(_field(a, 0), "ACK type")
    status = _int(_field(a, 1), "ACK status")
    error = _int(_field(a, 2), "ACK error")
    if msg_type is None or status is None:
        raise SentenceError("ACK: missing type or status")
    if msg_type < 0 or status < 0 or (error is not None and error < 0):
        raise SentenceError("ACK: a negative type, status or error")
    return Ack(msg_type=msg_type, status=status, error=error or 0, extra=tuple(a[3:]))


def _parse_dvl(a: list[str]) -> Dvl:
    vals = [_num(_field(a, i), "DVL field") for i in range(7)]
    return Dvl(*vals)


def _parse_pnest(a: list[str]) -> SensorValue:
    value = _num(_field(a, 1), "PNEST value")
    if value is None:
        raise SentenceError("PNEST: no value")
    return SensorValue(name=_field(a, 0).strip(), value=value)


def _parse_osd(a: list[str]) -> Osd:
    return Osd(flags=frozenset(f.strip().upper() for f in a if f.strip()))


def _parse_oms(a: list[str]) -> Oms:
    vals = [_num(_field(a, i), "OMS field") for i in range(5)]
    if any(v is None for v in vals):
        raise SentenceError("OMS: needs heading, depth, max pitch, speed and timeout")
    h, d, p, s, t = (float(v) for v in vals)  # type: ignore[arg-type]
    return Oms(heading_deg=h, depth_ft=d, max_pitch_deg=p, speed_kn=s, timeout_s=t)


_PARSERS: dict[str, Callable[[list[str]], Sentence]] = {
    "OSI": _parse_osi, "OPI": _parse_opi, "ACK": _parse_ack, "DVL": _parse_dvl,
    "PNEST": _parse_pnest, "OSD": _parse_osd, "OMS": _parse_oms,
    "OMSTOP": lambda a: Omstop(code=_field(a, 0)), "OMSTART": lambda a: Omstart(fields=tuple(a)),
}


# -- builders -------------------------------------------------------------------------------------------
def _fmt(value: float | None, decimals: int = 1) -> str:
    """A number field with fixed decimals; empty for None or non-finite values."""
    if value is None or not math.isfinite(value):
        return ""
    text = f"{value:.{decimals}f}"
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0.0 else text  # no "-0.0"


def build_osd(flags: str = "GCSP") -> bytes:
    """``$OSD`` asking for the given flags (subset of "GCSPYDTI"), positional as goby3 writes it."""
    wanted = set(flags.upper())
    return frame("OSD," + ",".join(f if f in wanted else "" for f in OSD_FLAGS))


def build_oms(heading_deg: float, depth_ft: float, max_pitch_deg: float, speed_kn: float,
              timeout_s: int) -> bytes:
    """``$OMS`` with one decimal place; heading must already be in [0, 360)."""
    return frame(f"OMS,{_fmt(heading_deg)},{_fmt(depth_ft)},{_fmt(max_pitch_deg)},"
                 f"{_fmt(speed_kn)},{int(timeout_s)}")


def build_omstop() -> bytes:
    """``$OMSTOP,0``."""
    return frame("OMSTOP,0")


def build_ack(msg_type: int, status: int, error: int = 0) -> bytes:
    """``$ACK,type,status,error``."""
    return frame(f"ACK,{msg_type},{status},{error}")


def build_osi(*, mode: str, lat: float, lon: float, speed_kn: float, error: str = "N",
              altimeter_ft: float | None = None, park_time_s: float | None = None,
              declination_deg: float = 0.0, mission: str = "", remaining_time: float | None = None,
              true_heading_deg: float | None = None, depth_ft: float | None = None,
              next_waypoint: int = 1, dist_to_next_m: float | None = None, servo: str = "8080808080",
              srp_active: bool = False, battery_pct: float | None = None) -> bytes:
    """``$OSI`` in goby3's field order; field 16 is "safety return path active" (0/1) as goby3
    reads it. With ``battery_pct`` it is the Iver3's layout: battery % at 16, the flag at 17."""
    park = f"P{int(park_time_s)}" if park_time_s is not None else ""
    fields = [servo, mode, str(next_waypoint), _fmt(lat, 6), _fmt(lon, 6), _fmt(speed_kn, 2),
              _fmt(dist_to_next_m), error, _fmt(altimeter_ft), park, _fmt(declination_deg),
              mission, _fmt(remaining_time, 0), _fmt(true_heading_deg), _fmt(depth_ft, 2),
              "1" if srp_active else "0"]
    if battery_pct is not None:
        fields.insert(15, _fmt(battery_pct, 0))
    return frame("OSI," + ",".join(fields))


def build_compass(heading_deg: float, pitch_deg: float, roll_deg: float, temp_c: float,
                  depth_ft: float) -> bytes:
    """``$C<heading>P<pitch>R<roll>T<temp>D<depth ft>``."""
    return frame(f"C{_fmt(heading_deg)}P{_fmt(pitch_deg, 2)}R{_fmt(roll_deg, 2)}"
                 f"T{_fmt(temp_c)}D{_fmt(depth_ft, 2)}")


def build_opi(percent: float, wh_remaining: float, watts: float, volts: float, amps: float,
              minutes: float, charge_state: str = "D", leak: str = "0") -> bytes:
    """``$OPI`` battery report."""
    return frame(f"OPI,{_fmt(percent, 0)},{_fmt(wh_remaining, 1)},{_fmt(watts, 1)},{_fmt(volts, 2)},"
                 f"{_fmt(amps, 2)},{_fmt(minutes, 0)},{charge_state},{leak}")


def _ddmm(value: float, degree_digits: int) -> str:
    degrees = int(abs(value))
    minutes = (abs(value) - degrees) * 60.0
    if round(minutes, 4) >= 60.0:
        degrees, minutes = degrees + 1, 0.0
    return f"{degrees:0{degree_digits}d}{minutes:07.4f}"


def build_gprmc(utc_s: float, *, lat: float | None, lon: float | None, valid: bool,
                speed_kn: float = 0.0, course_deg: float = 0.0) -> bytes:
    """``$GPRMC`` at ``utc_s`` (s since 1970, centisecond resolution). Without a fix (``valid``
    False) the position fields are left empty but the time is still sent."""
    centis = int(round(utc_s * 100.0))
    whole, cs = divmod(centis, 100)
    tm = time.gmtime(whole)
    hhmmss = f"{tm.tm_hour:02d}{tm.tm_min:02d}{tm.tm_sec:02d}.{cs:02d}"
    date = f"{tm.tm_mday:02d}{tm.tm_mon:02d}{tm.tm_year % 100:02d}"
    if valid and lat is not None and lon is not None:
        pos = f"{_ddmm(lat, 2)},{'N' if lat >= 0 else 'S'},{_ddmm(lon, 3)},{'E' if lon >= 0 else 'W'}"
        status = "A"
    else:
        pos, status = ",,,", "V"
    return frame(f"GPRMC,{hhmmss},{status},{pos},{_fmt(speed_kn)},{_fmt(course_deg)},{date},,,"
                 f"{'A' if status == 'A' else 'N'}")


def build_dvl(vx: float, vy: float, vz: float, x_dist: float, y_dist: float,
              depth_from_surface: float, altitude: float) -> bytes:
    """``$DVL`` in the frontseat's units (the emulator uses feet and ft/s)."""
    return frame("DVL," + ",".join(_fmt(v, 2) for v in (vx, vy, vz, x_dist, y_dist, depth_from_surface, altitude)))


def build_sensor_value(name: str, value: float) -> bytes:
    """``$PNEST,name,value`` (value with 6 significant decimals)."""
    return frame(f"PNEST,{name},{_fmt(value, 6)}")
