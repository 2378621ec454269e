"""Report, leaderboard, compare gate and the headless-browser check of report.html."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cueing_bench.report.leaderboard import shifted_geometric_mean
from cueing_bench.runs.runner import RunConfig, run
from helpers import headless_chromium


def _cli(*args: str) -> subprocess.CompletedProcess:
    """``cuebench ARGS`` in this process (compare, baseline and report start in a second
    here; the console script's own start-up and one-line errors are tested in
    tests/test_cli.py and tests/guarantees/)."""
    import contextlib
    import io

    from cueing_bench.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(["cuebench", *args], code, out.getvalue(),
                                       err.getvalue())


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    run(RunConfig(out=out, algorithms=["lqr", "classical", "mpc_osqp"],
                  datasets=["thesis_step", "sine_2hz"], progress=False))
    return out


def test_shifted_geometric_mean_is_analytic() -> None:
    assert shifted_geometric_mean([0.09, 0.99]) == pytest.approx(math.sqrt(0.1 * 1.0) - 0.01)
    assert shifted_geometric_mean([0.5, 0.5]) == pytest.approx(0.5)


def test_run_writes_every_report_file(run_dir) -> None:
    for name in ("results.csv", "results.meta.json", "report.md", "report.html",
                 "leaderboard.json"):
        assert (run_dir / name).exists(), name
    figs = {p.name for p in (run_dir / "figures").glob("*.png")}
    for expected in ("heatmap_cue_nrmse.png", "step_time.png", "bode_lqr.png",
                     "sensed_thesis_step.png", "error_thesis_step.png",
                     "flap_thesis_step.png", "response_sine_2hz.png"):
        assert expected in figs
    lb = json.loads((run_dir / "leaderboard.json").read_text())
    scores = [e["score"] for e in lb["ranking"]]
    assert min(scores) == pytest.approx(1.0) and scores == sorted(scores)
    # the score is the SGM of this algorithm's rows over the best one's
    res = pd.read_csv(run_dir / "results.csv")
    res = res[res["nothing_to_cue"] != 1.0]  # left out of the headline (SPEC 12.2)
    sgm = {a: shifted_geometric_mean(g["cue_nrmse"]) for a, g in res.groupby("algorithm")}
    best = min(sgm.values())
    for e in lb["ranking"]:
        assert e["score"] == pytest.approx(sgm[e["algorithm"]] / best)
    md = (run_dir / "report.md").read_text()
    for section in ("## Leaderboard", "## Problem settings", "### sensed_nrmse",
                    "## Known limitations", "git commit", "CPU", "## Studies of record",
                    "reports/studies/limit_cycles.md"):
        assert section in md
    # the studies of record stand apart from the run's own findings: after its metrics
    assert md.index("## Studies of record") > md.index("### sensed_nrmse")


def test_report_rebuilds_identically_from_files(run_dir, tmp_path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    for name in ("report.md", "report.html", "leaderboard.json"):
        (copy / name).unlink()
    shutil.rmtree(copy / "figures")
    proc = _cli("report", str(copy))
    assert proc.returncode == 0, proc.stderr
    assert (copy / "report.md").read_text() == (run_dir / "report.md").read_text()
    assert (copy / "leaderboard.json").read_text() == (run_dir / "leaderboard.json").read_text()


def test_timeseries_none_skips_figures_and_says_so(tmp_path) -> None:
    run(RunConfig(out=tmp_path, algorithms=["lqr"], datasets=["thesis_step"],
                  timeseries="none", progress=False))
    md = (tmp_path / "report.md").read_text()
    assert "--timeseries none" in md
    assert not list((tmp_path / "figures").glob("sensed_*.png"))
    assert (tmp_path / "figures" / "heatmap_cue_nrmse.png").exists()


def _variant(run_dir: Path, tmp_path: Path, name: str, edit) -> Path:
    """A copy of the run's results.csv (the source of record) with rows edited; the
    stale leaderboard.json is copied too and must be ignored."""
    d = tmp_path / name
    d.mkdir()
    for f in ("results.meta.json", "leaderboard.json"):
        shutil.copy(run_dir / f, d / f)
    rows = pd.read_csv(run_dir / "results.csv").to_dict("records")
    edit(rows)
    pd.DataFrame(rows).to_csv(d / "results.csv", index=False)
    return d


def test_compare_gate(run_dir, tmp_path) -> None:
    same = _cli("compare", str(run_dir), str(run_dir))
    assert same.returncode == 0, same.stdout

    def worse(rows):
        rows[0]["sensed_nrmse"] *= 1.10

    def broken(rows):
        rows[1]["status"] = "error"

    def slower(rows):
        for r in rows:
            r["step_time_median_us"] *= 3
            r["step_time_p99_us"] *= 3

    def violation(rows):
        rows[2]["command_violation_count"] = (rows[2]["command_violation_count"] or 0) + 1

    proc = _cli("compare", str(run_dir), str(_variant(run_dir, tmp_path, "w", worse)))
    assert proc.returncode == 1 and "REGRESSION" in proc.stdout and "| sensed_nrmse |" in \
        proc.stdout
    assert _cli("compare", str(run_dir), str(_variant(run_dir, tmp_path, "b", broken))
                ).returncode == 1
    assert _cli("compare", str(run_dir), str(_variant(run_dir, tmp_path, "v", violation))
                ).returncode == 1
    timing = _cli("compare", str(run_dir), str(_variant(run_dir, tmp_path, "s", slower)))
    assert timing.returncode == 0 and "not gated" in timing.stdout
    missing = _cli("compare", str(run_dir), str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr


def test_committed_baseline_matches_the_ci_config() -> None:
    root = Path(__file__).resolve().parents[2]
    lb = json.loads((root / "reports" / "baseline" / "leaderboard.json").read_text())
    import tomllib

    cfg = tomllib.loads((root / "reports" / "ci.toml").read_text())
    from cueing_bench.results.table import row_label

    keys = {(r["dataset"], row_label(r["algorithm"], r["variant"])) for r in lb["rows"]}
    assert keys == {(d, a) for d in cfg["datasets"] for a in cfg["algorithms"]}
    # the committed constraints are those of the baseline's own run
    meta = json.loads((root / "reports" / "baseline" / "results.meta.json").read_text())
    pins = dict(ln.split("==") for ln in (root / "reports" / "baseline" / "constraints.txt")
                .read_text().splitlines() if ln and not ln.startswith("#"))
    assert pins == {k: v for k, v in meta["packages"].items() if v}


@pytest.mark.browser
def test_report_html_renders_in_headless_chromium(run_dir, tmp_path) -> None:
    browser, flags = headless_chromium(tmp_path)
    url = (run_dir / "report.html").resolve().as_uri()
    dom = subprocess.run([browser, *flags, "--dump-dom", url], capture_output=True, text=True,
                         timeout=120)
    n_img = (run_dir / "report.html").read_text().count("<img ")
    assert f'data-images-loaded="{n_img}/{n_img}"' in dom.stdout, dom.stderr[-2000:]
    console_errors = [ln for ln in dom.stderr.splitlines()
                      if "CONSOLE" in ln and ("Error" in ln or "error" in ln)]
    assert not console_errors, console_errors
    shot = tmp_path / "shot.png"
    subprocess.run([browser, *flags, "--window-size=1200,1600", f"--screenshot={shot}", url],
                   capture_output=True, timeout=120)
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10.0  # not a blank page
    assert (pixels < 128).mean() > 0.01  # there is text and figure ink


# ---------------------------------------------------------------------- round 2
def test_report_opens_with_a_summary_and_writes_booktabs_tables(run_dir) -> None:
    md = (run_dir / "report.md").read_text()
    headings = [ln for ln in md.splitlines() if ln.startswith("## ")]
    assert headings[0] == "## Summary"
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    lb = json.loads((run_dir / "leaderboard.json").read_text())
    best = next(e for e in lb["ranking"] if e["rank"] == 1)
    assert f"Best on all 2 datasets: **{best['label']}**" in summary
    lo, hi = best["sgm_ci95"]
    assert f"[{lo:.3g}, {hi:.3g}]" in summary  # the interval of the best, in brackets
    assert "median sensed_corr" in summary and "median lag_s" in summary
    assert "Best on synthetic 2 datasets" in summary
    page = (run_dir / "report.html").read_text()
    assert f"Best on all 2 datasets: <strong>{best['label']}</strong>" in page
    assert "<strong></strong>" not in page and "<strong> " not in page
    assert "## Leaderboard" in md and "Aggregation sensitivity" in md
    tex = (run_dir / "tables" / "leaderboard.tex").read_text()
    for rule in ("\\toprule", "\\midrule", "\\bottomrule"):
        assert rule in tex
    assert best["label"].replace("_", "\\_") in tex
    metric_tex = (run_dir / "tables" / "sensed_nrmse.tex").read_text()
    assert "thesis\\_step" in metric_tex and "sine\\_2hz" in metric_tex
    assert (run_dir / "tables" / "aggregation.tex").exists()
    assert "tables/" in md


def _tampered(run_dir: Path, tmp_path: Path) -> tuple[Path, str, str]:
    """A copy whose dataset name and message hold HTML and Markdown."""
    d = tmp_path / "evil"
    shutil.copytree(run_dir, d)
    name = '<img src=x onerror=alert(1)>**bold**|cell[link](javascript:x)'
    message = "<script>alert(2)</script> _em_ `code` | pipe"
    rows = pd.read_csv(d / "results.csv", dtype=str, keep_default_na=False)
    rows.loc[rows["dataset"] == "sine_2hz", "dataset"] = name
    first = rows.index[rows["dataset"] == name][0]
    rows.loc[first, "status"] = "error"
    rows.loc[first, "message"] = message
    rows.to_csv(d / "results.csv", index=False)
    meta = json.loads((d / "results.meta.json").read_text())
    meta["datasets"][name] = meta["datasets"].pop("sine_2hz")
    (d / "results.meta.json").write_text(json.dumps(meta))
    return d, name, message


def test_report_escapes_user_text_in_markdown_and_html(run_dir, tmp_path) -> None:
    # issue 11.15: dataset names, messages and parameters are user text
    d, name, message = _tampered(run_dir, tmp_path)
    proc = _cli("report", str(d))
    assert proc.returncode == 0, proc.stderr
    md = (d / "report.md").read_text()
    page = (d / "report.html").read_text()
    for raw in ("<img src=x", "<script>", "**bold**"):
        assert raw not in md, raw
    import re

    assert not re.search(r"(?<!\\)\[link\]\(javascript", md)  # only escaped: \[link](
    assert "\\[link](javascript" in md
    assert "<img src=x" not in page and "<script>alert" not in page
    assert "&lt;img src=x onerror=alert(1)&gt;" in md
    assert "&lt;script&gt;alert(2)&lt;/script&gt;" in page
    from cueing_bench.report.escape import html_escape, md_escape

    assert md_escape(name) in md and md_escape(message) in md
    assert html_escape(name) in page and html_escape(message) in page
    # the escaped pipe keeps every table row at its column count
    for block in md.split("\n\n"):
        lines = [ln for ln in block.splitlines() if ln.startswith("|")]
        if len(lines) < 2:
            continue
        cols = lines[1].count("|")
        for ln in lines:
            assert ln.replace("\\|", "").count("|") == cols, ln


def test_compare_json_and_a_tolerances_file(run_dir, tmp_path) -> None:
    def worse(rows):
        rows[0]["sensed_nrmse"] *= 1.10

    cur = _variant(run_dir, tmp_path, "w", worse)
    proc = _cli("compare", str(run_dir), str(cur), "--format", "json")
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["regression"] is True and doc["n_regressions"] == 1
    reg = [c for c in doc["changes"] if c["verdict"] == "REGRESSION"]
    assert reg[0]["metric"] == "sensed_nrmse"
    assert doc["tolerances"]["sensed_nrmse"] == {"better": "lower", "rel": 0.01, "abs": 1e-9}
    loose = tmp_path / "loose.toml"
    loose.write_text("[tolerances.sensed_nrmse]\nrel = 0.2\n")
    ok = _cli("compare", str(run_dir), str(cur), "--tolerances", str(loose))
    assert ok.returncode == 0, ok.stdout
    assert "sensed_nrmse lower (rel 0.2, abs 1e-09)" in ok.stdout
    off = tmp_path / "off.toml"
    off.write_text("[tolerances.sensed_nrmse]\ngated = false\n")
    assert _cli("compare", str(run_dir), str(cur), "--tolerances", str(off)).returncode == 0
    strict = tmp_path / "strict.toml"  # gate a metric that is not gated by default
    strict.write_text('[tolerances.theta_peak_frac]\nbetter = "lower"\nrel = 0\nabs = 0\n')

    def taller(rows):
        rows[1]["theta_peak_frac"] += 0.01

    up = _variant(run_dir, tmp_path, "t", taller)
    assert _cli("compare", str(run_dir), str(up)).returncode == 0
    assert _cli("compare", str(run_dir), str(up), "--tolerances", str(strict)).returncode == 1
    for text, word in (("[tolerances.sensed_nmrse]\nrel = 0.1\n", "did you mean sensed_nrmse"),
                       ("[tolerances.step_time_p99_us]\nrel = 0.1\n", "never gated"),
                       ("[tolerances.sensed_nrmse]\nrel = -1\n", "rel must be a number"),
                       ("[tolerances.sensed_nrmse]\nfoo = 1\n", "unknown key"),
                       ("[tolerances.theta_peak_frac]\nrel = 0.1\n", "better direction")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        proc = _cli("compare", str(run_dir), str(cur), "--tolerances", str(bad))
        assert proc.returncode == 2 and word in proc.stderr, (text, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def _digest(p: Path) -> str:
    import hashlib

    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_baseline_refuses_itself_and_invalid_sources_with_one_line(run_dir, tmp_path) -> None:
    # issue 11.8
    target = tmp_path / "baseline"
    shutil.copytree(run_dir, target)
    before = _digest(target / "results.csv")
    same = _cli("baseline", str(target), "--to", str(target))
    assert same.returncode == 2 and "same directory" in same.stderr
    assert len(same.stderr.strip().splitlines()) == 1 and "Traceback" not in same.stderr
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "results.meta.json").write_text("{}")
    (broken / "results.csv").write_text("not,a,results\ntable,,\n")
    missing = tmp_path / "missing"
    partial = tmp_path / "partial"  # rows whose problem the meta does not describe
    shutil.copytree(run_dir, partial)
    meta = json.loads((partial / "results.meta.json").read_text())
    meta["problems"] = {}
    (partial / "results.meta.json").write_text(json.dumps(meta))
    for src in (broken, missing, partial):
        proc = _cli("baseline", str(src), "--to", str(target))
        assert proc.returncode == 2, (src, proc.stdout, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
        assert _digest(target / "results.csv") == before
    assert not (tmp_path / "baseline.prev").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".baseline.")]


def test_baseline_is_atomic_keeps_the_previous_one_and_rebuilds_the_leaderboard(
        run_dir, tmp_path) -> None:
    target = tmp_path / "baseline"
    old = _variant(run_dir, tmp_path, "old", lambda rows: rows[0].update(sensed_nrmse=0.5))
    assert _cli("baseline", str(old), "--to", str(target)).returncode == 0
    (target / "README.md").write_text("our baseline notes\n")
    old_digest = _digest(target / "results.csv")
    proc = _cli("baseline", str(run_dir), "--to", str(target))
    assert proc.returncode == 0, proc.stderr
    assert _digest(target / "results.csv") == _digest(run_dir / "results.csv")
    assert (target / "README.md").read_text() == "our baseline notes\n"  # carried over
    prev = tmp_path / "baseline.prev"
    assert prev.is_dir() and _digest(prev / "results.csv") == old_digest
    assert "kept in" in proc.stdout
    # the target's leaderboard is rebuilt from the copied table (the source's may be stale)
    lb = json.loads((target / "leaderboard.json").read_text())
    assert lb["results_hash"] == _digest(target / "results.csv")
    # the constraints pin the run's own library versions (read from importlib here)
    from importlib import metadata

    pins = dict(ln.split("==") for ln in (target / "constraints.txt").read_text().splitlines()
                if ln and not ln.startswith("#"))
    assert pins["numpy"] == metadata.version("numpy")
    assert pins["casadi"] == metadata.version("casadi")
    # --no-keep drops the previous one
    assert _cli("baseline", str(old), "--to", str(target), "--no-keep").returncode == 0
    assert not prev.exists()
    assert _digest(target / "results.csv") == _digest(old / "results.csv")


def test_baseline_failure_mid_way_leaves_the_target_untouched(run_dir, tmp_path,
                                                              monkeypatch) -> None:
    from cueing_bench.report import compare

    target = tmp_path / "baseline"
    compare.update_baseline(run_dir, target)
    files = {p.name: _digest(p) for p in target.iterdir()}
    other = _variant(run_dir, tmp_path, "o", lambda rows: rows[0].update(sensed_nrmse=0.7))
    (other / "leaderboard.json").write_text('{"a": "stale leaderboard of the source"}')
    real_copyfile = shutil.copyfile

    def copyfile(src, dst, *args, **kwargs):  # every copy goes through copyfile
        if Path(src).name == "results.meta.json":  # the disk fills up on the last file
            raise OSError(28, "No space left on device")
        return real_copyfile(src, dst, *args, **kwargs)

    monkeypatch.setattr(shutil, "copyfile", copyfile)
    with pytest.raises(OSError):
        compare.update_baseline(other, target)
    assert {p.name: _digest(p) for p in target.iterdir()} == files
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".baseline.")]


def test_report_regenerates_a_stale_leaderboard(run_dir, tmp_path) -> None:
    # issue 11.1: after a run without report (or an edit of results.csv) the
    # leaderboard.json on disk is stale; it is rebuilt with the table's hash, and anything
    # reading it refuses a stale one
    d = _variant(run_dir, tmp_path, "stale", lambda rows: rows[0].update(sensed_nrmse=0.9))
    assert _cli("report", str(d)).returncode == 0
    lb = json.loads((d / "leaderboard.json").read_text())
    assert lb["results_hash"] == _digest(d / "results.csv")
    row = pd.read_csv(d / "results.csv").iloc[0]
    stored = next(r for r in lb["rows"] if r["dataset"] == row["dataset"]
                  and r["algorithm"] == row["algorithm"])
    assert stored["sensed_nrmse"] == pytest.approx(0.9)
    from cueing_bench.errors import ResultsError
    from cueing_bench.report.leaderboard import load_leaderboard

    assert load_leaderboard(d)["results_hash"] == lb["results_hash"]
    stale = _variant(run_dir, tmp_path, "stale2", lambda rows: rows[0].update(sensed_nrmse=2))
    with pytest.raises(ResultsError, match="stale"):
        load_leaderboard(stale)


# ---------------------------------------------------------------------- issue 11.7, 11.19
def _small_copy(src: Path, dst: Path, keep: str | None = "thesis_step") -> Path:
    """A copy of the run with the time series of one dataset only (or none)."""
    shutil.copytree(src, dst)
    for f in (dst / "timeseries").iterdir():
        if keep is None or not f.name.startswith(keep + "__"):
            f.unlink()
    return dst


def _build(out: Path) -> None:
    proc = _cli("report", str(out))
    assert proc.returncode == 0, proc.stderr


def test_importing_and_drawing_changes_no_matplotlib_state(run_dir, tmp_path) -> None:
    # issue 11.19: a user's backend and rcParams survive importing and using the report
    code = textwrap.dedent("""
        import sys
        from pathlib import Path
        import matplotlib
        matplotlib.use("svg")
        matplotlib.rcParams["axes.grid"] = False
        before = dict(matplotlib.rcParams)
        import cueing_bench.report.figures, cueing_bench.report.build
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        assert dict(matplotlib.rcParams) == before, "rcParams changed by the import"
        cueing_bench.report.build.build_report(Path(sys.argv[1]))
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        changed = {k for k in before if matplotlib.rcParams[k] != before[k]}
        assert not changed, sorted(changed)
        print("unchanged")
    """)
    copy = _small_copy(run_dir, tmp_path / "copy")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", code, str(copy)], capture_output=True,
                          text=True, env=env)
    assert proc.returncode == 0 and "unchanged" in proc.stdout, proc.stderr[-3000:]


def test_report_deletes_only_the_files_the_suite_wrote(run_dir, tmp_path) -> None:
    # issue 11.7: a user's own files in figures/ (and tables/) survive a rebuild
    out = _small_copy(run_dir, tmp_path / "run")
    _build(out)
    (out / "figures" / "my_notes.png").write_bytes(b"\x89PNG mine")
    (out / "figures" / "sensed_by_hand.png").write_bytes(b"\x89PNG mine too")
    (out / "tables").mkdir(exist_ok=True)
    (out / "tables" / "my_table.tex").write_text("% mine\n")
    _build(out)
    assert (out / "figures" / "my_notes.png").read_bytes() == b"\x89PNG mine"
    assert (out / "figures" / "sensed_by_hand.png").read_bytes() == b"\x89PNG mine too"
    assert (out / "tables" / "my_table.tex").read_text() == "% mine\n"
    assert (out / "figures" / "sensed_thesis_step.png").exists()
    # the suite's own files are listed; a stale one of them goes on the next rebuild
    manifest = json.loads((out / "figures" / ".cuebench-manifest.json").read_text())
    assert "sensed_thesis_step.png" in manifest["files"]
    assert "my_notes.png" not in manifest["files"]
    stale = out / "figures" / "sensed_gone.png"
    stale.write_bytes(b"old")
    manifest["files"] += ["sensed_gone.png", "../results.csv"]  # a tampered entry is ignored
    (out / "figures" / ".cuebench-manifest.json").write_text(json.dumps(manifest))
    _build(out)
    assert not stale.exists()
    assert (out / "results.csv").exists()
    assert (out / "figures" / "my_notes.png").exists()


@pytest.fixture(scope="module")
def svg_report(run_dir, tmp_path_factory) -> Path:
    """The run's report rebuilt with SVG figures beside the PNGs."""
    import shutil

    from cueing_bench.report.build import build_report

    out = tmp_path_factory.mktemp("svg") / "run"
    shutil.copytree(run_dir, out)
    build_report(out, figure_formats=("png", "svg"))
    return out


