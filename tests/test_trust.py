"""Trust: the result store, the gate and the run cannot be fooled (issue: trustworthy
results). Each test reproduces a case that was mishandled before."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cueing_bench import CueingProblem
from cueing_bench.results.lock import locked
from cueing_bench.results.table import SCHEMA_VERSION, read_results
from cueing_bench.runs.runner import RunConfig, run
from cueing_bench.scoring.metrics import QUALITY_COLUMNS

FAST = dict(algorithms=["lqr", "classical"], datasets=["thesis_step", "sine_2hz"],
            report=False, progress=False)


def _cli(*args: str, cwd=None, env=None, exe=None) -> subprocess.CompletedProcess:
    cmd = [exe] if exe else [sys.executable, "-m", "cueing_bench"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=600)


def _one_line_error(proc: subprocess.CompletedProcess, pattern: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines and pattern in lines[-1], proc.stderr
    assert lines[-1].startswith("cuebench"), proc.stderr


# -------------------------------------------------------------- the gate and the store
def test_compare_sees_a_regression_after_a_no_report_run(tmp_path) -> None:
    base = tmp_path / "base"
    cur = tmp_path / "cur"
    assert _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                str(base), "--timeseries", "none").returncode == 0
    shutil.copytree(base, cur)  # the current dir still holds the good leaderboard.json
    proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out", str(cur),
                "--param", "lqr.Q=1e3", "--no-report", "--timeseries", "none")
    assert proc.returncode == 0, proc.stderr
    gate = _cli("compare", str(base), str(cur))
    assert gate.returncode == 1, gate.stdout
    assert "REGRESSION" in gate.stdout and "sensed_nrmse" in gate.stdout


PLUGIN = '''
from cueing_bench import CueingAlgorithm

class Gain(CueingAlgorithm):
    """A static gain, {what}."""

    def step(self, demand, future=None):
        return {gain} * max(demand, 0.0)
'''


def test_rerun_recomputes_a_row_whose_code_changed(tmp_path) -> None:
    mod = tmp_path / "my_gain.py"
    mod.write_text(PLUGIN.format(what="first", gain="0.01"))
    args = ("run", "--algorithms", "my_gain:Gain", "--datasets", "thesis_step", "--out",
            str(tmp_path / "out"), "--no-report")
    first = _cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = _cli(*args, cwd=tmp_path)
    assert "1 unchanged and skipped" in again.stdout
    row0 = read_results(tmp_path / "out").iloc[0]
    mod.write_text(PLUGIN.format(what="second", gain="0.02"))  # the edit of step()
    third = _cli(*args, cwd=tmp_path)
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
    assert "cueing_bench.algorithms.mpc.linear" in mods and "cueing_bench.algorithms.lqr" in mods
    # the harness (the rest of cueing_bench) is hashed once, not per algorithm
    assert all(m.startswith("cueing_bench.algorithms.") for m in mods)


def test_no_commit_is_recorded_outside_this_projects_repository(tmp_path) -> None:
    from cueing_bench.results.provenance import git_info_at

    user = tmp_path / "user_repo"
    user.mkdir()
    (user / "pyproject.toml").write_text('[project]\nname = "someone-elses-project"\n')
    subprocess.run(["git", "init", "-q", str(user)], check=True)
    subprocess.run(["git", "-C", str(user), "-c", "user.email=a@b", "-c", "user.name=a",
                    "commit", "-q", "--allow-empty", "-m", "x"], check=True)
    assert git_info_at(user)["commit"] is None
    # this project's own checkout: a commit, when it is one
    here = Path(__file__).resolve().parent.parent
    if (here / ".git").exists():
        assert git_info_at(here)["commit"]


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
    proc = _cli("run", "--config", str(cfg), "--no-report")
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


def test_an_unreadable_table_is_refused_not_replaced(tmp_path) -> None:
    out = tmp_path / "out"
    run(RunConfig(out=out, **FAST))
    frame = pd.read_csv(out / "results.csv").drop(columns=["sensed_rmse"])
    frame.to_csv(out / "results.csv", index=False)
    before = (out / "results.csv").read_bytes()
    proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out", str(out),
                "--no-report")
    _one_line_error(proc, "results.csv")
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


def test_a_second_run_into_a_locked_directory_exits_2_naming_the_holder(tmp_path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with locked(out):
        proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                    str(out), "--no-report")
    _one_line_error(proc, "another cuebench run")
    assert f"pid {os.getpid()}" in proc.stderr
    assert not (out / "results.csv").exists()


def test_two_concurrent_runs_never_lose_rows(tmp_path) -> None:
    out = tmp_path / "out"
    a = subprocess.Popen([sys.executable, "-m", "cueing_bench", "run", "--algorithms", "lqr",
                          "--datasets", "thesis_step,sine_2hz", "--out", str(out),
                          "--no-report"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    b = subprocess.Popen([sys.executable, "-m", "cueing_bench", "run", "--algorithms",
                          "classical", "--datasets", "thesis_step,sine_2hz", "--out",
                          str(out), "--no-report"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    codes = sorted([a.wait(300), b.wait(300)])
    res = read_results(out)
    # either both ran one after the other, or the second was refused with exit 2
    if codes == [0, 0]:
        assert len(res) == 4
    else:
        assert codes == [0, 2] and len(res) == 2


def test_exit_code_reflects_only_the_selected_rows(tmp_path) -> None:
    bad = _cli("run", "--algorithms", "cueing_bench_dummy.faulty:ReturnsNaN", "--datasets",
               "thesis_step", "--out", str(tmp_path), "--no-report")
    assert bad.returncode == 1
    good = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                str(tmp_path), "--no-report")
    assert good.returncode == 0, good.stderr
    assert len(read_results(tmp_path)) == 2


# -------------------------------------------------------------- faults
_SIGINT_RUN = ["--algorithms", "lqr,mpc_osqp,classical", "--datasets",
               "thesis_step,sine_2hz,step_8mps2", "--no-report", "--timeseries", "none"]


def _descendants(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    out: set[int] = set()
    todo = [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


@pytest.fixture(scope="module")
def sigint_reference(tmp_path_factory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("sigref")
    proc = _cli("run", *_SIGINT_RUN, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return read_results(out).set_index(["dataset", "algorithm"])


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").exists(), reason="needs /proc to find the workers")
@pytest.mark.parametrize("jobs", [1, 2])
def test_sigint_at_random_moments_never_becomes_a_result(tmp_path, sigint_reference,
                                                         jobs) -> None:
    rng = np.random.default_rng(20261215 + jobs)
    interrupted = 0
    for i in range(10):  # 20 SIGINTs over the two modes
        out = tmp_path / f"r{i}"
        proc = subprocess.Popen([sys.executable, "-m", "cueing_bench", "run", *_SIGINT_RUN,
                                 "--out", str(out), "--jobs", str(jobs)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(float(rng.uniform(0.5, 4.5)))
        workers = _descendants(proc.pid)
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"run {i}: still running 15 s after SIGINT (deadlock)")
        assert proc.returncode in (0, 130), (proc.returncode, err)
        assert "Traceback" not in err, err
        if proc.returncode == 130:
            interrupted += 1
            assert "interrupted" in err, err
            assert "were saved" in err or "already written is complete" in err, err
        deadline = time.time() + 5.0
        while time.time() < deadline and any(Path(f"/proc/{p}").exists() for p in workers):
            time.sleep(0.1)
        alive = [p for p in workers if Path(f"/proc/{p}").exists()
                 and "Z" not in Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1][:3]]
        assert not alive, f"run {i}: worker processes {alive} outlived the run by 5 s"
        if (out / "results.csv").exists():
            saved = read_results(out).set_index(["dataset", "algorithm"])
            for key, row in saved.iterrows():
                ref = sigint_reference.loc[key]
                assert row["status"] == "ok"
                for col in QUALITY_COLUMNS:
                    a, b = row[col], ref[col]
                    assert (pd.isna(a) and pd.isna(b)) or a == b, (i, key, col, a, b)
    assert interrupted >= 5  # most signals land while the run is under way


HANGS = '''
import os, sys, time
from pathlib import Path
from cueing_bench import CueingAlgorithm

class HangsInStep(CueingAlgorithm):
    def step(self, demand, future=None):
        while True:
            pass

class HangsInSetup(CueingAlgorithm):
    def setup(self):
        while True:
            time.sleep(0.01)
    def step(self, demand, future=None):
        return 0.0

class Exits(CueingAlgorithm):
    def step(self, demand, future=None):
        sys.exit(3)

class HardExits(CueingAlgorithm):
    def step(self, demand, future=None):
        os._exit(7)

class ExitsOnce(CueingAlgorithm):
    """Dies on its first attempt only (a marker file remembers it)."""
    def step(self, demand, future=None):
        marker = Path(os.environ["EXITS_ONCE_MARKER"])
        if not marker.exists():
            marker.write_text("died once")
            os._exit(9)
        return 0.0
'''


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_rows_are_isolated_from_hangs_and_exits(tmp_path, jobs) -> None:
    (tmp_path / "bad_plugins.py").write_text(HANGS)
    env = dict(os.environ, EXITS_ONCE_MARKER=str(tmp_path / "marker"))
    algos = ",".join(["lqr"] + [f"bad_plugins:{c}" for c in (
        "HangsInStep", "HangsInSetup", "Exits", "HardExits", "ExitsOnce")])
    t0 = time.perf_counter()
    proc = _cli("run", "--algorithms", algos, "--datasets", "thesis_step", "--out",
                str(tmp_path / "out"), "--no-report", "--budget-s", "3", "--jobs", jobs,
                cwd=tmp_path, env=env)
    assert time.perf_counter() - t0 < 60
    assert proc.returncode == 1, proc.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    assert len(res) == 6
    assert res.loc["lqr", "status"] == "ok"
    for name in ("HangsInStep", "HangsInSetup"):
        row = res.loc[f"bad_plugins:{name}"]
        assert row["status"] == "timeout" and "budget" in row["message"], row["message"]
    exits = res.loc["bad_plugins:Exits"]
    assert exits["status"] == "error" and "exit code 3" in exits["message"]
    hard = res.loc["bad_plugins:HardExits"]
    assert hard["status"] == "error" and "(exit code 7) on 2 attempts" in hard["message"]
    assert res.loc["bad_plugins:ExitsOnce", "status"] == "ok"  # retried in a fresh worker
    meta = json.loads((tmp_path / "out" / "results.meta.json").read_text())
    assert "worker process" in meta["executor"]["isolation"]


def test_a_plugin_that_mutates_its_problem_changes_nothing_outside(tmp_path) -> None:
    (tmp_path / "mutant.py").write_text(textwrap.dedent('''
        from cueing_bench import CueingAlgorithm

        class Plain(CueingAlgorithm):
            def step(self, demand, future=None):
                return 0.002 * max(demand, 0.0)

        class Mutant(Plain):
            def setup(self):
                object.__setattr__(self.problem, "dt_s", 0.5)
                object.__setattr__(self.problem.plant.cushion, "mass_kg", 1.0)
                object.__setattr__(self.problem.plant.limits, "theta_max_rad", 10.0)
    '''))
    proc = _cli("run", "--algorithms", "mutant:Plain,mutant:Mutant", "--datasets",
                "thesis_step", "--out", str(tmp_path / "out"), "--no-report", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    for col in QUALITY_COLUMNS:
        a, b = res.loc["mutant:Plain", col], res.loc["mutant:Mutant", col]
        assert (pd.isna(a) and pd.isna(b)) or a == b, col
    meta = json.loads((tmp_path / "out" / "results.meta.json").read_text())
    (desc,) = meta["problems"].values()
    assert desc["dt_s"] == 0.01 and desc["mass_kg"] == 70.0


# -------------------------------------------------------------- bad input
@pytest.mark.parametrize("content, pattern", [
    ("t,fz\n0,-9.8\n1e9,-9.8\n2e9,-9.8\n", "above the limit"),
    ("t,fz\n" + "".join(f"{0.01 * i},-9.8\n" for i in range(500)) + "1005,-9.8\n",
     "gap"),
    ("# name: ../escape\nt,fz\n0,-9.8\n0.01,-9.8\n", "not allowed"),
    ("# name: /tmp/abs\nt,fz\n0,-9.8\n0.01,-9.8\n", "not allowed"),
    ("t,fz\n0,9.80665\n0.01,9.9\n0.02,9.8\n", "axes: z-up"),
    ("# axes: sideways\nt,fz\n0,-9.8\n0.01,-9.8\n", "axes"),
])
def test_bad_dataset_files_are_refused_before_anything_is_written(tmp_path, content,
                                                                  pattern) -> None:
    f = tmp_path / "data.csv"
    f.write_text(content)
    out = tmp_path / "out"
    proc = _cli("run", "--algorithms", "lqr", "--dataset-file", str(f), "--out", str(out))
    _one_line_error(proc, pattern)
    assert str(f) in proc.stderr
    assert not out.exists()


def test_a_device_is_not_a_dataset(tmp_path) -> None:
    proc = _cli("run", "--algorithms", "lqr", "--dataset-file", "/dev/zero", "--out",
                str(tmp_path / "out"))
    _one_line_error(proc, "not a regular file")


def test_a_z_up_log_that_says_so_is_flipped(tmp_path) -> None:
    from cueing_bench import load_dataset

    t = np.arange(0, 3, 0.01)
    fz_down = -9.80665 - np.sin(t)
    down, up = tmp_path / "down.csv", tmp_path / "up.csv"
    pd.DataFrame({"t": t, "fy": 0.3 * t, "fz": fz_down}).to_csv(down, index=False)
    up.write_text("# axes: z-up\n" + pd.DataFrame(
        {"t": t, "fy": -0.3 * t, "fz": -fz_down}).to_csv(index=False))
    a, b = load_dataset(str(down)), load_dataset(str(up))
    assert np.allclose(a.f_mps2, b.f_mps2)
    assert np.allclose(a.heave_demand_mps2, np.sin(t))


@pytest.mark.parametrize("args, pattern", [
    (["--problem", "dt_s=1e300"], "dt_s must be"),
    (["--problem", "sim_dt_s=1e-9"], "sim_dt_s must be"),
    (["--problem", "pade_order=100"], "pade_order must be"),
    (["--problem", "quantize=no"], "quantize must be true or false"),
    (["--problem", "pade_order=1.5"], "pade_order must be an integer"),
    (["--budget-s", "inf"], "budget_s must be"),
    (["--jobs", "0"], "jobs must be"),
    (["--out", ""], "--out"),
    (["--algorithms", "lqr[nope]"], "declares no variant 'nope'"),
])
def test_invalid_options_never_touch_good_rows(tmp_path, args, pattern) -> None:
    out = tmp_path / "out"
    run(RunConfig(out=out, algorithms=["lqr"], datasets=["thesis_step"], report=False,
                  progress=False))
    before = (out / "results.csv").read_bytes()
    out_args = [] if "--out" in args else ["--out", str(out)]
    proc = _cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", *out_args, *args)
    _one_line_error(proc, pattern)
    assert (out / "results.csv").read_bytes() == before


@pytest.mark.parametrize("body, pattern", [
    ('algorithms = "lqr"\n', "algorithms must be a list of names"),
    ('jobs = "2"\n', "jobs must be an integer"),
    ('rerun = "no"\n', "rerun must be true or false"),
    ('budget_s = -1\n', "budget_s must be"),
    ('out = ""\n', "out must be a non-empty"),
    ('timeseries = "xml"\n', "timeseries must be one of"),
    ('[[variants]]\nname = "x"\nalgorithm = "lqr"\nparams = { Qx = 1 }\n',
     "unknown parameter"),
    ('colour = "red"\n', "unknown key(s) colour"),
])
def test_wrongly_typed_run_file_values_are_one_line_errors(tmp_path, body, pattern) -> None:
    cfg = tmp_path / "run.toml"
    cfg.write_text('datasets = ["thesis_step"]\n' + body)
    proc = _cli("run", "--config", str(cfg), "--out", str(tmp_path / "out"))
    _one_line_error(proc, pattern)
    assert str(cfg) in proc.stderr or "variant" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_unreadable_run_files_are_one_line_errors(tmp_path) -> None:
    latin = tmp_path / "latin.toml"
    latin.write_bytes('preset = "d\xe9faut"\n'.encode("latin-1"))
    _one_line_error(_cli("run", "--config", str(latin)), "not UTF-8")
    _one_line_error(_cli("run", "--config", str(tmp_path)), "not a regular file")


def test_an_unwritable_out_is_refused_before_the_first_row(tmp_path) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    _one_line_error(_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                         str(blocker)), "not a directory")
    _one_line_error(_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                         str(blocker / "sub")), "cannot write there")


def test_a_full_disk_stops_the_run_saying_what_was_saved(tmp_path, monkeypatch) -> None:
    import errno

    import cueing_bench.runs.store as store

    real = store.write_json
    calls = {"n": 0}

    def flaky(path, data):
        calls["n"] += 1
        if calls["n"] > 2:  # the meta write of the second row
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(store, "write_json", flaky)
    with pytest.raises(Exception, match=r"no space left on the device\); 1 rows of this run") \
            as info:
        run(RunConfig(out=tmp_path, **FAST))
    assert type(info.value).__name__ == "ResultsError"
    assert len(read_results(tmp_path)) == 1  # the table holds exactly the saved rows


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
    _one_line_error(_cli("compare", str(tmp_path / "good"), str(bad)), pattern)
    _one_line_error(_cli("report", str(bad)), pattern)


def test_file_names_from_names_stay_inside_the_out_directory(tmp_path) -> None:
    (tmp_path / "odd_mod.py").write_text(PLUGIN.format(what="odd", gain="0.01"))
    out = tmp_path / "out"
    proc = _cli("run", "--algorithms", "odd_mod:Gain", "--datasets", "thesis_step", "--out",
                str(out), "--no-report", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    files = list((out / "timeseries").iterdir())
    assert len(files) == 1 and ":" not in files[0].name
    assert files[0].resolve().parent == (out / "timeseries").resolve()


# -------------------------------------------------------------- installs and conventions
def test_output_files_follow_the_umask(tmp_path) -> None:
    for mask, mode in ((0o022, 0o644), (0o077, 0o600)):
        out = tmp_path / f"u{mask:o}"
        code = (f"import os; os.umask({mask}); from cueing_bench.runs.runner import run; "
                f"run(algorithms=['lqr'], datasets=['thesis_step'], out={str(out)!r}, "
                "report=False, progress=False)")
        subprocess.run([sys.executable, "-c", code], check=True)
        for name in ("results.csv", "results.meta.json"):
            assert (out / name).stat().st_mode & 0o777 == mode, (name, oct(mask))


def test_builtin_datasets_are_package_data() -> None:
    import importlib.resources

    from cueing_bench.data.catalog import DATA_PACKAGE, datasets_dir

    res = importlib.resources.files(DATA_PACKAGE) / "manifest.toml"
    assert res.is_file()
    assert (datasets_dir() / "manifest.toml").is_file()
    assert (importlib.resources.files(DATA_PACKAGE) / "trajectories").is_dir()


def test_module_class_resolves_from_its_own_folder_with_the_console_script(tmp_path) -> None:
    exe = shutil.which("cuebench") or str(Path(sys.executable).parent / "cuebench")
    (tmp_path / "here_mod.py").write_text(PLUGIN.format(what="here", gain="0.01"))
    proc = _cli("run", "--algorithms", "here_mod:Gain", "--datasets", "thesis_step", "--out",
                str(tmp_path / "out"), "--no-report", "-q", cwd=tmp_path, exe=exe)
    assert proc.returncode == 0, proc.stderr
    assert "[1/1]" not in proc.stderr  # -q: no progress lines
    missing = _cli("run", "--algorithms", "nowhere_mod:Gain", "--datasets", "thesis_step",
                   "--out", str(tmp_path / "o2"), cwd=tmp_path, exe=exe)
    _one_line_error(missing, "PYTHONPATH")


def test_version_option() -> None:
    from cueing_bench.results.provenance import suite_version

    proc = _cli("--version")
    assert proc.returncode == 0 and suite_version() in proc.stdout


class _CannedExecutor:
    """Yields precomputed outcomes, as an executor would (no processes)."""

    def __init__(self, outcomes) -> None:
        self.outcomes = outcomes

    def run(self, tasks):
        yield from ((t, self.outcomes[t.key]) for t in tasks)

    def describe(self) -> dict:
        return {"kind": "canned"}


@pytest.fixture(scope="module")
def canned_rows(tmp_path_factory):
    """The FAST run's plan and every row's outcome, computed once (no executor)."""
    from cueing_bench.runs.planning import plan_run
    from cueing_bench.runs.tasks import compute_row

    plan = plan_run(RunConfig(out=tmp_path_factory.mktemp("canned"), timeseries="none",
                              **FAST))
    return plan, {t.key: compute_row(t) for t in plan.tasks}


def test_rows_recorded_between_table_writes_reach_the_file_when_interrupted(
        tmp_path, monkeypatch, canned_rows) -> None:
    import cueing_bench.runs.store as store
    plan, outcomes = canned_rows
    monkeypatch.setattr(store, "SAVE_INTERVAL_S", 1e9)  # only the first row is written
    writes = {"n": 0}
    real_save = store.ResultsTable.save

    def counted(self) -> None:
        writes["n"] += 1
        real_save(self)

    monkeypatch.setattr(store.ResultsTable, "save", counted)

    def stop_after_three(n: int, task, outcome) -> None:
        if n == 3:
            raise KeyboardInterrupt

    with store.ResultsDir(tmp_path) as rd, pytest.raises(KeyboardInterrupt):
        rd.compute(plan.tasks, _CannedExecutor(outcomes), on_row=stop_after_three)
    assert writes["n"] == 2  # the first row, then the interrupt's flush; not one per row
    assert rd.saved == 3
    saved = read_results(tmp_path)
    assert len(saved) == 3
    assert set(saved["dataset"] + "/" + saved["algorithm"]) == {
        f"{t.dataset}/{t.algorithm}" for t in plan.tasks[:3]}
    meta = json.loads((tmp_path / "results.meta.json").read_text())
    for t in plan.tasks[:3]:  # every saved row has its metadata entry on disk
        assert t.problem_hash in meta["algorithms"][t.label]["problems"]


def test_a_failed_deferred_table_write_keeps_the_file_and_says_so(
        tmp_path, monkeypatch, canned_rows) -> None:
    import errno

    import cueing_bench.runs.store as store
    from cueing_bench.errors import ResultsError
    plan, outcomes = canned_rows
    monkeypatch.setattr(store, "SAVE_INTERVAL_S", 1e9)
    real_save = store.ResultsTable.save
    calls = {"n": 0}

    def full_disk_after_first(self) -> None:
        calls["n"] += 1
        if calls["n"] > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_save(self)

    monkeypatch.setattr(store.ResultsTable, "save", full_disk_after_first)
    with store.ResultsDir(tmp_path) as rd, pytest.raises(
            ResultsError, match=r"cannot save 3 finished row\(s\) \(no space left on the "
                                r"device\); 1 rows of this run were saved"):
        rd.compute(plan.tasks, _CannedExecutor(outcomes))
    assert len(read_results(tmp_path)) == 1
    assert len(rd.table.rows) == 1  # the unsaved rows are dropped from memory too


def test_a_failed_metadata_write_saves_the_rows_before_it_and_counts_them(
        tmp_path, monkeypatch, canned_rows) -> None:
    import errno

    import cueing_bench.runs.store as store
    from cueing_bench.errors import ResultsError
    plan, outcomes = canned_rows
    monkeypatch.setattr(store, "SAVE_INTERVAL_S", 1e9)  # rows 2 and 3 wait in memory
    fresh = iter(range(10**6))  # every row's entry counts as changed: one write per row
    monkeypatch.setattr(store, "_fingerprint", lambda entry: str(next(fresh)))
    real = store.write_json
    calls = {"n": 0}

    def flaky(path, data):
        calls["n"] += 1
        if calls["n"] > 4:  # the run's description, rows 1-3; then row 4's entry
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(store, "write_json", flaky)
    with store.ResultsDir(tmp_path) as rd, pytest.raises(
            ResultsError, match=r"no space left on the device\); 3 rows of this run were "
                                r"saved"):
        rd.describe_run(_CannedExecutor(outcomes), jobs=1, timing_repeats=1,
                        timeseries="none", problems=[plan.problem],
                        datasets=plan.datasets, code_hashes=plan.code_hashes)
        rd.compute(plan.tasks, _CannedExecutor(outcomes))
    assert len(read_results(tmp_path)) == 3
