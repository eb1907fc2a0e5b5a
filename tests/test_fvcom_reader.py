"""The FVCOM reader: exact values at nodes/layers/records, interpolation, NaN where no data,
time handling, lon/lat projection, the paper's transforms, and one clear error per bad input."""

from __future__ import annotations

import math
import re
from datetime import datetime, timedelta
from pathlib import Path

import netCDF4
import numpy as np
import pymap3d
import pytest

from autonomy.errors import UserError
from sim.fvcom import open_fvcom_plume, read_fvcom

ROOT = Path(__file__).resolve().parent.parent
SFBOFS = ROOT.parent / "shared" / "data" / "fvcom" / "sfbofs_subset.nc"
ORIGIN = (38.0, -122.0)
START = datetime(2020, 1, 1, 6, 0, 0)
STEP_S = 3600.0


def raw_value(t: int, k: int, n: int) -> float:
    """The tiny file's variable: distinct for every record, layer and node."""
    return 100.0 * t + 10.0 * k + 0.37 * n


def write_tiny(path: Path, *, coords: str = "xy", time_style: str = "itime", n_layer: int = 4,
               values=None, drop: tuple[str, ...] = (), lon_360: bool = False, fmt: str = "NETCDF4",
               nv_dims: tuple[str, str] = ("three", "nele"), keep_tris: int | None = None,
               siglay_dims: tuple[str, ...] = ("siglay", "node"), var_dims: tuple[str, ...] = ("time", "siglay", "node"),
               zeta_dims: tuple[str, str] = ("time", "node"), unused_node: bool = False) -> dict:
    """A 4 x 4-node FVCOM file (100 m spacing, 18 triangles), 3 hourly records; returns its arrays.

    The layouts other writers use: ``coords`` "xy", "lonlat", "utm+lonlat" (x/y UTM-like metres
    with lon/lat) or "xy+lonlat" (local x/y with lon/lat about another origin); ``time_style``
    "itime", "times", "time" (float64 hours) or "time32" (float32 MJD days); ``fmt`` a netCDF
    format; ``nv_dims``, ``siglay_dims``, ``var_dims``, ``zeta_dims`` the dimension order (a
    ``var_dims`` of ("time", "node") writes the variable's surface layer, with no siglay);
    ``keep_tris`` only the first triangles; ``unused_node`` one more node, in no triangle, whose
    coordinates and depth are missing."""
    xs, ys = np.meshgrid(np.arange(4) * 100.0, np.arange(4) * 100.0)
    x, y = xs.ravel(), ys.ravel()
    tris = []
    for j in range(3):
        for i in range(3):
            a = j * 4 + i
            tris += [(a, a + 1, a + 5), (a, a + 5, a + 4)]
    tris = np.array(tris)[:keep_tris]
    n_node, n_time = len(x), 3
    h = 10.0 + 0.5 * np.arange(n_node)
    zeta = np.array([[0.2 * t + 0.01 * n for n in range(n_node)] for t in range(n_time)])
    siglay = -(np.arange(n_layer) + 0.5) / n_layer
    if values is None:
        values = np.array([[[raw_value(t, k, n) for n in range(n_node)] for k in range(n_layer)]
                           for t in range(n_time)])
    lay = "siglay" if "siglay" not in drop else "k"       # a file without FVCOM's layer dimension
    extra = 1 if unused_node else 0
    pad = (lambda a, fill=np.nan: np.concatenate([a, np.full(a.shape[:-1] + (extra,), fill)], axis=-1)) if extra else (lambda a, fill=0: a)
    rename = {"siglay": lay}
    with netCDF4.Dataset(path, "w", format=fmt) as ds:
        sizes = (("node", n_node + extra), ("nele", len(tris)), (lay, n_layer), ("siglev", n_layer + 1),
                 ("three", 3), ("time", None), ("DateStrLen", 26))
        for name, size in sizes:
            ds.createDimension(name, size)
        if coords in ("xy", "utm+lonlat", "xy+lonlat"):
            east, north = (500_000.0, 4_200_000.0) if coords == "utm+lonlat" else (0.0, 0.0)
            ds.createVariable("x", "f8", ("node",))[:] = pad(x + east)
            ds.createVariable("y", "f8", ("node",))[:] = pad(y + north)
        if coords != "xy":
            shift = 2000.0 if coords == "xy+lonlat" else 0.0     # lon/lat about an origin 2 km west
            lat, lon, _ = pymap3d.enu2geodetic(x + shift, y, 0.0, ORIGIN[0], ORIGIN[1], 0.0)
            ds.createVariable("lon", "f8", ("node",))[:] = pad(lon % 360.0 if lon_360 else lon)
            ds.createVariable("lat", "f8", ("node",))[:] = pad(lat)
        if "nv" not in drop:
            ds.createVariable("nv", "i4", nv_dims)[:] = (tris.T if nv_dims == ("three", "nele") else tris) + 1
        sig = np.repeat(siglay[:, None], n_node, 1)
        if siglay_dims == ("siglay",):
            ds.createVariable("siglay", "f4", (lay,))[:] = siglay
        elif "siglay" in siglay_dims:
            sig = pad(sig, siglay[0])
            ds.createVariable("siglay", "f4", tuple(rename.get(d, d) for d in siglay_dims))[:] = (
                sig if siglay_dims == ("siglay", "node") else sig.T)
        ds.createVariable("h", "f8", ("node",))[:] = pad(h)
        z = pad(zeta, 0.0)
        ds.createVariable("zeta", "f8", zeta_dims)[:] = z if zeta_dims == ("time", "node") else z.T
        stamps = [START + timedelta(seconds=STEP_S * i) for i in range(n_time)]
        mjd = np.array([(s - datetime(1858, 11, 17)).total_seconds() / 86400 for s in stamps])
        if time_style == "itime":
            ds.createVariable("Itime", "i4", ("time",))[:] = np.floor(mjd)
            ds.createVariable("Itime2", "i4", ("time",))[:] = np.round((mjd % 1) * 86400000)
        elif time_style == "times":
            ds.createVariable("Times", "S1", ("time", "DateStrLen"))[:] = np.array(
                [list(s.strftime("%Y-%m-%dT%H:%M:%S.%f")) for s in stamps], dtype="S1")
        elif time_style == "time32":
            v = ds.createVariable("time", "f4", ("time",))
            v.units = "days since 1858-11-17 00:00:00"
            v[:] = mjd
        else:
            v = ds.createVariable("time", "f8", ("time",))
            v.units = "hours since 2020-01-01 00:00:00"
            v[:] = np.array([(s - datetime(2020, 1, 1)).total_seconds() / 3600 for s in stamps])
        dims = tuple(rename.get(d, d) for d in var_dims)
        data = {("time", "siglay", "node"): values, ("time", "node", "siglay"): np.transpose(values, (0, 2, 1)),
                ("time", "node"): values[:, 0, :]}[var_dims]
        if extra:
            data = np.concatenate([data, np.full(data.shape[:dims.index("node")] + (1,) + data.shape[dims.index("node") + 1:],
                                                 np.nan)], axis=dims.index("node"))
        dye = ds.createVariable("DYE", "f8", dims, fill_value=-999.0)
        dye[:] = data
        temp_dims = (("time", lay, "node") if lay in ds.dimensions and var_dims != ("time", "node") else ("time", "node"))
        ds.createVariable("temp", "f4", temp_dims)[:] = 12.0
        ds.createVariable("u", "f4", ("time", lay, "nele"))[:] = 0.1
    return {"x": x, "y": y, "tris": tris, "h": h, "zeta": zeta, "siglay": siglay, "values": values}


