"""Citation, licence, version, generated documentation and the CI workflow example."""

from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cueing_bench", *args], capture_output=True,
                          text=True, **kw)


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _cff() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / "CITATION.cff").read_text())


def test_one_version_string() -> None:
    import cueing_bench
    from cueing_bench.results.provenance import suite_version

    version = _pyproject()["project"]["version"]
    assert cueing_bench.__version__ == importlib.metadata.version("cueing-bench") == version
    assert suite_version() == version
    literal = re.compile(r"__version__\s*=\s*[\"']\d+\.\d+")
    for path in (ROOT / "benchmark").rglob("*.py"):
        assert not literal.search(path.read_text()), f"{path}: a second version string"


def test_cite_prints_bibtex_that_agrees_with_citation_cff() -> None:
    proc = _cli("cite")
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert text.startswith("@software{cueing_bench,")
    assert text.count("{") == text.count("}")  # balanced braces
    cff = _cff()
    version = _pyproject()["project"]["version"]
    assert cff["version"] == version and f"version = {{{version}}}" in text
    assert f"title   = {{{cff['title']}}}" in text
    assert cff["repository-code"] in text
    assert cff["license"] == "BSD-3-Clause" and "license = {BSD-3-Clause}" in text
    assert cff["cff-version"] == "1.2.0" and cff["authors"]
    assert "@thesis{nazzaro_gseat" in text
    assert cff["references"][0]["authors"][0]["family-names"] == "Nazzaro"


def test_license_classifiers_and_project_urls() -> None:
    assert "BSD 3-Clause License" in (ROOT / "LICENSE").read_text()
    project = _pyproject()["project"]
    assert project["license"] == "BSD-3-Clause"
    assert "LICENSE" in project["license-files"]
    assert any(c.startswith("Programming Language :: Python :: 3.11")
               for c in project["classifiers"])
    assert {"Homepage", "Repository", "Documentation", "Issues"} <= set(project["urls"])
    assert project["urls"]["Repository"] == _cff()["repository-code"]
    from cueing_bench.report.citation import REPOSITORY_URL

    assert project["urls"]["Repository"] == REPOSITORY_URL
    meta = importlib.metadata.metadata("cueing-bench")
    assert "Programming Language :: Python :: 3" in meta.get_all("Classifier")


def test_readme_metrics_table_and_docs_page_are_generated_from_the_records() -> None:
    from cueing_bench.report.docgen import README_END, README_START, main
    from cueing_bench.scoring import metrics

    assert main(["--check"]) == 0, "run python -m cueing_bench.report.docgen"
    readme = (ROOT / "README.md").read_text()
    table = readme.split(README_START, 1)[1].split(README_END, 1)[0]
    names = re.findall(r"^\| `([a-z0-9_]+)` \|", table, flags=re.M)
    assert names == [m.name for m in metrics.METRICS]
    assert "To add a metric" in readme and "benchmark/scoring/metrics.py" in readme
    page = (ROOT / "docs" / "metrics.md").read_text()
    for m in metrics.METRICS:
        assert f"### `{m.name}`" in page and m.doc in page


def test_docgen_check_fails_on_a_stale_table(tmp_path, monkeypatch) -> None:
    import cueing_bench.report.docgen as docgen

    fake = tmp_path / "repo"
    (fake / "docs").mkdir(parents=True)
    (fake / "README.md").write_text(f"x\n{docgen.README_START}\n| old |\n{docgen.README_END}\n")
    monkeypatch.setattr(docgen, "_root", lambda: fake)
    assert docgen.main(["--check"]) == 1
    assert docgen.main([]) == 0 and docgen.main(["--check"]) == 0
    assert "`sustained_force_nrmse`" in (fake / "README.md").read_text()


