"""``nestsearch compare``: two or more strategies paired mission for mission, from bench JSON files.

A tree change is judged by the missions it changes. Flown on the same worlds, with the same
vehicle noise, two strategies differ only where their trees differ; counting the missions one
gained and the other lost, and asking how often a fair coin would split them as unevenly (an
exact two-sided sign test), says whether a difference in success is more than chance.

A mission is known by what fixes it, so rows of separate runs pair up:
- a family world (``nestsearch bench --family``): its ``world_key`` (the drawn parameters) and the
  vehicle's ``seed``;
- a mission file of its own (``bench/particle_worlds.py``): the file's name;
- a variation of one world (``nestsearch bench --mission``): the mission file's name, the
  variation's index, seed, shift, start, time offset and decoy.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autonomy.errors import UserError

#: the row fields that fix a variation of one world (``nestsearch bench --mission``)
VARIATION_FIELDS = ("index", "seed", "shift_x", "shift_y", "start_x", "start_y", "time_offset_s", "decoy")


@dataclass
class Run:
    """One bench JSON file: its rows by strategy, each keyed by the mission it flew."""

    path: Path
    rows: dict[str, dict[tuple, dict]] = field(default_factory=dict)


def mission_key(row: dict, mission_file: str | None) -> tuple:
    """What fixes the mission a bench row flew (see the module's docstring)."""
    if "world_key" in row:
        return ("world", row["world_key"], row.get("seed"))
    if isinstance(row.get("mission"), str):
        return ("mission", Path(row["mission"]).name)
    return ("variation", Path(mission_file or "").name, *(row.get(k) for k in VARIATION_FIELDS))


def mission_name(row: dict) -> str:
    """A short name for a mission in listings: the world's name, else its file, else #index."""
    if isinstance(row.get("world"), str):
        return row["world"]
    if isinstance(row.get("mission"), str):
        return Path(row["mission"]).stem
    return f"#{row.get('index', '?')}"


def load_run(path: Path) -> Run:
    """Read one bench JSON file; UserError naming the file and what is wrong with it."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a bench JSON file") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file (expected the JSON of nestsearch bench --json)") from None
    except json.JSONDecodeError as e:
        raise UserError(f"{path}:{e.lineno}: not JSON ({e.msg}); expected the file of nestsearch bench --json") from None
    if not isinstance(data, dict) or not isinstance(data.get("missions"), list):
        raise UserError(f"{path}: no 'missions' list: expected the file of nestsearch bench --json")
    mission_file = data.get("mission") if isinstance(data.get("mission"), str) else None
    run = Run(path)
    for n, row in enumerate(data["missions"]):
        if not isinstance(row, dict) or not isinstance(row.get("strategy"), str) \
                or not isinstance(row.get("success"), bool):
            raise UserError(f"{path}: missions[{n}]: expected a row with a 'strategy' name and a true/false "
                            "'success'")
        key = mission_key(row, mission_file)
        by_key = run.rows.setdefault(row["strategy"], {})
        if key in by_key:
            raise UserError(f"{path}: missions[{n}]: {row['strategy']} flew mission {mission_name(row)} twice "
                            "in this file")
        by_key[key] = row
    if not run.rows:
        raise UserError(f"{path}: no missions in it")
    return run


def merge_runs(runs: list[Run]) -> dict[str, dict[tuple, dict]]:
    """The rows of every run by label: a strategy's name, merged over the files it is in.

    Where one strategy flew the same mission in two files (the same tree flown before and after
    an edit), the files are split into groups, each file joining the first group it shares no
    mission with, in the order given; each group's rows are labelled ``NAME@FILE`` by its first
    file's name without ``.json``. So ``old1 old2 new1 new2`` gives ``NAME@old1`` and ``NAME@new1``.
    """
    names: list[str] = []
    for run in runs:
        names += [s for s in run.rows if s not in names]
    merged: dict[str, dict[tuple, dict]] = {}
    for name in names:
        groups: list[list[Run]] = []
        for run in (r for r in runs if name in r.rows):
            home = next((g for g in groups if not any(k in o.rows[name] for o in g for k in run.rows[name])), None)
            if home is None:
                groups.append([run])
            else:
                home.append(run)
        if len(groups) == 1:
            merged[name] = {k: r for run in groups[0] for k, r in run.rows[name].items()}
            continue
        stems = [g[0].path.stem for g in groups]
        tags = stems if len(set(stems)) == len(stems) else [str(g[0].path) for g in groups]
        for group, tag in zip(groups, tags):
            merged[f"{name}@{tag}"] = {k: r for run in group for k, r in run.rows[name].items()}
    return merged


def sign_test_p(gained: int, lost: int) -> float:
    """Exact two-sided sign test: how likely a fair coin splits gained + lost as unevenly (1.0 if none)."""
    if gained + lost == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(gained, gained + lost, 0.5).pvalue)


def _median(rows: list[dict], key: str) -> float | None:
    values = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
    return statistics.median(values) if values else None


def _outcome(row: dict) -> str:
    """A row's outcome for listings: its failure class and how far its estimate lay from the vent."""
    what = row.get("failure_class") or ("success" if row["success"] else "failed")
    error = row.get("error_m")
    if not isinstance(error, (int, float)):
        return what
    if (row.get("true_sources") or 1) > 1:  # success may be at another true source than the first
        return f"{what} ({error:.0f} m from the first source)"
    return f"{what} {error:.0f} m"


def compare(merged: dict[str, dict[tuple, dict]], base: str, others: list[str]) -> dict:
    """Each of ``others`` paired with ``base`` on the missions both flew: the JSON-shaped result."""
    for label in (base, *others):
        if label not in merged:
            raise UserError(f"no strategy {label!r} in the files; they hold: {', '.join(merged)}")
    result: dict[str, Any] = {"base": base, "pairs": []}
    for other in others:
        keys = [k for k in merged[base] if k in merged[other]]
        a = [merged[base][k] for k in keys]
        b = [merged[other][k] for k in keys]
        gained = [(x, y) for x, y in zip(a, b) if y["success"] and not x["success"]]
        lost = [(x, y) for x, y in zip(a, b) if x["success"] and not y["success"]]
        result["pairs"].append({
            "strategy": other, "missions": len(keys),
            "unpaired": {base: len(merged[base]) - len(keys), other: len(merged[other]) - len(keys)},
            "successes": {base: sum(r["success"] for r in a), other: sum(r["success"] for r in b)},
            "gained": len(gained), "lost": len(lost), "sign_test_p": round(sign_test_p(len(gained), len(lost)), 4),
            "timeouts": {base: sum(bool(r.get("timed_out")) for r in a), other: sum(bool(r.get("timed_out")) for r in b)},
            "median": {label: {"error_m": _median(rows, "error_m"), "distance_m": _median(rows, "distance_m"),
                               "sim_time_s": _median(rows, "sim_time_s")} for label, rows in ((base, a), (other, b))},
            "changed": [{"mission": mission_name(x), "gained": y["success"], base: _outcome(x), other: _outcome(y)}
                        for x, y in gained + lost],
        })
    return result


def format_comparison(result: dict, list_changed: bool) -> str:
    """The comparison as a table (and, with ``list_changed``, each mission whose outcome changed)."""
    base = result["base"]

    def fig(v: float | None, scale: float, unit: str) -> str:
        return "-" if v is None else f"{v / scale:.1f}{unit}" if unit != " h" else f"{v / scale:.2f}{unit}"

    lines = []
    for pair in result["pairs"]:
        other, n = pair["strategy"], pair["missions"]
        lines.append(f"{other} against {base}, paired on {n} missions flown by both")
        if any(pair["unpaired"].values()):
            lines.append("  (not flown by the other, so left out: "
                         + ", ".join(f"{k} {v}" for k, v in pair["unpaired"].items()) + ")")
        if n == 0:
            continue
        w = max(len(base), len(other)) + 2
        lines.append(f"  {'':<{w}}{'successes':>14}{'median error':>14}{'distance':>10}{'time':>8}{'timeouts':>10}")
        for label in (base, other):
            s, med = pair["successes"][label], pair["median"][label]
            lines.append(f"  {label:<{w}}{s:>6} ({s / n:4.0%})  {fig(med['error_m'], 1, ' m'):>12}"
                         f"{fig(med['distance_m'], 1000, ' km'):>10}{fig(med['sim_time_s'], 3600, ' h'):>8}"
                         f"{pair['timeouts'][label]:>10}")
        p = pair["sign_test_p"]
        verdict = ("no mission changed its outcome" if pair["gained"] + pair["lost"] == 0 else
                   "more than chance at the 5 % level" if p < 0.05 else "within chance")
        lines.append(f"  {other}: +{pair['gained']} gained, -{pair['lost']} lost; two-sided sign test "
                     f"p = {p:.3f} ({verdict})")
        if list_changed and pair["changed"]:
            width = max(len(c["mission"]) for c in pair["changed"])
            for c in pair["changed"]:
                lines.append(f"    {'+' if c['gained'] else '-'} {c['mission']:<{width}}  {base}: {c[base]};  "
                             f"{other}: {c[other]}")
        lines.append("")
    return "\n".join(lines).rstrip()


def compare_files(paths: list[str], base: str | None, others: list[str] | None, json_path: str | None,
                  list_changed: bool) -> dict:
    """``nestsearch compare``: read, pair, print, and write ``json_path`` if given."""
    seen: dict[Path, str] = {}
    for p in paths:
        if Path(p).resolve() in seen:
            raise UserError(f"{p}: named twice (as {seen[Path(p).resolve()]} too); name each file once")
        seen[Path(p).resolve()] = p
    runs = [load_run(Path(p)) for p in paths]
    merged = merge_runs(runs)
    base = base or next(iter(merged))
    if others and base in others:
        raise UserError(f"--against names the base, {base}, itself: name the strategies to pair with it")
    others = others or [label for label in merged if label != base]
    if not others:
        raise UserError(f"only {base} is in {', '.join(paths)}: nothing to compare it with "
                        "(fly two strategies, or name two files)")
    result = compare(merged, base, others)
    print(format_comparison(result, list_changed))
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2))
    return result
