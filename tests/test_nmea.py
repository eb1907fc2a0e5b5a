"""The Remote Helm codec and the unit conversions: framing, checksums, records, builders."""

from __future__ import annotations

import calendar
import math
import random
import re
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autonomy.vehicles import nmea, units
from autonomy.vehicles.base import DesiredCourse
from autonomy.vehicles.iver2 import oms_for_course

SENTENCE_END = re.compile(rb"\*[0-9A-F]{2}\r\n$")


# -- checksums and framing -------------------------------------------------------------------
def test_checksums_match_the_published_examples():
    assert nmea.frame("OMSTOP,0") == b"$OMSTOP,0*06\r\n"
    assert nmea.frame("ACK,8,0,0") == b"$ACK,8,0,0*5D\r\n"
    rec = nmea.parse_sentence(b"$C82.8P-3.89R-2.63T20.3D3.2*78")
    assert rec == nmea.Compass(82.8, -3.89, -2.63, 20.3, 3.2)


def test_checksum_is_two_uppercase_zero_padded_hex_digits():
    # "AJ" XORs to 0x0B: it must be written "0B", not "B" or "0b"
    assert nmea.checksum("AJ") == "0B"
    assert nmea.frame("AJ") == b"$AJ*0B\r\n"
    for body in ("OSD,G,C,S,P,,,,", "OMS,12.5,10.0,45.0,2.5,5", "AJ", "ACK,9,1,26"):
        assert SENTENCE_END.search(nmea.frame(body))


def test_lowercase_checksum_is_accepted_on_input():
    assert isinstance(nmea.parse_sentence(b"$OMSTOP,0*06"), nmea.Omstop)
    assert nmea.split_sentence("$AJ*0b") == ["AJ"]


@pytest.mark.parametrize("line, error", [
    (b"$OMSTOP,0*07", nmea.ChecksumError),      # wrong checksum
    (b"$OMSTOP,0", nmea.ChecksumError),         # none at all
    (b"$OMSTOP,0*6", nmea.ChecksumError),       # not two digits
    (b"$OMSTOP,0*G6", nmea.ChecksumError),      # not hex
    (b"OMSTOP,0*06", nmea.SentenceError),       # no $
    (b"$OMS\xff,0*06", nmea.SentenceError),     # not ASCII
    (b"$*00", nmea.SentenceError),              # empty body
])
def test_bad_lines_raise_the_right_error(line, error):
    with pytest.raises(error):
        nmea.parse_sentence(line)


@pytest.mark.parametrize("body, message", [
    ("OPI,-5,464.0,50.0,15.8,3.2,540,D,0", "OPI percent: out of range"),        # a negative battery
    ("OPI,80,-464.0,50.0,15.8,3.2,540,D,0", "OPI Wh: out of range"),
    ("ACK,9,-1,0", "ACK: a negative type, status or error"),
    ("ACK,9,1,-20", "ACK: a negative type, status or error"),
    ("GPRMC,120000.00,A,3842.00,N,07632.40,W,0.0,0.0,310222,,", "RMC: time or date out of range"),  # 31 Feb
    ("OMS,90*1,10.0,45.0,2.5,5", "a '$' or '*' inside it"),
])
def test_values_no_vehicle_reports_are_bad_sentences(body, message):
    """Range checks the audit found missing: each used to pass as a reading (31 Feb as 3 March)."""
    with pytest.raises(nmea.SentenceError, match=message.replace("(", r"\(").replace("$", r"\$").replace("*", r"\*")):
        nmea.parse_sentence(nmea.frame(body))


def test_an_altimeter_beyond_the_deepest_ocean_is_refused_and_a_leap_day_is_a_date():
    base = dict(mode="A", lat=38.701, lon=-76.539, speed_kn=2.0)
    assert nmea.parse_sentence(nmea.build_osi(**base, altimeter_ft=12.5)).altimeter_ft == 12.5
    assert nmea.parse_sentence(nmea.build_osi(**base, altimeter_ft=-1.0)).altimeter_ft == -1.0  # no bottom lock
    with pytest.raises(nmea.SentenceError, match="OSI altimeter: out of range"):
        nmea.parse_sentence(nmea.build_osi(**base, altimeter_ft=1e6))
    rmc = nmea.parse_sentence(nmea.frame("GPRMC,120000.00,A,3842.00,N,07632.40,W,0.0,0.0,290224,,"))
    assert rmc.utc_s == calendar.timegm((2024, 2, 29, 12, 0, 0, 0, 0, 0))


