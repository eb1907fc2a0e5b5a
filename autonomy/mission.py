"""The tick loop: vehicle -> blackboard -> tree -> vehicle, on the vehicle's clock.

    state = vehicle.wait_for_tick(tick_s)     # the simulator integrates; a link reads sentences
    blackboard["vehicle_state"] = state
    root.tick_once()                          # guards first, then the search's steps
    vehicle.command(blackboard["course"])
    recorder.on_tick(...)                      # rerun / mission log, when asked for

Nothing here sleeps or reads the wall clock for a decision; ``perf_counter`` only measures the
tree's own tick time for the summary.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees

from autonomy.config import Mission
from autonomy.errors import ControlYielded, Terminated, UserError
from autonomy.safety import GpsSurfacing, MissionStatus, RegionMonitor
from autonomy.search.geometry import far_corner_round_trip_m
from autonomy.search.state import EDGE_MARGIN_M, SearchState
from autonomy.tree import load_tree, short_name
from autonomy.vehicles.base import DesiredCourse, VehicleInterface, VehicleState, is_simulated, link_counters, safe_stop
from behaviours.direct_tick import tick_tree

S = py_trees.common.Status


class Recorder(Protocol):
    """Receives every tick (rerun logging, mission log). All methods are optional to act on."""

    def on_start(self, run: MissionRun) -> None: ...

    def on_tick(self, run: MissionRun, state: VehicleState, course: DesiredCourse) -> None: ...

    def on_end(self, run: MissionRun, summary: dict) -> None: ...


class Recorders:
    """Several recorders as one (mission log, samples file, rerun)."""

    def __init__(self, recorders: list) -> None:
        self.recorders = [r for r in recorders if r is not None]

    def on_start(self, run: MissionRun) -> None:
        for r in self.recorders:
            r.on_start(run)

    def on_tick(self, run: MissionRun, state: VehicleState, course: DesiredCourse) -> None:
        for r in self.recorders:
            r.on_tick(run, state, course)

    def on_end(self, run: MissionRun, summary: dict) -> None:
        """Every recorder ends, even after one fails (a viewer gone must not cost the mission log
        its last lines); the first failure is raised after all have ended."""
        failed: BaseException | None = None
        for r in self.recorders:
            try:
                r.on_end(run, summary)
            except Exception as e:  # noqa: BLE001  (re-raised below, once the others have ended)
                failed = failed or e
        if failed is not None:
            raise failed


def make_sim_vehicle(mission: Mission, plume: Any) -> VehicleInterface:
    """The in-process simulated Iver2 for a mission (its [vehicle] table)."""
    from sim.faults import FaultSchedule, parse_fault_table
    from sim.iver2 import params_from_table
    from sim.vehicle import NavErrorParams, SensorParams, SimVehicle

    params = params_from_table(mission.sim.iver2, f"{mission.path}: [vehicle] iver2")
    check_range(mission, params.endurance_m(), params.battery_capacity_wh)
    check_speeds(mission, params.max_speed)
    sim = mission.sim
    faults = FaultSchedule([f if not isinstance(f, dict) else parse_fault_table(f, f"{mission.path}: [faults] events[{k}]")
                            for k, f in enumerate(mission.faults)])
    return SimVehicle(plume, mission.start, params=params, faults=faults,
                      nav=NavErrorParams(sim.drift_fraction, sim.random_walk_m_per_sqrt_s, fix_delay_s=sim.fix_delay_s),
                      sensor=SensorParams(sim.sensor_noise), current=sim.current,
                      start_heading=math.radians(sim.start_heading_deg), seed=mission.seed)


def check_speeds(mission: Mission, max_speed: float) -> None:
    """Refuse a survey or return speed (m/s) the simulated vehicle cannot fly: it would be capped
    at ``max_speed`` without a word, every plan and time check would count on the faster speed,
    and the not-following guard would end the mission. UserError naming the mission and key."""
    for table, key, value in (("search", "speed", mission.search.speed),
                              ("safety", "return_speed", mission.safety.return_speed)):
        if value > max_speed:
            raise UserError(f"{mission.path}: [{table}] {key}: {value:g} m/s; the simulated Iver2 flies at most "
                            f"{max_speed:g} m/s ([vehicle] iver2 max_speed)")


def check_range(mission: Mission, endurance_m: float, capacity_wh: float) -> None:
    """Refuse a region whose far corner the vehicle cannot reach from the start and come back
    from to recovery on a full battery (``endurance_m`` at cruise speed), counted the way the
    vehicle goes (round the inward corners of a region that is not convex); UserError naming the
    mission, the key and the limit."""
    if mission.region is None:
        return
    far = far_corner_round_trip_m(mission.region, mission.start, mission.recovery, EDGE_MARGIN_M)
    if far > endurance_m:
        raise UserError(f"{mission.path}: [mission] region: out to its far corner and back to recovery is "
                        f"{far / 1000:.3g} km, beyond the vehicle's range of {endurance_m / 1000:.3g} km on a full "
                        f"battery ({capacity_wh:g} Wh at cruise speed); shrink the region or see [vehicle] iver2")


@dataclass
class MissionRun:
    """Everything one flight holds: the mission, the tree, the search state, the status, counters."""

    mission: Mission
    vehicle: VehicleInterface
    root: py_trees.behaviour.Behaviour
    search: SearchState
    status: MissionStatus
    blackboard: py_trees.blackboard.Client
    ticks: int = 0
    distance_m: float = 0.0
    last_state: VehicleState | None = None


def new_status(mission: Mission) -> MissionStatus:
    """The safety status for a mission's [safety] table."""
    s = mission.safety
    return MissionStatus(
        gps=GpsSurfacing(s.gps_period_s, s.gps_max_surface_s),
        region=RegionMonitor(mission.region, s.region_margin_m, s.region_trigger_exit_s, s.region_trigger_entry_s,
                             s.max_depth, s.min_altitude),
        timeout_s=s.timeout_s, recovery=mission.recovery, reserve_wh=s.battery_reserve_wh,
        return_speed=s.return_speed, link_stale_s=s.link_stale_s)


