"""Bad cell files: a clear error that names the file, the field and the reason."""

from __future__ import annotations

import pytest

from palplan.bench.variants import load_variants
from palplan.cellfile import load_cell
from palplan.cli import build_parser, main
from palplan.errors import CellError
from tests.conftest import DEFAULT_CELL, ROOT


def _edit(path, old, new):
    """Replace `old` in the file; with a [table] heading for `old`, add `new` to the file in that
    table instead (a solver setting the default cell leaves at its default)."""
    text = path.read_text()
    if old.startswith("["):
        path.write_text(f"{text}\n{old}\n{new}\n")
        return
    assert old in text
    path.write_text(text.replace(old, new, 1))


@pytest.mark.parametrize("old,new,field", [
    ("mass_kg = 5.0", "mass_kg = -5.0", "box.mass_kg"),
    ("layers = 3", "layers = \"three\"", "pallet.layers"),
    ("support = \"conveyor\"", "support = \"belt\"", "pick.support"),
    ("dwell_s = 0.2 ", "dwell_seconds = 0.2 ", "motion.dwell_s"),
    ("shape = \"cylinder\"", "shape = \"cone\"", "obstacles[1].shape"),
    ("size_m = [0.40, 1.20, 0.5425]", "size_m = [0.40, 1.20]", "obstacles[2].size_m"),
    ("urdf = \"kr5_r850.urdf\"", "urdf = \"missing.urdf\"", "robot.urdf"),
    ("stacks_xy_m = [[0.0, -0.15], [0.0, 0.15]]", "stacks_xy_m = [[0.0, -0.25], [0.0, 0.15]]",
     "pallet.stacks_xy_m[0]"),
    ("[timing]", "line_extensions_m = [0.10, 0.05]", "timing.line_extensions_m"),
    ("[timing]", "line_top_accelerations = [0.3, 0.0]", "timing.line_top_accelerations"),
    ("[timing]", "line_top_accelerations = [1.5]", "timing.line_top_accelerations[0]"),
])
def test_errors_name_file_field_and_reason(cell_copy, old, new, field):
    _edit(cell_copy, old, new)
    with pytest.raises(CellError) as info:
        load_cell(cell_copy)
    assert info.value.field == field
    assert str(cell_copy) in str(info.value) and info.value.reason


def test_cli_exits_2_on_a_bad_cell_and_writes_nothing(cell_copy, tmp_path, capsys):
    _edit(cell_copy, "[planner]", "seed = -1")
    out = tmp_path / "out"
    assert main(["plan", str(cell_copy), "--out", str(out)]) == 2
    assert "planner.seed" in capsys.readouterr().err
    assert not out.exists() or not any(out.rglob("*"))


@pytest.mark.parametrize("text, edit", [
    ("optimiser.tilt=false", ("optimiser.tilt", False)),
    ("motion.tilt_max_deg = 1.5", ("motion.tilt_max_deg", 1.5)),
    ("optimiser.knots=[10, 50, 10]", ("optimiser.knots", [10, 50, 10])),
    ('cell.name="two words"', ("cell.name", "two words")),
    ("cell.name=mine", ("cell.name", "mine")),  # not TOML: the text itself
])
def test_set_reads_a_field_and_a_toml_value(text, edit):
    args = build_parser().parse_args(["plan", "cell.toml", "--set", text, "--set", "planner.seed=3"])
    assert args.edits == [edit, ("planner.seed", 3)]


@pytest.mark.parametrize("text", ["motion.tilt_max_deg", "=1.5", "motion.tilt_max_deg="])
def test_set_without_a_field_or_a_value_is_a_usage_error(text, capsys):
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["plan", "cell.toml", "--set", text])
    assert info.value.code == 2 and "FIELD=VALUE" in capsys.readouterr().err


def test_set_of_a_field_the_file_lacks_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(DEFAULT_CELL), "--out", str(out), "--set", "motion.tilt_max=2"]) == 2
    assert "motion.tilt_max: cannot be edited: no such field in the file" in capsys.readouterr().err
    assert not out.exists() or not any(out.rglob("*"))


def test_not_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[cell\nname=")
    with pytest.raises(CellError, match="not valid TOML"):
        load_cell(bad)


def test_a_slot_inside_the_robot_base_is_a_bad_cell(cell_copy, tmp_path, capsys):
    """The pallet moved to (-0.097, 0.526): stack 1's boxes reach 4 mm into the cylindrical robot
    base (its radius 0.24, the boxes' near side at y = 0.236). A cell no plan can keep: exit 2,
    naming the field, the slots and the obstacle, before any planning."""
    _edit(cell_copy, "center_m = [0.0, 0.60, 0.05]", "center_m = [-0.097, 0.526, 0.05]")
    out = tmp_path / "out"
    assert main(["plan", str(cell_copy), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pallet.stacks_xy_m" in err
    assert "the slot of box 1 (stack 1, layer 1) is 4.0 mm into cylinder_base" in err
    assert "the slot of box 3 (stack 1, layer 2) is 4.0 mm into cylinder_base" in err
    assert "box 2" not in err  # stack 2 is clear
    assert not out.exists() or not any(out.rglob("*"))


def test_edits_set_fields_before_the_cell_is_read(cell_copy):
    plain = load_cell(cell_copy)
    moved = load_cell(cell_copy, {"pick.center_m": [0.66, 0.25, 0.62], "obstacles[3].center_m": [0.05, 0.62, 0.05]})
    assert moved.pick.center.tolist() == [0.66, 0.25, 0.62]
    pallet = next(o for o in moved.obstacles if o.name == moved.pallet.obstacle)
    assert pallet.center.tolist() == [0.05, 0.62, 0.05]
    assert moved.sha256 != plain.sha256  # the record of a plan tells the edited cell from the file
    with pytest.raises(CellError) as info:
        load_cell(cell_copy, {"pick.centre_m": [0.66, 0.25, 0.62]})
    assert info.value.field == "pick.centre_m"
    with pytest.raises(CellError) as info:
        load_cell(cell_copy, {"obstacles[9].center_m": [0.0, 0.0, 0.0]})
    assert info.value.field == "obstacles[9].center_m"
    with pytest.raises(CellError) as info:  # an edited value is checked like the file's own
        load_cell(cell_copy, {"box.mass_kg": -1.0})
    assert info.value.field == "box.mass_kg"


def test_the_variants_file_names_cells_that_load():
    base, variants = load_variants(ROOT / "cell" / "variants.toml")
    assert base.resolve() == DEFAULT_CELL.resolve() and len(variants) >= 6
    for variant in variants:
        cell = load_cell(variant.cell, variant.edits)
        assert cell.pick.center.tolist() == variant.edits["pick.center_m"], variant.name


def test_the_clutter_variants_file_names_cells_of_their_own():
    base, variants = load_variants(ROOT / "cell" / "clutter_variants.toml")
    assert base.resolve() == DEFAULT_CELL.resolve() and len(variants) >= 4
    for variant in variants:
        cell = load_cell(variant.cell, variant.edits)
        assert cell.name == variant.cell.stem and len(cell.obstacles) > 4, variant.name


def test_a_variants_file_without_a_base_is_named(tmp_path):
    bad = tmp_path / "variants.toml"
    bad.write_text('[[variants]]\nname = "x"\nedits = { "pick.center_m" = [0.6, 0.2, 0.62] }\n')
    with pytest.raises(CellError) as info:
        load_variants(bad)
    assert info.value.field == "base" and str(bad) in str(info.value)
