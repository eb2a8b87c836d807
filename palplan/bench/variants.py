"""`make variants`, `make clutter`: a cell and its variants (cell/variants.toml,
cell/clutter_variants.toml) planned one after another, with their trajectories' durations,
planning stages and the total. A change to the planner is judged on all of them, not on one cell:
a change that shortens the default cell can lengthen others."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from palplan.cellfile.reader import read_toml
from palplan.errors import CellError, PalplanError
from palplan.pipeline import plan


@dataclass(frozen=True)
class Variant:
    """One cell to plan: the base's file with edits, or a cell file of its own (with edits)."""

    name: str
    cell: Path
    edits: dict[str, Any] = field(default_factory=dict)


def load_variants(path: str | Path) -> tuple[Path, list[Variant]]:
    """The base cell file and each variant; errors name the file and the field. A variant gives
    edits of the base, or `cell`, a cell file of its own (relative to the variants file)."""
    shown = str(path)
    _, data = read_toml(path)
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise CellError(shown, "base", "must name the cell file the variants edit")
    variants = data.get("variants")
    if not isinstance(variants, list) or not variants:
        raise CellError(shown, "variants", "must be a non-empty array of tables")
    folder = Path(path).parent
    out = []
    for i, variant in enumerate(variants):
        name, cell = variant.get("name"), variant.get("cell")
        edits = variant.get("edits", {} if cell is not None else None)
        if not isinstance(name, str) or not name:
            raise CellError(shown, f"variants[{i}].name", "must be a non-empty string")
        if cell is not None and (not isinstance(cell, str) or not cell):
            raise CellError(shown, f"variants[{i}].cell", "must name a cell file")
        if not isinstance(edits, dict) or (cell is None and not edits):
            raise CellError(shown, f"variants[{i}].edits", "must be a table of cell fields and their values")
        out.append(Variant(name, folder / (cell or base), edits))
    return folder / base, out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="palplan-variants")
    parser.add_argument("file", nargs="?", default="cell/variants.toml", help="the variants file")
    parser.add_argument("--optimise", action="store_true",
                        help="with the cell's optimiser on (palplan plan --optimise)")
    args = parser.parse_args(argv)
    extra = {"optimiser.enabled": True} if args.optimise else {}
    try:
        base, variants = load_variants(args.file)
    except CellError as exc:
        print(f"palplan-variants: {exc}", file=sys.stderr)
        return 2
    total, planning, failed = 0.0, 0.0, 0
    for variant in [Variant("the base cell", base), *variants]:
        began = time.perf_counter()
        try:
            result = plan(str(variant.cell), edits=variant.edits | extra)
        except PalplanError as exc:
            failed += 1
            print(f"  {variant.name:55s} FAILED: {str(exc).splitlines()[0]}")
            continue
        duration, stage = result.trajectory.duration, result.stage_seconds["planning"]
        total, planning = total + duration, planning + stage
        print(f"  {variant.name:55s} {duration:8.3f} s   (planning stage {stage:.3f} s, "
              f"planned in {time.perf_counter() - began:.1f} s)", flush=True)
    print(f"  {'total':55s} {total:8.3f} s over {len(variants) + 1 - failed} cells "
          f"(planning stages {planning:.3f} s)" + (f"; {failed} failed" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
