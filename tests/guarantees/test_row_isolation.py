"""README promise: a row computes what it would compute alone (issue 25, class 1): a
plugin that edits a built-in's class attribute, a module global of the suite, numpy's
state and the random state runs before lqr in the same run, and lqr's row is
bit-identical to lqr's row run alone."""

from __future__ import annotations

import pandas as pd
import pytest
from cueing_bench.results.table import read_results
from helpers import run_cli

QUALITY = ["cue_nrmse", "sensed_nrmse", "sensed_rmse", "sustained_force_nrmse",
           "theta_peak_frac", "rate_peak_frac", "limit_active_frac", "lag_s"]


@pytest.mark.parametrize("executor", ["1", "2", "dask"])
def test_a_plugin_that_mutates_shared_state_cannot_change_a_later_lqr_row(tmp_path,
                                                                           executor) -> None:
    alone = tmp_path / "alone"
    mixed = tmp_path / "mixed"
    how = (["--executor", "dask", "--dask-workers", "1"] if executor == "dask"
           else ["--jobs", executor])
    common = ["--datasets", "thesis_step,sine_2hz", "--no-report", "-q", *how]
    assert run_cli("run", "--algorithms", "lqr", "--out", str(alone), *common).returncode == 0
    proc = run_cli("run", "--algorithms", "cueing_bench_dummy.broken:MutatesShared,lqr",
                   "--out", str(mixed), *common)
    assert proc.returncode == 0, proc.stderr
    a = read_results(alone).set_index(["dataset", "algorithm"]).sort_index()
    m = read_results(mixed)
    m = m[m["algorithm"] == "lqr"].set_index(["dataset", "algorithm"]).sort_index()
    cols = [c for c in QUALITY if c in a.columns]
    pd.testing.assert_frame_equal(a[cols], m[cols], check_exact=True)
    assert (a["params_hash"] == m["params_hash"]).all()


def test_a_plugin_that_mutates_a_builtin_on_import_cannot_skew_its_row(tmp_path) -> None:
    """The plugin's import in the planning process edits lqr's defaults: lqr's row is
    not computed with other parameters than it records (it fails, naming the cause)."""
    out = tmp_path / "run"
    proc = run_cli("run", "--algorithms",
                   "cueing_bench_dummy.mutate_on_import:ImportMutator,lqr", "--datasets",
                   "thesis_step", "--out", str(out), "--no-report", "-q", "--jobs", "1")
    assert proc.returncode == 1, proc.stderr
    res = read_results(out).set_index("algorithm")
    assert res.loc["lqr", "status"] == "error"
    assert "differ from the planned ones (Q: planned" in res.loc["lqr", "message"]


def test_an_in_process_instance_refuses_defaults_edited_since_the_class_statement() -> None:
    """The Python API runs in the caller's process: an lqr built after other code edited
    ``LQRWashout.defaults`` (or a preset's entry) is refused, naming the key, instead of
    computing with other parameters than lqr declares; restored, it builds again and
    equals an lqr built before the edit."""
    from cueing_bench import CueingProblem, get_algorithm
    from cueing_bench.errors import AlgorithmError

    lqr = get_algorithm("lqr")
    problem = CueingProblem.from_preset("default")
    before = dict(lqr(problem).params)
    q = lqr.defaults["Q"]
    try:
        lqr.defaults["Q"] = q * 1e-3
        with pytest.raises(AlgorithmError, match=r"defaults\.Q: declared"):
            lqr(problem)
    finally:
        lqr.defaults["Q"] = q
    preset = next(iter(lqr.preset_defaults))
    entry = lqr.preset_defaults[preset]
    saved = dict(entry)
    try:
        entry["r1"] = 123.0
        with pytest.raises(AlgorithmError, match=rf"preset_defaults\.{preset}\.r1"):
            lqr(problem)
    finally:
        entry.clear()
        entry.update(saved)
    assert dict(lqr(problem).params) == before
