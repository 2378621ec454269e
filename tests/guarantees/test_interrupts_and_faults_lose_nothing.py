"""README promise: interrupts and faults lose nothing (Ctrl-C keeps every finished row,
hangs, exits and raising plugins stay in their rows, a locked directory, a full disk)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cueing_bench.results.lock import locked
from cueing_bench.results.table import read_results
from cueing_bench.runs.runner import RunConfig, run
from cueing_bench.scoring.metrics import QUALITY_COLUMNS
from helpers import FAST, assert_one_line_error, run_cli


def test_a_second_run_into_a_locked_directory_exits_2_naming_the_holder(tmp_path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with locked(out):
        proc = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                    str(out), "--no-report")
    assert_one_line_error(proc, "another cuebench run")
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
    bad = run_cli("run", "--algorithms", "cueing_bench_dummy.faulty:ReturnsNaN", "--datasets",
               "thesis_step", "--out", str(tmp_path), "--no-report")
    assert bad.returncode == 1
    good = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                str(tmp_path), "--no-report")
    assert good.returncode == 0, good.stderr
    assert len(read_results(tmp_path)) == 2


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
    proc = run_cli("run", *_SIGINT_RUN, "--out", str(out))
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
    proc = run_cli("run", "--algorithms", algos, "--datasets", "thesis_step", "--out",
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
    proc = run_cli("run", "--algorithms", "mutant:Plain,mutant:Mutant", "--datasets",
                "thesis_step", "--out", str(tmp_path / "out"), "--no-report", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = read_results(tmp_path / "out").set_index("algorithm")
    for col in QUALITY_COLUMNS:
        a, b = res.loc["mutant:Plain", col], res.loc["mutant:Mutant", col]
        assert (pd.isna(a) and pd.isna(b)) or a == b, col
    meta = json.loads((tmp_path / "out" / "results.meta.json").read_text())
    (desc,) = meta["problems"].values()
    assert desc["dt_s"] == 0.01 and desc["mass_kg"] == 70.0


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
    # the metadata (each row's entry) is written before the table at every save: one
    # save per row here, every row's entry changed
    monkeypatch.setattr(store, "SAVE_INTERVAL_S", 0.0)
    monkeypatch.setattr(store, "SAVE_COST_FACTOR", 0.0)
    monkeypatch.setattr(store, "_same_entry", lambda new, old: False)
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


def test_an_import_interrupted_by_ctrl_c_counts_as_the_interrupt(tmp_path,
                                                                 monkeypatch) -> None:
    from cueing_bench.registry import caused_by_interrupt, import_target

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise ImportError("initialization failed") from ki  # a C extension's import
    except ImportError as exc:
        assert caused_by_interrupt(exc)
    assert not caused_by_interrupt(ImportError("no module named x"))
    # an algorithm module whose import is interrupted so: the interrupt, never the
    # one-line "cannot import module" error (which would exit 2 and let a half-imported
    # C extension crash the interpreter's shutdown)
    (tmp_path / "ctrl_c_mod.py").write_text(
        "try:\n    raise KeyboardInterrupt\nexcept KeyboardInterrupt as ki:\n"
        "    raise ImportError('initialization failed') from ki\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(KeyboardInterrupt):
        import_target("ctrl_c_mod:Thing", what="algorithm 'x'", error=ValueError)
    (tmp_path / "broken_mod.py").write_text("raise ImportError('really broken')\n")
    with pytest.raises(ValueError, match="cannot import module 'broken_mod'"):
        import_target("broken_mod:Thing", what="algorithm 'x'", error=ValueError)


def test_ctrl_c_while_the_kernel_compiles_is_raised_after_it(monkeypatch) -> None:
    """numba calls back into Python from C while it compiles and caches: a Ctrl-C there
    would be swallowed and printed; the runner holds it until the compile is done."""
    import os
    import signal as sig

    from cueing_bench.runs import runner

    done = []

    def compile_with_a_ctrl_c(**kwargs: object) -> None:
        os.kill(os.getpid(), sig.SIGINT)  # delivered in the middle of the "compile"
        done.append("compiled")

    monkeypatch.setattr(runner.flap_kernel, "compile_notice", compile_with_a_ctrl_c)
    from cueing_bench.runs.config import RunConfig

    with pytest.raises(KeyboardInterrupt):
        runner.make_executor(RunConfig(algorithms=["none"], datasets=["thesis_step"]))
    assert done == ["compiled"]  # the compile ran to its end first
    assert sig.getsignal(sig.SIGINT) is sig.default_int_handler


def test_a_ctrl_c_that_surfaces_as_another_error_is_the_interrupt() -> None:
    """A Ctrl-C inside a module's import can surface as the error it interrupted (a
    dataclass's ``__set_name__`` re-raises it as RuntimeError): exit 130 and one line,
    never a traceback; an unrelated RuntimeError stays a traceback (a bug)."""
    code = ("import sys\n"
            "from cueing_bench import _entry\n"
            "import cueing_bench.cli as cli\n"
            "def boom():\n"
            "    try:\n"
            "        raise KeyboardInterrupt\n"
            "    except KeyboardInterrupt as ki:\n"
            "        raise RuntimeError(\"Error calling __set_name__\") from ki\n"
            "def bug():\n"
            "    raise RuntimeError('a bug')\n"
            "cli.main = boom if sys.argv[1] == 'ctrl_c' else bug\n"
            "sys.exit(_entry.main())\n")
    hit = subprocess.run([sys.executable, "-c", code, "ctrl_c"], capture_output=True,
                         text=True, timeout=120)
    assert hit.returncode == 130, hit.stderr
    assert "Traceback" not in hit.stderr and "interrupted" in hit.stderr
    assert len(hit.stderr.strip().splitlines()) == 1, hit.stderr
    bug = subprocess.run([sys.executable, "-c", code, "bug"], capture_output=True,
                         text=True, timeout=120)
    assert bug.returncode == 1 and "RuntimeError: a bug" in bug.stderr
