"""SPEC 12.6: the default run is suite v2 at preset flight; --suite v1 is the frozen 17
sets at default; a row carries the suite the run selected and the dataset's class."""

from __future__ import annotations

import pandas as pd
import pytest
from cueing_bench import ConfigError
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.planning import plan_run
from helpers import assert_only_line_error, run_cli


def test_the_default_run_is_v2_at_flight() -> None:
    plan = plan_run(RunConfig(algorithms=["none"]))
    v2 = {d.name: d.klass for d in builtin_datasets(suite="v2")}
    assert {t.dataset for t in plan.tasks} == set(v2)
    assert {t.preset for t in plan.tasks} == {"flight"}
    assert plan.problem.preload_rad == pytest.approx(4.0 * 3.141592653589793 / 180)
    assert all(t.suite == "v2" and t.dataset_class == v2[t.dataset] for t in plan.tasks)


def test_named_datasets_keep_the_default_preset_and_no_suite() -> None:
    plan = plan_run(RunConfig(algorithms=["none"], datasets=["thesis_step"]))
    assert [(t.preset, t.suite, t.dataset_class) for t in plan.tasks] == [
        ("default", "", "synthetic")]


def test_suite_v1_runs_the_17_sets_at_default(tmp_path) -> None:
    out = tmp_path / "v1"
    proc = run_cli("run", "--suite", "v1", "--algorithms", "none", "--no-report", "-q",
                   "--timeseries", "none", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    res = pd.read_csv(out / "results.csv")
    assert len(res) == 17
    assert set(res["preset"]) == {"default"} and set(res["suite"]) == {"v1"}
    assert set(res["dataset"]) == {d.name for d in builtin_datasets(suite="v1")}


def test_a_suite_and_named_datasets_are_refused(tmp_path) -> None:
    proc = run_cli("run", "--suite", "v1", "--datasets", "thesis_step", "--out",
                   str(tmp_path / "x"))
    assert_only_line_error(proc, "give a suite or datasets")
    with pytest.raises(ConfigError, match="suite must be one of v1, v2"):
        RunConfig(suite="v3").check()


def test_a_file_named_like_a_built_in_is_class_file(tmp_path) -> None:
    f = tmp_path / "v2_turn_c172x_s301.csv"
    f.write_text("t,fz\n0,-9.81\n0.01,-9.9\n0.02,-10.0\n")
    plan = plan_run(RunConfig(algorithms=["none"], dataset_files=[str(f)]))
    assert [(t.dataset, t.dataset_class, t.suite) for t in plan.tasks] == [
        ("v2_turn_c172x_s301", "file", "")]


def test_a_row_labelled_by_another_selection_is_recomputed() -> None:
    from cueing_bench.runs.store import is_current

    task = plan_run(RunConfig(algorithms=["none"])).tasks[0]
    old = {"params_hash": task.params_hash, "dataset_hash": task.dataset_hash,
           "code_hash": task.code_hash, "suite": task.suite,
           "dataset_class": task.dataset_class}
    assert is_current(old, task)
    assert not is_current({**old, "suite": ""}, task)
    assert not is_current({**old, "dataset_class": "file"}, task)


def test_sweeps_and_tunes_keep_suite_v1_at_default_unless_told() -> None:
    cfg = RunConfig.from_table({}, ("preset", "datasets", "suite"), "sweep.toml")
    assert (cfg.preset, cfg.suite) == ("default", "v1")
    cfg = RunConfig.from_table({"datasets": ["thesis_step"]}, ("preset", "datasets"), "x")
    assert cfg.suite is None
