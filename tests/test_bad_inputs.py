"""Every bad input of issue 14 answered with one message and exit 2, before any work starts."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from autonomy.cli import format_summary, main
from autonomy.config import load_mission

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "trees" / "chesapeake_2019.toml"
README = ROOT / "README.md"  # a file, so README.md/x is a path no one can write
ANALYTIC = '[plume]\nkind = "analytic"\nmax_depth = 6.0\nblobs = [{ x = 800, y = 900, depth = 3, peak = 80, ' \
           'sigma_xy = 150, sigma_z = 2 }]\n'


def mission_text(*changes: tuple[str, str], plume: str = ANALYTIC) -> str:
    """The default mission with ``(old, new)`` replacements and its [plume] table replaced."""
    text = MISSION.read_text()
    text = text[:text.index("[plume]")] + plume
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_message(err: str) -> str:
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    return lines[0]


REGION = "region = [[0, 0], [1500, 0], [1500, 1500], [0, 1500]]"
BAD_MISSIONS = {
    "seed": (("seed = 2019", "seed = -1"), "[mission] seed: must be a whole number >= 0"),
    "fix_delay": (("[vehicle]", "[vehicle]\nfix_delay_s = [20, -5]"), "[vehicle] fix_delay_s: expected [min, max]"),
    "cruise": (("[vehicle]", '[vehicle]\niver2 = { cruise_speed = "fast" }'), "[vehicle] iver2.cruise_speed: expected a number"),
    "battery": (("[vehicle]", "[vehicle]\niver2 = { battery_capacity_wh = -5 }"),
                "[vehicle] iver2.battery_capacity_wh: must be positive"),
    "recovery": (("recovery = [750, 20]", "recovery = [750, -2000]"), "[mission] recovery: (750.0, -2000.0) lies outside"),
    "bowtie": ((REGION, "region = [[0, 0], [1500, 0], [0, 1500], [1500, 1600]]"), "[mission] region: the polygon crosses itself"),
    "bowtie_latlon": ((REGION, "region_latlon = [[38.695, -76.527], [38.695, -76.510], [38.708, -76.527], [38.708, -76.510]]"),
                      "crosses itself: edge 1 ([38.695, -76.51] -> [38.708, -76.527]) crosses edge 3 ([38.708, -76.51] -> "
                      "[38.695, -76.527])"),
    "repeated_vertex": ((REGION, "region = [[0, 0], [1500, 0], [1500, 0], [1500, 1500], [0, 1500]]"),
                        "[mission] region: vertex 2 [1500.0, 0.0] repeats vertex 1; list each corner once"),
    "lon_nan": (("lon = -76.5270", "lon = nan"), "[mission] origin: lon must be within -180..360 degrees, got nan"),
    "lon_1000": (("lon = -76.5270", "lon = 1000"), "[mission] origin: lon must be within -180..360 degrees, got 1000"),
    "tick_huge": (("tick_s = 1.0", "tick_s = 1e6"), "[mission] tick_s: 1e+06 s; at most 10 s (limit MAX_TICK_S"),
    "tick_tiny": (("tick_s = 1.0", "tick_s = 1e-6"), "ticks; at most 2,000,000 (limit MAX_TICKS)"),
    "spacing_tiny": (("final_spacing = 25.0", "final_spacing = 0.0005\nspiral_max_radius = 10.0"),
                     "[search] spacing0: 150 m down to final_spacing 0.0005 m takes more than 8 nested levels"),
    "spacing_huge": (("spacing0 = 150.0", "spacing0 = 1e300"), "takes more than 8 nested levels (limit MAX_LEVELS"),
    "drift": (("drift_fraction = 0.01", "drift_fraction = 1e12"), "[vehicle] drift_fraction: 1e+12 of the distance"),
    "tree": (("tick_s = 1.0", 'tick_s = 1.0\ntree = "nope.xml"'), "[mission] tree: 'nope.xml': no such tree file"),
    "latlon_region": ((REGION, "region_latlon = [[95, -76.53], [38.70, -76.51], [38.71, -76.51]]"),
                      "[mission] region_latlon: vertex 0 [95, -76.53] is not [lat, lon] with lat in -90..90"),
    "spiral_radius": (("speed = 1.3", "speed = 1.3\nspiral_max_radius = -5"),
                      "[search] spiral_max_radius: must be >= 0 m (0: out to the region's far corner), got -5.0"),
    "survey_depth_negative": (("speed = 1.3", "speed = 1.3\nsurvey_depth = -3"),
                              "[search] survey_depth: must be >= 0 m (depth is positive down), or -1"),
    "survey_below_envelope": (("speed = 1.3", "speed = 1.3\nsurvey_depth = 50"),
                              "[search] survey_depth: 50 m is below the depth envelope, [safety] max_depth = 6.8 m"),
    "profile_below_envelope": (("max_depth = 6.8", "max_depth = 2.0"),
                               "[search] profile_max_depth: 5.6 m is below the depth envelope, [safety] max_depth = 2 m"),
    "speed_huge": (("speed = 1.3", "speed = 1000"), "[search] speed: 1000 m/s; at most 5 m/s (limit MAX_SPEED"),
    "return_speed_huge": (("[safety]", "[safety]\nreturn_speed = 100"), "[safety] return_speed: 100 m/s; at most 5"),
    "gps_wait_zero": (("gps_max_surface_s = 120", "gps_max_surface_s = 0"),
                      "[safety] gps_max_surface_s: must be positive, got 0"),
    "gps_period_negative": (("gps_period_s = 600", "gps_period_s = -1"), "[safety] gps_period_s: must be positive, got -1"),
    "margin_beyond_the_region": (("[safety]", "[safety]\nregion_margin_m = 5000"),
                                 "[safety] region_margin_m: 5000 m, but no point of the region lies more than about "
                                 "763 m inside its edge"),
    "tree_empty": (("tick_s = 1.0", 'tick_s = 1.0\ntree = ""'),
                   "[mission] tree: is empty; name a tree file (relative to this mission), or leave the key out"),
    "two_timeouts": (("[safety]", "[safety]\ntimeout_s = 5000"),
                     "[safety] timeout_s: 5000 s, but [mission] timeout_s says 12600 s; give the timeout in one place"),
    "hard_stop_first": (("[safety]", "[safety]\nmax_mission_s = 3600"),
                        "[safety] max_mission_s: 3600 s is not after timeout_s (12600 s): the hard stop would abort"),
    "typo_key": (("final_spacing = 25.0", "final_spacng = 25.0"),
                 "[search] final_spacng: unknown key (did you mean final_spacing?); known keys of [search]: "),
    "typo_table": (("[safety]", "[saftey]"), "unknown table [saftey] (did you mean safety?); a mission has "),
    "typo_iver2": (("[vehicle]", "[vehicle]\niver2 = { cruise_sped = 1.0 }"),
                   "[vehicle] iver2.cruise_sped: unknown Iver2 parameter (did you mean cruise_speed?)"),
    "integration_dt_tiny": (("[vehicle]", "[vehicle]\niver2 = { integration_dt = 1e-9 }"),
                            "[vehicle] iver2.integration_dt: 0.01 to 5 s, got 1e-09"),
    "spiral_tiny": (("spiral_spacing = 200.0", "spiral_spacing = 0.001"),
                    "[search] spiral_spacing: 0.001 m: the spiral out to 1398 m from the start would be"),
    "vent_far_outside": (("seed = 2019", "seed = 2019\nvent = [1e9, 1e9]"),
                         "[mission] vent: (1000000000.0, 1000000000.0) lies "),
    "grid_origin_far": (("speed = 1.3", "speed = 1.3\ngrid_origin = [1e308, 1e308]"),
                        "[search] grid_origin: must be [x, y] within 1e8 m of the local origin"),
    "fault_not_a_table": (("[vehicle]", "[faults]\nevents = [1, 2]\n\n[vehicle]"),
                          "[faults] events[0]: expected a table { kind = ..., t = ... }, got 1"),
}


@pytest.mark.parametrize("name", sorted(BAD_MISSIONS))
def test_bad_missions_are_refused_naming_file_and_key(tmp_path, capsys, name):
    change, expected = BAD_MISSIONS[name]
    p = tmp_path / f"{name}.toml"
    p.write_text(mission_text(change))
    log = tmp_path / "log.jsonl"
    rc, _, err = run_cli(capsys, "run", p, "--log", log, "--quiet")
    line = one_message(err)
    assert rc == 2 and str(p) in line and expected in line, line
    assert not log.exists()  # refused before the log was opened


def test_a_mission_without_its_plume_or_origin_says_what_is_missing(tmp_path, capsys):
    p = tmp_path / "m.toml"
    p.write_text(mission_text(plume=""))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and one_message(err) == (f'nestsearch: error: {p}: no [plume] table: say what the sensor reads, '
                                            'kind = "analytic" (with blobs), "fvcom", "synthetic" or "none" '
                                            '(docs/mission-file.md)')  # was: "[plume] blobs: expected a list"
    p.write_text(mission_text(("origin = { lat = 38.6950, lon = -76.5270 }", "")))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and f"{p}: [mission] origin: is required: the local frame's (0, 0)" in one_message(err)


def test_a_toml_date_time_is_a_start_time(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(mission_text(('start_time = "2019-06-07T13:00:00Z"', "start_time = 2019-06-07T13:00:00Z")))
    assert load_mission(p).start_time == "2019-06-07T13:00:00Z"  # was: expected a string, got datetime(...)
    p.write_text(mission_text(('start_time = "2019-06-07T13:00:00Z"', "start_time = 2019-06-07T13:00:00")))
    assert load_mission(p).start_time == "2019-06-07T13:00:00"


def test_a_region_given_as_a_closed_ring_is_the_same_region(tmp_path):
    """GeoJSON, KML and shapefile rings repeat their first vertex at the end; that is no crossing."""
    p = tmp_path / "ring.toml"
    p.write_text(mission_text((REGION, "region = [[0, 0], [1500, 0], [1500, 1500], [0, 1500], [0, 0]]")))
    assert load_mission(p).region.vertices == load_mission(MISSION).region.vertices
    corners = "[38.695, -76.527], [38.695, -76.510], [38.708, -76.510], [38.708, -76.527]"
    p.write_text(mission_text((REGION, f"region_latlon = [{corners}]")))
    open_ring = load_mission(p).region.vertices
    p.write_text(mission_text((REGION, f"region_latlon = [{corners}, [38.695, -76.527]]")))
    assert load_mission(p).region.vertices == open_ring and len(open_ring) == 4


def test_bins_per_level_and_region_reach_are_bounded(tmp_path, capsys):
    p = tmp_path / "bins.toml"
    p.write_text(mission_text(("spacing0 = 150.0", "spacing0 = 1.0"), ("final_spacing = 25.0", "final_spacing = 0.5")))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and "make 2.25e+06 bins; at most 100,000 per level (limit MAX_BINS_PER_LEVEL)" in one_message(err)
    p.write_text(mission_text((REGION, "region = [[-5e4, -5e4], [5e4, -5e4], [5e4, 5e4], [-5e4, 5e4]]"),
                              ("spacing0 = 150.0", "spacing0 = 1500.0"), ("spiral_spacing = 200.0", "spiral_spacing = 2000.0")))
    rc, _, err = run_cli(capsys, "run", p)
    line = one_message(err)
    assert rc == 2 and "[mission] region: its far corner is 71.5 km from the start" in line
    assert "can go 10.5 km out and back" in line  # (12600 s + 1 h) x 1.3 m/s / 2


@pytest.mark.parametrize("old, new, words", [
    ("speed = 1.3", "speed = 2.5", "[search] speed: 2.5 m/s; the simulated Iver2 flies at most 2 m/s"),
    ("[safety]", "[safety]\nreturn_speed = 4.5", "[safety] return_speed: 4.5 m/s; the simulated Iver2 flies at most 2 m/s")])
def test_a_speed_beyond_the_simulated_vehicle_is_refused_before_it_flies(tmp_path, capsys, old, new, words):
    p = tmp_path / "fast.toml"
    p.write_text(mission_text((old, new)))
    log = tmp_path / "l.jsonl"
    rc, _, err = run_cli(capsys, "run", p, "--log", log)
    assert rc == 2 and words in one_message(err) and not log.exists()


def test_a_region_beyond_the_battery_range_is_refused(tmp_path, capsys):
    p = tmp_path / "range.toml"
    p.write_text(mission_text(("[vehicle]", "[vehicle]\niver2 = { battery_capacity_wh = 40 }")))
    log = tmp_path / "l.jsonl"
    rc, _, err = run_cli(capsys, "run", p, "--log", log)
    line = one_message(err)
    assert rc == 2 and "[mission] region: out to its far corner and back to recovery" in line and "40 Wh" in line
    assert not log.exists()


def test_plume_errors_name_the_mission_file_and_key(tmp_path, capsys):
    p = tmp_path / "folder.toml"
    p.write_text(mission_text(plume='[plume]\nkind = "fvcom"\nfile = "."\ntime_outside = "clamp"\n'))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and one_message(err).startswith(f"nestsearch: error: {p}: [plume]: file = '.': ") and "is a folder" in err
    p.write_text(mission_text(plume=ANALYTIC + "colour = 1\n"))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and f"{p}: [plume] colour: unknown key" in one_message(err)
    not_nc = tmp_path / "x.nc"
    not_nc.write_text("not netcdf")
    p.write_text(mission_text(plume=f'[plume]\nkind = "fvcom"\nfile = "{not_nc}"\ntime_outside = "clamp"\n'))
    rc, _, err = run_cli(capsys, "run", p)
    assert rc == 2 and one_message(err).startswith(f"nestsearch: error: {p}: [plume]: {not_nc}")


@pytest.mark.parametrize("fault, expected", [
    ("current_push@100+10:nan,0", "expected [east, north] in m/s"),
    ("current_push@100+10:1,2,3", "a current_push takes EAST[,NORTH] in m/s, got 3 value(s)"),
    ("battery_drop@100:1,2", "a battery_drop takes one value (Wh lost), got 2"),
    ("battery_drop@100", "a battery_drop needs the Wh lost"),
    ("gps_denied@100+60:5", "a gps_denied takes no value"),
    ("warp_drive@100", "unknown fault 'warp_drive'"),
    ("gps_denied@soon+60", "expected KIND@T[+DURATION]"),
    ("gps_denied@nan+60", "gps_denied@nan+60: t: expected a number >= 0"),
    ("gps_denied@-5+60", "gps_denied@-5+60: t: expected a number >= 0, got -5.0"),
])
def test_bad_faults_are_refused(capsys, fault, expected):
    rc, _, err = run_cli(capsys, "run", "--fault", fault, "--quiet")
    assert rc == 2 and expected in one_message(err) and f"--fault {fault}" in err


@pytest.mark.parametrize("argv, expected", [
    (["run", "--samples", README / "s.nc"], "--samples"),
    (["run", "--summary", README / "s.json"], "--summary"),
    (["run", "--log", README / "l.jsonl"], "--log"),
    (["run", "--rrd", README / "r.rrd"], "--rrd"),
    (["run", "--plot", "out.xyz"], "--plot out.xyz: unknown format '.xyz'"),
    (["run", "--plot", ROOT], "is a folder"),
    (["bench", "--missions", "1", "--json", README / "b.json"], "--json"),
    (["bench", "--missions", "1", "--csv", README / "b.csv"], "--csv"),
    (["bench", "--missions", "1", "--plot", "b.bmpx"], "unknown format '.bmpx'"),
    (["bench", "speed", "--json", README / "b.json"], "--json"),
    (["bench", "speed", "--csv", "b.csv"], "bench speed writes only --json"),
    (["bench", "--family", "trees/world_family.toml", "--start-side", "north"], "--family and --start-side"),
    # a folder that exists but takes no new file (root passes every permission check there)
    (["run", "--rrd", "/proc/nestsearch.rrd"], "--rrd /proc/nestsearch.rrd: cannot write the recording: folder /proc"),
    (["bench", "--missions", "1", "--json", "/proc/b.json"], "--json /proc/b.json: cannot write the results"),
    (["family", "trees/world_family.toml", "--worlds", "1", "--out", "/proc/fam"], "--out /proc/fam: cannot write"),
])
def test_outputs_are_checked_before_any_work(capsys, argv, expected):
    import time

    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, *argv)
    assert rc == 2 and expected in one_message(err)
    assert time.perf_counter() - t0 < 5  # no mission was flown


def test_bench_refuses_decoys_as_strong_as_the_vent(capsys):
    rc, _, err = run_cli(capsys, "bench", "--missions", "1", "--decoy-strength", "2,3")
    assert rc == 2 and "--decoy-strength needs 0 <= LO <= HI < 1" in one_message(err)


def test_bench_refuses_a_bad_fault_before_flying(tmp_path, capsys):
    p = tmp_path / "fault.toml"
    p.write_text(mission_text(("[vehicle]", '[faults]\nevents = [{ kind = "leak", t = 5 }]\n\n[vehicle]')))
    rc, _, err = run_cli(capsys, "bench", "--missions", "1", "--workers", "1", "--strategies", "nested", "--mission", p)
    assert rc == 2 and "[faults] events[0].kind: expected one of" in one_message(err)


def test_a_plume_of_kind_none_takes_no_other_key(tmp_path, capsys):
    p = tmp_path / "none.toml"
    vehicle_sensor = ("tick_s = 1.0", 'tick_s = 1.0\nsensor = "vehicle"')
    p.write_text(mission_text(vehicle_sensor, plume=ANALYTIC.replace('kind = "analytic"', 'kind = "none"')))
    rc, _, err = run_cli(capsys, "run", p, "--quiet")
    assert rc == 2 and '[plume] blobs: a plume of kind "none" takes no other key' in one_message(err)
    p.write_text(mission_text(vehicle_sensor, ("timeout_s = 12600", "timeout_s = 300"), plume='[plume]\nkind = "none"\n'))
    assert load_mission(p).sensor == "vehicle"
    rc, _, err = run_cli(capsys, "run", p, "--quiet")  # in simulation it flies blind: said, not refused
    assert rc == 0 and 'warning: [plume] kind = "none" in simulation' in err, err


def test_a_plume_of_kind_none_is_refused_for_the_model_sensor(tmp_path, capsys):
    """The model sensor samples the plume; with none it would fly the whole mission reading NaN."""
    p = tmp_path / "blind.toml"
    p.write_text(mission_text(plume='[plume]\nkind = "none"\n'))
    log = tmp_path / "l.jsonl"
    rc, _, err = run_cli(capsys, "run", p, "--quiet", "--log", log)
    line = one_message(err)
    assert rc == 2 and '[plume] kind: "none" gives the model sensor nothing to read' in line
    assert 'sensor = "vehicle"' in line and not log.exists()


def test_an_analytic_tide_needs_a_positive_period(tmp_path, capsys):
    p = tmp_path / "tide.toml"
    p.write_text(mission_text(plume=ANALYTIC + "tide_amplitude_m = 100\ntide_period_s = 0\n"))
    rc, _, err = run_cli(capsys, "run", p, "--quiet")
    assert rc == 2 and "[plume] tide_period_s: must be a positive number of seconds, got 0" in one_message(err)


def test_a_resumed_log_with_a_bad_seed_is_refused(tmp_path, capsys):
    log = tmp_path / "log.jsonl"
    rc, _, _ = run_cli(capsys, "run", MISSION.parent / "chesapeake_2019.toml", "--log", log, "--quiet",
                       "--fault", "battery_drop@0:100000")
    lines = log.read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    header = json.loads(lines[0])
    assert header["type"] == "start" and header["seed"] == 2019
    bad.write_text("\n".join([json.dumps({**header, "seed": -4})] + lines[1:2]) + "\n")
    rc, _, err = run_cli(capsys, "run", "--resume", bad, "--quiet")
    assert rc == 2 and "start line: seed must be a whole number >= 0, got -4" in one_message(err)


@pytest.mark.parametrize("argv, expected", [
    (["--seed", "-3"], "--seed: expected a whole number >= 0, got -3"),
    (["--world-seed", "-5"], "seed = -5: expected a whole number >= 0"),
])
def test_synth_refuses_negative_seeds(tmp_path, capsys, argv, expected):
    world = tmp_path / "w.toml"
    world.write_text("seed = -5\n" if argv[0] == "--world-seed" else "")
    args = ["synth", world, "-q", "--cache-dir", tmp_path / "cache"] + ([] if argv[0] == "--world-seed" else argv)
    if argv[0] == "--seed":
        with pytest.raises(SystemExit) as e:
            main([str(a) for a in args])
        assert e.value.code == 2 and expected in capsys.readouterr().err
        return
    rc, _, err = run_cli(capsys, *args)
    assert rc == 2 and expected in one_message(err)


def test_a_tree_nested_too_deep_names_the_line(tmp_path, capsys):
    depth = 300
    body = "<Inverter>\n" * depth + "<AlwaysSuccess/>\n" + "</Inverter>\n" * depth
    p = tmp_path / "deep.xml"
    p.write_text(f'<root BTCPP_format="4">\n<BehaviorTree ID="Deep">\n{body}</BehaviorTree>\n</root>\n')
    rc, _, err = run_cli(capsys, "tree", "check", p)
    line = one_message(err)
    assert rc == 2 and f"{p}:202: <Inverter> is nested 201 elements deep; at most 200" in line, line


def test_an_empty_blackboard_key_names_its_node_and_line(tmp_path, capsys):
    text = (ROOT / "trees" / "nested_search.xml").read_text()
    p = tmp_path / "empty_key.xml"
    p.write_text(text.replace('search="{search}"', 'search="{}"', 1))
    (tmp_path / "safety.xml").write_text((ROOT / "trees" / "safety.xml").read_text())
    line_no = next(n for n, line in enumerate(p.read_text().splitlines(), 1) if 'search="{}"' in line)
    rc, _, err = run_cli(capsys, "tree", "check", p)
    line = one_message(err)
    assert rc == 2 and f"{p}:{line_no}: <" in line and 'search="{}": a blackboard key is one name' in line, line


def test_synth_checks_its_output_before_generating(tmp_path, capsys):
    cache = tmp_path / "cache"
    rc, _, err = run_cli(capsys, "synth", ROOT / "trees" / "chesapeake_world.toml", "-o", README / "x.nc",
                         "--cache-dir", cache)
    assert rc == 2 and "-o" in one_message(err) and "is a file, not a folder" in err
    assert not cache.exists()


@pytest.mark.parametrize("argv, expected", [
    (["bench", "speed", "--repeat", "0"], "--repeat: expected a whole number >= 1, got 0"),
    (["bench", "--missions", "0"], "--missions: expected a whole number >= 1"),
    (["bench", "--decoys", "2"], "--decoys: expected a fraction in 0..1"),
    (["bench", "--start-side", "upstream"], "--start-side: invalid choice: 'upstream'"),
    (["run", "--seed", "-1"], "--seed: expected a whole number >= 0, got -1"),
    (["frontseat", "iver2", "--port", "99999"], "--port: expected a port number 0..65535, got 99999"),
    (["frontseat", "mavlink", "--port", "-1"], "--port: expected a port number 0..65535, got -1"),
    (["frontseat", "iver2", "--time-warp", "0"], "--time-warp: expected a positive number"),
    (["frontseat", "mavlink", "--pilot-timeout", "0"], "--pilot-timeout 0.0: expected seconds > 0"),
    (["run", "--system-id", "300"], "--system-id: expected a MAVLink system id 1..255, got 300"),
    (["run", "--component-id", "0"], "--component-id: expected a MAVLink component id 1..255, got 0"),
    (["run", "--progress", "nan"], "--progress: expected a number of seconds >= 0, got nan"),
    (["tree", "show", "--at", "-5"], "--at: expected a number of seconds >= 0, got -5"),
    (["family", "trees/world_family.toml", "--out", "x", "--worlds", "100000000000"],
     "--worlds: expected a whole number 1..100000 (limit MAX_WORLDS)"),
])
def test_bad_numbers_on_the_command_line(capsys, argv, expected):
    with pytest.raises(SystemExit) as e:  # argparse's own message, then exit 2
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_version_and_frontseat_help():
    version = subprocess.run([sys.executable, "-m", "autonomy.cli", "--version"], capture_output=True, text=True, check=False)
    assert version.returncode == 0 and version.stdout.startswith("nestsearch ")
    from importlib.metadata import version as installed

    assert installed("nestsearch") in version.stdout
    help_ = subprocess.run([sys.executable, "-m", "autonomy.cli", "frontseat", "--help"], capture_output=True, text=True, check=False)
    assert help_.returncode == 0 and "iver2" in help_.stdout and "mavlink" in help_.stdout and not help_.stderr
    none = subprocess.run([sys.executable, "-m", "autonomy.cli", "frontseat"], capture_output=True, text=True, check=False)
    assert none.returncode == 2 and "say which emulator" in none.stderr


def test_bench_and_tree_check_options_have_help(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    out = capsys.readouterr().out
    for option in ("--json PATH.json", "--csv PATH.csv", "--plot PATH.png"):
        line = next(line for line in out.splitlines() if line.strip().startswith(option))
        assert len(line.strip()) > len(option) + 5, line  # a help text follows the option
    with pytest.raises(SystemExit):
        main(["tree", "check", "--help"])
    assert "tree .xml to check" in capsys.readouterr().out


def test_tree_nodes_gives_the_whole_first_paragraph(capsys):
    _, out, _ = run_cli(capsys, "tree", "nodes")
    line = next(line for line in out.splitlines() if line.startswith("FlySpiralWithProfiles:"))
    assert line.rstrip().endswith(".") and "the search is exhausted" in line


ONE_TREE = ('<root BTCPP_format="4"><BehaviorTree ID="only"><Sequence memory="false">'
            '<GpsFixDue state="{state}" status="{status}"/></Sequence></BehaviorTree></root>')


def test_a_single_tree_needs_no_main_tree_to_execute(tmp_path, capsys):
    p = tmp_path / "one.xml"
    p.write_text(ONE_TREE)
    rc, out, err = run_cli(capsys, "tree", "check", p)
    assert rc == 0 and f"{p}: ok" in out, err
    body = ONE_TREE[ONE_TREE.index("<BehaviorTree"):ONE_TREE.index("</root>")]
    p.write_text(ONE_TREE.replace("</root>", body.replace('ID="only"', 'ID="two"') + "</root>"))
    rc, _, err = run_cli(capsys, "tree", "check", p)
    line = one_message(err)
    assert rc == 2 and "2 <BehaviorTree> elements (only, two) and no main_tree_to_execute" in line
    assert "Groot2 leaves it out when it saves" in line


def test_an_empty_behavior_tree_says_so(tmp_path, capsys):
    p = tmp_path / "empty.xml"
    p.write_text('<root BTCPP_format="4" main_tree_to_execute="e"><BehaviorTree ID="e"></BehaviorTree></root>')
    rc, _, err = run_cli(capsys, "tree", "check", p)
    assert rc == 2 and '<BehaviorTree ID="e"> is empty' in one_message(err)


def test_tree_check_refuses_what_run_refuses(tmp_path, capsys):
    text = (ROOT / "trees" / "nested_search.xml").read_text()
    p = tmp_path / "old.xml"
    p.write_text(text.replace('<include path="safety.xml"/>', f'<include path="{ROOT / "trees" / "safety.xml"}"/>')
                 .replace('<UpdateState ', '<ChooseStrategy planner="{planner}" strategy="warp"/><UpdateState ', 1))
    rc, _, err = run_cli(capsys, "tree", "check", p)
    assert rc == 2 and "ChooseStrategy is gone" in one_message(err)
    rc, _, err2 = run_cli(capsys, "run", "--tree", p)
    assert rc == 2 and one_message(err2) == one_message(err)


def test_a_plume_with_no_data_over_the_region_warns_and_says_where_it_lies(tmp_path):
    from autonomy.config import load_mission
    from sim.worlds import attach_world, coverage_warning

    sfbofs = ROOT / "trees" / "sfbofs_temperature.toml"
    text = sfbofs.read_text().replace("origin = { lat = 37.8539, lon = -122.5248 }",
                                      "origin = { lat = 38.6950, lon = -76.5270 }")
    shared = (ROOT.parent / "shared" / "data" / "fvcom" / "sfbofs_subset.nc")
    if not shared.exists():
        pytest.skip("the SFBOFS subset is not in ../shared")
    text = text.replace('file = "../../shared/data/fvcom/sfbofs_subset.nc"', f'file = "{shared}"')
    p = tmp_path / "moved.toml"
    p.write_text(text)
    m = load_mission(p)
    warning = coverage_warning(m, attach_world(m))
    assert warning is not None and str(p) in warning and "no data over the operating region" in warning
    assert "lat 37." in warning and "lon -122." in warning  # where the data is: San Francisco Bay
    assert "Check [mission] origin" in warning
    home = load_mission(sfbofs)
    assert coverage_warning(home, attach_world(home)) is None
    p.write_text(sfbofs.read_text().replace('file = "../../shared/data/fvcom/sfbofs_subset.nc"', f'file = "{shared}"')
                 .replace("[plume]", "[plume]\nflatten_depth_m = 0.01", 1))   # every survey depth below the seabed
    m = load_mission(p)
    warning = coverage_warning(m, attach_world(m))
    assert warning is not None and "The mesh reaches the region, so the values are missing in depth or time" in warning
    assert "Check [mission] origin" not in warning


def test_a_plume_file_cut_short_is_flown_with_a_warning(tmp_path, capsys):
    """Records a writer never filled (all _FillValue at the file's end) are dropped, and the run says so."""
    import shutil

    import netCDF4

    shared = ROOT.parent / "shared" / "data" / "fvcom" / "sfbofs_subset.nc"
    if not shared.exists():
        pytest.skip("the SFBOFS subset is not in ../shared")
    nc = tmp_path / "cut.nc"
    shutil.copy(shared, nc)
    nc.chmod(0o644)
    with netCDF4.Dataset(nc, "a") as ds:
        n = len(ds.dimensions["time"])
        ds["temp"][n - 2:] = np.ma.masked
    text = (ROOT / "trees" / "sfbofs_temperature.toml").read_text()
    text = text.replace('file = "../../shared/data/fvcom/sfbofs_subset.nc"', f'file = "{nc}"')
    p = tmp_path / "cut.toml"
    p.write_text(text.replace("timeout_s = 14400", "timeout_s = 3600"))
    rc, _, err = run_cli(capsys, "run", p, "--quiet")
    assert rc == 0 and "Traceback" not in err
    assert (f"nestsearch: warning: {nc}: variable 'temp' holds no data at records {n - 2}-{n - 1} of {n} (never "
            f"written?); the plume ends at record {n - 3}") in err


def test_a_timeout_does_not_read_like_a_success():
    s = {"mission": "m", "outcome": "timeout", "error_m": 35.4, "final_survey_contains_vent": False,
         "sim_time_s": 16000.0, "search_time_s": None, "distance_m": 20000.0, "ticks": 16000, "wall_time_s": 4.0,
         "speedup": 4000.0, "tick_ms": {"median": 0.1, "p99": 0.2}, "surfacings": 20, "energy_used_wh": 300.0,
         "candidates": [], "decisions": [], "events": []}
    text = format_summary(s)
    head = text.splitlines()[0]
    assert head.startswith("m: timeout, no source localized") and "best candidate 35.4 m from the source" in head
    assert "search unfinished" in text and "search 0.00 h" not in text
    s.update(outcome="localized", search_time_s=3600.0, error_m=5.0, final_survey_contains_vent=True)
    assert format_summary(s).splitlines()[0] == "m: localized, error 5.0 m, final survey contains the source"


def test_a_tree_without_a_timeout_guard_is_bounded_too(tmp_path, capsys):
    """A tree with no MissionTimedOut flies to a 72 h hard stop: at 0.1 s ticks, 2.6 M ticks."""
    p = tmp_path / "fine.toml"
    p.write_text(mission_text(("tick_s = 1.0", "tick_s = 0.1")))
    tree = tmp_path / "no_timeout.xml"
    tree.write_text(ONE_TREE.replace("<GpsFixDue ", '<UpdateState vehicle_state="{vehicle_state}" status="{status}" '
                                                  'state="{state}"/><GpsFixDue '))  # flyable: {state} is written
    log = tmp_path / "l.jsonl"
    rc, _, err = run_cli(capsys, "run", p, "--tree", tree, "--log", log)
    line = one_message(err)
    assert rc == 2 and "[mission] tick_s: 0.1 s up to the hard stop at 259200 s" in line and "2.59e+06 ticks" in line
    assert not log.exists()


@pytest.mark.parametrize("argv, words", [
    (["--strategies", "nested,oracle,nested"], "--strategies names nested twice"),
    (["--worlds", "3", "--strategies", "nested"], "--worlds is for --family"),
])
def test_bench_flags_that_would_do_nothing_or_double_a_sample_are_refused(capsys, argv, words):
    rc, _, err = run_cli(capsys, "bench", "--missions", "1", *argv)
    assert rc == 2 and words in one_message(err)
