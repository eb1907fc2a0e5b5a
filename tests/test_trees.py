"""The trees users edit: one safety subtree for all, variants as trees, loud failures, Groot."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import ROOT, analytic_mission

from autonomy.cli import main
from autonomy.errors import UserError
from autonomy.mission import run_mission
from autonomy.tree import lint_tree, load_tree

TREES = ROOT / "trees"
GUARDS = {"VehicleEmergency", "LinkLost", "VehicleNotAccepting", "CommandsRefused", "VehicleNotFollowing", "DepthEnvelopeViolated",
          "BatteryBelowReserve", "OutsideRegion", "MissionTimedOut", "GpsFixDue"}
ALL = sorted(TREES.glob("*.xml")) + sorted((TREES / "examples").glob("*.xml"))


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_every_shipped_tree_loads(path):
    load_tree(path)


def test_the_safety_guards_are_defined_in_exactly_one_file_and_every_mission_tree_has_them():
    defining = [p for p in ALL if GUARDS & {e.tag for e in ET.parse(p).getroot().iter()}]
    assert defining == [TREES / "safety.xml"]
    for p in sorted(TREES.glob("*.xml")):
        if p.name == "safety.xml":
            continue
        kinds = {type(n).__name__ for n in load_tree(p).iterate()}
        assert GUARDS <= kinds, p.name


def test_an_include_that_is_missing_or_circular_is_named(tmp_path):
    a = tmp_path / "a.xml"
    a.write_text('<root BTCPP_format="4" main_tree_to_execute="A"><include path="b.xml"/>'
                 '<BehaviorTree ID="A"><SubTree ID="B"/></BehaviorTree></root>')
    with pytest.raises(UserError, match="b.xml"):
        load_tree(a)
    (tmp_path / "b.xml").write_text('<root BTCPP_format="4"><include path="a.xml"/><BehaviorTree ID="B">'
                                    '<Sequence><Localized search="{search}"/></Sequence></BehaviorTree></root>')
    with pytest.raises(UserError, match=r"an include cycle \(a.xml -> b.xml -> a.xml\)"):
        load_tree(a)
    a.write_text('<root BTCPP_format="4" main_tree_to_execute="A"><include path="a.xml"/>'
                 '<BehaviorTree ID="A"><SubTree ID="B"/></BehaviorTree></root>')
    with pytest.raises(UserError, match='include path="a.xml">: includes itself'):
        load_tree(a)


def _without(tmp_path, name, *nodes):
    text = (TREES / "nested_search.xml").read_text().replace('<include path="safety.xml"/>',
                                                             f'<include path="{TREES / "safety.xml"}"/>')
    for n in nodes:
        start = text.index(f"<{n} ")
        text = text[:start] + text[text.index("/>", start) + 2:]
    path = tmp_path / name
    path.write_text(text)
    return path


def test_tree_check_warns_of_a_tree_without_its_safety_guards(tmp_path, capsys):
    bare = _without(tmp_path, "bare.xml", "SubTree")           # the Safety subtree taken out
    assert main(["tree", "check", str(bare)]) == 0
    err = capsys.readouterr().err
    assert "warning: no VehicleEmergency, LinkLost" in err and "MissionTimedOut, GpsFixDue guard" in err
    assert not [w for w in lint_tree(load_tree(TREES / "nested_search.xml")) if "guard" in w]


def test_tree_check_warns_when_a_step_the_search_needs_is_missing(tmp_path, capsys):
    no_dl = _without(tmp_path, "no_dl.xml", "FlyNextDynamicLawnmower")
    assert any("no FlyNextDynamicLawnmower flies them" in w for w in lint_tree(load_tree(no_dl)))
    assert main(["tree", "check", str(no_dl)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "FlyNextDynamicLawnmower" in err
    no_spiral = _without(tmp_path, "no_spiral.xml", "FlySpiralWithProfiles")
    assert any("detects the plume" in w for w in lint_tree(load_tree(no_spiral)))


def test_a_mission_whose_tree_fails_ends_at_once_with_the_reason_and_exit_status_3(tmp_path, capsys):
    no_spiral = _without(tmp_path, "no_spiral.xml", "FlySpiralWithProfiles")
    out = tmp_path / "s.json"
    assert main(["run", "--tree", str(no_spiral), "--summary", str(out)]) == 3
    import json

    s = json.loads(out.read_text())
    assert s["outcome"] == "aborted" and s["ticks"] == 1
    assert s["abort_reason"].startswith("the tree failed") and "PlumeDetected: no plume detected yet" in s["abort_reason"]
    assert "the tree failed" in capsys.readouterr().err


def test_a_tree_whose_force_failure_turned_a_success_names_it_not_the_guards(tmp_path):
    text = _without(tmp_path, "plain.xml").read_text()
    start = text.index(">", text.index('<BehaviorTree ID="NestedSearchMission"')) + 1
    end = text.index("</BehaviorTree>", start)
    tree = tmp_path / "forced.xml"
    tree.write_text(text[:start] + '<ForceFailure name="NeverDone">' + text[start:end] + "</ForceFailure>" + text[end:])
    s = run_mission(analytic_mission([{"x": 800.0, "y": 900.0, "depth": 3.0, "peak": 60.0, "sigma_xy": 120.0,
                                       "sigma_z": 2.0}]), tree_path=tree)
    assert s["abort_reason"] == "the tree failed: NeverDone turned its child's success into failure", s["abort_reason"]


def test_a_mission_whose_tree_succeeds_without_concluding_is_a_failed_tree(tmp_path, capsys):
    """A root that succeeds at once ended "aborted" with no reason and exit 0, as if flown."""
    tree = tmp_path / "done.xml"
    tree.write_text('<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T"><AlwaysSuccess/>'
                    "</BehaviorTree></root>")
    out = tmp_path / "s.json"
    assert main(["run", "--tree", str(tree), "--summary", str(out), "--quiet"]) == 3
    import json

    s = json.loads(out.read_text())
    assert s["outcome"] == "aborted" and s["ticks"] == 1
    assert s["abort_reason"].startswith("the tree failed to conclude: its root AlwaysSuccess returned SUCCESS at t = 1 s")
    assert "the tree failed to conclude" in capsys.readouterr().err


def test_lint_finds_no_fault_in_the_shipped_mission_trees():
    for p in sorted(TREES.glob("*.xml")):
        if p.name != "safety.xml":
            assert lint_tree(load_tree(p)) == [], p.name


def test_groot_palette_lists_every_node_with_typed_ports(tmp_path, capsys):
    out = tmp_path / "nodes.xml"
    assert main(["tree", "nodes", "--groot", str(out)]) == 0
    model = ET.parse(out).getroot().find("TreeNodesModel")
    ids = {e.get("ID"): e for e in model}
    assert model.find("Condition[@ID='GpsFixDue']") is not None
    assert model.find("Action[@ID='FlyNestedLawnmower']") is not None
    ports = {p.get("name"): p.get("type") for p in ids["FlyNestedLawnmower"]
             if p.tag in ("input_port", "output_port")}
    assert ports["maximum"] == "tuple" and ports["course"] == "DesiredCourse"


def test_tree_show_at_a_time_says_why_each_node_holds(capsys):
    assert main(["tree", "show", "--at", "620"]) == 0
    out = capsys.readouterr().out
    assert "tree at t = 620 s" in out
    line = next(ln for ln in out.splitlines() if "GpsFixDue" in ln)
    assert "GPS fix due" in line and "since last" in line
    assert any("FlyNextDynamicLawnmower" in ln and "DL(" in ln for ln in out.splitlines()) or \
        any("SurfaceForFix" in ln and "GPS surfacing" in ln for ln in out.splitlines())


def test_old_trees_with_choose_strategy_get_a_pointer_to_the_variant_trees(tmp_path):
    old = tmp_path / "old.xml"
    old.write_text('<root BTCPP_format="4"><BehaviorTree ID="Old"><Sequence>'
                   '<ChooseStrategy planner="{planner}" strategy="lawnmower"/></Sequence></BehaviorTree></root>')
    with pytest.raises(UserError, match="a strategy is now a tree"):
        load_tree(old)


def test_the_profile_edit_profiles_at_each_maximum_before_refining_it():
    m = analytic_mission([{"x": 800, "y": 900, "depth": 3.3, "peak": 90, "sigma_xy": 150, "sigma_z": 1.5}])
    s = run_mission(m, tree_path=TREES / "examples" / "profile_before_nested.xml")
    kinds = [d["kind"] for d in s["decisions"]]
    assert s["outcome"] == "localized" and s["final_survey_contains_vent"]
    profiles = [i for i, d in enumerate(s["decisions"]) if d["text"].startswith("profile for bin")]
    refines = [i for i, k in enumerate(kinds) if k == "refine"]
    assert len(profiles) == len(refines) >= 2
    assert all(p < r for p, r in zip(profiles, refines))


def test_example_paths_resolve_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    load_tree(Path(TREES / "examples" / "sensor_watch.xml"))


def test_the_robust_profile_edit_profiles_only_before_a_final_survey():
    m = analytic_mission([{"x": 800, "y": 900, "depth": 3.3, "peak": 90, "sigma_xy": 150, "sigma_z": 1.5}])
    s = run_mission(m, tree_path=TREES / "examples" / "robust_profile_before_final.xml")
    decisions = s["decisions"]
    assert s["outcome"] == "localized"
    profiles = [i for i, d in enumerate(decisions) if d["text"].startswith("profile for bin")]
    refines = [(i, d["text"]) for i, d in enumerate(decisions) if d["kind"] == "refine"]
    finals = [i for i, text in refines if "nested survey at 16.7 m" in text]
    assert profiles and len(profiles) == len(finals)
    assert all(any(p < f for p in profiles) for f in finals)
    coarse = [i for i, text in refines if "nested survey at 50.0 m" in text]
    assert coarse and all(p > coarse[0] for p in profiles)   # none before the coarse refinement


def test_the_give_up_edit_goes_home_at_75_minutes_without_a_plume_though_gps_fixes_interrupt_the_spiral():
    tree = TREES / "examples" / "give_up_undetected.xml"
    faint = analytic_mission([{"x": 800, "y": 900, "depth": 3.3, "peak": 3, "sigma_xy": 150, "sigma_z": 1.5}])
    s = run_mission(faint, tree_path=tree)   # the plume never reaches plume_t 5
    fixes = [e["t"] for e in s["events"] if e["kind"] == "gps_fix"]
    gave_up = [e for e in s["events"] if e["kind"] == "no plume detected in 75 min"]
    assert s["outcome"] == "aborted" and s["abort_reason"].startswith("no plume detected in 75 min")
    assert len(gave_up) == 1 and gave_up[0]["t"] == 4500.0
    assert sum(t < 4500 for t in fixes) >= 6    # a fix every 10 min did not restart the count
    assert s["sim_time_s"] < 4500 + 1200        # then straight home
    strong = analytic_mission([{"x": 800, "y": 900, "depth": 3.3, "peak": 90, "sigma_xy": 150, "sigma_z": 1.5}])
    s = run_mission(strong, tree_path=tree)
    assert s["outcome"] == "localized" and s["sim_time_s"] > 4500   # a detected plume is searched past 75 min


def test_a_tree_that_fails_because_a_timeout_fired_says_so(tmp_path):
    text = (TREES / "nested_search.xml").read_text().replace('path="safety.xml"', f'path="{TREES / "safety.xml"}"')
    spiral = '<FlySpiralWithProfiles search="{search}" state="{state}" survey_depth="{survey_depth}" course="{course}"/>'
    assert spiral in text
    tree = tmp_path / "t.xml"
    tree.write_text(text.replace(spiral, f'<Timeout msec="300000">{spiral}</Timeout>'))
    faint = analytic_mission([{"x": 800, "y": 900, "depth": 3.3, "peak": 3, "sigma_xy": 150, "sigma_z": 1.5}])
    s = run_mission(faint, tree_path=tree)
    assert s["abort_reason"].startswith("the tree failed") and "Timeout: timed out after 300 s of mission time" in \
        s["abort_reason"] and 300 <= s["sim_time_s"] <= 302
