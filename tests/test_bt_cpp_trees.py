"""Trees as Groot2 saves them and BehaviorTree.CPP v4 defines them: accepted and flown as BT.CPP
means them, or refused with one message naming the file, the line and what to write instead."""

from pathlib import Path

import py_trees
import pytest
from conftest import ROOT

from autonomy.cli import main
from autonomy.tree import load_tree, short_name

TREES = ROOT / "trees"
GUARD = '<GpsFixDue state="{state}" status="{status}"/>'
UPDATE = '<UpdateState vehicle_state="{vehicle_state}" status="{status}" state="{state}"/>'


def write(tmp_path: Path, body: str, name: str = "t.xml", main: str = "M") -> Path:
    """A tree file: ``body`` (BehaviorTrees and the like) under a BT.CPP v4 <root>."""
    head = f'<root BTCPP_format="4" main_tree_to_execute="{main}">' if main else '<root BTCPP_format="4">'
    p = tmp_path / name
    p.write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n{head}\n{body}\n</root>\n')
    return p


def refused(path: Path, capsys) -> str:
    """The one line ``tree check`` prints for a refused tree (exit status 2)."""
    rc = main(["tree", "check", str(path)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1, err
    return lines[0]


def kinds(root: py_trees.behaviour.Behaviour) -> list[tuple[str, str]]:
    """(name, class) of every node, parents before their children."""
    out = [(short_name(root), type(root).__name__)]
    for child in root.children:
        out += kinds(child)
    return out


GROOT2 = f'''
  <BehaviorTree ID="M" _description="saved by Groot2">
    <!-- a comment Groot2 keeps -->
    <Sequence name="Mission" memory="false" _description="every tick">
      {UPDATE}
      <GpsFixDue state="{{state}}" status="{{status}}" _description="a fix every 10 min"/>
    </Sequence>
  </BehaviorTree>
  <!-- the palette Groot2 writes after the trees -->
  <TreeNodesModel>
    <Condition ID="GpsFixDue">
      <input_port name="state" type="VehicleState"/>
      <input_port name="status" type="MissionStatus"/>
    </Condition>
    <Action ID="UpdateState" editable="true">
      <input_port name="vehicle_state"/>
      <input_port name="status"/>
      <output_port name="state"/>
    </Action>
    <SubTree ID="Safety"><input_port name="state"/></SubTree>
  </TreeNodesModel>'''


def test_a_tree_saved_by_groot2_with_its_palette_and_descriptions_loads(tmp_path, capsys):
    p = write(tmp_path, GROOT2)
    assert main(["tree", "check", str(p)]) == 0, capsys.readouterr().err
    assert kinds(load_tree(p)) == [("Mission", "Sequence"), ("UpdateState", "UpdateState"),
                                   ("GpsFixDue", "GpsFixDue")]


@pytest.mark.parametrize("attr", ["_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure",
                                  "_onHalted", "_post"])
@pytest.mark.parametrize("where", ["leaf", "composite", "subtree"])
def test_pre_and_post_condition_scripts_are_refused_by_name(tmp_path, capsys, attr, where):
    script = f'{attr}="battery &lt; 20"'
    body = {"leaf": f'<Sequence>{UPDATE}<GpsFixDue state="{{state}}" status="{{status}}" {script}/></Sequence>',
            "composite": f'<Sequence {script}>{UPDATE}{GUARD}</Sequence>',
            "subtree": f'<Sequence>{UPDATE}<SubTree ID="S" state="{{state}}" status="{{status}}" {script}/></Sequence>'}
    p = write(tmp_path, f'<BehaviorTree ID="M">\n{body[where]}\n</BehaviorTree>'
                        f'<BehaviorTree ID="S"><Sequence>{GUARD}</Sequence></BehaviorTree>')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:4: <") and f'{attr}="battery < 20"' in line
    assert "pre- and post-condition scripts are not supported" in line and "condition node" in line


def test_only_version_4_files_are_read(tmp_path, capsys):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}{GUARD}</Sequence></BehaviorTree>')
    p.write_text(p.read_text().replace('BTCPP_format="4"', 'BTCPP_format="3"'))
    assert "BTCPP_format=\"3\": only BehaviorTree.CPP v4 trees are read" in refused(p, capsys)


def statuses(path: Path, ticks: int) -> list[str]:
    """The root's status after each of ``ticks`` ticks (the mission loop's way of ticking)."""
    from behaviours.direct_tick import tick_tree

    root = load_tree(path)
    return [tick_tree(root).name for _ in range(ticks)]


@pytest.mark.parametrize("body, expected", [
    ('<RetryUntilSuccessful num_attempts="3"><AlwaysFailure/></RetryUntilSuccessful>',
     ["RUNNING", "RUNNING", "FAILURE", "RUNNING"]),
    ('<RetryUntilSuccessful num_attempts="-1"><AlwaysFailure/></RetryUntilSuccessful>', ["RUNNING"] * 4),
    ('<RetryUntilSuccessful num_attempts="3"><AlwaysSuccess/></RetryUntilSuccessful>', ["SUCCESS"] * 2),
    ('<Repeat num_cycles="2"><AlwaysSuccess/></Repeat>', ["RUNNING", "SUCCESS", "RUNNING", "SUCCESS"]),
    ('<Repeat num_cycles="-1"><AlwaysSuccess/></Repeat>', ["RUNNING"] * 4),
    ('<Repeat num_cycles="5"><AlwaysFailure/></Repeat>', ["FAILURE"]),
    ('<ForceSuccess><AlwaysFailure/></ForceSuccess>', ["SUCCESS"]),
    ('<ForceFailure><AlwaysSuccess/></ForceFailure>', ["FAILURE"]),
    ('<Inverter><AlwaysSuccess/></Inverter>', ["FAILURE"]),
    ('<KeepRunningUntilFailure><AlwaysSuccess/></KeepRunningUntilFailure>', ["RUNNING"] * 2),
    ('<ReactiveFallback><AlwaysFailure/><AlwaysSuccess/></ReactiveFallback>', ["SUCCESS"]),
    ('<ReactiveSequence><AlwaysSuccess/><AlwaysFailure/></ReactiveSequence>', ["FAILURE"]),
])
def test_bt_cpp_built_in_nodes_behave_as_bt_cpp_counts_them(tmp_path, body, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M">{body}</BehaviorTree>')
    assert statuses(p, len(expected)) == expected


def test_reactive_composites_have_no_memory_and_plain_ones_resume_at_the_running_child(tmp_path):
    p = write(tmp_path, f'<BehaviorTree ID="M"><ReactiveSequence name="R">{UPDATE}<Sequence name="S">{GUARD}'
                        f'</Sequence><ReactiveFallback name="F">{GUARD}</ReactiveFallback></ReactiveSequence>'
                        '</BehaviorTree>')
    root = load_tree(p)
    memory = {short_name(n): n.memory for n in root.iterate() if isinstance(n, py_trees.composites.Composite)}
    assert memory == {"R": False, "S": True, "F": False}  # BT.CPP's Sequence is py_trees' with memory


def test_bt_cpp_explicit_node_form_is_the_node(tmp_path, capsys):
    p = write(tmp_path, '<BehaviorTree ID="M"><Sequence><Action ID="UpdateState" vehicle_state="{vehicle_state}" '
                        'status="{status}" state="{state}"/><Condition ID="GpsFixDue" state="{state}" '
                        'status="{status}"/></Sequence></BehaviorTree>')
    assert [k for _, k in kinds(load_tree(p))] == ["Sequence", "UpdateState", "GpsFixDue"]


@pytest.mark.parametrize("body, expected", [
    ('<Sequence><Sleep msec="100"/>{g}</Sequence>', "Sleep is not supported here: is a leaf that steers nothing"),
    ('<Timeout>{g}</Timeout>', 'give msec or duration; e.g. msec="60000" (60 s of mission time)'),
    ('<Timeout msec="5000" duration="5">{g}</Timeout>', "give msec or duration, not both"),
    ('<Timeout msec="-5">{g}</Timeout>', "msec='-5' must be a whole number of milliseconds from 0 to 2592000000"),
    ('<Timeout msec="1.5">{g}</Timeout>', "msec='1.5' must be a whole number of milliseconds from 0"),
    ('<Timeout msec="99999999999999">{g}</Timeout>', "must be a whole number of milliseconds from 0 to 2592000000 (30"),
    ('<Timeout msec="{{t}}">{g}</Timeout>', "a timer's time is a number written in the tree; it reads no blackboard key"),
    ('<Timeout duration="-2">{g}</Timeout>', "duration='-2' must be a number of seconds > 0"),
    ('<Timeout duration="nan">{g}</Timeout>', "duration='nan' must be a number of seconds > 0"),
    ('<Timeout duration="1e308">{g}</Timeout>', "duration='1e308' must be a number of seconds > 0 and at most"),
    ('<Delay delay_msec="-1">{g}</Delay>', "delay_msec='-1' must be a whole number of milliseconds from 0"),
    ('<Delay msec="100">{g}</Delay>', "unknown attribute 'msec'; this node takes delay_msec, name"),
    ('<Sequence><Script code="x:=1"/>{g}</Sequence>', "Script is not supported here: runs BT.CPP scripts"),
    ('<SequenceWithMemory>{g}</SequenceWithMemory>', "use Sequence (it resumes at the running child)"),
    ('<IfThenElse>{g}{g}</IfThenElse>', "write a Fallback of Sequences"),
    ('<EternalGuard condition="x">{g}</EternalGuard>', "EternalGuard takes a Python function"),
    ('<Condition status="SUCCESS">{g}</Condition>', "Condition decorator takes a py_trees status"),
    ('<RetryUntilSuccessful>{g}</RetryUntilSuccessful>', 'num_attempts is not set; e.g. num_attempts="3"'),
    ('<RetryUntilSuccessful num_attempts="0">{g}</RetryUntilSuccessful>', "'0' must be a whole number >= 1 or -1"),
    ('<Repeat num_cycles="two">{g}</Repeat>', "num_cycles='two' must be a whole number >= 1 or -1 (for ever)"),
    ('<Repeat num_success="2">{g}</Repeat>', "unknown attribute 'num_success'; this node takes name, num_cycles"),
    ('<Retry num_failures="-1">{g}</Retry>', "num_failures='-1' must be a whole number >= 1"),
    ('<Inverter _while="x">{g}</Inverter>', "pre- and post-condition scripts are not supported"),
    ('<Inverter msec="3">{g}</Inverter>', "<Inverter>: unknown attribute 'msec'; this node takes name"),
])
def test_built_ins_that_cannot_mean_here_what_they_mean_in_bt_cpp_are_refused(tmp_path, capsys, body, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M">\n{body.format(g=GUARD)}\n</BehaviorTree>')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:4: <") and expected in line, line


def ticks_at(path: Path, times: list[float]) -> list[str]:
    """The root's status after a tick at each mission time in ``times`` (s): the mission loop
    puts the vehicle's state on the blackboard before it ticks."""
    from autonomy.vehicles.base import VehicleState
    from behaviours.direct_tick import tick_tree

    root = load_tree(path)
    bb = py_trees.blackboard.Client(name="test")
    bb.register_key(key="/vehicle_state", access=py_trees.common.Access.WRITE)
    out = []
    for t in times:
        bb.set("/vehicle_state", VehicleState(time_s=t, x=0.0, y=0.0, depth=0.0))
        out.append(tick_tree(root).name)
    return out


FOREVER = "<KeepRunningUntilFailure><AlwaysSuccess/></KeepRunningUntilFailure>"
NAMED_FOREVER = '<KeepRunningUntilFailure name="K"><AlwaysSuccess/></KeepRunningUntilFailure>'


@pytest.mark.parametrize("body, times, expected", [
    # a child still running 3 s after the Timeout started is halted, and the Timeout fails
    (f'<Timeout msec="3000">{FOREVER}</Timeout>', [0, 1, 2, 3, 4], ["RUNNING"] * 3 + ["FAILURE", "RUNNING"]),
    (f'<Timeout duration="3">{FOREVER}</Timeout>', [0, 1, 2, 3], ["RUNNING"] * 3 + ["FAILURE"]),
    # the vehicle's clock, not the ticks: 10 s between ticks times out at the second
    (f'<Timeout msec="5000">{FOREVER}</Timeout>', [100, 110], ["RUNNING", "FAILURE"]),
    ('<Timeout msec="3000"><AlwaysSuccess/></Timeout>', [0, 50], ["SUCCESS", "SUCCESS"]),
    ('<Timeout msec="3000"><AlwaysFailure/></Timeout>', [0], ["FAILURE"]),
    (f'<Timeout msec="0">{FOREVER}</Timeout>', [0, 1e5, 1e6], ["RUNNING"] * 3),   # BT.CPP: 0 is no timeout
    # a Delay waits without ticking its child, then gives the child's status, then waits again
    ('<Delay delay_msec="2000"><AlwaysFailure/></Delay>', [0, 1, 2, 3, 4, 5], ["RUNNING", "RUNNING", "FAILURE"] * 2),
    ('<Delay delay_msec="2000"><AlwaysSuccess/></Delay>', [7, 8.5, 9], ["RUNNING", "RUNNING", "SUCCESS"]),
    ('<Delay delay_msec="0"><AlwaysSuccess/></Delay>', [0, 1], ["SUCCESS", "SUCCESS"]),
    (f'<Delay delay_msec="1000">{FOREVER}</Delay>', [0, 1, 2, 3], ["RUNNING"] * 4),
])
def test_timers_count_the_vehicles_clock_as_bt_cpp_counts_the_system_clock(tmp_path, body, times, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M">{body}</BehaviorTree>')
    assert ticks_at(p, times) == expected


def test_a_timeout_halts_its_running_child_and_a_delay_never_ticks_it_early(tmp_path):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence name="S" memory="false"><Delay name="D" delay_msec="5000">'
                        f'<Timeout name="T" msec="2000">{NAMED_FOREVER}</Timeout></Delay></Sequence></BehaviorTree>')
    root = load_tree(p)
    from autonomy.vehicles.base import VehicleState
    from behaviours.direct_tick import tick_tree

    bb = py_trees.blackboard.Client(name="test")
    bb.register_key(key="/vehicle_state", access=py_trees.common.Access.WRITE)
    byname = {short_name(n): n for n in root.iterate()}
    seen = []
    for t in range(9):
        bb.set("/vehicle_state", VehicleState(time_s=float(t), x=0.0, y=0.0, depth=0.0))
        tick_tree(root)
        seen.append((byname["D"].status.name, byname["T"].status.name, byname["K"].status.name))
    assert [s[1] for s in seen[:5]] == ["INVALID"] * 5  # the Timeout's clock does not start during the delay
    assert seen[5] == ("RUNNING", "RUNNING", "RUNNING") and seen[6] == ("RUNNING", "RUNNING", "RUNNING")
    assert seen[7] == ("FAILURE", "FAILURE", "INVALID")  # 2 s after t = 5: halted, and the failure passes up
    assert seen[8] == ("RUNNING", "INVALID", "INVALID")  # and the delay starts again


@pytest.mark.parametrize("seconds, times, expected", [
    ("60", [0, 59.9, 60, 61], ["FAILURE", "FAILURE", "SUCCESS", "SUCCESS"]),
    ("0", [0], ["SUCCESS"]),
])
def test_mission_time_passed_succeeds_from_its_mission_time_on(tmp_path, seconds, times, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}<MissionTimePassed state="{{state}}" '
                        f'seconds="{seconds}"/></Sequence></BehaviorTree>')
    from autonomy.config import load_mission
    from autonomy.mission import new_status

    bb = py_trees.blackboard.Client(name="test-status")
    bb.register_key(key="/status", access=py_trees.common.Access.WRITE)
    bb.set("/status", new_status(load_mission(TREES / "chesapeake_2019.toml")))
    assert ticks_at(p, times) == expected


@pytest.mark.parametrize("attrs, policy", [
    ("", "SuccessOnAll"),                                   # BT.CPP: success_count -1, every child
    ('success_count="-1" failure_count="1"', "SuccessOnAll"),
    ('success_count="2"', "SuccessOnAll"),                  # both children
    ('success_count="1"', "SuccessOnOne"),
    ('policy="success_on_one"', "SuccessOnOne"),
])
def test_a_parallel_succeeds_as_bt_cpp_counts(tmp_path, attrs, policy):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Parallel name="P" {attrs}>{UPDATE}{GUARD}</Parallel></BehaviorTree>')
    root = load_tree(p)
    assert type(root.policy).__name__ == policy and short_name(root) == "P"


def test_a_parallel_of_a_success_and_a_running_child_runs_until_every_child_succeeded(tmp_path):
    p = write(tmp_path, '<BehaviorTree ID="M"><Parallel><AlwaysSuccess/><KeepRunningUntilFailure><AlwaysSuccess/>'
                        '</KeepRunningUntilFailure></Parallel></BehaviorTree>')
    assert statuses(p, 3) == ["RUNNING"] * 3  # py_trees' default would have been SUCCESS at once


@pytest.mark.parametrize("attrs, expected", [
    ('failure_count="2"', "failure_count='2': a Parallel here fails as soon as one child fails"),
    ('success_count="2"', "success_count='2' of 3 children"),
    ('success_count="many"', "success_count='many' is not a whole number"),
    ('policy="success_on_selected"', "policy='success_on_selected': expected success_on_all or success_on_one"),
    ('policy="success_on_all" success_count="1"', "not both"),
    ('synchronise="false"', "unknown attribute 'synchronise'"),
])
def test_a_parallel_it_cannot_count_is_refused(tmp_path, capsys, attrs, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M">\n<Parallel {attrs}>{UPDATE}{GUARD}{GUARD}</Parallel></BehaviorTree>')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:4: <Parallel>") and expected in line, line


def _with_safety(tmp_path: Path, subtree: str) -> Path:
    """The paper's tree with its <SubTree ID="Safety" .../> written as ``subtree``."""
    text = (TREES / "nested_search.xml").read_text().replace('<include path="safety.xml"/>',
                                                            f'<include path="{TREES / "safety.xml"}"/>')
    old = '<SubTree ID="Safety" state="{state}" status="{status}" course="{course}"/>'
    assert old in text
    p = tmp_path / "autoremap.xml"
    p.write_text(text.replace(old, subtree))
    return p


def _wiring(root: py_trees.behaviour.Behaviour) -> dict[str, str]:
    """Every port of every node and the blackboard key it resolves to, by node name."""
    return {f"{short_name(n)}.{port}": n._get_blackboard_key(port)
            for n in root.iterate() if hasattr(n, "INPUT_PORTS") for port in (*n.INPUT_PORTS, *n.OUTPUT_PORTS)}


def test_a_subtree_with_autoremap_shares_the_parents_keys(tmp_path, capsys):
    explicit = load_tree(TREES / "nested_search.xml")
    auto = load_tree(_with_safety(tmp_path, '<SubTree ID="Safety" _autoremap="true"/>'))
    guards = {k: v for k, v in _wiring(auto).items()
              if k.split(".")[0] in {"GpsFixDue", "SurfaceForFix", "LinkLost"}
              and k.split(".")[1] not in ("speed", "limit_s")}  # (defaults: private keys)
    assert guards == {k: v for k, v in _wiring(explicit).items() if k in guards}
    assert guards["GpsFixDue.state"] == "/state" and guards["SurfaceForFix.course"] == "/course"


def test_a_subtree_with_autoremap_flies_as_the_one_remapped_by_hand(tmp_path, capsys):
    from conftest import analytic_mission

    from autonomy.mission import run_mission

    m = analytic_mission([{"x": 800, "y": 900, "depth": 3, "peak": 80, "sigma_xy": 150, "sigma_z": 2}],
                         safety={"timeout_s": 1800.0})
    auto = _with_safety(tmp_path, '<SubTree ID="Safety" _autoremap="true"/>')
    a, b = run_mission(m, tree_path=auto), run_mission(m, tree_path=TREES / "nested_search.xml")
    assert (a["outcome"], a["distance_m"], a["surfacings"]) == (b["outcome"], b["distance_m"], b["surfacings"])


@pytest.mark.parametrize("body, expected", [
    ('<Sequence>{u}<SubTree ID="M"/></Sequence>', 'the trees contain each other without end (M -> M)'),
    ('<Sequence>{u}<SubTree ID="S"/></Sequence></BehaviorTree><BehaviorTree ID="S"><SubTree ID="M"/>',
     "(M -> S -> M)"),
    ('<Sequence>{u}<SubTree/></Sequence>', "a SubTree needs the ID of the <BehaviorTree> it inserts"),
    ('<Sequence>{u}<SubTree ID="S">{g}</SubTree></Sequence></BehaviorTree><BehaviorTree ID="S">{g}',
     "a SubTree takes no children"),
    ('<Sequence>{u}<SubTree ID="S" _autoremap="yes"/></Sequence></BehaviorTree><BehaviorTree ID="S">{g}',
     "_autoremap must be \"true\" or \"false\""),
    ('<Sequence>{u}<SubTree ID="S" stat="{{state}}" status="{{status}}"/></Sequence></BehaviorTree>'
     '<BehaviorTree ID="S">{g}', "remaps stat, which BehaviorTree 'S' does not use (did you mean state?); "
                                 "its keys: state, status"),
    ('<Sequence>{u}<SubTree ID="S" state="{{state"/></Sequence></BehaviorTree><BehaviorTree ID="S">{g}',
     "state='{{state' is neither a value nor one blackboard key"),
    ('{g}</BehaviorTree><BehaviorTree>{g}', '<BehaviorTree> has no ID'),
    ('{g}</BehaviorTree><BehaviorTree ID="M">{g}', '<BehaviorTree ID="M"> is defined twice in this file'),
])
def test_subtrees_that_cannot_be_inserted_are_refused(tmp_path, capsys, body, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M">\n{body.format(u=UPDATE, g=GUARD)}\n</BehaviorTree>')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:") and expected.replace("{{", "{") in line, line


@pytest.mark.parametrize("leaf, expected", [
    ('<CommandsRefused state="{state}" status="{status}" limit_s="-5"/>', "limit_s='-5' must be > 0"),
    ('<CommandsRefused state="{state}" status="{status}" limit_s="nan"/>', "limit_s='nan' must be a number, not NaN"),
    ('<CommandsRefused state="{state}" status="{status}" limit_s="inf"/>', "limit_s='inf' must be finite"),
    ('<EndLinesRelative search="{search}" fraction="7"/>', "fraction='7' must be <= 1"),
    ('<EndLinesRelative search="{search}" fraction="abc"/>', "fraction='abc' is not a float"),
    ('<EndLinesRelative search="{search}" fraction=""/>', "fraction='' is empty; expected a float"),
    ('<PickRecentLocalMaximum search="{search}" maximum="{maximum}" half_life_s="0"/>', "half_life_s='0' must be > 0"),
    ('<ReturnToRecovery state="{state}" status="{status}" course="{course}" depth="-2"/>', "depth='-2' must be >= 0"),
    ('<EstimateInsideFinalSurvey search="{search}" state="{state}" status="{status}" max_recentres="-1"/>',
     "max_recentres='-1' must be >= 0"),
    ('<FlyNextDynamicLawnmower search="{search}" state="{state}" course="{course}" depth="-3"/>',
     "depth='-3' must be >= 0"),
])
def test_a_port_value_out_of_its_range_is_refused(tmp_path, capsys, leaf, expected):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}\n{leaf}</Sequence></BehaviorTree>')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:4: <") and expected in line, line