def prepare(mission: Mission, vehicle: VehicleInterface | None = None,
            tree_path: str | Path | None = None) -> MissionRun:
    """Build the tree, search state and vehicle for a mission (the simulator when ``vehicle`` is
    None). In simulation the blackboard also holds ``{true_source}`` (x, y, depth), for trees that
    are allowed to know it (the oracle baseline)."""
    py_trees.blackboard.Blackboard.clear()
    root = load_tree(tree_path or mission.tree, mission_tree=True)
    simulated = vehicle is None
    if vehicle is None:
        from sim.worlds import attach_world

        vehicle = make_sim_vehicle(mission, attach_world(mission))
    search = SearchState(mission.search, mission.start, mission.region)
    status = new_status(mission)
    bb = py_trees.blackboard.Client(name="MissionLoop")
    for key in ("vehicle_state", "search", "status", "course", "true_source"):
        bb.register_key(key=f"/{key}", access=py_trees.common.Access.WRITE)
    bb.set("/search", search)
    bb.set("/status", status)
    bb.set("/course", DesiredCourse.stop())
    if simulated and (truth := mission.true_source_3d()) is not None:
        bb.set("/true_source", tuple(float(v) for v in truth))
    return MissionRun(mission, vehicle, root, search, status, bb)


def search_subtree(root: py_trees.behaviour.Behaviour) -> py_trees.behaviour.Behaviour | None:
    """The smallest subtree holding every node that feeds observations to the search."""
    feeders = [n for n in root.iterate() if getattr(n, "consumes_observations", False)]
    if not feeders:
        return None
    paths = []
    for n in feeders:
        chain = []
        node: py_trees.behaviour.Behaviour | None = n
        while node is not None:
            chain.append(node)
            node = node.parent
        paths.append(chain[::-1])
    lca = paths[0][0]
    for level in zip(*paths):
        if all(x is level[0] for x in level):
            lca = level[0]
        else:
            break
    return lca


