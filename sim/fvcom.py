"""FVCOM output as a plume field: read any FVCOM netCDF, place it in the mission frame, sample it.

Reading (:func:`read_fvcom`) accepts what FVCOM writes: unstructured triangles (``nv``, 1-based),
sigma layers (``siglay``), bathymetry ``h`` and free surface ``zeta``, horizontal coordinates as
``x``/``y`` metres or ``lon``/``lat`` degrees (0-360 allowed), projected to the mission's local
frame about its origin. Time comes from ``Itime``/``Itime2`` when present,
else ``Times``, else ``time`` with its units. Any node variable can be read by name.

Placement (:class:`Placement`) applies the paper's transforms to the model: keep N layers of the
plume-bearing part of the column, flatten them to uniform layers over a given depth, scale x/y
about the model source and move that source to a chosen local position, and offset time.

Sampling (:class:`FvcomPlume`) is linear in the host triangle (barycentric), linear between sigma
layers at each node, and linear between records. Depth is measured down from the instantaneous
free surface (what a pressure sensor reads), so layer k at node n lies at
``-siglay[k, n] * (h[n] + zeta[n])`` below the surface. Inside the water column but above the
shallowest layer centre (or below the deepest) the nearest layer's value is used; above the
surface (z < 0), below the seabed (z > h + zeta) and outside the triangles the answer is NaN.
Outside the records' time span the mission's ``time_outside`` decides: ``clamp`` holds the first
or last record, ``loop`` wraps time around the span.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from functools import lru_cache
from pathlib import Path
from typing import SupportsFloat, cast, overload

import numpy as np
from numpy.typing import ArrayLike

from autonomy.errors import UserError, did_you_mean
from autonomy.geo import LocalFrame, wrap_longitude
from sim.mesh import TriangleLocator, bisect_interval

#: [plume] keys understood by ``kind = "fvcom"`` (see docs/plume-worlds.md)
FVCOM_KEYS = frozenset({"kind", "file", "variable", "coordinates", "sources"})
#: placement keys shared by ``kind = "fvcom"`` and ``kind = "synthetic"``
PLACEMENT_KEYS = frozenset({"time_outside", "time_offset_s", "scale_xy", "keep_layers", "plume_threshold",
                            "flatten_depth_m", "model_source", "source_at", "source_xy"})
TIME_OUTSIDE_CHOICES = ("clamp", "loop")
MJD_EPOCH = datetime(1858, 11, 17)


# ----------------------------------------------------------------------------------------------
# reading


@dataclass
class FvcomData:
    """One variable of an FVCOM file, as arrays (float64, NaN for missing).

    ``node_model`` (n_node, 2): x/y metres or lon/lat degrees, per ``coordinates`` ("xy" | "lonlat").
    ``triangles`` (n_tri, 3) 0-based. ``sigma_down`` (n_layer, n_node): -siglay, 0 at the surface,
    1 at the seabed. ``h`` (n_node,) m. ``zeta`` (n_time, n_node) m. ``values`` (n_time, n_layer,
    n_node); a 2-D variable gets one layer spanning the column. ``record_s`` (n_time,) seconds
    since the first record, whose date is ``start`` (None when the file's time has no usable date).
    ``model_source`` is the source position a nestsearch synthetic file records (model coordinates).
    """

    path: Path
    variable: str
    coordinates: str
    node_model: np.ndarray
    triangles: np.ndarray
    sigma_down: np.ndarray
    h: np.ndarray
    zeta: np.ndarray
    values: np.ndarray
    record_s: np.ndarray
    start: datetime | None = None
    model_source: tuple[float, float] | None = None
    attributes: dict = field(default_factory=dict)
    #: depth-averaged current on elements (n_time, n_tri), m/s: ua/va, else u/v averaged by layer thickness
    current_east: np.ndarray | None = None
    current_north: np.ndarray | None = None
    #: what the reader changed and a user should hear of (trailing records without data dropped)
    notes: list[str] = field(default_factory=list)
    #: (lon min, lon max, lat min, lat max) of the used nodes by the file's lon/lat, when it has
    #: them but ``coordinates`` placed the mesh by x/y
    unused_lonlat_extent: tuple[float, float, float, float] | None = None


def _inventory(ds) -> str:
    dims = ", ".join(f"{k}({len(v)})" for k, v in ds.dimensions.items()) or "none"
    variables = ", ".join(f"{k}{tuple(v.dimensions)}".replace("'", "") for k, v in ds.variables.items()) or "none"
    return f"it has dimensions: {dims}; variables: {variables}"


def _array(ds, name: str) -> np.ndarray:
    """Variable as float64 with NaN where masked/_FillValue."""
    data = ds.variables[name][:]
    if np.ma.isMaskedArray(data):
        return np.ma.filled(data.astype(np.float64), np.nan)
    return np.asarray(data, dtype=np.float64)


#: what to do with a file too big to read: said by every refusal for its size
CUT_FILE_ADVICE = "cut it to the records, layers and area the mission needs first (e.g. ncks -d time,0,11 IN OUT)"


def available_memory_bytes() -> int | None:
    """Bytes this process may still allocate: the system's MemAvailable, and under an address
    space limit (ulimit -v) what is left of it; None where neither can be read."""
    limits = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/status") as f:
                used = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
            limits.append(max(0, soft - used))
    except (ImportError, OSError, ValueError, StopIteration):
        pass
    return min(limits) if limits else None


#: bytes the placed field costs per triangle of its mesh beyond the values (the point locator,
#: the triangle lists), and per byte of float64 values (the values, their masks while read)
BYTES_PER_TRIANGLE, BYTES_PER_VALUE_BYTE = 1000, 1.5


def _read_values(ds, name: str, path: Path, n_triangles: int) -> np.ndarray:
    """A record variable as float64 with NaN where masked, read one record at a time, so that it
    costs its own size and one record's; refused, naming the sizes, when the field placed from
    it (its values and a mesh of ``n_triangles``) would need more than this process can allocate."""
    var = ds.variables[name]
    shape = tuple(int(n) for n in var.shape)
    size = 8 * int(np.prod(shape, dtype=np.int64))
    need = BYTES_PER_VALUE_BYTE * size + BYTES_PER_TRIANGLE * n_triangles
    free = available_memory_bytes()
    if free is not None and need > free:
        raise UserError(f"{path}: variable {name!r} is {' x '.join(map(str, shape))} values ({size / 2**30:.1f} GiB as "
                        f"float64) on {n_triangles} triangles, about {need / 2**30:.1f} GiB to read and place, and this "
                        f"process can allocate about {free / 2**30:.1f} GiB more: {CUT_FILE_ADVICE}")
    out = np.empty(shape, dtype=np.float64)
    for k in range(shape[0]):
        out[k] = np.ma.filled(np.ma.asarray(var[k], dtype=np.float64), np.nan)
    return out


#: record intervals (s) a model's output is written at, for rebuilding float32 times
_OUTPUT_STEPS_S = (1.0, 60.0, 300.0, 600.0, 900.0, 1200.0, 1800.0, 3600.0, 7200.0, 10800.0, 21600.0, 43200.0, 86400.0)


#: m: the largest model x/y accepted (the Earth's circumference is 4e7 m)
MAX_MODEL_XY_M = 1e8


def _snap_float32_times(rel: np.ndarray, quantum_s: float) -> np.ndarray:
    """Record times (s since the first) read from float32 ``time``, rebuilt on their regular grid.

    float32 keeps about 7 digits, so MJD days come in steps of about 337 s. When the records lie on
    a regular grid of a usual output interval to within that step, the grid is returned; otherwise
    the times as read. ``rel`` must not decrease, and where records are equal (rounded together)
    must span several of those steps (the caller refuses others): a grid is never made up from
    records that do not tell the interval."""
    step_est = (rel[-1] - rel[0]) / (len(rel) - 1)
    usual = sorted(_OUTPUT_STEPS_S, key=lambda s: abs(s - step_est))
    whole = round(step_est / 60.0) * 60.0  # failing those, any whole minutes (2 or 3 min output, ...)
    for step in usual + ([whole] if whole > 0 else []):
        grid = rel[0] + step * np.arange(len(rel))
        if np.all(np.abs(grid - rel) <= quantum_s):
            return grid
    return rel


def _itime_epoch(units: object) -> datetime | None:
    """Itime's reference date: the date after "since" in its ``units``, MJD's (1858-11-17) when
    they name none; None when they are not text or their date cannot be read (never silently
    the MJD epoch)."""
    if not isinstance(units, str):
        return None
    if "since" not in units.lower():
        return MJD_EPOCH
    m = re.search(r"since\s+(\d{4}-\d{1,2}-\d{1,2})", units)
    try:
        return datetime.fromisoformat(m.group(1)) if m else None
    except ValueError:
        return None


#: the dates a record may have (Python's datetime holds years 1-9999)
_FIRST_DATE, _LAST_DATE = datetime(1, 1, 2), datetime(9999, 12, 31)


def _first_out_of_range(seconds: np.ndarray, ref: datetime | None) -> int | None:
    """Index of the first time (s after ``ref``) whose date falls outside years 1-9999 (or that is
    NaN), else None. Without a reference date, offsets longer than that whole span are out."""
    if ref is None:
        hi = (_LAST_DATE - _FIRST_DATE).total_seconds()
        lo = -hi
    else:
        lo, hi = (_FIRST_DATE - ref).total_seconds(), (_LAST_DATE - ref).total_seconds()
    bad = np.flatnonzero(~((seconds >= lo) & (seconds <= hi)))
    return int(bad[0]) if len(bad) else None


def _record_times(ds, path: Path) -> tuple[np.ndarray, datetime | None]:
    """Seconds since the first record, and the first record's date: Itime/Itime2, Times, or time."""
    v = ds.variables
    n = len(ds.dimensions["time"])
    if "Itime" in v and "Itime2" in v:
        raw_d, raw_ms = v["Itime"][:], v["Itime2"][:]
        bad = np.flatnonzero(np.ma.getmaskarray(raw_d).ravel() | np.ma.getmaskarray(raw_ms).ravel())
        if len(bad):
            raise UserError(f"{path}: variables Itime/Itime2 have no value at record(s) {bad.tolist()}")
        units = getattr(v["Itime"], "units", "")
        # FVCOM without real-world time (USE_REAL_WORLD_TIME false, an idealized run) writes
        # "days since 0.0": model days from the start, with no date
        ideal = isinstance(units, str) and re.search(r"since\s+0+(\.0*)?\s*$", units) is not None
        epoch = None if ideal else _itime_epoch(units)
        if epoch is None and not ideal:
            raise UserError(f"{path}: variable Itime: expected units like 'days since 1858-11-17 00:00:00' "
                            f"(or 'days since 0.0' for an idealized run), got {units!r}")
        i = _first_out_of_range(np.asarray(raw_d, dtype=np.float64).ravel() * 86400.0
                                + np.asarray(raw_ms, dtype=np.float64).ravel() / 1000.0, epoch)
        if i is not None:
            since = f"since {epoch:%Y-%m-%d}" if epoch is not None else "of model time"
            raise UserError(f"{path}: variables Itime/Itime2: record {i} ({raw_d.ravel()[i]} days + "
                            f"{raw_ms.ravel()[i]} ms {since}) is out of range: dates must "
                            "lie in years 1-9999")
        fd = np.asarray(raw_d, dtype=np.float64).ravel()
        if np.any(fd != np.round(fd)):  # FVCOM's Itime is whole days; some writers keep the fraction there
            ms = np.asarray(raw_ms, dtype=np.float64).ravel()
            rel = np.round((fd - fd[0]) * 86400.0 + (ms - ms[0]) / 1000.0, 3)
            return rel, None if epoch is None else epoch + timedelta(days=float(fd[0]), milliseconds=float(ms[0]))
        days = np.asarray(raw_d, dtype=np.int64).ravel()
        msec = np.asarray(raw_ms, dtype=np.int64).ravel()
        rel = (days - days[0]) * 86400.0 + (msec - msec[0]) / 1000.0
        return rel, None if epoch is None else epoch + timedelta(days=int(days[0]), milliseconds=int(msec[0]))
    if "Times" in v:
        raw = v["Times"][:]
        try:
            texts = [b"".join(np.ma.filled(row, b" ")).decode("ascii").strip() if raw.ndim == 2 else str(row)
                     for row in raw]
            stamps = [datetime.fromisoformat(s.replace("Z", "").replace(" ", "T")[:26]) for s in texts]
        except (ValueError, UnicodeDecodeError) as err:
            raise UserError(f"{path}: variable Times: expected YYYY-MM-DDThh:mm:ss.ffffff dates ({err})") from None
        rel = np.array([(s - stamps[0]).total_seconds() for s in stamps])
        return rel, stamps[0]
    if "time" in v:
        units = getattr(v["time"], "units", "")
        m = re.match(r"\s*(days|day|d|hours|hour|hrs|hr|h|minutes|minute|mins|min|seconds|second|secs|sec|s"
                     r"|milliseconds|millisecond|msecs|msec|ms)\s+since\s+(.+)", units.lower()) if isinstance(units, str) else None
        if not m:
            raise UserError(f"{path}: variable time: expected units like 'days since 1858-11-17 00:00:00', "
                            f"got {units!r}")
        unit = m.group(1)
        factor = 0.001 if unit.startswith("ms") or unit.startswith("milli") else {"d": 86400.0, "h": 3600.0, "m": 60.0, "s": 1.0}[unit[0]]
        t = _array(ds, "time").ravel()
        if not np.all(np.isfinite(t)):
            raise UserError(f"{path}: variable time has no value at record(s) {np.flatnonzero(~np.isfinite(t)).tolist()}")
        try:
            ref: datetime | None = datetime.fromisoformat(units[m.start(2):].strip().replace(" ", "T")[:19])
        except ValueError:
            ref = None
        with np.errstate(over="ignore"):
            i = _first_out_of_range(t * factor, ref)
        if i is not None:
            raise UserError(f"{path}: variable time: value {t[i]:g} ({units}) is out of range: dates must "
                            "lie in years 1-9999")
        rel = np.round((t - t[0]) * factor, 3)
        if v["time"].dtype == np.float32:
            # float32 rounding keeps the records' order, so a decrease is the file's. Equal values
            # are rounding only where records come faster than float32 resolves: then their span
            # must cover several steps of that resolution for the output interval to be read from it
            quantum = float(np.spacing(np.float32(np.abs(t).max()))) * factor
            steps = np.diff(t)
            back = np.flatnonzero(steps < 0)
            same = np.flatnonzero(steps == 0)
            if len(back) or (len(same) and rel[-1] - rel[0] < 4 * quantum):
                i = int(back[0] if len(back) else same[0])
                raise UserError(f"{path}: variable time: record times must increase strictly (records {i} and "
                                f"{i + 1} are {t[i]:.9g} and {t[i + 1]:.9g} {units}; float32 holds these to about "
                                f"{quantum:.3g} s)")
            if len(rel) > 2:
                rel = _snap_float32_times(rel, quantum)
            if len(rel) > 1 and np.any(np.diff(rel) <= 0):
                i = int(np.flatnonzero(np.diff(rel) <= 0)[0])
                raise UserError(f"{path}: variable time is float32, which holds these times to about {quantum:.3g} s, "
                                f"and its records are not on a regular grid (records {i} and {i + 1} read "
                                f"{t[i]:.9g} and {t[i + 1]:.9g} {units}); the exact times would come from Itime/Itime2 "
                                "or Times, which this file does not have")
        return rel, None if ref is None else ref + timedelta(seconds=float(t[0] * factor))
    if n == 1:
        return np.zeros(1), None
    raise UserError(f"{path}: no time variable (expected Itime+Itime2, Times or time); {_inventory(ds)}")


def _looks_like_hdf5(path: Path) -> bool:
    """Whether the file starts with the HDF5 signature (netCDF-4 files do)."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def read_fvcom(path: Path, variable: str = "DYE", coordinates: str = "auto") -> FvcomData:
    """Read ``variable`` and the grid from FVCOM output at ``path``; UserError on anything amiss.

    ``coordinates``: "xy" (use x/y metres), "lonlat" (use lon/lat degrees), or "auto"
    (:func:`_auto_coordinates`: x/y when present and not all zero, unless they are a map
    projection's and lon/lat are present).
    """
    import netCDF4

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: plume file does not exist")
    try:
        ds = netCDF4.Dataset(path, "r")
    except (OSError, RuntimeError, ValueError) as err:
        if _looks_like_hdf5(path):
            raise UserError(f"{path}: a netCDF-4 (HDF5) file that cannot be read ({err}): most likely truncated "
                            "or damaged, e.g. a copy or download that did not finish") from None
        raise UserError(f"{path}: not a readable netCDF file ({err}); expected FVCOM output") from None
    if ds.data_model in ("NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET"):
        # netCDF-3 reads past the end of a cut file as zeros/fill: check the data are all there
        from scipy.io import netcdf_file
        try:
            with netcdf_file(path, "r", mmap=True):
                pass
        except (ValueError, TypeError, OSError):
            ds.close()
            raise UserError(f"{path}: the netCDF file is truncated (it ends before its data do); "
                            "expected FVCOM output") from None
    try:
        ds.set_auto_mask(True)
        return _read_open(ds, path, variable, coordinates)
    except UserError:
        raise
    except MemoryError:
        free = available_memory_bytes()
        raise UserError(f"{path}: not enough memory to read this FVCOM file"
                        + (f" (about {free / 2**30:.1f} GiB left to this process)" if free is not None else "")
                        + f"; {CUT_FILE_ADVICE}") from None
    except (OSError, RuntimeError, ValueError, IndexError, KeyError) as err:
        raise UserError(f"{path}: could not read FVCOM data ({type(err).__name__}: {err}); "
                        "the file may be truncated or damaged") from None
    finally:
        ds.close()


#: x/y this far (m) from the mission frame's origin are a map projection's, not mission metres
PROJECTED_XY_M = 100_000.0


def _auto_coordinates(ds, has_xy: bool, has_ll: bool) -> str:
    """``coordinates = "auto"``: x/y metres when the file has them (non-zero), unless they are a
    map projection's (UTM and the like: more than 100 km from the origin, or a projection named in
    ``CoordinateProjection``) and the file also has usable lon/lat; else lon/lat."""
    v = ds.variables

    def usable(name: str) -> np.ndarray | None:
        a: np.ndarray = np.ma.filled(np.ma.asarray(v[name][:], dtype=float), np.nan).ravel()
        a = a[np.isfinite(a)]
        return a if len(a) and np.any(a != 0) else None

    x = usable("x") if has_xy else None
    y = usable("y") if has_xy else None
    lon = usable("lon") if has_ll else None
    if x is None:
        return "lonlat" if has_ll else "xy"
    if lon is None:
        return "xy"
    projection = str(getattr(ds, "CoordinateProjection", "")).lower()
    named = bool(projection) and not any(w in projection for w in ("none", "lonlat", "latlon", "longlat"))
    far = float(np.median(np.abs(x))) > PROJECTED_XY_M or (y is not None and float(np.median(np.abs(y))) > PROJECTED_XY_M)
    return "lonlat" if far or named else "xy"


def _read_open(ds, path: Path, variable: str, coordinates: str) -> FvcomData:
    dims, v = ds.dimensions, ds.variables
    # a (time, node) variable (a surface or depth-mean field) needs no sigma layers
    two_d = variable in v and tuple(v[variable].dimensions) == ("time", "node")
    layered = () if two_d else ("siglay",)
    missing = [f"dimension {d}" for d in ("node", "nele", *layered, "time") if d not in dims]
    missing += [f"variable {name}" for name in ("nv", *layered, "h") if name not in v]
    if missing:
        raise UserError(f"{path}: not FVCOM output: missing {', '.join(missing)}; {_inventory(ds)}")
    has_xy = "x" in v and "y" in v
    has_ll = "lon" in v and "lat" in v
    if coordinates == "auto":
        coordinates = _auto_coordinates(ds, has_xy, has_ll)
    if coordinates == "xy" and not has_xy or coordinates == "lonlat" and not has_ll:
        want = "x and y" if coordinates == "xy" else "lon and lat"
        raise UserError(f"{path}: not FVCOM output: no node coordinates ({want}); {_inventory(ds)}")
    if variable not in v:
        node_vars = sorted(k for k, var in v.items() if var.dimensions[-1:] == ("node",) and "time" in var.dimensions)
        same = [k for k in node_vars if k.lower() == str(variable).lower()]  # names are case-sensitive
        hint = f" (did you mean {same[0]}?)" if same else did_you_mean(variable, node_vars)
        raise UserError(f"{path}: no variable {variable!r}{hint}; node variables in this file: "
                        f"{', '.join(node_vars) or 'none'}; {_inventory(ds)}")
    var = v[variable]
    vdims = tuple(var.dimensions)
    if vdims not in (("time", "siglay", "node"), ("time", "node"), ("time", "node", "siglay")):
        node_vars = sorted(k for k, x in v.items() if x.dimensions[-1:] == ("node",) and "time" in x.dimensions)
        raise UserError(f"{path}: variable {variable!r} has dimensions {vdims}; expected (time, siglay, node) "
                        f"or (time, node); node variables in this file: {', '.join(node_vars) or 'none'}")

    n_node, n_time = len(dims["node"]), len(dims["time"])
    n_layer = len(dims["siglay"]) if "siglay" in dims else 1
    if n_time == 0:
        raise UserError(f"{path}: no time records")
    if coordinates == "xy":
        node_model = np.column_stack([_array(ds, "x"), _array(ds, "y")])
    else:
        node_model = np.column_stack([wrap_longitude(_array(ds, "lon")), _array(ds, "lat")])
    if node_model.shape != (n_node, 2):
        raise UserError(f"{path}: node coordinates ({coordinates}) have shape {node_model.shape}; expected ({n_node}, 2)")

    raw_nv = np.ma.filled(np.ma.asarray(v["nv"][:], dtype=np.float64), np.nan)
    if not np.all(np.isfinite(raw_nv)) or np.any(raw_nv != np.round(raw_nv)):
        raise UserError(f"{path}: nv holds values that are not whole node numbers (missing, NaN or fractional)")
    nv = raw_nv.astype(np.int64)
    if nv.ndim != 2 or 3 not in nv.shape:
        raise UserError(f"{path}: nv has shape {nv.shape}; expected (three, nele)")
    nv_dims = tuple(v["nv"].dimensions)
    if nv_dims[-1:] == ("three",) or nv_dims[:1] == ("nele",) or (nv.shape[1] == 3 and nv.shape[0] != 3):
        triangles = nv - 1          # (nele, three): some writers store it transposed
    else:
        triangles = nv.T - 1        # FVCOM's (three, nele)
    if triangles.min() < 0 or triangles.max() >= n_node:
        raise UserError(f"{path}: nv holds node numbers outside 1..{n_node} (FVCOM's nv is 1-based)")
    used = np.zeros(n_node, dtype=bool)
    used[triangles.ravel()] = True          # nodes no triangle references may hold anything (fill, NaN)
    used_nodes = node_model[used]
    if not np.all(np.isfinite(used_nodes)):
        raise UserError(f"{path}: node coordinates ({coordinates}) are missing at nodes the triangles use")
    if coordinates == "xy":
        reach = float(np.abs(used_nodes).max())
        if reach > MAX_MODEL_XY_M:
            raise UserError(f"{path}: node coordinates x/y reach {reach:.3g} m; at most {MAX_MODEL_XY_M:.0e} m "
                            f"from the model's origin (limit MAX_MODEL_XY_M, past the Earth's size)")
        if reach == 0:
            raise UserError(f"{path}: x and y are all zero: no usable node coordinates"
                            + (" (the file has lon/lat: coordinates = \"lonlat\")" if has_ll else ""))
    elif (lat_reach := float(np.abs(used_nodes[:, 1]).max())) > 90.0:
        raise UserError(f"{path}: lat reaches {lat_reach:.6g} degrees; expected -90..90")
    node_model[~used] = used_nodes[0]  # park unused nodes on a used one (keeps extents, grids sane)

    if "siglay" in v:
        siglay = _array(ds, "siglay")
        if siglay.ndim == 1:
            siglay = np.repeat(siglay[:, None], n_node, axis=1)
        if siglay.shape == (n_node, n_layer) and n_node != n_layer and tuple(v["siglay"].dimensions) == ("node", "siglay"):
            siglay = siglay.T
        if siglay.shape == (n_layer, n_node):
            siglay[:, ~used] = siglay[:, used][:, :1]
        if siglay.shape != (n_layer, n_node):
            raise UserError(f"{path}: siglay has shape {siglay.shape}; expected (siglay, node) = ({n_layer}, {n_node})")
        if not np.all(np.isfinite(siglay)):
            var = ds.variables["siglay"]
            var.set_auto_mask(False)  # values outside valid_min/valid_max read as missing
            raw = np.asarray(var[:], dtype=float)
            var.set_auto_mask(True)
            if np.all(np.isfinite(raw)) and (raw.min() < -1.0 - 1e-6 or raw.max() > 1e-6):
                raise UserError(f"{path}: siglay runs from {raw.min():.4g} to {raw.max():.4g}, outside [-1, 0] "
                                "(and its valid_min/valid_max): layer depths in metres are not sigma")
            raise UserError(f"{path}: siglay has missing values; expected sigma levels in [-1, 0] at every node")
        lo, hi = float(siglay[:, used].min()), float(siglay[:, used].max())
        if lo < -1.0 - 1e-6 or hi > 1e-6:
            raise UserError(f"{path}: siglay runs {lo:.6g}..{hi:.6g}; sigma layers lie in [-1, 0] (0 the surface, "
                            "-1 the seabed), so these are not sigma (depths in metres, or a scaled coordinate?)")
        sigma_down = -siglay
        if np.any(np.diff(sigma_down, axis=0) <= 0):
            raise UserError(f"{path}: siglay must decrease from the surface layer (index 0) to the bottom")
    else:  # a (time, node) variable: one layer, any depth
        sigma_down = np.full((1, n_node), 0.5)
    h = _array(ds, "h").ravel()
    if h.shape != (n_node,):
        raise UserError(f"{path}: h (bathymetry) has shape {h.shape}; expected ({n_node},), one per node")
    no_h = used & ~np.isfinite(h)  # settled once the variable is read: land where it is empty too
    if no_h.all():
        raise UserError(f"{path}: h (bathymetry) is missing at every node the triangles use")
    if not np.any(h[used & ~no_h] > 0):
        raise UserError(f"{path}: h (bathymetry) is {float(h[used & ~no_h].max()):.6g} m or less at every node the triangles "
                        "use; FVCOM's h is the depth of the seabed below the reference level, positive down (a file "
                        "with positive-up elevations needs h = -elevation)")
    h = np.where(used & ~no_h, h, h[used & ~no_h][0])
    if "zeta" in v and tuple(v["zeta"].dimensions) != ("time", "node"):
        raise UserError(f"{path}: zeta has dimensions {tuple(v['zeta'].dimensions)}; expected (time, node)")
    zeta = _array(ds, "zeta") if "zeta" in v else np.zeros((n_time, n_node))
    zeta = np.where(np.isfinite(zeta), zeta, 0.0).reshape(n_time, n_node)

    values = _read_values(ds, variable, path, len(triangles))
    if vdims == ("time", "node", "siglay"):  # a writer that kept Fortran's order of the last two
        values = values.transpose(0, 2, 1)
    if not np.any(np.isfinite(values)):
        raise UserError(f"{path}: variable {variable!r} holds no data (all NaN or _FillValue)")
    if no_h.any():
        wet = np.isfinite(values).reshape(n_time, -1, n_node).any(axis=(0, 1))  # any data at a node, ever
        bad = np.flatnonzero(no_h & wet)
        if len(bad):
            raise UserError(f"{path}: h (bathymetry) is missing at {len(bad)} node(s) the triangles use where "
                            f"{variable!r} has data (node numbers, 1-based: {', '.join(str(i + 1) for i in bad[:5])}"
                            f"{', ...' if len(bad) > 5 else ''})")
        notes_h = (f"{path}: h (bathymetry) is missing at {int(no_h.sum())} node(s) where {variable!r} holds no data "
                   "either (land): readings there are missing data")
    else:
        notes_h = None
    if values.ndim == 2:
        values = values[:, None, :]
        sigma_down = np.full((1, n_node), 0.5)
    values = np.ascontiguousarray(values.reshape(n_time, -1, n_node))

    record_s, start = _record_times(ds, path)
    if len(record_s) != n_time:
        raise UserError(f"{path}: {len(record_s)} record times for {n_time} records")
    if n_time > 1 and np.any(np.diff(record_s) <= 0):
        i = int(np.flatnonzero(np.diff(record_s) <= 0)[0])
        raise UserError(f"{path}: record times must increase strictly: record {i + 1} is at {record_s[i + 1]:g} s "
                        f"after the first, record {i} at {record_s[i]:g} s"
                        + (f" ({start + timedelta(seconds=float(record_s[i + 1])):%Y-%m-%d %H:%M:%S} "
                           f"against {start + timedelta(seconds=float(record_s[i])):%Y-%m-%d %H:%M:%S})"
                           if start is not None else ""))
    notes: list[str] = [notes_h] if notes_h else []
    empty = np.array([not np.isfinite(values[k][:, used]).any() for k in range(n_time)])
    if empty.any():  # all records empty was refused above
        first, last = int(np.flatnonzero(~empty)[0]), int(np.flatnonzero(~empty)[-1])
        if first > 0:
            raise UserError(f"{path}: variable {variable!r} holds no data at record(s) {_records(np.arange(first))} of "
                            f"{n_time} (all NaN or _FillValue), before the first record that does ({first}); the plume "
                            f"cannot be read there: drop those records (e.g. ncks -d time,{first}, IN OUT)")
        inner = np.flatnonzero(empty[:last])
        if len(inner):
            raise UserError(f"{path}: variable {variable!r} holds no data at record(s) {_records(inner)} of {n_time} "
                            "(all NaN or _FillValue) between records that do; the plume cannot be read across them")
        notes.append(f"{path}: variable {variable!r} holds no data at records {_records(np.arange(last + 1, n_time))} of "
                     f"{n_time} (never written?); the plume ends at record {last}, "
                     f"{(record_s[last] - record_s[0]) / 3600:.2f} h after the first")
        n_time = last + 1
        values, zeta, record_s = values[:n_time], zeta[:n_time], record_s[:n_time]
    attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
    model_source = None
    if "nestsearch_source_x" in attrs and "nestsearch_source_y" in attrs:
        model_source = (_finite_attribute(attrs, "nestsearch_source_x", path),
                        _finite_attribute(attrs, "nestsearch_source_y", path))
    cur_e, cur_n = _depth_mean_current(ds, len(dims["time"]), triangles)
    if cur_e is not None and cur_n is not None:
        cur_e, cur_n = cur_e[:n_time], cur_n[:n_time]
    lonlat_extent = None
    if coordinates == "xy" and has_ll:
        lon = wrap_longitude(_array(ds, "lon").ravel())[used]
        lat = _array(ds, "lat").ravel()[used]
        if np.isfinite(lon).any() and np.isfinite(lat).any():
            lonlat_extent = (float(np.nanmin(lon)), float(np.nanmax(lon)), float(np.nanmin(lat)), float(np.nanmax(lat)))
    return FvcomData(path, variable, coordinates, node_model, triangles, sigma_down, h, zeta, values,
                     np.asarray(record_s, dtype=float), start, model_source, attrs, cur_e, cur_n, notes,
                     lonlat_extent)


def _records(idx: np.ndarray) -> str:
    """Record indices as text, runs joined: 3, 7-9."""
    parts, k = [], 0
    while k < len(idx):
        j = k
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1:
            j += 1
        parts.append(f"{idx[k]}" if j == k else f"{idx[k]}-{idx[j]}")
        k = j + 1
    return ", ".join(parts)


def _finite_attribute(attrs: dict, name: str, path: Path) -> float:
    """Global attribute ``name`` as a float; UserError unless it is one finite number."""
    a = np.asarray(attrs[name])
    if a.size != 1 or a.dtype.kind not in "iuf" or not np.isfinite(a).all():
        raise UserError(f"{path}: attribute {name} = {a.tolist()!r}: expected a finite number")
    return float(a.ravel()[0])


def _depth_mean_current(ds, n_time: int, triangles: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """ua/va (time, nele), else u/v (time, siglay, nele) averaged over the water column, each layer
    weighted by its thickness (from ``siglev_center`` or ``siglev``, as FVCOM forms ua/va; equal
    weights when neither is usable); None when absent."""
    v = ds.variables
    n_tri = len(triangles)
    for east, north in (("ua", "va"), ("u", "v")):
        if east in v and north in v and v[east].dimensions[-1:] == ("nele",):
            try:
                e, n = _array(ds, east), _array(ds, north)
            except Exception:  # noqa: BLE001 -- an unreadable current is no reason to refuse the plume
                return None, None
            if e.ndim == 3 and e.shape == n.shape:
                w = _layer_thickness_on_elements(ds, e.shape[1], triangles)
                e, n = _weighted_layer_mean(e, w), _weighted_layer_mean(n, w)
            if e.shape == (n_time, n_tri) and n.shape == (n_time, n_tri):
                return np.where(np.isfinite(e), e, 0.0), np.where(np.isfinite(n), n, 0.0)
    return None, None


def _layer_thickness_on_elements(ds, n_layer: int, triangles: np.ndarray) -> np.ndarray | None:
    """Each layer's thickness as a fraction of the column, (n_layer, n_tri), from ``siglev_center``
    (siglev, nele), else ``siglev`` (siglev, node) or (siglev,) averaged over each element's nodes;
    None when the layers are equal or neither gives n_layer + 1 finite, decreasing levels."""
    v = ds.variables
    n_tri = len(triangles)
    for name, on_nodes in (("siglev_center", False), ("siglev", True)):
        if name not in v:
            continue
        try:
            lev = _array(ds, name)
        except Exception:  # noqa: BLE001 -- fall back to equal weights
            continue
        if lev.ndim == 1:
            lev = lev[:, None]
        elif lev.shape[0] != n_layer + 1 and lev.shape[-1] == n_layer + 1:
            lev = lev.T
        if lev.shape[0] != n_layer + 1:
            continue
        dz = lev[:-1] - lev[1:]
        if on_nodes and dz.shape[1] > 1:
            if int(triangles.max()) >= dz.shape[1]:
                continue
            dz = dz[:, triangles].mean(axis=2)
        if dz.shape[1] == 1:
            dz = np.repeat(dz, n_tri, axis=1)
        if dz.shape == (n_layer, n_tri) and np.all(np.isfinite(dz)) and np.all(dz > 0):
            # equal layers (up to float32 rounding) give the plain mean, bit for bit
            return None if np.allclose(dz, dz[:1], rtol=1e-4) else dz
    return None


def _weighted_layer_mean(u: np.ndarray, w: np.ndarray | None) -> np.ndarray:
    """(time, layer, element) averaged over layers with weights ``w`` (layer, element), missing
    layers left out; NaN where a column has no value."""
    weights = np.ones(u.shape[1:]) if w is None else w
    ok = np.isfinite(u)
    total = np.where(ok, weights[None], 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, np.where(ok, u * weights[None], 0.0).sum(axis=1) / total, np.nan)


# ----------------------------------------------------------------------------------------------
# placement: the paper's transforms


@overload
def _number(section: dict, key: str, default: float, where: str, positive: bool = False) -> float: ...
@overload
def _number(section: dict, key: str, default: None, where: str, positive: bool = False) -> float | None: ...
def _number(section: dict, key: str, default: float | None, where: str, positive: bool = False) -> float | None:
    if key not in section:
        return default
    val = section[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or (positive and val <= 0):
        raise UserError(f"{where}: {key} = {val!r}: expected a {'positive ' if positive else ''}number")
    return float(val)


#: the horizontal scale factors accepted for a placed model (the paper shrinks its plume 1/8)
SCALE_XY_RANGE = (1e-4, 1e4)


def _scale(section: dict, where: str) -> float:
    """``scale_xy`` of a placement, within :data:`SCALE_XY_RANGE`."""
    s = _number(section, "scale_xy", 1.0, where, positive=True)
    lo, hi = SCALE_XY_RANGE
    if not lo <= s <= hi:
        raise UserError(f"{where}: scale_xy = {s:g}: expected {lo:g} to {hi:g} (limit SCALE_XY_RANGE)")
    return s


def _pair(section: dict, key: str, where: str) -> tuple[float, float] | None:
    if key not in section:
        return None
    val = section[key]
    if (not isinstance(val, (list, tuple)) or len(val) != 2
            or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in val)):
        raise UserError(f"{where}: {key} = {val!r}: expected two numbers [x, y]")
    return float(val[0]), float(val[1])


@dataclass(frozen=True)
class Placement:
    """How a model is put into the mission: the [plume] keys shared by fvcom and synthetic plumes.

    ``time_outside``: "clamp" or "loop". ``time_offset_s``: model seconds after the first record at
    mission t = 0. ``scale_xy``: horizontal scale factor (the paper: 1/8). ``keep_layers``: keep this
    many layers chosen uniformly from the plume-bearing ones (max >= ``plume_threshold`` x the
    variable's max). ``flatten_depth_m``: make the layers uniform over this depth with a flat seabed
    there (zeta ignored). ``model_source``: the model point that is the source/pivot (model
    coordinates: m for x/y files, [lon, lat] for lon/lat files). ``source_at``: local (x, y) m the
    pivot moves to. ``source_xy``: the true source (local m) when it is known otherwise.
    """

    time_outside: str
    time_offset_s: float = 0.0
    scale_xy: float = 1.0
    keep_layers: int | None = None
    plume_threshold: float = 0.01
    flatten_depth_m: float | None = None
    model_source: tuple[float, float] | None = None
    source_at: tuple[float, float] | None = None
    source_xy: tuple[float, float] | None = None

    @classmethod
    def from_section(cls, section: dict, where: str = "[plume]") -> Placement:
        """Parse and check the placement keys of a [plume] table (others are ignored here)."""
        outside = section.get("time_outside")
        if outside is None:
            raise UserError(f"{where}: time_outside is missing: set it to \"clamp\" or \"loop\" "
                            "(what the plume does before the first or after the last record)")
        if outside not in TIME_OUTSIDE_CHOICES:
            raise UserError(f"{where}: time_outside = {outside!r}: expected \"clamp\" or \"loop\" "
                            "(what the plume does before the first or after the last record)")
        keep = section.get("keep_layers")
        if keep is not None and (isinstance(keep, bool) or not isinstance(keep, int) or keep < 1):
            raise UserError(f"{where}: keep_layers = {keep!r}: expected a whole number >= 1")
        threshold = _number(section, "plume_threshold", 0.01, where)
        if not 0 <= threshold < 1:
            raise UserError(f"{where}: plume_threshold = {threshold!r}: expected a fraction in [0, 1)")
        return cls(time_outside=outside,
                   time_offset_s=_number(section, "time_offset_s", 0.0, where),
                   scale_xy=_scale(section, where),
                   keep_layers=keep,
                   plume_threshold=threshold,
                   flatten_depth_m=_number(section, "flatten_depth_m", None, where, positive=True),
                   model_source=_pair(section, "model_source", where),
                   source_at=_pair(section, "source_at", where),
                   source_xy=_pair(section, "source_xy", where))


def plume_bearing_layers(values: np.ndarray, keep: int, threshold: float) -> np.ndarray:
    """Indices of ``keep`` layers spread uniformly over the plume-bearing part of the column.

    A layer bears plume when its maximum over time and nodes is at least ``threshold`` times the
    overall maximum; the part runs from the shallowest to the deepest such layer, widened by
    neighbours when it has fewer than ``keep`` layers. The evenly spaced picks are aligned on the
    strongest layer (the one holding the maximum, ties broken by the larger mean; for a dye model
    the source's core), so the plume's core is always one of them.
    """
    n_layer = values.shape[1]
    if keep > n_layer:
        raise ValueError(f"keep_layers = {keep} but the model has only {n_layer} layers")
    with np.errstate(all="ignore"):
        layer_max = np.nanmax(values, axis=(0, 2))
        layer_mean = np.nanmean(values, axis=(0, 2))
    top = np.nanmax(layer_max)
    bearing = np.flatnonzero(layer_max >= threshold * top) if np.isfinite(top) else np.arange(n_layer)
    k0, k1 = (int(bearing[0]), int(bearing[-1])) if len(bearing) else (0, n_layer - 1)
    while k1 - k0 + 1 < keep:
        if k0 > 0:
            k0 -= 1
        if k1 - k0 + 1 < keep and k1 < n_layer - 1:
            k1 += 1
    plain = np.round(np.linspace(k0, k1, keep)).astype(int)
    if keep == 1 or not np.any(np.isfinite(layer_mean[k0:k1 + 1])):
        return np.unique(plain)
    part_max = np.where(np.isfinite(layer_max[k0:k1 + 1]), layer_max[k0:k1 + 1], -np.inf)
    part_mean = np.where(np.isfinite(layer_mean[k0:k1 + 1]), layer_mean[k0:k1 + 1], -np.inf)
    strongest = k0 + int(np.lexsort((part_mean, part_max))[-1])
    stride = (k1 - k0) / (keep - 1)
    first = strongest - stride * round((strongest - k0) / stride) if stride > 0 else strongest
    picks = np.clip(np.round(first + stride * np.arange(keep)).astype(int), 0, n_layer - 1)
    return picks if len(np.unique(picks)) == keep else np.unique(plain)


# ----------------------------------------------------------------------------------------------
# the field


class FvcomPlume:
    """A :class:`sim.plume.PlumeField` on FVCOM data placed in the mission's local frame.

    Attributes: ``source_xy`` (local m or None), ``variable``, ``node_xy`` (n_node, 2) local m,
    ``triangles`` (0-based), ``layer_depth_m`` (n_layer, n_node) at the first record,
    ``record_s`` (mission seconds of the records), ``time_outside``.
    """

    def __init__(self, data: FvcomData, placement: Placement, origin_latlon: tuple[float, float]) -> None:
        self.variable = data.variable
        self.path = data.path
        self.time_outside = placement.time_outside
        values, sigma, h, zeta = data.values, data.sigma_down, data.h, data.zeta
        if placement.keep_layers is not None:
            try:
                idx = plume_bearing_layers(values, placement.keep_layers, placement.plume_threshold)
            except ValueError as err:
                raise UserError(f"[plume] {err} ({data.path})") from None
            values, sigma = values[:, idx, :], sigma[idx, :]
        if placement.flatten_depth_m is not None:
            n_layer = values.shape[1]
            sigma = np.repeat(((np.arange(n_layer) + 0.5) / n_layer)[:, None], len(h), axis=1)
            h = np.full_like(h, placement.flatten_depth_m)
            zeta = np.zeros_like(zeta)

        # horizontal: local = source_at + scale * (model point in the local frame - pivot)
        frame = LocalFrame(*origin_latlon)
        if data.coordinates == "lonlat":
            ex, ny = frame.to_local(data.node_model[:, 1], data.node_model[:, 0])
            node_local = np.column_stack([ex, ny])
        else:
            node_local = data.node_model.astype(float)
        model_source = placement.model_source or data.model_source
        if model_source is None:
            pivot = (0.0, 0.0)
        elif data.coordinates == "lonlat":
            px, py = frame.to_local(model_source[1], model_source[0])
            pivot = (float(px), float(py))
        else:
            pivot = model_source
        dest = placement.source_at if placement.source_at is not None else pivot
        node_local = np.column_stack([dest[0] + placement.scale_xy * (node_local[:, 0] - pivot[0]),
                                      dest[1] + placement.scale_xy * (node_local[:, 1] - pivot[1])])
        if placement.source_xy is not None:
            self.source_xy: tuple[float, float] | None = placement.source_xy
        elif placement.source_at is not None or data.model_source is not None:
            self.source_xy = (float(dest[0]), float(dest[1]))
        else:
            self.source_xy = None

        self.node_xy = node_local
        #: what the reader changed and the user should hear of (printed as warnings before flying)
        self.notes = list(data.notes)
        # where the data lies on the globe, when the placement leaves it where the file has it
        # (a far-away mesh is not round-tripped through the mission's tangent plane)
        #: where the file's own lon/lat put the mesh, when x/y placed it instead
        self.unused_lonlat_extent = data.unused_lonlat_extent
        self.data_lonlat_extent: tuple[float, float, float, float] | None = None
        if data.coordinates == "lonlat" and placement.source_at is None and placement.scale_xy == 1.0:
            lon, lat = data.node_model[:, 0], data.node_model[:, 1]
            self.data_lonlat_extent = (float(np.nanmin(lon)), float(np.nanmax(lon)),
                                       float(np.nanmin(lat)), float(np.nanmax(lat)))
        self.triangles = data.triangles
        self._locator = TriangleLocator(node_local, data.triangles)
        self._tri_list = data.triangles.tolist()
        self._values = np.ascontiguousarray(values, dtype=np.float64)
        self._n_time, self._n_layer, self._n_node = self._values.shape
        self._sigma = np.ascontiguousarray(sigma, dtype=np.float64)
        self._h = np.asarray(h, dtype=np.float64)
        self._zeta = np.ascontiguousarray(zeta, dtype=np.float64)
        self._uniform_sigma = bool(np.all(np.ptp(self._sigma, axis=1) < 1e-9))
        self._sigma_lists = ([self._sigma[:, 0].tolist()] if self._uniform_sigma
                             else self._sigma.T.tolist())
        self._h_list = self._h.tolist()
        self._record_model = np.asarray(data.record_s, dtype=float)
        self._record_list = self._record_model.tolist()
        self._span = float(self._record_model[-1])
        self._offset = placement.time_offset_s
        self.record_s = self._record_model - self._offset
        self.layer_depth_m = self._sigma * (self._h + self._zeta[0])[None, :]
        self._cur = (None if data.current_east is None
                     else (np.ascontiguousarray(data.current_east), np.ascontiguousarray(data.current_north)))

    def current(self, t: float, x: float, y: float, z: float) -> tuple[float, float]:
        """Depth-averaged water current (east, north) m/s at (t, x, y): the host element's, linear
        in time; (0, 0) outside the mesh or when the file has no currents. Velocities are not
        scaled with ``scale_xy`` (the paper scaled space, not time)."""
        if self._cur is None:
            return 0.0, 0.0
        tri, _ = self._locator.locate_scalar(float(x), float(y))
        if tri < 0:
            return 0.0, 0.0
        tm = self._model_time(float(t))
        rec = self._record_list
        if self._n_time > 1:
            i = bisect_interval(rec, tm)
            w = min(1.0, max(0.0, (tm - rec[i]) / (rec[i + 1] - rec[i])))
            i1 = i + 1
        else:
            i, i1, w = 0, 0, 0.0
        e, n = self._cur
        return ((1 - w) * e.item(i, tri) + w * e.item(i1, tri), (1 - w) * n.item(i, tri) + w * n.item(i1, tri))

    # -- time ------------------------------------------------------------------------------
    def _model_time(self, t: float) -> float:
        tm = t + self._offset
        if self.time_outside == "clamp":
            return min(max(tm, 0.0), self._span)
        return tm % self._span if self._span > 0 else 0.0

    def _model_times(self, t: np.ndarray) -> np.ndarray:
        tm = t + self._offset
        if self.time_outside == "clamp":
            return np.clip(tm, 0.0, self._span)
        return np.mod(tm, self._span) if self._span > 0 else np.zeros_like(tm)

    # -- sampling --------------------------------------------------------------------------
    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> np.ndarray:
        """Value at (t s since mission start, x east m, y north m, z depth m); NaN where no data."""
        if type(t) in _SCALARS and type(x) in _SCALARS and type(y) in _SCALARS and type(z) in _SCALARS:
            # all four are numeric scalars here (mypy does not narrow through ``type(a) in _SCALARS``)
            tf, xf, yf, zf = cast("tuple[SupportsFloat, SupportsFloat, SupportsFloat, SupportsFloat]", (t, x, y, z))
            return np.array(self._sample_scalar(float(tf), float(xf), float(yf), float(zf)))
        t, x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (t, x, y, z)))
        return self._sample_arrays(t.ravel(), x.ravel(), y.ravel(), z.ravel()).reshape(t.shape)

    def _sample_scalar(self, t: float, x: float, y: float, z: float) -> float:
        if not z >= 0.0 or t != t:  # noqa: PLR0124 -- NaN test, the fast way in the hot path
            return math.nan
        tri, (l1, l2, l3) = self._locator.locate_scalar(x, y)
        if tri < 0:
            return math.nan
        tm = self._model_time(t)
        rec = self._record_list
        if self._n_time > 1:
            i = bisect_interval(rec, tm)
            w = (tm - rec[i]) / (rec[i + 1] - rec[i])
            w = 0.0 if w < 0.0 else min(w, 1.0)
            i1 = i + 1
        else:
            i, i1, w = 0, 0, 0.0
        vals, zeta, h = self._values, self._zeta, self._h_list
        uniform = self._uniform_sigma
        total = 0.0
        bottom = 0.0
        n_layer = self._n_layer
        for node, lam in zip(self._tri_list[tri], (l1, l2, l3)):
            depth = h[node] + (1.0 - w) * zeta.item(i, node) + w * zeta.item(i1, node)
            bottom += lam * depth
            if n_layer == 1:
                value = (1.0 - w) * vals.item(i, 0, node) + w * vals.item(i1, 0, node)
            else:
                sig = self._sigma_lists[0] if uniform else self._sigma_lists[node]
                s = z / depth if depth > 0 else math.inf
                k = bisect_interval(sig, s)
                f = (s - sig[k]) / (sig[k + 1] - sig[k])
                f = 0.0 if f < 0.0 else min(f, 1.0)
                a = (1.0 - w) * vals.item(i, k, node) + w * vals.item(i1, k, node)
                b = (1.0 - w) * vals.item(i, k + 1, node) + w * vals.item(i1, k + 1, node)
                value = a + f * (b - a)
            total += lam * value
        if z > bottom:
            return math.nan
        return total

    def _sample_arrays(self, t: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        out = np.full(t.shape, np.nan)
        host, lam = self._locator.locate(x, y)
        ok = np.flatnonzero((host >= 0) & (z >= 0) & np.isfinite(t))
        if not len(ok):
            return out
        lam = lam[ok]
        nodes = self.triangles[host[ok]]                      # (n, 3)
        zq = z[ok][:, None]
        tm = self._model_times(t[ok])
        if self._n_time > 1:
            i = np.clip(np.searchsorted(self._record_model, tm, side="right") - 1, 0, self._n_time - 2)
            w = np.clip((tm - self._record_model[i]) / (self._record_model[i + 1] - self._record_model[i]), 0.0, 1.0)
            i1 = i + 1
        else:
            i = np.zeros(len(ok), dtype=np.int64)
            i1, w = i, np.zeros(len(ok))
        i, i1, w = i[:, None], i1[:, None], w[:, None]
        depth = self._h[nodes] + (1.0 - w) * self._zeta[i, nodes] + w * self._zeta[i1, nodes]
        bottom = np.sum(lam * depth, axis=1)
        if self._n_layer == 1:
            node_val = (1.0 - w) * self._values[i, 0, nodes] + w * self._values[i1, 0, nodes]
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.where(depth > 0, zq / depth, np.inf)
            if self._uniform_sigma:
                sig = self._sigma[:, 0]
                k = np.clip(np.searchsorted(sig, s, side="right") - 1, 0, self._n_layer - 2)
                s_lo, s_hi = sig[k], sig[k + 1]
            else:
                sig_nodes = self._sigma[:, nodes]             # (layer, n, 3)
                k = np.clip(np.sum(sig_nodes <= s[None], axis=0) - 1, 0, self._n_layer - 2)
                s_lo = np.take_along_axis(sig_nodes, k[None], axis=0)[0]
                s_hi = np.take_along_axis(sig_nodes, k[None] + 1, axis=0)[0]
            f = np.clip((s - s_lo) / (s_hi - s_lo), 0.0, 1.0)
            v = self._values
            a = (1.0 - w) * v[i, k, nodes] + w * v[i1, k, nodes]
            b = (1.0 - w) * v[i, k + 1, nodes] + w * v[i1, k + 1, nodes]
            node_val = a + f * (b - a)
        result = np.sum(lam * node_val, axis=1)
        result[z[ok] > bottom] = np.nan
        out[ok] = result
        return out


_SCALARS = frozenset({float, int, np.float64, np.float32, np.int64, np.int32})


# ----------------------------------------------------------------------------------------------
# entry point


def check_keys(section: dict, allowed: frozenset, where: str) -> None:
    """UserError naming any key of ``section`` not in ``allowed``."""
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}{did_you_mean(unknown[0], allowed)}; expected some "
                        f"of: {', '.join(sorted(allowed))}")


def resolve_file(section: dict, key: str, base_dir: Path, where: str) -> Path:
    """``section[key]`` as a path, relative to ``base_dir``; UserError when absent or missing."""
    value = section.get(key)
    if not isinstance(value, str) or not value:
        raise UserError(f"{where}: {key}: expected a file path (relative to {base_dir})")
    path = Path(os.path.expanduser(value))
    path = path if path.is_absolute() else Path(base_dir) / path
    if path.is_dir():
        raise UserError(f"{where}: {key} = {value!r}: {path} is a folder; expected a file")
    if not path.is_file():
        raise UserError(f"{where}: {key} = {value!r}: no such file {path}")
    return path


@lru_cache(maxsize=8)
def _cached_plume(path: Path, stamp: tuple, variable: str, coordinates: str, placement: Placement,
                  origin: tuple[float, float]) -> FvcomPlume:
    return FvcomPlume(read_fvcom(path, variable, coordinates), placement, origin)


def plume_from_file(path: Path, variable: str, coordinates: str, placement: Placement,
                    origin_latlon: tuple[float, float]) -> FvcomPlume:
    """Open (or reuse, when the file is unchanged) the placed field of ``variable`` in ``path``."""
    path = Path(path).resolve()
    st = path.stat()
    try:
        return _cached_plume(path, (st.st_mtime_ns, st.st_size), variable, coordinates, placement,
                             (float(origin_latlon[0]), float(origin_latlon[1])))
    except MemoryError:
        raise UserError(f"{path}: not enough memory to place this FVCOM field for the mission; {CUT_FILE_ADVICE}") from None


def open_fvcom_plume(section: dict, base_dir: Path, origin_latlon: tuple[float, float]) -> FvcomPlume:
    """The mission's ``[plume] kind = "fvcom"`` table -> a placed FVCOM field (keys: docs/plume-worlds.md)."""
    where = "[plume]"
    check_keys(section, FVCOM_KEYS | PLACEMENT_KEYS, where)
    path = resolve_file(section, "file", Path(base_dir), where)
    variable = section.get("variable", "DYE")
    if not isinstance(variable, str) or not variable:
        raise UserError(f"{where}: variable = {variable!r}: expected a variable name such as \"DYE\" or \"temp\"")
    coordinates = section.get("coordinates", "auto")
    if coordinates not in ("auto", "xy", "lonlat"):
        raise UserError(f"{where}: coordinates = {coordinates!r}: expected \"auto\", \"xy\" or \"lonlat\"")
    placement = Placement.from_section(section, where)
    return plume_from_file(path, variable, coordinates, placement, origin_latlon)


def describe_fvcom(path: Path, variable: str | None = None, coordinates: str = "auto") -> str:
    """What the reader makes of an FVCOM file, for a user about to write a mission for it: the
    mesh and where it lies, the layers and depths, the records and their times, the variables a
    mission may name, ``variable``'s range and strongest point (None: DYE, else the file's first
    layered node variable), the reader's notes, and a ``[plume]`` table and ``[mission] origin``
    to start from. UserError as :func:`read_fvcom`."""
    import netCDF4

    path = Path(path)
    if variable is None:
        variable = "DYE"
        if path.is_file():
            try:
                with netCDF4.Dataset(path, "r") as ds:
                    layered = [k for k, var in ds.variables.items() if tuple(var.dimensions) == ("time", "siglay", "node")]
                    if "DYE" not in ds.variables and layered:
                        variable = layered[0]
            except OSError:
                pass  # read_fvcom names what is wrong with the file
    data = read_fvcom(path, variable, coordinates)
    with netCDF4.Dataset(path, "r") as ds:
        v = ds.variables
        time_from = ("Itime/Itime2" if "Itime" in v and "Itime2" in v else "Times" if "Times" in v
                     else "time" if "time" in v else "none (one record)")
        node_vars = sorted(k for k, var in v.items() if var.dimensions[-1:] in (("node",), ("siglay",))
                           and "time" in var.dimensions and "node" in var.dimensions)
        units = {k: str(getattr(v[k], "units", "")) for k in node_vars}
        fmt, source = ds.data_model, str(getattr(ds, "source", "")) or "no source attribute"
    nodes = data.node_model[np.unique(data.triangles)]
    lines = [f"{path}: {fmt}, {source}"]
    if data.coordinates == "lonlat":
        lon0, lon1, lat0, lat1 = nodes[:, 0].min(), nodes[:, 0].max(), nodes[:, 1].min(), nodes[:, 1].max()
        centre = (0.5 * (lat0 + lat1), 0.5 * (lon0 + lon1))
        frame = LocalFrame(*centre)
        east, _ = frame.to_local(np.array([centre[0]] * 2), np.array([lon0, lon1]))
        _, north = frame.to_local(np.array([lat0, lat1]), np.array([centre[1]] * 2))
        lines.append(f"  mesh: {len(nodes)} nodes, {len(data.triangles)} triangles, placed by lon/lat: lon "
                     f"{lon0:.5f}..{lon1:.5f}, lat {lat0:.5f}..{lat1:.5f} (about {abs(east[1] - east[0]) / 1000:.1f} "
                     f"x {abs(north[1] - north[0]) / 1000:.1f} km)")
        origin = f"origin = {{ lat = {centre[0]:.5f}, lon = {centre[1]:.5f} }}   # the mesh's centre"
    else:
        x0, x1, y0, y1 = nodes[:, 0].min(), nodes[:, 0].max(), nodes[:, 1].min(), nodes[:, 1].max()
        lines.append(f"  mesh: {len(nodes)} nodes, {len(data.triangles)} triangles, placed by x/y as mission metres: "
                     f"x {x0:.0f}..{x1:.0f} m, y {y0:.0f}..{y1:.0f} m")
        if data.unused_lonlat_extent is not None:
            e = data.unused_lonlat_extent
            lines.append(f"  (its lon/lat, not used: lon {e[0]:.5f}..{e[1]:.5f}, lat {e[2]:.5f}..{e[3]:.5f}; "
                         "coordinates = \"lonlat\" places it by them)")
        origin = "origin = { lat = <deg>, lon = <deg> }   # where the file's x = 0, y = 0 lies"
    n_time, n_layer, _ = data.values.shape
    h = data.h[np.unique(data.triangles)]
    lines.append(f"  layers: {n_layer} (sigma); seabed h {h.min():.2f}..{h.max():.2f} m; surface elevation "
                 f"zeta {np.nanmin(data.zeta):.2f}..{np.nanmax(data.zeta):.2f} m")
    span = float(data.record_s[-1])
    step = span / (n_time - 1) if n_time > 1 else 0.0
    when = f"from {data.start:%Y-%m-%d %H:%M:%S}" if data.start is not None else "in model time (no date)"
    lines.append(f"  time: {n_time} record(s) {when}, {span / 3600:.2f} h"
                 + (f", every {step:.0f} s on average" if n_time > 1 else "") + f" (read from {time_from})")
    lines.append("  variables a mission may name: " + ", ".join(
        f"{k}{' [' + units[k] + ']' if units[k] else ''}" for k in node_vars))
    vals = data.values
    finite = np.isfinite(vals)
    k = int(np.nanargmax(np.where(finite, vals, -np.inf)))
    t, lay, node = np.unravel_index(k, vals.shape)
    where = data.node_model[node]
    at = (f"lat {where[1]:.5f}, lon {where[0]:.5f}" if data.coordinates == "lonlat" else f"x {where[0]:.0f}, y {where[1]:.0f} m")
    lines.append(f"  {variable}: {np.nanmin(vals):.4g}..{np.nanmax(vals):.4g}, missing {100 * (1 - finite.mean()):.1f} %; "
                 f"strongest at {at}, layer {lay}, record {t}")
    lines += [f"  note: {n}" for n in data.notes]
    lines += ["", "A mission to start from (docs/mission-file.md, docs/plume-worlds.md):", "  [mission]", f"  {origin}",
              "  [plume]", '  kind = "fvcom"', f'  file = "{path.resolve()}"', f'  variable = "{variable}"',
              '  time_outside = "clamp"     # or "loop": what the plume does outside its records']
    return "\n".join(lines)
