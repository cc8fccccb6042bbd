"""`verlet-bench run SCENARIO`: one scenario on every engine that supports it."""

from __future__ import annotations

import argparse
import difflib
import shlex
import sys
from pathlib import Path
from typing import Any

NAME = "run"
HELP = (
    "Run one scenario on every engine that supports it, scored against its truth, and "
    "write a results folder with metrics, trajectories and the report (the engines that "
    "cannot run it are listed there as n/a, with the reason)."
)
EXAMPLE = "verlet-bench run pendulum --set amplitude=60 --dt 1/240 --duration 10 --out results/p60"
VERLET_METHODS = ("shake", "jakobsen", "xpbd")
EXIT = (
    "0 done (failed cells are listed in failures.csv), 1 the report failed or, with "
    "--strict, a cell failed"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", help="a scenario name (see `verlet-bench list`) or module:Name of your own"
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario parameter, e.g. amplitude=60 (repeatable)",
    )
    parser.add_argument(
        "--engines",
        help=(
            "comma-separated engines, names or module:Name "
            "(default: all; those that cannot run the model are n/a)"
        ),
    )
    parser.add_argument("--dt", help="time step [s]: 1/240 or 0.004 (default: the scenario's)")
    parser.add_argument("--duration", help="simulated seconds (default: the scenario's)")
    parser.add_argument("--method", help="verlet projection: shake, jakobsen, xpbd (default: all)")
    parser.add_argument(
        "--solver",
        help="verlet shake's solver: gauss-seidel or direct (Newton; with it --method "
        "defaults to shake)",
    )
    parser.add_argument("--iterations", help="solver iterations, for engines that have them")
    parser.add_argument("--substeps", help="substeps per step, for engines that have them")
    parser.add_argument(
        "--setting",
        dest="settings",
        action="append",
        default=[],
        metavar="[ENGINE.]NAME=VALUE",
        help="an engine setting (see `verlet-bench list`), e.g. integrator=rk4 for every "
        "engine that has it or pybullet-p2p.erp=0.8 for one (repeatable)",
    )
    add_common(parser, "results/<scenario>")


def add_common(parser: argparse.ArgumentParser, default_out: str) -> None:
    """--out, --workers, --quiet, --no-report, --strict, --json, --format and the limits
    (shared with `suite`)."""
    from verlet_bench.commands.report_cmd import add_format_argument
    from verlet_bench.json_output import add_json_flag
    from verlet_bench.preflight import add_limit_arguments

    parser.add_argument("--out", help=f"results folder (default: {default_out})")
    parser.add_argument("--workers", help="worker processes (default: the core count)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.add_argument("--no-report", action="store_true", help="do not write the report")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when a cell fails (error, crash, timeout; not an unsupported "
        "engine-scenario pair, nor a run that blew up: that is a measured result, shown "
        "in the tables as its status), e.g. in CI",
    )
    add_json_flag(parser)
    add_format_argument(parser)
    add_limit_arguments(parser)


def check_common(args: argparse.Namespace, default_out: str) -> tuple[Path, int | None]:
    """The results folder (checked writable, with its cells/) and worker count, or
    UsageError naming the option."""
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import check_writable

    if args.out is not None and not args.out.strip():
        raise UsageError("--out: '' is empty; name a results folder")
    out = Path(args.out or default_out)
    check_writable(out, "--out", ("cells",))
    return out, parse_workers(args.workers)


def parse_workers(text: str | None) -> int | None:
    """The --workers count (None when not given: the core count), or UsageError naming it."""
    from verlet_bench.preflight import parse_count

    return None if text is None else parse_count(text, "--workers")


def warn_plugins() -> None:
    """A warning line on stderr for each plug-in that cannot be used (`plugin_warnings`),
    once the spec is read: a spec naming one has already failed with that line."""
    for line in plugin_warnings():
        print(f"verlet-bench: warning: {line}", file=sys.stderr)


def plugin_warnings() -> list[str]:
    """A line for each plug-in that cannot be used: refused for its name (a built-in's, or
    claimed twice), or failing to load (import, type, construction). Naming one is a user
    error; `engine = "*"` leaves the refused ones out and fails the cells of the others."""
    from experiments import scenarios
    from reference import registry

    out = [*registry.CATALOG.problems().values(), *scenarios.CATALOG.problems().values()]
    out += [p for n in registry.CATALOG.plugins() if (p := registry.engine_problem(n))]
    for name in scenarios.CATALOG.plugins():
        try:
            scenarios.scenario_type(name)
        except scenarios.ScenarioError as exc:
            out.append(str(exc))
    return out