def layer_depth(g: dict, t: int, k: int, n: int) -> float:
    return float(-g["siglay"][k] * (g["h"][n] + g["zeta"][t, n]))


def open_tiny(path: Path, **section) -> object:
    return open_fvcom_plume({"kind": "fvcom", "file": path.name, "time_outside": "clamp", **section},
                            path.parent, ORIGIN)


@pytest.fixture
def tiny(tmp_path: Path):
    path = tmp_path / "tiny.nc"
    return path, write_tiny(path)


def test_values_at_nodes_layers_and_records_equal_the_raw_values(tiny):
    path, g = tiny
    plume = open_tiny(path)
    for t in range(3):
        for k in range(4):
            for n in (0, 5, 10, 15):
                z = layer_depth(g, t, k, n)
                expected = g["values"][t, k, n]
                assert plume.sample(t * STEP_S, g["x"][n], g["y"][n], z) == pytest.approx(expected, abs=1e-9)
    # the vectorised path gives the same
    t, k, n = np.meshgrid(np.arange(3), np.arange(4), np.arange(16), indexing="ij")
    z = -g["siglay"][k] * (g["h"][n] + g["zeta"][t, n])
    got = plume.sample(t * STEP_S, g["x"][n], g["y"][n], z)
    np.testing.assert_allclose(got, g["values"][t, k, n], atol=1e-9)


def test_centroid_is_the_mean_of_the_three_nodes(tiny):
    path, g = tiny
    plume = open_tiny(path, flatten_depth_m=8.0)   # uniform layers: the same depth at all three nodes
    for tri in (0, 7, 17):
        nodes = g["tris"][tri]
        cx, cy = g["x"][nodes].mean(), g["y"][nodes].mean()
        for k in range(4):
            z = 8.0 * (k + 0.5) / 4
            assert plume.sample(STEP_S, cx, cy, z) == pytest.approx(g["values"][1, k, nodes].mean(), abs=1e-9)
    # unflattened, above every node's top layer centre: the top layer's nodal mean
    raw = open_tiny(path)
    nodes = g["tris"][4]
    assert raw.sample(0.0, g["x"][nodes].mean(), g["y"][nodes].mean(), 0.2) == pytest.approx(
        g["values"][0, 0, nodes].mean(), abs=1e-9)


def test_linear_between_layers_and_between_records(tiny):
    path, g = tiny
    plume = open_tiny(path)
    n, k = 6, 1
    mid_depth = 0.5 * (layer_depth(g, 0, k, n) + layer_depth(g, 0, k + 1, n))
    assert plume.sample(0.0, g["x"][n], g["y"][n], mid_depth) == pytest.approx(
        0.5 * (g["values"][0, k, n] + g["values"][0, k + 1, n]), abs=1e-9)
    # mid-time: the surface and the layers move with zeta; in sigma terms the value is the mean
    zeta_mid = 0.5 * (g["zeta"][0, n] + g["zeta"][1, n])
    z = -g["siglay"][k] * (g["h"][n] + zeta_mid)
    got = float(plume.sample(0.5 * STEP_S, g["x"][n], g["y"][n], z))
    assert got == pytest.approx(0.5 * (g["values"][0, k, n] + g["values"][1, k, n]), abs=1e-9)
    quarter = float(plume.sample(0.25 * STEP_S, g["x"][n], g["y"][n], 0.01))
    assert quarter == pytest.approx(0.75 * g["values"][0, 0, n] + 0.25 * g["values"][1, 0, n], abs=1e-9)


def test_nan_outside_the_mesh_above_the_surface_and_below_the_bottom(tiny):
    path, g = tiny
    plume = open_tiny(path)
    n = 5
    bottom = g["h"][n] + g["zeta"][0, n]
    assert np.isnan(plume.sample(0.0, -1.0, 50.0, 2.0))
    assert np.isnan(plume.sample(0.0, 150.0, 301.0, 2.0))
    assert np.isnan(plume.sample(0.0, g["x"][n], g["y"][n], -0.01))
    assert np.isnan(plume.sample(0.0, g["x"][n], g["y"][n], bottom + 0.01))
    assert np.isfinite(plume.sample(0.0, g["x"][n], g["y"][n], bottom - 0.01))
    # between the deepest layer centre and the seabed: the deepest layer, not a guess beyond it
    assert plume.sample(0.0, g["x"][n], g["y"][n], bottom - 0.01) == pytest.approx(g["values"][0, 3, n])
    got = plume.sample(0.0, np.array([-1.0, 50.0, 50.0]), np.array([50.0, 50.0, 50.0]), np.array([2.0, 2.0, 99.0]))
    assert np.isnan(got[0]) and np.isfinite(got[1]) and np.isnan(got[2])


def test_scalar_and_vector_paths_agree_everywhere(tiny):
    path, g = tiny
    plume = open_tiny(path, time_outside="loop")
    rng = np.random.default_rng(3)
    t, x, y, z = (rng.uniform(-4000, 12000, 400), rng.uniform(-30, 330, 400), rng.uniform(-30, 330, 400),
                  rng.uniform(-1, 20, 400))
    vec = plume.sample(t, x, y, z)
    one = np.array([float(plume.sample(*args)) for args in zip(t, x, y, z)])
    np.testing.assert_allclose(vec, one, atol=1e-9, equal_nan=True)
    assert np.isnan(vec).any() and np.isfinite(vec).any()


