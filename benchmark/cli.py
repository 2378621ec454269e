"""Command line: ``cuebench`` (also ``python -m cueing_bench``), SPEC section 9.

Exit codes: 0 every row ok; 1 the run finished but some rows failed (or ``compare``
found a regression); 2 bad input or configuration, reported as one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any, NoReturn

from cueing_bench.errors import (
    INTERRUPTED,
    INTERRUPTED_MESSAGE,
    ConfigError,
    CueingBenchError,
    RunInterrupted,
)
from cueing_bench.tomlfile import read_toml

__all__ = ["main"]


def _kv(text: str, option: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"{option} {text!r}: expected KEY=VALUE")
    return key.strip(), value.strip()


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``cuebench run: error: argument
    --timeseries: invalid choice ...``) and exit 2, not the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message.splitlines()[0]} (see {self.prog} "
                     "--help)\n")


def _parser() -> argparse.ArgumentParser:
    from cueing_bench.results.provenance import code_version

    p = _OneLineParser(
        prog="cuebench",
        description="Benchmark suite for G-seat force cueing algorithms.")
    p.add_argument("--version", action="version", version=f"cuebench {code_version()}")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="one line per row (also on a terminal)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    sub.add_parser("list", help="algorithms (with their package), datasets and presets")
    sub.add_parser("datasets", help="built-in datasets: duration, rate, source, peak demand")

    r = sub.add_parser("run", help="run algorithms x datasets and write a results directory")
    r.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress output")
    r.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="one line per row (also on a terminal)")
    r.add_argument("--preset", default=None,
                   help="thesis | default | realtime | four_flap | flight | flight_realtime | "
                        "host60 | host50 (default: the suite's, flight for v2, default for v1 "
                        "and named datasets)")
    r.add_argument("--suite", default=None, choices=["v1", "v2"],
                   help="built-in suite: v2 (default: the flight corpus and the synthetic "
                        "diagnostics) or v1 (the frozen 17 sets of the first release)")
    r.add_argument("--problem", action="append", default=[], metavar="KEY=VALUE",
                   help="preset override, e.g. dt_s=0.005 or cushion=soft_cushion")
    r.add_argument("--algorithms", default=None, help="comma-separated names or module:Class")
    r.add_argument("--datasets", default=None, help="comma-separated built-in dataset names")
    r.add_argument("--dataset-file", action="append", default=[], metavar="F",
                   help="a CSV or Parquet dataset file (repeatable)")
    r.add_argument("--param", action="append", default=[], metavar="ALGO.KEY=VALUE",
                   help="algorithm parameter, e.g. lqr.Q=1e6")
    r.add_argument("--config", default=None, metavar="RUN.toml", help="run file (TOML)")
    r.add_argument("--out", default=None, metavar="DIR", help="output directory "
                   "(default: reports/latest)")
    r.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="parallel processes (default: the run file's jobs, else one per "
                        "core of this machine: one row per core keeps the timings "
                        "comparable)")
    r.add_argument("--rerun", action="store_true", help="recompute unchanged rows")
    r.add_argument("--retry-failed", action="store_true",
                   help="recompute the rows stored as error or timeout")
    r.add_argument("--timeseries", default=None, choices=["parquet", "csv", "none"],
                   help="time-series format (default parquet)")
    r.add_argument("--budget-s", type=float, default=None, metavar="S",
                   help="wall-time budget per row in seconds (default 600)")
    r.add_argument("--timing-repeats", type=int, default=None, metavar="K",
                   help="repeat each row's closed loop K times for the step-time statistics "
                        "(median of the K medians and p99s; default 1)")
    _executor_options(r)
    r.add_argument("--no-report", action="store_true", help="skip figures and reports")
    r.add_argument("--figure-format", default=None, metavar="FMT[,FMT]",
                   help="report figure formats: png (default), svg, pdf, comma-separated")

    rp = sub.add_parser("report", help="rebuild figures and reports from a results directory")
    rp.add_argument("dir", metavar="DIR")
    rp.add_argument("--figure-format", default="png", metavar="FMT[,FMT]",
                    help="figure formats besides PNG, which is always written: svg, pdf "
                         "(comma-separated, e.g. png,svg,pdf)")

    d = sub.add_parser("design", help="offline design of a model-based algorithm")
    d.add_argument("algorithm", metavar="ALGO")
    d.add_argument("--preset", default="default")
    d.add_argument("--problem", action="append", default=[], metavar="KEY=VALUE")
    d.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="algorithm parameter (KEY=VALUE or ALGO.KEY=VALUE)")
    d.add_argument("--json", action="store_true", help="print JSON")

    sw = sub.add_parser("sweep", help="run a parameter / problem-override grid (SWEEP.toml); "
                        "resumes, then writes sweep tables and figures")
    sw.add_argument("spec", metavar="SWEEP.toml")
    sw.add_argument("--rerun", action="store_true", help="recompute finished points")
    _spec_file_options(sw)

    tu = sub.add_parser("tune", help="equal-budget tuning (Optuna) on the training sets, "
                        "then default vs tuned on held-out sets (TUNE.toml)")
    tu.add_argument("spec", metavar="TUNE.toml")
    tu.add_argument("--trials", type=int, default=None, metavar="N",
                    help="trials per algorithm (overrides the file's trials; trial 0 is "
                    "the defaults)")
    _spec_file_options(tu)

    k = sub.add_parser("check", help="check an algorithm (name or module:Class) against the "
                       "interface contract (exit 1 when a rule fails)")
    k.add_argument("algorithm", metavar="ALGO")
    k.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="list every rule with its result and time")
    k.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="wall-time limit of the whole check (default 300 s)")

    c = sub.add_parser("compare", help="regression gate: exit 1 when CURRENT is worse")
    c.add_argument("baseline", metavar="BASELINE")
    c.add_argument("current", metavar="CURRENT")
    c.add_argument("--format", default="md", choices=["md", "json"], dest="output",
                   help="output: Markdown table (default, for a CI job summary) or JSON")
    c.add_argument("--tolerances", default=None, metavar="FILE",
                   help="TOML file overriding the metrics' default gate tolerances "
                        "([tolerances.METRIC] rel, abs, better, gated)")

    b = sub.add_parser("baseline", help="make a results directory's table the CI baseline "
                       "(atomic; the previous baseline is kept as DIR.prev)")
    b.add_argument("source", metavar="DIR")
    b.add_argument("--to", default="reports/baseline", metavar="DIR")
    b.add_argument("--keep", action=argparse.BooleanOptionalAction, default=True,
                   help="keep the previous baseline as <target>.prev (default: keep)")

    _history_parsers(sub)

    sub.add_parser("cite", help="print the BibTeX entry to cite cueing-bench")
    return p


def _history_parsers(sub: Any) -> None:
    """``cuebench history add|show|plot`` and ``cuebench site``."""
    store = "reports/history.sqlite"
    h = sub.add_parser("history", help="the leaderboard history across commits and "
                       "releases (one append-only SQLite file)")
    hs = h.add_subparsers(dest="history_command", metavar="ACTION", required=True)
    ha = hs.add_parser("add", help="append a results directory's leaderboard (refused when "
                       "the same results.csv is already in)")
    ha.add_argument("dir", metavar="RESULTS_DIR")
    rel = ha.add_mutually_exclusive_group()
    rel.add_argument("--release", default=None, metavar="TAG",
                     help="mark the entry as release TAG (default: a release, tagged with "
                          "the suite version, when the code version is the bare suite "
                          "version and the checkout was clean)")
    rel.add_argument("--no-release", action="store_true", help="never mark it a release")
    ha.add_argument("--commit", default=None, metavar="SHA",
                    help="the commit to key the entry by (default: the suite checkout's, "
                         "from results.meta.json; in your own repository: $GITHUB_SHA)")
    show = hs.add_parser("show", help="table of each algorithm's headline value over time")
    show.add_argument("--format", default="md", choices=["md", "csv", "json"], dest="output",
                      help="Markdown (default), CSV or JSON")
    plot = hs.add_parser("plot", help="figure of each algorithm's trend (PNG, SVG or PDF)")
    plot.add_argument("--out", required=True, metavar="FILE.png|svg|pdf")
    for q in (ha, show, plot):
        q.add_argument("--store", default=store, metavar="FILE",
                       help=f"the history store (default {store})")
    for q in (show, plot):
        q.add_argument("--metric", default="sgm", choices=["sgm", "score"],
                       help="SGM of cue_nrmse (default) or the normalised score")
    st = sub.add_parser("site", help="build a static leaderboard site (index.html, history "
                        "plot) in OUT")
    st.add_argument("out", metavar="OUT")
    st.add_argument("--store", default=None, metavar="FILE",
                    help=f"the history store (default {store}; optional with --results)")
    st.add_argument("--results", default=None, metavar="DIR",
                    help="show this results directory's leaderboard and link its reports "
                         "(default: the latest history entry's)")


def _executor_options(r: argparse.ArgumentParser) -> None:
    r.add_argument("--executor", default=None, choices=["local", "dask"],
                   help="where rows run: local worker processes (default) or dask")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing dask.distributed scheduler (with --executor dask)")
    r.add_argument("--dask-workers", type=int, default=None, metavar="N",
                   help="start a dask LocalCluster of N workers (with --executor dask)")


def _spec_file_options(p: argparse.ArgumentParser) -> None:
    """Options of the commands that read a sweep or tune file."""
    p.add_argument("--out", default=None, metavar="DIR", help="output directory (overrides "
                   "the file's out)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="local worker processes (overrides the file's jobs)")
    _executor_options(p)
    p.add_argument("--figure-format", default=None, metavar="FMT[,FMT]",
                   help="figure formats: png (default, always written), svg, pdf, "
                   "comma-separated (overrides the file's figure_format)")
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress output")
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="one line per row")


def _cmd_list() -> int:
    from cueing_bench.data.catalog import builtin_datasets
    from cueing_bench.data.generators import GENERATORS
    from cueing_bench.model.overrides import PRESETS
    from cueing_bench.model.perception import PERCEPTION_MODELS
    from cueing_bench.registry import Registry
    from cueing_bench.sim.algorithm_registry import ALGORITHMS

    # each registry's entries with their package; one that cannot load says why
    registries: tuple[tuple[str, Registry[Any], int], ...] = (
        ("Algorithms", ALGORITHMS, 14), ("Perception models", PERCEPTION_MODELS, 18),
        ("Signal generators", GENERATORS, 18))
    for n, (title, reg, width) in enumerate(registries):
        print(("\n" if n else "") + f"{title}:")
        for spec in reg.specs():
            try:
                doc = (reg.get(spec.name).__doc__ or "").strip()
                text = doc.splitlines()[0] if doc else ""
            except CueingBenchError as exc:
                text = f"(cannot load: {exc})"
            print(f"  {spec.name:<{width}} [{spec.package}]  {text}")
    print("\nDatasets:")
    _print_datasets(builtin_datasets())
    print("\nPresets: " + ", ".join(PRESETS))
    return 0


def _print_datasets(infos: list[Any]) -> None:
    from cueing_bench.data.catalog import load_dataset

    print(f"  {'name':<34} {'kind':<10} {'duration':>9} {'rate':>9} {'peak':>11}  source")
    for info in infos:
        ds = load_dataset(info.name)
        peak = float(abs(ds.heave_demand_mps2).max())
        print(f"  {info.name:<34} {ds.kind:<10} {ds.duration_s:>7.1f} s "
              f"{ds.sample_rate_hz:>6.0f} Hz {peak:>6.2f} m/s2  {ds.source}")


def _cmd_datasets() -> int:
    from cueing_bench.data.catalog import builtin_datasets

    _print_datasets(builtin_datasets())
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from cueing_bench.runs.runner import RunConfig, parse_value, run

    cfg = RunConfig.from_toml(args.config) if args.config else RunConfig()
    if args.preset is not None:
        cfg.preset = args.preset
    if args.suite is not None:
        cfg.suite = args.suite
    for item in args.problem:
        key, value = _kv(item, "--problem")
        cfg.problem[key] = parse_value(value)
    if args.algorithms is not None:
        cfg.algorithms = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    if args.datasets is not None:
        cfg.datasets = [d.strip() for d in args.datasets.split(",") if d.strip()]
    cfg.dataset_files = list(cfg.dataset_files) + list(args.dataset_file)
    for item in args.param:
        key, value = _kv(item, "--param")
        # ALGO.KEY; ALGO may be a dotted module:Class (pkg.sub:Class.KEY)
        algo, dot, name = key.rpartition(".") if ":" in key else key.partition(".")
        if ":" in key and ":" not in algo:
            algo, dot, name = "", "", ""
        if not dot or not name:
            raise ConfigError(f"--param {item!r}: expected ALGO.KEY=VALUE")
        cfg.params.setdefault(algo, {})[name] = parse_value(value)
    if args.out is not None:
        if not args.out.strip():
            raise ConfigError("--out '': expected a directory path")
        cfg.out = Path(args.out)
    if args.jobs is not None:
        cfg.jobs = args.jobs
    elif not (args.config and "jobs" in read_toml(Path(args.config), ConfigError,
                                                  "run file")):
        cfg.jobs = max(1, min(os.cpu_count() or 1, 1000))  # one row per core
    if args.rerun:
        cfg.rerun = True
    if args.retry_failed:
        cfg.retry_failed = True
    if args.timeseries is not None:
        cfg.timeseries = args.timeseries
    if args.budget_s is not None:
        cfg.budget_s = args.budget_s
    if args.timing_repeats is not None:
        cfg.timing_repeats = args.timing_repeats
    for key in ("executor", "scheduler", "dask_workers"):
        if getattr(args, key) is not None:
            setattr(cfg, key, getattr(args, key))
    if args.no_report:
        cfg.report = False
    if args.figure_format is not None:
        cfg.figure_format = args.figure_format
    cfg.progress = not args.quiet
    cfg.verbose = bool(args.verbose)
    summary = run(cfg)
    print(f"{summary.n_rows} rows in {summary.out} ({summary.n_run} run, {summary.n_skipped} "
          f"unchanged and skipped, {summary.n_failed} not ok) in {summary.elapsed_s:.1f} s")
    return summary.exit_code


def _apply_run_options(cfg: Any, args: argparse.Namespace) -> None:
    """Command-line options shared by run, sweep and tune."""
    if getattr(args, "out", None) is not None:
        if not args.out.strip():
            raise ConfigError("--out '': expected a directory path")
        cfg.out = Path(args.out)
    if getattr(args, "jobs", None) is not None:
        cfg.jobs = args.jobs
    for key in ("executor", "scheduler", "dask_workers", "figure_format"):
        if getattr(args, key, None) is not None:
            setattr(cfg, key, getattr(args, key))
    cfg.check(where="command line")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from cueing_bench.runs.sweep import SweepSpec, run_sweep

    spec = SweepSpec.from_toml(args.spec)
    _apply_run_options(spec.run, args)
    summary = run_sweep(spec, rerun=args.rerun, progress=not args.quiet,
                        verbose=bool(args.verbose))
    print(f"{summary.n_points} points, {summary.n_rows} rows in {summary.out} "
          f"({summary.n_run} run, {summary.n_failed} not ok) in {summary.elapsed_s:.1f} s; "
          f"see {summary.out / 'sweep.md'}")
    return summary.exit_code


def _cmd_tune(args: argparse.Namespace) -> int:
    from cueing_bench.runs.tune import TuneSpec, checked_trials, run_tune

    spec = TuneSpec.from_toml(args.spec)
    _apply_run_options(spec.run, args)
    if args.trials is not None:
        spec.trials = checked_trials(args.trials, "--trials")
    summary = run_tune(spec, progress=not args.quiet, verbose=bool(args.verbose))
    for line in summary.warnings:
        print(f"warning: {line}", file=sys.stderr)
    for algo, s in summary.held_out.items():
        print(f"{algo}: held-out SGM cue_nrmse {s['default_test']:.4g} (default) -> "
              f"{s['tuned_test']:.4g} (tuned)")
    print(f"{summary.n_rows} rows in {summary.out} in {summary.elapsed_s:.1f} s; see "
          f"{summary.out / 'tune.md'} and {summary.out / 'tuned.toml'}")
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from cueing_bench.model.problem import CueingProblem
    from cueing_bench.runs.runner import parse_value
    from cueing_bench.sim.algorithm_registry import get_algorithm

    overrides = {}
    for item in args.problem:
        k, v = _kv(item, "--problem")
        overrides[k] = parse_value(v)
    params = {}
    for item in args.param:
        k, v = _kv(item, "--param")
        params[k.split(".", 1)[1] if k.startswith(args.algorithm + ".") else k] = parse_value(v)
    problem = CueingProblem.from_preset(args.preset, **overrides)
    algo = get_algorithm(args.algorithm)(problem, **params)
    design = algo.design()
    if not design:
        raise ConfigError(f"algorithm {args.algorithm!r} has no offline design to show")
    design = {"algorithm": args.algorithm, "preset": args.preset, **design}
    if args.json:
        print(json.dumps(design, indent=2))
    else:
        for key, value in design.items():
            print(f"{key}: {value}")
    return 0


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _cmd_report(args: argparse.Namespace) -> int:
    from cueing_bench.report.build import build_report

    formats = tuple(f.strip().lower() for f in args.figure_format.split(",") if f.strip())
    out = build_report(Path(args.dir), figure_formats=formats)
    print(f"report written to {out}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from cueing_bench.report.compare import compare_dirs, read_tolerances

    tolerances = read_tolerances(Path(args.tolerances)) if args.tolerances else None
    return compare_dirs(Path(args.baseline), Path(args.current), output=args.output,
                        tolerances=tolerances)


def _cmd_baseline(args: argparse.Namespace) -> int:
    from cueing_bench.report.compare import update_baseline

    prev = update_baseline(Path(args.source), Path(args.to), keep=args.keep)
    print(f"baseline updated in {args.to}"
          + (f" (previous baseline kept in {prev})" if prev else ""))
    return 0


def _os_error(exc: OSError) -> CueingBenchError:
    """A file-system error as the one-line error of a command (file and reason)."""
    from cueing_bench.errors import ResultsError

    where = exc.filename if exc.filename is not None else "output"
    return ResultsError(f"{where}: {exc.strerror or exc}")


def _cmd_history(args: argparse.Namespace) -> int:
    try:
        return _history(args)
    except OSError as exc:
        if exc.filename is None:  # standard output's: the entry point's one line
            raise
        raise _os_error(exc) from None


def _history(args: argparse.Namespace) -> int:
    from cueing_bench.results.history import read_history

    store = Path(args.store)
    if args.history_command == "add":
        from cueing_bench.report.leaderboard import current_leaderboard
        from cueing_bench.results.history import add_run, check_store

        check_store(store, writer=True)  # a bad store fails before the results are read
        directory = Path(args.dir)
        if not directory.is_dir():
            raise ConfigError(f"{directory}: not a results directory")
        entry = add_run(store, directory, current_leaderboard(directory),
                        release=args.release, auto_release=not args.no_release,
                        commit=args.commit)
        print(f"added {directory} to {store} as entry id {entry.id}: {entry.code_version}, "
              f"commit {entry.short_commit}, {entry.date_utc}, "
              + (f"release {entry.release}" if entry.release else "not a release"))
        return 0
    if args.history_command == "show":
        from cueing_bench.report.history_table import format_history

        sys.stdout.write(format_history(read_history(store), metric=args.metric,
                                        fmt=args.output))
        return 0
    from cueing_bench.report.history_plot import write_history_plot

    out = write_history_plot(read_history(store), Path(args.out), metric=args.metric)
    print(f"history plot written to {out}")
    return 0


def _cmd_site(args: argparse.Namespace) -> int:
    from cueing_bench.report.site import build_site

    try:
        index = build_site(Path(args.out),
                           store=None if args.store is None else Path(args.store),
                           results=None if args.results is None else Path(args.results))
    except OSError as exc:
        if exc.filename is None:  # standard output's: the entry point's one line
            raise
        raise _os_error(exc) from None
    print(f"site written to {index}")
    return 0


def _cmd_cite() -> int:
    from cueing_bench.report.citation import bibtex

    print(bibtex())
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``cuebench``; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    warnings.filterwarnings("default")
    try:
        if args.command == "list":
            return _cmd_list()
        if args.command == "datasets":
            return _cmd_datasets()
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "report":
            return _cmd_report(args)
        if args.command == "design":
            return _cmd_design(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "tune":
            return _cmd_tune(args)
        if args.command == "check":
            from cueing_bench.sim.check_child import check_in_child
            from cueing_bench.sim.checker import TIME_LIMIT_S

            limit = TIME_LIMIT_S if args.time_limit is None else args.time_limit
            if not limit > 0:
                raise ConfigError(f"--time-limit must be > 0 s, got {limit:g}")
            report = check_in_child(args.algorithm, limit)  # a plugin cannot end the check
            print(report.verbose() if getattr(args, "verbose", False) else report.summary())
            return 0 if report.ok else 1
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "baseline":
            return _cmd_baseline(args)
        if args.command == "history":
            return _cmd_history(args)
        if args.command == "site":
            return _cmd_site(args)
        if args.command == "cite":
            return _cmd_cite()
    except RunInterrupted as exc:
        print(f"cuebench {args.command}: {exc}", file=sys.stderr)
        return 130
    except CueingBenchError as exc:
        print(f"cuebench {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cuebench {args.command}: {INTERRUPTED_MESSAGE}", file=sys.stderr)
        return INTERRUPTED
    parser.print_help()
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
