"""cuebench sweep (cueing_bench.runs.sweep): points as variants, problem points with their
own hash, scores equal to an independent computation, resume, figures, the Pareto front,
a two-worker cluster, and bad files as one-line exit-2 errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cueing_bench import CueingProblem
from cueing_bench.report.leaderboard import shifted_geometric_mean
from cueing_bench.results.table import read_results
from helpers import assert_only_line_error, run_cli

SWEEP = """
out = "{out}"
datasets = ["thesis_step", "sine_2hz", "jsbsim_c172_elevator_doublet"]
[[sweep]]
algorithm = "lqr"
grid = {{ Q = [1e5, 5.5e6], r1 = [1e3, 1.25e4] }}
[[sweep]]
algorithm = "classical"
params = {{ zeta = 1.0 }}
points = [{{ omega_radps = 2.0 }}, {{ omega_radps = 16.0 }}]
problem_points = [{{}}, {{ quantize = false }}]
"""


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sweep")
    spec = d / "sweep.toml"
    spec.write_text(SWEEP.format(out=d / "out"))
    proc = run_cli("sweep", str(spec), "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert "8 points, 24 rows" in proc.stdout
    (d / "progress.txt").write_text(proc.stderr)
    return d


def test_sweep_points_are_variants_and_problem_points_have_their_own_hash(sweep_dir) -> None:
    res = read_results(sweep_dir / "out")
    lqr = res[res["algorithm"] == "lqr"]
    assert set(lqr["variant"]) == {"Q=100000,r1=1000", "Q=100000,r1=12500",
                                   "Q=5.5e+06,r1=1000", "Q=5.5e+06,r1=12500"}
    cla = res[res["algorithm"] == "classical"]
    assert cla["problem_hash"].nunique() == 2
    assert CueingProblem.from_preset("default", quantize=False).problem_hash in \
        set(cla["problem_hash"])
    meta = json.loads((sweep_dir / "out" / "results.meta.json").read_text())
    params = meta["algorithms"]["lqr[Q=100000,r1=1000]"]["problems"]
    (entry,) = params.values()
    assert entry["params"]["Q"] == 1e5 and entry["params"]["r1"] == 1e3


def test_sweep_table_scores_equal_an_independent_computation(sweep_dir) -> None:
    table = pd.read_csv(sweep_dir / "out" / "sweep_points.csv")
    res = read_results(sweep_dir / "out")
    for rec in table.itertuples():
        rows = res[(res["algorithm"] == rec.algorithm) & (res["variant"] == rec.variant)
                   & (res["problem_hash"] == rec.problem_hash)]
        assert len(rows) == 3
        expected = shifted_geometric_mean(rows["cue_nrmse"])
        assert rec.sgm_cue_nrmse_all == pytest.approx(expected, rel=1e-5)
        flight = rows[rows["dataset"] == "jsbsim_c172_elevator_doublet"]["cue_nrmse"]
        assert rec.sgm_cue_nrmse_flight == pytest.approx(float(flight.iloc[0]), rel=1e-5)
        assert rec.rate_peak_frac_mean == pytest.approx(rows["rate_peak_frac"].mean(), rel=1e-5)


def test_sweep_writes_figures_and_resumes(sweep_dir) -> None:
    figs = {p.name for p in (sweep_dir / "out" / "figures").glob("*.png")}
    res = read_results(sweep_dir / "out")
    hashes = sorted(h[:8] for h in res.loc[res["algorithm"] == "classical",
                                           "problem_hash"].unique())
    # lqr sweeps one problem point: one set of figures; classical two: one front each
    assert {"sweep_lqr_Q.png", "sweep_lqr_r1.png", "pareto_lqr.png",
            *(f"sweep_classical_omega_radps__{h}.png" for h in hashes),
            *(f"pareto_classical__{h}.png" for h in hashes)} <= figs
    assert "pareto_classical.png" not in figs
    md = (sweep_dir / "out" / "sweep.md").read_text()
    assert "Pareto" in md and "8 points" in md
    again = run_cli("sweep", str(sweep_dir / "sweep.toml"), "-q")
    assert again.returncode == 0 and "(0 run," in again.stdout


def test_pareto_front_is_the_non_dominated_set() -> None:
    from cueing_bench.report.sweep import pareto_front

    x = np.array([1.0, 2.0, 3.0, 1.5, 2.5])
    y = np.array([5.0, 3.0, 1.0, 6.0, 3.5])
    assert list(pareto_front(x, y)) == [0, 1, 2]


@pytest.mark.parametrize("body, pattern", [
    ('[[sweep]]\nalgorithm = "lqr"\ngrid = { Qx = [1.0] }\n', "no parameter 'Qx'"),
    ('[[sweep]]\nalgorithm = "lqr"\ngrid = { Q = [] }\n', "non-empty list"),
    ('[[sweep]]\nalgorithm = "lqr"\ngrid = { Q = [1e5] }\npoints = [{ Q = 1e6 }]\n',
     "grid or points, not both"),
    ('[[sweep]]\nalgorithm = "nope"\ngrid = { Q = [1e5] }\n', "unknown algorithm 'nope'"),
    ('[[sweep]]\nalgorithm = "lqr"\nproblem_grid = { dt_s = [1e300] }\n', "dt_s must be"),
    ('colour = 1\n[[sweep]]\nalgorithm = "lqr"\ngrid = { Q = [1e5] }\n', "unknown key"),
    ('datasets = ["thesis_step"]\n', "at least one [[sweep]]"),
    ('[[sweep]]\nalgorithm = "lqr"\n', "nothing to sweep"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, body, pattern) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(f'out = "{tmp_path / "out"}"\n' + body)
    assert_only_line_error(run_cli("sweep", str(f)), pattern)
    assert not (tmp_path / "out").exists()


def test_sweep_on_a_two_worker_local_cluster_equals_the_local_sweep(sweep_dir, tmp_path) -> None:
    pytest.importorskip("distributed")
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP.format(out=tmp_path / "out"))
    proc = run_cli("sweep", str(spec), "--executor", "dask", "--dask-workers", "2", "-q")
    assert proc.returncode == 0, proc.stderr
    a = read_results(sweep_dir / "out").sort_values(["algorithm", "variant", "problem_hash",
                                                     "dataset"]).reset_index(drop=True)
    b = read_results(tmp_path / "out").sort_values(["algorithm", "variant", "problem_hash",
                                                    "dataset"]).reset_index(drop=True)
    for col in ("sensed_nrmse", "sensed_rmse", "rate_peak_frac", "limit_active_frac"):
        assert a[col].equals(b[col]), col


def test_progress_counts_rows_with_an_eta(sweep_dir) -> None:
    import re

    lines = [ln for ln in (sweep_dir / "progress.txt").read_text().splitlines()
             if ln.startswith("[")]
    assert len(lines) == 24  # every row, not every point
    assert [int(re.match(r"\[(\d+)/24\]", ln).group(1)) for ln in lines] == list(
        range(1, 25))
    duration = r"\d+ (s|min \d\d s|h \d\d min)"
    assert all(re.search(rf"; elapsed {duration}, ETA {duration}$", ln) for ln in lines), lines
    assert lines[-1].endswith("ETA 0 s")


def test_one_pareto_front_per_problem_point_with_labelled_points(tmp_path) -> None:
    """A sweep over weights crossed with a problem grid: each problem point gets its own
    front, drawn from its own points only, each point annotated with its parameters."""
    import matplotlib.figure
    from cueing_bench.report import sweep as sweep_report

    drawn: list[tuple[str, list[str], list[float]]] = []
    real = sweep_report._pareto_figure

    def spy(table, algo, where, suffix, fig_dir, *formats):
        drawn.append((where, list(table["problem_hash"].unique()),
                      list(table["sgm_cue_nrmse_all"])))
        return real(table, algo, where, suffix, fig_dir, *formats)

    spec = tmp_path / "sweep.toml"
    spec.write_text(f"""
