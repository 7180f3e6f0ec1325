"""Acquisitions of adacorl.amm.active against brute force on a tiny model: every latent path
of every trace enumerated, every label outcome weighed by its exact posterior probability."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from adacorl.amm import Trajectories
from adacorl.amm.active.acquisitions import (density_scores, eig_scores, entropy_scores,
                                             similarity, unit_features)
from adacorl.amm.active.marginals import posterior_marginals
from adacorl.amm.active.units import make_units
from adacorl.amm.posterior import DirichletPosterior
from adacorl.amm.vi import kl_dirichlet

K, S, A = 2, 2, 2


def _tiny(seed: int = 0, labelled: bool = False, changepoints: bool = False):
    rng = np.random.default_rng(seed)
    lam = DirichletPosterior(b_x=rng.uniform(0.5, 3, K), T_x=rng.uniform(0.3, 4, (K, S, A, K)),
                             pi=rng.uniform(0.3, 4, (K, S, A)))
    s = [rng.integers(0, S, 4), rng.integers(0, S, 5), rng.integers(0, S, 3)]
    a = [rng.integers(0, A, 4), rng.integers(0, A, 5), rng.integers(0, A, 3)]
    x = None
    if labelled:
        x = [np.array([-1, 1, -1, -1]), np.full(5, -1), np.array([0, -1, -1])]
    data = Trajectories.from_lists(s, a, x=x)
    if changepoints:
        c = np.full(data.n_steps, -1, np.int64)
        c[1], c[5] = 1, 0
        c[data.offsets[1:] - 1] = -1
        data = data.with_changepoints(c, 0.8)
    e = lam.expected_log()
    return lam, data, (e["b_x"], e["T_x"], e["pi"])


def _paths(data: Trajectories, i: int, logs):
    """Every latent path of trace ``i`` with its exact posterior probability."""
    lb, lt, lp = logs
    lo, hi = int(data.offsets[i]), int(data.offsets[i + 1])
    s, a = data.s[lo:hi], data.a[lo:hi]
    x = None if data.x is None else data.x[lo:hi]
    out = []
    for path in itertools.product(range(K), repeat=hi - lo):
        if x is not None and any(l >= 0 and l != p for l, p in zip(x, path)):
            continue
        w = lb[path[0]] + sum(lp[path[t], s[t], a[t]] for t in range(len(path)))
        for t in range(len(path) - 1):
            w += lt[path[t], s[t], a[t], path[t + 1]]
            if data.c is not None and data.c[lo + t] >= 0:
                stay = path[t] == path[t + 1]
                w += np.log(data.p_c if (data.c[lo + t] == 1) == stay else 1 - data.p_c)  # 1 = x stays
        out.append((np.array(path), w))
    ws = np.array([w for _, w in out])
    p = np.exp(ws - ws.max())
    return [pa for pa, _ in out], p / p.sum()


def _segment_dist(paths, probs, lo: int, hi: int) -> dict:
    dist: dict = {}
    for pa, p in zip(paths, probs):
        key = tuple(pa[lo:hi])
        dist[key] = dist.get(key, 0.0) + p
    return dist


@pytest.mark.parametrize("labelled,changepoints", [(False, False), (True, False), (False, True)])
def test_marginals_match_enumeration(labelled, changepoints):
    _, data, logs = _tiny(1, labelled, changepoints)
    marg = posterior_marginals(data, *logs)
    for i in range(data.n_traces):
        paths, probs = _paths(data, i, logs)
        lo, hi = int(data.offsets[i]), int(data.offsets[i + 1])
        for t in range(hi - lo):
            g = np.array([sum(p for pa, p in zip(paths, probs) if pa[t] == j) for j in range(K)])
            np.testing.assert_allclose(marg.gamma[lo + t], g, atol=1e-10)
            if t + 1 < hi - lo:
                xi = np.zeros((K, K))
                for pa, p in zip(paths, probs):
                    xi[pa[t], pa[t + 1]] += p
                np.testing.assert_allclose(marg.xi[lo + t], xi, atol=1e-10)
        np.testing.assert_array_equal(marg.xi[hi - 1], 0.0)


@pytest.mark.parametrize("unit,labelled", [("trace", False), ("segment", False),
                                           ("segment", True)])
def test_entropy_matches_enumeration(unit, labelled):
    _, data, logs = _tiny(2, labelled)
    units = make_units(data, unit, segment_length=2)
    got = entropy_scores(posterior_marginals(data, *logs), units)
    for u in range(units.n):
        i = int(units.trace[u])
        paths, probs = _paths(data, i, logs)
        off = int(data.offsets[i])
        dist = _segment_dist(paths, probs, int(units.start[u]) - off, int(units.end[u]) - off)
        p = np.array(list(dist.values()))
        exact = float(-(p[p > 0] * np.log(p[p > 0])).sum())
        assert got[u] == pytest.approx(exact, abs=1e-9)


def _exact_eig(data, lam, logs, units, u):
    """E_y KL(Dir(lam - ubar + n(y)) || Dir(lam)) over T_x rows, enumerating y."""
    i = int(units.trace[u])
    paths, probs = _paths(data, i, logs)
    off = int(data.offsets[i])
    lo, hi = int(units.start[u]) - off, int(units.end[u]) - off
    dist = _segment_dist(paths, probs, lo, hi)
    s, a = data.s[off + lo: off + hi], data.a[off + lo: off + hi]

    def counts(y):
        n = np.zeros_like(lam.T_x)
        for t in range(len(y) - 1):
            n[y[t], s[t], a[t], y[t + 1]] += 1
        return n

    ubar = sum(p * counts(y) for y, p in dist.items())
    kls = {y: float(kl_dirichlet(np.maximum(lam.T_x - ubar + counts(y), 1e-6),
                                 lam.T_x).sum()) for y in dist}
    mean = sum(p * kls[y] for y, p in dist.items())
    var = sum(p * (kls[y] - mean) ** 2 for y, p in dist.items())
    return mean, var


@pytest.mark.parametrize("unit,labelled", [("trace", False), ("segment", True)])
def test_eig_matches_enumeration(unit, labelled):
    lam, data, logs = _tiny(3, labelled)
    # lambda (> the unit's expected counts) and q(x) enter the enumeration as they enter eig
    units = make_units(data, unit, segment_length=3)
    marg = posterior_marginals(data, *logs)
    n = 4000
    got = eig_scores(data, marg, lam.T_x + 5.0, logs, units, n, np.random.default_rng(0))
    lam5 = DirichletPosterior(lam.b_x, lam.T_x + 5.0, lam.pi)
    for u in range(units.n):
        exact, var = _exact_eig(data, lam5, logs, units, u)
        se = np.sqrt(var / n)
        assert abs(got[u] - exact) <= 4 * se + 1e-12, (u, got[u], exact, se)


def test_eig_same_seed_same_value_and_zero_for_known_units():
    lam, data, logs = _tiny(4, labelled=True)
    units = make_units(data, "segment", segment_length=1)  # single steps: no transitions
    marg = posterior_marginals(data, *logs)
    z = eig_scores(data, marg, lam.T_x + 5, logs, units, 16, np.random.default_rng(1))
    np.testing.assert_array_equal(z, 0.0)
    units = make_units(data, "trace")
    one = eig_scores(data, marg, lam.T_x + 5, logs, units, 16, np.random.default_rng(1))
    two = eig_scores(data, marg, lam.T_x + 5, logs, units, 16, np.random.default_rng(1))
    np.testing.assert_array_equal(one, two)


def test_density_matches_a_direct_double_loop():
    _, data, logs = _tiny(5)
    units = make_units(data, "segment", segment_length=2)
    F = unit_features(data, units, S, A)
    sim = similarity(F)
    base = entropy_scores(posterior_marginals(data, *logs), units)
    pool = np.ones(units.n, dtype=bool)
    pool[1] = False
    got = density_scores(base, sim, pool, beta=2.0)
    for u in range(units.n):
        others = [v for v in range(units.n) if pool[v] and v != u]
        cos = [F[u] @ F[v] / np.linalg.norm(F[u]) / np.linalg.norm(F[v]) for v in others]
        assert got[u] == pytest.approx(base[u] * np.mean(cos) ** 2, rel=1e-12)
    # features: the unit's state and action frequencies, each half summing to 1
    np.testing.assert_allclose(F[:, :S].sum(axis=1), 1.0)
    np.testing.assert_allclose(F[:, S:].sum(axis=1), 1.0)


def test_units_cover_every_step_once():
    _, data, _ = _tiny(6, labelled=True)
    for unit, L in (("trace", 10), ("segment", 2), ("segment", 1)):
        u = make_units(data, unit, L)
        steps = np.concatenate([u.steps(k) for k in range(u.n)])
        np.testing.assert_array_equal(steps, np.arange(data.n_steps))
        assert np.all(u.lengths <= (L if unit == "segment" else data.lengths.max()))
        for k in range(u.n):  # a unit never crosses a trace boundary
            tr = data.trace_index[u.steps(k)]
            assert np.all(tr == u.trace[k])
        lab = np.array([np.any(data.x[u.steps(k)] >= 0) for k in range(u.n)])
        np.testing.assert_array_equal(u.labelled, lab)
