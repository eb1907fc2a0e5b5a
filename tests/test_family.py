"""World families: drawing worlds within the family's ranges, the same for the same seed; the
bench over a family (rows naming their world and parameters); failure classes; the ETA."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autonomy import benchmark
from autonomy.benchmark import Progress, bench, failure_class
from autonomy.config import load_mission
from autonomy.errors import UserError
from sim.family import draw_worlds, load_family

ROOT = Path(__file__).resolve().parent.parent
FAMILY = ROOT / "trees" / "world_family.toml"


@pytest.fixture(scope="module")
def family():
    return load_family(FAMILY)


@pytest.fixture(scope="module")
def region(family):
    return load_mission(family.mission_path).region


def test_draws_stay_inside_the_familys_ranges(family, region):
    draws = draw_worlds(family, region, 60, 5)
    assert len({d.name for d in draws}) == 60 and len({d.params.cache_key(d.params.seed) for d in draws}) == 60
    for d in draws:
        p, w = d.drawn, d.params
        assert 375 <= d.vent[0] <= 1125 and 375 <= d.vent[1] <= 1125          # the region's middle half
        assert 300 <= math.dist(d.start, d.vent) <= 1000 and region.distance_inside(*d.start) >= 50
        assert math.hypot(*w.mean_m_s) <= 0.05 + 1e-9 and w.tidal_amplitude_m_s <= 0.1 and w.meander_m_s <= 0.1
        assert 1.5 <= 6.0 - w.rise_height_m <= 5.2                              # layer depth below the surface
        assert math.hypot(*w.tilt_m_per_km) * 8 <= 3.0 + 1e-9                    # mission m per km
        assert 0 <= len(d.decoys) <= 2 and all(0.3 <= s <= 0.9 for _, _, s in d.decoys)
        assert w.primary.x_m == 0 and w.primary.y_m == 0 and w.primary.strength == 1.0
        assert len(w.sources) == len(d.sources) + len(d.decoys)
        assert p["vent"] == [round(d.vent[0], 1), round(d.vent[1], 1)]
    # the ranges are actually spanned, not one corner of them
    bearings = [d.drawn["start_bearing_deg"] for d in draws]
    assert min(bearings) < 60 and max(bearings) > 300
    assert any(len(d.decoys) == 2 for d in draws) and any(not d.decoys for d in draws)
    assert 0 < sum(len(d.sources) == 2 for d in draws) < 30
    depths = [d.drawn["layer_depth_m"] for d in draws]
    assert min(depths) < 2.0 and max(depths) > 4.7
    # a decoy between the start and the vent: nearer both than they are to each other
    assert any(math.dist(q[:2], d.start) < math.dist(d.start, d.vent) and math.dist(q[:2], d.vent) < math.dist(d.start, d.vent)
               for d in draws for q in d.decoys)


def test_same_seed_same_worlds_other_seed_other_worlds(family, region):
    a, b = draw_worlds(family, region, 5, 9), draw_worlds(family, region, 5, 9)
    assert [d.drawn for d in a] == [d.drawn for d in b] and [d.params for d in a] == [d.params for d in b]
    c = draw_worlds(family, region, 5, 10)
    assert [d.drawn["vent"] for d in a] != [d.drawn["vent"] for d in c]


@pytest.mark.parametrize("text, match", [
    ('[start]\ndistance_m = [900, 300]\n', r"\[start\] distance_m = \[900, 300\]: low is above high"),
    ('[decoys]\ncount = [0, 1.5]\n', r"\[decoys\] count"),
    ('[plume_layer]\ndepth_m = [1.5, 7.0]\n', r"\[plume_layer\] depth_m .* above the bed"),
    ('[vent]\ncentral = 0.5\n', r"\[vent\] unknown key\(s\) central"),
    ('[second_source]\nstrength = [0.5, 1.2]\n', r"\[second_source\] strength = \[0.5, 1.2\]: expected fractions below 1"),
])
def test_family_mistakes_name_the_file_and_key(tmp_path, text, match):
    head = 'mission = "{m}"\nworld = "{w}"\n'.format(m=ROOT / "trees" / "chesapeake_2019.toml",
                                                    w=ROOT / "trees" / "family_world.toml")
    path = tmp_path / "fam.toml"
    path.write_text(head + text)
    with pytest.raises(UserError, match="fam.toml: " + match):
        load_family(path)


def test_bench_over_a_family_names_each_world_and_its_draw(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    res = bench(None, ["oracle"], 1, 4, None, None, None, None, workers=1, quiet=True,
                family_path=str(FAMILY), worlds=2)
    rows = res["missions"]
    assert [r["world"] for r in rows] == ["chesapeake-family-s4-000", "chesapeake-family-s4-001"]
    draws = draw_worlds(load_family(FAMILY), load_mission(ROOT / "trees" / "chesapeake_2019.toml").region, 2, 4)
    for r, d in zip(rows, draws):
        assert r["params"] == d.drawn and r["seed"] == d.vehicle_seed
        assert r["outcome"] == "localized" and r["failure_class"] in benchmark.FAILURE_CLASSES
        tx, ty = r["field_top"]                                           # where the plume tops out
        assert 0 <= tx <= 1500 and 0 <= ty <= 1500 and r["field_top_offset_m"] >= 0
        assert r["source_at_top"] == (r["field_top_offset_m"] <= res["success_radius_m"])
    assert res["worlds"] == 2 and res["family"] == str(FAMILY)
    assert sum(res["failure_classes"]["oracle"].values()) == 2
    assert sum(g["worlds"] for g in res["success_by_parameter"]["radius_m"]) == 2   # split by each drawn value
    assert len(list((tmp_path / "cache" / "nestsearch").glob("chesapeake-family-s4-00*.nc"))) == 2
    assert len(list((tmp_path / "cache" / "nestsearch").glob("chesapeake-family-s4-00*.top-*.json"))) == 2
    with pytest.raises(UserError, match="--family and --mission"):
        bench(str(ROOT / "trees" / "chesapeake_2019.toml"), ["oracle"], 1, 4, None, None, None, None, 1,
              family_path=str(FAMILY), worlds=1, quiet=True)


def _summary(**kw) -> dict:
    s = {"outcome": "localized", "decisions": [{"t": 10.0, "kind": "detection", "text": ""}],
         "candidates": [{"x": 500.0, "y": 500.0}], "refined": 2, "final_block": {"x0": 425.0, "y0": 425.0, "side": 150.0},
         "true_source_scores": [{"x": 800.0, "y": 900.0, "error_m": 500.0, "contained": False}],
         "refined_bins": [{"x": 500.0, "y": 500.0, "spacing": 150.0, "unsampled_neighbours": 0}]}
    s.update(kw)
    return s


@pytest.mark.parametrize("kw, decoys, expected", [
    ({"decisions": [], "outcome": "timeout"}, [], "timeout before detection"),
    ({"decisions": [], "outcome": "exhausted"}, [], "never detected"),
    ({"decisions": []}, [], "plume patch localized"),          # a lawnmower localizes without a detection
    ({"outcome": "timeout"}, [], "timeout with candidate"),
    ({"outcome": "timeout", "refined": 0}, [], "timeout before a candidate"),
    ({}, [(520.0, 480.0)], "decoy localized"),
    ({"true_source_scores": [{"x": 600, "y": 560, "error_m": 110.0, "contained": False}]}, [], "vent outside final block"),
    ({"true_source_scores": [{"x": 540, "y": 540, "error_m": 60.0, "contained": True}]}, [], "off the vent in the final block"),
    ({"refined_bins": [{"x": 500.0, "y": 500.0, "spacing": 150.0, "unsampled_neighbours": 3}]}, [], "edge maximum"),
    ({"refined_bins": [{"x": 1100.0, "y": 500.0, "spacing": 150.0, "unsampled_neighbours": 3}]}, [], "plume patch localized"),
    ({}, [], "plume patch localized"),
])
def test_failure_classes_read_the_summary(kw, decoys, expected):
    assert failure_class(_summary(**kw), False, 50.0, decoys) == expected


def test_eta_weights_each_waiting_mission_by_its_strategys_cost(monkeypatch):
    clock = iter([0.0, 10.0, 10.0, 10.0])
    monkeypatch.setattr(benchmark.time, "perf_counter", lambda: next(clock))
    p = Progress(["nested", "lawnmower", "nested", "lawnmower"])
    p.waiting["nested"] -= 1
    p.walls["nested"] = [10.0]                   # one nested mission took 10 s of the 10 s elapsed
    # left: a nested (10 s) and two lawnmowers (4 x 10 s each, before one has finished)
    assert p.eta() == pytest.approx(10.0 * (10.0 + 2 * 40.0) / 10.0)
    p.waiting["lawnmower"] -= 1
    p.walls["lawnmower"] = [70.0]                # measured: the lawnmower's own mean replaces the prior
    assert p.cost("lawnmower") == 70.0
    assert p.eta() == pytest.approx(10.0 * (10.0 + 70.0) / (10.0 + 70.0))


def test_cli_refuses_a_bad_family_file_with_status_2(tmp_path, capsys):
    from autonomy.cli import main

    bad = tmp_path / "fam.toml"
    bad.write_text('mission = "nowhere.toml"\nworld = "w.toml"\n')
    assert main(["bench", "--family", str(bad), "--worlds", "1", "--strategies", "oracle"]) == 2
    assert "fam.toml: mission = 'nowhere.toml'" in capsys.readouterr().err


def test_a_family_on_a_dask_cluster_gives_the_same_rows_as_locally(tmp_path, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        remote = bench(None, ["oracle"], 1, 6, None, None, None, cluster.scheduler_address, None, quiet=True,
                       family_path=str(FAMILY), worlds=1)
    finally:
        cluster.close()
    local = bench(None, ["oracle"], 1, 6, None, None, None, None, 1, quiet=True, family_path=str(FAMILY), worlds=1)

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(remote["missions"]) == strip(local["missions"]) and remote["missions"][0]["outcome"] != "crashed"


def test_the_time_mean_top_is_where_the_plume_is_strongest_on_average():
    from sim.plume import AnalyticPlume, Blob, time_mean_top

    # a steady patch at (400, 900), 3 m deep, and a pulsing one at (1000, 300) whose peak is higher
    # at some instants but lower on average
    field = AnalyticPlume([Blob(400.0, 900.0, 3.0, 50.0, 80.0, 1.0),
                           Blob(1000.0, 300.0, 3.0, 45.0, 80.0, 1.0, period_s=12600.0, pulse=0.9)])
    x, y, z, v = time_mean_top(field, (0.0, 0.0, 1500.0, 1500.0), (0.7, 5.6), 12600.0)
    assert math.hypot(x - 400.0, y - 900.0) <= 12.5 and abs(z - 3.0) <= 0.4 and v == pytest.approx(50.0, rel=0.05)


def test_success_is_split_by_whether_a_source_lies_at_the_plume_top():
    rows = [{"strategy": "robust", "success": s, "source_at_top": at, "outcome": "localized"}
            for s, at in ((True, True), (False, True), (True, True), (True, False), (False, False))]
    fig = benchmark.aggregate(rows, ["robust"])["strategies"]["robust"]
    assert fig["worlds_source_at_top"] == 3
    assert fig["success_rate_source_at_top"] == pytest.approx(2 / 3, abs=1e-4)
    assert fig["success_rate_top_elsewhere"] == pytest.approx(0.5)
    plain = benchmark.aggregate([{k: v for k, v in r.items() if k != "source_at_top"} for r in rows], ["robust"])
    assert "worlds_source_at_top" not in plain["strategies"]["robust"]      # one world, not a family


def test_success_is_split_into_thirds_of_each_drawn_parameter():
    rows = []
    for i in range(9):                        # radius 10..90 m; robust succeeds in the compact third only
        params = {"radius_m": 10.0 * (i + 1), "decoys": [{"x": 0, "y": 0, "strength": 0.5}] * (i % 2),
                  "start_bearing_deg": 350.0, "mean_current_toward_deg": 10.0 + 20 * i}
        rows += [{"strategy": "robust", "index": i, "params": params, "success": i < 3},
                 {"strategy": "nested", "index": i, "params": params, "success": i % 2 == 0}]
    split = benchmark.success_by_parameter(rows, ["robust", "nested"])
    radius = split["radius_m"]
    assert [g["worlds"] for g in radius] == [3, 3, 3]
    assert [g["success_rate"]["robust"] for g in radius] == [1.0, 0.0, 0.0]
    assert radius[0]["range"] == [10.0, pytest.approx(36.67, abs=0.01)] and radius[-1]["range"][1] == 90.0
    decoys = split["decoys"]                  # a count: split by value, not into thirds
    assert [(g["range"], g["worlds"]) for g in decoys] == [([0.0, 0.0], 5), ([1.0, 1.0], 4)]
    assert decoys[0]["success_rate"]["nested"] == 1.0 and decoys[1]["success_rate"]["nested"] == 0.0
    trail = sorted(v for w in range(9) if (v := benchmark._split_value(rows[2 * w]["params"], "start_off_trail_deg")) is not None)
    assert trail[0] == pytest.approx(20.0) and trail[-1] == pytest.approx(180.0)   # 350 vs 10 deg: 20, not 340
    table = benchmark.format_by_parameter({"strategies": {"robust": {}, "nested": {}}, "success_by_parameter": split})
    assert "| radius_m | 10 - 36.7 | 3 | 100% | 67% |" in table
    assert benchmark.success_by_parameter([{k: v for k, v in r.items() if k != "params"} for r in rows],
                                          ["robust"]) == {}    # one world's variations: nothing to split
