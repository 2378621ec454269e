"""Leaderboard from a hand-made results table: groups, references, ties, intervals, one
ranking per problem configuration, and the hash that keeps a stale leaderboard out."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pandas as pd
import pytest
from cueing_bench.errors import ResultsError
from cueing_bench.report.leaderboard import (
    build_leaderboard,
    current_leaderboard,
    leaderboard,
    load_leaderboard,
    shifted_geometric_mean,
)
from cueing_bench.results.table import RESULT_COLUMNS, SCHEMA_VERSION

SYN = ["thesis_step", "sine_2hz", "sine_1hz"]
FLIGHT = ["jsbsim_c172_elevator_doublet", "jsbsim_f16_pullup_pushover"]
NRMSE = {  # per algorithm: synthetic values, flight values
    "mpc_osqp": ([0.01, 0.2, 0.3], [0.9, 0.5]),
    "mpc_qp": ([0.01 * (1 + 1e-8), 0.2, 0.3], [0.9, 0.5]),  # the same QP: a tie
    "lqr": ([0.02, 0.25, 0.35], [1.1, 0.6]),
    "classical": ([0.9, 0.95, 0.9], [0.8, 0.4]),  # best on flight
    "none": ([1.0, 1.0, 1.0], [1.0, 1.0]),
}


def _rows(p_hash: str = "p1", preset: str = "default") -> list[dict]:
    rows = []
    for algo, (syn, fl) in NRMSE.items():
        for ds, v in zip(SYN + FLIGHT, syn + fl, strict=True):
            row = dict.fromkeys(RESULT_COLUMNS, math.nan)
            row.update(schema_version=SCHEMA_VERSION, dataset=ds, algorithm=algo,
                       variant="default", preset=preset, problem_hash=p_hash,
                       params_hash="h", status="ok", message="", code_version="0",
                       code_hash="c", dataset_hash="d", cue_nrmse=v, sensed_nrmse=v,
                       sustained_force_nrmse=v, nothing_to_cue=0.0, sensed_corr=0.9,
                       lag_s=0.01, step_time_median_us=5.0, step_time_p99_us=20.0)
            rows.append(row)
    return rows


def _meta(*hashes: str) -> dict:
    return {"problems": {h: {"preset": "default", "dt_s": 0.01} for h in hashes},
            "algorithms": {a: {"algorithm": a, "variant": "default",
                               "reference": a == "none", "problems": {}} for a in NRMSE},
            "datasets": {**{d: {"group": "synthetic"} for d in SYN},
                         **{d: {"group": "flight"} for d in FLIGHT}}}


def _lb(rows: list[dict], meta: dict) -> dict:
    frame = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    return leaderboard(frame, meta, results_sha256="x")


def test_scores_groups_references_and_ties() -> None:
    lb = _lb(_rows(), _meta("p1"))
    by = {e["label"]: e for e in lb["ranking"]}
    sgm = {a: shifted_geometric_mean(s + f) for a, (s, f) in NRMSE.items()}
    best = min(v for a, v in sgm.items() if a != "none")
    for a, e in by.items():
        assert e["sgm_cue_nrmse"] == pytest.approx(sgm[a])
        assert e["score"] == pytest.approx(sgm[a] / best)
        lo, hi = e["sgm_ci95"]
        assert lo <= e["sgm_cue_nrmse"] <= hi
    # the reference is shown, never ranked, and not the best even where it would be
    assert by["none"]["rank"] is None and by["none"]["reference"]
    assert by["none"]["groups"]["flight"]["rank"] is None
    # two backends of one QP tie and share rank 1; the next is 3rd, not 2nd
    assert by["mpc_osqp"]["rank"] == by["mpc_qp"]["rank"] == 1
    assert by["mpc_osqp"]["tied"] and by["mpc_qp"]["tied"]
    assert by["lqr"]["rank"] == 3 and not by["lqr"]["tied"]
    # group scores: classical is best on the flight datasets, normalised there
    flight = {a: e["groups"]["flight"] for a, e in by.items()}
    assert flight["classical"]["rank"] == 1 and flight["classical"]["score"] == \
        pytest.approx(1.0)
    assert flight["lqr"]["sgm"] == pytest.approx(shifted_geometric_mean(NRMSE["lqr"][1]))
    assert flight["lqr"]["n_datasets"] == 2
    syn = by["mpc_osqp"]["groups"]["synthetic"]
    assert syn["sgm"] == pytest.approx(shifted_geometric_mean(NRMSE["mpc_osqp"][0]))
    assert by["mpc_osqp"]["median_sensed_corr"] == pytest.approx(0.9)
    info = lb["problems"][0]
    assert info["datasets"] == {"synthetic": sorted(SYN), "flight": sorted(FLIGHT)}
    assert "none" not in info["ranked"] and info["references"] == ["none"]
    assert "none" not in info["friedman"]["labels"]
    assert {a["label"] for a in info["aggregation"]} == set(NRMSE) - {"none"}
    assert lb["bootstrap"]["seed"] == lb["bootstrap"]["seed"] and lb["format"] == 3


def test_failed_rows_are_penalised_not_dropped() -> None:
    rows = _rows()
    for r in rows:
        if r["algorithm"] == "lqr" and r["dataset"] == "sine_2hz":
            r["status"] = "error"
            r["cue_nrmse"] = math.nan
    by = {e["label"]: e for e in _lb(rows, _meta("p1"))["ranking"]}
    worst = max(NRMSE[a][0][1] for a in NRMSE if a != "none")  # 0.95, classical
    vals = [0.02, 10 * worst, 0.35, 1.1, 0.6]
    assert by["lqr"]["sgm_cue_nrmse"] == pytest.approx(shifted_geometric_mean(vals))
    assert by["lqr"]["ok"] == 4 and by["lqr"]["rows"] == 5


def test_one_ranking_per_problem_configuration() -> None:
    rows = _rows("p1") + [dict(r, cue_nrmse=r["cue_nrmse"] * (2 if r["algorithm"] ==
                                                                    "mpc_osqp" else 1))
                          for r in _rows("p2")]
    lb = _lb(rows, _meta("p1", "p2"))
    assert [p["problem_hash"] for p in lb["problems"]] == ["p1", "p2"]
    p2 = {e["label"]: e for e in lb["ranking"] if e["problem_hash"] == "p2"}
    assert p2["mpc_qp"]["rank"] == 1 and p2["mpc_osqp"]["rank"] > 1
    assert sum(e["problem_hash"] == "p1" for e in lb["ranking"]) == len(NRMSE)


def _write_dir(tmp_path: Path) -> Path:
    d = tmp_path / "run"
    d.mkdir()
    pd.DataFrame(_rows(), columns=list(RESULT_COLUMNS)).to_csv(d / "results.csv",
                                                                index=False)
    (d / "results.meta.json").write_text(json.dumps(_meta("p1")))
    return d


def test_leaderboard_json_carries_the_hash_of_its_table_and_a_stale_one_is_refused(
        tmp_path) -> None:
    # issue 11.1: leaderboard.json is derived; a stale one is never used
    d = _write_dir(tmp_path)
    lb = build_leaderboard(d)
    digest = hashlib.sha256((d / "results.csv").read_bytes()).hexdigest()
    stored = json.loads((d / "leaderboard.json").read_text())
    assert stored["results_hash"] == digest == lb["results_hash"]
    assert load_leaderboard(d)["results_hash"] == digest
    # the table changes (a --no-report run, an edit): the old leaderboard is stale
    rows = pd.read_csv(d / "results.csv")
    rows.loc[rows["algorithm"] == "lqr", "cue_nrmse"] *= 10
    rows.to_csv(d / "results.csv", index=False)
    with pytest.raises(ResultsError, match="stale"):
        load_leaderboard(d)
    fresh = current_leaderboard(d)  # rebuilt from the table
    assert fresh["results_hash"] == hashlib.sha256((d / "results.csv").read_bytes()
                                                   ).hexdigest()
    lqr = next(e for e in fresh["ranking"] if e["label"] == "lqr")
    assert lqr["sgm_cue_nrmse"] > 0.1
    assert load_leaderboard(d)["results_hash"] == fresh["results_hash"]


def test_a_leaderboard_without_a_hash_is_stale(tmp_path) -> None:
    d = _write_dir(tmp_path)
    (d / "leaderboard.json").write_text(json.dumps({"ranking": [], "rows": []}))
    with pytest.raises(ResultsError, match="stale"):
        load_leaderboard(d)
    with pytest.raises(ResultsError, match="no leaderboard"):
        load_leaderboard(tmp_path)


def test_committed_baseline_leaderboard_is_built_from_its_results() -> None:
    root = Path(__file__).resolve().parents[2]
    load_leaderboard(root / "reports" / "baseline")  # raises when stale


def test_report_of_two_problem_configurations_and_no_quoted_study(tmp_path) -> None:
    from cueing_bench.report.build import build_report

    reports = tmp_path / "reports"
    d = reports / "run"
    d.mkdir(parents=True)
    rows = _rows("p1aaaaaaaaaaaaaa") + _rows("p2bbbbbbbbbbbbbb")
    pd.DataFrame(rows, columns=list(RESULT_COLUMNS)).to_csv(d / "results.csv", index=False)
    (d / "results.meta.json").write_text(json.dumps(_meta("p1aaaaaaaaaaaaaa",
                                                          "p2bbbbbbbbbbbbbb")))
    (reports / "studies").mkdir()
    (reports / "studies" / "ablation.md").write_text(
        "# Ablation\n\nFeedback explains most of the gap. The rest is constraints.\n")
    build_report(d)
    md = (d / "report.md").read_text()
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    assert summary.count("Preset **default** (problem p1aaaaaa)") == 1
    assert summary.count("Preset **default** (problem p2bbbbbb)") == 1
    # a study beside the run is the repository's, not this run's: linked, never quoted
    assert "Feedback explains" not in md and "ablation" not in summary
    assert "[reports/studies/ablation.md](<https://github.com/cueing-bench/cueing-bench/" \
           "blob/main/reports/studies/ablation.md>)" in md.split("## Studies of record")[1]
    assert "Best on flight 2 datasets: **classical**" in summary
    assert "**mpc_osqp** and **mpc_qp** (tied" in summary
    assert "### Preset default, problem p1aaaaaa" in md
    assert "### Preset default, problem p2bbbbbb" in md
    assert "### sensed_nrmse (problem p2bbbbbb)" in md
    for name in ("leaderboard__p1aaaaaa.tex", "leaderboard__p2bbbbbb.tex",
                 "aggregation__p1aaaaaa.tex"):
        assert (d / "tables" / name).exists(), name
    for name in ("heatmap_cue_nrmse__p1aaaaaa.png", "critical_difference__p2bbbbbb.png"):
        assert (d / "figures" / name).exists(), name


def test_nothing_to_cue_datasets_are_left_out_and_listed() -> None:
    rows = _rows()
    for r in rows:
        if r["dataset"] == "sine_1hz":
            r["nothing_to_cue"] = 1.0
            r["cue_nrmse"] = 50.0 if r["algorithm"] == "lqr" else r["cue_nrmse"]
    lb = _lb(rows, _meta("p1"))
    info = lb["problems"][0]
    assert info["nothing_to_cue"] == ["sine_1hz"]
    assert info["n_datasets"] == 4
    by = {e["label"]: e for e in lb["ranking"]}
    syn, fl = NRMSE["lqr"]
    assert by["lqr"]["sgm_cue_nrmse"] == pytest.approx(shifted_geometric_mean(syn[:2] + fl))


def test_weight_and_model_sensitivity_with_kendall_tau() -> None:
    rows = _rows()
    # the onset pathway as given; the sustained pathway reverses lqr and classical's order
    for r in rows:
        r["sustained_force_nrmse"] = {"classical": 0.01, "lqr": 0.9}.get(r["algorithm"],
                                                                          r["sensed_nrmse"])
        r["cue_nrmse"] = math.sqrt((r["sensed_nrmse"] ** 2 + r["sustained_force_nrmse"] ** 2)
                                   / 2)
        r["cue_nrmse_gum_1s"] = r["cue_nrmse"]  # the same ranking under another model
    sens = _lb(rows, _meta("p1"))["problems"][0]["sensitivity"]
    weights = {e["name"]: e for e in sens["weights"]}
    assert list(weights) == ["0", "0.25", "1", "4", "inf"]
    assert weights["1"]["kendall_tau"] == pytest.approx(1.0)
    # w = 0 is the onset pathway alone: its SGM is that of sensed_nrmse
    syn, fl = NRMSE["classical"]
    assert weights["0"]["sgm"]["classical"] == pytest.approx(shifted_geometric_mean(syn + fl))
    assert weights["inf"]["sgm"]["classical"] == pytest.approx(0.01)
    assert weights["inf"]["rank"]["classical"] == 1
    assert weights["0"]["kendall_tau"] < 1.0
    models = {e["name"]: e for e in sens["models"]}
    assert list(models) == ["gum_1s"]  # only models with values
    assert models["gum_1s"]["kendall_tau"] == pytest.approx(1.0)
