"""Behaviour cloning (adacorl.baselines.bc): recovery of a known policy, the numpy forward
pass against scikit-learn's, the saved form, the un-sticking rule and bad inputs; and the
Overcooked nets' held-out accuracy above the majority class."""

import numpy as np
import pytest

from adacorl.baselines.bc import MLPPolicy, fit_mlp_policy, unstuck
from adacorl.errors import InvalidDataError


def _data(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5))
    W = rng.normal(size=(5, 4))
    return X, np.argmax(X @ W, axis=1)


def test_recovers_a_known_policy_and_saves(tmp_path):
    X, y = _data()
    pol = fit_mlp_policy(X[:2000], y[:2000], 6, hidden=(32,), max_iter=300)
    assert pol.accuracy(X[2000:], y[2000:]) > 0.9
    p = pol.proba(X[:50])
    assert p.shape == (50, 6) and np.allclose(p.sum(axis=1), 1)
    assert p[:, 4:].max() < 1e-6  # actions never seen keep (almost) no mass
    pol.save(tmp_path / "bc.npz")
    again = MLPPolicy.load(tmp_path / "bc.npz")
    assert np.array_equal(again.proba(X[:50]), p)


def test_forward_pass_matches_sklearn():
    from sklearn.neural_network import MLPClassifier

    X, y = _data(800, 1)
    pol = fit_mlp_policy(X, y, 4, hidden=(16, 8), max_iter=50, random_state=3)
    clf = MLPClassifier(hidden_layer_sizes=(16, 8), max_iter=50, early_stopping=True,
                        random_state=3)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clf.fit(X, y)
    assert np.allclose(pol.proba(X), clf.predict_proba(X), atol=1e-9)


def test_unstuck_and_bad_inputs(tmp_path):
    p = np.array([0.1, 0.1, 0.1, 0.1, 0.5, 0.1])
    q = unstuck(p, True, 0)
    assert q[0] == 0 and q[4] == 0 and np.isclose(q.sum(), 1)
    assert unstuck(p, False, 0) is p
    X, y = _data(100)
    with pytest.raises(InvalidDataError, match="y: actions must lie in 0..3"):
        fit_mlp_policy(X, y, 3)
    with pytest.raises(InvalidDataError, match="X, y"):
        fit_mlp_policy(X, y[:10], 6)
    pol = fit_mlp_policy(X, y, 6, max_iter=5)
    with pytest.raises(InvalidDataError, match="X: expected 5 features"):
        pol.proba(X[:, :3])
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(InvalidDataError, match="path:"):
        MLPPolicy.load(tmp_path / "x.npz")


def test_overcooked_nets_beat_the_action_frequencies_on_held_out_games():
    # People stay still in about 70 % of the steps, so top-1 accuracy sits near that share;
    # the held-out likelihood shows what the net learned beyond the frequencies.
    from adacorl.experiments.overcooked_partner_models import fit_bc_net

    bc, info = fit_bc_net("cramped_room", "bc", max_iter=30)
    assert info["bc_fit_split"] == "train"
    assert info["bc_heldout_loglik"] > info["bc_marginal_heldout_loglik"] + 0.05
    assert info["bc_heldout_accuracy"] > 0.6