def _sets(items: list[str], scenario: str) -> dict[str, Any]:
    from experiments.scenarios import ScenarioError, check_params
    from verlet_bench.cli import UsageError

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. amplitude=60")
        if key in out:
            raise UsageError(f"--set {key}: given twice")
        try:
            check_params(scenario, {key: value.strip()})
        except ScenarioError as exc:
            raise UsageError(f"--set {key}: {exc}") from None
        out[key] = value.strip()
    return out


def _option_settings(args: argparse.Namespace) -> dict[str, Any]:
    return {
        name: getattr(args, name)
        for name in ("iterations", "substeps", "method", "solver")
        if getattr(args, name) is not None
    }


def _engine_settings(
    items: list[str], names: list[str]
) -> tuple[dict[str, str], dict[str, dict[str, str]]]:
    """The --setting values: (NAME -> VALUE for every engine that has NAME, ENGINE -> {NAME:
    VALUE} for one engine); UsageError for a malformed item, one given twice, or an engine
    that is not run."""
    from verlet_bench.cli import UsageError

    common: dict[str, str] = {}
    targeted: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise UsageError(f"--setting {item!r}: expected [ENGINE.]NAME=VALUE, e.g. erp=0.8")
        engine, dot, name = key.rpartition(".")
        if dot and engine not in names:
            from reference.registry import engine_problem

            problem = engine_problem(engine)  # not an engine at all, or one not run here
            why = problem or f"engine {engine!r} is not run here ({', '.join(names)})"
            raise UsageError(f"--setting {item!r}: {why}")
        where = targeted.setdefault(engine, {}) if dot else common
        if name in where:
            raise UsageError(f"--setting {key}: given twice")
        where[name] = value
    return common, targeted


def build_spec(args: argparse.Namespace) -> Any:
    """The in-memory spec of a `run` command; UsageError for any bad input."""
    from experiments.scenarios import ScenarioError, make_scenario, scenario_type
    from experiments.spec import (
        SpecError,
        check_events_in_run,
        check_whole_steps,
        parse_dt,
        parse_duration,
        parse_spec,
        setting_names,
    )
    from reference import EngineError, get_engine, tested_engine_names, validate_settings
    from reference.registry import engine_problem
    from verlet_bench.cli import UsageError
    from verlet_bench.preflight import limits

    try:
        scenario_type(args.scenario)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    params = _sets(args.sets, args.scenario)
    try:
        dt = parse_dt(args.dt, "--dt") if args.dt is not None else "default"
        duration = (
            parse_duration(args.duration, "--duration") if args.duration is not None else "default"
        )
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    try:
        scen = make_scenario(args.scenario, params)
    except ScenarioError as exc:
        raise UsageError(f"--set: {exc}") from None
    step = scen.dt if dt == "default" else dt
    length = scen.duration if duration == "default" else duration
    try:  # the run's length and a release time against its steps, named as the user gave them
        given = [name for name, v in (("--duration", duration), ("--dt", dt)) if v != "default"]
        check_whole_steps(step, length, " / ".join(given) if given else "the scenario's default")
        check_events_in_run(
            scen.model, step, length, "--set release_at" if "release_at" in params else "--duration"
        )
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    skipped: list[str] = []  # default engines that cannot run the model
    if args.engines is not None:
        names = [n.strip() for n in args.engines.split(",") if n.strip()]
        if not names:
            raise UsageError(f"--engines: {args.engines!r} names no engine")
        for n in names:
            problem = engine_problem(n)
            if problem is not None:
                raise UsageError(f"--engines: {problem}")
        reasons = []  # a run none of whose engines can run the model compares nothing
        for n in names:
            try:
                reason = get_engine(n).unsupported_reason(scen.model)
            except EngineError:
                reason = None  # a plug-in that cannot be built fails its own cell
            if reason is None:
                break
            reasons.append(f"{n}: {reason}")
        else:
            raise UsageError(
                f"--engines: none of them can run {args.scenario} ({'; '.join(reasons)})"
            )
    else:
        names = []
        for n in tested_engine_names():  # the truth cell comes with the scored runs
            try:
                (names if get_engine(n).supports(scen.model) else skipped).append(n)
            except EngineError:
                continue
    options = _option_settings(args)
    common, targeted = _engine_settings(args.settings, names)
    runs = []
    for n in names:
        try:
            spec = get_engine(n).settings_spec
        except EngineError:
            runs.append({"engine": n})
            continue
        run = {k: v for k, v in options.items() if k in spec}
        given = {k: v for k, v in common.items() if k in spec} | targeted.get(n, {})
        for key in targeted.get(n, {}):
            if key not in spec:
                valid = ", ".join(spec)
                raise UsageError(f"--setting {n}.{key}: {n} has no setting {key!r}; its: {valid}")
        for key, value in {**run, **given}.items():
            flag = f"--{key}" if key in run else f"--setting {key}"
            try:
                validate_settings(n, spec, {key: value})
            except EngineError as exc:
                raise UsageError(f"{flag}: {exc}") from None
            except Exception:
                raise UsageError(f"{flag}: {value!r} is not a valid value for {n}") from None
        run |= given
        if n == "verlet" and "method" not in run:  # a solver is shake's alone
            methods = ["shake"] if "solver" in run else list(VERLET_METHODS)
            apply, dropped = _methods_that_apply(scen.model, methods, run, step)
            run["method"] = apply or methods
            args.dropped_methods = dropped if apply else []
        runs.append({"engine": n, **run})
    for flag, given in (("--{}", options), ("--setting {}", common)):
        for option in given:
            if not any(option in r for r in runs):
                who = ", ".join(names)
                known = sorted(set().union(*map(setting_names, names)))
                similar = difflib.get_close_matches(option, known, n=3, cutoff=0.6)
                hint = f"; similar: {', '.join(similar)}" if similar else ""
                raise UsageError(f"{flag.format(option)}: none of the engines {who} has it{hint}")
    # the default engines that refuse the model are cells too, with their defaults: the
    # worker finds them unsupported and the folder keeps each reason (n/a on the page)
    runs += [{"engine": n} for n in skipped]
    grid = {
        "group": "headline",
        "scenario": args.scenario,
        "params": params,
        "dt": dt,
        "duration": duration,
        "runs": runs,
    }
    try:
        spec = parse_spec({"name": args.scenario, "grid": [grid]}, args.scenario, limits(args))
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    args.skipped_engines = skipped  # `run` says them after the run (their cells are n/a)
    return spec


