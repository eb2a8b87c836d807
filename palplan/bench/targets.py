"""The benchmark's targets (cell/benchmark.toml) held against its figures: each target with the
figure measured and its status, "met", "not met", or "out of reach" where no plan that keeps the
spec's vertical lines could meet it (the bound with the lines, bounds.py, above the target)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from palplan.cellfile.reader import TomlReader, read_toml

MET, NOT_MET, OUT_OF_REACH, NOT_COMPARED = "met", "not met", "out of reach", "not compared"


@dataclass(frozen=True)
class OtherPlanner:
    """Another planner's figures on one cell, as measured on this machine."""

    name: str
    compared_on: str  # the cell's cell.name
    trajectory_s: float
    planning_s: float
    breaks: str  # what its trajectory breaks ("" if nothing)


@dataclass(frozen=True)
class BenchTargets:
    path: str
    default_plan_wall_s: float
    planning_stage_wall_s: float
    long_job_wall_s: float
    ratio_to_physical_bound: float
    speedup_vs_report_controller: float
    others: tuple[OtherPlanner, ...]
    # the cluttered cells (cell/clutter_variants.toml), if the file sets them
    clutter_planning_stage_wall_s: float | None = None
    clutter_ratio_to_open: float | None = None


@dataclass(frozen=True)
class TargetRow:
    target: str  # what is asked, with its figure
    measured: str  # what was measured
    status: str  # MET, NOT_MET, OUT_OF_REACH or NOT_COMPARED
    note: str = ""  # out of reach: what stands in the way; another planner: what it breaks

    def line(self) -> str:
        return f"{self.target:62} {self.measured:18} {self.status}" + (f" ({self.note})" if self.note else "")


def load_targets(path: str | Path) -> BenchTargets:
    """The targets file; CellError naming the file and the field where it is bad."""
    shown = str(path)
    _, data = read_toml(path)
    reader = TomlReader(shown, data)
    _known(reader, "", data, {"targets", "others"})
    _known(reader, "targets", reader.table("targets"), _TARGET_FIELDS)
    others_data = data.get("others", [])
    if not isinstance(others_data, list):
        raise reader.fail("others", "must be an array of tables ([[others]])")
    others = []
    for i, entry in enumerate(others_data):
        field = f"others[{i}]"
        if not isinstance(entry, dict):
            raise reader.fail(field, "must be a table")
        _known(reader, field, entry, _OTHER_FIELDS)
        others.append(OtherPlanner(
            name=reader.string(f"{field}.name"), compared_on=reader.string(f"{field}.compared_on"),
            trajectory_s=reader.number(f"{field}.trajectory_s", positive=True),
            planning_s=reader.number(f"{field}.planning_s", positive=True),
            breaks=reader.string(f"{field}.breaks") if reader.has(f"{field}.breaks") else ""))
    return BenchTargets(
        path=shown,
        default_plan_wall_s=reader.number("targets.default_plan_wall_s", positive=True),
        planning_stage_wall_s=reader.number("targets.planning_stage_wall_s", positive=True),
        long_job_wall_s=reader.number("targets.long_job_wall_s", positive=True),
        ratio_to_physical_bound=reader.number("targets.ratio_to_physical_bound", min_value=1.0),
        speedup_vs_report_controller=reader.number("targets.speedup_vs_report_controller", positive=True),
        others=tuple(others),
        clutter_planning_stage_wall_s=_optional(reader, "targets.clutter_planning_stage_wall_s", 0.0),
        clutter_ratio_to_open=_optional(reader, "targets.clutter_ratio_to_open", 1.0))


def _optional(reader: TomlReader, field: str, minimum: float) -> float | None:
    return reader.number(field, min_value=minimum) if reader.has(field) else None


_TARGET_FIELDS = {"default_plan_wall_s", "planning_stage_wall_s", "long_job_wall_s", "ratio_to_physical_bound",
                  "speedup_vs_report_controller", "clutter_planning_stage_wall_s", "clutter_ratio_to_open"}
