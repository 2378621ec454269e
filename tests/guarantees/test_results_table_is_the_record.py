"""README promise: the results table is the record (schema version, migration, refusal
of an unreadable or tampered table, the gate reads the table)."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pandas as pd
import pytest
from cueing_bench import CueingProblem
from cueing_bench.results.table import SCHEMA_VERSION, read_results
from cueing_bench.runs.runner import RunConfig, run
from helpers import FAST, PLUGIN, assert_one_line_error, run_cli


def test_compare_sees_a_regression_after_a_no_report_run(tmp_path) -> None:
    base = tmp_path / "base"
    cur = tmp_path / "cur"
    assert run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                str(base), "--timeseries", "none").returncode == 0
    shutil.copytree(base, cur)  # the current dir still holds the good leaderboard.json
    proc = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out", str(cur),
                "--param", "lqr.Q=1e3", "--no-report", "--timeseries", "none")
    assert proc.returncode == 0, proc.stderr
    gate = run_cli("compare", str(base), str(cur))
    assert gate.returncode == 1, gate.stdout
    assert "REGRESSION" in gate.stdout and "sensed_nrmse" in gate.stdout


def test_an_unreadable_table_is_refused_not_replaced(tmp_path) -> None:
    out = tmp_path / "out"
    run(RunConfig(out=out, **FAST))
    frame = pd.read_csv(out / "results.csv").drop(columns=["sensed_rmse"])
    frame.to_csv(out / "results.csv", index=False)
    before = (out / "results.csv").read_bytes()
    proc = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out", str(out),
                "--no-report")
    assert_one_line_error(proc, "results.csv")
    assert "sensed_rmse" in proc.stderr
    assert (out / "results.csv").read_bytes() == before


def test_a_version_1_table_is_migrated_without_losing_rows(tmp_path) -> None:
    v1 = ("dataset,algorithm,preset,params_hash,status,message,code_version,dataset_hash,"
          "sensed_rmse,sensed_nrmse\n"
          "thesis_step,lqr,default,aa,ok,,0.1.0,bb,0.1,0.05\n"
          "sine_2hz,lqr,thesis,cc,error,boom,0.1.0,dd,,\n")
    (tmp_path / "results.csv").write_text(v1)
    res = read_results(tmp_path)
    assert len(res) == 2 and set(res["schema_version"]) == {SCHEMA_VERSION}
    assert set(res["variant"]) == {"default"}
    assert res.set_index("dataset").loc["thesis_step", "problem_hash"] == \
        CueingProblem.from_preset("default").problem_hash
    # a run into the directory keeps the old rows and recomputes the one it selects
    run(RunConfig(out=tmp_path, algorithms=["lqr"], datasets=["thesis_step"], report=False,
                  progress=False))
    res = read_results(tmp_path)
    assert len(res) == 2
    row = res.set_index("dataset").loc["thesis_step"]
    assert row["code_hash"] and row["sensed_nrmse"] != 0.05


def test_a_version_2_table_gains_the_later_metrics_and_keeps_its_rows(tmp_path) -> None:
    from cueing_bench.results.table import ADDED_COLUMNS

    run(RunConfig(out=tmp_path, **FAST))
    frame = pd.read_csv(tmp_path / "results.csv").drop(columns=list(ADDED_COLUMNS[3]))
    frame["schema_version"] = 2
    frame.to_csv(tmp_path / "results.csv", index=False)
    res = read_results(tmp_path)
    assert len(res) == 4 and set(res["schema_version"]) == {SCHEMA_VERSION}
    assert res["sustained_force_nrmse"].isna().all() and res["sensed_rmse"].notna().all()


@pytest.mark.parametrize("edit, pattern", [
    (lambda f: pd.concat([f, f.iloc[[0]]]), "repeats the key"),
    (lambda f: f.assign(status="great"), "status 'great'"),
    (lambda f: f.assign(sensed_nrmse="abc"), "not a number"),
])
def test_a_tampered_results_directory_is_refused(tmp_path, edit, pattern) -> None:
    run(RunConfig(out=tmp_path / "good", **FAST))
    bad = tmp_path / "bad"
    shutil.copytree(tmp_path / "good", bad)
    edit(pd.read_csv(bad / "results.csv")).to_csv(bad / "results.csv", index=False)
    assert_one_line_error(run_cli("compare", str(tmp_path / "good"), str(bad)), pattern)
    assert_one_line_error(run_cli("report", str(bad)), pattern)


def test_file_names_from_names_stay_inside_the_out_directory(tmp_path) -> None:
    (tmp_path / "odd_mod.py").write_text(PLUGIN.format(what="odd", gain="0.01"))
    out = tmp_path / "out"
    proc = run_cli("run", "--algorithms", "odd_mod:Gain", "--datasets", "thesis_step", "--out",
                str(out), "--no-report", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    files = list((out / "timeseries").iterdir())
    assert len(files) == 1 and ":" not in files[0].name
    assert files[0].resolve().parent == (out / "timeseries").resolve()


def test_output_files_follow_the_umask(tmp_path) -> None:
    for mask, mode in ((0o022, 0o644), (0o077, 0o600)):
        out = tmp_path / f"u{mask:o}"
        code = (f"import os; os.umask({mask}); from cueing_bench.runs.runner import run; "
                f"run(algorithms=['lqr'], datasets=['thesis_step'], out={str(out)!r}, "
                "report=False, progress=False)")
        subprocess.run([sys.executable, "-c", code], check=True)
        for name in ("results.csv", "results.meta.json"):
            assert (out / name).stat().st_mode & 0o777 == mode, (name, oct(mask))


def test_a_version_4_table_gains_the_headline_and_its_reasons(tmp_path) -> None:
    from cueing_bench.results.table import ADDED_COLUMNS

    run(RunConfig(out=tmp_path, **FAST))
    frame = pd.read_csv(tmp_path / "results.csv").drop(columns=list(ADDED_COLUMNS[5]))
    frame["schema_version"] = 4
    frame.to_csv(tmp_path / "results.csv", index=False)
    res = read_results(tmp_path)
    assert len(res) == 4 and set(res["schema_version"]) == {SCHEMA_VERSION}
    assert res["cue_nrmse"].isna().all() and (res["not_applicable"] == "").all()
    assert res["sensed_nrmse"].notna().all()
    # a rerun fills the new columns
    run(RunConfig(out=tmp_path, **FAST, rerun=True))
    res = read_results(tmp_path)
    assert res["cue_nrmse"].notna().all()
    assert res["not_applicable"].str.contains("four-flap columns").all()