def _methods_that_apply(
    model: Any, methods: list[str], run: dict[str, Any], dt: float
) -> tuple[list[str], list[tuple[str, str]]]:
    """The verlet ``methods`` whose settings (with ``run``'s) the solver takes on ``model``
    at the step ``dt`` [s] (e.g. only xpbd on a model with compliant area constraints, or
    on compliant edges stiffer than jakobsen's and shake's spring forces' limit at dt),
    and the others with the solver's reason."""
    from reference import get_engine, validate_settings

    eng = get_engine("verlet")
    out, dropped = [], []
    for method in methods:
        plain = {k: v for k, v in run.items() if not isinstance(v, list)}
        full = validate_settings(eng.name, eng.settings_spec, {**plain, "method": method})
        reason = eng.settings_reason(model, full, dt)
        if reason is None:
            out.append(method)
        else:
            dropped.append((method, reason))
    return out, dropped


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces this run."""
    parts = ["verlet-bench", "run", args.scenario]
    for item in args.sets:
        parts += ["--set", item]
    names = ("engines", "dt", "duration", "method", "solver", "iterations", "substeps", "out")
    for name in (*names, "workers"):
        if getattr(args, name) is not None:
            parts += [f"--{name}", str(getattr(args, name))]
    for item in getattr(args, "settings", []):
        parts += ["--setting", item]
    if getattr(args, "format", None) is not None:
        parts += ["--format", args.format]
    return " ".join(shlex.quote(p) for p in parts)


def execute(
    spec: Any,
    out: Path,
    text: str,
    command: str,
    workers: int | None,
    quiet: bool,
    report: bool,
    scheduler: str | None = None,
    strict: bool = False,
    tables: bool = False,
    json_name: str | None = None,
    formats: tuple[str, ...] | None = None,
) -> int:
    """Run the spec into ``out`` (locally, or on the Dask ``scheduler``) and write the
    report, its figures in ``formats`` (and with ``tables``, print its headline tables);
    the exit status: 1 when the report fails or, with ``strict``, a cell failed
    (unsupported pairs aside), else 0. With ``json_name`` (the command's name) the text
    goes to stderr and stdout gets the `run_document`."""
    from verlet_bench.json_output import emit, text_to_stderr

    reported = [0]

    def then(summary: Any) -> None:  # still holding the folder's lock: one writer at a time
        if not quiet:
            print(f"{out}: {summary.line()}")
        reported[0] = write_report(out, quiet, formats) if report else 0
        if tables and not quiet and reported[0] == 0:
            print_tables(out)

    with text_to_stderr(json_name is not None) as stdout:
        summary = run_spec(spec, out, text, command, workers, quiet, scheduler, then)
        status = reported[0]
        failed = sum(n for kind, n in summary.failed.items() if kind != "unsupported")
        if strict and failed:
            print(
                f"verlet-bench: --strict: {failed} cells failed; see {out / 'failures.csv'}",
                file=sys.stderr,
            )
            status = 1
        if json_name is not None:
            written = report and reported[0] == 0
            emit(run_document(json_name, status, out, command, summary, written), stdout)
    return status


def run_document(
    name: str, status: int, out: Path, command: str, summary: Any, reported: bool
) -> dict[str, Any]:
    """The ``--json`` document of `run` and `suite` (docs/JSON.md): the folder and its files,
    the cells' counts, every failed cell, and (for `run`) the metric records of the runs."""
    from verlet_bench.json_output import document
    from verlet_bench.results import ResultsFolderError, open_results

    try:
        folder = open_results(out)
        failures, problems = folder.failures, folder.problems
        records = [r for r in folder.metrics if r.role == "run"] if name == "run" else None
    except ResultsFolderError as exc:
        failures, problems, records = (), (str(exc),), None
    files = {
        "manifest": out / "manifest.json",
        "metrics": out / "metrics.csv",
        "failures": out / "failures.csv",
        "report_html": out / "index.html" if reported else None,
        "report_markdown": out / "report.md" if reported else None,
    }
    extra = {} if records is None else {"records": records}
    return document(
        name,
        status,
        out=out,
        argv=command,
        cells={
            "total": summary.total,
            "done": summary.done,
            "skipped": summary.skipped,
            "failed": dict(summary.failed),
        },
        seconds=summary.seconds,
        files=files,
        failures=failures,
        problems=problems,
        **extra,
    )


def run_spec(
    spec: Any,
    out: Path,
    text: str,
    command: str,
    workers: int | None,
    quiet: bool,
    scheduler: str | None = None,
    then: Any = None,
) -> Any:
    """Prepare the results folder ``out``, write its manifest and run every cell of
    ``spec`` (locally, or on the Dask ``scheduler``); the runner's `Summary`. ``then``
    (summary) runs after the cells, while the folder's lock is still held (the report)."""
    import os

    from experiments.runner import run_entries
    from experiments.store import ResultsStore, StoreError, manifest
    from verlet_bench.cli import UsageError

    store = ResultsStore(out)
    options = {"workers": None if scheduler else workers or os.cpu_count(), "scheduler": scheduler}
    record = manifest(spec.data, spec.name, text, command, len(spec.cells), options)
    try:
        with store.writing(record):
            summary = run_entries(
                spec.entries,
                out,
                workers=workers,
                quiet=quiet,
                timeout=spec.timeout,
                desc=spec.name,
                scheduler=scheduler,
            )
            if summary.done == 0 and not summary.failed:  # nothing computed: not its cells
                store.keep_previous_manifest()
            if then is not None:
                then(summary)
            return summary
    except StoreError as exc:
        raise UsageError(str(exc)) from None


def write_report(out: Path, quiet: bool, formats: tuple[str, ...] | None = None) -> int:
    """Write the report (figures in ``formats``) into ``out`` if `reports.write_report`
    exists; one line either way."""
    try:
        from reports import write_report as report
    except ImportError:
        print(
            f"report: not written (reports.write_report is not available); "
            f"later: verlet-bench report {out}"
        )
        return 0
    try:
        from verlet_bench.commands.report_cmd import warn

        path = report(out, warn=warn, formats=formats)
    except Exception as exc:
        from reports.load import ResultsError

        text = " ".join(str(exc).split())
        kind = "" if isinstance(exc, ResultsError) else f"{type(exc).__name__}: "
        print(f"verlet-bench: report failed: {kind}{text}", file=sys.stderr)
        return 1
    if not quiet:
        print(f"report: {path}")
    return 0


def print_tables(out: Path) -> None:
    """The headline tables of the results folder ``out`` as aligned text on stdout."""
    from reports.load import load_results
    from reports.tables import headline_tables
    from reports.terminal import tables_text

    text = tables_text(headline_tables(load_results(out)))
    if text:
        print(f"\n{text}")


def run(args: argparse.Namespace) -> int:
    import json

    from verlet_bench.commands.report_cmd import parse_formats
    from verlet_bench.json_output import wants_json

    formats = parse_formats(args.format)
    spec = build_spec(args)
    out, workers = check_common(args, f"results/{args.scenario}")
    warn_plugins()
    text = json.dumps(spec.data, indent=2, sort_keys=True)
    status = execute(
        spec,
        out,
        text,
        command_line(args),
        workers,
        args.quiet,
        not args.no_report,
        strict=args.strict,
        tables=True,
        json_name=NAME if wants_json(args) else None,
        formats=formats,
    )
    if not args.quiet and status != 2:  # methods the solver refuses here: never silently
        for method, reason in getattr(args, "dropped_methods", []):
            print(f"not run: verlet {method}: {reason}", file=sys.stderr)
    skipped = getattr(args, "skipped_engines", [])
    if skipped and not args.quiet and status != 2:  # said after the tables, never dropped silently
        print(
            f"not run, they cannot run this model: {', '.join(skipped)} "
            f"(n/a with each reason in {out / 'failures.csv'}"
            f"{'' if args.no_report else ' and the report'})",
            file=sys.stderr,
        )
    return status
