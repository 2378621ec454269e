"""compare says why a row changed and lists only the tolerances it applied (issue 26)."""

from __future__ import annotations

import io
import math

import pandas as pd
from cueing_bench.report.compare import compare_dirs, compare_rows
from cueing_bench.results.table import RESULT_COLUMNS, SCHEMA_VERSION


def _row(**kw) -> dict:
    row = dict.fromkeys(RESULT_COLUMNS, math.nan)
    row.update(schema_version=SCHEMA_VERSION, dataset="thesis_step", algorithm="lqr",
               variant="default", preset="default", problem_hash="p", params_hash="a",
               status="ok", message="", code_version="0.2.0", code_hash="c",
               dataset_hash="d", not_applicable="", cue_nrmse=0.1, sensed_nrmse=0.1)
    row.update(kw)
    return row


def test_each_change_names_its_cause() -> None:
    base = pd.DataFrame([_row()])
    changes, regression = compare_rows(base, pd.DataFrame([_row(params_hash="b",
                                                                cue_nrmse=0.2)]))
    assert regression and {c["cause"] for c in changes} == {"parameters changed"}
    changes, _ = compare_rows(base, pd.DataFrame([_row(cue_nrmse=0.2)]))
    assert {c["cause"] for c in changes} == {"inputs unchanged"}
    changes, _ = compare_rows(base, pd.DataFrame([_row(code_hash="x", dataset_hash="y",
                                                       cue_nrmse=0.2)]))
    assert {c["cause"] for c in changes} == {"dataset changed, code changed"}


def test_only_the_metrics_with_values_are_listed(tmp_path) -> None:
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        pd.DataFrame([_row()]).to_csv(tmp_path / name / "results.csv", index=False)
    out = io.StringIO()
    assert compare_dirs(tmp_path / "a", tmp_path / "b", stream=out) == 0
    text = out.getvalue()
    assert "cue_nrmse lower" in text and "sensed_nrmse lower" in text
    assert "sustained_force_nrmse_surge" not in text  # empty in both tables
    assert "more gated metrics are empty in both tables" in text