out = "{tmp_path / 'out'}"
datasets = ["thesis_step", "sine_2hz"]
figure_format = "png,svg"
[[sweep]]
algorithm = "lqr"
grid = {{ Q = [1e5, 5.5e6, 5.5e7] }}
problem_grid = {{ stiffness_Npm = [1.6e4, 2.4e4] }}
""")
    from cueing_bench.runs.sweep import SweepSpec, run_sweep

    sweep_report._pareto_figure = spy
    texts: list[str] = []
    real_save = sweep_report._save

    def keep_text(fig: matplotlib.figure.Figure, path: Path, *formats) -> str:
        texts.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        texts.append(fig._suptitle.get_text() if fig._suptitle else "")
        return real_save(fig, path, *formats)

    sweep_report._save = keep_text
    try:
        run_sweep(SweepSpec.from_toml(spec), progress=False)
    finally:
        sweep_report._pareto_figure, sweep_report._save = real, real_save
    assert len(drawn) == 2
    assert all(len(hashes) == 1 for _, hashes, _ in drawn)
    assert drawn[0][1] != drawn[1][1]
    assert sorted(w for w, _, _ in drawn) == ["stiffness_Npm=1.6e+04", "stiffness_Npm=2.4e+04"]
    table = pd.read_csv(tmp_path / "out" / "sweep_points.csv")
    for _, (h,), scores in drawn:
        assert np.allclose(sorted(scores), sorted(table.loc[table["problem_hash"] == h,
                                                  "sgm_cue_nrmse_all"]), rtol=1e-5)
    for label in ("Q=100000", "Q=5.5e+06", "Q=5.5e+07"):  # as the variant names write them
        assert texts.count(label) == 4  # two panels of two fronts
    figs = {p.name for p in (tmp_path / "out" / "figures").glob("pareto_*.png")}
    assert figs == {f"pareto_lqr__{h[:8]}.png" for _, (h,), _ in drawn}
    for png in (tmp_path / "out" / "figures").glob("*.png"):  # every figure in each format
        assert b"<svg" in png.with_suffix(".svg").read_bytes()[:2000], png.name


@pytest.mark.parametrize("seconds, text", [(0.4, "0 s"), (59.4, "59 s"), (60, "1 min 00 s"),
                                           (185, "3 min 05 s"), (7620, "2 h 07 min")])
def test_format_duration(seconds, text) -> None:
    from cueing_bench.runs.store import format_duration

    assert format_duration(seconds) == text


def test_a_changed_sweep_computes_only_new_points_and_reports_only_its_own(tmp_path) -> None:
    """Rerun with another grid and another dataset list on the same out directory: only
    the new rows are computed, and sweep_points.csv holds this spec's points over this
    spec's datasets, never the earlier spec's."""
    spec = tmp_path / "s.toml"
    body = """
