"""Specification suggestions (PS1 / PS3 candidates ranked by how much confirming each would
change the fit) and writing accepted ones into a spec file."""

from __future__ import annotations

import numpy as np
import pytest

from adacorl.amm import AMMLearner, AgentMarkovModel
from adacorl.amm.active.spec_io import add_specs
from adacorl.amm.active.spec_suggest import suggest_specs
from adacorl.amm.spec_files import read_spec_file
from adacorl.amm.specs import PS1, PS3, resolve_constraints
from adacorl.amm.vi import global_update, kl_dirichlet
from adacorl.errors import InvalidConfigError

K, S, A = 3, 2, 2


def _model():
    """A cycle 0 -> 1 -> 2 -> 0 with long stays; 0 -> 2, 1 -> 0 and 2 -> 1 never happen."""
    T = np.zeros((K, S, A, K))
    for i in range(K):
        T[i, :, :, i] = 0.8
        T[i, :, :, (i + 1) % K] = 0.2
    pi = np.full((K, S, A), 0.1)
    pi[np.arange(K), :, np.arange(K) % A] = 0.9
    T_s = np.full((S, A, S), 0.5)
    return AgentMarkovModel(np.full(K, 1 / K), T, T_s, pi / pi.sum(axis=2, keepdims=True))


@pytest.fixture(scope="module")
def fit():
    m = _model()
    data = m.sample(30, 25, seed=0)
    learner = AMMLearner(K, max_iter=100, random_state=0).fit(data, m.T_s)  # supervised
    return learner, data, m


def test_candidates_say_what_the_data_say(fit):
    learner, data, _ = fit
    out = suggest_specs(learner, data)
    ps1 = {(c.spec.i, c.spec.targets[0]): c for c in out if isinstance(c.spec, PS1)}
    assert len(ps1) == K * (K - 1)
    for i in range(K):
        never = (i, (i - 1) % K)   # the transitions the model never makes
        happens = (i, (i + 1) % K)
        assert ps1[never].status == "supports" and ps1[never].expected_count < 1e-9
        assert ps1[happens].status == "contradicts" and ps1[happens].expected_count > 10
        assert ps1[never].evidence > ps1[happens].evidence
        # confirming what the data already say barely moves the fit
        assert ps1[never].change < 0.1 * ps1[happens].change
    ps3 = [c for c in out if isinstance(c.spec, PS3)]
    assert {c.spec.i for c in ps3} == set(range(K))
    for c in ps3:  # stays of mean 5 steps (0.8 self-transition): "lasts >= 4..6 steps"
        assert c.spec.t in (4.0, 5.0, 6.0) and c.status == "supports"
    assert [c.change for c in out] == sorted((c.change for c in out), reverse=True)


def test_change_is_the_weighted_kl_of_one_constrained_global_step(fit):
    """Brute force of one candidate's change: the CVI step by hand, rows weighted by their
    expected transitions."""
    from adacorl.amm.estep import LocalStep

    learner, data, _ = fit
    c = suggest_specs(learner, data, top=1)[0]
    prior, post = learner.prior_, learner.posterior_
    counts = LocalStep(data, {n: v.shape for n, v in prior.items()})(post.expected_log()).counts
    solver, _ = resolve_constraints([c.spec], K, S, A, ("x", "s", "a"))
    new = global_update(prior, counts, solver).T_x.reshape(-1, K)
    base = global_update(prior, counts).T_x.reshape(-1, K)
    w = counts["T_x"].reshape(-1, K).sum(axis=1)
    assert c.change == pytest.approx(float((w * kl_dirichlet(new, base)).sum() / w.sum()),
                                     rel=1e-9)


def test_known_statements_are_not_suggested_again(fit):
    learner, data, m = fit
    given = AMMLearner(K, max_iter=50, random_state=0,
                       constraints=[PS1(0, (2,)), PS3(1, 3)]).fit(data, m.T_s)
    out = suggest_specs(given, data)
    assert not any(isinstance(c.spec, PS1) and (c.spec.i, c.spec.targets) == (0, (2,))
                   for c in out)
    assert not any(isinstance(c.spec, PS3) and c.spec.i == 1 for c in out)
    assert len(out) == K * (K - 1) - 1 + K - 1


def test_top_names_and_bad_input(fit):
    learner, data, _ = fit
    out = suggest_specs(learner, data, top=2, names=["fetch", "cut", "wrap"])
    assert len(out) == 2 and ("never follows" in out[0].text or "lasts" in out[0].text)
    assert any(n in out[0].text for n in ("fetch", "cut", "wrap"))
    with pytest.raises(InvalidConfigError, match="learner: AMMLearner is not fitted"):
        suggest_specs(AMMLearner(K), data)
    with pytest.raises(InvalidConfigError, match="names: expected 3 latent names, got 2"):
        suggest_specs(learner, data, names=["a", "b"])
    with pytest.raises(InvalidConfigError, match="top"):
        suggest_specs(learner, data, top=0)
    with pytest.raises(InvalidConfigError, match=r"eps: expected a number in \(0, 1\)"):
        suggest_specs(learner, data, eps=2.0)


def test_accepted_statements_go_into_the_spec_file(tmp_path):
    path = tmp_path / "specs.yaml"
    path.write_text("latent: [fetch, cut, wrap]\nspecs:\n  - PS3: {i: cut, t: 4}\n")
    add_specs(path, [PS1(0, (2,), eps=1e-3), PS3(2, 5)])
    specs = read_spec_file(path)
    assert specs == [PS3(1, 4), PS1(0, (2,), eps=1e-3), PS3(2, 5)]
    assert "wrap" in path.read_text()  # new entries use the file's names
    fresh = tmp_path / "new.json"
    add_specs(fresh, [PS1(1, (0,))])
    assert read_spec_file(fresh) == [PS1(1, (0,))]
    with pytest.raises(InvalidConfigError, match="specs: only PS1 and PS3"):
        add_specs(fresh, ["PS9"])