def test_clamp_and_loop_outside_the_time_span(tiny):
    path, g = tiny
    n, z = 9, 0.01
    clamp = open_tiny(path, time_outside="clamp")
    loop = open_tiny(path, time_outside="loop")
    first, last = g["values"][0, 0, n], g["values"][2, 0, n]
    assert clamp.sample(-500.0, g["x"][n], g["y"][n], z) == pytest.approx(first)
    assert clamp.sample(5 * STEP_S, g["x"][n], g["y"][n], z) == pytest.approx(last)
    span = 2 * STEP_S
    assert loop.sample(span + 0.5 * STEP_S, g["x"][n], g["y"][n], z) == pytest.approx(
        0.5 * (g["values"][0, 0, n] + g["values"][1, 0, n]))
    assert loop.sample(-0.5 * STEP_S, g["x"][n], g["y"][n], z) == pytest.approx(
        0.5 * (g["values"][1, 0, n] + g["values"][2, 0, n]))
    offset = open_tiny(path, time_offset_s=STEP_S)
    assert offset.sample(0.0, g["x"][n], g["y"][n], z) == pytest.approx(g["values"][1, 0, n])


@pytest.mark.parametrize("style", ["itime", "times", "time"])
def test_record_times_from_each_time_variable(tmp_path, style):
    path = tmp_path / f"{style}.nc"
    write_tiny(path, time_style=style)
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0.0, STEP_S, 2 * STEP_S], atol=1e-3)
    assert data.start == START


@pytest.mark.parametrize("lon_360", [False, True])
def test_lonlat_files_are_projected_to_the_mission_frame(tmp_path, lon_360):
    path = tmp_path / "ll.nc"
    g = write_tiny(path, coords="lonlat", lon_360=lon_360)
    plume = open_tiny(path)
    np.testing.assert_allclose(plume.node_xy[:, 0], g["x"], atol=1e-3)
    np.testing.assert_allclose(plume.node_xy[:, 1], g["y"], atol=1e-3)
    n = 10
    assert plume.sample(0.0, g["x"][n], g["y"][n], layer_depth(g, 0, 2, n)) == pytest.approx(g["values"][0, 2, n], abs=1e-6)
    assert plume.source_xy is None
    # a mission origin 1 km west puts everything 1 km further east
    lat, lon, _ = pymap3d.enu2geodetic(-1000.0, 0.0, 0.0, ORIGIN[0], ORIGIN[1], 0.0)
    shifted = open_fvcom_plume({"file": path.name, "time_outside": "clamp"}, tmp_path, (float(lat), float(lon)))
    np.testing.assert_allclose(shifted.node_xy[:, 0], g["x"] + 1000.0, atol=0.5)


def test_scale_and_move_the_source(tiny):
    path, g = tiny
    plume = open_tiny(path, scale_xy=0.5, model_source=[100.0, 200.0], source_at=[1000.0, 2000.0])
    assert plume.source_xy == (1000.0, 2000.0)
    np.testing.assert_allclose(plume.node_xy[:, 0], 1000.0 + 0.5 * (g["x"] - 100.0))
    np.testing.assert_allclose(plume.node_xy[:, 1], 2000.0 + 0.5 * (g["y"] - 200.0))
    n = 9   # the model source node (100, 200)
    assert g["x"][n] == 100.0 and g["y"][n] == 200.0
    assert plume.sample(0.0, 1000.0, 2000.0, 0.01) == pytest.approx(g["values"][0, 0, n])
    truth = open_tiny(path, source_xy=[5.0, 6.0])
    assert truth.source_xy == (5.0, 6.0)


def test_keep_plume_bearing_layers_and_flatten(tmp_path):
    n_layer = 10
    values = np.zeros((3, n_layer, 16))
    for k in range(3, 9):                      # plume only in layers 3..8
        values[:, k, :] = 1.0 + k + np.arange(16)[None, :] * 0.01
    path = tmp_path / "layers.nc"
    write_tiny(path, n_layer=n_layer, values=values)
    plume = open_tiny(path, keep_layers=4, flatten_depth_m=6.0)
    kept = [3, 5, 6, 8]                          # round(linspace(3, 8, 4))
    np.testing.assert_allclose(plume.layer_depth_m[:, 0], 6.0 * (np.arange(4) + 0.5) / 4)
    for i, k in enumerate(kept):
        assert plume.sample(0.0, 0.0, 0.0, 6.0 * (i + 0.5) / 4) == pytest.approx(values[0, k, 0])
    assert np.isnan(plume.sample(0.0, 0.0, 0.0, 6.01))    # the flattened model's bottom
    with pytest.raises(UserError, match="keep_layers = 11"):
        open_tiny(path, keep_layers=11)


# -- the layouts other writers use ---------------------------------------------------------


def test_float32_mjd_time_is_rebuilt_on_its_hourly_grid(tmp_path):
    """float32 holds MJD days to about 337 s: read as is, hourly records land minutes off."""
    path = tmp_path / "t32.nc"
    write_tiny(path, time_style="time32")
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0.0, STEP_S, 2 * STEP_S], atol=1e-6)


def test_a_record_time_missing_is_named(tmp_path):
    path = tmp_path / "cut_time.nc"
    write_tiny(path, time_style="time")
    with netCDF4.Dataset(path, "a") as ds:
        ds["time"][2] = np.nan
    with pytest.raises(UserError, match=r"time has no value at record\(s\) \[2\]"):
        read_fvcom(path)


@pytest.mark.parametrize("units", ["Days since 1858-11-17 00:00:00", "msec since 2020-01-01T06:00:00Z"])
def test_time_units_in_other_spellings(tmp_path, units):
    path = tmp_path / "units.nc"
    write_tiny(path, time_style="time")
    factor = 1 / 86400.0 if units.startswith("Days") else 1000.0
    with netCDF4.Dataset(path, "a") as ds:
        ds["time"].units = units
        base = (START - datetime(1858, 11, 17)).total_seconds() if units.startswith("Days") else 0.0
        ds["time"][:] = (base + STEP_S * np.arange(3)) * factor
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0.0, STEP_S, 2 * STEP_S], atol=1e-3)
    assert data.start == START


