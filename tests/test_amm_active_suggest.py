"""AMMLearner.suggest: deterministic selection for a seed, batches without redundant picks,
warm-started refits, and one test per bad input (typed errors naming the argument)."""

from __future__ import annotations

import numpy as np
import pytest

from adacorl.amm import AMMLearner, GibbsSampler
from adacorl.amm.active.batch import select_batch
from adacorl.domains.highway import Highway
from adacorl.errors import InvalidConfigError, InvalidDataError


@pytest.fixture(scope="module")
def fitted():
    hw = Highway()
    truth = hw.generate(8, length=20, seed=3)
    data = truth.keep_labels([0])  # trace 0 labelled
    learner = AMMLearner(2, max_iter=40, random_state=0).fit(data, hw.T_s)
    return learner, data, truth, hw


@pytest.mark.parametrize("acq", ["entropy", "eig", "density", "random"])
@pytest.mark.parametrize("unit", ["trace", "segment"])
def test_same_seed_same_picks_and_only_unlabelled_units(fitted, acq, unit):
    learner, data, _, _ = fitted
    kw = dict(budget=3, unit=unit, acquisition=acq, segment_length=5, n_samples=8)
    a = learner.suggest(data, random_state=7, **kw)
    b = learner.suggest(data, random_state=7, **kw)
    np.testing.assert_array_equal(a.picked, b.picked)
    np.testing.assert_array_equal(np.nan_to_num(a.scores, nan=-1), np.nan_to_num(b.scores, nan=-1))
    assert len(set(a.picked.tolist())) == 3
    assert not np.any(a.units.labelled[a.picked])
    assert np.all(np.isnan(a.scores[a.units.labelled]))
    if acq == "random":  # another seed, another draw (with 7 traces / 28 segments to pick from)
        draws = {tuple(learner.suggest(data, random_state=s, **kw).picked) for s in range(6)}
        assert len(draws) > 1


def test_top_pick_is_the_highest_score_without_diversity(fitted):
    learner, data, _, _ = fitted
    sug = learner.suggest(data, budget=4, acquisition="entropy", diversity=0.0, random_state=0)
    s = np.nan_to_num(sug.scores, nan=-np.inf)
    np.testing.assert_array_equal(sug.picked, np.argsort(-s, kind="stable")[:4])


def test_batch_skips_a_copy_of_a_picked_unit():
    scores = np.array([1.0, 0.99, 0.5, 0.1])
    sim = np.eye(4)
    sim[0, 1] = sim[1, 0] = 1.0  # unit 1 repeats unit 0
    rng = np.random.default_rng(0)
    cand = np.ones(4, dtype=bool)
    assert select_batch(scores, 2, cand, sim, 1.0, rng).tolist() == [0, 2]
    assert select_batch(scores, 2, cand, sim, 0.0, rng).tolist() == [0, 1]
    cand[2] = False
    assert select_batch(scores, 2, cand, sim, 1.0, rng).tolist() == [0, 3]


def test_label_reveals_the_picked_steps_only(fitted):
    learner, data, truth, _ = fitted
    sug = learner.suggest(data, budget=2, unit="segment", segment_length=4, random_state=1)
    new = sug.label(data, truth.x)
    changed = np.flatnonzero(new.x != data.x)
    np.testing.assert_array_equal(np.sort(changed), np.sort(sug.steps))
    np.testing.assert_array_equal(new.x[sug.steps], truth.x[sug.steps])
    rows = sug.rows()
    assert [r["rank"] for r in rows] == [1, 2]
    assert all(r["last_step"] - r["first_step"] + 1 <= 4 for r in rows)


def test_warm_start_refit_starts_from_the_last_posterior(fitted):
    learner, data, truth, hw = fitted
    sug = learner.suggest(data, budget=2, random_state=0)
    more = sug.label(data, truth.x)
    cold = AMMLearner(2, max_iter=200, tol=1e-6, random_state=0).fit(more, hw.T_s)
    warm = AMMLearner(2, max_iter=200, tol=1e-6, random_state=0).fit(
        more, hw.T_s, init=cold.posterior_)
    # started at the optimum, VI stays there: converged at once, same ELBO
    assert warm.converged_ and warm.n_iter_ <= 3
    assert warm.elbo_[-1] == pytest.approx(cold.elbo_[-1], rel=1e-6)
    # the first ELBO of a warm start is that of the posterior it was given
    warm2 = AMMLearner(2, max_iter=1, random_state=5).fit(more, hw.T_s, init=learner.posterior_)
    probe = AMMLearner(2, max_iter=1, random_state=9).fit(more, hw.T_s, init=learner.posterior_)
    assert warm2.elbo_[0] == probe.elbo_[0]  # the seed plays no part


