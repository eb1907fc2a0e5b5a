"""`nestsearch family`: a world of a family written as a mission file flies, with `run`, the very
mission the bench flew in that world."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pytest

from autonomy.benchmark import bench
from autonomy.cli import main
from autonomy.config import load_mission
from autonomy.mission import run_mission
from sim.family import draw_worlds, load_family

ROOT = Path(__file__).resolve().parent.parent
TREES = ROOT / "trees"


def _family_with_a_relative_tree(tmp_path: Path) -> Path:
    """The shipped family, its mission naming its tree by a path relative to the mission."""
    base = (TREES / "chesapeake_2019.toml").read_text()
    rel = os.path.relpath(TREES / "nested_search.xml", tmp_path)
    mission = tmp_path / "mission.toml"
    mission.write_text(base.replace("[mission]\n", f'[mission]\ntree = "{rel}"\n', 1))
    fam = (TREES / "world_family.toml").read_text()
    fam = fam.replace('mission = "chesapeake_2019.toml"', 'mission = "mission.toml"')
    fam = fam.replace('world = "family_world.toml"', f'world = "{TREES / "family_world.toml"}"')
    path = tmp_path / "fam.toml"
    path.write_text(fam)
    return path


def test_a_written_world_flies_as_the_bench_flew_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    fam = _family_with_a_relative_tree(tmp_path)
    res = bench(None, ["nested"], 1, 4, None, None, None, None, workers=1, quiet=True,
                family_path=str(fam), worlds=2)
    out = tmp_path / "written"
    monkeypatch.chdir(tmp_path / "cache")           # the written paths must not depend on where one runs
    assert main(["family", str(fam), "--seed", "4", "--worlds", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(out / f"chesapeake-family-s4-00{i}.toml") for i in (0, 1)]
    draws = draw_worlds(load_family(fam), load_mission(tmp_path / "mission.toml").region, 2, 4)
    for row, d, path in zip(res["missions"], draws, map(Path, printed)):
        doc = tomllib.loads(path.read_text())
        assert doc["mission"]["start"] == list(d.start) and doc["mission"]["seed"] == d.vehicle_seed
        assert doc["plume"]["sources"][0] == list(d.vent)     # the vent first, as the bench scores it
        assert Path(doc["mission"]["tree"]).is_absolute()
        monkeypatch.chdir(ROOT)
        m = load_mission(path)
        s = run_mission(m)                                  # the mission's own tree: the one the bench flew
        assert (s["error_m"], s["distance_m"], s["sim_time_s"]) == \
            (row["error_m"], row["distance_m"], row["sim_time_s"]), path.name


def test_only_the_worlds_asked_for_are_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    fam = TREES / "world_family.toml"
    monkeypatch.chdir(tmp_path)  # not the project: the hint's paths must still name real files
    assert main(["family", str(fam), "--seed", "4", "--worlds", "40", "--world", "7", "--out", str(tmp_path)]) == 0
    assert [p.name for p in tmp_path.glob("*.toml")] == ["chesapeake-family-s4-007.toml"]
    hint = capsys.readouterr().err.split("fly one: nestsearch run ", 1)[1].split()
    assert Path(hint[0]).is_file() and hint[1] == "--tree" and Path(hint[2]).is_file(), hint


@pytest.mark.parametrize("args, message", [
    (["--worlds", "40", "--world", "40"], "--world 40: expected a world index from 0 to 39"),
    (["--worlds", "3", "--world", "-1"], "--world -1: expected a world index from 0 to 2"),
])
def test_a_world_outside_the_draw_is_refused(tmp_path, capsys, args, message):
    assert main(["family", str(TREES / "world_family.toml"), *args, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.glob("*.toml"))


def test_an_out_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("x")
    assert main(["family", str(TREES / "world_family.toml"), "--worlds", "1", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err and f.read_text() == "x"