@pytest.mark.parametrize("field", ["nan", "inf", "1e3", "1_0", "--1", "0x10", " ", "9" * 400, "-" + "9" * 400])
def test_numbers_are_strict(field):
    body = f"OMS,{field},10.0,45.0,2.5,5"
    if field.strip():
        with pytest.raises(nmea.SentenceError):
            nmea.parse_sentence(nmea.frame(body))
    else:
        with pytest.raises(nmea.SentenceError, match="needs"):
            nmea.parse_sentence(nmea.frame(body))


def test_out_of_range_positions_are_rejected():
    with pytest.raises(nmea.SentenceError):
        nmea.parse_sentence(nmea.build_osi(mode="W", lat=91.0, lon=0.0, speed_kn=0.0))
    with pytest.raises(nmea.SentenceError):
        nmea.parse_sentence(nmea.frame("GPRMC,120000.00,A,3861.0000,N,07632.4000,W,0.0,0.0,050619,,,A"))


OSI_BODY = "OSI,8080808080,W,1,38.695000,-76.527000,1.94,10.0,N,12.0,,-11.0,m1,100,90.0,6.56,0"


@pytest.mark.parametrize("old, new", [(",1.94,", ",-1.94,"),   # negative speed
                                      (",90.0,", ",400.0,"),  # heading beyond [0, 360)
                                      (",90.0,", ",-90.0,"), (",90.0,", ",360.5,"),
                                      (",1.94,", ",463.0,"),  # a speed no frontseat makes
                                      (",6.56,", ",-50.00,"), (",6.56,", ",7000000.00,")])  # depths
def test_osi_speed_and_heading_out_of_range_are_rejected(old, new):
    assert nmea.parse_sentence(nmea.frame(OSI_BODY)).speed_kn == 1.94
    with pytest.raises(nmea.SentenceError, match="out of range"):
        nmea.parse_sentence(nmea.frame(OSI_BODY.replace(old, new)))


def test_heading_360_is_north_and_a_compass_heading_out_of_range_is_rejected():
    assert nmea.parse_sentence(nmea.frame(OSI_BODY.replace(",90.0,", ",360.0,"))).true_heading_deg == 0.0
    assert nmea.parse_sentence(nmea.frame("C360.0P0.0R0.0T20.0D3.2")).heading_deg == 0.0
    with pytest.raises(nmea.SentenceError, match="out of range"):
        nmea.parse_sentence(nmea.frame("C400.0P0.0R0.0T20.0D3.2"))
    with pytest.raises(nmea.SentenceError, match="C depth: out of range"):
        nmea.parse_sentence(nmea.frame("C10.0P0.0R0.0T20.0D99999.0"))
    assert nmea.parse_sentence(nmea.frame("C10.0P0.0R0.0T20.0D-0.4")).depth_ft == -0.4  # a sensor offset


def test_framer_joins_partial_lines_and_drops_noise_fragments_and_runs():
    f = nmea.LineFramer(max_line=64)
    ack = nmea.build_ack(8, 0, 0)
    assert f.feed(b"noise" + ack[:5]) == []
    assert f.feed(ack[5:] + b"\x00\xff") == [ack.rstrip(b"\r\n")]
    assert f.noise_bytes == 7
    # a sentence cut short by the start of the next one is a truncated fragment
    assert f.feed(b"$OSI,8080,W" + ack) == [ack.rstrip(b"\r\n")]
    assert f.truncated == 1
    # a run longer than the limit without an end is dropped, and the next line still comes out
    assert f.feed(b"$" + b"x" * 200) == []
    assert f.feed(b"\n" + ack) == [ack.rstrip(b"\r\n")]
    assert f.overlong == 1
    # a bare LF ends a line as well as CR LF
    assert f.feed(b"$OMSTOP,0*06\n") == [b"$OMSTOP,0*06"]


