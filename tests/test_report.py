"""Report, leaderboard, compare gate and the headless-browser check of report.html."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from benchmark.leaderboard import shifted_geometric_mean
from benchmark.runner import RunConfig, run


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "benchmark", *args], capture_output=True,
                          text=True)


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
    for expected in ("heatmap_sensed_nrmse.png", "step_time.png", "bode_lqr.png",
                     "sensed_thesis_step.png", "error_thesis_step.png",
                     "flap_thesis_step.png", "response_sine_2hz.png"):
        assert expected in figs
    lb = json.loads((run_dir / "leaderboard.json").read_text())
    scores = [e["score"] for e in lb["ranking"]]
    assert min(scores) == pytest.approx(1.0) and scores == sorted(scores)
    # the score is the SGM of this algorithm's rows over the best one's
    res = pd.read_csv(run_dir / "results.csv")
    sgm = {a: shifted_geometric_mean(g["sensed_nrmse"]) for a, g in res.groupby("algorithm")}
    best = min(sgm.values())
    for e in lb["ranking"]:
        assert e["score"] == pytest.approx(sgm[e["algorithm"]] / best)
    md = (run_dir / "report.md").read_text()
    for section in ("## Leaderboard", "## Problem settings", "### sensed_nrmse",
                    "## Known limitations", "git commit", "CPU"):
        assert section in md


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
    assert (tmp_path / "figures" / "heatmap_sensed_nrmse.png").exists()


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
    root = Path(__file__).resolve().parent.parent
    lb = json.loads((root / "reports" / "baseline" / "leaderboard.json").read_text())
    import tomllib

    cfg = tomllib.loads((root / "reports" / "ci.toml").read_text())
    keys = {(r["dataset"], r["algorithm"]) for r in lb["rows"]}
    assert keys == {(d, a) for d in cfg["datasets"] for a in cfg["algorithms"]}


def _chromium() -> str | None:
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.browser
def test_report_html_renders_in_headless_chromium(run_dir, tmp_path) -> None:
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs it)")
        pytest.skip("chromium not installed (CI installs Debian's chromium)")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
             "--virtual-time-budget=10000", "--enable-logging=stderr", "--v=0"]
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