def replay_search(run: MissionRun, observations: list[tuple[float, ...]]) -> None:
    """Rebuild the search state by ticking the search subtree once per logged observation, in
    order: the steps are deterministic, so the same bins, maxima and pending surveys come back."""
    sub = search_subtree(run.root)
    if sub is None:
        return
    bb = py_trees.blackboard.Client(name="Replay")
    bb.register_key(key="/state", access=py_trees.common.Access.WRITE)
    for o in observations:
        ce, cn = (o[5], o[6]) if len(o) >= 7 else (math.nan, math.nan)
        bb.set("/state", VehicleState(time_s=o[0], x=o[1], y=o[2], depth=o[3], reading=o[4],
                                      current_east=ce, current_north=cn))
        tick_tree(sub)
    sub.stop(py_trees.common.Status.INVALID)


def resume(mission: Mission, log_path: str | Path, vehicle: VehicleInterface | None = None,
           tree_path: str | Path | None = None) -> MissionRun:
    """A run continuing the mission in a mission log: the search state rebuilt by replaying every
    logged observation through the tree's search, the safety status restored, and the simulated
    vehicle put back where the log left it."""
    from autonomy.missionlog import changed_inputs, plume_input_file, read_log, restore_status

    logged = read_log(log_path)
    if logged.ended:
        raise UserError(f"{log_path}: that mission already ended ({logged.ended}); nothing to resume")
    changed = changed_inputs(logged.header, mission, Path(tree_path if tree_path is not None else mission.tree))
    if changed:
        named = {"mission": f"the mission file {mission.path}", "tree": "the tree (or a file it includes)",
                 "plume": f"the plume file {plume_input_file(mission)}"}
        raise UserError(f"--resume {log_path}: {' and '.join(named[k] for k in changed)} changed since the log was "
                        "started; a resume replays the logged readings through the same inputs, so restore "
                        "them or start a new log")
    run = prepare(mission, vehicle, tree_path)
    replay_search(run, logged.observations)
    restore_status(run, logged)
    last = logged.last_tick
    assert last is not None  # read_log refuses a log without a tick
    restore = getattr(run.vehicle, "restore", None)
    if vehicle is None and restore is not None:
        restore(last["s"])
    run.distance_m = float(last.get("dist", 0.0))
    run.ticks = logged.ticks
    run.last_state = VehicleState(**{k: last["s"][k] for k in last["s"] if k in VehicleState.__slots__})
    run.status.note(last["t"], "resume", f"resumed from {log_path} after {logged.ticks} ticks, "
                    f"{len(logged.observations)} observations replayed")
    return run


def failure_reason(root: py_trees.behaviour.Behaviour) -> str:
    """Why the tree failed this tick: a decorator that turned a success into failure (a
    ForceFailure, an Inverter), else the failed leaves' (and timed-out Timeouts') names and
    feedback messages."""
    from behaviours.builtin import Timeout

    turned = [n for n in root.iterate() if len(n.children) == 1 and n.status == S.FAILURE
              and n.children[0].status == S.SUCCESS]  # a ForceFailure, an Inverter over a success
    if turned:
        return f"the tree failed: {short_name(turned[0])} turned its child's success into failure"
    why = [f"{short_name(n)}: {n.feedback_message}" if n.feedback_message else short_name(n)
           for n in root.iterate() if (not n.children or isinstance(n, Timeout)) and n.status == S.FAILURE]
    return "the tree failed: no branch could run (" + "; ".join(why[-4:]) + ")" if why else \
        "the tree failed: no branch could run"


def tick(run: MissionRun, tick_s: float) -> tuple[VehicleState, float]:
    """One tick: read the vehicle, tick the tree, send the course. Returns the state read and
    the tree's own tick time (s, measured, never used for a decision)."""
    state = run.vehicle.wait_for_tick(tick_s)
    prev = run.last_state
    if prev is not None:
        run.distance_m += math.hypot(state.x - prev.x, state.y - prev.y)
    run.last_state = state
    for text in state.messages:  # what the link has to say: vehicle warnings, refusals
        run.status.note(state.time_s, "vehicle_message", text)
    run.blackboard.set("/vehicle_state", state)
    t0 = time.perf_counter()
    tick_tree(run.root)
    tree_s = time.perf_counter() - t0
    run.ticks += 1
    run.vehicle.command(run.blackboard.get("/course"))
    return state, tree_s


