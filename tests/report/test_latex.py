"""LaTeX tables that drop into a paper (issue 27, item 4): a compact ``leaderboard.tex``
for one column of a two-column article and ``leaderboard_full.tex`` beside it; booktabs,
numbers right-aligned, intervals as ``[a, b]``. Compiled when a LaTeX engine is present,
checked for structure always (from the committed baseline's leaderboard)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from cueing_bench.report.tables import write_latex_tables
from cueing_bench.results.table import read_results

BASELINE = Path(__file__).resolve().parents[2] / "reports" / "baseline"
_NUM = r"-?[0-9.]+(?:e[+-]?[0-9]+)?"


@pytest.fixture(scope="module")
def tables(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("latex")
    for name in ("results.csv", "results.meta.json", "leaderboard.json"):
        shutil.copyfile(BASELINE / name, d / name)
    lb = json.loads((d / "leaderboard.json").read_text())
    write_latex_tables(d, read_results(d), lb)
    return d / "tables"


def _body(tex: str) -> tuple[str, list[list[str]]]:
    spec = re.search(r"\\begin\{tabular\}\{([lcr]+)\}", tex)
    assert spec, tex
    body = tex.split("\\midrule", 1)[1].split("\\bottomrule", 1)[0]
    rows = [[c.strip() for c in ln.rstrip("\\ ").split("&")]
            for ln in body.strip().splitlines() if ln.strip()]
    return spec.group(1), rows


def test_the_compact_leaderboard_fits_one_column(tables) -> None:
    tex = (tables / "leaderboard.tex").read_text()
    for rule in ("\\toprule", "\\midrule", "\\bottomrule"):
        assert tex.count(rule) == 1, rule
    spec, rows = _body(tex)
    assert spec[0] == "l" and set(spec[1:]) == {"r"}  # the algorithm, then numbers
    assert 2 <= len(spec) <= 5  # the headline and at most three group scores
    lb = json.loads((BASELINE / "leaderboard.json").read_text())
    assert len(rows) == len(lb["ranking"])
    for row, entry in zip(rows, lb["ranking"], strict=True):
        assert re.fullmatch(rf"{_NUM} \[{_NUM}, {_NUM}\]", row[1]), row[1]
        lo, hi = entry["score_ci95"]
        assert row[1].endswith(f"[{lo:.3g}, {hi:.3g}]")
        assert all(re.fullmatch(_NUM, c) or c == "-" for c in row[2:]), row
    # one column of a two-column article holds about 50 characters of 9 pt text
    assert max(len(" ".join(r)) for r in rows) <= 50


def test_the_full_table_writes_intervals_with_brackets(tables) -> None:
    tex = (tables / "leaderboard_full.tex").read_text()
    spec, rows = _body(tex)
    assert spec.startswith("ll") and set(spec[2:]) == {"r"}
    cells = [c for r in rows for c in r]
    assert not any(re.fullmatch(rf"{_NUM}-{_NUM}", c) for c in cells)  # no "0.02-0.5"
    assert any(re.fullmatch(rf"\[{_NUM}, {_NUM}\]", c) for c in cells)


def test_both_tables_compile_in_a_two_column_article(tables, tmp_path) -> None:
    engine = next((e for e in ("pdflatex", "lualatex", "xelatex") if shutil.which(e)), None)
    if engine is None:
        pytest.skip("no LaTeX engine here (the structure tests above still ran)")
    for name in ("leaderboard", "leaderboard_full"):
        doc = tmp_path / f"{name}_doc.tex"
        body = (tables / f"{name}.tex").read_text()
        if name == "leaderboard_full":
            body = body.replace("\\begin{table}", "\\begin{table*}").replace(
                "\\end{table}", "\\end{table*}")
        doc.write_text("\\documentclass[twocolumn,10pt]{article}\\usepackage{booktabs}"
                       f"\\begin{{document}}{body}\\end{{document}}\n")
        proc = subprocess.run([engine, "-interaction=nonstopmode", doc.name], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout[-2000:]
        if name == "leaderboard":
            assert "Overfull \\hbox" not in proc.stdout, proc.stdout[-2000:]
