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


def _meta(numpy: str = "2.4.6", harness: str = "h", lqr: str = "a1") -> dict:
    return {"suite_version": "0.2.0", "code_version": "0.2.0+abc",
            "packages": {"numpy": numpy, "scipy": "1.17.1", "proxsuite": None},
            "machine": {"python": "3.12.1"},
            "code": {"harness_hash": harness, "algorithms": {"lqr": lqr}}}


def test_a_changed_code_hash_is_split_into_its_causes() -> None:
    """The code hash covers algorithm code, harness code and library versions; with the
    runs' metadata compare names which of them changed."""
    base = pd.DataFrame([_row()])
    cur = pd.DataFrame([_row(code_hash="x", cue_nrmse=0.2)])
    cases = {("2.4.6", "h", "a1"): "code changed",  # the metadata cannot tell: the word stays
             ("2.5.0", "h", "a1"): "library or Python versions changed",
             ("2.4.6", "h2", "a1"): "harness code changed",
             ("2.4.6", "h", "a2"): "algorithm code changed",
             ("2.5.0", "h2", "a2"): ("algorithm code changed, harness code changed, "
                                     "library or Python versions changed")}
    for (numpy, harness, lqr), cause in cases.items():
        changes, _ = compare_rows(base, cur, metas=(_meta(), _meta(numpy, harness, lqr)))
        assert {c["cause"] for c in changes} == {cause}, (numpy, harness, lqr)


def test_compare_says_when_the_versions_differ(tmp_path) -> None:
    import json

    for name, numpy in (("a", "2.4.6"), ("b", "2.5.0")):
        (tmp_path / name).mkdir()
        pd.DataFrame([_row()]).to_csv(tmp_path / name / "results.csv", index=False)
        (tmp_path / name / "results.meta.json").write_text(json.dumps(_meta(numpy)))
    out = io.StringIO()
    compare_dirs(tmp_path / "a", tmp_path / "b", stream=out)
    assert "**Versions differ**" in out.getvalue()
    assert "numpy 2.4.6 → 2.5.0" in out.getvalue()
    assert "scipy" not in out.getvalue().split("**Versions differ**")[1].split("\n")[0]
    out = io.StringIO()
    compare_dirs(tmp_path / "a", tmp_path / "b", output="json", stream=out)
    doc = json.loads(out.getvalue())
    assert doc["versions"]["changed"] == ["numpy 2.4.6 → 2.5.0"]
    assert doc["versions"]["baseline"]["cueing-bench"] == "0.2.0"
    assert "proxsuite" not in doc["versions"]["baseline"]  # not installed: left out
    assert set(doc["tolerances"]) == {"cue_nrmse", "sensed_nrmse"}  # the metrics present
    out = io.StringIO()
    compare_dirs(tmp_path / "a", tmp_path / "a", stream=out)
    assert "Versions differ" not in out.getvalue()


def test_the_baseline_constraints_pin_the_runs_libraries() -> None:
    from cueing_bench.report.compare import constraints_text

    text = constraints_text(_meta("2.4.6"))
    pins = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    assert pins == ["numpy==2.4.6", "scipy==1.17.1"]
    assert "cueing-bench 0.2.0" in text and "Python 3.12.1" in text
