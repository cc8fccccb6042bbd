"""Acceptance 1: the report of the standard suite itself (experiments/specs/standard.toml,
run as `verlet-bench suite` runs it: about 1 min of cells and 15 s of report on 2 cores)."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest
from PIL import Image

import verlet
from reports import CLAIM_FIGURES
from reports.load import load_results
from reports.tables import headline_tables
from reports.views import all_views
from tests.reports.pages import PNG_SIGNATURE, parse_page

GROUPS = (
    "headline",
    "dt-ladder",
    "integrators",
    "energy",
    "damping",
    "iterations",
    "stability-map",
    "constraint-softness",
    "small-steps",
    "pendulum-challenge",
    "release",
    "soft-body",
)


pytestmark = pytest.mark.slow


def test_every_group_of_the_suite_is_present(standard_report: Path):
    results = load_results(standard_report)
    for group in GROUPS:
        assert results.group(group), group


def test_every_referenced_image_is_a_valid_png(standard_report: Path):
    page = parse_page(standard_report / "index.html")
    results = load_results(standard_report)
    tables = headline_tables(results)
    # a figure per table, per view of a group and per claim figure: no link without one
    views = all_views(results)
    assert len(page.images) == len(tables) + len(views) + len(CLAIM_FIGURES), page.images
    for src in page.images:
        data = (standard_report / src).read_bytes()
        assert data[:8] == PNG_SIGNATURE, src
        with Image.open(standard_report / src) as img:
            img.load()
            assert img.width > 300 and img.height > 200


def test_every_table_has_a_row_per_engine_the_scenario_supports(standard_report: Path):
    from experiments.scenarios import make_scenario
    from reference import get_engine

    page = parse_page(standard_report / "index.html")
    results = load_results(standard_report)
    by_slug = {t.slug: t for t in headline_tables(results) if t.group == "headline"}
    assert {t.scenario for t in page.tables} >= set(by_slug)
    scenarios = {c.scenario for c in results.group("headline")}
    assert {"pendulum", "double-pendulum", "chain", "rope", "hanging-rope", "cloth"} <= scenarios
    for table in page.tables:
        if table.scenario not in by_slug:
            continue  # the other groups' tables list the engines their grids name
        t = by_slug[table.scenario]
        rows = {r[0]: r for r in table.rows}
        not_run = page.not_run.get(table.scenario, "")
        # the engines' own judgement of today's model, beside what the cells recorded
        model = make_scenario(t.scenario, __import__("json").loads(t.params_key)).model
        for name in (
            "verlet",
            "pymunk",
            "pybullet",
            "pybullet-p2p",
            "mujoco",
            "pybullet-cloth",
            "newton-xpbd",
            "newton-vbd",
        ):
            engine = get_engine(name)
            mine = [label for label in rows if label.split(" ")[0] == name]
            reason = engine.unsupported_reason(model)
            if reason is None:  # a row of numbers
                assert mine, (t.title, name)
                assert not any(rows[label][1].startswith("n/a") for label in mine), t.title
            else:  # no row: named with its reason in the one line under the table (the
                # label may carry the run's settings: "mujoco rk4: ...")
                assert not mine, (t.title, name)
                said = re.search(
                    rf"(?<![\w-]){re.escape(name)}( [^:;]*)?: {re.escape(reason)}", not_run
                )
                assert said, (t.title, name, not_run)
        # SHAKE solves directly, on chains and nets alike (the spec's headline), wherever
        # the solver takes the model with that method (a soft body's compliant edges: xpbd)
        methods = {
            "verlet shake-direct": {"method": "shake", "solver": "direct"},
            "verlet jakobsen": {"method": "jakobsen"},
            "verlet xpbd": {"method": "xpbd"},
        }
        taken = set()
        for label, settings in methods.items():
            try:
                verlet.check_settings(model, **settings)
            except verlet.SolverSettingError:
                continue
            taken.add(label)
        assert "verlet xpbd" in taken and taken <= set(rows), (t.title, taken)


def test_every_tutorial_claim_is_measured(standard_report: Path):
    from reports.claims import tutorial_claims

    claims, unmeasured = tutorial_claims(load_results(standard_report))
    # the suite's groups are the ones the claims read: none may be "not measured"
    assert unmeasured == [] and len(claims) == 8
    text = (standard_report / "index.html").read_text()
    for c in claims:
        assert c.verdict.replace("'", "&#x27;") in text


@pytest.mark.parametrize("scenario", ["cloth", "cloth-3d", "hanging-rope"])
def test_converged_references_are_ten_times_better_than_the_best_engine(
    standard_report: Path, scenario: str
):
    # a reference's own error estimate (the run at half its dt) over the best engine's
    # error in its group: the rule for trusting a verlet reference where no exact truth
    # exists (measured 0.0073 cloth, 0.066 cloth-3d, 0.027 hanging rope: the best engines
    # of the cloth and the rope are MuJoCo's held pins, 1.35e-5 and 1.37e-5 m)
    with open(standard_report / "metrics.csv", newline="") as fh:
        ratios = [
            float(r["value"])
            for r in csv.DictReader(fh)
            if r["metric"] == "converged_ratio"
            and r["scenario"] == scenario
            and r["group"] == "headline"
        ]
    assert len(ratios) == 1 and ratios[0] < 0.1


@pytest.mark.parametrize("scenario", ["cloth", "cloth-3d", "hanging-rope"])
def test_the_dae_truth_and_its_converged_cross_check_agree(standard_report: Path, scenario: str):
    # the cross-check is verlet shake at dt / 4, Yoshida's composition of it on the planar
    # cloth and the hanging rope (experiments.truth.CROSS_CHECK_INTEGRATOR: MuJoCo's held
    # pins come within 1.4e-5 m of the DAE there); measured 0.0059 cloth, 0.066
    # cloth-3d, 0.027 hanging rope of the best engine's error
    with open(standard_report / "metrics.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["scenario"] == scenario]
    rows = [r for r in rows if r["group"] == "headline"]
    (distance,) = [float(r["value"]) for r in rows if r["metric"] == "truth_distance"]
    best = min(
        float(r["value"])
        for r in rows
        if r["metric"] == "max_position_error" and r["role"] == "run"
    )
    assert distance < 0.1 * best


def test_soft_constraints_are_said_beside_their_strain(standard_report: Path):
    # MuJoCo holds the hanging rope's second pin by a tendon equality (pins = world) or
    # both pins by connect equalities (pins = connect), soft by design (their
    # solref/solimp), and pybullet by a point-to-point rod: each says so under the table,
    # with the strain its run allowed, the value of the table's max strain column
    from reports.load import load_results
    from reports.naming import fmt
    from reports.tables import FLOOR_MARK

    tables = {
        t.title: t for t in headline_tables(load_results(standard_report)) if t.group == "headline"
    }
    t = tables["hanging-rope"]
    # a note said of several rows names them all ("mujoco euler, pins connect; mujoco rk4,
    # pins connect: ...", their strain the same)
    notes = {
        label: n
        for n in t.constraint_notes
        if "float32 on" not in n
        for label in n.split(": ", 1)[0].split("; ")
    }
    world, held = "mujoco rk4, pins world", "mujoco rk4, pins connect"
    assert {world, held, "mujoco-flex", "pybullet", "pybullet-p2p"} <= set(notes)
    assert "tendon equalities" in notes[world] and "connect equalities" in notes[held]
    assert "solref" in notes[world] and "solref" in notes[held]
    assert "point-to-point" in notes["pybullet"]
    assert "every constraint a rod body" in notes["pybullet-p2p"]
    col = [c.metric for c in t.columns].index("max_strain")
    for row in t.rows:
        if row.label in notes:
            assert notes[row.label].endswith(f"max strain in this run {row.values[col]}")
            assert row.values[col] == fmt(row.cell.value("max_strain"))
    # a tree needs no equality on the joint engines; the flex holds every edge by one
    tree = tables["pendulum (amplitude 60 deg)"].constraint_notes
    assert [n.split(":", 1)[0] for n in tree if "float32 on" not in n] == [
        "pybullet-p2p",
        "mujoco-flex",
        "newton-vbd",
        "newton-xpbd",
    ]
    assert "scored against the exact rigid-link chain" in tree[0]
    # Newton holds every constraint as a spring: which, and how its solver relaxes them
    xpbd = next(n for n in tree if n.startswith("newton-xpbd: every constraint"))
    vbd = next(n for n in tree if n.startswith("newton-vbd: every constraint"))
    assert "rigid constraints inf N/m" in xpbd and "Jacobi passes" in xpbd
    assert "rigid constraints 10000.0 N/m" in vbd and "vertex block descent" in vbd
    # pybullet's cloth holds every constraint by a spring, has springs the model does not
    # (the mesh's diagonals), and runs the planar cloth in 3-D: said under the table
    cloth = {
        n.split(":", 1)[0]: n for n in tables["cloth"].constraint_notes if "float32 on" not in n
    }
    # Newton's float32: each row says the floor its rounding twin measured, and marks the
    # position errors within 3x of it (none on the cloth: its errors are the solver's)
    for table in (tables["cloth"], tables["pendulum (amplitude 60 deg)"]):
        for row in table.rows:
            if not row.label.startswith("newton-"):
                continue
            (precision,) = [
                n
                for n in table.constraint_notes
                if row.label in n.split(": ", 1)[0].split("; ") and ": float32 on " in n
            ]
            if row.status == "stable":
                assert "float32 on cpu: rounding alone moves this run by" in precision
            else:  # an exploded or stretched run's twin diverges with it: no floor, no mark
                assert "that is its own divergence, not a rounding floor" in precision
                assert not any(v.endswith(FLOOR_MARK) for v in row.values)
    # the iteration ladder runs Newton without its twin: one line names those rows and says
    # the floor was not measured there, with the device
    ladder = next(
        t
        for t in headline_tables(load_results(standard_report))
        if t.group == "iterations" and t.title == "cloth"
    )
    newton = [r.label for r in ladder.rows if r.label.startswith("newton-")]
    (unmeasured,) = [n for n in ladder.constraint_notes if "not measured" in n]
    labels, text = unmeasured.split(": ", 1)
    assert len(newton) == 12 and labels.split("; ") == newton  # xpbd and vbd, 6 each
    assert text.startswith("float32 on cpu; this run's rounding floor was not measured")
    note = cloth["pybullet-cloth"]
    assert "every constraint a spring of" in note and "the mesh diagonals" in note
    assert "z = 0 plane of a 3-D cloth" in note


def test_softer_equality_settings_stretch_the_hanging_rope_more(standard_report: Path):
    # MuJoCo's equality constraints are springs with time constant solref[0]: at a fixed
    # impedance a longer one holds the rope more loosely (the static stretch grows like
    # tc^2; the dynamic one with it). MuJoCo's own default (0.02 s) against the adapters'
    # (2 timesteps, 1/120 s): measured 4.3x (mujoco, either d), 4.1x (mujoco-flex, d = 0.9)
    # and 3.1x (d = 0.9999); bound 2x. MuJoCo with pins = connect holds the rope as one
    # chain of hinges, its give at the pins' connect equalities: no link stretches
    import json

    strain: dict[tuple[str, float, float], float] = {}
    held: list[float] = []
    with open(standard_report / "metrics.csv") as fh:
        for row in csv.DictReader(fh):
            if (
                row["group"] == "constraint-softness"
                and row["metric"] == "max_strain"
                and row["role"] == "run"  # not the truth and its cross-check
            ):
                settings = json.loads(row["settings"])
                if settings.get("pins") == "connect":
                    held.append(float(row["value"]))
                    continue
                key = (row["engine"], settings["eq_impedance"], settings["eq_timeconst"])
                strain[key] = float(row["value"])
    assert len(strain) == 10 and len(held) == 6
    assert max(held) < 1e-12  # hinges: rigid to rounding (measured 1.2e-15)
    for engine in ("mujoco", "mujoco-flex"):
        for d in (0.9, 0.9999):
            ladder = sorted((tc, s) for (e, dd, tc), s in strain.items() if (e, dd) == (engine, d))
            values = [s for _, s in ladder]
            assert values == sorted(values), (engine, d, ladder)  # longer tc, more strain
            assert ladder[-1][1] > 2 * ladder[-2][1], (engine, d, ladder)


def test_substeps_beat_iterations_on_the_rope_by_an_order(standard_report: Path):
    # the iteration arm keeps the O(dt) error of its one step (0.112 m at 50 iterations),
    # the substep arm's falls as 1 / n (4.6e-3 m at n = 50): measured 24x on the rope;
    # the bound asks for 10x
    from reports.claims import small_step_arms

    arms = [a for a in small_step_arms(load_results(standard_report)) if a.scenario == "rope"]
    assert {a.label for a in arms} == {"verlet jakobsen", "verlet xpbd"}
    for a in arms:
        best = min(c.value("max_position_error") for c in a.iterations.values())
        assert a.substeps[50].value("max_position_error") < 0.1 * best, a.label


def test_the_challenge_row_names_what_it_compares(standard_report: Path):
    from reports.claims import CHALLENGE, tutorial_claims

    claims, _ = tutorial_claims(load_results(standard_report))
    (row,) = [c for c in claims if c.figure == CHALLENGE]
    for name in ("verlet xpbd x 50 substeps", "verlet shake-direct", "mujoco rk4"):
        assert name in row.evidence