def test_nan_is_a_value_where_the_port_says_it_means_unset(tmp_path, capsys):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}<FlyNextDynamicLawnmower search="{{search}}" '
                        'state="{state}" course="{course}" depth="nan"/></Sequence></BehaviorTree>')
    load_tree(p)


def test_a_key_nothing_writes_is_refused_before_the_mission_flies(tmp_path, capsys):
    safety = (TREES / "safety.xml").read_text().replace('<GpsFixDue state="{state}"', '<GpsFixDue state="{stat}"')
    (tmp_path / "safety.xml").write_text(safety)
    p = tmp_path / "typo.xml"
    p.write_text((TREES / "nested_search.xml").read_text())
    line = refused(p, capsys)
    assert f"{tmp_path / 'safety.xml'}:" in line and '<GpsFixDue>: port state="{stat}" reads the key stat' in line
    assert 'subtree\'s own in <SubTree ID="Safety">' in line and "did you mean {state}?" in line
    assert main(["run", "--tree", str(p), "--quiet"]) == 2  # it flew into a NoDataAvailable traceback
    assert capsys.readouterr().err.strip() == line


def test_a_misspelt_key_on_a_port_with_a_default_is_refused_not_defaulted(tmp_path, capsys):
    text = (TREES / "nested_adaptive.xml").read_text().replace('<include path="safety.xml"/>',
                                                              f'<include path="{TREES / "safety.xml"}"/>')
    assert text.count(' depth="{undulation_depth}"') == 2
    p = tmp_path / "adaptive.xml"
    p.write_text(text.replace(' depth="{undulation_depth}"', ' depth="{undulaton_depth}"', 1))
    line = refused(p, capsys)
    assert 'port depth="{undulaton_depth}" reads the key undulaton_depth, which no node of the tree writes' in line
    assert "did you mean {undulation_depth}?" in line