def test_nv_stored_nele_by_three_even_with_three_triangles(tmp_path):
    """Which axis is which comes from nv's dimension names: with nele == 3 its shape cannot tell."""
    path = tmp_path / "nv_t.nc"
    g = write_tiny(path, nv_dims=("nele", "three"), keep_tris=3)
    data = read_fvcom(path)
    np.testing.assert_array_equal(data.triangles, g["tris"])
    plume = open_tiny(path)
    n = 5                                       # a node of the first triangles
    assert plume.sample(0.0, g["x"][n], g["y"][n], layer_depth(g, 0, 1, n)) == pytest.approx(g["values"][0, 1, n])


def test_projected_xy_with_lonlat_places_the_mesh_by_lonlat(tmp_path):
    """A Cartesian FVCOM run writes x/y in its projection (UTM here) beside lon/lat: the mission
    frame is placed by lon/lat, not by metres half a world away."""
    path = tmp_path / "utm.nc"
    g = write_tiny(path, coords="utm+lonlat")
    assert read_fvcom(path).coordinates == "lonlat"
    plume = open_tiny(path)
    np.testing.assert_allclose(plume.node_xy[:, 0], g["x"], atol=1e-3)
    n = 6
    assert plume.sample(0.0, g["x"][n], g["y"][n], layer_depth(g, 0, 2, n)) == pytest.approx(g["values"][0, 2, n])


def test_local_xy_with_lonlat_keeps_the_metres(tmp_path):
    path = tmp_path / "local.nc"
    g = write_tiny(path, coords="xy+lonlat")
    assert read_fvcom(path).coordinates == "xy"
    np.testing.assert_allclose(open_tiny(path).node_xy[:, 0], g["x"])
    np.testing.assert_allclose(open_tiny(path, coordinates="lonlat").node_xy[:, 0], g["x"] + 2000.0, atol=1e-3)


def test_a_node_no_triangle_uses_may_hold_no_coordinates(tmp_path):
    path = tmp_path / "unused.nc"
    g = write_tiny(path, unused_node=True)
    plume = open_tiny(path)
    n = 10
    assert plume.sample(0.0, g["x"][n], g["y"][n], layer_depth(g, 0, 2, n)) == pytest.approx(g["values"][0, 2, n])


@pytest.mark.parametrize("layout", ["node_siglay", "siglay_1d"])
def test_siglay_transposed_or_one_dimensional(tmp_path, layout):
    path = tmp_path / f"{layout}.nc"
    g = write_tiny(path, siglay_dims=("node", "siglay") if layout == "node_siglay" else ("siglay",))
    plume = open_tiny(path)
    n = 9
    for k in range(4):
        assert plume.sample(0.0, g["x"][n], g["y"][n], layer_depth(g, 0, k, n)) == pytest.approx(g["values"][0, k, n])


def test_a_variable_stored_time_node_siglay(tmp_path):
    path = tmp_path / "tns.nc"
    g = write_tiny(path, var_dims=("time", "node", "siglay"))
    plume = open_tiny(path)
    n = 9
    for k in range(4):
        assert plume.sample(STEP_S, g["x"][n], g["y"][n], layer_depth(g, 1, k, n)) == pytest.approx(g["values"][1, k, n])


def test_a_two_dimensional_file_needs_no_sigma_layers(tmp_path):
    path = tmp_path / "surface.nc"
    g = write_tiny(path, var_dims=("time", "node"), siglay_dims=())
    plume = open_tiny(path)
    n = 9
    for depth in (0.5, 3.0, 8.0):
        assert plume.sample(0.0, g["x"][n], g["y"][n], depth) == pytest.approx(g["values"][0, 0, n])


# -- bad input ------------------------------------------------------------------------------


def test_missing_file_names_it(tmp_path):
    with pytest.raises(UserError, match="nope.nc"):
        open_fvcom_plume({"file": "nope.nc", "time_outside": "clamp"}, tmp_path, ORIGIN)


def test_time_outside_must_be_chosen(tiny):
    path, _ = tiny
    with pytest.raises(UserError, match="time_outside is missing"):
        open_fvcom_plume({"file": path.name}, path.parent, ORIGIN)
    with pytest.raises(UserError, match="time_outside = 'wrap'"):
        open_tiny(path, time_outside="wrap")


def test_unknown_key_is_named(tiny):
    path, _ = tiny
    with pytest.raises(UserError, match="scale_x\\b"):
        open_tiny(path, scale_x=0.5)


def test_missing_variable_lists_what_the_file_has(tiny):
    path, _ = tiny
    with pytest.raises(UserError) as err:
        open_tiny(path, variable="salinity")
    msg = str(err.value)
    assert "salinity" in msg and "DYE" in msg and "temp" in msg and str(path) in msg and "did you mean" not in msg
    with pytest.raises(UserError, match="nele"):          # an element variable is not a node variable
        open_tiny(path, variable="u")
    with pytest.raises(UserError, match=r"no variable 'dye' \(did you mean DYE\?\)"):   # netCDF names are case-sensitive
        open_tiny(path, variable="dye")
    with pytest.raises(UserError, match=r"no variable 'tmp' \(did you mean temp\?\)"):
        open_tiny(path, variable="tmp")


def test_not_fvcom_lists_what_the_file_has(tmp_path):
    path = tmp_path / "other.nc"
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("lat", 3)
        ds.createVariable("sst", "f4", ("lat",))[:] = 1.0
    with pytest.raises(UserError) as err:
        open_fvcom_plume({"file": path.name, "time_outside": "clamp"}, tmp_path, ORIGIN)
    assert "not FVCOM" in str(err.value) and "sst" in str(err.value) and "lat(3)" in str(err.value)


def test_missing_dimension(tmp_path):
    path = tmp_path / "nosig.nc"
    write_tiny(path, drop=("siglay",))
    with pytest.raises(UserError, match="missing dimension siglay"):
        read_fvcom(path)


def test_truncated_and_non_netcdf_files(tiny, tmp_path):
    path, _ = tiny
    cut = tmp_path / "cut.nc"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(UserError, match="cut.nc"):
        read_fvcom(cut)
    for fraction in (0.5, 0.95):                 # a netCDF-4 copy that did not finish
        short = tmp_path / f"short{fraction}.nc"
        whole = tmp_path / "whole4.nc"
        write_tiny(whole, fmt="NETCDF4")
        short.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * fraction)])
        with pytest.raises(UserError, match=f"short{fraction}.nc: a netCDF-4 .HDF5. file that cannot be read .*most likely truncated"):
            read_fvcom(short)
    text = tmp_path / "notes.nc"
    text.write_text("this is not netCDF\n")
    with pytest.raises(UserError, match="not a readable netCDF"):
        read_fvcom(text)


