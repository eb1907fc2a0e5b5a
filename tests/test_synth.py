"""The synthetic plume generator: FVCOM-format output, caching, determinism, the CLI, and the
Chesapeake world's properties the nested search relies on."""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np
import pytest

from autonomy.errors import UserError
from sim.fvcom import read_fvcom
from sim.plume_model import load_world
from sim.synth import cli_main, ensure_world_file, synthetic_plume

ROOT = Path(__file__).resolve().parent.parent
TINY = """
name = "tiny"
seed = 7
start_date = "2021-03-01T00:00:00"
[domain]
width_m = 4000.0
height_m = 3000.0
depth_m = 100.0
layers = 6
[mesh]
near_m = 250.0
far_m = 600.0
near_radius_m = 600.0
growth_m = 1000.0
[[sources]]
x_m = 0.0
y_m = 0.0
strength = 1.0
[plume_layer]
rise_height_m = 40.0
thickness_m = 30.0
[currents]
mean_m_s = [0.02, -0.03]
[time]
spin_up_s = 10800.0
duration_s = 7200.0
output_interval_s = 3600.0
release_interval_s = 300.0
[placement]
time_outside = "clamp"
"""


@pytest.fixture
def tiny_world(tmp_path: Path) -> Path:
    path = tmp_path / "tiny_world.toml"
    path.write_text(TINY)
    return path


def test_generated_file_is_fvcom_and_the_reader_opens_it(tiny_world, tmp_path):
    path, cached = ensure_world_file(load_world(tiny_world), 7, tmp_path / "cache")
    assert not cached
    with netCDF4.Dataset(path) as ds:
        assert {"node", "nele", "siglay", "siglev", "three", "time"} <= set(ds.dimensions)
        assert {"x", "y", "nv", "siglay", "siglev", "h", "zeta", "DYE", "u", "v", "Itime", "Itime2", "Times"} <= set(ds.variables)
        nv = ds["nv"][:]
        assert nv.shape[0] == 3 and nv.min() == 1 and nv.max() == ds.dimensions["node"].size
        dye = ds["DYE"][:]
        assert dye.shape == (3, 6, ds.dimensions["node"].size)
        assert dye.min() >= 0 and dye.max() == pytest.approx(100.0)
        assert ds["Times"][0].tobytes().decode().startswith("2021-03-01T00:00:00")   # start_date: the first record
        assert np.all(ds["h"][:] == 100.0)
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0, 3600, 7200])
    assert data.model_source == (0.0, 0.0)
    # the source node (the model origin) holds 100 in the core layers at every record
    src = int(np.argmin(np.hypot(*data.node_model.T)))
    assert np.all(data.values[:, :, src].max(axis=1) == pytest.approx(100.0))


def test_cache_is_reused_and_keyed_by_the_parameters(tiny_world, tmp_path):
    cache = tmp_path / "cache"
    world = load_world(tiny_world)
    first, cached1 = ensure_world_file(world, 7, cache)
    stamp = first.stat().st_mtime_ns
    second, cached2 = ensure_world_file(load_world(tiny_world), 7, cache)
    assert (cached1, cached2) == (False, True) and second == first and first.stat().st_mtime_ns == stamp
    tiny_world.write_text(TINY.replace("rise_height_m = 40.0", "rise_height_m = 45.0"))
    third, cached3 = ensure_world_file(load_world(tiny_world), 7, cache)
    assert not cached3 and third != first
    forced, cached4 = ensure_world_file(load_world(tiny_world), 7, cache, force=True)
    assert forced == third and not cached4


def test_same_seed_same_world_other_seed_other_world(tiny_world, tmp_path):
    world = load_world(tiny_world)
    a, _ = ensure_world_file(world, 7, tmp_path / "a")
    b, _ = ensure_world_file(world, 7, tmp_path / "b")
    c, _ = ensure_world_file(world, 8, tmp_path / "c")
    da, db, dc = (read_fvcom(p).values for p in (a, b, c))
    np.testing.assert_array_equal(da, db)
    assert da.shape != dc.shape or not np.array_equal(da, dc)


def test_world_without_seed_takes_the_mission_seed(tiny_world, tmp_path):
    tiny_world.write_text(TINY.replace("seed = 7\n", ""))
    section = {"kind": "synthetic", "world": tiny_world.name, "cache_dir": "cache"}
    p1 = synthetic_plume(section, tmp_path, (0.0, 0.0), seed=1)
    p2 = synthetic_plume(section, tmp_path, (0.0, 0.0), seed=2)
    assert p1.path != p2.path