def fly_until(mission: Mission, at_s: float, tree_path: str | Path | None = None) -> MissionRun:
    """Fly a mission in simulation until its clock reaches ``at_s`` (or it ends); the run, with
    the tree's statuses and feedback messages as they were then (``nestsearch tree show --at``)."""
    run = prepare(mission, None, tree_path)
    try:
        while True:
            state, _ = tick(run, mission.tick_s)
            if state.time_s >= at_s or run.root.status != S.RUNNING:
                return run
    finally:
        run.vehicle.close()


def run_mission(mission: Mission, vehicle: VehicleInterface | None = None, *,
                tree_path: str | Path | None = None, recorder: Recorder | None = None,
                run: MissionRun | None = None) -> dict:
    """Fly a mission to its end and return the summary (see :func:`summarize`).

    However the loop ends (the tree finishes, the pilot takes control, Ctrl-C, SIGTERM, an
    internal error) the vehicle is told to stop safely (``safe_stop``), the link is closed and
    the recorders get the summary; an exception is then raised again carrying ``.summary``."""
    wall0 = time.perf_counter()
    run = run or prepare(mission, vehicle, tree_path)
    if recorder is not None:
        recorder.on_start(run)
    tick_s = mission.tick_s
    hard_stop = mission.safety.max_mission_s or default_hard_stop(run.root, mission)
    max_ticks = int(hard_stop / tick_s * 2) + 10
    tick_times: list[float] = []
    start_ticks = run.ticks
    start_time_s = run.last_state.time_s if run.last_state is not None else 0.0
    aborted_why = None
    root = run.root
    pending: BaseException | None = None
    try:
        while True:
            state, tree_s = tick(run, tick_s)
            tick_times.append(tree_s)
            if recorder is not None:
                recorder.on_tick(run, state, run.blackboard.get("/course"))
            if root.status == S.SUCCESS:
                aborted_why = run.status.abort_reason or _unconcluded(run, state.time_s)
                break
            if root.status == S.FAILURE:
                aborted_why = failure_reason(root)
                break
            if state.time_s >= hard_stop or run.ticks - start_ticks >= max_ticks:
                aborted_why = f"hard stop at {state.time_s:.0f} s (max_mission_s)"
                break
            if state.battery_wh <= 0.0:  # (False for NaN: a vehicle that reports no energy)
                aborted_why = (f"the battery is empty at {state.time_s:.0f} s ({round(state.battery_wh, 1) + 0.0:.1f} Wh), "
                               f"{math.hypot(state.x - mission.recovery[0], state.y - mission.recovery[1]):.0f} m "
                               "from the recovery point")
                break
    except ControlYielded as e:  # the pilot has the vehicle: end at once, command nothing more
        aborted_why = str(e)
    except BaseException as e:  # noqa: BLE001 - Ctrl-C, SIGTERM, an internal error: stop safely, re-raise
        aborted_why = _interrupted_why(e)
        pending = e
    finally:
        try:
            safe_stop(run.vehicle, aborted_why or "end of mission")
        finally:
            run.vehicle.close()
    if aborted_why:
        run.status.note(run.last_state.time_s if run.last_state else 0.0, "abort", aborted_why)
    summary = summarize(run, tick_times, time.perf_counter() - wall0, aborted_why)
    # a resumed run: speed from the ticks flown in this process only
    flown_s = summary["sim_time_s"] - start_time_s
    summary["ticks_this_run"] = run.ticks - start_ticks
    summary["speedup"] = round(flown_s / summary["wall_time_s"], 1) if summary["wall_time_s"] > 0 else None
    summary["resumable"] = pending is not None  # the run died rather than ended: --resume continues it
    if recorder is not None:
        try:
            recorder.on_end(run, summary)
        except Exception as e:  # a recorder failing at the end: the flight's summary is still the user's
            e.summary = summary  # type: ignore[attr-defined]  # the CLI still writes and prints it
            raise
    if pending is not None:
        pending.summary = summary  # type: ignore[attr-defined]  # the CLI still writes it
        raise pending
    return summary


