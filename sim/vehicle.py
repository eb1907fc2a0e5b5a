"""The in-process simulated Iver2 behind the same :class:`VehicleInterface` a real link uses.

Each ``wait_for_tick(period)`` integrates the hull for ``period`` seconds of simulation time with
the last commanded course, then reads the plume sensor at the *true* position and reports the
*navigated* position (dead reckoning with drift underwater, reset by a GPS fix at the surface).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from autonomy.vehicles.base import DesiredCourse, VehicleState
from sim.faults import FaultSchedule
from sim.iver2 import Iver2Body, Iver2Params, step_body
from sim.plume import PlumeField


@dataclass(frozen=True)
class NavErrorParams:
    """Dead-reckoning error underwater: ``drift_fraction`` of distance travelled, as a heading-
    fixed bias direction, plus a random walk of ``random_walk_m_per_sqrt_s``. GPS at the surface
    (depth < ``gps_depth_m``) gives a fix after ``fix_delay_s`` (uniform in the range)."""

    drift_fraction: float = 0.0
    random_walk_m_per_sqrt_s: float = 0.0
    gps_depth_m: float = 0.5
    fix_delay_s: tuple[float, float] = (5.0, 20.0)


@dataclass(frozen=True)
class SensorParams:
    """Plume sensor: additive Gaussian ``noise_std`` (field units)."""

    noise_std: float = 0.0


class SimVehicle:
    """A simulated Iver2: hull dynamics, plume sensor, battery, dead-reckoned navigation, GPS."""

    def __init__(self, plume: PlumeField | None, start_xy: tuple[float, float], *,
                 params: Iver2Params = Iver2Params(), nav: NavErrorParams = NavErrorParams(),
                 sensor: SensorParams = SensorParams(), current: tuple[float, float] = (0.0, 0.0),
                 start_heading: float = 0.0, seed: int = 0, start_time_s: float = 0.0,
                 faults: FaultSchedule | None = None) -> None:
        self.plume = plume
        self.params = params
        self.nav = nav
        self.sensor = sensor
        self.current = current
        self.rng = np.random.default_rng(seed)
        self.body = Iver2Body(x=start_xy[0], y=start_xy[1], depth=0.0, heading=start_heading, speed=0.0)
        self.time_s = start_time_s
        self.nav_x, self.nav_y = start_xy
        self._drift_dir = float(self.rng.uniform(0, 2 * math.pi))
        self._course = DesiredCourse.stop()
        self._fix_due_at: float | None = None
        self._last_fix_s = start_time_s
        self.gps_fixes = 0
        self.last_nav_jump_m = 0.0
        self.faults = faults or FaultSchedule([])
        self._last_report: VehicleState | None = None
        self._water = current

    # -- VehicleInterface -------------------------------------------------------------------
    def command(self, course: DesiredCourse) -> None:
        """Hold this course until the next command."""
        self._course = course

    def wait_for_tick(self, period_s: float) -> VehicleState:
        """Integrate ``period_s`` seconds of simulation time and return the new navigated state."""
        dt_max = self.params.integration_dt
        n = max(1, int(math.ceil(period_s / dt_max - 1e-9)))
        dt = period_s / n
        b, c = self.body, self._course
        current = self.current
        water = getattr(self.plume, "current", None)
        if water is not None:  # the plume world's own currents carry the vehicle too
            ce, cn = water(self.time_s, b.x, b.y, b.depth)
            current = (current[0] + ce, current[1] + cn)
        self._water = current
        if self.faults:
            push = self.faults.extra_current(self.time_s)
            current = (current[0] + push[0], current[1] + push[1])
            b.energy_used_wh += self.faults.battery_drops(self.time_s)
        for _ in range(n):
            x0, y0 = b.x, b.y
            step_body(b, self.params, c.heading, c.depth, c.speed, current, dt, self.rng)
            # navigation integrates what the DVL/compass measure: water-relative motion, minus drift
            step = math.hypot(b.x - x0, b.y - y0)
            ex = self.nav.drift_fraction * step * math.cos(self._drift_dir)
            ey = self.nav.drift_fraction * step * math.sin(self._drift_dir)
            if self.nav.random_walk_m_per_sqrt_s > 0 and b.depth > self.nav.gps_depth_m:
                ex += self.nav.random_walk_m_per_sqrt_s * math.sqrt(dt) * float(self.rng.standard_normal())
                ey += self.nav.random_walk_m_per_sqrt_s * math.sqrt(dt) * float(self.rng.standard_normal())
            self.nav_x += (b.x - x0) + ex
            self.nav_y += (b.y - y0) + ey
        self.time_s += period_s
        self._update_gps()
        if self.faults and self._last_report is not None and self.faults.active("state_silence", self.time_s):
            # the vehicle has gone quiet: the autonomy keeps its clock but sees an ageing state
            stale = self._last_report
            return dataclasses.replace(stale, time_s=self.time_s, state_age_s=self.time_s - stale.time_s)
        self._last_report = self.state()
        return self._last_report

    def close(self) -> None:
        """Nothing to release in simulation."""

    def restore(self, logged: dict) -> None:
        """Continue from a logged state (``--resume``): time, true and navigated position, depth,
        heading, speed, energy used and the last GPS fix."""
        b = self.body
        self.time_s = float(logged["time_s"])
        tx, ty = logged.get("true_x"), logged.get("true_y")
        b.x = float(tx) if tx is not None and math.isfinite(tx) else float(logged["x"])
        b.y = float(ty) if ty is not None and math.isfinite(ty) else float(logged["y"])
        b.depth = b.depth_nominal = float(logged["depth"])
        b.heading = float(logged["heading"])
        b.speed = float(logged["speed"])
        cap = float(logged.get("battery_capacity_wh") or self.params.battery_capacity_wh)
        if logged.get("battery_wh") is not None and math.isfinite(logged["battery_wh"]):
            b.energy_used_wh = cap - float(logged["battery_wh"])
        self.nav_x, self.nav_y = float(logged["x"]), float(logged["y"])
        age = logged.get("gps_fix_age_s")
        self._last_fix_s = self.time_s - (float(age) if age is not None and math.isfinite(age) else 0.0)
        self._last_report = None

    # -- helpers ----------------------------------------------------------------------------
    def _update_gps(self) -> None:
        at_surface = self.body.depth < self.nav.gps_depth_m
        if not at_surface or (self.faults and self.faults.active("gps_denied", self.time_s)):
            self._fix_due_at = None
            return
        if self._fix_due_at is None:
            lo, hi = self.nav.fix_delay_s
            self._fix_due_at = self.time_s + float(self.rng.uniform(lo, hi))
        if self.time_s >= self._fix_due_at:
            self.last_nav_jump_m = math.hypot(self.body.x - self.nav_x, self.body.y - self.nav_y)
            self.nav_x, self.nav_y = self.body.x, self.body.y
            self._last_fix_s = self.time_s
            self._fix_due_at = self.time_s + 1.0  # a fix each second while on the surface
            self.gps_fixes += 1

    def read_sensor(self) -> float:
        """Plume value at the true hull position (NaN where the field has no data)."""
        if self.plume is None or (self.faults and self.faults.active("sensor_dropout", self.time_s)):
            return math.nan
        b = self.body
        v = float(self.plume.sample(self.time_s, b.x, b.y, b.depth))
        if self.sensor.noise_std > 0 and not math.isnan(v):
            v += self.sensor.noise_std * float(self.rng.standard_normal())
        return v

    def state(self) -> VehicleState:
        """The navigated state as the autonomy sees it."""
        b, p = self.body, self.params
        fix_age = self.time_s - self._last_fix_s
        return VehicleState(
            time_s=self.time_s, x=self.nav_x, y=self.nav_y, depth=b.depth, heading=b.heading,
            speed=b.speed, reading=self.read_sensor(),
            battery_wh=p.battery_capacity_wh - b.energy_used_wh, battery_capacity_wh=p.battery_capacity_wh,
            gps_fix=fix_age == 0.0, gps_fix_age_s=fix_age, state_age_s=0.0,
            current_east=self._water[0], current_north=self._water[1],
            true_x=b.x, true_y=b.y,
        )