def test_placement_moves_the_source_and_mission_keys_override_the_world(tiny_world, tmp_path):
    section = {"kind": "synthetic", "world": tiny_world.name, "cache_dir": "cache",
               "scale_xy": 0.125, "source_at": [800.0, 900.0], "keep_layers": 3, "flatten_depth_m": 6.0}
    plume = synthetic_plume(section, tmp_path, (38.0, -76.0), seed=0)
    assert plume.source_xy == (800.0, 900.0)
    assert plume.variable == "DYE"
    spans = plume.node_xy.max(axis=0) - plume.node_xy.min(axis=0)
    np.testing.assert_allclose(spans, [4000 / 8, 3000 / 8], rtol=1e-6)
    np.testing.assert_allclose(plume.layer_depth_m[:, 0], [1.0, 3.0, 5.0])
    profile = [float(plume.sample(0.0, 800.0, 900.0, z)) for z in (1.0, 3.0, 5.0)]
    assert max(profile) == pytest.approx(100.0)
    assert np.isnan(plume.sample(0.0, 800.0, 900.0, 6.5))
    assert np.isnan(plume.sample(0.0, 800.0 + 300.0, 900.0, 3.0))        # beyond the scaled domain
    unplaced = synthetic_plume({"kind": "synthetic", "world": tiny_world.name, "cache_dir": "cache"},
                               tmp_path, (38.0, -76.0), seed=0)
    assert unplaced.source_xy == (0.0, 0.0)
    assert unplaced.path == plume.path                                      # one generated file, two placements


def test_world_mistakes_name_the_file_and_key(tiny_world, tmp_path):
    tiny_world.write_text(TINY.replace("layers = 6", "layers = -6"))
    with pytest.raises(UserError, match=r"tiny_world.toml: \[domain\] layers = -6"):
        load_world(tiny_world)
    tiny_world.write_text(TINY.replace("rise_height_m", "rise_hieght_m"))
    with pytest.raises(UserError, match="rise_hieght_m"):
        load_world(tiny_world)
    tiny_world.write_text("not [valid")
    with pytest.raises(UserError, match="not valid TOML"):
        load_world(tiny_world)
    with pytest.raises(UserError, match="world = 'missing.toml'"):
        synthetic_plume({"kind": "synthetic", "world": "missing.toml"}, tmp_path, (0.0, 0.0), 0)


# -- worlds too big to generate: refused when loaded, naming the key and the limit --------------


def _sources(n: int) -> str:
    return "".join(f"[[sources]]\nx_m = {10.0 * i}\ny_m = 0.0\nstrength = 1.0\n" for i in range(n))


