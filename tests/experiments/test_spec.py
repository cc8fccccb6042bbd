"""Specs: cells and their keys, and validation errors that name the key."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from experiments.scenarios import SCENARIOS
from experiments.spec import (
    STANDARD,
    Cell,
    Limits,
    SpecError,
    parse_dt,
    parse_spec,
    read_spec,
)
from verlet_bench.cli import UsageError
from verlet_bench.commands.run_cmd import _sets


def grid(**over):
    base = {
        "group": "headline",
        "scenario": "pendulum",
        "params": {"amplitude": 60},
        "duration": 1,
        "runs": [{"engine": "verlet", "method": "shake"}],
    }
    base.update(over)
    return base


def only_run_cell(data):
    spec = parse_spec(data, "t")
    (run,) = [c for c in spec.cells.values() if c.role == "run"]
    return run


def test_a_known_config_keeps_its_key():
    cell = Cell("pendulum", (("amplitude", 60.0),), "verlet", (("method", "shake"),), 1 / 240, 10.0)
    assert cell.key == "430bc43e284d36ef"  # pinned: a change here orphans every results folder


def test_the_group_does_not_change_the_key():
    a = only_run_cell({"grid": [grid(group="headline")]})
    b = only_run_cell({"grid": [grid(group="dt-ladder")]})
    assert a.key == b.key


def test_spelling_defaults_out_gives_the_same_key():
    a = only_run_cell({"grid": [grid()]})
    spelled = [{"engine": "verlet", "method": "shake", "tolerance": 1e-10, "iterations": 0}]
    b = only_run_cell({"grid": [grid(params={"amplitude": "60", "length": 1.0}, runs=spelled)]})
    assert a.key == b.key


def test_a_different_dt_gives_a_different_key():
    a = only_run_cell({"grid": [grid(dt="1/240")]})
    b = only_run_cell({"grid": [grid(dt="1/120")]})
    assert a.key != b.key


def test_a_cell_in_two_groups_runs_once_and_is_listed_twice():
    spec = parse_spec({"grid": [grid(group="a"), grid(group="b")]}, "t")
    assert len(spec.cells) == 2  # the truth and the run
    assert sorted({e.group for e in spec.entries}) == ["a", "b"] and len(spec.entries) == 4


def test_grids_are_products_of_their_axes():
    runs = [{"engine": "verlet", "method": ["shake", "xpbd"], "iterations": [1, 2, 3]}]
    spec = parse_spec({"grid": [grid(dt=["1/60", "1/120"], runs=runs)]}, "t")
    runs_only = [c for c in spec.cells.values() if c.role == "run"]
    assert len(runs_only) == 2 * 2 * 3


def test_wildcard_settings_go_only_to_engines_that_have_them():
    spec = parse_spec({"grid": [grid(runs=[{"engine": "*", "integrator": "euler"}])]}, "t")
    by_engine = {c.engine: dict(c.settings) for c in spec.cells.values()}
    assert by_engine["verlet"]["integrator"] == "euler"
    assert by_engine["mujoco"]["integrator"] == "euler"
    assert "integrator" not in by_engine["pymunk"]


@pytest.mark.parametrize(
    ("text", "value"),
    [("1/240", 1 / 240), ("0.004", 0.004), (0.004, 0.004), (" 1/60 ", 1 / 60)],
    ids=["fraction", "decimal-text", "number", "spaces"],
)
def test_dt_accepts_fractions_and_decimals(text, value):
    assert parse_dt(text) == value  # 1/240 parsed exactly as Python's 1/240


@pytest.mark.parametrize(
    ("data", "named"),
    [
        ({"grid": [grid(scenario="pendullum")]}, "scenario"),
        ({"grid": [grid(params={"amplitude": "wide"})]}, "amplitude"),
        ({"grid": [grid(params={"amplitud": 3})]}, "amplitud"),
        ({"grid": [grid(dt="fast")]}, "dt"),
        ({"grid": [grid(dt=-1)]}, "dt"),
        ({"grid": [grid(duration=0)]}, "duration"),
        ({"grid": [grid(repeats=0)]}, "repeats"),
        ({"grid": [grid(group="")]}, "group"),
        ({"grid": [grid(runs=[])]}, "runs"),
        ({"grid": [grid(runs=[{"engine": "bullet"}])]}, "engine"),
        ({"grid": [grid(runs=[{"method": "shake"}])]}, "engine"),
        ({"grid": [grid(runs=[{"engine": "verlet", "method": "euler"}])]}, "method"),
        ({"grid": [grid(runs=[{"engine": "pymunk", "iterations": 0}])]}, "iterations"),
        ({"grid": [grid(runs=[{"engine": "pymunk", "iterations": math.inf}])]}, "iterations"),
        ({"grid": [grid(runs=[{"engine": "verlet", "methd": "shake"}])]}, "methd"),
        ({"grid": [grid(extra=1)]}, "extra"),
        ({"grid": [], "name": "x"}, "grid"),
        ({"grid": [grid()], "timeout": -1}, "timeout"),
        ({"grid": [grid()], "nmae": "x"}, "nmae"),
        ({"grid": [grid(params={"amplitude": [[1]]})]}, "amplitude"),
        ({"grid": [grid(duration=1e9)]}, "duration"),
        (
            {"grid": [grid(runs=[{"engine": "verlet", "method": "jakobsen", "solver": "direct"}])]},
            "solver: 'direct' applies to method shake only",
        ),
        (  # a 15 x 15 net: 420 constraints, no chains, above the dense solve's 400
            {
                "grid": [
                    grid(
                        scenario="cloth",
                        params={"width": 15, "height": 15},
                        runs=[{"engine": "verlet", "method": "shake", "solver": "direct"}],
                    )
                ]
            },
            "m = 420 is above 400",
        ),
    ],
    ids=[
        "unknown-scenario",
        "param-not-number",
        "unknown-param",
        "dt-text",
        "dt-negative",
        "duration-zero",
        "repeats-zero",
        "group-empty",
        "runs-empty",
        "unknown-engine",
        "engine-missing",
        "bad-choice",
        "below-minimum",
        "infinite-int",
        "unknown-setting",
        "unknown-grid-key",
        "no-grid",
        "bad-timeout",
        "unknown-top-key",
        "nested-list",
        "too-many-steps",
        "direct-not-shake",
        "direct-net-too-large",
    ],
)
def test_bad_specs_are_one_line_errors_naming_the_key(data, named):
    with pytest.raises(SpecError) as err:
        parse_spec(data, "bad")
    message = str(err.value)
    assert named in message and "\n" not in message


def test_unreadable_and_invalid_spec_files(tmp_path):
    with pytest.raises(SpecError, match="cannot be read"):
        read_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[grid]\nscenario = ")
    with pytest.raises(SpecError, match="not valid TOML"):
        read_spec(bad)


def test_the_standard_suite_has_every_agreed_group():
    spec, _ = read_spec(STANDARD)
    groups = {e.group for e in spec.entries}
    assert groups == {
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
        "ragdoll",
    }
    headline = {e.cell.scenario for e in spec.entries if e.group == "headline"}
    # every scenario of the catalogue (the free projectile is the energy group's)
    assert headline == set(SCENARIOS) - {"projectile"}
    for e in spec.entries:  # every scored run has a truth
        assert e.cell.role != "run" or e.cell.truth is not None


# --- hypothesis: malformed specs never give a traceback ---------------------------------
JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)
KEYS = st.sampled_from(
    [
        "group",
        "scenario",
        "params",
        "dt",
        "duration",
        "repeats",
        "runs",
        "engine",
        "method",
        "iterations",
        "amplitude",
        "grid",
        "name",
        "timeout",
        "bogus",
    ]
)
TREE = st.recursive(
    JUNK,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(KEYS, inner, max_size=4)),
    max_leaves=12,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.dictionaries(KEYS, TREE, max_size=4))
def test_arbitrary_structures_give_spec_errors_only(data):
    try:
        parse_spec(data, "fuzz")
    except SpecError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("spec fuzz")


# For each key: values that are never valid there (so the error must name that key).
BAD_VALUES = {
    "amplitude": st.one_of(
        st.booleans(),
        st.text().filter(lambda s: not _is_number(s)),
        st.floats().filter(lambda x: not 0 <= x <= 179),
        st.dictionaries(st.text(max_size=3), st.integers(), min_size=1, max_size=2),
    ),
    "dt": st.one_of(
        st.booleans(),
        st.floats().filter(lambda x: not 0 < x <= 1),
        st.text().filter(lambda s: s != "default" and not _is_fraction(s)),
    ),
    "duration": st.one_of(
        st.booleans(),
        st.floats().filter(lambda x: not 0 < x <= 10_000),
        st.text().filter(lambda s: s != "default" and not _is_fraction(s)),
    ),
    "repeats": st.one_of(
        st.booleans(), st.integers().filter(lambda i: not 1 <= i <= 100), st.floats(), st.text()
    ),
    "method": st.one_of(
        st.text().filter(lambda s: s not in ("shake", "jakobsen", "xpbd")), st.integers()
    ),
    "iterations": st.one_of(
        st.integers(max_value=-1),
        st.text().filter(lambda s: not _is_int(s)),
        st.floats().filter(lambda x: not float(x).is_integer()),
    ),
    "scenario": st.text(max_size=12).filter(lambda s: s not in _scenarios()),
    "group": st.one_of(st.just(""), st.integers(), st.lists(st.text(), max_size=2)),
    "bogus": JUNK,
}


def _is_number(s: str) -> bool:
    try:
        return 0 <= float(s) <= 179
    except ValueError:
        return False


def _is_fraction(s: str) -> bool:
    from fractions import Fraction

    try:
        Fraction(s.strip())
    except (ValueError, ZeroDivisionError):
        return False
    return True


def _is_int(s: str) -> bool:
    try:
        return float(s) >= 0 and float(s).is_integer()
    except (ValueError, OverflowError):
        return False


def _scenarios() -> set[str]:
    from experiments.scenarios import SCENARIOS

    return set(SCENARIOS)


@st.composite
def mutated(draw):
    key = draw(st.sampled_from(sorted(BAD_VALUES)))
    value = draw(BAD_VALUES[key])
    g = grid()
    if key == "amplitude":
        g["params"] = {"amplitude": value}
    elif key in ("method", "iterations"):
        g["runs"] = [{"engine": "verlet", key: value}]
    else:
        g[key] = value
    return key, {"grid": [g]}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutated())
def test_a_bad_value_is_an_error_naming_its_key(case):
    key, data = case
    with pytest.raises(SpecError) as err:
        parse_spec(data, "fuzz")
    assert key in str(err.value) and "\n" not in str(err.value)


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(["amplitude", "length", "mass", "amp"]), value=st.text(max_size=10))
def test_set_values_are_checked_with_errors_naming_the_key(key, value):
    try:
        _sets([f"{key}={value}"], "pendulum")
    except UsageError as exc:
        assert str(exc).startswith(f"--set {key}") and "\n" not in str(exc)


# --- issue 11 point 9: a setting typo under engine = "*" -----------------------------------
def test_a_wildcard_setting_no_engine_has_is_refused_naming_the_similar_ones():
    with pytest.raises(SpecError) as err:
        parse_spec({"grid": [grid(runs=[{"engine": "*", "iteratons": 5}])]}, "t")
    text = str(err.value)
    assert "iteratons" in text and "no engine of" in text
    # the similar setting and engines that really have it (their settings_spec)
    assert "iterations (" in text and "pymunk" in text and "mujoco" in text
    assert "\n" not in text


def test_a_wildcard_setting_only_named_engines_have_is_refused():
    runs = [{"engine": "verlet", "method": "shake"}, {"engine": "*", "method": "xpbd"}]
    with pytest.raises(SpecError, match=r"runs\[1\]\.method: no engine of"):
        parse_spec({"grid": [grid(runs=runs)]}, "t")


# --- issue 11 point 8: dt must divide the duration ----------------------------------------
@pytest.mark.parametrize(
    ("dt", "duration", "near"),
    [
        (0.5, 0.1, "0.5 s"),  # fewer than one step: only the one-step duration fits
        (0.3, 1, "0.9 s or 1.2 s"),  # 3 and 4 steps of 0.3 s
        ("1/60", 0.5050, "0.5 s or 0.516666667 s"),  # 30 and 31 steps of 1/60 s
    ],
    ids=["dt-above-duration", "between-3-and-4-steps", "fraction-dt"],
)
def test_a_duration_that_is_not_whole_steps_is_refused_naming_what_fits(dt, duration, near):
    with pytest.raises(SpecError) as err:
        parse_spec({"grid": [grid(dt=dt, duration=duration)]}, "t")
    text = str(err.value)
    assert "duration" in text and f"dt {float(Fraction(str(dt))):g} s" in text
    assert text.endswith(f"nearest durations that fit: {near}")


def test_a_whole_number_of_fraction_steps_is_accepted_despite_round_off():
    # 10 / (1/240) is 2400.0000000000005 in floating point: round-off, not a partial step
    assert only_run_cell({"grid": [grid(dt="1/240", duration=10)]}).steps == 2400


# --- issue 11 point 7: limits checked before any cell is built -----------------------------
def test_too_many_cells_is_refused_before_building_them():
    many = grid(params={"amplitude": list(range(1, 90))}, dt=["1/60", "1/120", "1/240"])
    with pytest.raises(SpecError, match=r"267 cells, above the limit of 100 \(.*--max-cells"):
        parse_spec({"grid": [many]}, "t", Limits(max_cells=100))
    assert len(parse_spec({"grid": [many]}, "t", Limits(max_cells=267)).cells) == 2 * 267


def test_steps_times_substeps_over_the_limit_is_refused_naming_substeps():
    runs = [{"engine": "verlet", "method": "shake", "substeps": 10**9}]
    with pytest.raises(SpecError, match=r"240 steps x substeps 1000000000, above the limit"):
        parse_spec({"grid": [grid(dt="1/240", runs=runs)]}, "t")


def test_spring_forces_beyond_their_stability_limit_are_refused_at_that_dt():
    # soft-body: edges of 1e-3 m/N on 0.01 kg particles, omega <= 632 rad/s, so shake's
    # springs need a substep <= 2 / 632 s: 1/240 s is refused naming dt and the limit,
    # 2 substeps of it and 1/480 s are run; xpbd takes the compliance and has no limit
    soft = {"scenario": "soft-body", "group": "g"}
    shake = [{"engine": "verlet", "method": "shake"}]
    with pytest.raises(SpecError) as err:
        parse_spec({"grid": [{**soft, "dt": ["1/480", "1/240"], "runs": shake}]}, "t")
    text = str(err.value)
    assert "dt: 0.00416667 s is beyond the stability limit" in text and "\n" not in text
    assert "substep <= 0.003162 s" in text
    halves = [{"engine": "verlet", "method": "shake", "substeps": 2}]
    parse_spec({"grid": [{**soft, "dt": "1/240", "runs": halves}]}, "t")
    xpbd = [{"engine": "verlet", "method": "xpbd"}]
    parse_spec({"grid": [{**soft, "dt": "1/240", "runs": xpbd}]}, "t")


def test_run_picks_the_verlet_methods_whose_springs_are_stable_at_its_dt():
    # `verlet-bench run soft-body` at 1/240 s: jakobsen's and shake's springs beyond
    # their limit (above), so xpbd alone; with 2 substeps all three
    from experiments.scenarios import make_scenario
    from verlet_bench.commands.run_cmd import _methods_that_apply

    model = make_scenario("soft-body").model
    methods = ["jakobsen", "shake", "xpbd"]
    apply, dropped = _methods_that_apply(model, methods, {}, 1 / 240)
    assert apply == ["xpbd"] and [m for m, _ in dropped] == ["jakobsen", "shake"]
    assert all("beyond the stability limit" in why for _, why in dropped)
    assert _methods_that_apply(model, methods, {"substeps": 2}, 1 / 240) == (methods, [])


def test_recorded_memory_is_estimated_and_record_every_brings_it_under_the_limit():
    # pendulum (pin + bob), 1 s at 1/240: 241 frames x 2 particles x 2 dims x (pos + vel)
    # x 8 bytes
    size = 241 * 2 * 2 * 2 * 8
    tight = Limits(max_memory=size - 1)
    with pytest.raises(SpecError, match=r"set record_every or raise --max-memory"):
        parse_spec({"grid": [grid(dt="1/240")]}, "t", tight)
    assert only_run_cell({"grid": [grid(dt="1/240")]}).steps == 240
    every = [{"engine": "verlet", "method": "shake", "record_every": 2}]
    # record_every = 2 keeps 121 frames, which fit; the truth cell is recorded alike
    assert len(parse_spec({"grid": [grid(dt="1/240", runs=every)]}, "t", tight).cells) == 2


def test_an_integer_setting_beyond_a_c_int_is_refused_up_front():
    runs = [{"engine": "pymunk", "iterations": 10**11}]
    with pytest.raises(SpecError, match=r"above the maximum 2147483647 \(a C int\)"):
        parse_spec({"grid": [grid(runs=runs)]}, "t")


@pytest.mark.parametrize(
    ("release_at", "duration", "named"),
    [
        (5.0, 1.0, "the release at 5 s is not before the end of the run (1 s)"),
        (1.0, 1.0, "the release at 1 s is not before the end of the run (1 s)"),
        (0.501, 1.0, "not on the step grid of dt 0.00416667 s; nearest times that fit: 0.5 s"),
    ],
    ids=["beyond-the-end", "at-the-end", "between-steps"],
)
def test_an_event_outside_the_run_or_off_its_step_grid_is_refused(release_at, duration, named):
    # an event at or after the end never happens; one between steps would happen at another
    # time in the converged reference (dt / 16) than in the runs and the truth (dt)
    data = {
        "grid": [
            grid(scenario="hanging-rope", params={"release_at": release_at}, duration=duration)
        ]
    }
    with pytest.raises(SpecError) as err:
        parse_spec(data, "t")
    assert named in str(err.value) and "params" in str(err.value) and "\n" not in str(err.value)
