"""Generate the metric documentation from the :data:`~cueing_bench.scoring.metrics.METRICS` records.

``python -m cueing_bench.report.docgen`` rewrites the README's metrics table (between the
``<!-- metrics:start -->`` and ``<!-- metrics:end -->`` markers) and ``docs/metrics.md``
of a source checkout; ``python -m cueing_bench.report.docgen --check`` exits 1 when either is out of
date (a test runs it), so the records stay the one place a metric is defined.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cueing_bench.results.provenance import source_root
from cueing_bench.scoring.metrics import METRICS, metrics_markdown_table

__all__ = ["README_END", "README_START", "main", "metrics_page", "readme_with_table"]

README_START = ("<!-- metrics:start (generated from benchmark/scoring/metrics.py by "
                "python -m cueing_bench.report.docgen; edit the records there) -->")
README_END = "<!-- metrics:end -->"


def readme_with_table(readme: str) -> str:
    """The README text with its generated metrics table replaced.

    Raises
    ------
    ValueError
        The README has no (or unbalanced) markers.
    """
    start, end = readme.find(README_START), readme.find(README_END)
    if start < 0 or end < start:
        raise ValueError("README.md has no metrics:start/metrics:end markers")
    head = readme[:start + len(README_START)]
    return head + "\n" + metrics_markdown_table() + readme[end:]


def metrics_page() -> str:
    """``docs/metrics.md``: every metric with its unit, direction, gate and scope."""
    lines = [
        "# Metrics",
        "",
        "<!-- generated from benchmark/scoring/metrics.py by python -m "
        "cueing_bench.report.docgen: do not edit -->",
        "",
        "Every column of `results.csv` that measures something is one `Metric` record in",
        "`benchmark/scoring/metrics.py`: the function that computes it, its unit, which direction "
        "is",
        "better, its default gate tolerance in `cuebench compare`, one line of "
        "documentation",
        "and the datasets it applies to. This page, the README table, the report's",
        "definitions and the gate are all generated from those records.",
        "",
        "Signals: `y_a`, `y_s` are the sensed pressure of the vehicle and the seat force "
        "(the",
        "perception model's output), `e = y_s - y_a`, all on the `sim_dt_s` grid and "
        "computed",
        "exactly between samples. `LP` is a zero-phase 2nd-order Butterworth low-pass at "
        "0.5 Hz",
        "(`scipy.signal.sosfiltfilt`, odd padding); forces are taken relative to their "
        "value",
        "at t = 0. A gated metric is a regression when it is worse than the baseline by "
        "more",
        "than `max(rel * |baseline|, abs)`; override the tolerances with",
        "`cuebench compare --tolerances FILE` (see [the CI gate](ci.md)).",
        "",
        metrics_markdown_table().rstrip("\n"),
        "",
        "## Adding a metric",
        "",
        "1. Write the function in `benchmark/scoring/functions.py` (a pure function of "
        "arrays, with a",
        "   numpydoc docstring giving its formula and unit) and an analytic test in",
        "   `tests/scoring/`.",
        "2. Add a `Metric(...)` record to `METRICS` in `benchmark/scoring/metrics.py`: name, "
        "unit, better direction, doc line,",
        "   `compute` (a function of `RunSignals`), gate tolerance (or none), datasets.",
        "3. Run `python -m cueing_bench.report.docgen` to regenerate this page and the README "
        "table.",
        "",
        "The results column, the report's definition and table, the LaTeX table and the",
        "gate follow from the record.",
        "",
        "## Definitions",
        "",
    ]
    for m in METRICS:
        gate = m.describe_gate() if m.kind == "quality" else "timing: shown, never gated"
        source = ("the harness, during the loop" if m.compute is None
                  else "cueing_bench.scoring.metrics")
        lines += [f"### `{m.name}`", "",
                  f"{m.doc}.", "",
                  f"- unit: {m.unit}",
                  f"- better: {m.better}",
                  f"- gate (default): {gate}",
                  f"- datasets: {'step datasets only' if m.applies_to == 'step' else 'all'}",
                  f"- computed by: {source}",
                  ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def _root() -> Path:
    root = source_root()
    if root is None or not (root / "README.md").is_file() or not (root / "docs").is_dir():
        raise SystemExit("cueing_bench.report.docgen: run it from a source checkout of "
                         "cueing-bench (README.md and docs/ not found)")
    return root


def main(argv: list[str] | None = None) -> int:
    """Regenerate (or ``--check``) the README metrics table and ``docs/metrics.md``."""
    ap = argparse.ArgumentParser(prog="python -m cueing_bench.report.docgen",
                                 description=__doc__)
    ap.add_argument("--check", action="store_true",
                    help="exit 1 when a generated file is out of date; write nothing")
    args = ap.parse_args(argv)
    root = _root()
    targets = {root / "README.md": readme_with_table((root / "README.md").read_text(
        encoding="utf-8")), root / "docs" / "metrics.md": metrics_page()}
    stale = [p for p, text in targets.items()
             if not p.exists() or p.read_text(encoding="utf-8") != text]
    if args.check:
        for p in stale:
            print(f"{p}: out of date; run python -m cueing_bench.report.docgen", file=sys.stderr)
        return 1 if stale else 0
    for p in stale:
        p.write_text(targets[p], encoding="utf-8")
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