TOO_BIG = [
    ({"layers = 6": "layers = 100000"}, r"\[domain\] layers = 100000: at most 1,000 sigma layers \(limit MAX_LAYERS\)"),
    ({"mean_m_s = [0.02, -0.03]": "mean_m_s = [0.02, -0.03]\nmeander_modes = 10000000"},
     r"\[currents\] meander_modes = 10000000: at most 1,000 .*\(limit MAX_MEANDER_MODES"),
    ({"near_m = 250.0": "near_m = 0.01"}, r"\[mesh\] near_m = 0.01: the mesh would have about .* nodes .*"
                                          r"at most 1,000,000 \(limit MAX_MESH_NODES\)"),
    ({"release_interval_s = 300.0": "release_interval_s = 0.001"},
     r"\[time\] release_interval_s = 0.001: 18,000,000 time steps .* at most 2e\+09 \(limit MAX_ADVECTION_WORK"),
    ({"release_interval_s = 300.0": "release_interval_s = 1e-320"},    # steps overflow to inf
     r"\[time\] release_interval_s = 9.99989e-321: inf time steps .*\(limit MAX_ADVECTION_WORK"),
    ({"width_m = 4000.0": "width_m = 1e12"}, r"\[domain\] width_m = 1e\+12: at most 1,000,000 m \(limit MAX_DOMAIN_M\)"),
    ({"width_m = 4000.0": "width_m = 1e6", "height_m = 3000.0": "height_m = 1000.0", "near_m = 250.0": "near_m = 100.0",
      "far_m = 600.0": "far_m = 100.0"},
     r"\[domain\] width_m = 1e\+06: the mesh generator would place about .* ring nodes .*\(limit MAX_RING_NODES\)"),
    ({"thickness_m = 30.0": "thickness_m = 30.0\npulsing = 1000.0"},
     r"\[plume_layer\] pulsing = 1000: at most 5 \(limit MAX_PULSING\)"),
    ({"layers = 6": "layers = 1000", "duration_s = 7200.0": "duration_s = 300000.0",
      "output_interval_s = 3600.0": "output_interval_s = 300.0"},
     r"\[domain\] layers = 1000: generating the world would need about .* GiB of memory \(1,001 records x 1000 layers"
     r" .*at most 4 GiB \(limit MAX_WORLD_BYTES\)"),
    ({"spin_up_s = 10800.0": "spin_up_s = 80000.0", "duration_s = 7200.0": "duration_s = 80000.0",
      "output_interval_s = 3600.0": "output_interval_s = 10.0", "release_interval_s = 300.0": "release_interval_s = 10.0"},
     r"\[time\] output_interval_s = 10: the records sum about .* puff Gaussians \(8,001 records x .* nodes x 8,001 live"
     r" puffs\); at most 4e\+09 \(limit MAX_PUFF_NODE_PAIRS"),
    ({"[[sources]]\nx_m = 0.0\ny_m = 0.0\nstrength = 1.0\n": _sources(101)},
     r"\[\[sources\]\]: 101 vents; at most 100 \(limit MAX_SOURCES\)"),
]


@pytest.mark.parametrize("old, new, match", [
    ("strength = 1.0\n", "strength = 1.0\n[[sources]]\nx_m = 90000.0\ny_m = 0.0\nstrength = 0.5\n",
     r"\[\[sources\]\] #2 at \(90000, 0\) m lies outside the 4000 x 3000 m domain"),
    ("mean_m_s = [0.02, -0.03]", "mean_m_s = [0.02, -0.03]\ntidal_minor_ratio = 7.0",
     r"\[currents\] tidal_minor_ratio = 7: .* at most 1"),
    ('time_outside = "clamp"', 'time_outside = "clamp"\nscale_xyz = 2.0', r"\[placement\]: unknown key\(s\) scale_xyz"),
    ('time_outside = "clamp"', 'time_outside = "clamp"\nscale_xy = -1.0', r"\[placement\]: scale_xy"),
])
def test_impossible_sources_tides_and_placements_are_refused_when_the_world_loads(tiny_world, old, new, match):
    assert old in TINY
    tiny_world.write_text(TINY.replace(old, new, 1))
    with pytest.raises(UserError, match="tiny_world.toml: " + match):
        load_world(tiny_world)


@pytest.mark.parametrize("edits, match", TOO_BIG)
def test_a_world_too_big_to_generate_is_refused_when_loaded(tiny_world, edits, match):
    text = TINY
    for old, new in edits.items():
        assert old in text
        text = text.replace(old, new)
    tiny_world.write_text(text)
    with pytest.raises(UserError, match="tiny_world.toml: " + match):
        load_world(tiny_world)