def test_truncated_netcdf3_file_is_not_read_as_zeros(tmp_path):
    """netCDF-3 reads past the end of a cut file as fill: the cut must be an error."""
    path = tmp_path / "classic.nc"
    write_tiny(path, fmt="NETCDF3_64BIT_OFFSET")
    cut = tmp_path / "classic_cut.nc"
    cut.write_bytes(path.read_bytes()[: int(path.stat().st_size * 0.9)])
    with pytest.raises(UserError, match="classic_cut.nc: the netCDF file is truncated"):
        read_fvcom(cut)
    assert np.isfinite(read_fvcom(path).values).all()


def test_zeta_in_another_order_or_all_zero_coordinates_are_named(tmp_path):
    path = tmp_path / "zeta_t.nc"
    write_tiny(path, zeta_dims=("node", "time"))
    with pytest.raises(UserError, match="zeta has dimensions"):
        read_fvcom(path)
    flat = tmp_path / "flat.nc"
    write_tiny(flat)
    with netCDF4.Dataset(flat, "a") as ds:
        ds["x"][:] = 0.0
        ds["y"][:] = 0.0
    with pytest.raises(UserError, match="x and y are all zero"):
        read_fvcom(flat)


def test_nan_filled_variable(tmp_path):
    path = tmp_path / "nan.nc"
    write_tiny(path, values=np.full((3, 4, 16), np.nan))
    with pytest.raises(UserError, match="holds no data"):
        read_fvcom(path)


def test_partly_missing_data_is_nan_not_zero(tmp_path):
    values = np.array([[[raw_value(t, k, n) for n in range(16)] for k in range(4)] for t in range(3)])
    values[:, :, 5] = np.nan                     # a dry node
    path = tmp_path / "dry.nc"
    write_tiny(path, values=values)
    plume = open_tiny(path)
    assert np.isnan(plume.sample(0.0, 100.0, 100.0, 1.0))          # node 5 itself
    assert np.isnan(plume.sample(0.0, 130.0, 110.0, 1.0))          # a triangle that uses it
    assert np.isfinite(plume.sample(0.0, 250.0, 250.0, 1.0))



def test_records_never_written_at_the_end_are_dropped_with_a_note(tmp_path):
    """A writer that stopped early leaves its last records all _FillValue: the plume ends before them."""
    values = np.array([[[raw_value(t, k, n) for n in range(16)] for k in range(4)] for t in range(3)])
    values[2] = np.nan
    path = tmp_path / "cut.nc"
    write_tiny(path, values=values)
    data = read_fvcom(path)
    assert data.values.shape[0] == 2 and len(data.record_s) == 2 and data.zeta.shape[0] == 2
    assert data.notes == [f"{path}: variable 'DYE' holds no data at records 2 of 3 (never written?); the plume ends "
                          "at record 1, 1.00 h after the first"]
    plume = open_tiny(path)
    assert plume.notes == data.notes
    assert plume.sample(2 * STEP_S, 100.0, 100.0, 1.0) == pytest.approx(plume.sample(STEP_S, 100.0, 100.0, 1.0))  # clamped
    values[1], values[2] = np.nan, values[0]
    write_tiny(path, values=values)
    with pytest.raises(UserError, match=r"'DYE' holds no data at record\(s\) 1 of 3 .* between records that do"):
        read_fvcom(path)
    write_tiny(path)
    assert read_fvcom(path).notes == []


def test_siglay_outside_minus_one_to_zero_is_not_sigma(tmp_path):
    path = tmp_path / "metres.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["siglay"][:] = ds["siglay"][:] * 10.0            # layer depths in metres, not fractions
    with pytest.raises(UserError, match=r"siglay runs -8.75..-1.25; sigma layers lie in \[-1, 0\]"):
        read_fvcom(path)


def test_bathymetry_negative_everywhere_is_named_but_dry_nodes_are_not(tmp_path):
    path = tmp_path / "up.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        h = ds["h"][:]
        ds["h"][:] = -h                                     # elevations, positive up
    with pytest.raises(UserError, match="h \\(bathymetry\\) is -10 m or less at every node .* positive down"):
        read_fvcom(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["h"][:] = np.where(np.arange(16) == 0, -1.0, h)  # one node above the reference level (wetting and drying)
    assert read_fvcom(path).h[0] == -1.0


def test_itime_with_the_fraction_of_the_day_in_it(tmp_path):
    """FVCOM's Itime is whole days and Itime2 the milliseconds; some writers keep the fraction in Itime."""
    path = tmp_path / "frac.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        days = ds["Itime"][:] + ds["Itime2"][:] / 86400000.0
        ds.renameVariable("Itime", "Itime_int")
        ds.createVariable("Itime", "f8", ("time",))[:] = days
        ds["Itime2"][:] = 0
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0.0, STEP_S, 2 * STEP_S], atol=1e-3)
    assert abs((data.start - START).total_seconds()) < 1e-3


def _set_time(path: Path, units, values, dtype: str = "f8") -> None:
    """Replace the tiny file's ``time`` (written with time_style="time") by ``values`` in ``units``."""
    with netCDF4.Dataset(path, "a") as ds:
        ds.renameVariable("time", "time_old")
        v = ds.createVariable("time", dtype, ("time",))
        v.units = units
        v[:] = values


@pytest.mark.parametrize(("units", "values", "dtype", "shown"), [
    ("days since 2013-01-01", 4.16e33 + np.arange(3) * 1e29, "f4", "4.16e+33"),
    ("days since 2013-01-01", 4611686018427387904 + np.arange(3) * 10**17, "i8", "4.61169e+18"),
    ("days since 9999-12-31", 4160.0 + np.arange(3) / 24, "f8", "4160"),
    ("days since 0000-01-01", 1e300 + np.arange(3) * 1e290, "f8", "1e+300"),    # no usable date
])
def test_time_values_out_of_range_are_named(tmp_path, units, values, dtype, shown):
    path = tmp_path / "far.nc"
    write_tiny(path, time_style="time")
    _set_time(path, units, values, dtype)
    with pytest.raises(UserError, match=rf"far.nc: variable time: value {re.escape(shown)} \({re.escape(units)}\) is out of range"):
        read_fvcom(path)


