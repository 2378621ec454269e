"""The results table (one long table, stable columns) and its provenance sidecar.

``results.csv`` holds one row per (dataset, algorithm, preset); ``results.meta.json`` the
provenance and each algorithm's design. Every write is atomic (temporary file in the same
directory, then ``os.replace``), so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmark.errors import ResultsError
from benchmark.metrics import QUALITY_COLUMNS, TIMING_COLUMNS

__all__ = [
    "ID_COLUMNS",
    "RESULT_COLUMNS",
    "ResultsTable",
    "atomic_write",
    "read_meta",
    "read_results",
    "timeseries_file",
    "write_json",
]

#: Columns identifying a row and its provenance.
ID_COLUMNS: tuple[str, ...] = ("dataset", "algorithm", "preset", "params_hash", "status",
                               "message", "code_version", "dataset_hash")
#: Every column of ``results.csv``, in order.
RESULT_COLUMNS: tuple[str, ...] = ID_COLUMNS + QUALITY_COLUMNS + TIMING_COLUMNS
KEY = ("dataset", "algorithm", "preset")


def timeseries_file(directory: Path, dataset: str, algorithm: str, ext: str) -> Path:
    """``<directory>/timeseries/<dataset>__<algorithm>.<ext>`` (SPEC section 8)."""
    return Path(directory) / "timeseries" / f"{dataset}__{algorithm}.{ext}"


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Write ``path`` through ``write(tmp_path)`` and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, complex):
        return [value.real, value.imag]
    return repr(value)


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(path: Path, data: Any) -> None:
    """Atomically write ``data`` as indented JSON (NaN/inf become null)."""
    text = json.dumps(_clean(data), indent=2, default=_json_default, sort_keys=False)
    def write(p: Path) -> None:
        p.write_text(text + "\n")

    atomic_write(path, write)


def read_results(path: Path) -> pd.DataFrame:
    """Read a ``results.csv`` (or the directory holding it), checking its columns."""
    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.exists():
        raise ResultsError(f"{p}: no results file")
    try:
        frame = pd.read_csv(p, dtype={"message": str, "params_hash": str, "dataset_hash": str},
                            keep_default_na=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ResultsError(f"{p}: unreadable results table ({exc})") from None
    missing = [c for c in RESULT_COLUMNS if c not in frame.columns]
    if missing:
        raise ResultsError(f"{p}: missing column(s) {', '.join(missing)}")
    frame["message"] = frame["message"].fillna("")
    return frame


def read_meta(directory: Path) -> dict[str, Any]:
    """Read ``results.meta.json`` of a results directory."""
    p = Path(directory) / "results.meta.json"
    if not p.exists():
        raise ResultsError(f"{p}: no metadata file")
    try:
        return dict(json.loads(p.read_text()))
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{p}: invalid JSON ({exc})") from None


class ResultsTable:
    """The long results table of one output directory, updated row by row."""

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / "results.csv"
        self.rows: dict[tuple[str, str, str], dict[str, Any]] = {}
        if self.path.exists():
            try:
                old = read_results(self.path)
            except ResultsError:
                old = None  # a corrupt table is rebuilt from scratch
            if old is not None:
                for raw in old.to_dict("records"):
                    rec = {str(k): (None if isinstance(v, float) and math.isnan(v) else v)
                           for k, v in raw.items()}
                    key = (str(rec["dataset"]), str(rec["algorithm"]), str(rec["preset"]))
                    self.rows[key] = rec

    def find(self, dataset: str, algorithm: str, preset: str) -> dict[str, Any] | None:
        """The stored row for a key, if any."""
        return self.rows.get((dataset, algorithm, preset))

    def put(self, row: dict[str, Any]) -> None:
        """Insert or replace a row (by dataset, algorithm, preset)."""
        self.rows[(row["dataset"], row["algorithm"], row["preset"])] = row

    def frame(self) -> pd.DataFrame:
        """The table as a DataFrame with :data:`RESULT_COLUMNS` (sorted by key)."""
        records = [self.rows[k] for k in sorted(self.rows)]
        frame = pd.DataFrame.from_records(records, columns=list(RESULT_COLUMNS))
        return frame

    def save(self) -> None:
        """Atomically write ``results.csv``."""
        frame = self.frame()
        atomic_write(self.path, lambda p: frame.to_csv(p, index=False, float_format="%.17g"))