_OTHER_FIELDS = {"name", "compared_on", "trajectory_s", "planning_s", "breaks"}


def _known(reader: TomlReader, table: str, data: dict, fields: set[str]) -> None:
    """A misspelt field would be silently left out: named instead."""
    for key in data:
        if key not in fields:
            raise reader.fail(f"{table}.{key}" if table else key,
                              f"is not a field of the targets file (known: {', '.join(sorted(fields))})")


def target_rows(targets: BenchTargets, cell_name: str, default: dict, long_job: dict | None) -> list[TargetRow]:
    """Every target against the bench's figures (bench.job_figures) of the default plan and, if
    it ran, the long job. A duration target palplan misses is out of reach where the bound with
    the lines is above it; the other planners are compared only on the cell they were measured on."""
    rows = [_wall_row("the default plan to its checked, exported trajectory", default, targets.default_plan_wall_s),
            _at_most("the planning stage (every transit query)", default["stage_wall_s_median"]["planning"],
                     targets.planning_stage_wall_s, "s", 3)]
    if long_job is not None:
        rows.append(_wall_row(f"the long job ({long_job['boxes']} boxes) to its exported trajectory", long_job,
                              targets.long_job_wall_s))
    duration, with_lines = default["trajectory_s"], default["line_aware_bound_s"]
    bound = default["physical_bound_s"]
    ratio = targets.ratio_to_physical_bound
    rows.append(_duration_row(f"duration <= {ratio:g} x the physical bound ({bound:.2f} s)", duration,
                              f"{duration:.2f} s ({duration / bound:.2f} x)", ratio * bound, with_lines))
    controller = default["report_controller"]["total_s"]
    speedup = targets.speedup_vs_report_controller
    rows.append(_duration_row(f"{speedup:g} x quicker than the report's controller ({controller:.2f} s)", duration,
                              f"{duration:.2f} s ({controller / duration:.2f} x)", controller / speedup, with_lines))
    for other in targets.others:
        asked = f"quicker than {other.name}: {other.trajectory_s:g} s"
        if other.compared_on != cell_name:
            rows.append(TargetRow(asked, "-", NOT_COMPARED, f"measured on cell {other.compared_on!r}, "
                                                            f"this is {cell_name!r}"))
            continue
        row = _duration_row(asked, duration, f"{duration:.2f} s", other.trajectory_s, with_lines)
        # the figures are of a plan that passed its checks (pipeline.plan raises otherwise)
        them = f"it plans in {other.planning_s:g} s" + (
            f" and breaks {other.breaks}; palplan's plan passes every check" if other.breaks else "")
        rows.append(row if row.note else replace(row, note=them))
    return rows


def _wall_row(what: str, figures: dict, limit: float) -> TargetRow:
    wall = figures["wall_to_export_s"]
    return TargetRow(f"{what} <= {limit:g} s", f"{wall['median']:.2f} s (min {wall['min']:.2f})",
                     MET if wall["median"] <= limit else NOT_MET)


def _at_most(what: str, value: float, limit: float, unit: str, digits: int) -> TargetRow:
    return TargetRow(f"{what} <= {limit:g} {unit}", f"{value:.{digits}f} {unit}", MET if value <= limit else NOT_MET)


def _duration_row(asked: str, duration: float, measured: str, limit: float, with_lines: float) -> TargetRow:
    """Met if the trajectory lasts at most `limit` (s); else out of reach if the bound with the
    lines is above it."""
    if duration <= limit:
        return TargetRow(asked, measured, MET)
    if with_lines > limit:
        return TargetRow(asked, measured, OUT_OF_REACH, f"the bound with the lines, {with_lines:.2f} s, "
                                                          f"is above {limit:.2f} s")
    return TargetRow(asked, measured, NOT_MET)