@pytest.mark.parametrize(("days", "units", "shown"), [
    (2147483638, None, "2147483638 days + 0 ms since 1858-11-17"),
    (-2147483638, None, "-2147483638 days + 0 ms since 1858-11-17"),
    (60453, "days since 9999-12-31 00:00:00", "60453 days + 0 ms since 9999-12-31"),
])
def test_itime_out_of_range_is_named(tmp_path, days, units, shown):
    path = tmp_path / "far_itime.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["Itime"][:] = days + np.arange(3)
        ds["Itime2"][:] = 0
        if units:
            ds["Itime"].units = units
    with pytest.raises(UserError, match=rf"far_itime.nc: variables Itime/Itime2: record 0 \({re.escape(shown)}\) is out of range"):
        read_fvcom(path)


@pytest.mark.parametrize(("name", "units"), [("time", np.array([1, 2])), ("Itime", np.array([1, 2])),
                                             ("Itime", "days since 2020-13-45"),
                                             ("Itime", "days since 1858/11/17 00:00:00")])
def test_time_units_that_are_not_a_text_with_a_date_are_named(tmp_path, name, units):
    path = tmp_path / "units.nc"
    write_tiny(path, time_style="time" if name == "time" else "itime")
    with netCDF4.Dataset(path, "a") as ds:
        ds[name].units = units
    with pytest.raises(UserError, match=rf"units.nc: variable {name}: expected units like 'days since"):
        read_fvcom(path)


@pytest.mark.parametrize(("x", "y", "bad"), [(np.array([1.0, 2.0]), 3.0, "x"), (np.nan, 3.0, "x"),
                                             (1.0, np.inf, "y"), ("abc", "def", "x")])
def test_a_source_attribute_that_is_not_one_finite_number_is_named(tiny, x, y, bad):
    path, _ = tiny
    with netCDF4.Dataset(path, "a") as ds:
        ds.nestsearch_source_x, ds.nestsearch_source_y = 100.0, 200.0
    assert read_fvcom(path).model_source == (100.0, 200.0)
    with netCDF4.Dataset(path, "a") as ds:
        ds.nestsearch_source_x, ds.nestsearch_source_y = x, y
    with pytest.raises(UserError, match=rf"tiny.nc: attribute nestsearch_source_{bad} = .*: expected a finite number"):
        open_tiny(path)


@pytest.mark.parametrize("days", [[4160.0, 4160.0, 4160.0], [4160.0, 4160.0, 4160.00048828125]])
def test_float32_records_that_do_not_increase_are_refused_not_put_on_a_grid(tmp_path, days):
    """The float32 grid undoes rounding of increasing times; equal records are the file's own."""
    path = tmp_path / "dup32.nc"
    write_tiny(path, time_style="time32")
    with netCDF4.Dataset(path, "a") as ds:
        ds["time"].units = "days since 2013-01-01"
        ds["time"][:] = days
    with pytest.raises(UserError, match=r"dup32.nc: variable time: record times must increase strictly "
                                        r"\(records 0 and 1 are 4160 and 4160 days since 2013-01-01"):
        read_fvcom(path)


@pytest.mark.parametrize("bad", [1.5, np.nan])
def test_node_numbers_that_are_not_whole_are_named(tmp_path, bad):
    good = tmp_path / "good.nc"
    write_tiny(good)
    with netCDF4.Dataset(good) as ds:
        nv, dims = ds["nv"][:].astype(float), ds["nv"].dimensions
    path = tmp_path / "nv_float.nc"
    write_tiny(path, drop=("nv",))
    nv[0, 0] = bad
    with netCDF4.Dataset(path, "a") as ds:
        ds.createVariable("nv", "f8", dims)[:] = nv
    with pytest.raises(UserError, match=r"nv_float.nc: nv holds values that are not whole node numbers"):
        read_fvcom(path)


def test_node_coordinates_beyond_the_earth_are_named(tmp_path):
    path = tmp_path / "far.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["x"][0] = 1e300
    with pytest.raises(UserError, match=r"far.nc: node coordinates x/y reach 1e\+300 m; at most 1e\+08 m"):
        read_fvcom(path)
    path = tmp_path / "lat.nc"
    write_tiny(path, coords="lonlat")
    with netCDF4.Dataset(path, "a") as ds:
        ds["lat"][0] = 138.0
    with pytest.raises(UserError, match=r"lat.nc: lat reaches 138 degrees; expected -90..90"):
        read_fvcom(path)


def test_a_placement_scale_beyond_its_range_is_named(tiny):
    path, _ = tiny
    with pytest.raises(UserError, match=r"scale_xy = 1e\+300: expected 0.0001 to 10000"):
        open_tiny(path, scale_xy=1e300)


def test_float32_records_faster_than_its_resolution_are_put_on_their_grid(tmp_path):
    """Five-minute output as float32 MJD days (about 337 s apart): neighbouring records round to
    the same value, but ten hours of them tell the interval, so they are kept, on their grid."""
    from sim.fvcom import _record_times

    path = tmp_path / "five_min32.nc"
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("time", 121)
        tv = ds.createVariable("time", "f4", ("time",))
        tv.units = "days since 1858-11-17 00:00:00"
        tv[:] = (58000.0 + np.arange(121) * 300.0 / 86400.0).astype(np.float32)
    with netCDF4.Dataset(path) as ds:
        assert np.any(np.diff(ds["time"][:]) == 0)  # as stored, some records are equal
        rel, _ = _record_times(ds, path)
    np.testing.assert_allclose(rel, np.arange(121) * 300.0, atol=1e-6)


@pytest.mark.parametrize("step_s", [120.0, 180.0])
def test_float32_output_every_few_minutes_is_put_on_its_grid(tmp_path, step_s):
    """Two- and three-minute output is not one of the usual intervals: its whole minutes are."""
    from sim.fvcom import _record_times

    path = tmp_path / "few_min32.nc"
    n = int(3 * 3600 / step_s) + 1
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("time", n)
        tv = ds.createVariable("time", "f4", ("time",))
        tv.units = "days since 1858-11-17 00:00:00"
        tv[:] = (58000.0 + np.arange(n) * step_s / 86400.0).astype(np.float32)
    with netCDF4.Dataset(path) as ds:
        rel, _ = _record_times(ds, path)
    np.testing.assert_allclose(rel, np.arange(n) * step_s, atol=1e-6)


