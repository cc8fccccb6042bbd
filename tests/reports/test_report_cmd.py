"""`verlet-bench report`: user errors are one line and exit 2; success prints the page."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from verlet_bench.cli import main


def bench_only(tmp: Path) -> Path:
    """A folder that `verlet-bench bench --out` made, nothing else in it."""
    (tmp / "bench.json").write_text("{}")
    return tmp


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda tmp: tmp / "nowhere", "is not a directory"),
        (lambda tmp: tmp, "holds none of manifest.json"),
        (bench_only, "bench --markdown"),
    ],
    ids=["missing-folder", "empty-folder", "bench-json-alone"],
)
def test_user_errors_are_one_line_exit_2(tmp_path, capsys, make, needle):
    code = main(["report", str(make(tmp_path))])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_out_that_is_a_file_is_a_user_error(fixture_report, tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert main(["report", str(fixture_report), "--out", str(target)]) == 2
    assert "--out" in capsys.readouterr().err


def test_help_has_an_example():
    out = subprocess.run(
        [sys.executable, "-m", "verlet_bench.cli", "report", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "example: verlet-bench report" in out and "--out" in out


def test_report_command_writes_the_page(fixture_report: Path, tmp_path: Path, capsys):
    from tests.reports.test_load import small_copy

    root = small_copy(fixture_report, tmp_path / "chain", "chain")
    assert main(["report", str(root)]) == 0
    printed = capsys.readouterr().out.strip()
    assert Path(printed) == root / "index.html"
    assert (root / "report.md").is_file() and (root / "figures").is_dir()


def test_format_writes_svg_and_pdf_that_the_pages_link(fixture_report: Path, tmp_path: Path):
    from tests.reports.test_load import small_copy

    root = small_copy(fixture_report, tmp_path / "projectile", "projectile")  # two figures
    assert main(["report", str(root), "--format", "png,svg,pdf"]) == 0
    pngs = sorted((root / "figures").glob("*.png"))
    assert len(pngs) >= 2
    page = (root / "index.html").read_text()
    md = (root / "report.md").read_text()
    listed = set(json.loads((root / ".report-files.json").read_text()))
    for png in pngs:
        for fmt, magic in (("svg", b"<?xml"), ("pdf", b"%PDF-")):
            other = png.with_suffix(f".{fmt}")
            assert other.read_bytes().startswith(magic), other
            rel = other.relative_to(root).as_posix()
            assert f'<a class="format" href="{rel}">{fmt}</a>' in page
            assert f"[{fmt}]({rel})" in md
            assert rel in listed  # the report owns it: the next report may remove it
    every = sorted((root / "figures").glob("*"))
    assert main(["report", str(root)]) == 0  # the default: the formats it wrote before
    assert sorted((root / "figures").glob("*")) == every
    assert main(["report", str(root), "--format", "png"]) == 0  # the others were ours
    assert sorted((root / "figures").glob("*")) == pngs
    assert 'class="format"' not in (root / "index.html").read_text()


def test_svg_and_pdf_files_are_the_same_for_the_same_figure(tmp_path: Path):
    import matplotlib.pyplot as plt

    from reports import figures

    figures.use_style(("png", "svg", "pdf"))
    try:
        for name in ("a", "b"):
            fig, ax = plt.subplots()
            ax.plot([1, 2, 3], [1e-3, 1e-5, 1e-9], label="x")
            ax.set_yscale("log")
            figures.save_png(fig, tmp_path / f"{name}.png")
    finally:
        figures.use_style()
    for fmt in ("svg", "pdf"):  # no date, fixed ids: a re-report rewrites the same bytes
        assert (tmp_path / f"a.{fmt}").read_bytes() == (tmp_path / f"b.{fmt}").read_bytes()


@pytest.mark.parametrize(
    "argv",
    [
        ["report", "RESULTS", "--format", "png,jpg"],
        ["report", "RESULTS", "--format", ","],
        ["run", "pendulum", "--format", "gif"],
        ["suite", "--format", "tiff"],
    ],
    ids=["report-jpg", "report-empty", "run-gif", "suite-tiff"],
)
def test_a_bad_format_is_one_line_exit_2(fixture_report, tmp_path, capsys, argv):
    argv = [str(fixture_report) if a == "RESULTS" else a for a in argv]
    out = tmp_path / "never"
    code = main([*argv, "--out", str(out)] if argv[0] != "report" else argv)
    err = capsys.readouterr().err
    value = argv[argv.index("--format") + 1]
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("verlet-bench: error: --format: ") and repr(value) in err
    assert not out.exists()  # refused before any cell ran
