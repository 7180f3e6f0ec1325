"""The lower-bound-only input of Tables 4.2/4.3 (``SelfTransitionSolver``) on CVI's solvers."""

import numpy as np
import pytest

from adacorl import InvalidConfigError
from adacorl.amm.cvi import SelfTransitionSolver, kkt_residual, row_objective, solve_row


def _solve(e, i, b):
    """Rows ``e (R, n)`` with ``theta_i[r] >= b`` through a SelfTransitionSolver: row ``r``
    becomes ``T_x[x=i[r], s=r, a=0]`` of an untied T_x with ``K = n``."""
    R, n = e.shape
    mask = np.zeros((R, 1), dtype=bool)
    mask[:, 0] = True
    prior = np.ones((n, R, 1, n))
    counts = np.zeros_like(prior)
    counts[i, np.arange(R), 0] = e - 1.0  # prior + counts = e on the constrained rows
    out = SelfTransitionSolver(mask, n, b)("T_x", prior.reshape(-1, n), counts.reshape(-1, n))
    return out.reshape(n, R, 1, n)[i, np.arange(R), 0]


def test_matches_the_general_slsqp_solver_and_is_a_kkt_point():
    rng = np.random.default_rng(0)
    R, n, b = 25, 4, 0.95
    e = rng.gamma(0.5, 3.0, size=(R, n)) + 1.05
    i = rng.integers(n, size=R)
    lam = _solve(e, i, b)
    for r in range(R):
        A_in = -b * np.ones((1, n))
        A_in[0, i[r]] += 1.0
        assert lam[r, i[r]] / lam[r].sum() >= b - 1e-9
        ref = solve_row(e[r], np.zeros((0, n)), A_in)
        assert row_objective(lam[r], e[r]) >= row_objective(ref.lam, e[r]) - 1e-7 * (
            1 + abs(row_objective(ref.lam, e[r])))
        k = kkt_residual(lam[r], e[r], np.zeros((0, n)), A_in)
        assert k["stationarity"] < 1e-5 and k["min_mu"] >= -1e-8


def test_feasible_rows_keep_the_closed_form():
    e = np.array([[50.0, 1.1, 1.1], [1.0, 1.0, 1.0]])
    lam = _solve(e, np.array([0, 2]), 0.9)
    np.testing.assert_array_equal(lam[0], e[0])
    assert lam[1, 2] / lam[1].sum() == pytest.approx(0.9, abs=1e-9)


def test_self_transition_solver_touches_only_masked_tx_rows():
    K, S, A = 2, 3, 2
    mask = np.zeros((S, A), dtype=bool)
    mask[1, 0] = True
    solver = SelfTransitionSolver(mask, K, 0.9)
    prior = np.ones((K * S * A, K))
    counts = np.zeros_like(prior)
    assert solver("pi", prior, counts) is None
    out = solver("T_x", prior, counts).reshape(K, S, A, K)
    theta = out / out.sum(-1, keepdims=True)
    assert theta[0, 1, 0, 0] >= 0.9 - 1e-9 and theta[1, 1, 0, 1] >= 0.9 - 1e-9
    np.testing.assert_array_equal(out[:, 0], 1.0)
    with pytest.raises(InvalidConfigError, match="bound"):
        SelfTransitionSolver(mask, K, 1.0)
    with pytest.raises(InvalidConfigError, match="row_solver: T_x rows have shape"):
        solver("T_x", prior[:3], counts[:3])
