"""Safety above the search: GPS surfacing, faults injected into the simulator, log and resume."""

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest
from conftest import analytic_mission

from autonomy.config import load_mission
from autonomy.mission import Recorders, prepare, resume, run_mission
from autonomy.missionlog import MissionLog, read_log
from autonomy.safety import GpsSurfacing, RegionMonitor, SafetyEvent
from autonomy.search.geometry import Region
from autonomy.vehicles.base import VehicleState
from sim.faults import Fault, parse_fault_arg


def with_faults(*faults):
    m = load_mission()
    return dataclasses.replace(m, faults=list(faults))


def due(g: GpsSurfacing, st: VehicleState, ev: list[SafetyEvent]) -> bool:
    """What one tick does: UpdateState observes, GpsFixDue reads, SurfaceForFix starts."""
    g.observe(st)
    if g.is_due(st):
        g.start(st, ev)
        return True
    return False


def test_gps_surfacing_is_due_every_period_and_ends_with_a_fix():
    g = GpsSurfacing(600.0, 120.0)
    ev: list[SafetyEvent] = []
    st = VehicleState(time_s=599.0, x=0, y=0, depth=3.0)
    assert not due(g, st, ev)
    st.time_s = 600.0
    assert due(g, st, ev) and ev[-1].kind == "gps_surfacing"
    assert g.progress(st, ev) == "ascending"
    st.depth, st.time_s = 0.2, 640.0
    assert g.progress(st, ev) == "waiting"
    st.gps_fix, st.time_s = True, 655.0
    assert g.progress(st, ev) == "fixed" and not g.active
    st.gps_fix, st.depth, st.time_s = False, 3.0, 1200.0
    assert not due(g, st, ev)  # the period counts from the fix, not from the last surfacing
    st.time_s = 1255.0
    assert due(g, st, ev)


def test_gps_denied_gives_up_after_the_maximum_time_at_the_surface():
    g = GpsSurfacing(600.0, 120.0)
    ev: list[SafetyEvent] = []
    st = VehicleState(time_s=600.0, x=0, y=0, depth=0.1)
    due(g, st, ev)
    g.progress(st, ev)
    st.time_s = 719.0
    assert g.progress(st, ev) == "waiting"
    st.time_s = 721.0
    assert g.progress(st, ev) == "gave_up" and ev[-1].kind == "gps_denied"
    assert g.failed == 1
    st.time_s = 1300.0
    assert not due(g, st, ev)                       # the next try comes a period after the last one,
    st.time_s = 1322.0                              # and it counts the fix as old as it is
    assert due(g, st, ev) and ev[-1].detail == "surfacing for GPS: 1322 s since last fix"


def test_region_monitor_uses_trigger_times_both_ways():
    r = RegionMonitor(Region(((0, 0), (100, 0), (100, 100), (0, 100))), 10.0, 2.0, 3.0)
    ev: list[SafetyEvent] = []
    out = VehicleState(time_s=0.0, x=110, y=50, depth=1)
    assert not r.outside(out, ev)
    out.time_s = 2.5
    assert r.outside(out, ev) and ev[-1].kind == "region_exit"
    inside = VehicleState(time_s=3.0, x=50, y=50, depth=1)
    assert r.outside(inside, ev)          # not yet inside long enough
    inside.time_s = 6.5
    assert not r.outside(inside, ev) and ev[-1].kind == "region_entry"


def test_default_mission_surfaces_about_every_ten_minutes_and_still_localizes():
    s = run_mission(load_mission())
    assert s["outcome"] == "localized"
    expected = s["sim_time_s"] // 600
    assert expected - 2 <= s["surfacings"] <= expected + 1
    fixes = [e["t"] for e in s["events"] if e["kind"] == "gps_fix"]
    assert len(fixes) >= s["surfacings"] - 1
    assert all(b - a < 600 + 200 for a, b in zip(fixes, fixes[1:]))
    assert s["energy_used_wh"] > 0