@pytest.mark.slow
def test_documentation_builds_with_warnings_as_errors(tmp_path) -> None:
    if shutil.which("mkdocs") is None and not _has("mkdocs"):
        pytest.skip("mkdocs not installed (pip install -e '.[docs]')")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d",
                           str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "scoring" / "index.html").read_text()
    assert "sustained_force_nrmse" in api and "bootstrap_sgm" in api
    assert "paired_sgm_ratio" in api
    arch = (tmp_path / "site" / "architecture" / "index.html").read_text()
    assert "import-linter" in arch and "cueing_bench.algorithms" in arch
    assert "GITHUB_STEP_SUMMARY" in (tmp_path / "site" / "ci" / "index.html").read_text()


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _workflow() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / ".github" / "workflows" / "cuebench-gate.yml").read_text())


def test_workflow_example_writes_the_summary_and_fails_on_regression(tmp_path) -> None:
    import pandas as pd
    from cueing_bench.runs.runner import RunConfig, run

    wf = _workflow()
    steps = wf["jobs"]["gate"]["steps"]
    script = next(s["run"] for s in steps if s.get("name") == "Compare with the baseline")
    assert "--format md" in script and "GITHUB_STEP_SUMMARY" in script
    work = tmp_path / "repo"
    base = work / "reports" / "baseline"
    run(RunConfig(out=base, algorithms=["classical"], datasets=["thesis_step"],
                  timeseries="none", progress=False, report=False))
    cur = work / "reports" / "ci"
    shutil.copytree(base, cur)
    env = {**os.environ, **wf["env"], "GITHUB_STEP_SUMMARY": str(tmp_path / "summary.md")}
    ok = subprocess.run(["bash", "-e", "-c", script], cwd=work, env=env, capture_output=True,
                        text=True)
    assert ok.returncode == 0, ok.stderr
    assert "OK: 0 regressions" in (tmp_path / "summary.md").read_text()
    rows = pd.read_csv(cur / "results.csv")
    rows["sensed_nrmse"] *= 1.5
    rows.to_csv(cur / "results.csv", index=False)
    bad = subprocess.run(["bash", "-e", "-c", script], cwd=work, env=env, capture_output=True,
                         text=True)
    assert bad.returncode == 1
    summary = (tmp_path / "summary.md").read_text()
    assert "REGRESSION" in summary and "| sensed_nrmse |" in summary
    assert (work / "cuebench-compare.json").read_text().lstrip().startswith("{")


# ---------------------------------------------------------------- the two workflows
WORKFLOWS = ROOT / ".github" / "workflows"
#: The current majors of the official actions (December 2026).
MAJORS = {"actions/checkout": "v7", "actions/setup-python": "v6",
          "actions/upload-artifact": "v7", "actions/download-artifact": "v8",
          "actions/upload-pages-artifact": "v5", "actions/deploy-pages": "v5",
          "pypa/gh-action-pypi-publish": "release/v1"}


def _load_workflow(name: str) -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((WORKFLOWS / name).read_text())


def _uses(wf: dict) -> list[str]:
    return [s["uses"] for job in wf["jobs"].values() for s in job.get("steps", [])
            if "uses" in s]


