"""Plug-ins (issue 16 point 1): a user's engine and scenario found through entry points or
named as ``module:Name``, run in the workers, scored, listed and reported; bad plug-ins
refused with one line.

The example package (examples/plugin: the `pbd` engine, the `dumbbell` scenario) and a
package of deliberately bad plug-ins (bad_plugins/) are installed by pip into temporary
folders (tests/plugin_env.py), put on this process's path for the in-process tests and on
PYTHONPATH for the subprocesses; the environment itself is never changed.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments import scenarios
from experiments.spec import parse_spec
from reference import plugins, registry
from reports.naming import fmt
from tests import plugin_env
from tests.reports.pages import parse_page
from verlet_bench.cli import main
from verlet_bench.commands import list_cmd

pytestmark = pytest.mark.usefixtures("private_truth_cache")

BAD = Path(__file__).resolve().parent / "bad_plugins"
FROM = "plug-in from verlet-bench-example 0.1.0"
ENGINE = "verlet_bench_example.engine:PbdEngine"  # the module:Name forms of the example's
SCENARIO = "verlet_bench_example.scenario:DUMBBELL"
# the dumbbell's defaults (examples/plugin/verlet_bench_example/scenario.py) [m, kg, rad/s]
DUMBBELL = {"length": 0.5, "mass1": 1.0, "mass2": 0.5, "speed": 4.0, "angle": 60.0, "spin": 6.0}
SPEC = """
name = "plugins"
[[grid]]
group = "headline"
scenario = "dumbbell"
dt = ["1/240", "1/480"]
runs = [{ engine = "pbd" }, { engine = "verlet", method = "shake" }]
"""


@pytest.fixture(scope="module")
def example() -> Path:
    return plugin_env.example()


@pytest.fixture(scope="module")
def bad(example: Path) -> Path:
    return plugin_env.install(BAD)


def rows(path: Path) -> list[dict[str, str]]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def pbd_dumbbell_error(dt: float, duration: float = 2.0) -> float:
    """The largest particle distance [m] between PBD's run of the default dumbbell and its
    exact motion, from PBD's equations at h = dt.

    The centre of mass falls by symplectic Euler, g t^2 / 2 + g t h / 2: h g t / 2 below
    the parabola (the projection moves it not at all: corrections split by inverse mass).
    The rod's direction r turns by theta_1 = atan(w0 h) in the first step, then by
    theta_(k+1) = atan(sin theta_k / (2 - cos theta_k)) = theta_k - theta_k^3 + O(theta^5)
    (the chord velocity predicts 2 r_k - r_(k-1), projected back onto the circle), so
    1 / theta^2 grows by 2 a step: the spin decays as w(t) = w0 / sqrt(1 + 2 w0^2 h t)
    and the angle turned is (sqrt(1 + 2 w0^2 h t) - 1) / (w0 h), not w0 t.
    """
    length, m1, m2, spin = (DUMBBELL[k] for k in ("length", "mass1", "mass2", "spin"))
    g = 9.81  # the model's default gravity [m/s^2]
    t = np.arange(round(duration / dt) + 1) * dt
    turned = (np.sqrt(1 + 2 * spin**2 * dt * t) - 1) / (spin * dt)
    offsets = np.array([-m2, m1]) / (m1 + m2) * length  # along the rod, from the centre

    def direction(angle: np.ndarray) -> np.ndarray:
        return np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    fall = np.stack([np.zeros_like(t), -g * t * dt / 2], axis=-1)
    error = (
        fall[:, None] + offsets[None, :, None] * (direction(turned) - direction(spin * t))[:, None]
    )
    return float(np.linalg.norm(error, axis=-1).max())


# the continuum spin law drops the O(theta^5) terms of PBD's turn recursion: measured 3.8e-4
# (1/240 s) and 2.6e-4 (1/480 s) relative against the recursion itself; bound 25x that
LAW = 1e-2


def test_acceptance_an_installed_plugin_runs_through_suite_and_report(example, tmp_path):
    spec, out = tmp_path / "plugins.toml", tmp_path / "out"
    spec.write_text(SPEC)
    env = plugin_env.environment(example)  # a fresh process finds the entry points itself
    cli = [sys.executable, "-m", "verlet_bench.cli"]
    suite = [*cli, "suite", str(spec), "--out", str(out), "--no-report", "--quiet"]
    done = subprocess.run([*suite, "--workers", "1"], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    done = subprocess.run([*cli, "report", str(out)], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert rows(out / "failures.csv") == []
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["versions"]["verlet-bench-example"] == "0.1.0"  # the plug-in's provenance
    table = [r for r in rows(out / "metrics.csv") if r["engine"] == "pbd"]
    errors = {
        float(r["dt"]): float(r["value"]) for r in table if r["metric"] == "max_position_error"
    }
    assert set(errors) == {1 / 240, 1 / 480}
    assert {r["truth"] for r in table} == {"dae"}  # scored against the DAE truth cells
    assert {r["params"] for r in table} == {json.dumps(DUMBBELL, sort_keys=True).replace(" ", "")}
    for dt, error in errors.items():
        assert error == pytest.approx(pbd_dumbbell_error(dt), rel=LAW), dt
    for r in table:
        if r["metric"] == "max_strain":
            # one Gauss-Seidel sweep solves a single distance constraint exactly: the rod
            # keeps its length to rounding (a few ulps of 0.5 m)
            assert float(r["value"]) < 1e-12
    page = parse_page(out / "index.html")
    (headline,) = [t for t in page.tables if t.scenario == "headline-dumbbell"]
    column = headline.header.index("max position error[m]")
    shown = {r[0]: r[column].rstrip("*") for r in headline.rows}
    assert shown["pbd, dt 1/240"] == fmt(errors[1 / 240])
    assert shown["pbd, dt 1/480"] == fmt(errors[1 / 480])


def test_list_marks_the_plugins_with_their_distribution(example):
    with plugin_env.visible(example):
        text = list_cmd.lines()
    assert f"  pbd  (version 0.1.0; {FROM})" in text
    (line,) = [t for t in text if t.startswith("  dumbbell: ")]
    assert line.endswith(f"truth dae  [{FROM}]")
    assert "      spin = 6 [rad/s]  turn rate about the centre of mass (-1000 .. 1000)" in text
    assert not any("refused" in t or "unavailable" in t for t in text)
    with plugin_env.visible(example):
        doc = list_cmd.catalog()  # what `list --json` prints (docs/JSON.md)
    engines = {e["name"]: e for e in doc["engines"]}
    scenes = {e["name"]: e for e in doc["scenarios"]}
    assert engines["pbd"]["plugin"] == FROM and engines["verlet"]["plugin"] is None
    assert scenes["dumbbell"]["plugin"] == FROM and scenes["dumbbell"]["truth"] == "dae"
    assert doc["not_used"] == []


def test_module_name_forms_need_no_entry_point_and_key_cells_by_that_name(
    example, tmp_path, capsys
):
    out = tmp_path / "mn"
    argv = ["run", SCENARIO, "--engines", ENGINE, "--duration", "0.5", "--no-report"]
    with plugin_env.visible(example):
        # the package importable, its entry points unread: only module:Name reaches it
        plugins._found.update({registry.ENGINE_GROUP: (), scenarios.SCENARIO_GROUP: ()})
        assert "pbd" not in registry.engine_names()
        assert main([*argv, "--out", str(out), "--quiet"]) == 0
        assert main([*argv, "--out", str(out)]) == 0
    # the rerun finds every cell under the key of the names used
    assert f"{out}: 3 cells: 0 run, 3 already done, none failed" in capsys.readouterr().out
    table = rows(out / "metrics.csv")
    assert {r["scenario"] for r in table} == {SCENARIO}
    assert {r["engine"] for r in table} == {"dae", "verlet", ENGINE}  # truth, cross-check, run
    (error,) = [
        float(r["value"])
        for r in table
        if r["engine"] == ENGINE and r["metric"] == "max_position_error"
    ]
    assert error == pytest.approx(pbd_dumbbell_error(1 / 240, 0.5), rel=LAW)


NAMED = "(entry point {} of bad-plugins 0.1.0)"
BAD_CASES = {
    "engine-cannot-be-imported": (
        ["pendulum", "--engines", "ghost"],
        "--engines: plug-in engine 'ghost' " + NAMED.format("ghost = no_such_module:Engine"),
        "cannot be imported: module 'no_such_module' (ModuleNotFoundError",
    ),
    "engine-of-the-wrong-type": (
        ["pendulum", "--engines", "notengine"],
        "--engines: plug-in engine 'notengine' ",
        "is the class bad_plugins.NotAnEngine, not a subclass of reference.engine.EngineBase",
    ),
    "engine-that-cannot-be-created": (
        ["pendulum", "--engines", "licensed"],
        "--engines: plug-in engine 'licensed' ",
        "cannot be created (RuntimeError: no licence server)",
    ),
    "scenario-cannot-be-imported": (
        ["ghost-scenario"],
        "scenario: plug-in scenario 'ghost-scenario' ",
        "cannot be imported: module 'no_such_module'",
    ),
    "scenario-of-the-wrong-type": (
        ["notscenario"],
        "scenario: plug-in scenario 'notscenario' ",
        "is the function not_a_catalog_entry, not an experiments.scenarios.ScenarioType",
    ),
    "no-such-module": (
        ["pendulum", "--engines", "nomodule:X"],
        "--engines: 'nomodule:X' cannot be imported",
        "No module named 'nomodule'",
    ),
    "a-module-not-a-class": (
        ["pendulum", "--engines", "os:path"],
        "--engines: 'os:path' is the module posixpath, ",
        "not a subclass of reference.engine.EngineBase",
    ),
    "no-such-attribute": (
        ["pendulum", "--engines", "os:Engine"],
        "--engines: 'os:Engine': ",
        "no attribute",
    ),
    "two-colons": (
        ["pendulum", "--engines", "a:b:c"],
        "--engines: 'a:b:c' is not of the form module:Name",
        "",
    ),
    "scenario-module-not-a-scenario": (
        ["os:path"],
        "scenario: 'os:path' is the module posixpath, ",
        "not an experiments.scenarios.ScenarioType",
    ),
}


@pytest.mark.parametrize(("given", "start", "end"), BAD_CASES.values(), ids=BAD_CASES)
def test_a_bad_plugin_or_module_name_is_one_line_exit_2(
    given, start, end, example, bad, tmp_path, capsys
):
    out = tmp_path / "out"
    with plugin_env.visible(example, bad):
        status = main(["run", *given, "--out", str(out)])
    lines = capsys.readouterr().err.splitlines()
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"verlet-bench: error: {start}") and end in lines[0]
    assert not out.exists()  # refused before anything is written


def test_a_spec_naming_a_bad_plugin_is_one_line_exit_2(example, bad, tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[[grid]]\ngroup = "g"\nscenario = "pendulum"\nruns = [{ engine = "ghost" }]\n')
    with plugin_env.visible(example, bad):
        status = main(["suite", str(spec), "--out", str(tmp_path / "out")])
    lines = capsys.readouterr().err.splitlines()
    assert status == 2 and len(lines) == 1, lines
    start = "verlet-bench: error: spec bad: grid[0] (g).runs[0].engine: plug-in engine 'ghost' "
    assert lines[0].startswith(start)


def test_a_plugin_named_like_a_built_in_leaves_the_name_to_the_built_in(
    example, bad, tmp_path, capsys
):
    # an installed package cannot switch off a default run: `verlet` and `projectile` stay
    # the built-ins (a warning line says so for each plug-in that claims a built-in name)
    out = tmp_path / "out"
    argv = ["run", "projectile", "--engines", "verlet", "--method", "shake", "--duration", "0.25"]
    with plugin_env.visible(example, bad):
        assert main([*argv, "--out", str(out), "--no-report", "--quiet"]) == 0
    warnings = capsys.readouterr().err.splitlines()
    builtin = [w for w in warnings if "the built-in runs under that name" in w]
    assert [w.split("'")[1] for w in builtin] == ["verlet", "projectile"], warnings
    table = rows(out / "metrics.csv")
    assert {(r["engine"], r["variant"]) for r in table if r["role"] == "run"} == {
        ("verlet", "shake")
    }


def test_bad_plugins_leave_the_others_usable_and_are_listed(example, bad, tmp_path, capsys):
    spec, out = tmp_path / "ok.toml", tmp_path / "ok"
    grid = 'group = "g"\nscenario = "dumbbell"\nduration = 0.25\nruns = [{ engine = "pbd" }]'
    spec.write_text(f"[[grid]]\n{grid}\n")
    with plugin_env.visible(example, bad):
        text = list_cmd.lines()
        assert main(["suite", str(spec), "--out", str(out), "--no-report", "--quiet"]) == 0
        wild = parse_spec(
            {"grid": [{"group": "g", "scenario": "dumbbell", "runs": [{"engine": "*"}]}]}, "w"
        )
    # engine = "*" takes the usable plug-ins only: no error rows re-run at every resume
    engines = {e.cell.engine for e in wild.entries}
    assert "pbd" in engines and not engines & {"ghost", "notengine", "licensed"}
    warnings = capsys.readouterr().err.splitlines()
    # the seven bad plug-ins, each once, as a warning; the run goes on
    assert len(warnings) == 7 and all(w.startswith("verlet-bench: warning: ") for w in warnings)
    table = rows(out / "metrics.csv")
    assert rows(out / "failures.csv") == []
    # the DAE truth and the verlet cross-check, which the harness names, run as built-ins
    # although a plug-in claims the name verlet
    assert {(r["engine"], r["role"]) for r in table} == {
        ("dae", "truth"),
        ("verlet", "reference"),
        ("pbd", "run"),
    }
    assert f"  pbd  (version 0.1.0; {FROM})" in text
    assert any(t.startswith("  pymunk  (version ") for t in text)
    assert any(t.startswith("  verlet  (version ") for t in text)
    ignored = [t for t in text if t.startswith("  not used: ")]
    assert [t.split("'")[1] for t in ignored] == ["verlet"]
    assert any(t.startswith("  projectile: ") and "[" not in t for t in text)  # the built-in
    unavailable = [t.split(":")[0].strip() for t in text if ": unavailable (" in t]
    assert sorted(unavailable) == sorted(
        ["ghost-scenario", "notscenario", "ghost", "notengine", "licensed"]
    )