# ------------------------------------------------------------------ bad input
def test_budget_larger_than_the_pool(fitted):
    learner, data, _, _ = fitted
    with pytest.raises(InvalidConfigError, match=r"budget: 8 traces asked for but only 7 "
                                                 r"unlabelled traces"):
        learner.suggest(data, budget=8)


@pytest.mark.parametrize("budget", [0, -1, 1.5, True, "2"])
def test_bad_budget(fitted, budget):
    learner, data, _, _ = fitted
    with pytest.raises(InvalidConfigError, match="budget"):
        learner.suggest(data, budget=budget)


def test_candidates_already_labelled(fitted):
    learner, data, _, _ = fitted
    with pytest.raises(InvalidConfigError, match="candidates: trace 0 is already labelled"):
        learner.suggest(data, candidates=[0, 2])
    with pytest.raises(InvalidConfigError, match="candidates: trace 9 is outside 0..7"):
        learner.suggest(data, candidates=[9])
    sug = learner.suggest(data, budget=2, candidates=[3, 5], random_state=0)
    assert sorted(sug.traces.tolist()) == [3, 5]


def test_every_trace_labelled(fitted):
    learner, _, truth, _ = fitted
    with pytest.raises(InvalidConfigError, match=r"budget: 1 traces asked for but only 0 "
                                                 r"unlabelled traces.*8 of 8 traces already"):
        learner.suggest(truth)


def test_unknown_unit_and_acquisition(fitted):
    learner, data, _, _ = fitted
    with pytest.raises(InvalidConfigError, match=r"unit: expected one of \('trace', "
                                                 r"'segment'\), got 'step'"):
        learner.suggest(data, unit="step")
    with pytest.raises(InvalidConfigError, match="acquisition: expected one of .* got 'bald'"):
        learner.suggest(data, acquisition="bald")
    with pytest.raises(InvalidConfigError, match="segment_length"):
        learner.suggest(data, unit="segment", segment_length=0)
    with pytest.raises(InvalidConfigError, match=r"diversity: expected a number in \[0, 1\]"):
        learner.suggest(data, diversity=2)
    with pytest.raises(InvalidDataError, match="traces: expected adacorl.amm.Trajectories"):
        learner.suggest([1, 2])


def test_unfitted_learner(fitted):
    _, data, _, _ = fitted
    with pytest.raises(InvalidConfigError, match="learner: AMMLearner is not fitted"):
        AMMLearner(2).suggest(data)


def test_eig_needs_a_dirichlet_posterior(fitted):
    import copy

    learner, data, _, hw = fitted
    g = GibbsSampler(2, n_samples=3, burn_in=2, random_state=0).fit(data, hw.T_s)
    assert g.suggest(data, acquisition="eig", n_samples=4, random_state=0).picked.size == 1
    bare = copy.copy(learner)  # a fitted learner with a model_ but no posterior_
    del bare.posterior_
    assert bare.suggest(data, random_state=0).picked.size == 1  # entropy reads model_
    with pytest.raises(InvalidConfigError, match="acquisition: 'eig' needs a Dirichlet"):
        bare.suggest(data, acquisition="eig")


def test_bad_warm_start(fitted):
    learner, data, _, hw = fitted
    with pytest.raises(InvalidConfigError, match="init: expected a DirichletPosterior"):
        AMMLearner(2).fit(data, hw.T_s, init="kmeans")
    with pytest.raises(InvalidConfigError, match=r"init: b_x has shape \(2,\), this fit needs "
                                                 r"\(3,\)"):
        AMMLearner(3).fit(data, hw.T_s, init=learner.posterior_)
    with pytest.raises(InvalidConfigError, match="init: GibbsSampler cannot start"):
        GibbsSampler(2).fit(data, hw.T_s, init=learner.posterior_)
