"""Reading a results folder: robust to missing files, broken cells and shared cells."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from experiments.labels import label_of
from experiments.spec import read_spec
from experiments.store import ResultsStore
from reports import write_report
from reports.load import ResultsError, load_results
from tests.reports.pages import PNG_SIGNATURE, parse_page


@pytest.mark.parametrize(
    ("engine", "settings", "label"),
    [
        ("verlet", {"method": "shake", "integrator": "verlet"}, "verlet shake"),
        ("verlet", {"method": "shake", "integrator": "euler"}, "verlet euler+shake"),
        ("verlet", {"method": "shake", "solver": "direct"}, "verlet shake-direct"),
        ("mujoco", {"integrator": "RK4"}, "mujoco rk4"),
        ("pymunk", {"iterations": 10}, "pymunk"),
    ],
    ids=["verlet-method", "verlet-euler", "verlet-direct", "mujoco-integrator", "pymunk-plain"],
)
def test_labels_name_engine_and_variant(engine, settings, label):
    assert label_of(engine, settings) == label


def test_not_a_results_folder_is_one_clear_error(tmp_path: Path):
    with pytest.raises(ResultsError, match="is not a directory"):
        load_results(tmp_path / "missing")
    with pytest.raises(ResultsError, match=r"holds none of manifest\.json"):
        load_results(tmp_path)


def test_a_cell_two_groups_share_is_in_both(fixture_report: Path):
    results = load_results(fixture_report)
    shared = {c.key for c in results.group("iterations") if not c.is_truth} & {
        c.key for c in results.group("stability-map") if not c.is_truth
    }
    # the fixture's chain at dt = 1/60 with 1 and 20 jakobsen sweeps is asked for by both
    assert len(shared) == 2


def small_copy(src: Path, dst: Path, scenario: str) -> Path:
    """A copy of ``src`` holding only the cells of ``scenario`` (and its CSV rows)."""
    dst.mkdir()
    shutil.copy(src / "manifest.json", dst)
    (dst / "cells").mkdir()
    results = load_results(src)
    keep = {c.key for c in results.cells if c.scenario == scenario}
    for key in keep:
        if (src / "cells" / f"{key}.npz").exists():
            shutil.copy(src / "cells" / f"{key}.npz", dst / "cells")
    for name in ("metrics.csv", "failures.csv"):
        lines = (src / name).read_text().splitlines()
        body = [ln for ln in lines[1:] if ln.split(",", 1)[0] in keep]
        (dst / name).write_text("\n".join([lines[0], *body]) + "\n")
    return dst


def test_missing_tables_and_a_broken_cell_still_render(fixture_report: Path, tmp_path: Path):
    root = small_copy(fixture_report, tmp_path / "partial", "chain")
    (root / "metrics.csv").unlink()
    (root / "failures.csv").unlink()
    broken = sorted((root / "cells").glob("*.npz"))[0]
    broken.write_bytes(b"not a zip file")
    results = load_results(root)
    problems = " ".join(results.problems)
    assert "metrics.csv: missing" in problems and "failures.csv: missing" in problems
    assert broken.name in problems
    # the cells' own config still names their scenario and group
    assert results.group("headline")
    index = write_report(root)
    page = parse_page(index)
    text = index.read_text()
    assert broken.name in text  # listed under "Could not read"
    assert page.tables and page.tables[0].rows
    for src in page.images:
        assert (root / src).read_bytes()[:8] == PNG_SIGNATURE


def test_report_can_go_to_another_folder(fixture_report: Path, tmp_path: Path):
    root = small_copy(fixture_report, tmp_path / "pend", "pendulum")
    out = tmp_path / "elsewhere"
    index = write_report(root, out)
    assert index == out / "index.html"
    assert (out / "report.md").is_file()
    assert not (root / "index.html").exists()
    for src in parse_page(index).images:
        assert (out / src).is_file()


def test_a_cell_that_did_not_run_keeps_its_engine_and_variant_name(tmp_path: Path):
    # an unsupported cell has no cell file: failures.csv carries the name it was asked for,
    # so MuJoCo's two integrators stay two rows ("mujoco euler", "mujoco rk4") in its table
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(
        'name = "n"\n[[grid]]\ngroup = "g"\nscenario = "cloth-3d"\n'
        'runs = [{ engine = "mujoco", integrator = ["euler", "rk4"] }, { engine = "pymunk" }]\n'
    )
    spec, _ = read_spec(spec_file)
    store = ResultsStore(tmp_path / "out")
    runs = [e for e in spec.entries if e.cell.role == "run"]
    for e in runs:
        store.write_failure(e.cell, e.group, "unsupported", "needs a planar model")
    store.write_tables(runs)
    labels = sorted(c.label for c in load_results(tmp_path / "out").cells)
    assert labels == ["mujoco euler", "mujoco rk4", "pymunk"]


@pytest.mark.parametrize(
    ("scenario", "pins", "said"),
    [
        # the world build holds the rope's closing link by a tendon equality
        ("hanging-rope", "world", ["1 tendon equalities", "solref"]),
        # the held build is one chain of hinges, its two pins held by connect equalities
        ("hanging-rope", "connect", ["connect: 2 pins held as bobs", "solref"]),
        # the cloth's held build keeps tendon loops and adds the holds: both are said
        ("cloth", "connect", ["25 tendon equalities", "connect: 2 pins held as bobs"]),
        # a tree from one pin: nothing soft to say
        ("pendulum", "world", []),
    ],
    ids=["rope-world", "rope-connect", "cloth-connect", "pendulum"],
)
def test_mujocos_soft_holds_are_said_under_the_table(scenario, pins, said):
    from experiments.scenarios import make_scenario
    from reference import get_engine
    from reports.load import constraint_note

    model = make_scenario(scenario).model
    settings = get_engine("mujoco").simulate(model, 1 / 240, 1, pins=pins).settings
    note = constraint_note(settings)
    assert all(s in note for s in said), note
    assert said or note == ""