def test_both_workflows_validate_against_the_github_workflow_schema(tmp_path) -> None:
    exe = shutil.which("check-jsonschema") or str(Path(sys.executable).parent
                                                  / "check-jsonschema")
    files = sorted(str(p) for p in WORKFLOWS.glob("*.yml"))
    assert {Path(f).name for f in files} >= {"cuebench-gate.yml", "release.yml"}
    proc = subprocess.run([exe, "--builtin-schema", "vendor.github-workflows", *files],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # and the schema check can fail: a workflow with a misspelt key is refused
    bad = tmp_path / "bad-workflow.yml"
    bad.write_text((WORKFLOWS / "release.yml").read_text().replace("runs-on:", "run-on:"))
    refused = subprocess.run([exe, "--builtin-schema", "vendor.github-workflows", str(bad)],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 1


def test_the_gate_runs_once_per_pull_request_read_only_and_cached() -> None:
    wf = _load_workflow("cuebench-gate.yml")
    on = wf[True] if True in wf else wf["on"]  # YAML 1.1 reads the key `on` as true
    assert "pull_request" in on and on["push"]["branches"] == ["main"]  # no PR twice
    assert on["push"]["tags"] == ["v*"]
    assert wf["permissions"] == {"contents": "read"}
    assert "pull_request.number" in wf["concurrency"]["group"]
    setup = next(s for s in wf["jobs"]["gate"]["steps"]
                 if s.get("uses", "").startswith("actions/setup-python"))
    assert setup["with"]["cache"] == "pip"
    keys = setup["with"]["cache-dependency-path"].splitlines()
    assert keys[0] == "${{ env.CUEBENCH_BASELINE }}/constraints.txt"
    assert "cancel-in-progress" in wf["concurrency"]
    assert "pull_request" in str(wf["concurrency"]["cancel-in-progress"])  # main finishes
    install = next(s["run"] for s in wf["jobs"]["gate"]["steps"] if s.get("name") == "Install")
    assert '-c "$CUEBENCH_BASELINE/constraints.txt"' in install
    assert '"$CUEBENCH_SUITE"' in install
    # the suite is pinned to the release tag of this version
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert wf["env"]["CUEBENCH_SUITE"] == (
        f"cueing-bench @ git+https://github.com/cueing-bench/cueing-bench@v{version}")
    # Pages: only the deploy job may write, and only to Pages
    assert wf["jobs"]["pages"]["permissions"] == {"pages": "write", "id-token": "write"}
    assert "permissions" not in wf["jobs"]["gate"]


def test_the_release_workflow_builds_checks_and_publishes_with_trusted_publishing() -> None:
    wf = _load_workflow("release.yml")
    on = wf[True] if True in wf else wf["on"]
    assert on == {"push": {"tags": ["v*"]}}
    assert wf["permissions"] == {"contents": "read"}
    build = "\n".join(s.get("run", "") for s in wf["jobs"]["build"]["steps"])
    assert "twine check --strict" in build and "python -m build" in build
    assert 'release_pins.py --check "$GITHUB_REF_NAME"' in build
    publish = wf["jobs"]["publish"]
    assert publish["permissions"] == {"id-token": "write"}
    assert publish["environment"]["name"] == "pypi"
    assert any(u.startswith("pypa/gh-action-pypi-publish") for u in _uses(wf))
    assert not any("password" in (s.get("with") or {}) for s in publish["steps"])


def test_every_official_action_is_at_its_current_major() -> None:
    for name in ("cuebench-gate.yml", "release.yml"):
        for use in _uses(_load_workflow(name)):
            action, _, ref = use.partition("@")
            assert action in MAJORS, f"{name}: {use} (add its current major to MAJORS)"
            assert ref == MAJORS[action], f"{name}: {use}, current major {MAJORS[action]}"


def test_release_pins_agree_and_a_mismatch_is_refused(tmp_path) -> None:
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    script = ROOT / ".ci" / "release_pins.py"
    ok = subprocess.run([sys.executable, str(script), "--check", f"v{version}"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([sys.executable, str(script), "--check", "v99.0.0"],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "cuebench-gate.yml" in bad.stderr
    # --write on a copy of the files it edits sets every pin
    copy = tmp_path / "repo"
    for rel in ("pyproject.toml", "CITATION.cff", "README.md", "docs/ci.md",
                ".github/workflows/cuebench-gate.yml", ".ci/release_pins.py"):
        (copy / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / rel, copy / rel)
    wrote = subprocess.run([sys.executable, str(copy / ".ci" / "release_pins.py"), "--write",
                            "9.8.7"], capture_output=True, text=True)
    assert wrote.returncode == 0, wrote.stderr
    gate = (copy / ".github/workflows/cuebench-gate.yml").read_text()
    assert "cueing-bench@v9.8.7" in gate and f"@v{version}" not in gate
    assert 'version = "9.8.7"' in (copy / "pyproject.toml").read_text()