def _unconcluded(run: MissionRun, t: float) -> str | None:
    """Why a tree that succeeded ended nothing: None when it concluded (localized, exhausted, or
    sent home by a guard), else a reason naming its root (a tree that returns SUCCESS at once)."""
    if run.search.localized or run.search.exhausted or run.status.returning is not None:
        return None
    return (f"the tree failed to conclude: its root {short_name(run.root)} returned SUCCESS at t = {t:.0f} s with "
            "no source localized, the search not exhausted and no guard sending the vehicle home")


def _interrupted_why(e: BaseException) -> str:
    """The abort reason for an exception that ended the tick loop."""
    if isinstance(e, Terminated):
        return "interrupted by SIGTERM"
    if isinstance(e, KeyboardInterrupt):
        return "interrupted by Ctrl-C (SIGINT)"
    if isinstance(e, UserError):
        return str(e)
    return f"internal error: {type(e).__name__}: {e}"


def default_hard_stop(root: py_trees.behaviour.Behaviour, mission: Mission) -> float:
    """The loop's last-resort stop (s): an hour past the timeout when the tree has a timeout
    guard; three days for trees that fly without one."""
    if any(type(n).__name__ == "MissionTimedOut" for n in root.iterate()):
        return mission.safety.timeout_s + 3600.0
    return 72 * 3600.0


def outcome_of(run: MissionRun, aborted: bool) -> str:
    """localized | timeout | exhausted | aborted."""
    if run.search.localized:
        return "localized"
    if aborted:
        return "aborted"
    if run.status.returning == "timeout":
        return "timeout"
    if run.status.returning == "battery":
        return "aborted"
    if run.search.exhausted:
        return "exhausted"
    return "aborted"


def _return_reason(run: MissionRun) -> str | None:
    """Why a guard sent the vehicle home before the search concluded (None: none did): the
    battery reserve, or any other guard's reason (a sensor watch, ...) with what it noted."""
    why = run.status.returning
    if why is None or why == "timeout":
        return None
    if why == "battery":
        return "the battery reserve was reached: returned to recovery"
    return next((e.detail for e in reversed(run.status.events) if e.kind == why), f"{why}: returned to recovery")


