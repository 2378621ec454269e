"""Issue 25, class 6: every subcommand, given minimal valid inputs, ends in one line on
stderr and exit 1 when standard output is a full device (``> /dev/full``), and silently
with exit 141 when its reader closed the pipe (``| head``); never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import run_cli

FULL = Path("/dev/full")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("stdout")
    run = d / "run"
    proc = run_cli("run", "--algorithms", "lqr,none", "--datasets", "thesis_step", "--out",
                   str(run), "-q", "--jobs", "1", "--timeseries", "none")
    assert proc.returncode == 0, proc.stderr
    (d / "sweep.toml").write_text(f'out = "{d / "sweep"}"\ndatasets = ["thesis_step"]\n'
                                  '[[sweep]]\nalgorithm = "lqr"\ngrid = { Q = [5.5e6] }\n')
    (d / "tune.toml").write_text(f'out = "{d / "tune"}"\nalgorithms = ["lqr"]\ntrials = 1\n'
                                 'jobs = 1\ntrain = ["thesis_step"]\ntest = ["step_8mps2"]\n')
    store = d / "history.sqlite"
    assert run_cli("history", "add", str(run), "--store", str(store),
                   "--no-release").returncode == 0
    return {"d": d, "run": run, "store": store}


def _commands(i: dict[str, Path], tag: str) -> dict[str, list[str]]:
    d, run = i["d"], i["run"]
    return {
        "list": ["list"], "datasets": ["datasets"], "cite": ["cite"],
        "run": ["run", "--algorithms", "none", "--datasets", "thesis_step", "--out",
                str(d / f"run_{tag}"), "-q", "--jobs", "1", "--no-report"],
        "report": ["report", str(run)],
        "design": ["design", "lqr"],
        "sweep": ["sweep", str(d / "sweep.toml"), "-q", "--out", str(d / f"sweep_{tag}")],
        "tune": ["tune", str(d / "tune.toml"), "-q", "--out", str(d / f"tune_{tag}")],
        "check": ["check", "none"],
        "compare": ["compare", str(run), str(run)],
        "baseline": ["baseline", str(run), "--to", str(d / f"baseline_{tag}")],
        "history show": ["history", "show", "--store", str(i["store"])],
        "site": ["site", str(d / f"site_{tag}"), "--store", str(i["store"])],
    }


COMMANDS = ["list", "datasets", "cite", "run", "report", "design", "sweep", "tune", "check",
            "compare", "baseline", "history show", "site"]


@pytest.mark.parametrize("name", COMMANDS)
def test_a_full_stdout_is_one_line_and_exit_1(inputs, name) -> None:
    if not FULL.exists():
        pytest.skip("no /dev/full on this system")
    args = _commands(inputs, "full")[name]
    with FULL.open("w") as full:
        proc = subprocess.run([sys.executable, "-m", "cueing_bench", *args], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=600)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert lines[-1].startswith("cuebench") and "cannot write to standard output" in \
        lines[-1], proc.stderr


@pytest.mark.parametrize("name", COMMANDS)
def test_a_closed_pipe_is_silent_and_exit_141(inputs, name) -> None:
    args = _commands(inputs, "pipe")[name]
    r, w = os.pipe()
    os.close(r)  # the reader is gone before anything is written
    try:
        proc = subprocess.run([sys.executable, "-m", "cueing_bench", *args], stdout=w,
                              stderr=subprocess.PIPE, text=True, timeout=600)
    finally:
        os.close(w)
    assert proc.returncode == 141, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr


def test_a_baseline_onto_a_dangling_symlink_is_one_line(inputs, tmp_path) -> None:
    from helpers import assert_only_line_error

    link = tmp_path / "base"
    link.symlink_to(tmp_path / "nowhere")
    proc = run_cli("baseline", str(inputs["run"]), "--to", str(link))
    assert_only_line_error(proc, "a dangling symbolic link")
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base"]  # nothing staged left


def test_a_plugin_raising_keyboardinterrupt_fails_its_row_without_a_traceback(tmp_path) -> None:
    from cueing_bench.results.table import read_results

    out = tmp_path / "run"
    proc = run_cli("run", "--algorithms", "cueing_bench_dummy.broken:InterruptsInStep,lqr",
                   "--datasets", "thesis_step", "--out", str(out), "--jobs", "1",
                   "--no-report")
    assert proc.returncode == 1, proc.stderr  # a row is not ok
    assert "Traceback" not in proc.stderr and "Process cuebench-worker" not in proc.stderr
    res = read_results(out).set_index("algorithm")
    row = res.loc["cueing_bench_dummy.broken:InterruptsInStep"]
    assert row["status"] == "error" and "raised KeyboardInterrupt" in row["message"]
    assert res.loc["lqr", "status"] == "ok"
