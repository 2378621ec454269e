"""Dataset files that declare their axes (``# axes: z-up``) are flipped into the body frame."""

from __future__ import annotations

import numpy as np
import pandas as pd


def test_a_z_up_log_that_says_so_is_flipped(tmp_path) -> None:
    from cueing_bench import load_dataset

    t = np.arange(0, 3, 0.01)
    fz_down = -9.80665 - np.sin(t)
    down, up = tmp_path / "down.csv", tmp_path / "up.csv"
    pd.DataFrame({"t": t, "fy": 0.3 * t, "fz": fz_down}).to_csv(down, index=False)
    up.write_text("# axes: z-up\n" + pd.DataFrame(
        {"t": t, "fy": -0.3 * t, "fz": -fz_down}).to_csv(index=False))
    a, b = load_dataset(str(down)), load_dataset(str(up))
    assert np.allclose(a.f_mps2, b.f_mps2)
    assert np.allclose(a.heave_demand_mps2, np.sin(t))
