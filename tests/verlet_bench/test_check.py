"""`verlet-bench check`: the issue's acceptance points 1-4, the rules, --update, the pytest
entry point. Each check runs the regression spec afresh (~5 s with the truths cached)."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import reference.verlet_engine
from experiments import regression as rg
from experiments import regression_rules as rules
from tests.test_project import readme_commands
from verlet_bench.cli import main
from verlet_bench.commands.check_cmd import check, table, verdict_text

pytestmark = pytest.mark.usefixtures("private_truth_cache")  # truths of this session only
ROOT = Path(__file__).resolve().parents[2]
EXE = [shutil.which("verlet-bench") or "verlet-bench"]
BASELINE = rg.BASELINES / "regression.json"
BASELINE_BYTES = BASELINE.read_bytes()  # no check may rewrite it implicitly
SHAKE_LADDER = [f"dt-ladder: pendulum verlet:shake dt=1/{n} 5s" for n in (60, 120, 240)]
PROJECTILES = [f"headline: projectile verlet:{m} dt=1/240 2s" for m in ("shake", "jakobsen")]


def parse(lines: list[str]) -> dict[tuple[str, str], list[str]]:
    """Table lines -> {(cell, metric): [baseline, now, change, verdict]}."""
    out = {}
    for line in lines:
        cols = re.split(r"\s{2,}", line.strip())
        if len(cols) == 6 and cols[0] != "cell":
            out[(cols[0], cols[1])] = cols[2:]
    return out


def regressed(table_rows: dict[tuple[str, str], list[str]]) -> set[tuple[str, str]]:
    return {key for key, cols in table_rows.items() if cols[3] == rg.REGRESSED}


@pytest.fixture(scope="module")
def first_run(tmp_path_factory, private_truth_cache):
    """`verlet-bench check --out A` as CI runs it (full table)."""
    out = tmp_path_factory.mktemp("check") / "A"
    done = subprocess.run([*EXE, "check", "--out", str(out)], capture_output=True, text=True)
    return out, done


@pytest.fixture
def today(monkeypatch, first_run):
    """Checks in this test judge the cells of ``first_run`` (today's solver, run once by
    the real command) instead of running the spec again: for tests of what check does with
    an edited baseline, where a fresh run would give the same cells (acceptance 4)."""
    import verlet_bench.commands.check_cmd as check_cmd

    out, done = first_run
    assert done.returncode == 0, done.stdout[-2000:]
    monkeypatch.setattr(check_cmd, "_run", lambda *args: rg.measured_cells(out))


def copy_baseline(tmp_path: Path, edit) -> Path:
    """A baselines folder holding regression.json as edited by ``edit(data)``."""
    data = json.loads(BASELINE_BYTES)
    edit(data)
    folder = tmp_path / "baselines"
    folder.mkdir()
    (folder / "regression.json").write_text(json.dumps(data, indent=1))
    return folder


def ident_of(data: dict, label: str) -> str:
    return next(k for k, c in data["cells"].items() if c["label"] == label)


# --- acceptance 1 -----------------------------------------------------------------------
def test_acceptance_1_check_passes_on_main(first_run):
    _, done = first_run
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr
    lines = done.stdout.splitlines()
    rows = parse(lines)
    assert len(rows) > 400 and {cols[3] for cols in rows.values()} == {rg.OK}
    assert lines[-1].startswith("check passed:") and " 0 REGRESSED" in lines[-1]


def test_acceptance_1_ci_runs_check_after_the_readme_test_command():
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert ci.index("verlet-bench check --quiet") > ci.index(readme_commands()[1])


def test_help_has_an_example(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["check", "--help"])
    assert stop.value.code == 0 and "example: verlet-bench check" in capsys.readouterr().out


def test_no_check_rewrites_the_baseline_implicitly(first_run):
    assert BASELINE.read_bytes() == BASELINE_BYTES


# --- acceptance 2 -----------------------------------------------------------------------
def test_acceptance_2_tutorial_start_regresses_order_and_error(monkeypatch, capsys):
    """The tutorial's ``previous = position`` start, forced in this process before the
    runner forks its workers (forked workers inherit the patch)."""
    simulate = reference.verlet_engine.simulate

    def tutorial_start(*args, **kwargs):
        return simulate(*args, **{**kwargs, "start": "tutorial"})

    monkeypatch.setattr(reference.verlet_engine, "simulate", tutorial_start)
    assert main(["check", "--quiet"]) == 1
    rows = parse(capsys.readouterr().out.splitlines())
    expected = {(cell, "max_position_error") for cell in SHAKE_LADDER + PROJECTILES}
    expected.add(("dt-ladder: pendulum verlet:shake dt ladder 5s", "observed_order"))
    assert expected <= regressed(rows)
    # the tutorial start is a first-order method: the ladder's slope falls from 2 to ~1
    # (measured 1.065; 0.2 covers the higher-order terms of a 60-degree swing)
    order = float(rows[("dt-ladder: pendulum verlet:shake dt ladder 5s", "observed_order")][1])
    assert abs(order - 1) < 0.2
    # it ignores v0 = 5 m/s: after 2 s the particle misses the parabola by about 5 m/s * 2 s
    for cell in PROJECTILES:
        assert float(rows[(cell, "max_position_error")][1]) == pytest.approx(10, rel=0.01)


def test_acceptance_2_fewer_sweeps_regress_strain_of_default_jakobsen_only(monkeypatch, capsys):
    """jakobsen's default sweeps cut from 10 to 2: cells with explicit iterations and
    every shake run are untouched, so they must stay ok."""
    monkeypatch.setitem(reference.verlet_engine.DEFAULT_ITERATIONS, "jakobsen", 2)
    assert main(["check", "--quiet"]) == 1
    rows = parse(capsys.readouterr().out.splitlines())
    multi_link = [
        "headline: chain verlet:jakobsen dt=1/240 1s",
        "headline: rope(particles=20) verlet:jakobsen dt=1/240 1s",
        "headline: cloth verlet:jakobsen dt=1/240 1s",
        "headline: hanging-rope(particles=11) verlet:jakobsen dt=1/240 2s",
    ]
    # fewer Gauss-Seidel sweeps leave more of each step's stretch uncorrected
    assert {(cell, "max_strain") for cell in multi_link} <= regressed(rows)
    assert not [cell for cell, _ in rows if "iterations=" in cell or ":xpbd" in cell]
    # a reference's converged_ratio divides by its group's best run: the only shake row
    assert {m for cell, m in rows if ":shake" in cell} <= {"converged_ratio"}


# --- acceptance 3 -----------------------------------------------------------------------
def _first(data: dict) -> dict:
    return next(iter(data["cells"].values()))


def _truncate(folder: Path) -> None:
    path = folder / "regression.json"
    path.write_text(path.read_text()[:5000])


TAMPERS = {
    "unknown-metric": (
        lambda d: _first(d)["metrics"].update(max_position_eror={"value": 1.0, "rule": "5%"}),
        "'max_position_eror' is unknown",
    ),
    "timing-metric": (
        lambda d: _first(d)["metrics"].update(realtime_factor={"value": 1.0, "rule": "5%"}),
        "timing is never compared",
    ),
    "missing-rule": (
        lambda d: _first(d)["metrics"]["max_strain"].pop("rule"),
        "field 'rule' is missing",
    ),
    "missing-value": (
        lambda d: _first(d)["metrics"]["stability"].pop("value"),
        "field 'value' is missing",
    ),
    "missing-versions": (lambda d: d.pop("versions"), "field 'versions' is missing"),
    "missing-label": (lambda d: _first(d).pop("label"), "field 'label' is missing"),
    "bad-rule": (
        lambda d: _first(d)["metrics"]["max_strain"].update(rule="5 percent"),
        "'5 percent' is not a rule",
    ),
    "rank-on-a-number": (
        lambda d: _first(d)["metrics"]["max_strain"].update(rule="rank"),
        "does not fit metric max_strain",
    ),
    "bad-stability": (
        lambda d: _first(d)["metrics"]["stability"].update(value="wobbly"),
        "'wobbly' is not one of stable, stretched, exploded",
    ),
    "text-number": (
        lambda d: _first(d)["metrics"]["max_strain"].update(value="small"),
        "'small' is not a number",
    ),
    "other-spec": (lambda d: d.update(spec="standard"), "spec 'standard' is not 'regression'"),
    # issue 11 point 14: a baseline cell must name what exists
    "unknown-scenario": (
        lambda d: _first(d)["config"].update(scenario="pendulm"),
        ".config.scenario: ",
    ),
    "unknown-engine": (
        lambda d: _first(d)["config"].update(engine="havok"),
        ".config.engine: 'havok' is unknown",
    ),
    "unknown-setting": (
        lambda d: _first(d)["config"]["settings"].update(iteratons=5),
        "unknown setting 'iteratons'",
    ),
    "unknown-param": (
        lambda d: _first(d)["config"]["params"].update(ampltude=5),
        "ampltude",
    ),
}


@pytest.fixture
def no_run(monkeypatch):
    """A usage error must stop the check before any cell runs."""

    def fail(*args, **kwargs):
        raise AssertionError("the spec ran despite a usage error")

    monkeypatch.setattr("experiments.runner.run_entries", fail)


@pytest.mark.parametrize(("edit", "message"), TAMPERS.values(), ids=TAMPERS.keys())
def test_acceptance_3_tampered_baseline_is_one_line_exit_2(edit, message, tmp_path, no_run, capsys):
    folder = copy_baseline(tmp_path, edit)
    assert main(["check", "--baselines", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(folder / "regression.json") in err


def test_acceptance_3_malformed_json_is_one_line_exit_2(tmp_path, no_run, capsys):
    folder = copy_baseline(tmp_path, lambda d: None)
    _truncate(folder)
    assert main(["check", "--baselines", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not valid JSON" in err and "regression.json" in err


USAGE = {
    "unknown-spec": (["nosuchspec"], "SPEC: 'nosuchspec'"),
    "no-rule": (["--fail-on", "max_position_error"], "expected METRIC:RULE"),
    "unknown-metric": (["--fail-on", "max_pos:5%"], "'max_pos' is unknown"),
    "timing-metric": (["--fail-on", "wall_per_sim_second:5%"], "timing is never compared"),
    "numeric-rule-on-stability": (["--fail-on", "stability:5%"], "does not fit metric stability"),
    "negative-tolerance": (["--fail-on", "energy_drift:abs=-1"], "finite number >= 0"),
    "no-number": (["--fail-on", "energy_drift:rel=x"], "'x' is not a number"),
    "rank-in-a-combination": (["--fail-on", "max_strain:rel=1e-9,rank"], "is not a rule"),
}


@pytest.mark.parametrize(("argv", "message"), USAGE.values(), ids=USAGE.keys())
def test_usage_errors_are_one_line_exit_2(argv, message, no_run, capsys):
    assert main(["check", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_out_must_be_a_new_folder(tmp_path, no_run, capsys):
    (tmp_path / "old").write_text("x")
    assert main(["check", "--out", str(tmp_path)]) == 2
    assert "is not an empty folder" in capsys.readouterr().err


# --- acceptance 4 -----------------------------------------------------------------------
def verlet_values(folder: Path) -> dict[tuple[str, str, str], str]:
    with open(folder / "metrics.csv", newline="") as fh:
        return {
            (r["group"], r["cell"], r["metric"]): r["value"]
            for r in csv.DictReader(fh)
            if r["engine"] == "verlet" and r["metric"] not in rules.TIMING
        }


def test_acceptance_4_twice_gives_the_same_verdicts_and_bit_identical_values(first_run, tmp_path):
    out_a, done = first_run
    lines: list[str] = []
    outcome = check(out=tmp_path / "B", echo=lines.append)
    assert outcome.status == 0
    first = parse(done.stdout.splitlines())
    assert parse(lines) == first  # cells, metrics, shown values and verdicts
    assert parse(table(outcome.comparison.rows)) == first
    a, b = verlet_values(out_a), verlet_values(tmp_path / "B")
    assert len(a) > 400 and a == b  # repr of each float: equal text is equal bits


# --- check --json (docs/JSON.md) -----------------------------------------------------------
def test_check_json_lists_the_regression_and_its_exit_status(tmp_path, today, capsys):
    cloth = "headline: cloth verlet:shake dt=1/240 1s"

    def edit(data):  # the baseline was 4x better: today's run regressed
        data["cells"][ident_of(data, cloth)]["metrics"]["max_position_error"]["value"] /= 4

    folder = copy_baseline(tmp_path, edit)
    assert main(["check", "--baselines", str(folder), "--quiet", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)  # emit writes strict JSON (allow_nan=False)
    assert doc["exit_status"] == 1
    bad = [r for r in doc["rows"] if r["fails"]]
    assert [(r["label"], r["metric"], r["verdict"]) for r in bad] == [
        (cloth, "max_position_error", rg.REGRESSED)
    ]
    # today's error is the baseline's before the edit, within what the DAE truth
    # reproduces (TRUTH_ERROR_RULE: 1e-9 m; measured 5e-15 m)
    assert math.isclose(bad[0]["now"], 4 * bad[0]["baseline"], rel_tol=1e-12, abs_tol=1e-9)
    assert doc["lines"][-1].startswith("check FAILED")


def test_check_document_of_an_update_has_no_rows():
    from verlet_bench.commands.check_cmd import Outcome, check_document

    doc = check_document(Outcome(0, None, ("baseline written",), None))
    assert doc["updated"] is True and doc["rows"] == [] and doc["exit_status"] == 0


# --- baselines: missing cells, improvements, --update -----------------------------------
def test_missing_baseline_for_a_cell_fails_with_the_command_improvement_does_not(tmp_path, today):
    chain = "headline: chain verlet:shake dt=1/240 1s"
    cloth = "headline: cloth verlet:shake dt=1/240 1s"

    def edit(data):
        data["cells"].pop(ident_of(data, chain))
        worse = data["cells"][ident_of(data, cloth)]["metrics"]["max_position_error"]
        worse["value"] *= 2  # the baseline was twice as bad: the run is an improvement
        data["cells"]["headline/0000000000000000"] = {
            **_first(data),
            "label": "headline: a cell the spec no longer has",
        }

    folder = copy_baseline(tmp_path, edit)
    lines: list[str] = []
    outcome = check(baselines=folder, quiet=True, echo=lines.append)
    assert outcome.status == 1
    verdicts = {(r.label, r.metric): (r.verdict, r.fails) for r in outcome.comparison.rows}
    assert verdicts[(cloth, "max_position_error")] == (rg.IMPROVED, False)
    assert verdicts[(chain, "max_position_error")] == (rg.NEW, True)
    assert verdicts[("headline: a cell the spec no longer has", "max_strain")] == (
        rg.MISSING,
        True,
    )
    fix = f"verlet-bench check --baselines {folder} --update"
    assert f"no baseline for 1 cells; create it with: {fix}" in lines
    assert f"1 baseline cells are no longer in the spec (missing); drop them with: {fix}" in lines
    assert [
        r
        for r in outcome.comparison.rows
        if r.fails and r.label not in (chain, "headline: a cell the spec no longer has")
    ] == []


def test_update_rewrites_on_request_shows_the_diff_and_keeps_set_rules(tmp_path, capsys, today):
    shake = "dt-ladder: pendulum verlet:shake dt=1/240 5s"
    chain = "headline: chain verlet:shake dt=1/240 1s"

    def edit(data):
        metrics = data["cells"][ident_of(data, shake)]["metrics"]
        metrics["max_position_error"]["value"] = 1.0
        metrics["energy_drift"]["rule"] = "abs=1e-6"  # a hand-set tolerance survives updates
        data["cells"].pop(ident_of(data, chain))

    folder = copy_baseline(tmp_path, edit)
    assert main(["check", "--baselines", str(folder), "--update"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert f"{shake}  max_position_error: 1 -> 0.000250252" in out
    assert any(line.startswith(f"{chain}  max_strain: added ") for line in out)
    # Besides the edited value only round-off changes may appear: another CPU's libm moves
    # the last bits of positions, and an error metric (a difference of positions ~1e4 times
    # smaller than them) by up to 2e-11 of itself (measured: the double pendulum on a
    # Dec 2026 machine); rel 1e-9, the check's own default rule (DEFAULT_RULE), bounds it.
    changes = [line.rsplit(": ", 1)[1].split(" -> ") for line in out if " -> " in line]
    noise = [(a, b) for a, b in changes if (a, b) != ("1", "0.000250252")]
    assert all(math.isclose(float(a), float(b), rel_tol=1e-9) and a != b for a, b in noise)
    assert out[-1].endswith(f"{1 + len(noise)} changed, 11 added, 0 removed")  # chain: 11
    new = json.loads((folder / "regression.json").read_text())
    old = json.loads(BASELINE_BYTES)
    assert new["cells"][ident_of(new, shake)]["metrics"]["energy_drift"]["rule"] == "abs=1e-6"
    assert new["commit"] and new["versions"]["numpy"] and new["spec"] == "regression"
    for ident, cell in old["cells"].items():  # regenerated: the values agree to the default rule
        for name, stored in cell["metrics"].items():
            value = new["cells"][ident]["metrics"][name]["value"]
            if isinstance(value, float):
                assert math.isclose(value, stored["value"], rel_tol=1e-9), (ident, name)
            else:
                assert value == stored["value"], (ident, name)


# --- the rules ----------------------------------------------------------------------------
JUDGED = {
    "error-within-5%": ("max_position_error", "5%", 1.0, 1.04, rg.OK),
    "error-beyond-5%": ("max_position_error", "5%", 1.0, 1.06, rg.REGRESSED),
    "error-improved": ("max_position_error", "5%", 1.0, 0.9, rg.IMPROVED),
    "drift-larger-magnitude": ("energy_drift", "rel=0.1", 1e-3, -2e-3, rg.REGRESSED),
    "drift-smaller-magnitude": ("energy_drift", "rel=0.1", -1e-3, 1e-4, rg.IMPROVED),
    "abs-within": ("max_strain", "abs=1e-12", 1e-11, 1.05e-11, rg.OK),
    "abs-beyond": ("max_strain", "abs=1e-12", 1e-11, 1.2e-11, rg.REGRESSED),
    "zero-base-any-worse": ("max_strain", "rel=1e-9", 0.0, 1e-16, rg.REGRESSED),
    "within-the-truth-floor": (
        "max_position_error",
        "rel=1e-9,abs=1e-9",
        2.5e-4,
        2.5e-4 + 5e-10,
        rg.OK,
    ),
    "beyond-the-truth-floor": (
        "max_position_error",
        "rel=1e-9,abs=1e-9",
        2.5e-4,
        2.5e-4 + 2e-9,
        rg.REGRESSED,
    ),
    "horizon-shorter": ("predictability_horizon", "5%", 2.0, 1.0, rg.REGRESSED),
    "horizon-longer": ("predictability_horizon", "5%", 1.0, 2.0, rg.IMPROVED),
    "order-falls": ("observed_order", "5%", 2.0, 1.06, rg.REGRESSED),
    "now-undefined": ("period_error", "5%", 0.01, math.nan, rg.REGRESSED),
    "both-undefined": ("period_error", "5%", math.nan, math.nan, rg.OK),
    "reversal-blew-up": ("reversal_error", "5%", 1e-10, math.inf, rg.REGRESSED),
    "now-blows-up": ("blew_up_at", "rel=1e-9", math.nan, 3.0, rg.REGRESSED),
    "no-longer-blows-up": ("blew_up_at", "rel=1e-9", 3.0, math.nan, rg.IMPROVED),
    "blows-up-later": ("blew_up_at", "rel=1e-9", 3.0, 4.0, rg.IMPROVED),
    "energy-left-either-way": ("energy_left_1s", "rel=1e-3", 0.9, 0.91, rg.REGRESSED),
    "stretched": ("stability", "rank", "stable", "stretched", rg.REGRESSED),
    "exploded-to-stable": ("stability", "rank", "exploded", "stable", rg.IMPROVED),
    "same-rank": ("stability", "rank", "stretched", "stretched", rg.OK),
}


@pytest.mark.parametrize(("metric", "rule", "base", "now", "verdict"), JUDGED.values(), ids=JUDGED)
def test_rule_verdicts(metric, rule, base, now, verdict):
    assert rules.parse_rule(rule, metric).judge(metric, base, now) == verdict


def test_combined_rule_adds_its_parts_and_errors_against_a_truth_get_the_floor():
    rule = rules.parse_rule("rel=1e-9,abs=1e-9", "max_position_error")
    assert isinstance(rule, rules.CombinedRule) and rule.limit(-2.0) == 1e-9 + 2e-9
    assert rules.default_rule("max_position_error", False).text == rules.TRUTH_ERROR_RULE
    assert rules.default_rule("energy_drift", False).text == "rel=1e-9"
    assert rules.default_rule("max_position_error", True).text == "5%"


def test_percentage_and_relative_rules_agree_and_keep_their_text():
    pct, rel = rules.parse_rule("5%"), rules.parse_rule("rel=0.05")
    assert isinstance(pct, rules.PercentageRule) and pct.limit(-2.0) == rel.limit(-2.0) == 0.1
    assert (pct.text, rel.text) == ("5%", "rel=0.05")


def test_timing_metrics_are_never_in_a_baseline():
    assert not set(rules.TIMING) & set(rules.compared_metrics())
    data = json.loads(BASELINE_BYTES)
    assert all(not set(rules.TIMING) & set(c["metrics"]) for c in data["cells"].values())


def worst(metric: str) -> float | str:
    if metric == "stability":
        return "exploded"
    return 0.0 if rules.direction(metric) == rules.HIGHER else math.inf


def test_peer_engines_are_informational_and_never_fail():
    data = json.loads(BASELINE_BYTES)
    engines = {c["config"]["engine"]: c["informational"] for c in data["cells"].values()}
    assert engines == {"verlet": False, "pymunk": True}
    base = rg.parse_baseline(data, "baseline")
    worse = {
        ident: rg.BaselineCell(
            c.label,
            c.informational,
            {m: rg.Stored(worst(m), s.rule) for m, s in c.metrics.items()},
            c.config,
        )
        for ident, c in base.cells.items()
        if c.informational
    }
    rows = rg.compare(
        base, {**{i: c for i, c in base.cells.items() if not c.informational}, **worse}
    ).rows
    info = [r for r in rows if r.informational]
    assert info and all(r.verdict == rg.REGRESSED and not r.fails for r in info)
    assert all(verdict_text(r) == "REGRESSED (info)" for r in info)


def test_a_new_metric_of_a_baselined_cell_is_new_and_does_not_fail():
    data = json.loads(BASELINE_BYTES)
    measured = rg.parse_baseline(data, "baseline").cells
    ident = ident_of(data, SHAKE_LADDER[2])
    data["cells"][ident]["metrics"].pop("reversal_error")
    rows = rg.compare(rg.parse_baseline(data, "baseline"), measured).rows
    verdicts = {(r.cell, r.metric): (r.verdict, r.fails) for r in rows}
    assert verdicts.pop((ident, "reversal_error")) == (rg.NEW, False)
    assert set(verdicts.values()) == {(rg.OK, False)}


# --- the pytest entry point ---------------------------------------------------------------
USER_SPEC = """name = "mine"
[[grid]]
group = "cords"
scenario = "chain"
params = { links = 5 }
duration = 0.5
runs = [{ engine = "verlet", method = "jakobsen" }]
"""


def test_a_user_suite_asserts_no_regression_in_one_line(tmp_path):
    """A user's own spec and baseline (made with --update), checked from their pytest run:
    the fixture passes on today's solver, the helper fails on fewer jakobsen sweeps."""
    spec = tmp_path / "mine.toml"
    spec.write_text(USER_SPEC)
    baselines = tmp_path / "baselines"
    assert check(spec, baselines, update=True, quiet=True, echo=lambda line: None).status == 0
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "conftest.py").write_text('pytest_plugins = ["verlet_bench.pytest_plugin"]\n')
    (suite / "test_mine.py").write_text(
        "from verlet_bench.pytest_plugin import assert_no_regression\n\n"
        f"SPEC, BASELINES = {str(spec)!r}, {str(baselines)!r}\n\n\n"
        "def test_fixture(verlet_regression):\n"
        "    verlet_regression(SPEC, BASELINES, fail_on=['max_position_error:5%'])\n\n\n"
        "def test_helper_reports_the_regressed_rows():\n"
        "    import pytest\n"
        "    import reference.verlet_engine as ve\n\n"
        "    ve.DEFAULT_ITERATIONS['jakobsen'] = 2\n"
        "    with pytest.raises(AssertionError, match='max_strain .* REGRESSED'):\n"
        "        assert_no_regression(SPEC, BASELINES)\n"
    )
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist"],
        capture_output=True,
        text=True,
        cwd=suite,
    )
    assert done.returncode == 0, done.stdout[-3000:]
    assert "2 passed" in done.stdout


