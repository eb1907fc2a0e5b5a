"""``nestsearch compare``: strategies paired mission for mission from bench JSON files."""

import json
from pathlib import Path

import pytest

from autonomy.benchmark import bench
from autonomy.cli import main
from autonomy.compare import compare, compare_files, load_run, merge_runs, sign_test_p


def _world_row(strategy: str, world: int, success: bool, error_m: float = 10.0, seed: int = 7, **more) -> dict:
    return {"world": f"fam-s1-{world:03d}", "world_key": f"k{world}", "seed": seed + world, "strategy": strategy,
            "success": success, "failure_class": "success" if success else "decoy localized", "error_m": error_m,
            "distance_m": 1000.0 * (world + 1), "sim_time_s": 3600.0, "timed_out": False, **more}


def _write(path, rows, **top) -> str:
    path.write_text(json.dumps({"missions": rows, **top}))
    return str(path)


def test_outcomes_pair_by_world_not_by_row_order(tmp_path):
    base = [_world_row("a", w, s) for w, s in enumerate([True, True, False, False, True])]
    other = [_world_row("b", w, s) for w, s in reversed(list(enumerate([True, False, True, True, True])))]
    a = _write(tmp_path / "a.json", base)
    b = _write(tmp_path / "b.json", other)
    pair = compare_files([a, b], None, None, None, list_changed=True)["pairs"][0]
    assert pair["strategy"] == "b" and pair["missions"] == 5
    assert pair["successes"] == {"a": 3, "b": 4}
    assert (pair["gained"], pair["lost"]) == (2, 1)
    assert sorted((c["mission"], c["gained"]) for c in pair["changed"]) == [
        ("fam-s1-001", False), ("fam-s1-002", True), ("fam-s1-003", True)]


def test_a_world_drawn_again_with_other_vehicle_noise_is_another_mission(tmp_path):
    a = _write(tmp_path / "a.json", [_world_row("a", 0, True)])
    b = _write(tmp_path / "b.json", [_world_row("b", 0, False, seed=99)])
    pair = compare_files([a, b], None, None, None, False)["pairs"][0]
    assert pair["missions"] == 0 and pair["unpaired"] == {"a": 1, "b": 1}


def test_one_strategy_over_disjoint_files_merges_and_over_the_same_missions_splits(tmp_path):
    seed1 = _write(tmp_path / "s1.json", [_world_row("robust", 0, True), _world_row("x", 0, False)])
    seed3 = _write(tmp_path / "s3.json", [_world_row("robust", 1, False), _world_row("x", 1, True)])
    merged = merge_runs([load_run(tmp_path / "s1.json"), load_run(tmp_path / "s3.json")])
    assert sorted(merged) == ["robust", "x"] and len(merged["robust"]) == 2
    pair = compare_files([seed1, seed3], "robust", ["x"], None, False)["pairs"][0]
    assert pair["missions"] == 2 and (pair["gained"], pair["lost"]) == (1, 1)

    before = _write(tmp_path / "before.json", [_world_row("robust", w, w < 2) for w in range(4)])
    after = _write(tmp_path / "after.json", [_world_row("robust", w, w > 0) for w in range(4)])
    result = compare_files([before, after], None, None, None, False)
    assert result["base"] == "robust@before"
    pair = result["pairs"][0]
    assert pair["strategy"] == "robust@after" and (pair["gained"], pair["lost"]) == (2, 1)

    # two seeds flown before an edit and again after it: two groups of two files each
    files = [_write(tmp_path / f"{when}{seed}.json", [_world_row("robust", w + 10 * seed, (w + seed + (when == "new")) % 2 == 0)
                                                       for w in range(3)])
             for when in ("old", "new") for seed in (1, 2)]
    merged = merge_runs([load_run(Path(f)) for f in files])
    assert sorted(merged) == ["robust@new1", "robust@old1"] and len(merged["robust@old1"]) == 6
    pair = compare_files(files, None, None, None, False)["pairs"][0]
    assert pair["missions"] == 6 and pair["gained"] + pair["lost"] == 6


