"""The Monte Carlo benchmark and its baseline strategies."""

import json

import pytest

from autonomy import benchmark
from autonomy.benchmark import aggregate, bench, draw_variations, fly_one, strategy_tree, success_interval
from autonomy.config import load_mission
from autonomy.errors import UserError
from autonomy.mission import run_mission
from autonomy.search.baselines import ExhaustiveLawnmower, MothTracer
from autonomy.search.geometry import Region
from autonomy.search.plans import Observation
from sim.worlds import attach_world


def test_variations_are_fixed_by_the_seed_and_stay_inside_the_region():
    m = load_mission()
    attach_world(m)
    a = draw_variations(m, 12, seed=5)
    b = draw_variations(m, 12, seed=5)
    c = draw_variations(m, 12, seed=6)
    assert a == b and a != c
    src = m.true_source()
    for v in a:
        assert m.region.contains(*v.start)
        assert abs(v.shift[0]) <= 200 and abs(v.shift[1]) <= 200
        assert v.start[1] < src[1] + v.shift[1]  # the vehicle starts south of the source
    assert any(v.decoy for v in a) and not all(v.decoy for v in a)


def test_start_side_turns_only_the_start_and_any_spreads_it_round_the_source():
    import math

    m = load_mission()
    attach_world(m)
    src = m.true_source()

    def bearings(vs):  # deg from north, clockwise, of each start seen from its moved source
        return [math.degrees(math.atan2(v.start[0] - src[0] - v.shift[0], v.start[1] - src[1] - v.shift[1])) % 360
                for v in vs]

    south = draw_variations(m, 40, seed=3)
    assert south == draw_variations(m, 40, seed=3, start_side="south")
    north = draw_variations(m, 40, seed=3, start_side="north")
    east = draw_variations(m, 40, seed=3, start_side="east")
    anywhere = draw_variations(m, 40, seed=3, start_side="any")
    assert all(130 < b < 230 for b in bearings(south))
    assert all(b < 50 or b > 310 for b in bearings(north))
    assert all(40 < b < 140 for b in bearings(east))
    for vs in (north, east, anywhere):
        assert all(m.region.contains(*v.start) for v in vs)
        d = [math.dist(v.start, (src[0] + v.shift[0], src[1] + v.shift[1])) for v in vs]
        assert min(d) >= 350 - 1e-6 and max(d) <= math.hypot(250, 650) + 1e-6
    # the draws the start does not decide stay: the mission where the turned start fits keeps its source
    same = [a for a, b in zip(south, anywhere) if a.shift == b.shift]
    assert len(same) > 20 and all(a.decoy == b.decoy and a.time_offset_s == b.time_offset_s
                                  for a, b in zip(south, anywhere) if a.shift == b.shift)
    assert {int(b // 90) for b in bearings(anywhere)} == {0, 1, 2, 3}
    with pytest.raises(UserError, match="--start-side"):
        draw_variations(m, 2, seed=3, start_side="up-current")


def test_start_side_is_refused_with_a_family():
    with pytest.raises(UserError, match="--start-side"):
        bench(None, ["nested"], 1, 1, None, None, None, None, 1, family_path="trees/world_family.toml",
              worlds=1, start_side="north", quiet=True)


def test_oracle_flies_straight_to_the_source_then_one_final_survey():
    s = run_mission(load_mission(), tree_path=strategy_tree("oracle"))
    assert s["outcome"] == "localized" and s["final_survey_contains_vent"]
    kinds = [d["kind"] for d in s["decisions"]]
    assert kinds[:2] == ["strategy", "transit_done"] and kinds.count("survey_end") == 1
    nested = run_mission(load_mission())
    assert s["distance_m"] < nested["distance_m"] / 2


def test_exhaustive_lawnmower_covers_the_region_at_final_spacing():
    region = Region(((0, 0), (300, 0), (300, 200), (0, 200)))
    lm = ExhaustiveLawnmower(region, 25.0, 3.0, 1.3, (150.0, 0.0), margin_m=10.0)
    ys = sorted(a[1] for a, b, _ in lm.legs)
    assert ys == pytest.approx([12.5 + 25 * k for k in range(8)])
    assert all(min(a[0], b[0]) >= 10 - 1e-9 and max(a[0], b[0]) <= 290 + 1e-9 for a, b, _ in lm.legs)
    dirs = [b[0] - a[0] for a, b, _ in lm.legs]
    assert all(d1 * d2 < 0 for d1, d2 in zip(dirs, dirs[1:]))


def test_moth_surges_up_current_on_contact_and_declares_where_contact_keeps_ending():
    logs = []
    moth = MothTracer((0.0, 0.0), 3.0, 1.3, 10.0, None, 200.0, 500.0, lost_after_s=5.0,
                      declare_after=2, declare_radius_m=30.0)
    log = lambda *a: logs.append(a)
    current = (0.0, -0.3)  # flowing south: up-current is north
    moth.update(Observation(0.0, 0.0, 0.0, 3.0, 20.0, current), log)
    assert moth.phase == "surge"
    assert moth.target().b[1] > 50.0 and abs(moth.target().b[0]) < 1e-6
    for k in range(2):  # contact lost twice at the same place
        moth.update(Observation(10.0 + 20 * k, 0.0, 100.0, 3.0, 20.0, current), log)
        moth.update(Observation(16.0 + 20 * k, 0.0, 110.0, 3.0, 1.0, current), log)
    assert moth.done and moth.declared == pytest.approx((0.0, 100.0))
    assert logs[-1][0] == "moth_declare"


def test_a_crashing_mission_is_a_failed_row_and_the_rest_completes(monkeypatch):
    real = benchmark.varied_mission

    def sometimes(path, v, unlimited):
        if v.index == 1:
            raise RuntimeError("simulated crash")
        return real(path, v, unlimited)

    monkeypatch.setattr(benchmark, "varied_mission", sometimes)
    m = load_mission()
    attach_world(m)
    vs = draw_variations(m, 3, seed=2)
    rows = [fly_one(str(m.path), "oracle", str(strategy_tree("oracle")), v, 50.0) for v in vs]
    assert [r["outcome"] == "crashed" for r in rows] == [False, True, False]
    assert "simulated crash" in rows[1]["error"]
    agg = aggregate(rows, ["oracle"])["strategies"]["oracle"]
    assert agg["crashed"] == 1 and agg["missions"] == 3 and agg["success_rate"] == pytest.approx(2 / 3, abs=1e-3)


def test_the_success_interval_is_wilsons_and_stays_inside_0_and_1():
    # Wilson's interval worked by hand: 105 of 200, z = 1.96 -> centre 0.5245, half width 0.0686
    lo, hi = success_interval(105, 200)
    assert lo == pytest.approx(0.4559, abs=2e-4) and hi == pytest.approx(0.5930, abs=2e-4)
    assert success_interval(0, 10)[0] == 0.0 and success_interval(0, 10)[1] == pytest.approx(0.2775, abs=2e-4)
    assert success_interval(40, 40)[1] == 1.0 and success_interval(40, 40)[0] == pytest.approx(0.9124, abs=2e-4)
    assert success_interval(0, 0) is None
    agg = aggregate([{"strategy": "a", "success": s, "outcome": "localized"} for s in (True, True, False)], ["a"])
    assert agg["strategies"]["a"]["success_ci95"] == success_interval(2, 3)


def test_the_robust_trees_distance_is_put_against_the_papers():
    rows = [{"strategy": n, "success": True, "outcome": "localized", "distance_m": d}
            for n, d in (("nested", 10_000.0), ("nested", 12_000.0), ("robust", 13_000.0), ("robust", 20_000.0))]
    assert aggregate(rows, ["nested", "robust"])["ratios"]["robust/nested distance_m"] == pytest.approx(1.5)
    assert "robust/nested distance_m" not in aggregate(rows[:2], ["nested"])["ratios"]


def test_bench_writes_json_and_csv_with_the_documented_shape(tmp_path):
    js, cv = tmp_path / "b.json", tmp_path / "b.csv"
    res = bench(None, ["oracle", "nested"], 2, 11, str(js), str(cv), None, None, workers=2)
    data = json.loads(js.read_text())
    for name in ("oracle", "nested"):
        f = data["strategies"][name]
        for key in ("missions", "success_rate", "median_error_m", "median_distance_m", "median_sim_time_s",
                    "p90_error_m", "p90_distance_m", "p90_sim_time_s", "median_energy_wh", "timeouts"):
            assert key in f
        assert f["missions"] == 2
    assert len(data["missions"]) == 4
    assert "nested/oracle distance_m" in data["ratios"] and data["ratios"]["nested/oracle distance_m"] > 1
    assert cv.read_text().count("\n") == 5
    # the same seed gives the same table
    again = bench(None, ["oracle", "nested"], 2, 11, None, None, None, None, workers=1)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    assert strip(again["missions"]) == strip(res["missions"])


def test_the_same_missions_on_a_dask_cluster_give_the_same_rows():
    distributed = pytest.importorskip("dask.distributed")
    # two threads, as `dask worker` starts on this machine: the netCDF library under the plume is
    # not thread-safe, and with two missions at once in one worker every mission segfaulted
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        remote = bench(None, ["oracle"], 2, 4, None, None, None, cluster.scheduler_address, None)
        with pytest.raises(ValueError):  # the bench closed the client it opened: none is left behind
            distributed.default_client()
    finally:
        cluster.close()
    local = bench(None, ["oracle"], 2, 4, None, None, None, None, workers=1)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    assert strip(remote["missions"]) == strip(local["missions"])


def test_a_bench_stopped_by_ctrl_c_keeps_and_writes_the_missions_it_flew(tmp_path, monkeypatch, capsys):
    real, flown = benchmark.fly_one, []

    def until_the_third(*job):
        if len(flown) == 2:
            raise KeyboardInterrupt
        flown.append(job)
        return real(*job)

    monkeypatch.setattr(benchmark, "fly_one", until_the_third)
    out, csv_out = tmp_path / "b.json", tmp_path / "b.csv"
    with pytest.raises(KeyboardInterrupt):
        bench(None, ["oracle"], 5, 4, str(out), str(csv_out), None, None, workers=1, quiet=True)
    data = json.loads(out.read_text())
    assert len(data["missions"]) == 2 and data["stopped"] == "after 2 of 5 missions (KeyboardInterrupt)"
    assert data["strategies"]["oracle"]["missions"] == 2 and len(csv_out.read_text().splitlines()) == 3
    assert "bench stopped after 2 of 5 missions" in capsys.readouterr().err


@pytest.mark.parametrize("kwargs,expected", [
    ({"strategies": ["nested", "teleport"]}, "unknown strategy 'teleport'"),
    ({"strategies": ["safety"]}, "unknown strategy 'safety'"),  # a subtree to include, not a mission's tree
    ({"scheduler": "tcp://127.0.0.1:9"}, "cannot reach the Dask scheduler"),
    ({"mission_path": "/nonexistent/world.toml"}, "mission file not found"),
    ({"missions": 0}, "--missions must be at least 1"),
])
def test_bad_benchmark_input_fails_before_any_mission(kwargs, expected, monkeypatch):
    flown = []
    monkeypatch.setattr(benchmark, "fly_one", lambda *a: flown.append(a))
    args = dict(mission_path=None, strategies=["nested"], missions=2, seed=1, json_path=None, csv_path=None,
                plot_path=None, scheduler=None, workers=1)
    args.update(kwargs)
    with pytest.raises(UserError) as e:
        bench(**args)
    assert expected in str(e.value)
    assert not flown


def test_the_known_strategies_are_the_whole_trees_shipped():
    known = benchmark.known_strategies()
    assert {"nested", "robust", "oracle", "oracle_top", "ablation/robust_no_open_edges"} <= set(known)
    assert "safety" not in known and "nested_search" not in known
    assert all(strategy_tree(n).exists() for n in known)


def test_the_bench_says_where_each_strategys_time_goes():
    from autonomy.benchmark import format_time_by_survey

    def row(strategy, **by):
        return {"strategy": strategy, "success": True, "outcome": "localized", "time_by_survey_s": by}
    rows = [row("a", spiral=3600.0, nested=3600.0, **{"return": 0.0}), row("a", spiral=1800.0, final_survey=3600.0),
            row("b", spiral=720.0), {"strategy": "b", "success": False, "outcome": "crashed"}]
    figs = aggregate(rows, ["a", "b"])["strategies"]
    # a mean over the missions that flew, a kind a mission never flew counting as 0 h in it
    assert figs["a"]["mean_time_by_survey_h"] == {"spiral": 0.75, "nested": 0.5, "final_survey": 0.5, "return": 0.0}
    assert figs["b"]["mean_time_by_survey_h"] == {"spiral": 0.2}
    table = format_time_by_survey({"strategies": figs}).splitlines()
    assert table[0] == "| mean h per mission | a | b |"
    assert [ln.split(" | ")[0] for ln in table[2:]] == ["| spiral", "| nested", "| final survey", "| return", "| total"]
    assert table[2] == "| spiral | 0.75 (43%) | 0.20 (100%) |" and table[-1] == "| total | 1.75 | 0.20 |"


def test_a_continuous_parameter_over_four_worlds_is_split_in_thirds_and_a_count_by_value():
    from autonomy.benchmark import success_by_parameter

    rows = [{"strategy": "robust", "index": i, "success": i % 2 == 0,
             "params": {"radius_m": r, "decoys": [{}] * (i % 2)}} for i, r in enumerate((27.2, 41.0, 63.5, 90.1))]
    split = success_by_parameter(rows, ["robust"])
    assert len(split["radius_m"]) == 3 and sum(g["worlds"] for g in split["radius_m"]) == 4
    assert [g["range"] for g in split["decoys"]] == [[0.0, 0.0], [1.0, 1.0]]
