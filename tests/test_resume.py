"""Crash recovery through the command line: torn logs, two crashes, samples kept, paths, refusals."""

import json
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from autonomy.cli import main
from autonomy.missionlog import cut_torn_tail, read_log

ROOT = Path(__file__).resolve().parent.parent


def tear(lines: list[str], keep: int, path: Path) -> None:
    """A log as a crash leaves it: ``keep`` whole lines, then half of the next one."""
    path.write_text("".join(line + "\n" for line in lines[:keep]) + lines[keep][: len(lines[keep]) // 2])


@pytest.fixture(scope="module")
def full_log(tmp_path_factory):
    """The default mission flown to its end from the repository folder, the mission path typed
    relative to it; returns the log's lines."""
    import os

    folder = tmp_path_factory.mktemp("full")
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        assert main(["run", "trees/chesapeake_2019.toml", "--log", str(folder / "full.jsonl"), "--quiet"]) == 0
    finally:
        os.chdir(here)
    return (folder / "full.jsonl").read_text().splitlines()


def test_the_log_stores_the_mission_and_tree_absolute(full_log):
    header = json.loads(full_log[0])
    assert Path(header["mission"]).is_absolute() and Path(header["mission"]) == ROOT / "trees" / "chesapeake_2019.toml"
    assert Path(header["tree"]).is_absolute()


def test_a_torn_log_survives_two_crashes_and_keeps_every_sample(full_log, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # another folder than the one the mission was typed in
    log, nc, out = tmp_path / "torn.jsonl", tmp_path / "new" / "s.nc", tmp_path / "s.json"
    tear(full_log, 3001, log)
    first = read_log(log)
    assert main(["run", "--resume", str(log), "--samples", str(nc), "--summary", str(out), "--quiet"]) == 0
    lines = log.read_text().splitlines()
    records = [json.loads(line) for line in lines]  # the torn half line was cut, not glued to
    assert records[3001]["type"] == "resume" and records[-1]["type"] == "end"
    s = json.loads(out.read_text())
    assert s["outcome"] == "localized"
    assert s["ticks_this_run"] == s["ticks"] - first.ticks > 0
    # the replay rebuilds where the time went before the crash too: all of the mission is counted
    assert sum(s["time_by_survey_s"].values()) == pytest.approx(s["sim_time_s"], abs=1.5)
    with netCDF4.Dataset(nc) as d:
        t = np.asarray(d["time"][:])
    assert len(t) == s["ticks"] and t[0] == pytest.approx(1.0) and np.all(np.diff(t) > 0)
    # the second crash, in the resumed part; the log still resumes and ends
    tear(lines, 3001 + 500, log)
    assert main(["run", "--resume", str(log), "--quiet"]) == 0
    assert read_log(log).ended == "localized"
    assert sum(1 for line in log.read_text().splitlines() if json.loads(line)["type"] == "resume") == 2


def test_resume_refuses_another_mission_naming_both(full_log, tmp_path, capsys):
    log = tmp_path / "torn.jsonl"
    tear(full_log, 200, log)
    before = log.read_bytes()
    other = ROOT / "trees" / "tilted_2019.toml"
    assert main(["run", str(other), "--resume", str(log)]) == 2
    err = capsys.readouterr().err
    assert "chesapeake_2019.toml" in err and "tilted_2019.toml" in err
    assert main(["run", "--resume", str(log), "--tree", str(ROOT / "trees" / "lawnmower.xml")]) == 2
    assert "lawnmower.xml" in capsys.readouterr().err
    assert main(["run", "--resume", str(log), "--seed", "7"]) == 2
    assert "seed 2019" in capsys.readouterr().err
    assert main(["run", "--resume", str(log), "--log", str(tmp_path / "other.jsonl")]) == 2
    assert "appends to its own log" in capsys.readouterr().err and not (tmp_path / "other.jsonl").exists()
    assert log.read_bytes() == before  # refusals leave the log alone, torn tail and all


def test_resume_refuses_a_mission_tree_or_plume_edited_since_the_log_began(tmp_path, capsys):
    """The logged readings replay through the inputs they were flown with; edited ones would
    rebuild another search silently, so each is refused by name and the log left as it was."""
    import shutil

    for name in ("nested_search.xml", "safety.xml", "chesapeake_world.toml"):
        shutil.copy(ROOT / "trees" / name, tmp_path / name)
    mission = tmp_path / "m.toml"
    text = (ROOT / "trees" / "chesapeake_2019.toml").read_text().replace("timeout_s = 12600", "timeout_s = 1500")
    mission.write_text(text)
    tree = tmp_path / "nested_search.xml"
    log = tmp_path / "m.jsonl"
    assert main(["run", str(mission), "--tree", str(tree), "--log", str(log), "--quiet"]) == 0
    assert set(json.loads(log.read_text().splitlines()[0])["inputs"]) == {"mission", "tree", "plume"}
    tear(log.read_text().splitlines(), 600, log)
    before = log.read_bytes()
    for path, edit, named in [(mission, ("spacing0 = 150.0", "spacing0 = 100.0"), f"the mission file {mission}"),
                              (tmp_path / "safety.xml", ("</root>", "<!-- edited -->\n</root>"), "the tree (or a file it includes)"),
                              (tmp_path / "chesapeake_world.toml", ("[", "# edited\n["),
                               f"the plume file {tmp_path / 'chesapeake_world.toml'}")]:
        original = path.read_text()
        path.write_text(original.replace(*edit, 1))
        assert main(["run", "--resume", str(log), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"--resume {log}: {named} changed since the log was started" in err, err
        assert log.read_bytes() == before
        path.write_text(original)
    assert main(["run", "--resume", str(log), "--quiet"]) == 0   # restored: it resumes


def test_cut_torn_tail_keeps_a_whole_last_record(tmp_path):
    p = tmp_path / "l.jsonl"
    p.write_text('{"type":"start"}\n{"type":"tick"}')
    assert cut_torn_tail(p) == 0 and p.read_text() == '{"type":"start"}\n{"type":"tick"}\n'
    p.write_text('{"type":"start"}\n{"type":"ti')
    assert cut_torn_tail(p) == len('{"type":"ti') and p.read_text() == '{"type":"start"}\n'


@pytest.mark.parametrize("line, message", [
    ('{"type":"tick"}', "a tick needs a time t"),
    ('{"type":"tick","t":1,"s":{"x":1}}', "lacks finite numbers for time_s"),
    ('{"type":"tick","t":1,"s":{"time_s":1,"x":NaN,"y":2,"depth":0,"heading":0,"speed":0}}', "for x"),
    ('{"type":"tick","t":1,"s":{"time_s":1,"x":1,"y":2,"depth":0,"heading":0,"speed":0},"o":[1,2]}', "observation o"),
    ('{"type":"event","t":1}', "an event needs"),
    ('{"type":"warp"}', "unknown mission-log line type"),
    ('[1, 2]', "a JSON object expected"),
])
def test_a_bad_log_line_is_named(tmp_path, line, message):
    p = tmp_path / "bad.jsonl"
    p.write_text('{"type":"start","mission":"m.toml","seed":1,"t":0}\n' + line + "\n" + '{"type":"end"}\n')
    from autonomy.errors import UserError

    with pytest.raises(UserError, match=f"bad.jsonl:2: .*{message}"):
        read_log(p)


def test_resume_of_a_folder_is_one_message(capsys):
    assert main(["run", "--resume", "."]) == 2
    assert "is a folder" in capsys.readouterr().err
