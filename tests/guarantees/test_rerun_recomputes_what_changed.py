"""README promise: a rerun recomputes what changed (rows keyed by dataset, algorithm,
variant, preset and problem hash; skipped only when every hash is unchanged)."""

from __future__ import annotations

import json

from cueing_bench import CueingProblem
from cueing_bench.results.table import read_results
from cueing_bench.runs.runner import RunConfig, run
from helpers import FAST, PLUGIN, run_cli


def test_rerun_recomputes_a_row_whose_code_changed(tmp_path) -> None:
    mod = tmp_path / "my_gain.py"
    mod.write_text(PLUGIN.format(what="first", gain="0.01"))
    args = ("run", "--algorithms", "my_gain:Gain", "--datasets", "thesis_step", "--out",
            str(tmp_path / "out"), "--no-report")
    first = run_cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = run_cli(*args, cwd=tmp_path)
    assert "1 unchanged and skipped" in again.stdout
    row0 = read_results(tmp_path / "out").iloc[0]
    mod.write_text(PLUGIN.format(what="second", gain="0.02"))  # the edit of step()
    third = run_cli(*args, cwd=tmp_path)
    assert "1 run, 0 unchanged" in third.stdout, third.stdout
    row1 = read_results(tmp_path / "out").iloc[0]
    assert row1["code_hash"] != row0["code_hash"]
    assert row1["sensed_rmse"] != row0["sensed_rmse"]
    meta = json.loads((tmp_path / "out" / "results.meta.json").read_text())
    assert meta["code"]["algorithms"]["my_gain:Gain"]
    assert meta["code"]["harness_hash"]


def test_code_hash_covers_the_project_modules_an_algorithm_uses() -> None:
    from cueing_bench.algorithms.mpc_osqp import MPCOsqp
    from cueing_bench.results.provenance import _closure

    mods = _closure([MPCOsqp.__module__])
    assert {"cueing_bench.algorithms.mpc.linear", "cueing_bench.algorithms.mpc.qp",
            "cueing_bench.algorithms.design"} <= set(mods)
    # the harness (the rest of cueing_bench) is hashed once, not per algorithm
    assert all(m.startswith("cueing_bench.algorithms.") for m in mods)


def test_rows_of_different_problems_are_kept_apart(tmp_path) -> None:
    run(RunConfig(out=tmp_path, **FAST))
    run(RunConfig(out=tmp_path, problem={"quantize": False}, **FAST))
    res = read_results(tmp_path)
    assert len(res) == 8 and res["problem_hash"].nunique() == 2
    h_plain = CueingProblem.from_preset("default").problem_hash
    h_noq = CueingProblem.from_preset("default", quantize=False).problem_hash
    assert set(res["problem_hash"]) == {h_plain, h_noq}
    from cueing_bench.report.build import build_report

    build_report(tmp_path)
    lb = json.loads((tmp_path / "leaderboard.json").read_text())
    assert {e["problem_hash"] for e in lb["ranking"]} == {h_plain, h_noq}
    meta = json.loads((tmp_path / "results.meta.json").read_text())
    assert set(meta["problems"]) == {h_plain, h_noq}


def test_param_edits_the_default_variant_and_variants_get_their_own_rows(tmp_path) -> None:
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'algorithms = ["lqr", "lqr[open_loop]"]\ndatasets = ["thesis_step"]\n'
                   f'out = "{tmp_path / "o"}"\n[params.lqr]\nQ = 1e6\n'
                   '[[variants]]\nname = "Q1e5"\nalgorithm = "lqr"\nparams = { Q = 1e5 }\n')
    proc = run_cli("run", "--config", str(cfg), "--no-report")
    assert proc.returncode == 0, proc.stderr
    res = read_results(tmp_path / "o").set_index("variant")
    assert set(res.index) == {"default", "open_loop", "Q1e5"}
    meta = json.loads((tmp_path / "o" / "results.meta.json").read_text())
    p_hash = res.loc["default", "problem_hash"]
    assert meta["algorithms"]["lqr"]["problems"][p_hash]["params"]["Q"] == 1e6
    assert meta["algorithms"]["lqr[Q1e5]"]["problems"][p_hash]["params"]["Q"] == 1e5
    assert meta["algorithms"]["lqr[open_loop]"]["problems"][p_hash]["params"]["feedback"] is False
    assert (tmp_path / "o" / "timeseries" /
            f"thesis_step__lqr[open_loop]__{p_hash[:8]}.parquet").exists()
