"""The compiled filter steps and the exact response's state filters reproduce the numpy
and scipy arithmetic they replace, bit for bit (issue: harness speed)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from cueing_bench.algorithms.lqr import LQRWashout
from cueing_bench.model import exact
from cueing_bench.model.exact_kernel import filter_states
from cueing_bench.model.problem import CueingProblem


def _lfilter_states(filters: tuple[tuple[np.ndarray, np.ndarray], ...],
                    w: np.ndarray) -> np.ndarray:
    """The reference: one ``lfilter`` per (input, state), summed over inputs in order."""
    n, N = w.shape
    XT = np.zeros((n, N))
    for j, (num, den) in enumerate(filters):
        for i in range(n):
            XT[i] += scipy.signal.lfilter(num[i], den, w[j])
    return np.ascontiguousarray(XT.T)


@pytest.mark.parametrize("seed", range(4))
def test_state_filters_equal_lfilter_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for trial in range(40):
        n = 3 if trial % 2 else int(rng.integers(1, 6))  # 3: the models' own kernel
        A = rng.normal(size=(n, n)) - 3.0 * np.eye(n)
        Ad = scipy.linalg.expm(A * rng.uniform(1e-4, 1e-1))
        filters = exact._state_filters(Ad.tobytes(), n)
        N = int(rng.integers(2, 2000))
        w = rng.normal(size=(n, N)) * 10.0 ** rng.uniform(-6, 6)
        if trial % 3 == 0:
            w[:, ::7] = 0.0
        if trial % 4 == 0:
            w[:, ::3] *= -0.0  # signed zeros survive as lfilter leaves them
        stacked = exact._stacked_filters(Ad.tobytes(), n)
        assert stacked is not None
        got = filter_states(stacked[0], stacked[1], w)
        assert got.tobytes() == _lfilter_states(filters, w).tobytes()


def test_state_filters_refuse_a_denominator_that_is_not_monic() -> None:
    with pytest.raises(ValueError, match="monic"):
        filter_states(np.zeros((1, 1, 2)), np.array([2.0, -0.5]), np.ones((1, 4)))


def _feed(rng: np.random.Generator, a: object, b: object, steps: int) -> None:
    """Drive two copies of an LQR channel with the same samples and demands: the compiled
    ``step`` and the numpy ``step_numpy``; every output and state bit-identical."""
    for _ in range(steps):
        if rng.random() < 0.9:
            sample = (float(rng.normal() * 0.1), float(rng.normal()),
                      float(rng.integers(1, 4)))
            a.sample = sample  # type: ignore[attr-defined]
            b.sample = sample  # type: ignore[attr-defined]
        u = float(rng.normal() * 5.0)
        assert a.step(u) == b.step_numpy(u)  # type: ignore[attr-defined]
        assert a.lead._X.tobytes() == b.lead._X.tobytes()  # type: ignore[attr-defined]
        assert a._xp.tobytes() == b._xp.tobytes()  # type: ignore[attr-defined]


@pytest.mark.parametrize("preset", ["default", "realtime"])
def test_lqr_channel_step_equals_its_numpy_reference(preset: str) -> None:
    rng = np.random.default_rng(7)
    problem = CueingProblem.from_preset(preset)
    for params in ({}, {"Q": 3.1e6, "r1": 4.0e3}, {"Q": 2.0e5, "r1": 9.0e4}):
        a = LQRWashout(problem.design_view(), **params)._cores[0]
        b = LQRWashout(problem.design_view(), **params)._cores[0]
        _feed(rng, a, b, 1500)


def test_lead_filter_step_and_replay_equal_numpy() -> None:
    rng = np.random.default_rng(11)
    problem = CueingProblem.from_preset("default")
    fa = LQRWashout(problem.design_view())._cores[0].lead
    fb = LQRWashout(problem.design_view())._cores[0].lead
    for k in range(800):
        u = float(rng.normal())
        assert fa.step(u) == fb.step_numpy(u)
        if k % 5 == 4:
            s = fa.k - int(rng.integers(0, 4))
            x = rng.normal(size=fa.n)
            fa.state_at(s)[:] = x
            fb.state_at(s)[:] = x
            fa.replay_from(s)
            fb.replay_from_numpy(s)
        assert fa._X.tobytes() == fb._X.tobytes()


def test_copies_and_pickles_step_their_own_buffers() -> None:
    """A deep copy of a channel, or an unpickled filter, steps its own buffer (the views
    are rebuilt): it continues exactly as the original, and leaves the original alone."""
    rng = np.random.default_rng(5)
    problem = CueingProblem.from_preset("default")
    a = LQRWashout(problem.design_view())._cores[0]
    ref = LQRWashout(problem.design_view())._cores[0]
    _feed(rng, a, ref, 50)
    lead = pickle.loads(pickle.dumps(a.lead))
    assert np.shares_memory(lead._X, lead._buf) and lead.k == a.lead.k
    assert lead._X.tobytes() == a.lead._X.tobytes()
    assert lead.step(0.5) == copy.deepcopy(ref.lead).step_numpy(0.5)
    for twin in (copy.deepcopy(a),):
        assert not np.shares_memory(twin.lead._buf, a.lead._buf)
        assert np.shares_memory(twin.lead._X, twin.lead._buf)
        assert np.shares_memory(twin._xp, twin._corr)
        before = a.lead._X.copy()
        mirror = copy.deepcopy(ref)
        _feed(np.random.default_rng(9), twin, mirror, 30)
        np.testing.assert_array_equal(a.lead._X, before)


@pytest.mark.parametrize("backend", ["mpc_daqp", "mpc_qp"])
@pytest.mark.parametrize("preset", ["default", "realtime"])
def test_linear_mpc_step_equals_its_numpy_reference(preset: str, backend: str) -> None:
    """The linear MPC's compiled step around the solve (feedback correction, fused
    product, answer check with its relaxed retry, hold-model prediction, on the step
    buffer) against the numpy methods, with feedback samples that make the checks fail
    and the fallback run: through DAQP's ``solve_vector`` and through a backend without
    one (qpsolvers: the answer of ``solve``)."""
    from cueing_bench.algorithms.mpc.kernels import numpy_step
    from cueing_bench.algorithms.mpc_daqp import MPCDaqp
    from cueing_bench.algorithms.mpc_qp import MPCQpsolvers

    cls = {"mpc_daqp": MPCDaqp, "mpc_qp": MPCQpsolvers}[backend]
    problem = CueingProblem.from_preset(preset)
    a, b = cls(problem.design_view()), cls(problem.design_view())
    assert a._compiled_step
    assert (a._solve_vector == a.backend.solve_vector if backend == "mpc_daqp"
            else a._solve_vector == a._vector_of)
    a.reset()
    b.reset()
    rng = np.random.default_rng(2)
    demand = np.cumsum(rng.normal(size=1500)) * 0.3
    for k in range(demand.size):
        if rng.random() < (0.95 if k % 400 < 200 else 0.0):  # also spans without feedback
            sample = (float(rng.uniform(0.0, 0.3)), float(rng.normal()),
                      float(rng.integers(1, 3)))
            a.observe(*sample)
            b.observe(*sample)
        assert a.step(float(demand[k])) == numpy_step(b, float(demand[k]))
        assert a._hist.data.tobytes() == b._hist.data.tobytes()
        assert a._plan_buf.tobytes() == b._plan_buf.tobytes()
    assert a.solver_failure_count == b.solver_failure_count > 0
    assert a.contact_relaxed_count == b.contact_relaxed_count > 0


def test_the_mpc_step_buffer_is_never_shared_by_a_copy() -> None:
    """The kernels take the step buffer's address: an algorithm cannot be copied or
    pickled (a copy would step on the original's buffer), and the history a copy of
    its own makes has views of its own data."""
    from cueing_bench.algorithms.mpc_qp import MPCQpsolvers
    from cueing_bench.model.history import FeedbackHistory

    a = MPCQpsolvers(CueingProblem.from_preset("default"))
    for duplicate in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="holds the addresses of its buffers"):
            duplicate(a)
    hist = FeedbackHistory(5, 3, channels=2)
    hist.hold(2.0)
    for twin in (copy.deepcopy(hist), pickle.loads(pickle.dumps(hist))):
        assert twin.pending_age == 2.0
        twin.rows[1][7][0] = 4.5
        twin.states[0][3][2] = -1.0
        assert twin.data[1, 7, 0] == 4.5 and twin.data[0, 3, 2] == -1.0
        assert not np.shares_memory(twin.data, hist.data)
        assert hist.data[1, 7, 0] == 0.0


def test_the_feedback_sample_rule_is_the_same_compiled() -> None:
    """``history.sample_period`` in Python (``FeedbackHistory.take``) and as the MPC
    step's kernel compiles it: the same period for every age, halves (round half to
    even), ages older than the ring, negative, infinite and NaN ones included."""
    from cueing_bench.algorithms.mpc.kernels import _sample_period
    from cueing_bench.model.history import HISTORY_PERIODS, FeedbackHistory, sample_period

    ages = [0.0, 0.5, 1.0, 1.5, 2.5, 3.49, 62.5, 63.0, 63.5, 64.0, 64.5, 1e300,
            float("inf"), -0.0, -1.0, float("nan")]
    for k in (0, 1, 2, 3, 62, 63, 64, 65, 200):
        for age in ages:
            s = sample_period(k, age)
            assert _sample_period(k, age) == s, (k, age)
            if 0.0 <= age <= 3.0 and k - round(age) >= max(1, k - HISTORY_PERIODS + 2):
                assert s == k - round(age)  # a sample still in the ring is taken
            hist = FeedbackHistory(3, 1)
            hist.hold(age)
            assert hist.take(k) == (None if s < 0 else s)
            assert hist.pending_age == -1.0 or age < 0.0