out = "{out}"
datasets = {datasets}
[[sweep]]
algorithm = "lqr"
grid = {{ Q = {grid} }}
"""
    out = tmp_path / "out"
    spec.write_text(body.format(out=out, datasets='["thesis_step", "sine_2hz"]',
                                grid="[1e5, 5.5e6]"))
    assert run_cli("sweep", str(spec), "-q").returncode == 0
    spec.write_text(body.format(out=out, datasets='["thesis_step"]', grid="[5.5e6, 5.5e7]"))
    proc = run_cli("sweep", str(spec), "-q")
    assert proc.returncode == 0, proc.stderr
    assert "2 points, 2 rows" in proc.stdout and "(1 run," in proc.stdout  # Q=5.5e7 only
    table = pd.read_csv(out / "sweep_points.csv")
    assert sorted(table["Q"]) == [5.5e6, 5.5e7]
    assert (table["rows"] == 1).all()  # thesis_step only, not the earlier sine_2hz row
    res = read_results(out)
    one = res[(res["variant"] == "Q=5.5e+06") & (res["dataset"] == "thesis_step")]
    assert table.loc[table["Q"] == 5.5e6, "sgm_cue_nrmse_all"].iloc[0] == pytest.approx(
        float(one["cue_nrmse"].iloc[0]), rel=1e-5)


def test_a_sweep_too_large_is_counted_and_refused_before_it_is_built(tmp_path) -> None:
    """4 parameters x 1000 values: 10^12 points, counted from the grid sizes (never built:
    no MemoryError), refused in one line with the count and the key that raises the
    limit; with max_points raised past the count the same file would plan."""
    import time

    values = "[" + ", ".join(str(1.0 + i) for i in range(1000)) + "]"
    spec = tmp_path / "big.toml"
    spec.write_text(f'out = "{tmp_path / "out"}"\ndatasets = ["thesis_step"]\n'
                    f'[[sweep]]\nalgorithm = "lqr"\n'
                    f"grid = {{ Q = {values}, r1 = {values}, r2 = {values}, R = {values} }}\n")
    t0 = time.perf_counter()
    proc = run_cli("sweep", str(spec))
    assert time.perf_counter() - t0 < 60.0
    assert_only_line_error(proc, "defines 1000000000000 points")
    assert "max_points = 20000" in proc.stderr
    assert "set max_points = 1000000000000" in proc.stderr
    assert not (tmp_path / "out").exists()
    spec.write_text(spec.read_text().replace("datasets", "max_points = 0\ndatasets"))
    assert_only_line_error(run_cli("sweep", str(spec)), "max_points must be a positive")


def test_a_sweep_of_many_points_checks_each_value_once(tmp_path) -> None:
    """Planning a sweep builds one algorithm per distinct parameter value, not per
    point; a bad value is still refused up front, naming its point."""
    from cueing_bench.runs import planning
    from cueing_bench.runs.sweep import SweepSpec

    spec = tmp_path / "s.toml"
    spec.write_text(f'out = "{tmp_path / "out"}"\ndatasets = ["thesis_step"]\n'
                    '[[sweep]]\nalgorithm = "lqr"\n'
                    "grid = { Q = [1e5, 2e5, 3e5, 4e5, 5e5], r1 = [1e3, 2e3, 3e3, 4e3] }\n")
    built = []
    real = planning.build_algorithm

    def counting(cls, problem, **params):
        built.append(params)
        return real(cls, problem, **params)

    planning.build_algorithm = counting
    try:
        plans = SweepSpec.from_toml(spec).plans()
    finally:
        planning.build_algorithm = real
    assert sum(len(p.tasks) for p in plans) == 20
    assert len(built) == 9 and all(len(p) == 1 for p in built)  # 5 Q values + 4 r1 values
    spec.write_text(spec.read_text().replace("r1 = [1e3", "r1 = [-1e3"))
    assert_only_line_error(run_cli("sweep", str(spec)), "variant lqr[Q=100000,r1=-1000]")