def test_report_html_embeds_svg_when_drawn_and_has_contents(svg_report) -> None:
    import re

    page = (svg_report / "report.html").read_text()
    n_img = page.count("<img ")
    assert n_img > 5 and page.count('src="data:image/svg+xml;base64,') == n_img
    assert "data:image/png" not in page
    ids = set(re.findall(r'<h[123] id="([^"]+)"', page))
    links = re.findall(r'<nav class="toc">.*?</nav>', page, re.S)[0]
    targets = re.findall(r'href="#([^"]+)"', links)
    assert {"summary", "leaderboard", "figures", "studies-of-record"} <= set(targets)
    assert set(targets) <= ids and len(ids) == page.count("<h2 ") + page.count("<h3 ") + 1
    md = (svg_report / "report.md").read_text()
    assert "- [Leaderboard](#leaderboard)" in md and '<a id="leaderboard"></a>' in md


@pytest.mark.browser
@pytest.mark.parametrize("width_px", [1280, 800])
def test_report_reads_in_a_browser_at_1280_and_800_px(svg_report, tmp_path, width_px) -> None:
    """No page-wide sideways scroll at either width, every table's box inside the page,
    and at 1280 px the leaderboard fits without scrolling; every SVG image loads."""
    import re

    browser, flags = headless_chromium(tmp_path)
    url = (svg_report / "report.html").resolve().as_uri()
    dom = subprocess.run([browser, *flags, f"--window-size={width_px},1000", "--dump-dom",
                          url], capture_output=True, text=True, timeout=120)
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body, dom.stderr[-2000:]
    attrs = dict(re.findall(r'(data-[a-z-]+)="([^"]*)"', body.group(0)))
    n_img = (svg_report / "report.html").read_text().count("<img ")
    assert attrs["data-images-loaded"] == f"{n_img}/{n_img}"
    scroll, client = map(int, attrs["data-page-width"].split("/"))
    assert scroll <= client and client <= width_px
    assert attrs["data-tables-outside"] == "0"
    lb_scroll, lb_client = map(int, attrs["data-leaderboard-width"].split("/"))
    if width_px >= 1280:
        assert lb_scroll <= lb_client  # the leaderboard fits: no scrolling needed
