"""`make bench`'s cluttered cells (cell/clutter_variants.toml): each planned a few times, with its
planning stage (and the others) per run, its duration against the open cell's and against its
bound with the lines (bounds.py), A6's worst turn, and every transit the planner searched against
the shortest path found for it: the plan's own, or the shortest of a reference search (more OMPL
seeds, more shortcut tries) on the same query."""

from __future__ import annotations

import math
import statistics
from dataclasses import replace

import numpy as np

from palplan.bench.bounds import line_aware_bound
from palplan.bench.targets import BenchTargets
from palplan.bench.variants import load_variants
from palplan.collision.fast import FastWorld
from palplan.collision.shapes import link_primitives
from palplan.errors import PlanningError
from palplan.pipeline import PlanResult, plan
from palplan.planning.subspace import displacement_bounds, level_subspace, reduced_step_factor
from palplan.planning.transit import TransitChecks, plan_transit
from palplan.timing.fit import transit_bounds

REFERENCE_SEEDS = 4  # OMPL seeds of the reference search per searched transit (the plan's own seed is not one)
REFERENCE_TRIES = 200  # random shortcuts per reference path
REFERENCE_SEED_STRIDE = 1000  # the reference seeds: the cell's seed plus multiples of this, far from the job's own


def clutter_figures(variants_file: str, repeat: int) -> dict:
    """The open base cell and every cluttered cell of the variants file, `repeat` plans each."""
    base, variants = load_variants(variants_file)
    open_runs = [plan(str(base)) for _ in range(repeat)]
    open_duration = open_runs[0].trajectory.duration
    cells = []
    for variant in variants:
        runs = [plan(str(variant.cell), edits=variant.edits) for _ in range(repeat)]
        result = runs[0]
        duration = result.trajectory.duration
        with_lines = line_aware_bound(result.robot, result.cell, result.motions)["total_s"]
        transits = transit_figures(result)
        searched = [t for t in transits if t["searched"]]
        cells.append({
            "name": variant.name, "cell_name": result.cell.name, "file": str(variant.cell), "repetitions": repeat,
            "stage_wall_s_median": _median_stages(runs),
            "planning_stage_wall_s": {"median": statistics.median(r.stage_seconds["planning"] for r in runs),
                                      "min": min(r.stage_seconds["planning"] for r in runs),
                                      "max": max(r.stage_seconds["planning"] for r in runs)},
            "trajectory_s": duration, "open_trajectory_s": open_duration, "ratio_to_open": duration / open_duration,
            "line_aware_bound_s": with_lines, "ratio_to_line_aware_bound": duration / with_lines,
            "a6_worst_turn_deg": max(t["a6_turn_deg"] for t in transits),
            "transits": transits,
            "worst_to_shortest": max((t["to_shortest"] for t in searched), default=1.0),
            "mean_to_shortest": statistics.mean(t["to_shortest"] for t in searched) if searched else 1.0,
        })
    return {"file": variants_file, "open_cell": str(base), "open_trajectory_s": open_duration,
            "open_planning_stage_wall_s": statistics.median(r.stage_seconds["planning"] for r in open_runs),
            "cells": cells}


def _median_stages(runs: list[PlanResult]) -> dict[str, float]:
    return {k: statistics.median(r.stage_seconds.get(k, 0.0) for r in runs) for k in runs[0].stage_seconds}


def transit_figures(result: PlanResult) -> list[dict]:
    """Per unique motion: how its transit was found, its length (rad, reduced space) against the
    straight line's, A6's turn, and, for a searched one, the shortest path found for it."""
    cell, robot = result.cell, result.robot
    subspace = level_subspace(cell, robot)
    inflate = cell.motion.clearance_min + cell.planner.padding
    world = FastWorld(cell, robot, inflate, result.tasks)
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, inflate)
    max_step = cell.planner.check_step / reduced_step_factor(radii)
    rows = []
    for motion in result.motions:
        if motion.reuses is not None:
            continue
        stats, transit = motion.plan_stats, motion.transit
        length = float(stats.get("length_rad", 0.0))
        row = {"motion": motion.label, "planner": stats.get("planner"), "searched": bool(stats.get("searched")),
               "length_rad": length, "straight_rad": float(stats.get("straight_rad", 0.0)),
               "vias": len(transit) - 2, "a6_turn_deg": math.degrees(float(np.sum(np.abs(np.diff(transit[:, 3]))))),
               "planning_s": float(stats.get("time_s", 0.0)), "checks": int(stats.get("checks", 0))}
        if row["searched"]:
            shortest = min(length, float(stats.get("searched_length_rad", length)),
                           _reference_length(result, motion, subspace, world, max_step))
            row |= {"shortest_found_rad": shortest, "to_shortest": length / shortest}
        rows.append(row)
    return rows


