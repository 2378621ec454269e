"""README promise: provenance (the version from the installed metadata, a git commit only
for this project's repository, the built-in datasets as package data)."""

from __future__ import annotations

import subprocess
from pathlib import Path


def test_no_commit_is_recorded_outside_this_projects_repository(tmp_path) -> None:
    from cueing_bench.results.provenance import git_info_at

    user = tmp_path / "user_repo"
    user.mkdir()
    (user / "pyproject.toml").write_text('[project]\nname = "someone-elses-project"\n')
    subprocess.run(["git", "init", "-q", str(user)], check=True)
    subprocess.run(["git", "-C", str(user), "-c", "user.email=a@b", "-c", "user.name=a",
                    "commit", "-q", "--allow-empty", "-m", "x"], check=True)
    assert git_info_at(user)["commit"] is None
    # this project's own checkout: a commit, when it is one
    here = Path(__file__).resolve().parents[2]
    if (here / ".git").exists():
        assert git_info_at(here)["commit"]


def test_builtin_datasets_are_package_data() -> None:
    import importlib.resources

    from cueing_bench.data.catalog import DATA_PACKAGE, datasets_dir

    res = importlib.resources.files(DATA_PACKAGE) / "manifest.toml"
    assert res.is_file()
    assert (datasets_dir() / "manifest.toml").is_file()
    assert (importlib.resources.files(DATA_PACKAGE) / "trajectories").is_dir()
