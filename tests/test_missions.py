"""Whole missions on the simulator: the default mission, the paper's day-4 decoy, a timeout."""

import math

import pytest
from conftest import analytic_mission

from autonomy.config import load_mission
from autonomy.mission import run_mission

SOURCE = {"x": 860, "y": 1010, "depth": 3.4, "peak": 95, "sigma_xy": 90, "sigma_z": 1.5}


def test_default_mission_localizes_the_source():
    s = run_mission(load_mission())
    assert s["outcome"] == "localized"
    assert s["final_survey_contains_vent"] is True
    assert s["error_m"] is not None and s["error_m"] <= 25.0
    assert s["sim_time_s"] <= 12600
    c = s["candidates"][0]
    assert {"x", "y", "lat", "lon", "depth", "value", "spacing"} <= set(c)
    assert c["spacing"] <= 25.0
    assert 38.6 < c["lat"] < 38.8 and -76.6 < c["lon"] < -76.4
    # where the time went: every second of the mission counted once, to what was flown
    by = s["time_by_survey_s"]
    assert sum(by.values()) == pytest.approx(s["sim_time_s"], abs=1.5)
    assert {"dynamic_lawnmower", "nested", "final_survey", "return"} <= set(by)
    assert all(v > 0 for v in by.values()) and "contour_closing" not in by    # the paper's tree closes none
    assert by["return"] == pytest.approx(s["sim_time_s"] - s["search_time_s"], abs=1.5)


def test_same_inputs_give_the_same_mission():
    a = run_mission(load_mission())
    b = run_mission(load_mission())
    for key in ("outcome", "error_m", "sim_time_s", "distance_m", "ticks", "candidates", "decisions"):
        assert a[key] == b[key], key


def test_a_decoy_refined_first_then_the_search_moves_on_to_the_source():
    """The paper's day-4 run: the strongest early maximum is south of the vent; refining it
    reveals a stronger maximum at the vent, which is refined next."""
    decoy = {"x": 700, "y": 800, "depth": 3.2, "peak": 85, "sigma_xy": 40, "sigma_z": 1.5}
    m = analytic_mission([SOURCE, decoy])
    s = run_mission(m)
    refines = [d for d in s["decisions"] if d["kind"] == "refine"]
    assert len(refines) >= 2
    first = refines[0]["text"]
    # the first refined bin (level 0, 150 m) holds the decoy, not the source
    level, i, j = (int(v) for v in first.split("bin ")[1].split(" ")[0].split("/"))
    assert level == 0
    assert (i, j) == (700 // 150, 800 // 150)
    assert (i, j) != (860 // 150, 1010 // 150)
    assert s["outcome"] == "localized" and s["final_survey_contains_vent"] is True
    best = s["candidates"][0]
    assert math.hypot(best["x"] - 860, best["y"] - 1010) <= 25.0


def test_a_mission_that_never_meets_the_plume_times_out_and_returns():
    faint = dict(SOURCE, peak=5.0)  # never reaches plume_t = 10
    m = analytic_mission([faint], safety={"timeout_s": 1800.0})
    s = run_mission(m)
    assert s["outcome"] == "timeout"
    assert s["candidates"] == [] and s["error_m"] is None
    assert any(e["kind"] == "timeout" for e in s["events"])
    assert not any(d["kind"] == "detection" for d in s["decisions"])
    assert s["sim_time_s"] > 1800
    assert s["abort_reason"] is None


def test_the_simulator_scores_a_vehicle_sensor_mission_against_its_own_plume():
    """sensor = "vehicle" on the simulator: its vehicle reads the mission's plume, so the truth is
    known and the error is scored (it was dropped, as for a real vehicle's own sensor)."""
    blob = {"x": 800.0, "y": 900.0, "depth": 3.0, "peak": 60.0, "sigma_xy": 120.0, "sigma_z": 2.0}
    s = run_mission(analytic_mission([blob], sensor="vehicle"))
    assert s["vent"] == {"x": 800.0, "y": 900.0} and s["error_m"] is not None
