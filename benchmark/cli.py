"""Command line: ``cuebench`` (also ``python -m benchmark``), SPEC section 9.

Exit codes: 0 every row ok; 1 the run finished but some rows failed (or ``compare``
found a regression); 2 bad input or configuration, reported as one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

from benchmark.errors import ConfigError, CueingBenchError

__all__ = ["main"]


def _kv(text: str, option: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"{option} {text!r}: expected KEY=VALUE")
    return key.strip(), value.strip()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cuebench",
        description="Benchmark suite for G-seat force cueing algorithms.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    sub.add_parser("list", help="algorithms (with their package), datasets and presets")
    sub.add_parser("datasets", help="built-in datasets: duration, rate, source, peak demand")

    r = sub.add_parser("run", help="run algorithms x datasets and write a results directory")
    r.add_argument("--preset", default=None, help="thesis | default | realtime (default: default)")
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
                   help="parallel processes (default 1; timings comparable only at 1)")
    r.add_argument("--rerun", action="store_true", help="recompute unchanged rows")
    r.add_argument("--timeseries", default=None, choices=["parquet", "csv", "none"],
                   help="time-series format (default parquet)")
    r.add_argument("--budget-s", type=float, default=None, metavar="S",
                   help="wall-time budget per row in seconds (default 600)")
    r.add_argument("--no-report", action="store_true", help="skip figures and reports")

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

    sub.add_parser("cite", help="print the BibTeX entry to cite cueing-bench")
    return p


def _cmd_list() -> int:
    from benchmark.datasets import builtin_datasets
    from benchmark.problem import PRESETS
    from benchmark.registry import available_algorithms, get_algorithm

    print("Algorithms:")
    for spec in available_algorithms():
        try:
            cls = get_algorithm(spec.name)
            doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
            print(f"  {spec.name:<14} [{spec.package}]  {doc}")
        except CueingBenchError as exc:
            print(f"  {spec.name:<14} [{spec.package}]  (cannot load: {exc})")
    print("\nDatasets:")
    _print_datasets(builtin_datasets())
    print("\nPresets: " + ", ".join(PRESETS))
    return 0


def _print_datasets(infos: list[Any]) -> None:
    from benchmark.datasets import load_dataset

    print(f"  {'name':<34} {'kind':<10} {'duration':>9} {'rate':>9} {'peak':>11}  source")
    for info in infos:
        ds = load_dataset(info.name)
        peak = float(abs(ds.heave_demand_mps2).max())
        print(f"  {info.name:<34} {ds.kind:<10} {ds.duration_s:>7.1f} s "
              f"{ds.sample_rate_hz:>6.0f} Hz {peak:>6.2f} m/s2  {ds.source}")


def _cmd_datasets() -> int:
    from benchmark.datasets import builtin_datasets

    _print_datasets(builtin_datasets())
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from benchmark.runner import RunConfig, parse_value, run

    cfg = RunConfig.from_toml(args.config) if args.config else RunConfig()
    if args.preset is not None:
        cfg.preset = args.preset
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
        algo, dot, name = key.partition(".")
        if not dot or not name:
            raise ConfigError(f"--param {item!r}: expected ALGO.KEY=VALUE")
        cfg.params.setdefault(algo, {})[name] = parse_value(value)
    if args.out is not None:
        cfg.out = Path(args.out)
    if args.jobs is not None:
        cfg.jobs = args.jobs
    if args.rerun:
        cfg.rerun = True
    if args.timeseries is not None:
        cfg.timeseries = args.timeseries
    if args.budget_s is not None:
        cfg.budget_s = args.budget_s
    if args.no_report:
        cfg.report = False
    summary = run(cfg)
    print(f"{summary.n_rows} rows in {summary.out} ({summary.n_run} run, {summary.n_skipped} "
          f"unchanged and skipped, {summary.n_failed} not ok) in {summary.elapsed_s:.1f} s")
    return summary.exit_code


def _cmd_design(args: argparse.Namespace) -> int:
    from benchmark.problem import CueingProblem
    from benchmark.registry import get_algorithm
    from benchmark.runner import parse_value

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


def _cmd_report(args: argparse.Namespace) -> int:
    from benchmark.report import build_report

    formats = tuple(f.strip().lower() for f in args.figure_format.split(",") if f.strip())
    out = build_report(Path(args.dir), figure_formats=formats)
    print(f"report written to {out}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from benchmark.compare import compare_dirs, read_tolerances

    tolerances = read_tolerances(Path(args.tolerances)) if args.tolerances else None
    return compare_dirs(Path(args.baseline), Path(args.current), output=args.output,
                        tolerances=tolerances)


def _cmd_baseline(args: argparse.Namespace) -> int:
    from benchmark.compare import update_baseline

    prev = update_baseline(Path(args.source), Path(args.to), keep=args.keep)
    print(f"baseline updated in {args.to}"
          + (f" (previous baseline kept in {prev})" if prev else ""))
    return 0


def _cmd_cite() -> int:
    from benchmark.citation import bibtex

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
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "baseline":
            return _cmd_baseline(args)
        if args.command == "cite":
            return _cmd_cite()
    except CueingBenchError as exc:
        print(f"cuebench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except KeyboardInterrupt:
        print(f"cuebench {args.command}: interrupted; finished rows are kept", file=sys.stderr)
        return 130
    parser.print_help()
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
