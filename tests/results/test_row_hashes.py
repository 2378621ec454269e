"""Row hashes (SPEC 11.4) cover every module of every subpackage: a copy of the installed
package is run, a module deep in a subpackage is edited, and exactly the rows that depend
on it are recomputed."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cueing_bench
import pytest
from cueing_bench.results.provenance import harness_files

RUN = ("run", "--algorithms", "lqr,mpc_daqp", "--datasets", "thesis_step", "--no-report",
       "--timeseries", "none", "--jobs", "1", "-q")


def test_the_harness_hash_reads_every_subpackage() -> None:
    root = Path(cueing_bench.__file__).parent
    read = {p.resolve() for p in harness_files()}
    for sub in ("model", "data", "sim", "scoring", "results", "report", "runs"):
        modules = {p.resolve() for p in (root / sub).rglob("*.py")}
        assert modules and modules <= read, sub
    # the algorithms and the data are hashed per row (the code closure, the content)
    for sub in ("algorithms", "datasets"):
        assert not {p.resolve() for p in (root / sub).rglob("*.py")} & read, sub


@pytest.fixture
def package_copy(tmp_path) -> tuple[Path, dict[str, str]]:
    site = tmp_path / "site"
    shutil.copytree(Path(cueing_bench.__file__).parent, site / "cueing_bench",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(site))
    where = subprocess.run([sys.executable, "-c", "import cueing_bench as c; print(c.__file__)"],
                           capture_output=True, text=True, env=env, check=True).stdout
    assert where.startswith(str(site)), where
    return site / "cueing_bench", env


def _run(out: Path, env: dict[str, str]) -> tuple[int, int]:
    proc = subprocess.run([sys.executable, "-m", "cueing_bench", *RUN, "--out", str(out)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    m = re.search(r"\((\d+) run, (\d+) unchanged", proc.stdout + proc.stderr)
    assert m, proc.stdout + proc.stderr
    return int(m.group(1)), int(m.group(2))


def _touch(path: Path) -> None:
    path.write_text(path.read_text(encoding="utf-8") + "\n# an edit\n", encoding="utf-8")


def test_an_edit_deep_in_a_subpackage_recomputes_the_rows_it_affects(package_copy,
                                                                      tmp_path) -> None:
    pkg, env = package_copy
    out = tmp_path / "out"
    assert _run(out, env) == (2, 0)
    assert _run(out, env) == (0, 2)  # nothing changed
    _touch(pkg / "model" / "exact.py")  # the harness: every row
    assert _run(out, env) == (2, 0)
    _touch(pkg / "algorithms" / "mpc" / "qp.py")  # the MPC's own code: its row only
    assert _run(out, env) == (1, 1)