def _reference_length(result: PlanResult, motion, subspace, world: FastWorld, max_step: float) -> float:
    """The shortest of REFERENCE_SEEDS searches of the same query (other seeds, more tries)."""
    cell, robot = result.cell, result.robot
    top_start = motion.retreat.points[-1] if motion.retreat is not None else motion.start.q
    top_end = motion.approach.points[-1] if motion.approach is not None else motion.end.q
    bounds = transit_bounds(robot, cell, (top_start, top_end), motion.held is not None)
    best = math.inf
    checker = world.path_checker(motion.scenes["transit"])
    roomy = world.path_checker(motion.scenes["transit"], cell.planner.shortcut_room)
    settings = replace(cell.planner, shortcut_tries=REFERENCE_TRIES)
    for k in range(1, REFERENCE_SEEDS + 1):
        try:
            checks = TransitChecks(checker.valid, checker.first_not_free, checker.why_not,
                                   lambda: checker.calls + roomy.calls, roomy.first_not_free)
            _, stats = plan_transit(robot, subspace, top_start, top_end, checks, settings, max_step,
                                    cell.planner.seed + REFERENCE_SEED_STRIDE * k, "reference", bounds=bounds)
        except PlanningError:
            continue
        best = min(best, stats["length_rad"], stats.get("searched_length_rad", math.inf))
    return best


def print_clutter(figures: dict, targets: BenchTargets) -> None:
    print(f"cluttered cells ({figures['file']}; open cell {figures['open_trajectory_s']:.2f} s, planning stage "
          f"{figures['open_planning_stage_wall_s']:.3f} s):")
    print(f"  {'cell':24} {'planning':>9} {'max':>9} {'duration':>9} {'x open':>7} {'bound':>7} {'x bound':>7} "
          f"{'A6 turn':>8} {'worst/shortest':>14}")
    for c in figures["cells"]:
        stage = c["planning_stage_wall_s"]
        print(f"  {c['cell_name']:24} {stage['median']:8.3f}s {stage['max']:8.3f}s {c['trajectory_s']:8.2f}s "
              f"{c['ratio_to_open']:7.2f} {c['line_aware_bound_s']:6.2f}s {c['ratio_to_line_aware_bound']:7.2f} "
              f"{c['a6_worst_turn_deg']:7.1f}d {c['worst_to_shortest']:14.3f}")
        print("    stages " + ", ".join(f"{k} {v:.3f}" for k, v in c["stage_wall_s_median"].items()
                                      if k in ("ik", "lines", "planning", "timing", "validation")) + " s")
        for other in targets.others:
            if other.compared_on == c["cell_name"]:
                verdict = ("palplan quicker" if c["trajectory_s"] < other.trajectory_s else
                           "palplan as quick" if c["trajectory_s"] == other.trajectory_s else "palplan not quicker")
                print(f"    {other.name}: {other.trajectory_s:g} s ({verdict}), plans in {other.planning_s:g} s"
                      + (f", breaks {other.breaks}" if other.breaks else ""))
    for limit, what, key in ((targets.clutter_planning_stage_wall_s, "planning stage <= {:g} s", "stage"),
                             (targets.clutter_ratio_to_open, "duration <= {:g} x the open cell's", "ratio_to_open")):
        if limit is None:
            continue
        missed = [c["cell_name"] for c in figures["cells"]
                  if (c["planning_stage_wall_s"]["median"] if key == "stage" else c[key]) > limit]
        print(f"  {what.format(limit)}: " + ("met on every cell" if not missed else f"not met on {', '.join(missed)}"))
