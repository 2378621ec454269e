"""The flight is in progress at t = 0 (SPEC 12.1): trimming and the first second."""

from __future__ import annotations

import numpy as np
import pytest
from cueing_bench.data.catalog import builtin_datasets, load_dataset, load_file
from cueing_bench.errors import DatasetError
from cueing_bench.model.exact import hold_segments
from cueing_bench.model.problem import CueingProblem


def _write(path, body: str, header: str = "") -> None:
    path.write_text(header + "t,fz\n" + body)


def test_a_file_may_declare_its_trim(tmp_path) -> None:
    rows = "".join(f"{0.1 * i:.1f},{-9.80665 - (5.0 if i < 3 else 0.0)}\n" for i in range(50))
    _write(tmp_path / "a.csv", rows, "# trim_s: 0.3\n")
    ds = load_file(tmp_path / "a.csv")
    assert ds.t_s[0] == pytest.approx(0.0) and ds.t_s.size == 47
    assert np.allclose(ds.heave_demand_mps2, 0.0, atol=1e-12)  # the transient is gone
    assert ds.metadata["trim_s"] == 0.3
    _write(tmp_path / "b.csv", rows, "# trim_s: lots\n")
    with pytest.raises(DatasetError, match=r"b\.csv: metadata trim_s 'lots'"):
        load_file(tmp_path / "b.csv")
    _write(tmp_path / "c.csv", rows, "# trim_s: 10\n")
    with pytest.raises(DatasetError, match="fewer than two samples"):
        load_file(tmp_path / "c.csv")
    _write(tmp_path / "d.csv", rows, "# trim_s: -1\n")
    with pytest.raises(DatasetError, match=">= 0"):
        load_file(tmp_path / "d.csv")


def test_the_manifest_trims_three_v1_files_and_leaves_the_files_alone() -> None:
    trimmed = {i.name: i.entry["trim_s"] for i in builtin_datasets() if "trim_s" in i.entry}
    assert trimmed == {"jsbsim_ah1s_flight_test": 2.5, "jsbsim_c310_engine_failure": 1.0,
                       "jsbsim_x15_boost_climb": 0.5}
    for name, trim_s in trimmed.items():
        ds = load_dataset(name)
        raw = load_file(ds.metadata["path"])  # the shipped file, untrimmed
        assert ds.t_s[0] == pytest.approx(0.0, abs=1e-9)
        dt = float(np.median(np.diff(raw.t_s)))
        assert raw.t_s[-1] - raw.t_s[0] - trim_s - dt <= ds.t_s[-1] <= \
            raw.t_s[-1] - raw.t_s[0] - trim_s + 1e-9


def _share(problem: CueingProblem, name: str) -> tuple[float, float]:
    ds = load_dataset(name).resample(problem.sim_dt_s)
    h = problem.sim_dt_s
    f = problem.plant.cushion.mass_kg * ds.heave_demand_mps2
    y = problem.perception.sensed_from_steady(hold_segments(f, h), float(f[0]))
    e = y * y
    n1 = round(1.0 / h)
    total = float(e.sum())
    if total == 0.0:
        return 0.0, 1.0
    windows = [float(e[i:i + n1].sum()) / total for i in range(0, e.size - n1 + 1, n1)]
    return float(e[:n1].sum()) / total, max(2.0 / (e.size * h), 2.0 * float(np.median(windows)))


@pytest.mark.parametrize("name", [i.name for i in builtin_datasets()])
def test_no_built_in_dataset_opens_with_a_step(name: str) -> None:
    """The share of the vehicle's sensed energy in [0, 1 s) is at most max(2 / T, twice the
    median share of the record's 1-s windows) (issue "a score that sees what the pilot
    feels"; 1.000 on the 737 turn, 0.991 on the C310 and 0.922 on the AH-1S before)."""
    share, bound = _share(CueingProblem.from_preset("default"), name)
    assert share <= bound, (name, share, bound)