# --- cells that fail ----------------------------------------------------------------------
@pytest.fixture
def broken_projectile(monkeypatch):
    """The verlet adapter raises for the projectile (the only model without constraints)."""
    simulate = reference.verlet_engine.simulate

    def fragile(model, *args, **kwargs):
        if model.constraint_count == 0:
            raise RuntimeError("solver broke")
        return simulate(model, *args, **kwargs)

    monkeypatch.setattr(reference.verlet_engine, "simulate", fragile)


def test_a_cell_that_fails_is_missing_and_named(broken_projectile):
    lines: list[str] = []
    outcome = check(quiet=True, echo=lines.append)
    assert outcome.status == 1
    bad = {r.label: r for r in outcome.comparison.rows if r.fails}
    assert set(bad) == set(PROJECTILES)
    assert all(r.verdict == rg.MISSING and r.now is None for r in bad.values())
    assert sum("error: RuntimeError: solver broke" in line for line in lines) == 2


def test_update_refuses_to_write_when_a_cell_fails(broken_projectile, tmp_path, capsys):
    folder = copy_baseline(tmp_path, lambda d: None)
    before = (folder / "regression.json").read_bytes()
    assert main(["check", "--baselines", str(folder), "--update", "--quiet"]) == 1
    assert "2 cells failed; baseline" in capsys.readouterr().out
    assert (folder / "regression.json").read_bytes() == before
