"""The leaderboard history as a table (``cuebench history show``): one row per entry in
date order (its version, commit and release tag), one column per label, each value with
its 95 % bootstrap interval, as Markdown, CSV or JSON."""

from __future__ import annotations

import csv
import io
import json
from typing import Any

from cueing_bench.errors import ConfigError
from cueing_bench.report.escape import md_escape
from cueing_bench.results.history import History, HistoryEntry

__all__ = ["FORMATS", "METRICS", "format_history", "interval_text"]

#: Values a history can be shown in: the SGM of the headline or the normalised score.
METRICS = {"sgm": "SGM of cue_nrmse (lower is better)",
           "score": "score: SGM over the best of the entry (1.0 is the best)"}
#: Output formats of :func:`format_history`.
FORMATS = ("md", "csv", "json")
_Value = tuple[float | None, float | None, float | None]


def interval_text(value: _Value, digits: int = 4) -> str:
    """``x [lo, hi]`` (``x`` alone without an interval; ``-`` without a value)."""
    x, lo, hi = value
    if x is None:
        return "-"
    if lo is None or hi is None:
        return f"{x:.{digits}g}"
    return f"{x:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def _check(metric: str, fmt: str) -> None:
    if metric not in METRICS:
        raise ConfigError(f"--metric {metric!r}: allowed {', '.join(METRICS)}")
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: allowed {', '.join(FORMATS)}")


def _entry_info(e: HistoryEntry) -> dict[str, Any]:
    return {"index": e.index, "id": e.id, "date_utc": e.date_utc,
            "suite_version": e.suite_version, "code_version": e.code_version,
            "commit": e.commit, "dirty": e.dirty, "release": e.release,
            "results_hash": e.results_hash}


def format_history(history: History, *, metric: str = "sgm", fmt: str = "md") -> str:
    """The history of the headline value of every label, per problem configuration.

    Parameters
    ----------
    history : History
        The store's contents.
    metric : {"sgm", "score"}
        The SGM of ``cue_nrmse`` or the normalised score.
    fmt : {"md", "csv", "json"}
        Markdown (one table per configuration, cells ``x [lo, hi]``), CSV (one row per
        entry and configuration, columns ``LABEL``, ``LABEL_lo``, ``LABEL_hi``) or JSON.
    """
    _check(metric, fmt)
    series = history.series(metric)
    entries = history.entries
    if fmt == "json":
        return json.dumps({
            "store": str(history.path), "metric": metric, "meaning": METRICS[metric],
            "entries": [{**_entry_info(e), "packages": e.packages, "values": {
                config: {lb: {"value": v[e.index][0], "ci95": [v[e.index][1], v[e.index][2]]}
                         for lb, v in labels.items() if e.index in v}
                for config, labels in series.items()}} for e in entries]}, indent=2)
    if fmt == "csv":
        labels = sorted({lb for ls in series.values() for lb in ls})
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["index", "date_utc", "suite_version", "code_version", "commit", "dirty",
                    "release", "config", *[f"{lb}{s}" for lb in labels
                                           for s in ("", "_lo", "_hi")]])
        for e in entries:
            for config, ls in series.items():
                if not any(e.index in v for v in ls.values()):
                    continue
                cells = [("" if x is None else repr(x)) for lb in labels
                         for x in ls.get(lb, {}).get(e.index, (None, None, None))]
                w.writerow([e.index, e.date_utc, e.suite_version, e.code_version,
                            e.commit or "", "" if e.dirty is None else int(e.dirty),
                            e.release or "", config, *cells])
        return buf.getvalue()
    n = len(entries)
    parts = [f"History of {md_escape(history.path)}: {n} entr{'y' if n == 1 else 'ies'}; "
             f"{METRICS[metric]}, 95 % bootstrap intervals."]
    for config, ls in series.items():
        labels = sorted(ls)
        head = ["#", "date (UTC)", "version", "commit", "release",
                *[md_escape(lb) for lb in labels]]
        rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for e in entries:
            if not any(e.index in v for v in ls.values()):
                continue
            cells = [str(e.index), e.date_utc.replace("T", " ").removesuffix("Z"),
                     md_escape(e.code_version), md_escape(e.short_commit),
                     md_escape(e.release or ""),
                     *[interval_text(ls[lb].get(e.index, (None, None, None)))
                       for lb in labels]]
            rows.append("| " + " | ".join(cells) + " |")
        parts.append(f"**{md_escape(config)}**\n\n" + "\n".join(rows))
    return "\n\n".join(parts) + "\n"