def test_a_subtree_library_may_read_keys_its_includer_writes(tmp_path, capsys):
    assert main(["tree", "check", str(TREES / "safety.xml")]) == 0  # {state} is UpdateState's, in the mission
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{GUARD}</Sequence></BehaviorTree>', main="")
    assert main(["tree", "check", str(p)]) == 0
    with pytest.raises(Exception, match="reads the key state, which no node of the tree writes"):
        load_tree(p, mission_tree=True)  # as the mission loop loads it


def test_a_value_a_subtree_hands_down_is_checked_at_the_port_it_reaches(tmp_path, capsys):
    inner = ('<BehaviorTree ID="S"><CommandsRefused state="{state}" status="{status}" limit_s="{limit}"/>'
             '</BehaviorTree>')
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}\n<SubTree ID="S" state="{{state}}" '
                        f'status="{{status}}" limit="-30"/></Sequence></BehaviorTree>{inner}')
    line = refused(p, capsys)
    assert line.startswith(f"nestsearch: error: {p}:4: <SubTree ID=\"S\">: limit='-30' reaches port limit_s of "
                           f"{p}:4: <CommandsRefused>, which must be > 0")
    p.write_text(p.read_text().replace('limit="-30"', 'limit="30"'))
    load_tree(p)


@pytest.mark.parametrize("include, expected", [
    ('<include ros_pkg="nestsearch" path="trees/safety.xml"/>', ':3: <include ros_pkg="nestsearch">: ROS packages'),
    ('<include path="."/>', ':3: <include path=".">: {d} is a folder, not a tree file'),
    ('<include path="nope.xml"/>', ':3: <include path="nope.xml">: no such file {d}/nope.xml'),
    ('<include/>', ':3: <include>: needs a path="..." attribute'),
    ('<include path="empty.xml"/>', '{d}/empty.xml: the file is empty'),
])
def test_an_include_that_cannot_be_read_names_the_line(tmp_path, capsys, include, expected):
    (tmp_path / "empty.xml").write_text("\n")
    p = write(tmp_path, f'{include}\n<BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree>')
    assert expected.format(d=tmp_path) in refused(p, capsys)


