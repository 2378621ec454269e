"""The gate workflow's commands in a user's repository (issue 26): a scratch git
repository that is not this one, the suite installed from a wheel built from this
checkout, a baseline made with the documented commands. The workflow's own steps (read
from the YAML) exit 0 on an unchanged run and 1 when a regression is injected (the run
file's lqr weight changed), naming the cause."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_NOT_SOURCE = (".tox", ".git", "build", "dist", "site", "__pycache__", ".pytest_cache",
               ".mypy_cache", ".ruff_cache", ".hypothesis")


def _bin(venv: Path) -> Path:
    return venv / ("Scripts" if os.name == "nt" else "bin")


@pytest.fixture(scope="module")
def wheel_bin(tmp_path_factory) -> Path:
    """The bin folder of a fresh venv holding the suite from a wheel built from this
    checkout (pip builds it in an isolated environment: setuptools from the package
    index); its dependencies are this environment's (a path line appended after the
    install, so this environment's editable suite stays invisible)."""
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    shutil.copytree(ROOT, src, ignore=lambda _d, names: [
        n for n in names if n in _NOT_SOURCE or n.endswith(".egg-info")])
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                            "-w", str(work / "dist"), str(src)],
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stderr[-3000:]
    wheel = next((work / "dist").glob("cueing_bench-*.whl"))
    venv = work / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = _bin(venv) / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    str(wheel)], check=True, timeout=300)
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], capture_output=True, text=True,
                             check=True).stdout.strip()
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(purelib) / "zz_test_dependencies.pth").write_text("\n".join(sorted(here)) + "\n")
    found = subprocess.run([str(py), "-c", "import cueing_bench; print(cueing_bench.__file__)"],
                           capture_output=True, text=True, check=True, cwd=work).stdout
    assert found.startswith(str(venv)), found  # the wheel's suite, not this checkout's
    return _bin(venv)


def _steps(wf: dict) -> dict[str, str]:
    return {s["name"]: s["run"] for s in wf["jobs"]["gate"]["steps"] if "run" in s}


def test_the_gate_in_a_scratch_repository_passes_and_fails_on_a_regression(
        wheel_bin, tmp_path) -> None:
    yaml = pytest.importorskip("yaml")
    wf = yaml.safe_load((ROOT / ".github" / "workflows" / "cuebench-gate.yml").read_text())
    steps = _steps(wf)
    repo = tmp_path / "their_repo"
    (repo / "reports").mkdir(parents=True)
    (repo / "reports" / "ci.toml").write_text(
        'preset = "default"\nalgorithms = ["none", "lqr"]\ndatasets = ["thesis_step"]\n'
        'out = "reports/ci"\ntimeseries = "none"\njobs = 1\n')
    env = {**os.environ, **wf["env"], "CUEBENCH_INSTALL": "",
           "PATH": f"{wheel_bin}{os.pathsep}{os.environ.get('PATH', '')}",
           "GITHUB_STEP_SUMMARY": str(tmp_path / "summary.md"), "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)

    def sh(script: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["bash", "-e", "-c", script], cwd=repo, env=env,
                              capture_output=True, text=True, timeout=600)

    def git(*args: str) -> None:
        subprocess.run(["git", "-c", "user.email=ci@example.org", "-c", "user.name=ci",
                        *args], cwd=repo, check=True, capture_output=True)

    git("init", "-q", ".")
    # the baseline, made with the commands the workflow's header documents
    made = sh("cuebench run --config reports/ci.toml --rerun -q && "
              "cuebench baseline reports/ci")
    assert made.returncode == 0, made.stderr
    assert (repo / "reports" / "baseline" / "constraints.txt").is_file()
    git("add", "-A")
    git("commit", "-q", "-m", "baseline")
    which = sh("command -v cuebench").stdout.strip()
    assert which == str(wheel_bin / "cuebench")

    def gate() -> int:
        ran = sh(steps["Run the CI configuration"])
        assert ran.returncode in (0, 1), ran.stderr
        return sh(steps["Compare with the baseline"]).returncode

    assert gate() == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "OK: 0 regressions" in summary and "Versions differ" not in summary
    # an injected regression: a weak lqr weight in the run file
    with (repo / "reports" / "ci.toml").open("a") as f:
        f.write("\n[params.lqr]\nQ = 1.0\n")
    (tmp_path / "summary.md").write_text("")
    assert gate() == 1
    summary = (tmp_path / "summary.md").read_text()
    assert "REGRESSION" in summary and "parameters changed" in summary
    assert "| thesis_step | lqr |" in summary
    assert (repo / "cuebench-compare.json").read_text().lstrip().startswith("{")
