"""Every unit conversion between the autonomy (SI, compass radians) and vehicle protocols.

The autonomy works in metres, seconds, m/s and compass radians (0 = north, clockwise). The
Iver2 Remote Helm speaks feet, knots and true-heading degrees; MAVLink speaks 1e-7 degrees,
millimetres, cm/s and centidegrees. Converting only here keeps each factor written once.
"""

from __future__ import annotations

import math

METRES_PER_FOOT = 0.3048
MPS_PER_KNOT = 1852.0 / 3600.0  # 0.514444... m/s
TWO_PI = 2.0 * math.pi


def wrap_heading(radians: float) -> float:
    """Any angle (rad) as a compass heading in [0, 2 pi) (a tiny negative angle gives 0, not 2 pi)."""
    wrapped = radians % TWO_PI
    return 0.0 if wrapped >= TWO_PI else wrapped


def feet_to_metres(feet: float) -> float:
    """Feet -> metres."""
    return feet * METRES_PER_FOOT


def metres_to_feet(metres: float) -> float:
    """Metres -> feet."""
    return metres / METRES_PER_FOOT


def knots_to_mps(knots: float) -> float:
    """Knots -> metres per second."""
    return knots * MPS_PER_KNOT


def mps_to_knots(mps: float) -> float:
    """Metres per second -> knots."""
    return mps / MPS_PER_KNOT


def heading_deg_to_rad(degrees: float) -> float:
    """Heading in degrees clockwise from north -> compass radians in [0, 2 pi)."""
    return wrap_heading(math.radians(degrees))


def heading_rad_to_deg(radians: float) -> float:
    """Compass radians -> heading in degrees clockwise from north, in [0, 360)."""
    deg = math.degrees(radians) % 360.0
    return 0.0 if deg >= 360.0 else deg


def heading_deg_text(radians: float, decimals: int = 1) -> str:
    """Compass radians as heading degrees text in [0, 360) with ``decimals`` places.

    Rounding can turn 359.96 into "360.0"; that is written as "0.0" instead.
    """
    text = f"{heading_rad_to_deg(radians):.{decimals}f}"
    return f"{0.0:.{decimals}f}" if float(text) >= 360.0 else text


# -- MAVLink integer encodings -------------------------------------------------------------
def degE7_to_deg(value: int) -> float:
    """MAVLink 1e-7 degrees -> degrees."""
    return value * 1e-7


def deg_to_degE7(degrees: float) -> int:
    """Degrees -> MAVLink 1e-7 degrees (int32)."""
    return int(round(degrees * 1e7))


def mm_to_m(mm: float) -> float:
    """Millimetres -> metres."""
    return mm / 1000.0


def cms_to_mps(cms: float) -> float:
    """Centimetres per second -> metres per second."""
    return cms / 100.0


def cdeg_to_rad(cdeg: float) -> float:
    """MAVLink heading in centidegrees -> compass radians in [0, 2 pi)."""
    return wrap_heading(math.radians(cdeg / 100.0))


def rad_to_cdeg(radians: float) -> int:
    """Compass radians -> MAVLink heading centidegrees in [0, 35999]."""
    return int(round(heading_rad_to_deg(radians) * 100.0)) % 36000


def hectojoules_to_wh(hj: float) -> float:
    """MAVLink energy in hectojoules (100 J) -> watt-hours."""
    return hj * 100.0 / 3600.0


def wh_to_hectojoules(wh: float) -> int:
    """Watt-hours -> MAVLink hectojoules (100 J)."""
    return int(round(wh * 3600.0 / 100.0))