def test_an_include_inside_a_tree_is_refused(tmp_path, capsys):
    p = write(tmp_path, '<BehaviorTree ID="M">\n<Sequence><include path="x.xml"/><AlwaysSuccess/></Sequence>'
                        '</BehaviorTree>')
    assert f"{p}:4: <include> goes at the top of the file, directly inside <root>" in refused(p, capsys)


@pytest.mark.parametrize("body", ["", "<TreeNodesModel/>"])
def test_a_file_with_no_tree_says_so(tmp_path, capsys, body):
    p = write(tmp_path, body, main="")
    assert refused(p, capsys) == f'nestsearch: error: {p}: no <BehaviorTree ID="..."> in the file'


def test_an_unknown_node_gets_the_nearest_name(tmp_path, capsys):
    p = write(tmp_path, '<BehaviorTree ID="M"><sequence><GpsFixDu state="{state}"/></sequence></BehaviorTree>')
    assert "<sequence>: unknown node (did you mean Sequence?); known nodes: " in refused(p, capsys)
    p.write_text(p.read_text().replace("sequence", "Sequence"))
    assert "<GpsFixDu>: unknown node (did you mean GpsFixDue?)" in refused(p, capsys)


def test_a_mission_tree_reading_an_unwritten_key_is_refused_before_the_vehicle_link_opens(tmp_path, capsys):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{GUARD}</Sequence></BehaviorTree>', main="")
    log = tmp_path / "l.jsonl"
    rc = main(["run", "--tree", str(p), "--vehicle", "iver2+tcp://127.0.0.1:9", "--log", str(log)])
    err = capsys.readouterr().err
    assert rc == 2 and "reads the key state, which no node of the tree writes" in err and "Traceback" not in err
    assert "connect" not in err.lower() and not log.exists()