def test_synth_refuses_a_world_too_big_at_once_with_exit_status_2(tiny_world, tmp_path, capsys):
    tiny_world.write_text(TINY.replace("near_m = 250.0", "near_m = 0.01"))   # it ran out of memory after ~40 s
    assert cli_main([str(tiny_world), "--cache-dir", str(tmp_path / "cache"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "Traceback" not in err
    assert "tiny_world.toml: [mesh] near_m = 0.01:" in err and "MAX_MESH_NODES" in err
    assert not (tmp_path / "cache").exists()                            # nothing generated, not even the folder
    with pytest.raises(UserError, match=r"tiny_world.toml: \[mesh\] near_m = 0.01: .*MAX_MESH_NODES"):
        synthetic_plume({"kind": "synthetic", "world": tiny_world.name, "cache_dir": "cache"}, tmp_path, (0.0, 0.0), 0)


def test_a_world_built_in_code_is_checked_before_it_is_generated(tiny_world, tmp_path):
    """ensure_world_file checks too (a family's draws are Worlds built from parameters)."""
    from dataclasses import replace

    from sim.plume_model import World

    world = load_world(tiny_world)
    huge = World(world.path, replace(world.params, pulsing=1000.0), {})
    with pytest.raises(UserError, match=r"tiny_world.toml: \[plume_layer\] pulsing = 1000: .*MAX_PULSING"):
        ensure_world_file(huge, 7, tmp_path / "cache")
    assert not (tmp_path / "cache").exists()


def test_pulsing_at_its_limit_still_gives_a_finite_plume(tiny_world, tmp_path):
    from sim.plume_model import MAX_PULSING

    tiny_world.write_text(TINY.replace("thickness_m = 30.0", f"thickness_m = 30.0\npulsing = {MAX_PULSING}"))
    path, _ = ensure_world_file(load_world(tiny_world), 7, tmp_path / "cache")
    dye = read_fvcom(path).values
    assert np.all(np.isfinite(dye)) and dye.max() == pytest.approx(100.0)


def test_the_shipped_worlds_are_inside_the_limits_and_the_mesh_estimate_is_close(tiny_world):
    from sim.mesh import graded_mesh
    from sim.plume_model import size_problem, world_size

    worlds = [tiny_world] + sorted(p for p in (ROOT / "trees").glob("*world*.toml") if p.name != "world_family.toml")
    assert len(worlds) >= 5
    for path in worlds:
        p = load_world(path).params                      # would raise on a limit
        assert size_problem(p) is None
        nodes, _ = graded_mesh((0.0, 0.0), p.width_m, p.height_m, p.near_m, p.far_m, p.near_radius_m, p.growth_m,
                               np.random.default_rng(0))
        assert world_size(p).nodes == pytest.approx(len(nodes), rel=0.2), path.name


@pytest.mark.parametrize("text, match", [
    ("[plume_layer]\npulsing = [0.0, 1000.0]\n", r"\[plume_layer\] pulsing = \[0, 1000\]: at most 5 \(limit MAX_PULSING"),
    ("[decoys]\ncount = [0, 500]\n", r"\[decoys\] count = \[0, 500\]: its worlds have up to 502 vents .*"
                                   r"\[\[sources\]\]: 502 vents; at most 100 \(limit MAX_SOURCES\)"),
])
def test_a_family_whose_draws_would_be_too_big_is_refused_when_loaded(tmp_path, text, match):
    from sim.family import load_family

    path = tmp_path / "fam.toml"
    path.write_text(f'mission = "{ROOT / "trees" / "chesapeake_2019.toml"}"\nworld = "{ROOT / "trees" / "family_world.toml"}"\n'
                    + text)
    with pytest.raises(UserError, match="fam.toml: " + match):
        load_family(path)


def test_cli_writes_reuses_and_fails_cleanly(tiny_world, tmp_path, capsys):
    out = tmp_path / "plume.nc"
    args = [str(tiny_world), "-o", str(out), "--cache-dir", str(tmp_path / "cache")]
    assert cli_main(args) == 0
    first = capsys.readouterr()
    assert out.is_file() and "generated" in first.out and "synth [" in first.err   # progress on stderr
    assert cli_main(args) == 0
    assert "from cache" in capsys.readouterr().out
    assert cli_main(args + ["--force"]) == 0
    assert "generated" in capsys.readouterr().out
    assert read_fvcom(out).values.max() == pytest.approx(100.0)
    # a mission whose [plume] names the world works too
    mission = tmp_path / "mission.toml"
    mission.write_text(f'[plume]\nkind = "synthetic"\nworld = "{tiny_world.name}"\n')
    assert cli_main([str(mission), "--cache-dir", str(tmp_path / "cache"), "-q"]) == 0
    assert "from cache" in capsys.readouterr().out
    assert cli_main([str(tmp_path / "absent.toml"), "-o", str(out)]) == 2
    assert "absent.toml" in capsys.readouterr().err


# -- the Chesapeake demo world ------------------------------------------------------------


@pytest.fixture(scope="module")
def chesapeake(tmp_path_factory):
    cache = tmp_path_factory.mktemp("ches-cache")
    return synthetic_plume({"kind": "synthetic", "world": "chesapeake_world.toml", "cache_dir": str(cache)},
                           ROOT / "trees", (38.695, -76.527), seed=0)


BIN = 150.0


def bin_maxima(plume, t: float, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """(150 m bin maxima over the 1.5 km region (rows north), bin centres (ny, nx, 2)) from a 5 m grid."""
    xs = np.arange(2.5, 1500.0, 5.0)
    X, Y = np.meshgrid(xs, xs)
    values = np.nan_to_num(plume.sample(t, X, Y, depth))
    n = int(1500 / BIN)
    k = int(BIN / 5)
    bins = values.reshape(n, k, n, k).max(axis=(1, 3))
    centres = np.stack(np.meshgrid((np.arange(n) + 0.5) * BIN, (np.arange(n) + 0.5) * BIN), axis=-1)
    return bins, centres


def local_maxima(bins: np.ndarray, floor: float = 1.0) -> list[tuple[int, int]]:
    pad = np.pad(bins, 1, constant_values=-np.inf)
    out = []
    for j in range(bins.shape[0]):
        for i in range(bins.shape[1]):
            around = pad[j:j + 3, i:i + 3].copy()
            around[1, 1] = -np.inf
            if bins[j, i] > floor and bins[j, i] > around.max():
                out.append((j, i))
    return out


def test_chesapeake_strongest_depth_is_inside_the_six_metre_column(chesapeake):
    depths = chesapeake.layer_depth_m[:, 0]
    assert len(depths) == 9 and depths[-1] < 6.0
    xs = np.arange(0.0, 1500.0, 20.0)
    X, Y = np.meshgrid(xs, xs)
    means = [np.nanmean(chesapeake.sample(3600.0, X, Y, d)) for d in depths]
    best = depths[int(np.argmax(means))]
    assert 1.0 < best < 5.0
    assert np.isnan(chesapeake.sample(0.0, 800.0, 900.0, 6.2))     # below the flattened model


def test_chesapeake_has_decoys_and_the_source_wins_on_average(chesapeake):
    sx, sy = chesapeake.source_xy
    assert (sx, sy) == (800.0, 900.0)
    times = chesapeake.record_s                         # 8 h, half-hourly
    mean_bins = 0
    decoy_records = 0
    for t in times:
        bins, centres = bin_maxima(chesapeake, t, 3.0)
        mean_bins = mean_bins + bins / len(times)
        maxima = local_maxima(bins)
        away = [m for m in maxima if max(abs(centres[m][0] - sx), abs(centres[m][1] - sy)) > 1.5 * BIN]
        decoy_records += bool(away)
    assert decoy_records >= 0.6 * len(times)          # detached patches are the rule, not the exception
    j, i = np.unravel_index(np.argmax(mean_bins), mean_bins.shape)
    centre = (j + 0.5) * BIN, (i + 0.5) * BIN
    assert abs(centre[1] - sx) <= BIN and abs(centre[0] - sy) <= BIN   # the source's neighbourhood wins


def test_chesapeake_is_detectable_from_the_start_and_changes_hour_to_hour(chesapeake):
    xs = np.arange(450.0, 1050.0, 10.0)
    X, Y = np.meshgrid(xs, np.arange(100.0, 500.0, 10.0))     # within ~300 m of the start (750, 300)
    near_start = [np.nanmax(chesapeake.sample(t, X, Y, 3.0)) for t in (0.0, 3600.0, 7200.0)]
    assert min(near_start) > 2.0
    grid = np.meshgrid(np.arange(0.0, 1500.0, 10.0), np.arange(0.0, 1500.0, 10.0))
    a = chesapeake.sample(0.0, *grid, 3.0)
    b = chesapeake.sample(3600.0, *grid, 3.0)
    assert np.nanmean(np.abs(a - b)) > 0.2 * np.nanmean(a)
    # quasi-steady: the dye in the region stays within +-30% over the records
    totals = [np.nansum(chesapeake.sample(t, *grid, 3.0)) for t in chesapeake.record_s]
    assert max(totals) < 1.3 * np.mean(totals) and min(totals) > 0.7 * np.mean(totals)


def test_the_cache_file_is_readable_like_any_file_made_here(tiny_world, tmp_path):
    """mkstemp makes 0600; the cache file gets the mode the umask gives a new file (0644 usually)."""
    import os

    path, _ = ensure_world_file(load_world(tiny_world), 3, tmp_path / "cache")
    mask = os.umask(0o022)
    try:
        path2, _ = ensure_world_file(load_world(tiny_world), 4, tmp_path / "cache")
    finally:
        os.umask(mask)
    assert path2.stat().st_mode & 0o777 == 0o644
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
