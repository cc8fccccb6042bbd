"""`verlet-bench report`: user errors are one line and exit 2; success prints the page."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from verlet_bench.cli import main


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda tmp: tmp / "nowhere", "is not a directory"),
        (lambda tmp: tmp, "holds none of manifest.json"),
    ],
    ids=["missing-folder", "empty-folder"],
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
