"""Dataset loading and validation: every rule names the file, column and row."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from benchmark import DatasetError, load_dataset
from benchmark.datasets import builtin_datasets
from benchmark.units import G0_MPS2

GOOD = "t,fx,fy,fz\n0,0,0,-9.80665\n0.01,0,0,-9.9\n0.02,0,0,-10.0\n0.03,0.1,0,-10.1\n"


def _write(tmp_path, text: str, name: str = "flight.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_csv_with_metadata(tmp_path) -> None:
    p = _write(tmp_path, "# name: my_flight\n# source: test log\n" + GOOD)
    ds = load_dataset(p)
    assert ds.name == "my_flight" and ds.source == "test log"
    assert ds.heave_demand_mps2 == pytest.approx([0.0, 9.9 - G0_MPS2, 10 - G0_MPS2,
                                                  10.1 - G0_MPS2])
    assert ds.surge_demand_mps2[-1] == pytest.approx(0.1)
    assert ds.sample_rate_hz == pytest.approx(100.0)


@pytest.mark.parametrize("text, pattern", [
    ("", "empty file"),
    ("# units: g\n", "empty file"),
    ("t,fx,fy,fz\n", "no data rows"),
    ("t,fx,fy,fz\n0,0,0,-9.8\n", "only one data row"),
    ("time,fz\n0,-9.8\n1,-9.8\n", "missing column 't'"),
    ("t,fx\n0,0\n1,0\n", "missing column 'fz'"),
    ("t,fz\n0,-9.8\n0.01,abc\n", r"column fz row 2 \(line 3\) is not a number \('abc'\)"),
    ("t,fz\n0,-9.8\n0.01,nan\n", r"column fz row 2 \(line 3\) is NaN"),
    ("t,fz\n0,-9.8\n0.01,inf\n", r"column fz row 2 \(line 3\) is not finite"),
    ("t,fz\n0,-9.8\n0.01,\n", r"column fz row 2 \(line 3\) is empty"),
    ("t,fz\n0,-9.8\n0.01,-9.8\n0.01,-9.8\n", r"column t row 3 \(line 4\) duplicates"),
    ("t,fz\n0,-9.8\n0.02,-9.8\n0.01,-9.8\n", r"column t row 3 \(line 4\) is before"),
    ("t,fz\n0,-9.8\n0.01,-9.8\n0.02,-9.8\n5.0,-9.8\n", r"column t row 4 \(line 5\) follows a gap"),
    ("# units: furlongs\nt,fz\n0,-9.8\n1,-9.8\n", "units 'furlongs' unknown; allowed"),
    ("t,fz\n0,-9.8\n0.01,-5000\n", r"column fz row 2 \(line 3\) is -5000 m/s\^2, above 100 g"),
    ("# units: g\nt,fz\n0,-1\n0.01,-101\n", r"column fz row 2 \(line 4\) is -101 g, above 100 g"),
])
def test_validation_rules(tmp_path, text: str, pattern: str) -> None:
    p = _write(tmp_path, text, "bad_input.csv")
    with pytest.raises(DatasetError, match=pattern) as info:
        load_dataset(p)
    assert "bad_input.csv" in str(info.value)


def test_g_units_equal_mps2(tmp_path) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(200) * 0.01
    fz_g = -1.0 - 0.3 * rng.standard_normal(200)
    fx_g = 0.1 * rng.standard_normal(200)
    pd.DataFrame({"t": t, "fx": fx_g, "fz": fz_g}).to_csv(tmp_path / "g.csv", index=False)
    (tmp_path / "g_units.csv").write_text("# units: g\n" + (tmp_path / "g.csv").read_text())
    pd.DataFrame({"t": t, "fx": fx_g * G0_MPS2, "fz": fz_g * G0_MPS2}).to_csv(
        tmp_path / "si.csv", index=False, float_format="%.17g")
    a = load_dataset(tmp_path / "g_units.csv")
    b = load_dataset(tmp_path / "si.csv")
    assert np.allclose(a.heave_demand_mps2, b.heave_demand_mps2, rtol=0, atol=1e-12)
    assert np.allclose(a.surge_demand_mps2, b.surge_demand_mps2, rtol=0, atol=1e-12)


def test_parquet_and_platform_columns(tmp_path) -> None:
    t = np.arange(100) * 0.01
    fz = -G0_MPS2 - 2.0 * (t > 0.3)
    plat = -G0_MPS2 - 0.5 * (t > 0.3)
    pd.DataFrame({"t": t, "fz": fz, "fz_platform": plat}).to_parquet(tmp_path / "p.parquet")
    ds = load_dataset(tmp_path / "p.parquet")
    assert ds.heave_demand_mps2[-1] == pytest.approx(1.5)  # the seat cues the difference
    assert ds.heave_demand_mps2[0] == pytest.approx(0.0)


def test_unknown_name_lists_builtins() -> None:
    with pytest.raises(DatasetError, match="no such dataset.*thesis_step"):
        load_dataset("thesis_stpe")


def test_thesis_step_is_exact() -> None:
    ds = load_dataset("thesis_step")
    u = ds.heave_demand_mps2
    assert ds.kind == "step" and ds.step_time_s == 1.0 and ds.duration_s == pytest.approx(10.0)
    assert np.all(u[ds.t_s < 1.0 - 1e-12] == 0.0)
    assert np.all(u[ds.t_s >= 1.0 - 1e-12] == 2.0)
    for name, amp in (("step_8mps2", 8.0), ("step_10mps2", 10.0), ("step_neg_2mps2", -2.0)):
        assert load_dataset(name).heave_demand_mps2[-1] == amp


def test_every_builtin_loads_without_jsbsim(monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "jsbsim", None)  # import jsbsim would fail
    names = [d.name for d in builtin_datasets()]
    assert {"thesis_step", "step_8mps2", "step_10mps2", "step_neg_2mps2"} <= set(names)
    for name in names:
        ds = load_dataset(name)
        assert ds.duration_s <= 200.0 and np.all(np.isfinite(ds.heave_demand_mps2))
        assert builtin_datasets()[names.index(name)].purpose


def test_step_resampling_holds_and_trajectory_interpolates() -> None:
    from benchmark.dataset import Dataset

    t = np.array([0.0, 0.1, 0.2])
    step = Dataset.from_heave_demand("s", t, [0.0, 1.0, 1.0], kind="step")
    r = step.resample(0.05)
    assert list(r.heave_demand_mps2) == [0.0, 0.0, 1.0, 1.0, 1.0]
    traj = Dataset.from_heave_demand("s", t, [0.0, 1.0, 1.0])
    assert traj.resample(0.05).heave_demand_mps2 == pytest.approx([0, 0.5, 1, 1, 1])


def test_jsbsim_trajectories_are_listed_with_provenance() -> None:
    names = [d.name for d in builtin_datasets() if d.name.startswith("jsbsim_")]
    assert {"jsbsim_c172_elevator_doublet", "jsbsim_ah1s_flight_test",
            "jsbsim_737_cruise_steady_turn", "jsbsim_f16_pullup_pushover"} <= set(names)
    for name in names:
        ds = load_dataset(name)
        assert ds.duration_s <= 200.0
        for key in ("aircraft", "script", "jsbsim_version", "sample_time_s", "trim"):
            assert ds.metadata.get(key), (name, key)
        # level-ish flight reads about -1 g on z: the trimmed start is not a ground reaction
        assert -3 * G0_MPS2 < ds.f_mps2[0, 2] < 0.0
    f16 = load_dataset("jsbsim_f16_pullup_pushover")
    assert f16.heave_demand_mps2.max() > 2 * G0_MPS2  # heave peaks above 2 g


@pytest.mark.jsbsim
def test_regenerating_jsbsim_reproduces_committed_files(tmp_path) -> None:
    pytest.importorskip("jsbsim")
    import importlib.util
    import subprocess
    import sys

    from benchmark.datasets import datasets_dir

    spec = importlib.util.find_spec("jsbsim")
    assert spec is not None
    subprocess.run([sys.executable, str(datasets_dir() / "generate_jsbsim.py"), "--out",
                    str(tmp_path)], check=True, capture_output=True)
    for made in sorted(tmp_path.glob("*.csv")):
        committed = datasets_dir() / "trajectories" / made.name
        assert made.read_bytes() == committed.read_bytes(), made.name
    assert len(list(tmp_path.glob("*.csv"))) == 4