def test_a_surfacing_mid_track_resumes_the_same_track_line():
    """The first surfacing during a dynamic lawnmower: the track in progress before it is the
    track in progress after it, and no reading taken off the survey depth entered a bin."""
    m = load_mission()
    run = prepare(m)
    seen = []

    class Watch:
        def on_start(self, run): pass

        def on_tick(self, run, state, course):
            top = run.search.top
            seen.append((state.time_s, run.status.gps.active, getattr(top, "name", None),
                         getattr(top, "line", None), state.depth))

        def on_end(self, run, summary): pass

    s = run_mission(m, run=run, recorder=Watch())
    assert s["outcome"] == "localized"
    checked = 0
    for k in range(1, len(seen)):
        if seen[k][1] and not seen[k - 1][1] and seen[k - 1][2] and seen[k - 1][2].startswith("DL"):
            before = seen[k - 1]
            after = next(x for x in seen[k:] if not x[1])
            assert (after[2], after[3]) == (before[2], before[3])
            checked += 1
    assert checked >= 1
    tol = m.search.depth_tolerance
    depth = run.search.survey_depth
    binned = sum(st.count for k, st in run.search.bins.stats.items() if k[0] == 0)
    at_depth = sum(1 for t, x, y, d, v, *_ in run.search.observations if v == v and abs(d - depth) <= tol
                   and t >= run.search.detections[0]["t"])
    assert binned <= at_depth


def test_battery_drop_sends_the_vehicle_home():
    s = run_mission(with_faults(Fault("battery_drop", 3000.0, wh=480.0)))
    kinds = [e["kind"] for e in s["events"]]
    assert "battery_reserve" in kinds
    assert s["outcome"] == "aborted"
    assert "battery reserve" in s["abort_reason"]
    t_low = next(e["t"] for e in s["events"] if e["kind"] == "battery_reserve")
    assert t_low <= 3002
    assert s["energy_used_wh"] < 580  # home before the battery ran out


def test_gps_denied_for_a_while_then_the_search_goes_on():
    s = run_mission(with_faults(Fault("gps_denied", 1100.0, 700.0)))
    kinds = [e["kind"] for e in s["events"]]
    assert "gps_denied" in kinds
    assert s["outcome"] == "localized" and s["final_survey_contains_vent"]


def test_a_current_push_out_of_the_region_is_answered_by_going_back_in():
    s = run_mission(with_faults(Fault("current_push", 800.0, 900.0, current=(-2.5, 0.0))))
    kinds = [e["kind"] for e in s["events"]]
    assert "region_exit" in kinds and "region_entry" in kinds
    assert kinds.index("region_exit") < kinds.index("region_entry")
    assert s["outcome"] == "localized"


def test_a_way_home_begun_outside_the_region_goes_back_in_first():
    """The battery guard sits above the region guard: from outside, the way home ran on along the
    outside of the edge (520 m of it where recovery lay down the same edge)."""
    from autonomy.search.geometry import InsideRouter

    square = Region(((0, 0), (860, 0), (860, 1500), (0, 1500)))
    router = InsideRouter(square)
    here, home = (870.0, 733.0), (845.0, 20.0)
    back = router.next_point(here, home)
    assert square.contains(*back) and back[1] == pytest.approx(733.0) and 835.0 <= back[0] < 860.0
    assert router.distance_m(here, home) == pytest.approx(math.dist(here, back) + math.dist(back, home))
    assert router.next_point((500.0, 733.0), home) == home      # inside: straight, as before
    m = dataclasses.replace(load_mission(), region=square, recovery=home)
    s = run_mission(dataclasses.replace(m, faults=[Fault("current_push", 2000.0, 490.0, current=(0.8, 0.0)),
                                                   Fault("battery_drop", 2488.0, wh=450.0)]))
    events = [(e["t"], e["kind"]) for e in s["events"]]
    exit_t = next(t for t, k in events if k == "region_exit")
    entry_t = next(t for t, k in events if k == "region_entry" and t > exit_t)
    assert any(k == "battery_reserve" for _, k in events) and entry_t - exit_t < 60.0   # was 526 s