def test_float32_records_on_no_grid_are_refused_naming_float32(tmp_path):
    from sim.fvcom import _record_times

    path = tmp_path / "ragged32.nc"
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("time", 40)
        tv = ds.createVariable("time", "f4", ("time",))
        tv.units = "days since 1858-11-17 00:00:00"
        offsets = np.cumsum(np.r_[0.0, np.tile([100.0, 500.0, 50.0, 700.0], 10)[:39]])
        tv[:] = (58000.0 + offsets / 86400.0).astype(np.float32)
    with netCDF4.Dataset(path) as ds, pytest.raises(UserError, match="float32.*not on a regular grid.*Itime"):
        _record_times(ds, path)


def test_idealized_runs_itime_in_days_since_0_is_model_time(tmp_path):
    """FVCOM without real-world time writes Itime/Itime2 as "days since 0.0": no date, model days."""
    path = tmp_path / "ideal.nc"
    write_tiny(path, time_style="itime")
    with netCDF4.Dataset(path, "a") as ds:
        ds["Itime"].units = "days since 0.0"
        ds["Itime"][:] = [0, 0, 0]
        ds["Itime2"][:] = [0, 3_600_000, 7_200_000]
    data = read_fvcom(path)
    np.testing.assert_allclose(data.record_s, [0.0, STEP_S, 2 * STEP_S])
    assert data.start is None


def test_a_repeated_record_late_in_the_file_is_named(tmp_path):
    path = tmp_path / "dup.nc"
    write_tiny(path, time_style="itime")
    with netCDF4.Dataset(path, "a") as ds:
        ds["Itime2"][2] = ds["Itime2"][1]
    with pytest.raises(UserError, match=r"record 2 is at 3600 s after the first, record 1 at 3600 s"):
        read_fvcom(path)


def test_empty_records_before_the_first_with_data_are_named_as_such(tmp_path):
    path = tmp_path / "late_start.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["DYE"][0] = np.full(ds["DYE"].shape[1:], np.nan)
    with pytest.raises(UserError, match=r"no data at record\(s\) 0 of 3 .*before the first record that does \(1\)"):
        read_fvcom(path)


def test_bathymetry_missing_on_land_is_land_and_missing_under_data_is_refused(tmp_path):
    path = tmp_path / "land_h.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds["h"][0] = np.nan               # node 1: a corner, land
        ds["DYE"][:, :, 0] = np.nan       # and the variable holds nothing there either
    data = read_fvcom(path)
    assert np.isfinite(data.h).all() and any("missing at 1 node(s)" in n and "(land)" in n for n in data.notes)
    with netCDF4.Dataset(path, "a") as ds:
        ds["h"][5] = np.nan               # node 6: under data
    with pytest.raises(UserError, match=r"h \(bathymetry\) is missing at 1 node\(s\) .* where 'DYE' has data "
                                        r"\(node numbers, 1-based: 6\)"):
        read_fvcom(path)


def test_x_y_that_miss_the_region_while_lon_lat_reach_it_get_the_coordinates_advice(tmp_path):
    import types

    from autonomy.geo import LocalFrame
    from autonomy.search.geometry import Region
    from sim.worlds import coverage_warning

    path = tmp_path / "offset_xy.nc"
    write_tiny(path, coords="xy+lonlat")  # lon/lat put the mesh 2-2.3 km east of ORIGIN
    with netCDF4.Dataset(path, "a") as ds:
        ds["x"][:] = ds["x"][:] + 40_000.0  # a local grid of its own: 40 km off as mission metres
    plume = open_tiny(path)
    mission = types.SimpleNamespace(
        path="m.toml", frame=LocalFrame(*ORIGIN), start=(2100.0, 100.0),
        region=Region([(1900.0, 0.0), (2500.0, 0.0), (2500.0, 400.0), (1900.0, 400.0)]),
        search=types.SimpleNamespace(profile_min_depth=0.5, profile_max_depth=5.0))
    warning = coverage_warning(mission, plume)
    assert warning is not None and 'coordinates = "lonlat"' in warning
    assert coverage_warning(mission, open_tiny(path, coordinates="lonlat")) is None  # and that is the cure


def test_a_file_too_big_for_the_memory_left_is_refused_naming_its_size(tmp_path, monkeypatch):
    import sim.fvcom as fv

    path = tmp_path / "big.nc"
    write_tiny(path)
    monkeypatch.setattr(fv, "available_memory_bytes", lambda: 1000)  # 1 kB left
    with pytest.raises(UserError, match=r"'DYE' is 3 x 4 x 16 values .* 18 triangles.*ncks"):
        read_fvcom(path)
    monkeypatch.setattr(fv, "available_memory_bytes", lambda: None)  # unknown: read, and fail as it may

    def out_of_memory(*args):
        raise MemoryError

    monkeypatch.setattr(fv, "_read_open", out_of_memory)
    with pytest.raises(UserError, match="not enough memory to read this FVCOM file"):
        read_fvcom(path)


def test_the_memory_left_is_read_from_the_system():
    from sim.fvcom import available_memory_bytes

    free = available_memory_bytes()
    if Path("/proc/meminfo").exists():  # Linux: MemAvailable is there to read
        assert free is not None and 2**20 < free < 2**50
    else:
        assert free is None or free > 0


# -- real FVCOM output ----------------------------------------------------------------------

needs_sfbofs = pytest.mark.skipif(not SFBOFS.is_file(), reason=f"real FVCOM sample absent: {SFBOFS} "
                                  "(shared/data/fvcom/sfbofs_subset.nc beside the project)")


@pytest.fixture(scope="module")
def sfbofs():
    with netCDF4.Dataset(SFBOFS) as ds:
        raw = {k: np.ma.filled(ds[k][:].astype(float), np.nan) for k in ("temp", "siglay", "h", "zeta", "nv")}
    origin = (37.8539, -122.5248)
    plume = open_fvcom_plume({"kind": "fvcom", "file": str(SFBOFS), "variable": "temp", "time_outside": "clamp"},
                             ROOT / "trees", origin)
    return plume, raw


