"""Behaviour cloning on features: a small multilayer perceptron (scikit-learn's
``MLPClassifier``), as Carroll et al. (2019) cloned human chefs from the Overcooked games.

scikit-learn rather than PyTorch: the nets are tiny (two hidden layers of 64 on about a
hundred features, 10-20 thousand examples a kitchen), train on a CPU in seconds, and
scikit-learn is one well-kept wheel with no GPU stack. Only fitting uses it: the fitted
weights are kept as plain arrays and :meth:`MLPPolicy.proba` runs the forward pass in
numpy, so playing needs no scikit-learn and a saved policy is an ``.npz`` of arrays (never
a pickle).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .._io import atomic_write
from .._validate import positive_int
from ..errors import InvalidConfigError, InvalidDataError

__all__ = ["MLPPolicy", "fit_mlp_policy", "unstuck"]


@dataclass(frozen=True, eq=False)
class MLPPolicy:
    """``pi(a | features)``: ReLU layers ``weights[k] (n_in, n_out)``, ``biases[k]``, a
    softmax over ``n_actions`` outputs."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    n_actions: int

    def proba(self, X: np.ndarray) -> np.ndarray:
        """``(N, n_actions)`` action probabilities of features ``X (N, n_features)``."""
        h = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if h.shape[1] != self.weights[0].shape[0]:
            raise InvalidDataError(f"X: expected {self.weights[0].shape[0]} features, "
                                   f"got {h.shape[1]}")
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w + b
            if k + 1 < len(self.weights):
                np.maximum(h, 0.0, out=h)
        h -= h.max(axis=1, keepdims=True)
        np.exp(h, out=h)
        return h / h.sum(axis=1, keepdims=True)

    def accuracy(self, X: np.ndarray, y: np.ndarray) -> float:
        """Top-1 accuracy on ``(X, y)``."""
        return float(np.mean(np.argmax(self.proba(X), axis=1) == np.asarray(y)))

    def log_likelihood(self, X: np.ndarray, y: np.ndarray) -> float:
        """Mean ``ln pi(y | X)`` (nats per example)."""
        p = self.proba(X)
        return float(np.mean(np.log(np.maximum(p[np.arange(len(p)), np.asarray(y)], 1e-300))))

    def save(self, path: str | Path) -> None:
        arrays = {f"w{k}": w for k, w in enumerate(self.weights)}
        arrays.update({f"b{k}": b for k, b in enumerate(self.biases)})
        arrays["n_actions"] = np.array(self.n_actions)

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        atomic_write(Path(path), write, name="path")

    @classmethod
    def load(cls, path: str | Path) -> "MLPPolicy":
        try:
            z = np.load(Path(path), allow_pickle=False)
            n = sum(1 for k in z.files if k.startswith("w"))
            return cls(tuple(z[f"w{k}"] for k in range(n)), tuple(z[f"b{k}"] for k in range(n)),
                       int(z["n_actions"]))
        except (OSError, KeyError, ValueError) as exc:
            raise InvalidDataError(f"path: {path} is not a saved MLPPolicy ({exc})") from None


def fit_mlp_policy(X: np.ndarray, y: np.ndarray, n_actions: int, *,
                   hidden: Sequence[int] = (64, 64), max_iter: int = 200,
                   random_state: int = 0) -> MLPPolicy:
    """Fit ``pi(a | x)`` on examples ``X (N, F)`` and actions ``y (N,)`` in ``0..n_actions``
    (Adam, early stopping on a 10 % validation split). Actions never seen get probability
    from the softmax's bias only (every action keeps an output)."""
    try:
        from sklearn.neural_network import MLPClassifier
    except ImportError:
        raise InvalidConfigError("behaviour cloning needs scikit-learn: "
                                 "`pip install adacorl[overcooked]`") from None
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y)
    positive_int("n_actions", n_actions, minimum=2)
    positive_int("max_iter", max_iter)
    if X.ndim != 2 or y.shape != (X.shape[0],) or X.shape[0] < 10:
        raise InvalidDataError(f"X, y: expected (N, F) and (N,) with N >= 10, got {X.shape} "
                               f"and {y.shape}")
    if y.min() < 0 or y.max() >= n_actions:
        raise InvalidDataError(f"y: actions must lie in 0..{n_actions}")
    clf = MLPClassifier(hidden_layer_sizes=tuple(hidden), max_iter=max_iter,
                        early_stopping=True, random_state=random_state)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a ConvergenceWarning at max_iter is expected
        clf.fit(X, y)
    weights = [np.array(w) for w in clf.coefs_]
    biases = [np.array(b) for b in clf.intercepts_]
    classes = np.asarray(clf.classes_)
    # Map the output layer onto all n_actions (absent actions: a very low logit).
    w_out = np.zeros((weights[-1].shape[0], n_actions))
    b_out = np.full(n_actions, -30.0)
    if len(classes) == 2 and weights[-1].shape[1] == 1:  # sklearn's binary form
        w_out[:, classes[1]] = weights[-1][:, 0]
        b_out[classes[1]] = biases[-1][0]
        b_out[classes[0]] = 0.0
    else:
        w_out[:, classes] = weights[-1]
        b_out[classes] = biases[-1]
    weights[-1], biases[-1] = w_out, b_out
    return MLPPolicy(tuple(weights), tuple(biases), int(n_actions))


def unstuck(p: np.ndarray, stuck: bool, last_action: int, stay: int = 4) -> np.ndarray:
    """Carroll et al.'s rule for cloned chefs: one that has not moved or turned for the last
    steps does not repeat its last action nor stay (their probabilities are removed and the
    rest renormalised; unchanged when nothing would remain)."""
    if not stuck:
        return p
    q = np.array(p, dtype=np.float64)
    q[[last_action, stay]] = 0.0
    z = q.sum()
    return q / z if z > 0 else p
