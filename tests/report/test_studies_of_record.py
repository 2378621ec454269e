"""The studies of record a report links exist, and their commands name real scripts."""

from __future__ import annotations

import shlex
from pathlib import Path

from cueing_bench.report.studies import STUDIES_OF_RECORD, studies_of_record

ROOT = Path(__file__).resolve().parents[2]


def test_every_study_of_record_is_in_the_repository() -> None:
    assert len(studies_of_record()) == len(STUDIES_OF_RECORD) >= 6
    for s in STUDIES_OF_RECORD:
        assert (ROOT / s.path).is_file(), s.path
        words = shlex.split(s.command)
        if words[0] == "python":
            assert (ROOT / words[1]).is_file(), s.command
        else:  # cuebench tune FILE
            assert words[:2] == ["cuebench", "tune"] and (ROOT / words[2]).is_file()
        if "--out" in words:
            assert words[words.index("--out") + 1] == s.path  # the command writes the file


def test_a_realtime_report_names_where_its_defaults_come_from(tmp_path) -> None:
    from helpers import run_cli

    out = tmp_path / "rt"
    proc = run_cli("run", "--preset", "realtime", "--algorithms", "lqr,classical",
                   "--datasets", "thesis_step", "--out", str(out), "-q", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    md = (out / "report.md").read_text()
    assert "lqr on realtime: tuned: examples/tune\\_realtime.toml" in md or (
        "lqr on realtime: tuned: examples/tune_realtime.toml" in md)
    assert "classical on realtime: kept" in md  # section 5's, which the tune kept
    assert "## Studies of record" in md