@needs_sfbofs
def test_sfbofs_values_at_nodes_and_layers(sfbofs):
    plume, raw = sfbofs
    rng = np.random.default_rng(0)
    nodes = rng.choice(len(raw["h"]), 25, replace=False)
    for t in (0, 4, 9):
        for k in (0, 7, 19):
            z = -raw["siglay"][k, nodes] * (raw["h"][nodes] + raw["zeta"][t, nodes])
            got = plume.sample(t * 3600.0, plume.node_xy[nodes, 0], plume.node_xy[nodes, 1], z)
            np.testing.assert_allclose(got, raw["temp"][t, k, nodes], rtol=1e-6)


@needs_sfbofs
def test_sfbofs_centroid_mean_and_mid_time(sfbofs):
    plume, raw = sfbofs
    tris = raw["nv"].T.astype(int) - 1
    for tri in (0, 100, 500, 902):
        nodes = tris[tri]
        cx, cy = plume.node_xy[nodes].mean(axis=0)
        got = float(plume.sample(2 * 3600.0, cx, cy, 0.001))   # above every top-layer centre
        assert got == pytest.approx(raw["temp"][2, 0, nodes].mean(), rel=1e-6)
        a, b = raw["temp"][2, 0, nodes].mean(), raw["temp"][3, 0, nodes].mean()
        mid = float(plume.sample(2.5 * 3600.0, cx, cy, 0.001))
        assert min(a, b) - 1e-9 <= mid <= max(a, b) + 1e-9
        assert mid == pytest.approx(0.5 * (a + b), rel=1e-6)
    np.testing.assert_allclose(plume.record_s, np.arange(10) * 3600.0)


def test_the_fvcom_reader_carries_the_models_depth_mean_current():
    """Currents from the file reach the vehicle (and the moth baseline): ua/va on elements."""
    from autonomy.config import load_mission
    from sim.worlds import attach_world

    m = load_mission(Path(__file__).resolve().parent.parent / "trees" / "chesapeake_2019.toml")
    field = attach_world(m)
    ce, cn = field.current(3600.0, 800.0, 700.0, 3.0)
    assert 0.0 < math.hypot(ce, cn) < 1.0
    assert field.current(3600.0, -5000.0, -5000.0, 3.0) == (0.0, 0.0)   # outside the mesh
    later = field.current(3600.0 + 6 * 3600.0, 800.0, 700.0, 3.0)
    assert later != (ce, cn)                                            # the tide turns


def test_the_full_scale_axial_mission_is_sized_for_its_world():
    from autonomy.config import load_mission
    from sim.worlds import attach_world

    m = load_mission(Path(__file__).resolve().parent.parent / "trees" / "axial_full_scale.toml")
    attach_world(m)
    x, y, depth = m.true_source_3d()
    assert (x, y) == (5000.0, 6000.0)
    assert 1250.0 <= depth <= 1400.0                       # 100-250 m above a ~1,500 m seafloor
    assert m.search.profile_min_depth <= depth <= m.search.profile_max_depth
    assert m.region.contains(*m.start) and m.safety.timeout_s >= 24 * 3600


@pytest.mark.parametrize("levels", ["siglev", "siglev_center", "none"])
def test_a_layered_current_is_averaged_by_layer_thickness_as_fvcom_forms_ua(tmp_path: Path, levels: str):
    """u/v on layers of unequal thickness: the depth mean weights each layer by its thickness
    (FVCOM's ua), read from siglev on nodes or siglev_center on elements; equal weights without."""
    path = tmp_path / "layered.nc"
    g = write_tiny(path)
    lev = np.array([0.0, -0.1, -0.3, -0.6, -1.0])           # layers 0.1, 0.2, 0.3 and 0.4 of the column
    per_layer = np.array([0.1, 0.2, 0.3, 0.4])               # m/s east, faster toward the bottom
    with netCDF4.Dataset(path, "a") as ds:
        ds.variables["u"][:] = np.broadcast_to(per_layer[None, :, None], (3, 4, len(g["tris"])))
        ds.createVariable("v", "f4", ("time", "siglay", "nele"))[:] = -0.05
        if levels == "siglev":
            ds.createVariable("siglev", "f4", ("siglev", "node"))[:] = np.repeat(lev[:, None], len(g["x"]), 1)
        elif levels == "siglev_center":
            ds.createVariable("siglev_center", "f4", ("siglev", "nele"))[:] = np.repeat(lev[:, None], len(g["tris"]), 1)
    east, north = open_tiny(path).current(0.0, 66.0, 33.0, 1.0)
    expected = 0.25 if levels == "none" else float((per_layer * -np.diff(lev)).sum())   # 0.30 weighted
    assert east == pytest.approx(expected, rel=1e-5)
    assert north == pytest.approx(-0.05, rel=1e-5)


def test_the_fvcom_command_says_what_the_reader_makes_of_a_file(tmp_path, capsys):
    from autonomy.cli import main

    path = tmp_path / "tiny.nc"
    write_tiny(path, coords="lonlat")
    assert main(["fvcom", str(path)]) == 0
    out = capsys.readouterr().out
    assert "mesh: 16 nodes, 18 triangles, placed by lon/lat" in out
    assert "layers: 4 (sigma)" in out and "time: 3 record(s) from 2020-01-01 06:00:00, 2.00 h" in out
    assert "variables a mission may name: DYE" in out and 'kind = "fvcom"' in out and f'file = "{path}"' in out
    lat = float(out.split("origin = { lat = ")[1].split(",")[0])
    assert abs(lat - ORIGIN[0]) < 0.01  # the mesh's centre, near where write_tiny put it
    assert main(["fvcom", str(path), "--variable", "nope"]) == 2
    assert "no variable 'nope'" in capsys.readouterr().err


def test_siglay_in_metres_is_named_even_where_its_valid_range_masks_it(tmp_path):
    """FVCOM writes siglay with valid_min -1 and valid_max 0, so netCDF reads layer depths in
    metres as missing values: the error must still say what is wrong."""
    path = tmp_path / "metres.nc"
    write_tiny(path)
    with netCDF4.Dataset(path, "a") as ds:
        sig = ds["siglay"]
        sig.valid_min, sig.valid_max = np.float32(-1.0), np.float32(0.0)
        sig.set_auto_mask(False)
        sig[:] = sig[:] * 10.0
    with pytest.raises(UserError, match=r"siglay runs from -8.75 to -1.25, outside \[-1, 0\].*not sigma"):
        read_fvcom(path)
