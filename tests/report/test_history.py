"""The leaderboard history: ``cuebench history add|show|plot`` over three runs of
different commits, the append-only store, and bad stores and inputs as one line."""

from __future__ import annotations

import csv
import io
import json
import shutil
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from cueing_bench.cli import main
from cueing_bench.errors import ResultsError
from cueing_bench.report.history_table import interval_text
from cueing_bench.results.history import (
    APPLICATION_ID,
    SCHEMA_VERSION,
    add_run,
    read_history,
)
from history_runs import make_runs

ADD_ORDER = ("r2", "r1", "r3")  # not the date order: show sorts by date


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    return make_runs(tmp_path_factory.mktemp("history_runs"))


@pytest.fixture(scope="module")
def store(runs, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("history_store") / "reports" / "history.sqlite"
    for name in ADD_ORDER:
        extra = ["--release", "v0.2.0-final"] if name == "r1" else []
        assert main(["history", "add", str(runs[name]), "--store", str(path), *extra]) == 0
    return path


def _lb(d: Path) -> dict:
    return json.loads((d / "leaderboard.json").read_text())


def _headline(d: Path, label: str) -> dict:
    return next(e for e in _lb(d)["ranking"] if e["label"] == label)


def _one_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("cuebench "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_show_lists_the_entries_in_date_order_with_the_leaderboards_values(
        runs, store, capsys) -> None:
    capsys.readouterr()
    assert main(["history", "show", "--store", str(store)]) == 0
    md = capsys.readouterr().out
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("| #")]
    assert len(rows) == 3
    assert "| lqr | none |" in md
    for n, (row, name) in enumerate(zip(rows, ("r1", "r2", "r3"), strict=True), start=1):
        cells = [c.strip() for c in row.strip("|").split("|")]
        meta = json.loads((runs[name] / "results.meta.json").read_text())
        assert cells[0] == str(n) and cells[2] == meta["code_version"]
        assert cells[3] == meta["git"]["commit"][:7] + ("+dirty" if meta["git"]["dirty"] else "")
        for col, label in ((5, "lqr"), (6, "none")):
            e = _headline(runs[name], label)
            assert cells[col] == interval_text((e["sgm_cue_nrmse"], *e["sgm_ci95"])), (name,
                                                                                      label)
    # releases: r1 by --release, r3 by default (bare suite version, clean); r2 is dirty
    assert [c.strip() for c in rows[0].split("|")][5] == "v0.2.0-final"
    assert [c.strip() for c in rows[1].split("|")][5] == ""
    assert [c.strip() for c in rows[2].split("|")][5] == "0.3.0"
    assert "2026-02-05 09:00:00" in rows[1]  # the date in UTC


def test_show_json_and_csv_carry_the_exact_values(runs, store, capsys) -> None:
    capsys.readouterr()
    assert main(["history", "show", "--store", str(store), "--format", "json",
                 "--metric", "score"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [e["suite_version"] for e in data["entries"]] == ["0.2.0", "0.2.1", "0.3.0"]
    for entry, name in zip(data["entries"], ("r1", "r2", "r3"), strict=True):
        lb = _lb(runs[name])
        assert entry["results_hash"] == lb["results_hash"]
        assert entry["packages"]["numpy"] == np.__version__
        for label in ("lqr", "none"):
            e = _headline(runs[name], label)
            got = entry["values"]["default"][label]
            assert got == {"value": e["score"], "ci95": e["score_ci95"]}
    assert main(["history", "show", "--store", str(store), "--format", "csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["commit"][0] for r in table] == ["a", "b", "c"]
    for r, name in zip(table, ("r1", "r2", "r3"), strict=True):
        e = _headline(runs[name], "lqr")
        assert float(r["lqr"]) == e["sgm_cue_nrmse"]
        assert [float(r["lqr_lo"]), float(r["lqr_hi"])] == e["sgm_ci95"]
    # the three leaderboards differ (the perturbed lqr column)
    assert len({r["lqr"] for r in table}) == 3


def test_the_store_keeps_groups_classes_and_versions(runs, store) -> None:
    history = read_history(store)
    assert [e.commit[0] for e in history.entries] == ["a", "b", "c"]
    assert [e.dirty for e in history.entries] == [False, True, False]
    lb = _headline(runs["r2"], "lqr")
    by_scope = {(s.scope, s.scope_name): s for s in history.scores
                if s.entry_id == history.entries[1].id and s.label == "lqr"}
    for group, v in lb["groups"].items():
        s = by_scope[("group", group)]
        assert (s.sgm, s.sgm_lo, s.sgm_hi) == (v["sgm"], *v["sgm_ci95"])
        assert s.n_datasets == v["n_datasets"] and s.rank == v["rank"]
    assert {k for k in by_scope if k[0] == "class"} == {("class", c) for c in lb["classes"]}
    with sqlite3.connect(store) as conn:
        assert conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION


def test_the_store_is_append_only(store, tmp_path) -> None:
    copy = tmp_path / "copy.sqlite"
    shutil.copy(store, copy)
    conn = sqlite3.connect(copy)
    try:
        for sql in ("UPDATE entries SET release_tag = 'x'", "DELETE FROM scores",
                    "DELETE FROM entries", "UPDATE store_info SET value = '9'"):
            with pytest.raises(sqlite3.DatabaseError, match="append-only"):
                conn.execute(sql)
    finally:
        conn.close()


def test_the_same_results_twice_are_refused_and_the_store_is_unchanged(runs, store,
                                                                       capsys) -> None:
    before = store.read_bytes()
    capsys.readouterr()
    assert main(["history", "add", str(runs["r1"]), "--store", str(store)]) == 2
    _one_line(capsys, "already in", "nothing added")
    assert store.read_bytes() == before


def test_plot_writes_a_figure_that_is_not_blank(store, tmp_path) -> None:
    from PIL import Image

    png = tmp_path / "trend.png"
    assert main(["history", "plot", "--store", str(store), "--out", str(png)]) == 0
    pixels = np.asarray(Image.open(png).convert("L"), dtype=float)
    assert pixels.std() > 10.0 and (pixels < 128).mean() > 0.005
    # a curve in each algorithm's colour
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    lqr_blue = np.array([0x1F, 0x77, 0xB4])
    assert (np.abs(rgb - lqr_blue).sum(axis=2) < 30).sum() > 50
    svg = tmp_path / "trend.svg"
    assert main(["history", "plot", "--store", str(store), "--out", str(svg)]) == 0
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "0.3.0" in text  # the release label


def test_concurrent_adds_all_land(runs, tmp_path) -> None:
    path = tmp_path / "concurrent.sqlite"
    lb = _lb(runs["r1"])
    errors: list[BaseException] = []

    def add(k: int) -> None:
        try:
            add_run(path, runs["r1"], {**lb, "results_hash": f"{k:064x}"})
        except BaseException as exc:  # pragma: no cover (reported below)
            errors.append(exc)

    threads = [threading.Thread(target=add, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    history = read_history(path)
    assert sorted(e.results_hash for e in history.entries) == [f"{k:064x}" for k in range(8)]
    assert len(history.scores) == 8 * len([s for s in history.scores
                                           if s.entry_id == history.entries[0].id])


def test_an_interrupted_add_is_rolled_back_by_the_next_add(runs, store, tmp_path) -> None:
    path = tmp_path / "h.sqlite"
    shutil.copy(store, path)
    writer = ("import sqlite3, os, sys\n"
              "c = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
              "c.execute('PRAGMA cache_size=1'); c.execute('BEGIN IMMEDIATE')\n"
              "for k in range(3000):\n"
              "    c.execute('INSERT INTO packages VALUES (1, ?, ?)', (f'p{k}' * 20, 'x' * 200))\n"
              "os._exit(0)\n")  # killed inside its transaction: a hot journal is left
    subprocess.run([sys.executable, "-c", writer, str(path)], check=True)
    assert (tmp_path / "h.sqlite-journal").stat().st_size > 0
    with pytest.raises(ResultsError, match="interrupted add"):
        read_history(path)
    lb = _lb(runs["r1"])
    add_run(path, runs["r1"], {**lb, "results_hash": "f" * 64})
    history = read_history(path)
    assert len(history.entries) == 4 and not (tmp_path / "h.sqlite-journal").exists()
    assert history.entries[0].packages == read_history(store).entries[0].packages


# ---------------------------------------------------------------------- bad input
def _foreign(path: Path) -> None:
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE things (x)")
    conn.commit()
    conn.close()


def _truncated(store: Path):
    def make(path: Path) -> None:
        data = store.read_bytes()
        path.write_bytes(data[:4096] + b"\x00garbage" * 200)
    return make


@pytest.mark.parametrize("kind", ["text", "foreign", "truncated", "directory"])
@pytest.mark.parametrize("action", ["add", "show", "plot"])
def test_a_bad_store_is_one_line_exit_2_and_left_unchanged(runs, store, tmp_path, capsys,
                                                           kind, action) -> None:
    bad = tmp_path / "history.sqlite"
    if kind == "text":
        bad.write_text("not a database\n" * 20)
    elif kind == "foreign":
        _foreign(bad)
    elif kind == "truncated":
        _truncated(store)(bad)
    else:
        bad.mkdir()
    before = None if kind == "directory" else bad.read_bytes()
    args = {"add": ["history", "add", str(runs["r1"])], "show": ["history", "show"],
            "plot": ["history", "plot", "--out", str(tmp_path / "p.png")]}[action]
    capsys.readouterr()
    assert main([*args, "--store", str(bad)]) == 2
    line = _one_line(capsys, str(bad))
    assert any(w in line for w in ("not a", "damaged")), line
    if before is not None:
        assert bad.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["history.sqlite"]


@pytest.mark.parametrize("make", ["empty", "missing", "meta_only"])
def test_adding_a_directory_without_results_is_one_line(runs, tmp_path, capsys,
                                                        make) -> None:
    d = tmp_path / "results"
    if make != "missing":
        d.mkdir()
    if make == "meta_only":
        shutil.copy(runs["r1"] / "results.meta.json", d)
    path = tmp_path / "h.sqlite"
    capsys.readouterr()
    assert main(["history", "add", str(d), "--store", str(path)]) == 2
    _one_line(capsys, str(d))
    assert not path.exists()


def test_a_missing_store_and_a_bad_metric_or_suffix_are_one_line(store, tmp_path,
                                                                 capsys) -> None:
    capsys.readouterr()
    assert main(["history", "show", "--store", str(tmp_path / "none.sqlite")]) == 2
    _one_line(capsys, "no history store")
    assert main(["history", "plot", "--store", str(store), "--out",
                 str(tmp_path / "p.gif")]) == 2
    _one_line(capsys, ".png")
    assert not (tmp_path / "none.sqlite").exists()


def test_a_leaderboard_without_a_ranking_is_refused(runs, tmp_path) -> None:
    with pytest.raises(ResultsError, match="ranking"):
        add_run(tmp_path / "h.sqlite", runs["r1"], {"results_hash": "x" * 64, "ranking": []})
    assert not (tmp_path / "h.sqlite").exists()


def test_commit_keys_the_entry_by_the_users_repository(runs, tmp_path) -> None:
    """A suite installed from a wheel records no commit; --commit gives the repository's."""
    path = tmp_path / "h.sqlite"
    assert main(["history", "add", str(runs["r1"]), "--store", str(path),
                 "--commit", "d" * 40]) == 0
    assert [e.commit for e in read_history(path).entries] == ["d" * 40]
