"""CVI at real-data sizes (issue 14): constraint groups with different numbers of
inequalities share one batch (zero-padded), the polygammas the solver uses, and the
answers against the SLSQP reference."""

from __future__ import annotations

import numpy as np
from scipy.special import zeta

from adacorl.amm.constraints import ConstraintSet
from adacorl.amm.cvi import CVIRowSolver, kkt_residual, kkt_residual_rows, solve_row
from adacorl.amm.cvi import row_objective, trigamma_tetragamma
from adacorl.amm.specs import compile_specs
from adacorl.datasets.overcooked import task_order_specs


def test_polygammas_match_scipy():
    x = np.concatenate([np.geomspace(1e-10, 1e13, 4000),
                        np.random.default_rng(0).uniform(0, 30, 4000)])
    t1, t2 = trigamma_tetragamma(x)
    np.testing.assert_allclose(t1, zeta(2.0, x), rtol=3e-15)
    np.testing.assert_allclose(t2, -2.0 * zeta(3.0, x), rtol=3e-14)
    np.testing.assert_allclose(trigamma_tetragamma(x, second=False), t1)


def test_mixed_groups_share_a_batch_and_match_slsqp():
    K, S, A = 5, 3, 2
    specs = compile_specs(task_order_specs(), K, S, A)
    solver = CVIRowSolver.from_constraints(specs.constraints, K, S, A)
    groups = solver.compiled.rows_of("T_x")
    assert len({g.A_in.shape[0] for g in groups}) > 1  # 1, 2 and 3 bounds a row
    rng = np.random.default_rng(1)
    n_rows = K * S * A
    prior = np.ones((n_rows, K))
    counts = rng.gamma(0.7, 6.0, size=(n_rows, K))
    out = solver("T_x", prior, counts)
    st = solver.stats_[-1]
    assert st.n_fast == st.n_solved and st.n_slsqp == 0 and st.n_failed == 0
    e = prior + counts
    for g in groups:
        flat = np.ravel_multi_index(tuple(g.rows.T), (K, S, A))
        for r in flat:
            k = kkt_residual(out[r], e[r], g.A_eq, g.A_in)
            assert k["stationarity"] < 1e-8 and k["min_mu"] > -1e-9 and k["violation"] <= 1e-9
            ref = solve_row(e[r], g.A_eq, g.A_in)
            lf, lr = row_objective(out[r], e[r]), row_objective(ref.lam, e[r])
            assert lf >= lr - 1e-9 * abs(lr)
    # a second call warm-starts: the same e keeps every answer (KKT already met)
    again = solver("T_x", prior, counts)
    np.testing.assert_array_equal(again, out)
    assert solver.stats_[-1].n_warm_optimal == st.n_solved


def test_kkt_rows_accept_per_row_constraints_with_zero_padding():
    cs = ConstraintSet(task_order_specs()[0].constraints(5))
    g = cs.compile(5, 1, 1).rows_of("T_x")[0]
    rng = np.random.default_rng(2)
    lam, e = rng.gamma(2.0, 3.0, (4, 5)) + 0.1, rng.gamma(2.0, 3.0, (4, 5)) + 0.1
    shared = kkt_residual_rows(lam, e, g.A_eq, g.A_in)
    padded = np.concatenate([np.broadcast_to(g.A_in, (4,) + g.A_in.shape),
                             np.zeros((4, 2, 5))], axis=1)
    per_row = kkt_residual_rows(lam, e, np.zeros((4, 0, 5)), padded)
    np.testing.assert_allclose(per_row[0], shared[0], rtol=1e-12)
    np.testing.assert_allclose(per_row[1], shared[1], rtol=1e-12, atol=1e-15)
