"""Issue 25, class 3: results.meta.json is validated member by member when it is opened,
before any work: a member of the wrong type is one line naming the file and the member
(exit 2), and the directory is left as it was."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from helpers import assert_only_line_error, run_cli


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("meta") / "run"
    proc = run_cli("run", "--algorithms", "lqr", "--datasets", "thesis_step", "--out",
                   str(out), "--no-report", "-q", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.parametrize("edit, member", [
    ({"algorithms": []}, "'algorithms' must be an object, got a list"),
    ({"problems": "x"}, "'problems' must be an object, got a string"),
    ({"datasets": {"thesis_step": 3}}, "'datasets.thesis_step' must be an object"),
    ({"jobs": "two"}, "'jobs' must be an integer, got a string"),
    ({"packages": [1]}, "'packages' must be an object"),
    ({"algorithms": {"lqr": {"problems": []}}}, "'algorithms.lqr.problems' must be an object"),
    ({"algorithms": {"lqr": {"problems": {"abc": {"params": 1}}}}},
     "'algorithms.lqr.problems.abc.params' must be an object, got an integer"),
])
@pytest.mark.parametrize("command", ["run", "report"])
def test_a_meta_member_of_the_wrong_type_is_one_line_before_any_work(small_run, tmp_path,
                                                                      edit, member,
                                                                      command) -> None:
    out = tmp_path / "run"
    shutil.copytree(small_run, out)
    meta_path = out / "results.meta.json"
    meta = json.loads(meta_path.read_text())
    meta.update(edit)
    meta_path.write_text(json.dumps(meta))
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    args = (["run", "--algorithms", "lqr,classical", "--datasets", "thesis_step", "--out",
             str(out), "--no-report", "--jobs", "1"] if command == "run"
            else ["report", str(out)])
    proc = run_cli(*args)
    assert_only_line_error(proc, member)
    assert "results.meta.json" in proc.stderr
    after = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()
             if p.name != ".cuebench.lock"}
    assert after == {k: v for k, v in before.items() if k != ".cuebench.lock"}