def summarize(run: MissionRun, tick_times: list[float], wall_s: float, aborted_why: str | None) -> dict:
    """The mission summary (JSON-ready); keys documented in docs/summary.md."""
    m, search = run.mission, run.search
    # the truth is known where the plume is the world: the model sensor, the simulator (whose
    # vehicle reads that plume whichever sensor it reports), or a vent the mission names
    vent = m.true_source() if m.sensor == "model" or is_simulated(run.vehicle) or m.vent_xy else None
    cands = []
    for c in search.candidates(5):
        lat, lon = m.frame.to_geodetic(c["x"], c["y"])
        cands.append({"x": round(c["x"], 2), "y": round(c["y"], 2), "lat": round(float(lat), 7),
                      "lon": round(float(lon), 7), "depth": None if c["depth"] is None else round(c["depth"], 2),
                      "value": round(c["value"], 3), "spacing": round(c["spacing"], 2)})
    contains = None
    if vent is not None:
        fp = search.final_plan
        contains = bool(fp is not None and fp.contains(*vent))
    error = None
    if vent is not None and cands:
        error = round(math.hypot(cands[0]["x"] - vent[0], cands[0]["y"] - vent[1]), 2)
    st = run.last_state
    tt = np.array(tick_times) * 1000.0 if tick_times else np.zeros(1)
    energy = None
    if st is not None and st.battery_wh == st.battery_wh:
        energy = round(st.battery_capacity_wh - st.battery_wh, 2)
    search_time = next((d.t for d in search.decisions if d.kind in ("localized", "source_localized", "exhausted")),
                       None)
    sim_time = st.time_s if st else 0.0
    truths = m.true_sources() if vent is not None else []
    radius = 2 * m.search.final_spacing
    sources = []
    for c in search.sources:
        lat, lon = m.frame.to_geodetic(c["x"], c["y"])
        sources.append({"x": round(c["x"], 2), "y": round(c["y"], 2), "lat": round(float(lat), 7),
                        "lon": round(float(lon), 7), "value": round(c["value"], 3)})
    found = None
    if truths:
        found = sum(any(math.hypot(s["x"] - tx, s["y"] - ty) <= radius for s in sources) for tx, ty in truths) / len(truths)
    scores = []
    fp = search.final_plan
    for tx, ty in truths:  # every true source scored: the best candidate's distance, the final block
        scores.append({"x": round(tx, 2), "y": round(ty, 2),
                       "error_m": round(math.hypot(cands[0]["x"] - tx, cands[0]["y"] - ty), 2) if cands else None,
                       "contained": bool(fp is not None and fp.contains(tx, ty))})
    block = None
    sw, side = getattr(fp, "block_sw", None), getattr(fp, "block_side", None)
    if sw is not None and side is not None:  # a nested survey's block (the lawnmower's is the region)
        block = {"x0": round(sw[0], 3), "y0": round(sw[1], 3), "side": round(side, 3)}
    last_search_t = search.observations[-1][0] if search.observations else 0.0
    by_survey = {k: round(v, 1) for k, v in search.time_by_survey.items()}
    by_survey["return"] = round(max(0.0, sim_time - last_search_t), 1)
    false_refined = None
    if truths:
        false_refined = 0
        for r in search.refined:
            half = 1.5 * search.bins.spacing(r["key"][0])
            if not any(abs(tx - r["x"]) <= half and abs(ty - r["y"]) <= half for tx, ty in truths):
                false_refined += 1
    return {
        "mission": m.name,
        "outcome": outcome_of(run, aborted_why is not None),
        "final_survey_contains_vent": contains,
        "candidates": cands,
        "candidate_edge_m": (round(m.region.distance_inside(cands[0]["x"], cands[0]["y"]), 1)
                             if cands and m.region is not None else None),
        "vent": None if vent is None else {"x": round(vent[0], 2), "y": round(vent[1], 2)},
        "error_m": error,
        "sim_time_s": round(sim_time, 2),
        "search_time_s": search_time,
        "time_by_survey_s": by_survey,
        "distance_m": round(run.distance_m, 1),
        "ticks": run.ticks,
        "wall_time_s": round(wall_s, 3),
        "speedup": round(sim_time / wall_s, 1) if wall_s > 0 else None,
        "tick_ms": {"median": round(float(np.median(tt)), 4), "p99": round(float(np.percentile(tt, 99)), 4),
                    "max": round(float(tt.max()), 4)},
        "surfacings": run.status.gps.surfacings,
        "gps_fixes": run.status.gps.fixes,
        "energy_used_wh": energy,
        "events": [e.as_dict() for e in run.status.events],
        "decisions": [{"t": round(d.t, 1), "kind": d.kind, "text": d.text} for d in search.decisions],
        "survey_depth_m": search.survey_depth,
        "samples_binned": search.samples_binned,
        "sensor_nan": run.status.sensor_nan,
        "abort_reason": aborted_why or (_return_reason(run) if outcome_of(run, False) == "aborted" else None),
        "sources": sources,
        "true_sources": [{"x": round(x, 2), "y": round(y, 2)} for x, y in truths],
        "sources_found_fraction": found,
        "true_source_scores": scores,
        "final_block": block,
        "refined": len(search.refined),
        "refined_bins": [{"key": list(r["key"]), "x": round(r["x"], 1), "y": round(r["y"], 1),
                          "spacing": round(search.bins.spacing(r["key"][0]), 3),
                          "value": round(r["value"], 3), "t": round(r["t"], 1),
                          "unsampled_neighbours": len(search.bins.unsampled_neighbours(tuple(r["key"])))}
                         for r in search.refined],
        "false_refined": false_refined,
        "false_maxima_avoided": search.false_maxima_avoided,
        "seed": m.seed,
        "link": link_counters(run.vehicle),
    }
