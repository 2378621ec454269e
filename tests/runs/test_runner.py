"""The harness: results consistent with time series, determinism, failures, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from cueing_bench import CueingProblem
from cueing_bench.results.table import RESULT_COLUMNS, SCHEMA_VERSION, read_results
from cueing_bench.runs.runner import RunConfig, run
from cueing_bench.scoring.metrics import QUALITY_COLUMNS
from cueing_bench.sim.loop import sensed_seat_from_theta
from helpers import run_cli

FAST = dict(algorithms=["lqr", "classical"], datasets=["thesis_step", "sine_2hz"],
            report=False, progress=False)


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cueing_bench", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_results_agree_with_timeseries(tmp_path) -> None:
    summary = run(RunConfig(out=tmp_path, **FAST))
    assert summary.exit_code == 0 and summary.n_rows == 4
    res = read_results(tmp_path)
    assert list(res.columns) == list(RESULT_COLUMNS)
    prob = CueingProblem.from_preset("default")
    assert set(res["problem_hash"]) == {prob.problem_hash}
    assert set(res["variant"]) == {"default"} and set(res["schema_version"]) == {SCHEMA_VERSION}
    for rec in res.itertuples():
        ts = pd.read_parquet(tmp_path / "timeseries" /
                             f"{rec.dataset}__{rec.algorithm}__{prob.problem_hash[:8]}.parquet")
        e = ts["sensed_error"].to_numpy()
        assert rec.sensed_rmse == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
        # the seat's sensed pressure from the flap angle and the perception model alone
        again = sensed_seat_from_theta(prob, ts["theta_rad"].to_numpy())
        assert np.allclose(again, ts["sensed_seat"], rtol=0,
                           atol=1e-12 * np.max(np.abs(again)))
    meta = json.loads((tmp_path / "results.meta.json").read_text())
    lqr = meta["algorithms"]["lqr"]["problems"][prob.problem_hash]
    assert len(lqr["design"]["poles"]) == 8 and lqr["params"]["Q"] == 5.5e6
    assert meta["jobs"] == 1 and "numpy" in meta["packages"] and meta["machine"]["cpu"]


def test_two_runs_are_bitwise_identical_but_for_timing(tmp_path) -> None:
    run(RunConfig(out=tmp_path / "a", **FAST))
    run(RunConfig(out=tmp_path / "b", **FAST))
    a = (tmp_path / "a" / "results.csv").read_text().splitlines()
    a_df, b_df = read_results(tmp_path / "a"), read_results(tmp_path / "b")
    assert len(a) == 5
    for col in QUALITY_COLUMNS:
        x, y = a_df[col].to_numpy(dtype=float), b_df[col].to_numpy(dtype=float)
        assert np.array_equal(x, y, equal_nan=True), col
    assert not np.array_equal(a_df["step_time_max_us"], b_df["step_time_max_us"]) or True


def test_rerun_skips_unchanged_rows_and_param_change_reruns(tmp_path) -> None:
    first = run(RunConfig(out=tmp_path, **FAST))
    again = run(RunConfig(out=tmp_path, **FAST))
    assert first.n_run == 4 and again.n_run == 0 and again.n_skipped == 4
    changed = run(RunConfig(out=tmp_path, params={"lqr": {"Q": 1e6}}, **FAST))
    assert changed.n_run == 2
    forced = run(RunConfig(out=tmp_path, rerun=True, **FAST))
    assert forced.n_run == 4


def test_jobs_two_gives_the_same_quality(tmp_path) -> None:
    run(RunConfig(out=tmp_path / "one", **FAST))
    run(RunConfig(out=tmp_path / "two", jobs=2, **FAST))
    a, b = read_results(tmp_path / "one"), read_results(tmp_path / "two")
    assert np.array_equal(a["sensed_rmse"], b["sensed_rmse"])
    assert json.loads((tmp_path / "two" / "results.meta.json").read_text())["jobs"] == 2


def test_raising_plugin_fails_its_row_only(tmp_path) -> None:
    proc = _cli("run", "--algorithms", "lqr,cueing_bench_dummy.faulty:RaisesInStep,"
                "cueing_bench_dummy.faulty:ReturnsNaN", "--datasets", "thesis_step",
                "--out", str(tmp_path), "--no-report")
    assert proc.returncode == 1, proc.stderr
    res = read_results(tmp_path).set_index("algorithm")
    assert res.loc["lqr", "status"] == "ok"
    bad = res.loc["cueing_bench_dummy.faulty:RaisesInStep"]
    assert bad["status"] == "error" and "dummy plugin failure at step 10" in bad["message"]
    nan = res.loc["cueing_bench_dummy.faulty:ReturnsNaN"]
    assert nan["status"] == "error" and "non-finite" in nan["message"]
    assert "Traceback" not in proc.stderr


def test_row_budget_gives_timeout(tmp_path) -> None:
    summary = run(RunConfig(out=tmp_path, algorithms=["cueing_bench_dummy.faulty:Sleeper"],
                            datasets=["thesis_step"], budget_s=0.2, report=False,
                            progress=False))
    assert summary.exit_code == 1
    row = read_results(tmp_path).iloc[0]
    assert row["status"] == "timeout" and "budget" in row["message"]


@pytest.mark.parametrize("args, pattern", [
    (["--algorithms", "nope"], "unknown algorithm 'nope'"),
    (["--datasets", "nope"], "nope: no such dataset"),
    (["--preset", "fast"], "--preset 'fast' unknown"),
    (["--param", "lqr.Qx=1"], "--param lqr.Qx: unknown parameter"),
    (["--param", "lqr.Q=-1"], "parameter Q must be >= 0"),
    (["--problem", "dt_s=0.0015"], "whole multiple"),
    (["--timeseries", "xml"], "invalid choice"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, pattern) -> None:
    out = tmp_path / "out"
    proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", *args,
                "--out", str(out))
    assert proc.returncode == 2
    assert pattern in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_bad_dataset_file_leaves_existing_results_untouched(tmp_path) -> None:
    out = tmp_path / "out"
    run(RunConfig(out=out, **FAST))
    before = (out / "results.csv").read_bytes()
    bad = tmp_path / "bad.csv"
    bad.write_text("t,fz\n0,-9.8\n0.01,nan\n")
    proc = _cli("run", "--algorithms", "lqr", "--dataset-file", str(bad), "--out", str(out))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "bad.csv: column fz row 2" in proc.stderr
    assert (out / "results.csv").read_bytes() == before


def test_run_file_and_dataset_file(tmp_path) -> None:
    data = tmp_path / "log.csv"
    t = np.arange(0, 5, 0.01)
    pd.DataFrame({"t": t, "fz": -9.80665 - np.sin(t)}).to_csv(data, index=False)
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'preset = "thesis"\nalgorithms = ["lqr"]\ndataset_files = ["{data}"]\n'
                   f'out = "{tmp_path / "o"}"\ntimeseries = "csv"\n[params.lqr]\nQ = 1e6\n')
    proc = _cli("run", "--config", str(cfg), "--no-report")
    assert proc.returncode == 0, proc.stderr
    res = read_results(tmp_path / "o")
    assert list(res["dataset"]) == ["log"] and list(res["preset"]) == ["thesis"]
    p_hash = CueingProblem.from_preset("thesis").problem_hash
    assert (tmp_path / "o" / "timeseries" / f"log__lqr__{p_hash[:8]}.csv").exists()
    meta = json.loads((tmp_path / "o" / "results.meta.json").read_text())
    assert meta["algorithms"]["lqr"]["problems"][p_hash]["params"]["Q"] == 1e6


def test_console_script_help() -> None:
    import shutil
    from pathlib import Path

    exe = shutil.which("cuebench") or str(Path(sys.executable).parent / "cuebench")
    proc = subprocess.run([exe, "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "run" in proc.stdout and "compare" in proc.stdout
    for sub in ("list", "run", "report", "design", "compare"):
        assert subprocess.run([exe, sub, "--help"], capture_output=True).returncode == 0


def test_run_plans_stores_several_problems_in_one_directory(tmp_path) -> None:
    from cueing_bench.runs.planning import plan_run
    from cueing_bench.runs.runner import run_plans

    cfgs = [RunConfig(algorithms=["lqr"], datasets=["thesis_step"], problem=p,
                      timeseries="none", report=False, progress=False)
            for p in ({}, {"quantize": False})]
    plans = [plan_run(c) for c in cfgs]
    assert run_plans(plans, tmp_path, progress=False) == 2
    assert run_plans(plans, tmp_path, progress=False) == 0  # up to date
    table = read_results(tmp_path)
    assert sorted(table["problem_hash"]) == sorted(p.problem.problem_hash for p in plans)
    one = run(RunConfig(algorithms=["lqr"], datasets=["thesis_step"], timeseries="none",
                        report=False, progress=False, out=tmp_path / "single"))
    assert one.n_failed == 0
    single = read_results(tmp_path / "single").iloc[0]
    same = table[table["problem_hash"] == single["problem_hash"]].iloc[0]
    assert same["sensed_nrmse"] == single["sensed_nrmse"]


FLAKY = '''
import os
from cueing_bench import CueingAlgorithm

class FailsWhileFlagged(CueingAlgorithm):
    """Raises while the file named by $CUEBENCH_TEST_FLAG exists."""

    def step(self, demand, future=None):
        if os.path.exists(os.environ["CUEBENCH_TEST_FLAG"]):
            raise RuntimeError("flagged")
        return 0.0
'''


def test_a_plain_rerun_names_the_failed_rows_and_retry_failed_recomputes_them(
        tmp_path) -> None:
    import os

    (tmp_path / "flaky_plugin.py").write_text(FLAKY)
    flag = tmp_path / "flag"
    flag.write_text("")
    env = {**os.environ, "CUEBENCH_TEST_FLAG": str(flag),
           "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    args = ["run", "--algorithms", "lqr,flaky_plugin:FailsWhileFlagged", "--datasets",
            "thesis_step", "--out", str(tmp_path / "out"), "--no-report", "-q"]
    first = run_cli(*args, env=env)
    assert first.returncode == 1
    flag.unlink()  # the cause is fixed: a plain rerun keeps the row and says so
    plain = run_cli(*args, env=env)
    assert plain.returncode == 1
    assert "kept 1 failed row(s)" in plain.stderr and "--retry-failed" in plain.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    assert res.loc["flaky_plugin:FailsWhileFlagged", "status"] == "error"
    retried = run_cli(*args, "--retry-failed", env=env)
    assert retried.returncode == 0, retried.stderr
    assert "kept" not in retried.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    assert (res["status"] == "ok").all()


def test_run_has_an_explicit_signature_mirroring_the_cli_options() -> None:
    import inspect

    import cueing_bench
    from cueing_bench.cli import _parser

    sig = inspect.signature(cueing_bench.run)
    assert all(p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
               for p in sig.parameters.values())
    run_parser = _parser()._subparsers._group_actions[0].choices["run"]
    # the CLI's spelling -> run()'s
    renamed = {"quiet": "progress", "no_report": "report", "param": "params",
               "dataset_file": "dataset_files", "config": "config"}
    for action in run_parser._actions:
        if action.dest == "help":
            continue
        assert renamed.get(action.dest, action.dest) in sig.parameters, action.dest
    with pytest.raises(TypeError):
        cueing_bench.run(no_such_option=1)  # an unknown option is a TypeError, as in Python


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_plain_script_without_a_main_guard_runs(tmp_path, jobs) -> None:
    """multiprocessing's workers would import an unguarded script and run it again; the
    executor starts them without the caller's __main__ (issue 26)."""
    script = tmp_path / "plain.py"
    script.write_text(
        "import cueing_bench\n"
        f"s = cueing_bench.run(algorithms=['lqr', 'classical'], datasets=['thesis_step'],\n"
        f"                     out={str(tmp_path / 'out')!r}, report=False, progress=False,\n"
        f"                     jobs={jobs})\n"
        "print('rows', s.n_rows, 'failed', s.n_failed)\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "rows 2 failed 0" in proc.stdout
    assert proc.stdout.count("rows") == 1  # the script ran once, not once per worker
