"""SPEC 12.5: moving the command shaping from the MPCs into the drive changes no MPC score
at ``default``: mpc_daqp under the drive's shaping scores within 1 % of mpc_daqp with its
former private drive target (``own_drive_target.OwnTargetDaqp``, run with
``drive_shaping = false``) on every built-in dataset."""

from __future__ import annotations

import pytest
from cueing_bench import CueingProblem, simulate
from cueing_bench.algorithms.mpc_daqp import MPCDaqp
from cueing_bench.data.catalog import builtin_datasets, load_dataset
from cueing_bench.scoring.metrics import score
from own_drive_target import OwnTargetDaqp


def _cue(prob: CueingProblem, algo, ds) -> float:
    frame = simulate(prob, algo, ds)
    return float(score(frame, prob.describe(), kind=ds.kind, step_time_s=ds.step_time_s,
                       step_time_ns=[0])["cue_nrmse"])


@pytest.mark.parametrize("name", [d.name for d in builtin_datasets()])
def test_drive_shaping_matches_the_mpcs_own_target(name: str) -> None:
    ds = load_dataset(name)
    shaped = CueingProblem.from_preset("default")
    own = CueingProblem.from_preset("default", drive_shaping=False)
    a = _cue(shaped, MPCDaqp(shaped), ds)
    b = _cue(own, OwnTargetDaqp(own), ds)
    assert abs(a / b - 1.0) < 0.01, (a, b)
