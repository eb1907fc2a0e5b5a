"""Iver2 dynamics: a kinematic model good enough to make guidance and surveys honest.

Heading turns toward the command at a limited rate, speed follows the command with a first-order
lag, depth moves toward the command at a limited vertical rate (set by the maximum pitch), and
depth holding wanders with a first-order (Ornstein-Uhlenbeck) error, as the paper's vehicle did
(day 2 dipped below the model). Energy is hotel load plus propulsion growing with speed cubed,
sized so that cruise at 1.3 m/s gives about 27 km of endurance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Iver2Params:
    """Vehicle constants (SI). ``turn_rate`` rad/s, ``depth_rate`` m/s, ``*_tau`` s, power in W."""

    cruise_speed: float = 1.3
    max_speed: float = 2.0
    turn_rate: float = math.radians(8.0)
    depth_rate: float = 0.35
    speed_tau: float = 4.0
    depth_noise_std: float = 0.08
    depth_noise_tau: float = 20.0
    battery_capacity_wh: float = 580.0
    hotel_w: float = 40.0
    propulsion_w_per_m3s3: float = 22.8
    integration_dt: float = 0.5

    def endurance_m(self) -> float:
        """Distance (m) a full battery covers at cruise speed."""
        power = self.hotel_w + self.propulsion_w_per_m3s3 * self.cruise_speed**3
        return self.battery_capacity_wh * 3600.0 / power * self.cruise_speed


#: parameters that may be 0 (no noise, no hotel load); every other one must be positive
_MAY_BE_ZERO = {"depth_noise_std", "hotel_w", "propulsion_w_per_m3s3"}


def params_from_table(table: dict, where: str) -> Iver2Params:
    """Iver2Params from a mission's ``[vehicle] iver2`` table; UserError naming ``where`` and the key."""
    from autonomy.errors import UserError, did_you_mean

    known = Iver2Params.__dataclass_fields__
    for k, v in table.items():
        if k not in known:
            raise UserError(f"{where}.{k}: unknown Iver2 parameter{did_you_mean(k, known)}; known: {', '.join(known)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UserError(f"{where}.{k}: expected a number, got {v!r}")
        if v < 0 or (v == 0 and k not in _MAY_BE_ZERO):
            raise UserError(f"{where}.{k}: must be {'>= 0' if k in _MAY_BE_ZERO else 'positive'}, got {v!r}")
    p = Iver2Params(**{k: float(v) for k, v in table.items()})
    if p.cruise_speed > p.max_speed:
        raise UserError(f"{where}.cruise_speed: {p.cruise_speed:g} m/s exceeds max_speed {p.max_speed:g} m/s")
    if not MIN_INTEGRATION_DT_S <= p.integration_dt <= 5.0:
        raise UserError(f"{where}.integration_dt: {MIN_INTEGRATION_DT_S:g} to 5 s, got {p.integration_dt:g} "
                        "(a finer step only slows the simulation: the dynamics' time constants are seconds)")
    return p


#: s: the finest integration step accepted (a 4.5 h mission is then 1.6 million steps)
MIN_INTEGRATION_DT_S = 0.01


def wrap_angle(a: float) -> float:
    """Wrap an angle (rad) to (-pi, pi]."""
    a = math.fmod(a + math.pi, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - math.pi


@dataclass
class Iver2Body:
    """True state of the hull: position (m), depth (m, down), compass heading (rad), speed (m/s)."""

    x: float
    y: float
    depth: float
    heading: float
    speed: float
    energy_used_wh: float = 0.0
    distance_m: float = 0.0
    depth_nominal: float = 0.0
    depth_error: float = 0.0


def step_body(body: Iver2Body, p: Iver2Params, heading_cmd: float, depth_cmd: float,
              speed_cmd: float, current: tuple[float, float], dt: float,
              rng: np.random.Generator) -> None:
    """Advance the hull ``dt`` seconds toward the command (in place). ``current`` is (east, north) m/s."""
    dh = wrap_angle(heading_cmd - body.heading)
    max_turn = p.turn_rate * dt
    body.heading = (body.heading + max(-max_turn, min(max_turn, dh))) % TWO_PI
    speed_cmd = max(0.0, min(p.max_speed, speed_cmd))
    body.speed += (speed_cmd - body.speed) * (1.0 - math.exp(-dt / p.speed_tau))
    # vertical rate scales with forward speed (pitch-driven) but the Iver2 floats up when stopped
    target = max(0.0, depth_cmd)
    rate = p.depth_rate * max(0.25, min(1.0, body.speed / p.cruise_speed))
    dz = target - body.depth_nominal
    body.depth_nominal += max(-rate * dt, min(rate * dt, dz))
    a = math.exp(-dt / p.depth_noise_tau)
    body.depth_error = a * body.depth_error + p.depth_noise_std * math.sqrt(1 - a * a) * float(rng.standard_normal())
    # near the surface the hull rides the waterline: the holding error fades out
    fade = min(1.0, body.depth_nominal / 0.5)
    body.depth = max(0.0, body.depth_nominal + fade * body.depth_error)
    vx = body.speed * math.sin(body.heading) + current[0]
    vy = body.speed * math.cos(body.heading) + current[1]
    body.x += vx * dt
    body.y += vy * dt
    body.distance_m += body.speed * dt
    power = p.hotel_w + p.propulsion_w_per_m3s3 * body.speed**3
    body.energy_used_wh += power * dt / 3600.0
