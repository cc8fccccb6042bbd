"""The `verlet-bench` CLI: the issue's acceptance points 1-3, help texts, the report hook."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import types

import pytest

from experiments.store import TIMING_METRICS
from reports.naming import fmt
from verlet_bench.cli import main

pytestmark = pytest.mark.usefixtures("private_truth_cache")

EXE = [shutil.which("verlet-bench") or "verlet-bench"]  # the installed console script


def rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


# --- acceptance 1 (pendulum_run: tests/verlet_bench/conftest.py) ------------------------
def supporting(scenario: str, **params: float) -> set[str]:
    """The registered engines under test whose `supports` accepts the scenario's model:
    what `run` without --engines must run (read from the engines, so a new engine counts
    too; the truths are not among them)."""
    from experiments.scenarios import make_scenario
    from reference import get_engine
    from reference.registry import tested_engine_names

    model = make_scenario(scenario, params).model
    return {name for name in tested_engine_names() if get_engine(name).supports(model)}


# the exact truth unlabelled, verlet once per method, every other engine once
EXPECTED_ENGINES = (
    {(name, "") for name in supporting("pendulum", amplitude=60) - {"verlet"}}
    | {("verlet", method) for method in ("shake", "jakobsen", "xpbd")}
    | {("exact", "")}
)


def test_acceptance_1_a_metrics_row_per_engine_and_metric(pendulum_run):
    table = rows(pendulum_run / "metrics.csv")
    assert {(r["engine"], r["method"]) for r in table} == EXPECTED_ENGINES
    scored = {(r["engine"], r["method"]) for r in table if r["metric"] == "max_position_error"}
    assert scored == EXPECTED_ENGINES - {("exact", "")}  # the truth is not scored
    for r in table:
        assert r["dt"] == repr(1 / 240) and r["duration"] == "10.0"
    assert (pendulum_run / "manifest.json").exists() and (pendulum_run / "failures.csv").exists()


def test_run_prints_the_headline_table_the_folder_stores(tmp_path, capsys, private_truth_cache):
    out = tmp_path / "p"
    argv = ["run", "pendulum", "--engines", "verlet,pymunk", "--duration", "2", "--no-report"]
    assert main([*argv, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    head = next(k for k, line in enumerate(lines) if line.startswith("engine "))
    col = lines[head].index("max position error")
    printed = {}
    for line in lines[head + 2 : head + 6]:
        label = line[: lines[head].index("status")].strip()
        printed[label] = line[col:].split()[0]
    stored = {
        ("verlet " + r["method"]) if r["engine"] == "verlet" else r["engine"]: float(r["value"])
        for r in rows(out / "metrics.csv")
        if r["metric"] == "max_position_error"
    }
    assert (
        set(printed) == set(stored) == {"verlet shake", "verlet jakobsen", "verlet xpbd", "pymunk"}
    )

    for label, value in stored.items():  # the stored value, as the report formats it
        assert printed[label].rstrip("*") == fmt(value), label
    # the best is marked: second-order SHAKE, 150x below pymunk and 600x below the
    # first-order sweeps at 1/240 s (measured 8.8e-5, 0.014, 0.057 m over 2 s)
    assert [k for k, v in printed.items() if v.endswith("*")] == ["verlet shake"]


# The engines' own numbers at this configuration (once pinned here from the engine notes,
# which recorded this program's output) are the regression baseline's to hold:
# experiments/baselines/regression.json (`verlet-bench check`). What stays here follows from
# each method's order and symmetry, not from an earlier run.


def test_acceptance_1_mujoco_rk4_is_near_exact(pendulum_run):
    (row,) = [
        r
        for r in rows(pendulum_run / "metrics.csv")
        if r["engine"] == "mujoco"
        and r["metric"] == "max_position_error"
        and '"integrator":"rk4"' in r["settings"]
    ]
    # fourth order: (omega dt)^4 * omega t = (3.13 / 240)^4 * 31 = 9e-7 rad-scale at 10 s
    assert float(row["value"]) < 1e-6


def test_acceptance_1_shake_is_time_reversible_and_conserves_energy(pendulum_run):
    table = {
        r["metric"]: float(r["value"])
        for r in rows(pendulum_run / "metrics.csv")
        if r["method"] == "shake" and r["metric"] != "stability"
    }
    assert table["reversal_error"] < 1e-9  # symmetric method: round-off over 2400 steps
    # second order, symplectic: bounded energy error of order (omega dt)^2 = 1.7e-4
    assert table["energy_error_max"] < 1e-3
    # Verlet's frequency shift (omega dt)^2 / 24 = 7e-6, larger at 60 degrees: below 1e-4
    assert abs(table["period_error"]) < 1e-4


# --- acceptance 2 -----------------------------------------------------------------------
SMALL_SPEC = """
name = "small"
[[grid]]
group = "dt-ladder"
scenario = "pendulum"
params = { amplitude = 60 }
duration = 5
dt = ["1/240", "1/480"]
runs = [
  { engine = "verlet", method = ["shake", "jakobsen", "xpbd"] },
  { engine = "pymunk" },
  { engine = "pybullet" },
  { engine = "mujoco", integrator = ["euler", "rk4"] },
]
"""


def comparable(path):
    """metrics.csv rows with the timing values blanked (they differ between runs)."""
    out = []
    for r in rows(path):
        if r["metric"] in TIMING_METRICS:
            r["value"] = "timing"
        out.append(r)
    return out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, private_truth_cache):
    base = tmp_path_factory.mktemp("small")
    spec = base / "small.toml"
    spec.write_text(SMALL_SPEC)
    out = base / "whole"
    cmd = [*EXE, "suite", str(spec), "--out", str(out), "--quiet", "--no-report"]
    subprocess.run(cmd, check=True, capture_output=True)
    return spec, out


@pytest.mark.parametrize(
    "sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM], ids=["kill", "ctrl-c", "sigterm"]
)
def test_acceptance_2_an_interrupted_suite_resumes_to_the_same_metrics(
    uninterrupted, tmp_path, sig
):
    spec, whole = uninterrupted
    out = tmp_path / "cut"
    cmd = [*EXE, "suite", str(spec), "--out", str(out), "--quiet", "--no-report", "--workers", "1"]
    # A child inherits an ignored SIGINT (POSIX: a background job's, or this test process's
    # when a library of an earlier test set SIG_IGN), and Python then never raises
    # KeyboardInterrupt; a terminal's Ctrl-C reaches a foreground command whose SIGINT is
    # the default, so the child starts with that.
    proc = subprocess.Popen(
        cmd,
        start_new_session=True,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list(out.glob("cells/[0-9a-f]*.npz"))) >= 4:  # finished cells, not temporaries
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the suite finished before it could be interrupted"
    if sig == signal.SIGTERM:
        proc.send_signal(sig)  # to the command alone, as `timeout` and batch schedulers do
    else:
        os.killpg(proc.pid, sig)  # the whole process group, as a terminal's Ctrl-C does
    _, err = proc.communicate(timeout=30)
    if sig != signal.SIGKILL:
        assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
        assert "rerun to resume" in err and "Traceback" not in err
        assert (out / "metrics.csv").is_file()  # the tables of the cells done so far
    finished = len(list(out.glob("cells/[0-9a-f]*.npz")))
    assert 4 <= finished < 14  # stopped midway: 14 cells in all
    if sig == signal.SIGKILL:  # what a kill during a cell write leaves behind
        done = sorted(out.glob("cells/[0-9a-f]*.npz"))[0]
        data = done.read_bytes()
        (out / "cells" / ".tmp-partial.npz").write_bytes(data[: len(data) // 2])
        done.write_bytes(data[: len(data) // 3])  # a truncated cell: not finished
    rerun = subprocess.run([*cmd, "--json"], check=True, capture_output=True, text=True)
    doc = json.loads(rerun.stdout)  # suite --json (docs/JSON.md): the resume in numbers
    kept = finished - (sig == signal.SIGKILL)  # the truncated cell runs again
    total = len(list(whole.glob("cells/[0-9a-f]*.npz")))  # 14 runs and their 2 truths
    assert (doc["command"], doc["exit_status"], doc["cells"]["total"]) == ("suite", 0, total)
    assert (doc["cells"]["skipped"], doc["cells"]["done"]) == (kept, total - kept)
    assert comparable(out / "metrics.csv") == comparable(whole / "metrics.csv")
    assert not list(out.glob("cells/.tmp-*"))  # the leftover was removed, never read


# --- acceptance 3 -----------------------------------------------------------------------
USER_ERRORS = {
    "unknown-scenario": (["run", "pendullum"], "pendullum"),
    "unknown-engine": (["run", "pendulum", "--engines", "verlet,bullet"], "bullet"),
    "unknown-param": (["run", "pendulum", "--set", "ampl=3"], "ampl"),
    "release-after-the-end": (
        ["run", "hanging-rope", "--set", "release_at=2", "--duration", "1"],
        "--set release_at: the release at 2 s is not before the end of the run (1 s)",
    ),
    "release-off-the-step-grid": (
        ["run", "hanging-rope", "--set", "release_at=0.5001"],
        "--set release_at: the release at 0.5001 s is not on the step grid",
    ),
    "duration-off-the-dt-grid": (  # named as the user gave them, not as the spec grid run builds
        ["run", "rope", "--dt", "0.003", "--duration", "1"],
        "--duration / --dt: 1 s is not a whole number of steps of dt 0.003 s",
    ),
    "duration-off-the-default-dt": (
        ["run", "rope", "--duration", "1.001"],
        "--duration: 1.001 s is not a whole number of steps of dt 0.00416667 s",
    ),
    "no-engine-can-run-it": (  # nothing to compare: said before a truth is solved (stranger)
        ["run", "soft-body", "--engines", "newton-xpbd"],
        "--engines: none of them can run soft-body (newton-xpbd: ",
    ),
    "setting-typo": (  # the similar name said, as a spec's wildcard says it (stranger)
        ["run", "pendulum", "--engines", "newton-xpbd", "--setting", "iteratons=5"],
        "--setting iteratons: none of the engines newton-xpbd has it; similar: iterations",
    ),
    "setting-of-an-unknown-engine": (
        ["run", "pendulum", "--engines", "verlet", "--setting", "verlett.iterations=3"],
        "'verlett' is unknown; valid engines:",
    ),
    "bad-param": (["run", "pendulum", "--set", "amplitude=wide"], "amplitude"),
    "set-without-equals": (["run", "pendulum", "--set", "amplitude"], "--set"),
    "bad-dt": (["run", "pendulum", "--dt", "1/0"], "--dt"),
    "negative-dt": (["run", "pendulum", "--dt", "-0.01"], "--dt"),
    "bad-duration": (["run", "pendulum", "--duration", "long"], "--duration"),
    "bad-iterations": (["run", "pendulum", "--iterations", "many"], "--iterations"),
    "bad-method": (["run", "pendulum", "--method", "rk4"], "--method"),
    "method-nobody-has": (
        ["run", "pendulum", "--engines", "pymunk", "--method", "shake"],
        "method",
    ),
    "bad-workers": (["run", "pendulum", "--workers", "0"], "--workers"),
    "missing-spec": (["suite", "no/such/spec.toml"], "spec.toml"),
    # issue 11 point 7: the work is estimated and refused up front, naming the limit
    "substeps-beyond-max-steps": (
        ["run", "pendulum", "--engines", "verlet", "--substeps", "1000000000"],
        "steps x substeps 1000000000, above the limit of 5000000 (raise it with --max-steps)",
    ),
    "recording-beyond-max-memory": (
        ["run", "rope", "--set", "particles=500", "--duration", "10000", "--max-memory", "4GiB"],
        "set record_every or raise --max-memory",
    ),
    "spec-beyond-max-cells": (["run", "pendulum", "--max-cells", "3"], "--max-cells"),
    "bad-max-memory": (["run", "pendulum", "--max-memory", "lots"], "--max-memory: 'lots'"),
    "bad-max-steps": (["run", "pendulum", "--max-steps", "0"], "--max-steps: '0'"),
    # issue 11 point 8: dt must divide the duration
    "dt-above-duration": (
        ["run", "pendulum", "--dt", "0.5", "--duration", "0.1"],
        "0.1 s is not a whole number of steps of dt 0.5 s; nearest durations that fit: 0.5 s",
    ),
    "dt-not-dividing": (
        ["run", "pendulum", "--dt", "0.3", "--duration", "1"],
        "nearest durations that fit: 0.9 s or 1.2 s",
    ),
    # issue 11 point 10: beyond what the engine's C int holds, refused before any cell
    "iterations-beyond-a-c-int": (
        ["run", "pendulum", "--engines", "pymunk", "--iterations", "100000000000"],
        "--iterations: pymunk setting iterations: '100000000000' is above the maximum 2147483647",
    ),
    # engine settings from the command line: --setting [ENGINE.]NAME=VALUE
    "setting-without-value": (["run", "pendulum", "--setting", "erp"], "--setting 'erp'"),
    "setting-nobody-has": (
        ["run", "pendulum", "--engines", "verlet,pymunk", "--setting", "erp=0.5"],
        "--setting erp: none of the engines verlet, pymunk has it",
    ),
    "setting-engine-not-run": (
        ["run", "pendulum", "--engines", "verlet", "--setting", "mujoco.integrator=rk4"],
        "engine 'mujoco' is not run here (verlet)",
    ),
    "setting-unknown-to-engine": (
        ["run", "pendulum", "--engines", "verlet", "--setting", "verlet.erp=0.5"],
        "--setting verlet.erp: verlet has no setting 'erp'",
    ),
    "setting-bad-value": (
        ["run", "pendulum", "--engines", "pybullet-p2p", "--setting", "erp=2.5"],
        "--setting erp: pybullet-p2p setting erp: '2.5' is above the maximum 1",
    ),
}


@pytest.mark.parametrize(("argv", "named"), list(USER_ERRORS.values()), ids=list(USER_ERRORS))
def test_acceptance_3_user_errors_are_one_line_exit_2_and_touch_nothing(
    argv, named, tmp_path, capsys
):
    out = tmp_path / "D"
    out.mkdir()
    (out / "keep.txt").write_text("untouched")
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("verlet-bench: error:") and named in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_run_sets_engine_settings_for_one_engine_or_all_that_have_them(tmp_path, capsys):
    out = tmp_path / "S"
    argv = ["run", "pendulum", "--engines", "verlet,mujoco,pybullet-p2p", "--duration", "0.25"]
    argv += ["--setting", "mujoco.integrator=rk4", "--setting", "erp=0.5"]
    assert main([*argv, "--setting", "verlet.method=shake", "--no-report", "--out", str(out)]) == 0
    settings = {
        (r["engine"], r["settings"]) for r in rows(out / "metrics.csv") if r["role"] == "run"
    }
    by_engine = {e: json.loads(t) for e, t in settings}
    assert len(settings) == 3  # one run each: the settings narrowed verlet and MuJoCo to one
    assert by_engine["mujoco"]["integrator"] == "rk4" and by_engine["verlet"]["method"] == "shake"
    assert by_engine["pybullet-p2p"]["erp"] == 0.5  # coerced to the setting's kind
    manifest = json.loads((out / "manifest.json").read_text())
    assert "--setting mujoco.integrator=rk4 --setting erp=0.5" in manifest["command"]


@pytest.mark.parametrize(
    "text",
    ["[[grid]\nscenario =", "[[grid]]\ngroup = 'a'\nscenario = 'pendulum'\nruns = 3\n"],
    ids=["invalid-toml", "bad-runs"],
)
def test_acceptance_3_bad_spec_files(text, tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    assert main(["suite", str(spec), "--out", str(tmp_path / "D")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad" in err
    assert not (tmp_path / "D").exists()


def test_acceptance_3_out_is_a_file(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["run", "pendulum", "--out", str(target)]) == 2
    assert "--out" in capsys.readouterr().err and target.read_text() == "x"


def test_acceptance_3_no_traceback_from_the_real_command(tmp_path):
    done = subprocess.run(
        [*EXE, "run", "pendulum", "--set", "amplitude=x", "--out", str(tmp_path / "D")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().count("\n") == 0 and not (tmp_path / "D").exists()


def test_argparse_errors_are_one_line_too(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run"])
    assert stop.value.code == 2 and capsys.readouterr().err.count("\n") == 1


# --- help -------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["list", "run", "suite"])
def test_every_subcommand_has_help_with_an_example(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    assert f"example: verlet-bench {command}" in capsys.readouterr().out


def test_top_level_help_imports_no_heavy_package():
    # the help answers fast because building the parser imports neither numpy nor numba
    # nor an engine (the commands import them in ``run``); asserted on sys.modules, not
    # on a wall time
    probe = (
        "import sys; from verlet_bench.cli import build_parser; build_parser().format_help(); "
        "print(sorted({'numpy', 'numba', 'pymunk', 'mujoco', 'pybullet'} & set(sys.modules)))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_list_shows_scenarios_engines_metrics_and_the_rules(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    for word in ("amplitude = 60 [deg]", "pymunk", "max_position_error [m]", "STABILITY RULE"):
        assert word in text


# --- the report hook --------------------------------------------------------------------
QUICK = ["run", "pendulum", "--duration", "0.5", "--engines", "verlet", "--method", "shake"]


def test_run_writes_the_report_when_reports_has_write_report(tmp_path, monkeypatch, capsys):
    import reports

    calls = []
    # the real package (run's terminal tables import its modules) with write_report faked
    fake = lambda path, **kw: calls.append(path) or path / "index.html"  # noqa: E731
    monkeypatch.setattr(reports, "write_report", fake)
    assert main([*QUICK, "--out", str(tmp_path / "D")]) == 0
    assert calls == [tmp_path / "D"]
    assert main([*QUICK, "--out", str(tmp_path / "E"), "--no-report"]) == 0
    assert len(calls) == 1


def test_run_succeeds_with_one_line_when_reports_cannot_write(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "reports", types.ModuleType("reports"))
    assert main([*QUICK, "--out", str(tmp_path / "D"), "--quiet"]) == 0
    assert capsys.readouterr().out.count("report: not written") == 1


# --- what `run` asks for ----------------------------------------------------------------
def planned(argv):
    from verlet_bench.cli import build_parser
    from verlet_bench.commands.run_cmd import build_spec

    spec = build_spec(build_parser().parse_args(["run", *argv]))
    return [c for c in spec.cells.values() if c.role == "run"]


def test_run_options_go_only_to_engines_that_have_them():
    cells = planned(
        [
            "rope",
            "--engines",
            "verlet,pymunk,pybullet-p2p",
            "--method",
            "jakobsen",
            "--iterations",
            "5",
            "--substeps",
            "2",
        ]
    )
    by_engine = {c.engine: dict(c.settings) for c in cells}
    assert by_engine["verlet"]["method"] == "jakobsen" and by_engine["verlet"]["iterations"] == 5
    assert by_engine["pymunk"]["iterations"] == 5 and by_engine["pymunk"]["substeps"] == 2
    assert "method" not in by_engine["pymunk"] and by_engine["pybullet-p2p"]["substeps"] == 2


def test_run_defaults_to_the_engines_that_support_the_scenario():
    engines = {c.engine for c in planned(["cloth"])}
    # every engine under test that takes the model, no other (the DAE is the cloth's truth)
    assert engines == supporting("cloth")
    # MuJoCo holds the second pin and the loops with equalities
    assert {"verlet", "pymunk", "mujoco", "mujoco-flex"} <= engines
    methods = {dict(c.settings)["method"] for c in planned(["cloth"]) if c.engine == "verlet"}
    assert methods == {"shake", "jakobsen", "xpbd"}


def test_run_lists_the_default_engines_that_refuse_the_model_as_na(tmp_path, capsys, monkeypatch):
    # a timeline (release_at) that MuJoCo's flex and pybullet's cloth do not apply (MuJoCo
    # and pybullet do): their cells are
    # planned with their defaults, the worker finds them unsupported where the run is made,
    # and the folder keeps the reason, so the report lists them as n/a without asking the
    # engines again; the command names them after the run too
    import reference

    argv = ["hanging-rope", "--set", "release_at=0.5"]
    engines = {c.engine for c in planned(argv)}
    assert {"verlet", "pymunk", "mujoco", "pybullet"} <= engines
    # a real run of two that refuse it only (and the DAE truth of 5 particles): no engine
    # that can run the model, so the cells made are the truth's and the two n/a
    monkeypatch.setattr(reference, "tested_engine_names", lambda: ["mujoco-flex", "pybullet-cloth"])
    out = tmp_path / "D"
    small = ["hanging-rope", "--set", "release_at=0.2", "--set", "particles=5"]
    assert main(["run", *small, "--duration", "0.3", "--workers", "1", "--out", str(out)]) == 0
    said = capsys.readouterr().err
    assert "not run, they cannot run this model: mujoco-flex, pybullet-cloth" in said
    with open(out / "failures.csv", newline="") as fh:
        rows = {r["engine"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"mujoco-flex", "pybullet-cloth"}
    assert all(r["kind"] == "unsupported" for r in rows.values())
    assert "applies no events during a run" in rows["mujoco-flex"]["reason"]
    page = (out / "report.md").read_text()
    (line,) = [x for x in page.splitlines() if x.startswith("- n/a here: ")]
    assert "mujoco-flex: applies no events" in line
    assert "pybullet-cloth: applies no events" in line


def test_version_is_the_projects(capsys):
    import tomllib

    from tests.test_project import ROOT

    with open(ROOT / "pyproject.toml", "rb") as fh:
        want = tomllib.load(fh)["project"]["version"]
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"verlet-bench {want}"


def test_run_solver_option_picks_shake_and_refuses_other_methods(capsys):
    # the solver is SHAKE's: with --solver alone verlet runs shake only, with it
    cells = [c for c in planned(["cloth", "--solver", "direct"]) if c.engine == "verlet"]
    assert [(dict(c.settings)["method"], dict(c.settings)["solver"]) for c in cells] == [
        ("shake", "direct")
    ]
    # jakobsen has no solver: the spec's own check refuses it, one line, exit 2
    assert main(["run", "pendulum", "--solver", "direct", "--method", "jakobsen"]) == 2
    err = capsys.readouterr().err.strip()
    assert "solver: 'direct' applies to method shake only" in err and "\n" not in err


def test_run_keeps_the_verlet_methods_that_take_the_model(tmp_path, private_truth_cache):
    # soft-body's compliant edges at its 1/240 s: jakobsen's and shake's spring forces
    # are beyond their stability limit there (a substep <= 3.2 ms), xpbd runs (the
    # DAE truth's cross-check, role reference, is shake's at dt / 16)
    out = tmp_path / "s"
    argv = ["run", "soft-body", "--engines", "verlet", "--duration", "0.1", "--no-report"]
    assert main([*argv, "--out", str(out)]) == 0
    runs = [r for r in rows(out / "metrics.csv") if r["engine"] == "verlet"]
    assert {r["method"] for r in runs if r["role"] == "run"} == {"xpbd"}
    assert {r["method"] for r in runs if r["role"] == "reference"} == {"shake"}


def test_the_program_freezes_its_objects_before_the_interpreters_teardown(monkeypatch, capsys):
    # run as the program (argv None), main leaves the exit's collections nothing to scan
    # (after Newton's import they took about 2 s); called from Python it changes nothing
    import atexit
    import gc

    registered = []
    monkeypatch.setattr(atexit, "register", registered.append)
    monkeypatch.setattr(sys, "argv", ["verlet-bench", "list"])
    assert main() == 0
    assert registered == [gc.freeze]
    registered.clear()
    assert main(["list"]) == 0
    assert registered == []


def test_run_names_the_verlet_methods_the_solver_refuses_at_its_step(tmp_path, capsys):
    # the soft body's compliant edges are spring forces for shake and jakobsen, unstable
    # beyond 2 / omega_max (3.2 ms) at the default 1/240 s: run keeps xpbd and says why
    # the other two are left out (a stranger found them gone without a word)
    out = tmp_path / "D"
    argv = ["run", "soft-body", "--engines", "verlet", "--duration", "1/60", "--no-report"]
    assert main([*argv, "--workers", "1", "--out", str(out)]) == 0
    said = capsys.readouterr().err
    for method in ("shake", "jakobsen"):
        assert f"not run: verlet {method}: dt: 0.00416667 s is beyond the stability limit" in said
    assert "not run: verlet xpbd" not in said