def test_variations_of_one_world_pair_by_what_fixes_them(tmp_path):
    def row(strategy, index, success, start_x=100.0):
        return {"index": index, "seed": 50 + index, "shift_x": 0.0, "shift_y": 0.0, "start_x": start_x,
                "start_y": 0.0, "time_offset_s": 0, "decoy": False, "strategy": strategy, "success": success}

    a = _write(tmp_path / "a.json", [row("nested", 0, True), row("nested", 1, True)], mission="trees/m.toml")
    b = _write(tmp_path / "b.json", [row("robust", 0, False), row("robust", 1, True, start_x=5.0)],
               mission="/elsewhere/trees/m.toml")
    pair = compare_files([a, b], None, None, None, False)["pairs"][0]
    assert pair["missions"] == 1 and pair["lost"] == 1   # variation 1 started elsewhere: not the same mission
    c = _write(tmp_path / "c.json", [row("robust", 0, False)], mission="trees/other.toml")
    assert compare_files([a, c], None, None, None, False)["pairs"][0]["missions"] == 0


def test_sign_test_is_exact_and_two_sided():
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(6, 0) == pytest.approx(2 * 0.5 ** 6)
    assert sign_test_p(0, 6) == sign_test_p(6, 0)
    assert sign_test_p(17, 14) == pytest.approx(sign_test_p(14, 17)) and sign_test_p(17, 14) > 0.5
    assert sign_test_p(45, 20) < 0.01


def test_medians_and_timeouts_are_over_the_paired_missions_only():
    merged = {"a": {("w", i): _world_row("a", i, True, error_m=float(i)) for i in range(5)},
              "b": {("w", i): _world_row("b", i, True, error_m=10.0 * i, timed_out=i == 1) for i in (1, 2, 3)}}
    pair = compare(merged, "a", ["b"])["pairs"][0]
    assert pair["median"]["a"]["error_m"] == 2.0 and pair["median"]["b"]["error_m"] == 20.0
    assert pair["timeouts"] == {"a": 0, "b": 1} and pair["unpaired"] == {"a": 2, "b": 0}


def test_a_real_bench_file_compares_with_its_own_successes(tmp_path, capsys):
    js = tmp_path / "run.json"
    res = bench(None, ["oracle", "nested"], 2, 11, str(js), None, None, None, workers=1, quiet=True)
    assert main(["compare", str(js), "--base", "oracle", "--list", "--json", str(tmp_path / "cmp.json")]) == 0
    out = capsys.readouterr().out
    assert "nested against oracle, paired on 2 missions" in out and "sign test" in out
    pair = json.loads((tmp_path / "cmp.json").read_text())["pairs"][0]
    for name in ("oracle", "nested"):
        assert pair["successes"][name] == sum(r["success"] for r in res["missions"] if r["strategy"] == name)


@pytest.mark.parametrize("content, args, message", [
    (None, [], "no such file"),
    ("{not json", [], ":1: not JSON"),
    (json.dumps({"strategies": {}}), [], "no 'missions' list"),
    (json.dumps({"missions": [{"strategy": "a"}]}), [], "missions[0]: expected a row"),
    (json.dumps({"missions": []}), [], "no missions in it"),
    (json.dumps({"missions": [_world_row("a", 0, True)]}), [], "nothing to compare it with"),
    (json.dumps({"missions": [_world_row("a", 0, True), _world_row("a", 0, False)]}), [], "flew mission fam-s1-000 twice"),
    (json.dumps({"missions": [_world_row("a", 0, True), _world_row("b", 0, True)]}), ["--base", "c"],
     "no strategy 'c' in the files; they hold: a, b"),
    (json.dumps({"missions": [_world_row("a", 0, True), _world_row("b", 0, True)]}), ["--against", ","],
     "--against: name at least one strategy"),
])
def test_bad_input_is_one_clear_error_with_status_2(tmp_path, capsys, content, args, message):
    path = tmp_path / "run.json"
    if content is not None:
        path.write_text(content)
    assert main(["compare", str(path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_the_same_file_twice_is_refused(tmp_path, capsys):
    path = _write(tmp_path / "run.json", [_world_row("a", 0, True), _world_row("b", 0, True)])
    assert main(["compare", path, str(tmp_path / "." / "run.json")]) == 2
    assert "named twice" in capsys.readouterr().err