def test_trailing_blanks_after_the_checksum_are_not_a_checksum_error():
    assert nmea.parse_sentence(b"$ACK,8,0,0*5D ") == nmea.Ack(8, 0, 0)
    assert nmea.parse_sentence(b"$ACK,8,0,0*5D \t\r\n") == nmea.Ack(8, 0, 0)
    with pytest.raises(nmea.ChecksumError):
        nmea.parse_sentence(b"$ACK,8,0,0*5D x")  # anything but blanks is still wrong


def test_framer_ends_lines_at_cr_alone_as_at_cr_lf_and_lf():
    ack, stop = nmea.build_ack(8, 0, 0).rstrip(b"\r\n"), nmea.build_omstop().rstrip(b"\r\n")
    f = nmea.LineFramer()
    assert f.feed(ack + b"\r" + stop + b"\r") == [ack, stop]  # nothing is left waiting for a LF
    assert f.feed(ack + b" \r\n" + stop + b"\n") == [ack + b" ", stop]
    assert (f.truncated, f.overlong, f.noise_bytes) == (0, 0, 0)
    # a CR LF split between two reads: the LF is the end of the line, not noise
    assert f.feed(ack + b"\r") == [ack] and f.feed(b"\n" + stop + b"\r\n") == [stop]
    assert f.noise_bytes == 0


@given(st.lists(st.integers(min_value=1, max_value=40), min_size=1, max_size=60))
def test_framer_output_does_not_depend_on_how_the_stream_is_chunked(cuts):
    stream = b"".join([nmea.build_ack(8, 0, 0), b"junk", nmea.build_omstop(),
                       nmea.build_osd("GCSP"), b"$trunc", nmea.build_oms(1.0, 2.0, 45.0, 2.5, 5),
                       nmea.build_ack(9, 0, 0).replace(b"\r\n", b"\r"), nmea.build_ack(1, 0, 0)])
    whole = nmea.LineFramer().feed(stream)
    f, out, pos = nmea.LineFramer(), [], 0
    for n in cuts:
        out += f.feed(stream[pos:pos + n])
        pos += n
    out += f.feed(stream[pos:])
    assert out == whole and len(whole) == 6
    assert (f.noise_bytes, f.truncated) == (4, 1)


# -- records -----------------------------------------------------------------------------------
def test_osi_round_trip_in_goby_field_order():
    line = nmea.build_osi(mode="mP", lat=38.7012345, lon=-76.5398765, speed_kn=2.53, error="Sed",
                          altimeter_ft=12.5, park_time_s=42, declination_deg=-11.0, mission="demo",
                          remaining_time=3600, true_heading_deg=271.5, depth_ft=9.84,
                          srp_active=True)
    rec = nmea.parse_sentence(line.strip())
    assert isinstance(rec, nmea.Osi)
    assert (rec.mode, rec.error, rec.mission) == ("mP", "Sed", "demo")
    assert rec.lat == pytest.approx(38.701235, abs=1e-6) and rec.lon == pytest.approx(-76.539877, abs=1e-6)
    assert (rec.speed_kn, rec.altimeter_ft, rec.park_time_s) == (2.53, 12.5, 42.0)
    assert (rec.declination_deg, rec.remaining_time, rec.true_heading_deg, rec.depth_ft) == (-11.0, 3600, 271.5, 9.84)
    assert rec.extra == ("1",)


@pytest.mark.parametrize("tail, active", [
    ((), False), (("0",), False), (("1",), True), (("Y",), True), (("85",), False),  # goby3: SRP at 16
    (("85", "1"), True), (("1", "0"), False), (("0", "1"), True), (("85", "0"), False),  # Iver3: % at 16, SRP at 17
    (("1", "x"), True)])  # field 17 not a flag: not the Iver3 layout, so 16 is the flag
def test_the_safety_return_flag_is_read_from_field_16_or_the_iver3_field_17(tail, active):
    rec = nmea.parse_sentence(nmea.frame(",".join(["OSI", "8080808080", "W", *[""] * 13, *tail])))
    assert rec.extra == tail and rec.safety_return_active is active


