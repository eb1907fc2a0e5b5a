"""The command line: the default run, the tree printout, and bad input (one message, exit 2)."""

import json
from pathlib import Path

import pytest

from autonomy.cli import main

ROOT = Path(__file__).resolve().parent.parent
TREE = ROOT / "trees" / "nested_search.xml"
MISSION = ROOT / "trees" / "chesapeake_2019.toml"


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_tree_show_prints_the_tree(capsys):
    rc, out, _ = run_cli(capsys, "tree", "show", str(TREE))
    assert rc == 0
    for name in ("SafetyThenSearch", "GpsFix", "NestedSearch", "FlyNestedLawnmower", "FlySpiralWithProfiles"):
        assert name in out
    assert out.index("GpsFix") < out.index("NestedSearch")


def test_tree_nodes_lists_ports(capsys):
    rc, out, _ = run_cli(capsys, "tree", "nodes")
    assert rc == 0 and "FlyNextDynamicLawnmower" in out and "in  search: SearchState" in out


def test_run_writes_the_summary(tmp_path, capsys):
    path = tmp_path / "out" / "s.json"
    rc, out, _ = run_cli(capsys, "run", "--summary", str(path), "--quiet")
    assert rc == 0
    s = json.loads(path.read_text())
    for key in ("outcome", "final_survey_contains_vent", "candidates", "vent", "error_m", "sim_time_s",
                "distance_m", "ticks", "wall_time_s"):
        assert key in s
    assert s["outcome"] in out
    documented = (ROOT / "docs" / "summary.md").read_text()
    missing = [k for k in s if f"`{k}`" not in documented]
    assert not missing, f"docs/summary.md lacks {missing}"


def mission_with(tmp_path, old, new):
    text = MISSION.read_text()
    assert old in text
    p = tmp_path / "m.toml"
    p.write_text(text.replace(old, new))
    return p


BAD_TREES = {
    "truncated.xml": ('<root BTCPP_format="4"><BehaviorTree ID="x"><Sequence memory="false"><NoSuchNode/>',
                      "not well-formed XML"),
    "unknown.xml": ('<root BTCPP_format="4" main_tree_to_execute="x"><BehaviorTree ID="x"><NoSuchNode/>'
                    '</BehaviorTree></root>', "<NoSuchNode>: unknown node"),
    "porttype.xml": ('<root BTCPP_format="4" main_tree_to_execute="x"><BehaviorTree ID="x">\n'
                     '<ReturnToRecovery state="{state}" status="{status}" course="{course}" depth="deep"/>'
                     '</BehaviorTree></root>', "port depth='deep' is not a float"),
    "attr.xml": ('<root BTCPP_format="4" main_tree_to_execute="x"><BehaviorTree ID="x">'
                 '<GpsFixDue state="{state}" status="{status}" period="600"/></BehaviorTree></root>',
                 "unknown attribute 'period'"),
    "unwired.xml": ('<root BTCPP_format="4" main_tree_to_execute="x"><BehaviorTree ID="x">'
                    '<GpsFixDue state="{state}"/></BehaviorTree></root>', "required port status"),
}


@pytest.mark.parametrize("name", sorted(BAD_TREES))
def test_bad_trees_get_one_clear_message_and_exit_2(tmp_path, capsys, name):
    text, expected = BAD_TREES[name]
    p = tmp_path / name
    p.write_text(text)
    rc, out, err = run_cli(capsys, "run", "--tree", str(p))
    assert rc == 2
    assert expected in err and str(p) in err
    assert "Traceback" not in err + out
    assert len(err.strip().splitlines()) == 1


def test_the_line_of_a_bad_node_is_named(tmp_path, capsys):
    p = tmp_path / "porttype.xml"
    p.write_text(BAD_TREES["porttype.xml"][0])
    _, _, err = run_cli(capsys, "tree", "check", str(p))
    assert f"{p}:2:" in err


@pytest.mark.parametrize("old,new,expected", [
    ("spacing0 = 150.0", "spacing0 = -150.0", "[search] spacing0: must be a positive"),
    ("final_spacing = 25.0", "final_spacing = 150.0", "[search] final_spacing: must be smaller than spacing0"),
    ("plume_t = 5.0", "plume_t = \"high\"", "[search] plume_t: expected a number"),
    ("plume_t = 5.0", "plume_tt = 5.0", "[search] plume_tt: unknown key"),
    ("start = [750, 320]", "start = [5000, 320]", "[mission] start: (5000.0, 320.0) lies outside"),
    ("gps_period_s = 600", "gps_period_s = 0", "[safety] gps_period_s: must be positive"),
    ('kind = "synthetic"', 'kind = "magic"', "[plume] kind: expected one of"),
    ("min_sections = 2", "min_sections = 2.5", "[search] min_sections: expected a whole number"),
])
def test_bad_mission_values_name_the_file_and_key(tmp_path, capsys, old, new, expected):
    p = mission_with(tmp_path, old, new)
    rc, out, err = run_cli(capsys, "run", str(p))
    assert rc == 2, err
    assert expected in err and str(p) in err
    assert "Traceback" not in err


def test_missing_and_invalid_mission_files(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "run", str(tmp_path / "nope.toml"))
    assert rc == 2 and "mission file not found" in err
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = not [valid toml\n")
    rc, _, err = run_cli(capsys, "run", str(bad))
    assert rc == 2 and "not valid TOML" in err
    rc, _, err = run_cli(capsys, "run", "--tree", str(tmp_path / "missing.xml"))
    assert rc == 2 and "tree file not found" in err


def test_progress_lines_name_each_safety_event_once():
    import io
    import types

    from autonomy.progress import ProgressPrinter
    from autonomy.safety import SafetyEvent
    from autonomy.vehicles.base import DesiredCourse, VehicleState

    events: list = []
    run = types.SimpleNamespace(status=types.SimpleNamespace(events=events), vehicle=None)
    out = io.StringIO()
    printer = ProgressPrinter(60.0, out=out)
    printer.on_start(run)
    course = DesiredCourse(0.0, 2.0, 1.0)
    for t in range(0, 300, 10):
        if t in (50, 130, 140):
            events.append(SafetyEvent(float(t), "gps_surfacing", f"surfacing at {t} s"))
        printer.on_tick(run, VehicleState(time_s=float(t), x=0.0, y=0.0, depth=2.0, heading=0.0, speed=1.0), course)
    lines = out.getvalue().splitlines()
    assert len(lines) == 5
    assert ["event" in line for line in lines] == [False, True, False, True, False]
    assert "new event: surfacing at 50 s" in lines[1]
    assert "new event: surfacing at 140 s (and 1 before it)" in lines[3]
