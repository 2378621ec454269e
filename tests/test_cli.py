"""The command line (cueing_bench.cli): the console script, ``python -m cueing_bench``,
``--version``, module:Class targets, and one-line errors."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from helpers import PLUGIN, assert_one_line_error, run_cli


def test_module_class_resolves_from_its_own_folder_with_the_console_script(tmp_path) -> None:
    exe = shutil.which("cuebench") or str(Path(sys.executable).parent / "cuebench")
    (tmp_path / "here_mod.py").write_text(PLUGIN.format(what="here", gain="0.01"))
    proc = run_cli("run", "--algorithms", "here_mod:Gain", "--datasets", "thesis_step", "--out",
                str(tmp_path / "out"), "--no-report", "-q", cwd=tmp_path, exe=exe)
    assert proc.returncode == 0, proc.stderr
    assert "[1/1]" not in proc.stderr  # -q: no progress lines
    missing = run_cli("run", "--algorithms", "nowhere_mod:Gain", "--datasets", "thesis_step",
                   "--out", str(tmp_path / "o2"), cwd=tmp_path, exe=exe)
    assert_one_line_error(missing, "PYTHONPATH")


def test_version_option() -> None:
    from cueing_bench.results.provenance import suite_version

    proc = run_cli("--version")
    assert proc.returncode == 0 and suite_version() in proc.stdout


def test_python_m_cueing_bench_is_the_cli() -> None:
    proc = run_cli("--help")
    assert proc.returncode == 0 and "cuebench" in proc.stdout


def test_an_unknown_algorithm_is_one_line_with_a_close_match(tmp_path) -> None:
    proc = run_cli("run", "--algorithms", "lqx", "--datasets", "thesis_step", "--out",
                   str(tmp_path / "out"))
    assert_one_line_error(proc, "lqx")
    assert "lqr" in proc.stderr and not (tmp_path / "out" / "results.csv").exists()


def _broken_plugins(tmp_path: Path) -> dict[str, str]:
    """A distribution on PYTHONPATH whose entry points name a module that does not exist."""
    info = tmp_path / "site" / "broken_cueing-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-cueing\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[cueing_bench.algorithms]\nbroken_algo = no_such_module_xyz:Algo\n\n"
        "[cueing_bench.perception]\nbroken_model = no_such_module_xyz:make\n")
    return dict(os.environ, PYTHONPATH=str(tmp_path / "site"))


def test_a_plugin_that_fails_to_load_is_a_warning_in_list_and_one_line_when_used(
        tmp_path) -> None:
    env = _broken_plugins(tmp_path)
    listed = run_cli("list", env=env)
    assert listed.returncode == 0, listed.stderr
    assert "Traceback" not in listed.stderr
    lines = {ln.split()[0]: ln for ln in listed.stdout.splitlines() if ln.startswith("  ")}
    assert "cannot load" in lines["broken_algo"] and "cannot load" in lines["broken_model"]
    assert "cannot load" not in lines["lqr"] and "cannot load" not in lines["modified_borah"]
    used = run_cli("run", "--algorithms", "broken_algo", "--datasets", "thesis_step",
                   "--out", str(tmp_path / "out"), env=env)
    assert_one_line_error(used, "broken_algo")
    model = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--problem",
                    "perception=broken_model", "--out", str(tmp_path / "out2"), env=env)
    assert_one_line_error(model, "broken_model")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out2" / "results.csv").exists()
