"""Synthetic plume worlds: generate FVCOM-format output from a WORLD.toml, cache it, open it.

``nestsearch synth WORLD.toml -o plume.nc [--force]`` writes a file any FVCOM reader opens (the
grid, sigma and time variables FVCOM writes; DYE in [0, 100] with the source at 100; u, v, ua, va,
h, zeta). Generation is cached under the cache directory by a hash of the world's parameters, the
seed and the generator version, so the second run with the same world is a copy.

Missions use ``[plume] kind = "synthetic"``, ``world = "chesapeake_world.toml"``: see
:func:`synthetic_plume` and docs/plume-worlds.md. The physics is in :mod:`sim.plume_model`.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from autonomy.argtypes import bounded
from autonomy.errors import UserError, read_toml
from sim.fvcom import (
    MJD_EPOCH,
    PLACEMENT_KEYS,
    FvcomPlume,
    Placement,
    check_keys,
    plume_from_file,
    resolve_file,
)
from sim.mesh import element_neighbours
from sim.plume import DeclaredSources
from sim.plume_model import (
    GENERATOR_VERSION,
    Progress,
    Source,
    World,
    WorldFields,
    WorldParams,
    load_world,
    simulate,
    size_problem,
)

SYNTHETIC_KEYS = frozenset({"kind", "world", "cache_dir", "sources"})


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/nestsearch`` or ``~/.cache/nestsearch``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "nestsearch"


def write_fvcom(path: Path, fields: WorldFields, world: World, seed: int, key: str) -> None:
    """Write ``fields`` as FVCOM 4.x-style netCDF (Cartesian x/y, 1-based nv, MJD time) at ``path``."""
    import netCDF4

    p = world.params
    _, n_layer, n_node = fields.dye.shape
    n_tri = len(fields.triangles)
    start = datetime.fromisoformat(p.start_date)
    spin_up = timedelta(seconds=float(fields.time_s[0]))
    stamps = [start + timedelta(seconds=float(t)) - spin_up for t in fields.time_s]
    mjd = np.array([(s - MJD_EPOCH).total_seconds() / 86400.0 for s in stamps])
    comp = {"zlib": True, "complevel": 4, "shuffle": True}
    with netCDF4.Dataset(path, "w", format="NETCDF4") as ds:
        ds.title = f"nestsearch synthetic plume world {p.name!r}"
        ds.institution = "nestsearch"
        ds.source = f"FVCOM_4.3-format output written by nestsearch synth (generator {GENERATOR_VERSION})"
        ds.history = f"generated from {world.path.name}, seed {seed}"
        ds.references = "Branch et al., autonomous nested search; puff model in docs/plume-worlds.md"
        ds.Conventions = "CF-1.0"
        ds.CoordinateSystem = "Cartesian"
        ds.CoordinateProjection = "none"
        ds.nestsearch_world_key = key
        ds.nestsearch_seed = int(seed)
        src = p.primary
        ds.nestsearch_source_x = src.x_m
        ds.nestsearch_source_y = src.y_m
        ds.nestsearch_sources_xy_strength = np.array([[s.x_m, s.y_m, s.strength] for s in p.sources]).ravel()
        for name, size in (("nele", n_tri), ("node", n_node), ("siglay", n_layer), ("siglev", n_layer + 1),
                           ("three", 3), ("time", None), ("DateStrLen", 26)):
            ds.createDimension(name, size)

        def var(name, dtype, dims, data, **attrs):
            v = ds.createVariable(name, dtype, dims, **(comp if len(dims) > 1 else {}))
            for k, a in attrs.items():
                setattr(v, k, a)
            v[:] = data
            return v

        centroid = fields.node_xy[fields.triangles].mean(axis=1)
        var("x", "f4", ("node",), fields.node_xy[:, 0], long_name="nodal x-coordinate", units="meters")
        var("y", "f4", ("node",), fields.node_xy[:, 1], long_name="nodal y-coordinate", units="meters")
        var("xc", "f4", ("nele",), centroid[:, 0], long_name="zonal x-coordinate", units="meters")
        var("yc", "f4", ("nele",), centroid[:, 1], long_name="zonal y-coordinate", units="meters")
        var("h", "f4", ("node",), fields.h, long_name="Bathymetry", standard_name="sea_floor_depth_below_geoid",
            units="m", positive="down")
        sig_attrs = {"positive": "up", "valid_min": -1.0, "valid_max": 0.0,
                     "formula_terms": "sigma: siglay eta: zeta depth: h",
                     "standard_name": "ocean_sigma/general_coordinate"}
        var("siglay", "f4", ("siglay", "node"), np.repeat(fields.siglay[:, None], n_node, 1),
            long_name="Sigma Layers", **sig_attrs)
        var("siglev", "f4", ("siglev", "node"), np.repeat(fields.siglev[:, None], n_node, 1),
            long_name="Sigma Levels", **sig_attrs)
        var("nv", "i4", ("three", "nele"), fields.triangles.T + 1, long_name="nodes surrounding element")
        var("nbe", "i4", ("three", "nele"), element_neighbours(fields.triangles).T + 1,
            long_name="elements surrounding each element")
        var("time", "f4", ("time",), mjd, long_name="time", units="days since 1858-11-17 00:00:00",
            format="modified julian day (MJD)", time_zone="UTC")
        var("Itime", "i4", ("time",), np.floor(mjd).astype(np.int32), units="days since 1858-11-17 00:00:00",
            format="modified julian day (MJD)", time_zone="UTC")
        msec = np.array([round(((s - MJD_EPOCH).total_seconds() % 86400) * 1000) for s in stamps])
        var("Itime2", "i4", ("time",), msec.astype(np.int32), units="msec since 00:00:00", time_zone="UTC")
        times = ds.createVariable("Times", "S1", ("time", "DateStrLen"))
        times.time_zone = "UTC"
        text = np.array([list(s.strftime("%Y-%m-%dT%H:%M:%S.%f").ljust(26)) for s in stamps], dtype="S1")
        times[:] = text
        var("zeta", "f4", ("time", "node"), fields.zeta, long_name="Water Surface Elevation", units="meters",
            positive="up")
        var("DYE", "f4", ("time", "siglay", "node"), fields.dye, long_name="passive tracer (dye) concentration",
            units="1", valid_min=0.0, valid_max=100.0, least_significant_digit=2)
        for name, comp_v, long in (("u", fields.u, "Eastward Water Velocity"), ("v", fields.v, "Northward Water Velocity")):
            var(name, "f4", ("time", "siglay", "nele"), np.repeat(comp_v[:, None, :], n_layer, axis=1),
                long_name=long, units="meters s-1")
            var(name[0] + "a", "f4", ("time", "nele"), comp_v, long_name="Vertically Averaged " + long.split()[0] + " Velocity",
                units="meters s-1")


def ensure_world_file(world: World, seed: int, cache_dir: Path, force: bool = False,
                      progress: Progress | None = None) -> tuple[Path, bool]:
    """Path of the world's netCDF in ``cache_dir``, generating it when absent (or ``force``).

    Returns (path, came_from_cache). The file is written to a temporary name and renamed, so a
    concurrent reader never sees half a file.
    """
    key = world.params.cache_key(seed)
    cache_dir = Path(cache_dir)
    path = cache_dir / f"{_slug(world.params.name)}-{key}.nc"
    if path.is_file() and not force:
        return path, True
    problem = size_problem(world.params)  # load_world refused it already; a World built otherwise may not be
    if problem:
        raise UserError(f"{world.path}: {problem}")
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"cache_dir {cache_dir}: cannot create it ({err})") from None
    fields = simulate(world.params, seed, progress)
    fd, tmp = tempfile.mkstemp(suffix=".nc.part", dir=cache_dir)
    os.close(fd)
    try:
        write_fvcom(Path(tmp), fields, world, seed, key)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a cache is as readable as any file made here
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path, False


def _umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "-" for c in name) or "world"


def effective_seed(world: World, seed: int) -> int:
    """The world's own ``seed`` when it sets one, else the mission's."""
    return world.params.seed if world.params.seed is not None else int(seed)


def synthetic_plume(section: dict, base_dir: Path, origin_latlon: tuple[float, float],
                    seed: int) -> FvcomPlume | DeclaredSources:
    """The mission's ``[plume] kind = "synthetic"`` table -> the world's DYE field, placed.

    Keys: ``world`` (WORLD.toml, relative to ``base_dir``), ``cache_dir`` (optional), and the
    placement keys of :class:`sim.fvcom.Placement`, which override the world's ``[placement]``.
    ``source_xy`` is the primary source's position after placement.
    """
    where = "[plume]"
    check_keys(section, SYNTHETIC_KEYS | PLACEMENT_KEYS | {"variable"}, where)
    world = load_world(resolve_file(section, "world", Path(base_dir), where))  # (its [placement] checked)
    merged = {**world.placement, **{k: v for k, v in section.items() if k in PLACEMENT_KEYS}}
    placement = Placement.from_section(merged, f"{where} (with {world.path.name} [placement])")
    cache = section.get("cache_dir")
    if cache is not None and not isinstance(cache, str):
        raise UserError(f"{where}: cache_dir = {cache!r}: expected a directory path")
    cache_dir = (Path(base_dir) / os.path.expanduser(cache)) if cache else default_cache_dir()
    variable = section.get("variable", "DYE")
    path, _ = ensure_world_file(world, effective_seed(world, seed), cache_dir)
    field = plume_from_file(path, variable, "xy", placement, origin_latlon)
    if len(world.params.sources) < 2:
        return field
    return DeclaredSources(field, world_sources_local(world.params, placement, field.source_xy))


def world_sources_local(params: WorldParams, placement: Placement,
                        primary_xy: tuple[float, float] | None) -> list[tuple[float, float]]:
    """Every [[sources]] vent of a world in the mission's local frame (m), the primary first.

    local = source_at + scale_xy * (model position - model_source), as the placement moves the mesh.
    """
    prim = params.primary
    pivot = placement.model_source or (prim.x_m, prim.y_m)
    dest = placement.source_at or pivot
    scale = placement.scale_xy

    def local(s: Source) -> tuple[float, float]:
        return dest[0] + scale * (s.x_m - pivot[0]), dest[1] + scale * (s.y_m - pivot[1])

    first = primary_xy if primary_xy is not None else local(prim)
    return [first] + [local(s) for s in params.sources if s is not prim]


def _world_path_from(path: Path) -> Path:
    """A WORLD.toml itself, or the world a mission's ``[plume]`` table names."""
    doc = read_toml(path, "world or mission")
    plume = doc.get("plume")
    if isinstance(plume, dict) and isinstance(plume.get("world"), str):
        return resolve_file(plume, "world", path.parent, f"{path}: [plume]")
    if isinstance(plume, dict):
        raise UserError(f"{path}: a mission whose [plume] kind = {plume.get('kind')!r} names no world; "
                        "give a WORLD.toml, or a mission with [plume] kind = \"synthetic\", world = \"...\"")
    return path