def test_the_builder_writes_either_osi_layout():
    goby = nmea.parse_sentence(nmea.build_osi(mode="W", lat=38.7, lon=-76.5, speed_kn=0.0, srp_active=True))
    iver3 = nmea.parse_sentence(nmea.build_osi(mode="W", lat=38.7, lon=-76.5, speed_kn=0.0, battery_pct=1))
    assert (goby.extra, goby.safety_return_active) == (("1",), True)
    assert (iver3.extra, iver3.safety_return_active) == (("1", "0"), False)


@pytest.mark.parametrize("leak, leaking", [("0", False), ("", False), ("N", False), ("x", False),
                                           ("1", True), ("Y", True), ("2", True)])
def test_the_opi_leak_field(leak, leaking):
    assert nmea.parse_sentence(nmea.build_opi(80, 464.0, 50.0, 15.8, 3.2, 540, leak=leak)).leaking is leaking


def test_osi_with_missing_optional_fields_parses():
    rec = nmea.parse_sentence(nmea.frame("OSI,8080808080,S,,,,,,N"))
    assert isinstance(rec, nmea.Osi) and rec.mode == "S" and rec.lat is None and rec.depth_ft is None


def test_gprmc_carries_time_to_the_centisecond_and_position_both_hemispheres():
    t = 1559743199.99  # 2019-06-05 13:59:59.99 UTC
    for lat, lon in ((38.7, -76.54), (-33.85, 151.21)):
        rec = nmea.parse_sentence(nmea.build_gprmc(t, lat=lat, lon=lon, valid=True).strip())
        assert isinstance(rec, nmea.Gprmc) and rec.valid
        assert rec.utc_s == pytest.approx(t, abs=0.006)
        # ddmm.mmmm keeps 1e-4 minutes: under 0.2 m
        assert abs(rec.lat - lat) * 111e3 < 0.2 and abs(rec.lon - lon) * 111e3 < 0.2
    void = nmea.parse_sentence(nmea.build_gprmc(t + 86400.0, lat=None, lon=None, valid=False).strip())
    assert not void.valid and void.lat is None and void.utc_s == pytest.approx(t + 86400.0, abs=0.006)


def test_ack_opi_osd_oms_and_sensor_value():
    assert nmea.parse_sentence(nmea.build_ack(9, 1, 26).strip()) == nmea.Ack(9, 1, 26)
    opi = nmea.parse_sentence(nmea.build_opi(87, 504.6, 61.2, 16.3, 3.75, 494).strip())
    assert (opi.percent, opi.wh_remaining, opi.charge_state) == (87.0, 504.6, "D")
    assert nmea.build_osd("GCSP") == b"$OSD,G,C,S,P,,,,*5F\r\n"  # goby3's request
    assert nmea.parse_sentence(nmea.build_osd("GD").strip()).flags == frozenset({"G", "D"})
    oms = nmea.parse_sentence(nmea.build_oms(359.9, 10.0, 45.0, 2.5, 5).strip())
    assert oms == nmea.Oms(359.9, 10.0, 45.0, 2.5, 5.0)
    assert nmea.parse_sentence(nmea.build_sensor_value("PLUME", 42.5).strip()) == nmea.SensorValue("PLUME", 42.5)
    assert isinstance(nmea.parse_sentence(nmea.frame("XYZ,1,2")), nmea.Unknown)


# -- units -------------------------------------------------------------------------------------------
def test_unit_constants():
    assert units.feet_to_metres(1.0) == 0.3048
    assert units.knots_to_mps(1.0) == pytest.approx(0.514444, abs=1e-6)
    assert units.metres_to_feet(0.3048) == pytest.approx(1.0)
    assert units.heading_deg_to_rad(-90.0) == pytest.approx(1.5 * math.pi)
    assert units.heading_rad_to_deg(-math.pi / 2) == pytest.approx(270.0)
    assert units.hectojoules_to_wh(36) == pytest.approx(1.0)


def test_oms_from_a_course_converts_units_and_wraps_heading():
    line = oms_for_course(DesiredCourse(heading=math.radians(359.97), depth=3.048, speed=1.3), 30.0, 5)
    rec = nmea.parse_sentence(line.strip())
    assert rec.heading_deg == 0.0  # 359.97 rounds to 360.0, written as 0.0
    assert rec.depth_ft == 10.0 and rec.speed_kn == 2.5 and rec.max_pitch_deg == 30.0 and rec.timeout_s == 5
    negative = nmea.parse_sentence(oms_for_course(DesiredCourse(-math.pi / 2, -1.0, -0.5), 45.0, 5).strip())
    assert (negative.heading_deg, negative.depth_ft, negative.speed_kn) == (270.0, 0.0, 0.0)