def test_bench_refuses_a_broken_tree_before_flying_it(tmp_path, capsys):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}<GpsFixDue state="{{stat}}" status="{{status}}"/>'
                        '</Sequence></BehaviorTree>')
    rc = main(["bench", "--strategies", str(p), "--missions", "1", "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "reads the key stat" in err and "did you mean {state}?" in err  # was: 'crashed 1', exit 0


def test_tree_check_warns_when_the_tree_can_never_succeed(tmp_path, capsys):
    from autonomy.tree import lint_tree

    text = (TREES / "nested_search.xml").read_text().replace('<include path="safety.xml"/>',
                                                            f'<include path="{TREES / "safety.xml"}"/>')
    top = '<Sequence name="Mission" memory="false">'
    p = tmp_path / "never.xml"
    p.write_text(text.replace(top, f"<ForceFailure>{top}", 1).replace("</Sequence>\n  </BehaviorTree>",
                                                                     "</Sequence></ForceFailure>\n  </BehaviorTree>", 1))
    assert main(["tree", "check", str(p)]) == 0
    assert "warning: the tree can never succeed" in capsys.readouterr().err
    assert not any("never succeed" in w for w in lint_tree(load_tree(TREES / "nested_search.xml")))


def test_two_nodes_of_one_name_are_named_with_their_lines(tmp_path, capsys):
    p = write(tmp_path, '<BehaviorTree ID="M"><Fallback>\n<Sequence name="Guard"><AlwaysSuccess/></Sequence>\n'
                        '<Sequence name="Guard"><AlwaysFailure/></Sequence></Fallback></BehaviorTree>')
    line = refused(p, capsys)
    assert f"two nodes would share the name 'Guard' ({p}:4, {p}:5)" in line and "give one of them" in line


def test_a_file_two_includes_both_include_is_read_once(tmp_path, capsys):
    (tmp_path / "safety.xml").write_text((TREES / "safety.xml").read_text())
    for sub in ("B", "C"):
        (tmp_path / f"{sub.lower()}.xml").write_text(
            f'<root BTCPP_format="4"><include path="safety.xml"/><BehaviorTree ID="{sub}">'
            '<SubTree ID="Safety" _autoremap="true"/></BehaviorTree></root>')
    p = write(tmp_path, f'<include path="b.xml"/><include path="c.xml"/><BehaviorTree ID="M"><Sequence>{UPDATE}'
                        '<SubTree ID="B" _autoremap="true"/><SubTree ID="C" _autoremap="true"/></Sequence>'
                        '</BehaviorTree>', name="a.xml")
    assert main(["tree", "check", str(p)]) == 0  # was: "defines BehaviorTree 'Safety' again"
    capsys.readouterr()
    (tmp_path / "c.xml").write_text('<root BTCPP_format="4"><BehaviorTree ID="Safety"><AlwaysSuccess/>'
                                    '</BehaviorTree><BehaviorTree ID="C"><AlwaysSuccess/></BehaviorTree></root>')
    assert "defines BehaviorTree 'Safety' again" in refused(p, capsys)  # another file's tree of that ID


def test_a_timeout_fails_at_its_deadline_without_ticking_its_child_again(tmp_path):
    """BT.CPP's timer halts the child between ticks: a child that would succeed on the tick the
    deadline passes does not get the chance."""
    from autonomy.config import load_mission
    from autonomy.mission import new_status

    done_at_3 = (f'<ReactiveFallback><MissionTimePassed state="{{state}}" seconds="3"/>{FOREVER}</ReactiveFallback>')
    bb = py_trees.blackboard.Client(name="test-status")
    bb.register_key(key="/status", access=py_trees.common.Access.WRITE)
    bb.set("/status", new_status(load_mission(TREES / "chesapeake_2019.toml")))
    for msec, expected in (("3000", ["RUNNING", "RUNNING", "FAILURE"]), ("4000", ["RUNNING", "RUNNING", "SUCCESS"])):
        p = write(tmp_path, f'<BehaviorTree ID="M"><ReactiveSequence>{UPDATE}<Timeout msec="{msec}">{done_at_3}'
                            '</Timeout></ReactiveSequence></BehaviorTree>')
        assert ticks_at(p, [0, 1.5, 3]) == expected


@pytest.mark.parametrize("body", ['<Localized search="{search}">hello</Localized>',
                                  '<Localized search="{search}"/> depth="3"'])
def test_stray_text_in_a_tree_is_refused_not_ignored(tmp_path, capsys, body):
    p = write(tmp_path, f'<BehaviorTree ID="M"><Sequence>{UPDATE}\n{body}</Sequence></BehaviorTree>')
    line = refused(p, capsys)
    assert f"{p}:" in line and "stray text" in line and "attributes" in line, line