def cli_main(argv: list[str]) -> int:
    """``nestsearch synth WORLD.toml [-o plume.nc] [--force]``; returns the exit status."""
    parser = argparse.ArgumentParser(prog="nestsearch synth",
                                     description="Generate a synthetic FVCOM-format plume world (cached by its parameters).")
    parser.add_argument("world", type=Path, help="WORLD.toml (or a mission whose [plume] names one)")
    parser.add_argument("-o", "--output", type=Path, help="where to write the netCDF (default: only the cache)")
    parser.add_argument("--force", action="store_true", help="regenerate even when the cache has it")
    parser.add_argument("--seed", type=bounded(int, lambda v: v >= 0, "a whole number >= 0"), default=0,
                        help="seed when the world sets none (default 0)")
    parser.add_argument("--cache-dir", type=Path, default=None, help=f"cache folder (default {default_cache_dir()})")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    if args.output is not None:  # before the world is generated: a bad -o must not waste the work
        from autonomy.outputs import check_output

        try:
            check_output(args.output, "the plume file", "-o")
        except UserError as err:
            print(f"nestsearch synth: error: {err}", file=sys.stderr)
            return 2

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"synth [{time.perf_counter() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    try:
        world = load_world(_world_path_from(args.world))
        seed = effective_seed(world, args.seed)
        progress(f"world {world.params.name!r} from {world.path}, seed {seed}")
        path, cached = ensure_world_file(world, seed, args.cache_dir or default_cache_dir(), args.force, progress)
        if args.output is not None:
            try:
                args.output.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(path, args.output)
            except OSError as err:
                raise UserError(f"-o {args.output}: cannot write the plume file: {err.strerror or err}") from None
    except UserError as err:
        print(f"nestsearch synth: error: {err}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - t0
    shown = args.output or path
    size_mb = Path(shown).stat().st_size / 1e6
    print(f"{shown}: {'from cache' if cached else 'generated'} in {elapsed:.1f} s, {size_mb:.1f} MB "
          f"(cache {path})")
    return 0


if __name__ == "__main__":
    raise SystemExit(cli_main(sys.argv[1:]))
