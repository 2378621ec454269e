"""README promise: bad input is one line (issue 25, class 7): units that contradict the
magnitudes, metadata behind a byte-order mark or holding a Unicode line separator,
duplicate columns, names that readers mangle, a path that is also a built-in name,
options (a boolean for a number, a dotted plugin module, a FIFO, a bad choice) and
report inputs (a figures path that is a file, a damaged time series)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from cueing_bench.data.catalog import load_file
from cueing_bench.errors import DatasetError
from cueing_bench.results.table import read_results
from helpers import assert_only_line_error, run_cli


def _flight(path: Path, *, scale: float = 1.0, head: str = "", header: str = "t,fz",
            extra: str = "") -> Path:
    t = np.arange(0.0, 4.0, 0.01)
    fz = (-9.81 - 2.0 * (t > 1.0)) * scale
    rows = "".join(f"{a:.2f},{b:.6g}{extra}\n" for a, b in zip(t, fz, strict=True))
    path.write_text(head + header + "\n" + rows, encoding="utf-8")
    return path


@pytest.mark.parametrize("scale, head, found", [
    (1 / 9.81, "", "look like g, declare '# units: g'"),          # g values, no units line
    (1 / 9.81, "# units: m/s^2\n", "look like g"),                # g values declared m/s^2
    (1.0, "# units: g\n", "look like m/s^2, declare '# units: m/s^2'"),  # m/s^2 declared g
])
def test_units_that_contradict_the_magnitudes_are_refused(tmp_path, scale, head,
                                                          found) -> None:
    with pytest.raises(DatasetError, match="column fz has a median") as err:
        load_file(_flight(tmp_path / "f.csv", scale=scale, head=head))
    assert found in str(err.value)


def test_the_right_units_load(tmp_path) -> None:
    g = load_file(_flight(tmp_path / "g.csv", scale=1 / 9.80665, head="# units: g\n"))
    m = load_file(_flight(tmp_path / "m.csv"))
    assert np.allclose(g.f_mps2[:, 2], m.f_mps2[:, 2], rtol=1e-5)


def test_metadata_behind_a_bom_or_with_a_line_separator_is_read(tmp_path) -> None:
    p = _flight(tmp_path / "bom.csv", scale=1 / 9.80665, head="# units: g\n")
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert load_file(p).f_mps2[0, 2] == pytest.approx(-9.81, rel=1e-4)  # g, read as g
    q = _flight(tmp_path / "sep.csv", head="# source: flight\u2028test rig\n# kind: step\n")
    ds = load_file(q)
    assert ds.kind == "step" and ds.metadata["source"] == "flight\u2028test rig"
    assert len(ds.t_s) == 400


def test_duplicate_columns_are_refused(tmp_path) -> None:
    p = _flight(tmp_path / "dup.csv", header="t,fz,fz", extra=",-1.0")
    with pytest.raises(DatasetError, match="column 'fz' appears twice"):
        load_file(p)


def test_a_dataset_named_na_survives_the_next_run_and_compare(tmp_path) -> None:
    f = _flight(tmp_path / "NA.csv")
    out = tmp_path / "run"
    args = ["run", "--algorithms", "lqr", "--dataset-file", str(f), "--out", str(out),
            "--no-report", "-q", "--jobs", "1"]
    assert run_cli(*args).returncode == 0
    assert read_results(out)["dataset"].tolist() == ["NA"]
    again = run_cli(*args)
    assert again.returncode == 0 and "(0 run, 1 unchanged" in again.stdout, again.stderr
    assert run_cli("compare", str(out), str(out)).returncode == 0


def test_a_name_too_long_for_a_file_name_is_one_line(tmp_path) -> None:
    f = _flight(tmp_path / "long.csv", head=f"# name: {'x' * 300}\n")
    proc = run_cli("run", "--algorithms", "lqr", "--dataset-file", str(f), "--out",
                   str(tmp_path / "run"), "--no-report")
    assert_only_line_error(proc, "longer than 120")


@pytest.mark.parametrize("name", ["Überflug été", "飞行✈Δ-测试"])
def test_a_unicode_dataset_name_is_in_the_report(tmp_path, name) -> None:
    """The name is in the tables, its section and its own contents anchor (letters kept:
    two CJK names no longer both become ``#dataset``), and a font without its glyphs
    costs one line on stderr, not a warning per character and figure."""
    f = _flight(tmp_path / "u.csv", head=f"# name: {name}\n")
    out = tmp_path / "run"
    proc = run_cli("run", "--algorithms", "lqr", "--dataset-file", str(f), "--out", str(out),
                   "-q", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    text = (out / "report.md").read_text(encoding="utf-8")
    assert f"| {name} |" in text
    assert f"### Dataset {name}" in text
    letters = "".join(ch for ch in name.lower() if ch.isalnum())
    anchor = next(line for line in text.splitlines() if f"[Dataset {name}](#" in line)
    assert "".join(ch for ch in anchor.split("](#")[1] if ch.isalnum()) == "dataset" + letters
    assert "UserWarning" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 1, proc.stderr


def test_dataset_file_is_a_path_even_where_a_builtin_has_its_name(tmp_path) -> None:
    f = _flight(tmp_path / "thesis_step", head="# name: thesis_step\n")
    out = tmp_path / "run"
    proc = run_cli("run", "--algorithms", "none", "--dataset-file", "thesis_step", "--out",
                   str(out), "--no-report", "-q", "--jobs", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = read_results(out)
    from cueing_bench.data.catalog import load_dataset

    assert res["dataset_hash"].iloc[0] == load_file(f).content_hash()
    assert res["dataset_hash"].iloc[0] != load_dataset("thesis_step").content_hash()


@pytest.mark.parametrize("param, message", [
    ("lqr.Q=true", "parameter Q must be a number (default"),
    ("cueing_bench_dummy.broken:Good.gain=nope", "gain"),
])
def test_param_values_and_dotted_plugin_modules(tmp_path, param, message) -> None:
    algo = param.rsplit(".", 1)[0]
    proc = run_cli("run", "--algorithms", algo, "--datasets", "thesis_step", "--param", param,
                   "--out", str(tmp_path / "run"), "--no-report", "--jobs", "1")
    if "nope" in param:  # parsed as module:Class . gain: the plugin's own value check
        assert "expected ALGO.KEY=VALUE" not in proc.stderr
        assert "not in the run" not in proc.stderr
        return
    assert_only_line_error(proc, message)


def test_a_dotted_plugin_param_reaches_the_plugin(tmp_path) -> None:
    out = tmp_path / "run"
    proc = run_cli("run", "--algorithms", "cueing_bench_dummy.broken:Good", "--datasets",
                   "thesis_step", "--param", "cueing_bench_dummy.broken:Good.gain=2.0",
                   "--out", str(out), "--no-report", "-q", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    import json

    meta = json.loads((out / "results.meta.json").read_text())
    (entry,) = meta["algorithms"]["cueing_bench_dummy.broken:Good"]["problems"].values()
    assert entry["params"]["gain"] == 2.0


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_as_the_cam_table_is_one_line(tmp_path) -> None:
    fifo = tmp_path / "cam.csv"
    os.mkfifo(fifo)
    proc = run_cli("run", "--algorithms", "none", "--datasets", "thesis_step", "--problem",
                   f"cam_csv={fifo}", "--out", str(tmp_path / "run"), "--no-report")
    assert_only_line_error(proc, "not a regular file")


def test_a_bad_choice_is_one_line(tmp_path) -> None:
    proc = run_cli("run", "--timeseries", "gif", "--out", str(tmp_path / "run"))
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "invalid choice: 'gif'" in lines[0] and lines[0].startswith("cuebench run")


@pytest.fixture(scope="module")
def ts_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ts") / "run"
    assert run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                   str(out), "--no-report", "-q", "--jobs", "1").returncode == 0
    return out


def test_a_figures_path_that_is_a_file_is_one_line(ts_run, tmp_path) -> None:
    out = tmp_path / "run"
    shutil.copytree(ts_run, out)
    (out / "figures").write_text("not a folder")
    assert_only_line_error(run_cli("report", str(out)), "figures: exists and is not a "
                                                        "directory")


def test_a_damaged_time_series_is_one_line(ts_run, tmp_path) -> None:
    out = tmp_path / "run"
    shutil.copytree(ts_run, out)
    (ts,) = (out / "timeseries").iterdir()
    ts.write_bytes(b"PAR1" + b"\x00" * 64)
    assert_only_line_error(run_cli("report", str(out)), "unreadable time series")
