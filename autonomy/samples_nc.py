"""The mission's samples as a CF-1.8 trajectory netCDF (``featureType = "trajectory"``).

One trajectory, one observation per tick: time, lat, lon, depth (positive down), the plume value
(named after the plume's variable, NaN where the sensor had no data), the navigated local x/y,
and in simulation the true lat/lon/x/y. xarray (``xr.open_dataset``), Panoply and the CF checker
read it as it is. The file is rewritten atomically (a temporary file renamed over it) every
``every_s`` seconds of mission time and at the end, so a crash leaves the last complete copy.
A resumed mission starts from the samples its log holds (every tick before the crash), so the
file it writes has them all.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np

from autonomy.errors import UserError
from autonomy.vehicles.base import DesiredCourse, VehicleState


class SamplesWriter:
    """A :class:`~autonomy.mission.Recorder` keeping every tick's sample for the netCDF file."""

    def __init__(self, path: str | Path, every_s: float = 600.0, rows: list[tuple[float, ...]] | None = None) -> None:
        """``rows``: samples already recorded (a resumed mission's, from its log):
        (time s, x, y, depth, reading, true x, true y)."""
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"{self.path}: cannot create the folder for the samples file: {e.strerror}") from None
        self.every_s = every_s
        self.rows: list[tuple[float, ...]] = list(rows or [])
        self._last_write: float | None = None
        self._run: Any = None

    def on_start(self, run: Any) -> None:
        self._run = run

    def on_tick(self, run: Any, state: VehicleState, course: DesiredCourse) -> None:
        self.rows.append((state.time_s, state.x, state.y, state.depth, state.reading, state.true_x, state.true_y))
        if self._last_write is None:
            self._last_write = state.time_s
        elif state.time_s - self._last_write >= self.every_s:
            self.write()
            self._last_write = state.time_s

    def on_end(self, run: Any, summary: dict) -> None:
        self.write()

    def write(self) -> None:
        """Write all samples so far (atomically)."""
        if self._run is None or not self.rows:
            return
        m = self._run.mission
        a = np.array(self.rows, dtype=float)
        lat, lon = m.frame.to_geodetic(a[:, 1], a[:, 2])
        tmp = self.path.with_name(self.path.name + ".tmp")
        variable = getattr(m.plume() if m.plume_attached else None, "variable", "plume") or "plume"
        try:
            self._write_file(tmp, a, lat, lon, variable)
        except OSError as e:
            raise UserError(f"{self.path}: cannot write the samples file: {e.strerror or e}") from None
        os.replace(tmp, self.path)

    def _write_file(self, tmp: Path, a: np.ndarray, lat: np.ndarray, lon: np.ndarray, variable: str) -> None:
        m = self._run.mission
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as d:
            d.Conventions = "CF-1.8"
            d.featureType = "trajectory"
            d.title = f"nestsearch samples: {m.name}"
            d.institution = "nestsearch"
            d.source = "nestsearch mission samples (simulated or real vehicle)"
            # the mission's own time, never the wall clock: the file depends only on the flight
            d.history = f"written by nestsearch from mission {m.path.name}, seed {m.seed}, start {m.start_time}"
            d.references = "Branch et al., Demonstration of Autonomous Nested Search for Local Maxima"
            d.comment = "one observation per tick of the mission loop"
            d.mission_file = str(m.path)
            d.createDimension("obs", len(a))
            d.createDimension("name_strlen", 32)
            traj = d.createVariable("trajectory", "S1", ("name_strlen",))
            traj.cf_role = "trajectory_id"
            traj.long_name = "mission name"
            traj[:] = netCDF4.stringtochar(np.array([m.name[:32]], dtype="S32"))[0]
            t = d.createVariable("time", "f8", ("obs",))
            t.standard_name = "time"
            t.units = f"seconds since {m.start_time}"
            t.axis = "T"
            t[:] = a[:, 0]
            for name, vals, std, units in (("lat", lat, "latitude", "degrees_north"),
                                           ("lon", lon, "longitude", "degrees_east")):
                v = d.createVariable(name, "f8", ("obs",))
                v.standard_name, v.units = std, units
                v.long_name = f"{std} (navigated estimate)"
                v[:] = vals
            z = d.createVariable("depth", "f4", ("obs",))
            z.standard_name, z.units, z.positive, z.axis = "depth", "m", "down", "Z"
            z[:] = a[:, 3]
            val = d.createVariable("plume", "f4", ("obs",), fill_value=np.float32(np.nan))
            val.long_name = f"plume sensor reading ({variable})"
            val.source_variable = variable
            val.coordinates = "time lat lon depth"
            val[:] = a[:, 4]
            for name, col in (("x", 1), ("y", 2)):
                v = d.createVariable(name, "f8", ("obs",))
                v.units = "m"
                v.long_name = f"navigated {'east' if name == 'x' else 'north'} position in the mission frame"
                v[:] = a[:, col]
            if np.isfinite(a[:, 5]).any():
                tlat, tlon = m.frame.to_geodetic(a[:, 5], a[:, 6])
                for name, vals, std, units in (("lat_true", tlat, "latitude", "degrees_north"),
                                               ("lon_true", tlon, "longitude", "degrees_east")):
                    v = d.createVariable(name, "f8", ("obs",))
                    v.standard_name, v.units = std, units
                    v.long_name = f"true {std} (simulation)"
                    v[:] = vals
