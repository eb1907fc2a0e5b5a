"""The samples file carries what the CF 1.8 checker asks of a trajectory (0 warnings)."""

import json
import math
import types

import netCDF4
import pytest
from conftest import analytic_mission

from autonomy.samples_nc import SamplesWriter
from autonomy.vehicles.base import DesiredCourse, VehicleState
from sim.worlds import attach_world

BLOB = {"x": 800, "y": 900, "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 2}


def write_samples(path, n=30, rows=None):
    mission = analytic_mission([BLOB])
    attach_world(mission)
    run = types.SimpleNamespace(mission=mission)
    w = SamplesWriter(path, rows=rows)
    w.on_start(run)
    t0 = rows[-1][0] if rows else 0.0
    for k in range(1, n + 1):
        st = VehicleState(time_s=t0 + k, x=750.0 + k, y=320.0, depth=2.0, reading=0.5 if k % 7 else math.nan,
                          true_x=750.5 + k, true_y=320.5)
        w.on_tick(run, st, DesiredCourse.stop())
    w.on_end(run, {})
    return mission


def test_the_samples_file_has_every_attribute_the_cf_checker_needs(tmp_path):
    path = tmp_path / "made" / "here" / "s.nc"  # the folder is created
    mission = write_samples(path)
    with netCDF4.Dataset(path) as d:
        assert d.Conventions == "CF-1.8" and d.featureType == "trajectory"
        for attr in ("title", "institution", "source", "history", "references"):
            assert getattr(d, attr).strip(), attr
        assert mission.path.name in d.history and str(mission.seed) in d.history
        assert d["trajectory"].cf_role == "trajectory_id"
        for name, std, units in (("lat", "latitude", "degrees_north"), ("lon", "longitude", "degrees_east"),
                                 ("lat_true", "latitude", "degrees_north"), ("lon_true", "longitude", "degrees_east")):
            assert (d[name].standard_name, d[name].units) == (std, units), name
        assert d["time"].standard_name == "time" and d["time"].units.startswith("seconds since ")
        assert d["depth"].positive == "down" and d["depth"].standard_name == "depth"
        assert d["plume"].coordinates == "time lat lon depth"
        assert d.dimensions["obs"].size == 30


def test_a_resumed_writer_keeps_the_rows_it_was_given(tmp_path):
    path = tmp_path / "s.nc"
    before = [(float(t), 700.0, 300.0, 1.0, 0.1, 700.0, 300.0) for t in range(1, 11)]
    write_samples(path, n=5, rows=before)
    with netCDF4.Dataset(path) as d:
        t = d["time"][:].tolist()
    assert t == [float(k) for k in range(1, 16)]


def test_the_cf_checker_finds_nothing(tmp_path):
    """Run only where compliance-checker is installed (not a test dependency)."""
    runner = pytest.importorskip("compliance_checker.runner")
    path = tmp_path / "s.nc"
    write_samples(path)
    suite = runner.CheckSuite()
    suite.load_all_available_checkers()
    report = tmp_path / "cc.json"
    runner.ComplianceChecker.run_checker(str(path), ["cf:1.8"], 0, "normal", output_format="json",
                                         output_filename=str(report))
    r = json.loads(report.read_text())["cf:1.8"]
    msgs = [m for k in ("high_priorities", "medium_priorities", "low_priorities") for c in r[k] for m in c["msgs"]]
    assert (r["high_count"], r["medium_count"], r["low_count"]) == (0, 0, 0), msgs