def test_the_battery_reserve_met_on_a_timeouts_way_home_is_noted():
    m = load_mission()
    m = dataclasses.replace(m, safety=dataclasses.replace(m.safety, timeout_s=1860.0),
                            faults=[Fault("battery_drop", 1900.0, wh=465.0)])
    s = run_mission(m)
    assert s["outcome"] == "timeout"
    late = [e for e in s["events"] if e["kind"] == "battery_reserve"]
    assert len(late) == 1 and "while already returning (timeout)" in late[0]["detail"]


def test_a_guard_of_ones_own_that_sends_the_vehicle_home_names_itself_in_the_abort_reason():
    from pathlib import Path

    trees = Path(__file__).resolve().parents[1] / "trees"
    s = run_mission(with_faults(Fault("sensor_dropout", 1500.0, 900.0)),
                    tree_path=trees / "examples" / "sensor_watch.xml")
    assert s["outcome"] == "aborted" and s["abort_reason"] == "sensor: returning to recovery"
    assert [e for e in s["events"] if e["kind"] == "sensor"]


def test_sensor_dropout_is_counted_and_never_read_as_zero():
    m = with_faults(Fault("sensor_dropout", 3200.0, 400.0))
    run = prepare(m)
    s = run_mission(m, run=run)
    assert s["sensor_nan"] >= 399
    assert s["outcome"] == "localized"
    during = [o for o in run.search.observations if 3201 <= o[0] < 3600]
    assert during and all(math.isnan(o[4]) for o in during)
    assert all(st.count > 0 and math.isfinite(st.mean) for st in run.search.bins.stats.values() if st.count)


def test_state_silence_takes_the_link_fault_branch_then_resumes():
    s = run_mission(with_faults(Fault("state_silence", 2500.0, 40.0)))
    kinds = [e["kind"] for e in s["events"]]
    assert "link_lost" in kinds and "link_restored" in kinds
    lost = next(e["t"] for e in s["events"] if e["kind"] == "link_lost")
    assert 2500 + m_stale() <= lost <= 2500 + m_stale() + 2
    assert s["outcome"] == "localized"


def m_stale():
    return load_mission().safety.link_stale_s


def test_fault_arguments_parse_and_refuse_nonsense():
    f = parse_fault_arg("current_push@2000+600:0.8,-0.2")
    assert (f.kind, f.t, f.duration_s, f.current) == ("current_push", 2000.0, 600.0, (0.8, -0.2))
    assert parse_fault_arg("battery_drop@3600:300").wh == 300.0
    from autonomy.errors import UserError

    for bad in ("meteor@100", "gps_denied@soon", "gps_denied@100"):
        with pytest.raises(UserError):
            parse_fault_arg(bad)


class Crash(Exception):
    pass


def test_a_crashed_mission_resumes_with_the_same_bins_visited_maxima_and_plan_stack(tmp_path):
    log = tmp_path / "m.jsonl"
    m = load_mission()
    crashed = prepare(m)

    class CrashAt:
        def on_start(self, run): pass

        def on_tick(self, run, state, course):
            if state.time_s >= 5000:
                raise Crash()

        def on_end(self, run, summary): pass

    with pytest.raises(Crash):
        run_mission(m, run=crashed, recorder=Recorders([MissionLog(log), CrashAt()]))
    logged = read_log(log)
    assert logged.ticks == crashed.ticks and logged.ended is None
    back = resume(m, log)
    a, b = crashed.search, back.search
    assert {k: (s.count, s.max) for k, s in a.bins.stats.items()} == {k: (s.count, s.max) for k, s in b.bins.stats.items()}
    assert a.visited == b.visited and a.visited
    assert [p.name for p in a.stack] == [p.name for p in b.stack]
    assert [d.text for d in a.decisions] == [d.text for d in b.decisions]
    s = run_mission(m, run=back, recorder=MissionLog(log, append=True))
    assert s["outcome"] == "localized" and s["final_survey_contains_vent"]
    assert s["samples_binned"] > a.samples_binned
    assert read_log(log).ended == "localized"


