"""README promise: bad input is one line and exit 2, with no traceback and no partial
results file."""

from __future__ import annotations

import pytest
from cueing_bench.runs.runner import RunConfig, run
from helpers import assert_one_line_error, run_cli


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
    proc = run_cli("run", "--algorithms", "lqr", "--dataset-file", str(f), "--out", str(out))
    assert_one_line_error(proc, pattern)
    assert str(f) in proc.stderr
    assert not out.exists()


def test_a_device_is_not_a_dataset(tmp_path) -> None:
    proc = run_cli("run", "--algorithms", "lqr", "--dataset-file", "/dev/zero", "--out",
                str(tmp_path / "out"))
    assert_one_line_error(proc, "not a regular file")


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
    proc = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", *out_args, *args)
    assert_one_line_error(proc, pattern)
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
    proc = run_cli("run", "--config", str(cfg), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, pattern)
    assert str(cfg) in proc.stderr or "variant" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_unreadable_run_files_are_one_line_errors(tmp_path) -> None:
    latin = tmp_path / "latin.toml"
    latin.write_bytes('preset = "d\xe9faut"\n'.encode("latin-1"))
    assert_one_line_error(run_cli("run", "--config", str(latin)), "not UTF-8")
    assert_one_line_error(run_cli("run", "--config", str(tmp_path)), "not a regular file")


def test_an_unwritable_out_is_refused_before_the_first_row(tmp_path) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    base = ("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out")
    assert_one_line_error(run_cli(*base, str(blocker)), "not a directory")
    assert_one_line_error(run_cli(*base, str(blocker / "sub")), "cannot write there")
