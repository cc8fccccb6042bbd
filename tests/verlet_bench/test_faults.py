"""Issue 11 points 6, 10 and 16: unwritable folders and unreachable schedulers are found
before any work (one line, exit 2, nothing written); --strict turns failed cells into
exit 1; every command's help lists its exit statuses.

The file-system cases run the CLI without root's bypass of file permissions: the machine's
user is root, so the subprocess drops every capability (CAP_DAC_OVERRIDE among them) with
setpriv; a read-only folder is then read-only for it, as for any other user.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import reference.verlet_engine
from experiments import cluster
from experiments import regression as rg
from verlet_bench.cli import COMMANDS, main

pytestmark = pytest.mark.usefixtures("private_truth_cache")
ROOT = Path(__file__).resolve().parents[2]
NO_CAPS = ["setpriv", "--bounding-set=-all", "--inh-caps=-all", "--ambient-caps=-all"]
SPEC = """
name = "tiny"
[[grid]]
group = "g"
scenario = "pendulum"
duration = "1/60"
dt = "1/240"
runs = [{ engine = "verlet", method = "shake" }]
"""


def unprivileged(*argv: str) -> subprocess.CompletedProcess[str]:
    """`verlet-bench ARGV` with no capabilities, this worktree first on the path."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *sys.path])}
    cmd = [*NO_CAPS, sys.executable, "-m", "verlet_bench.cli", *argv]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)


def one_error_line(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("verlet-bench: error: ")
    return done.stderr


@pytest.fixture
def read_only(tmp_path):
    """A folder no one may write into (restored afterwards, so pytest can remove it)."""
    folder = tmp_path / "ro"
    folder.mkdir()
    yield folder
    folder.chmod(0o755)


def test_check_update_into_a_read_only_baselines_folder_is_refused_before_the_check(read_only):
    shutil.copy(rg.BASELINES / "regression.json", read_only)
    before = (read_only / "regression.json").read_bytes()
    read_only.chmod(0o555)
    done = unprivileged("check", "--baselines", str(read_only), "--update")
    err = one_error_line(done)
    assert f"--baselines: '{read_only}' is not writable" in err
    assert done.stdout == ""  # no cell ran: the check prints its run summary first
    assert (read_only / "regression.json").read_bytes() == before


@pytest.mark.parametrize(
    ("sub", "named"),
    [("", "is not writable"), ("new/D", "cannot be created")],
    ids=["resume-a-read-only-folder", "create-inside-a-read-only-folder"],
)
def test_an_unwritable_out_is_refused_before_any_work(read_only, sub, named):
    out = read_only / sub if sub else read_only
    read_only.chmod(0o555)
    done = unprivileged("run", "pendulum", "--engines", "verlet", "--out", str(out))
    err = one_error_line(done)
    assert "--out" in err and str(out) in err and named in err
    assert list(read_only.iterdir()) == []


def test_a_read_only_cells_folder_of_a_results_folder_is_refused(tmp_path):
    out = tmp_path / "D"
    (out / "cells").mkdir(parents=True)
    (out / "cells").chmod(0o555)
    try:
        done = unprivileged("run", "pendulum", "--engines", "verlet", "--out", str(out))
    finally:
        (out / "cells").chmod(0o755)
    assert f"--out: '{out / 'cells'}' is not writable" in one_error_line(done)
    assert [p.name for p in out.iterdir()] == ["cells"]


def test_a_report_into_a_read_only_results_folder_is_one_line(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    out = tmp_path / "D"
    assert main(["suite", str(spec), "--quiet", "--no-report", "--out", str(out)]) == 0
    before = sorted(p.name for p in out.iterdir())
    out.chmod(0o555)
    try:
        done = unprivileged("report", str(out))
    finally:
        out.chmod(0o755)
    assert f"RESULTS_DIR: '{out}' is not writable" in one_error_line(done)
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.mark.parametrize(
    ("address", "named"),
    [("not-an-address", "missing port number"), ("tcp://127.0.0.1:1", "Timed out")],
    ids=["malformed", "nobody-listens"],
)
def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(
    address, named, tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)  # port 1 refuses: no need to wait
    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    out = tmp_path / "D"
    assert main(["suite", str(spec), "--scheduler", address, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--scheduler: cannot reach {address!r}" in err
    assert named in err
    assert not out.exists()  # no cells/, manifest.json or empty metrics.csv


def test_an_empty_out_is_refused_not_taken_for_the_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the default, results/pendulum, would land here
    assert main(["run", "pendulum", "--engines", "verlet", "--out", ""]) == 2
    assert (
        capsys.readouterr().err
        == "verlet-bench: error: --out: '' is empty; name a results folder\n"
    )
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch, capsys):
    from experiments.store import ResultsStore

    def full(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.root / "cells"))

    monkeypatch.setattr(ResultsStore, "prepare", full)
    out = tmp_path / "D"
    assert main(["run", "pendulum", "--engines", "verlet", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"verlet-bench: error: {out / 'cells'}: No space left on device\n"


# --- point 16: --strict ----------------------------------------------------------------------
@pytest.fixture
def failing_verlet(monkeypatch):
    """The verlet adapter raises (the worker processes are forked: they see it too)."""

    def broken(*args, **kwargs):
        raise RuntimeError("solver broke")

    monkeypatch.setattr(reference.verlet_engine, "simulate", broken)


@pytest.mark.parametrize(
    ("extra", "status"), [([], 0), (["--strict"], 1)], ids=["default", "strict"]
)
def test_strict_makes_a_failed_cell_exit_1(failing_verlet, extra, status, tmp_path, capsys):
    argv = ["run", "pendulum", "--engines", "verlet", "--method", "shake", "--dt", "1/240"]
    argv += ["--duration", "1/60", "--no-report", "--quiet", "--out", str(tmp_path / "D")]
    assert main(argv + extra) == status
    failures = (tmp_path / "D" / "failures.csv").read_text()
    assert "solver broke" in failures  # the cell did fail, either way
    err = capsys.readouterr().err
    assert ("--strict: 1 cells failed" in err) == bool(extra)


def test_strict_suite_passes_when_every_cell_is_done(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    argv = ["suite", str(spec), "--strict", "--quiet", "--no-report"]
    assert main([*argv, "--out", str(tmp_path / "D")]) == 0
    rows = (tmp_path / "D" / "metrics.csv").read_text()
    assert "max_position_error" in rows


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_help_lists_its_exit_statuses(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 " in text and "2 a user error" in text
    if command in ("run", "suite"):
        assert "1 the report failed or, with --strict, a cell failed" in text


def test_a_spec_file_with_a_wildcard_typo_is_one_line_exit_2(tmp_path, capsys):
    spec = tmp_path / "typo.toml"
    spec.write_text(
        SPEC.replace('{ engine = "verlet", method = "shake" }', '{ engine = "*", iteratons = 5 }')
    )
    assert main(["suite", str(spec), "--out", str(tmp_path / "D")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "iteratons: no engine of" in err and "iterations (" in err
    assert not (tmp_path / "D").exists()