@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_heading_text_is_always_in_range(rad):
    deg = float(units.heading_deg_text(rad))
    assert 0.0 <= deg < 360.0
    back = units.heading_deg_to_rad(deg)
    err = abs((back - rad + math.pi) % (2 * math.pi) - math.pi)
    assert err <= math.radians(0.05) + 1e-9


# -- hostile input ----------------------------------------------------------------------------------
def _valid_lines() -> list[bytes]:
    return [nmea.build_osi(mode="A", lat=38.7, lon=-76.54, speed_kn=2.5, true_heading_deg=90.0, depth_ft=9.8),
            nmea.build_gprmc(1559743200.0, lat=38.7, lon=-76.54, valid=True),
            nmea.build_compass(90.0, 1.0, -1.0, 20.0, 9.8), nmea.build_ack(9, 1, 26),
            nmea.build_opi(90, 500.0, 60.0, 16.0, 3.7, 400), nmea.build_oms(90.0, 10.0, 45.0, 2.5, 5),
            nmea.build_dvl(1.0, 0.0, 0.0, 10.0, 0.0, 9.8, 12.0), nmea.build_sensor_value("PLUME", 3.0)]


def test_a_number_too_long_for_a_float_is_an_nmea_error_not_an_overflow():
    """400 digits read as inf, and an integer field then raised OverflowError out of the parser
    (the 256-byte line limit hid it from the byte path, not from a caller's own lines)."""
    from autonomy.geo import LocalFrame
    from autonomy.vehicles.iver2 import Iver2Vehicle

    line = nmea.frame("ACK," + "9" * 400 + ",0,0")
    with pytest.raises(nmea.SentenceError, match="ACK type: out of range"):
        nmea.parse_sentence(line)
    drv = Iver2Vehicle(None, frame=LocalFrame(38.7, -76.5))
    drv.handle_line(line, 0.0)  # never raises: counted as a bad sentence
    assert drv.link_status.garbled == 1 and drv.link_status.sentences_ok == 0


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_raise_only_nmea_errors(data):
    try:
        nmea.parse_sentence(data)
    except nmea.NmeaError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_valid_lines()), st.lists(st.tuples(st.integers(0, 200), st.integers(0, 255)), max_size=4),
       st.booleans())
def test_mutated_sentences_raise_only_nmea_errors(line, edits, refresh_checksum):
    body = bytearray(line.strip()[1:-3])
    for pos, byte in edits:
        if body:
            body[pos % len(body)] = byte
    text = body.decode("latin-1")
    mutated = ("$" + text + "*" + (nmea.checksum(text) if refresh_checksum and text.isascii() else "00"))
    try:
        rec = nmea.parse_sentence(mutated.encode("latin-1"))
    except nmea.NmeaError:
        return
    assert rec is not None


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("$*,.-0123456789ACDGNOPRSTVWX\r\n ")), max_size=200))
def test_sentence_shaped_text_raises_only_nmea_errors(text):
    for line in nmea.LineFramer().feed(text.encode("ascii")):
        try:
            nmea.parse_sentence(line)
        except nmea.NmeaError:
            pass


def test_parser_throughput_and_garbage_framing_speed():
    """The codec handles well over a frontseat's rate (a few sentences per second)."""
    lines = [ln.strip() for ln in _valid_lines()] * 500
    t0 = time.perf_counter()
    for ln in lines:
        nmea.parse_sentence(ln)
    rate = len(lines) / (time.perf_counter() - t0)
    garbage = random.Random(1).randbytes(1_000_000)
    framer = nmea.LineFramer()
    t0 = time.perf_counter()
    framer.feed(garbage)
    garbage_s = time.perf_counter() - t0
    assert framer.noise_bytes + framer.truncated + framer.overlong > 0
    print(f"parse: {rate:,.0f} sentences/s; frame 1 MB of random bytes: {garbage_s * 1e3:.0f} ms")
    assert rate > 5_000
    assert garbage_s < 1.0