def test_a_killed_process_resumes_from_its_log(tmp_path):
    log = tmp_path / "kill.jsonl"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, "-m", "autonomy.cli", "run", "--log", str(log), "--quiet"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 1_200_000):
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()
    logged = read_log(log)
    assert logged.ended is None and logged.ticks > 1000
    from autonomy.cli import main

    out = tmp_path / "s.json"
    assert main(["run", "--resume", str(log), "--summary", str(out), "--quiet"]) == 0
    s = json.loads(out.read_text())
    assert s["outcome"] == "localized"
    assert s["ticks"] > logged.ticks
    assert any(e["kind"] == "resume" for e in s["events"])


def test_samples_netcdf_is_a_cf_trajectory(tmp_path):
    from autonomy.cli import main

    nc = tmp_path / "samples.nc"
    assert main(["run", "--samples", str(nc), "--quiet"]) == 0
    with netCDF4.Dataset(nc) as d:
        assert d.featureType == "trajectory" and d.Conventions.startswith("CF-")
        assert d["trajectory"].cf_role == "trajectory_id"
        assert d["time"].units.startswith("seconds since 2019-06-07")
        assert d["depth"].positive == "down"
        n = d.dimensions["obs"].size
        assert n > 5000
        lat, lon = d["lat"][:], d["lon"][:]
        assert 38.6 < float(lat.min()) and float(lat.max()) < 38.8 and -76.6 < float(lon.min())
        assert np.all(np.diff(d["time"][:]) > 0)
        assert "lat_true" in d.variables


@pytest.mark.parametrize("region, source, start, recovery", [
    # an L: the source in one arm, the recovery point in the other
    (((0, 0), (1500, 0), (1500, 700), (700, 700), (700, 1500), (0, 1500)), (1300, 300), (300, 300), (300, 1300)),
    # a river's bend, 300 m wide: the vertex average lies outside, where going back in used to aim
    (((0, 0), (3000, 0), (3000, 2000), (2700, 2000), (2700, 300), (0, 300)), (2850, 1700), (150, 150), (150, 150)),
])
def test_in_a_region_that_is_not_convex_the_vehicle_goes_round_its_corners_to_search_and_to_come_home(
        region, source, start, recovery):
    """Every straight way between the source and the recovery point leaves the region, where the
    region guard would turn the vehicle back."""
    m = analytic_mission([{"x": source[0], "y": source[1], "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 1.5}],
                         region=Region(region), start=tuple(map(float, start)), recovery=tuple(map(float, recovery)))
    s = run_mission(m)
    kinds = [e["kind"] for e in s["events"]]
    assert s["outcome"] == "localized" and s["abort_reason"] is None, s["abort_reason"]
    assert "region_exit" not in kinds


def test_a_simulated_battery_that_runs_flat_ends_the_mission_saying_so(tmp_path):
    """A drop leaves less than the way home needs: the reserve guard turns for home, the battery
    empties on the way, and the mission ends there (it used to fly on below 0 Wh and report
    "returned to recovery")."""
    from autonomy.cli import main

    out = tmp_path / "s.json"
    assert main(["run", "-q", "--fault", "battery_drop@1800:530", "--summary", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["outcome"] == "aborted" and s["abort_reason"].startswith("the battery is empty at ")
    assert "m from the recovery point" in s["abort_reason"] and s["sim_time_s"] < 2100


def test_a_best_candidate_at_the_regions_edge_is_flagged_and_a_localized_abort_says_so():
    from autonomy.cli import format_summary

    notch = ((0, 0), (1500, 0), (1500, 1500), (875, 1500), (875, 500), (725, 500), (725, 1500), (0, 1500))
    m = analytic_mission([{"x": 1000, "y": 1000, "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 1.5}],
                         region=Region(notch), start=(550.0, 900.0), recovery=(550.0, 800.0))
    s = run_mission(m)   # the source lies beyond the notch: the search can only reach its wall
    assert s["candidate_edge_m"] is not None and s["candidate_edge_m"] < 20.0
    text = format_summary(s)
    assert f"note: the best candidate is {s['candidate_edge_m']:.0f} m inside the region's edge" in text
    assert "note:" not in format_summary(run_mission(analytic_mission(
        [{"x": 800, "y": 900, "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 1.5}])))
    quiet = format_summary({**s, "outcome": "localized", "abort_reason": "vehicle not following: x"}, quiet=True)
    assert quiet.endswith("; then aborted: vehicle not following: x")
