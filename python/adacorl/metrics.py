"""State-inference and model-alignment metrics (thesis Sec. 4.9.1, Eq. 4.37-4.39).

* :func:`match_latent` finds the correspondence between true and inferred latent labels that
  minimises the normalised Hamming distance (the Munkres / Hungarian algorithm on the
  confusion matrix, ``scipy.optimize.linear_sum_assignment``). The numbers of true and
  inferred states may differ (nonparametric learners): unmatched states count as errors.
* :func:`hamming_distance` is the fraction of steps whose inferred label, after matching,
  differs from the true one.
* :func:`weighted_kl` compares a learned AMM with the true one row by row under a matching:
  ``T_x`` rows weighted by the relative counts of ``(x, s, a)`` (Eq. 4.37), policy rows
  ``pi(.|s, x)`` weighted by the relative counts of ``(x, s)`` (Eq. 4.38 as corrected in
  DESIGN.md: the thesis prints ``pi(.|s, a)``), and ``b_x`` plainly (Eq. 4.39).

A *matching* is an int array ``m`` of length ``K_true``: ``m[k]`` is the learned/inferred
latent index matched to true index ``k``, or -1 when ``k`` has no partner.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ._validate import index_array
from .amm.data import Trajectories
from .amm.model import AgentMarkovModel
from .errors import InvalidConfigError, InvalidDataError, InvalidModelError

__all__ = ["confusion_matrix", "match_latent", "hamming_distance", "kl_rows", "weighted_kl"]


def _labels(name: str, value: Any) -> np.ndarray:
    if isinstance(value, Trajectories):
        if value.x is None:
            raise InvalidDataError(f"{name}: the trajectories carry no labels x")
        value = value.x
    arr = index_array(name, value, np.iinfo(np.int64).max)
    if arr.size == 0:
        raise InvalidDataError(f"{name}: is empty")
    return arr


def _labels_allow_missing(name: str, value: Any) -> np.ndarray:
    if value is None:
        raise InvalidDataError(f"{name}: the trajectories carry no labels x")
    return index_array(name, value, np.iinfo(np.int64).max, allow_missing=True)


def _size(name: str, given: int | None, labels: np.ndarray) -> int:
    need = int(labels.max()) + 1
    if given is None:
        return need
    if isinstance(given, bool) or not isinstance(given, (int, np.integer)) or given < 1:
        raise InvalidConfigError(f"{name}: expected an integer >= 1, got {given!r}")
    if given < need:
        raise InvalidDataError(f"{name}: is {given} but the labels contain state {need - 1}")
    return int(given)


def _pair(true_x: Any, pred_x: Any) -> tuple[np.ndarray, np.ndarray]:
    t = _labels("true_x", true_x)
    p = _labels("pred_x", pred_x)
    if t.shape != p.shape:
        raise InvalidDataError(f"pred_x: has {p.size} steps but true_x has {t.size}")
    return t, p


#: Most cells a confusion matrix may have (128 MiB of counts). Labels index latent states, so
#: a label of a billion asks for a billion states: refused with an error, not an allocation.
MAX_CONFUSION_CELLS = 1 << 24


def confusion_matrix(true_x: Any, pred_x: Any, n_true: int | None = None,
                     n_pred: int | None = None) -> np.ndarray:
    """Counts ``C[i, j]`` of steps with true label ``i`` and inferred label ``j``,
    shape ``(n_true, n_pred)``. Labels are flat int arrays (or labelled Trajectories).
    At most :data:`MAX_CONFUSION_CELLS` cells."""
    t, p = _pair(true_x, pred_x)
    kt, kp = _size("n_true", n_true, t), _size("n_pred", n_pred, p)
    if kt * kp > MAX_CONFUSION_CELLS:
        name, k = ("true_x", kt) if kt >= kp else ("pred_x", kp)
        raise InvalidDataError(
            f"{name}: labels up to {k - 1} make a {kt} x {kp} confusion matrix, more than "
            f"{MAX_CONFUSION_CELLS} cells; labels index latent states from 0")
    C = np.zeros((kt, kp), dtype=np.int64)
    np.add.at(C, (t, p), 1)
    return C


def match_latent(true_x: Any, pred_x: Any, n_true: int | None = None,
                 n_pred: int | None = None) -> np.ndarray:
    """The Munkres correspondence that minimises the Hamming distance.

    Returns ``m`` of shape ``(n_true,)``: ``m[k]`` is the inferred label matched to true label
    ``k`` (-1 if there are fewer inferred than true states and ``k`` is left over).
    """
    C = confusion_matrix(true_x, pred_x, n_true, n_pred)
    rows, cols = linear_sum_assignment(C, maximize=True)
    m = np.full(C.shape[0], -1, dtype=np.int64)
    m[rows] = cols
    return m


def _check_matching(matching: Any, n_true: int, n_learned: int) -> np.ndarray:
    m = np.asarray(matching)
    if m.ndim != 1 or m.shape[0] != n_true or (m.size and not np.issubdtype(m.dtype, np.integer)):
        raise InvalidConfigError(
            f"matching: expected {n_true} integer entries (one per true latent state), "
            f"got shape {m.shape} dtype {m.dtype}"
        )
    m = m.astype(np.int64)
    if np.any((m < -1) | (m >= n_learned)):
        i = int(np.argmax((m < -1) | (m >= n_learned)))
        raise InvalidConfigError(f"matching: entry {i} is {int(m[i])}, outside [-1, {n_learned})")
    used = m[m >= 0]
    if np.unique(used).size != used.size:
        raise InvalidConfigError(f"matching: maps two true states to the same learned state: {m}")
    return m


def hamming_distance(true_x: Any, pred_x: Any, n_latent: int | None = None, *,
                     matching: Any = None, skip_unknown: bool = False) -> float:
    """Normalised Hamming distance between true and inferred label sequences, in [0, 1].

    ``matching`` (see module doc) defaults to :func:`match_latent` of these sequences; pass the
    training-set matching to score test predictions (thesis Sec. 4.9.1 reuses it).
    ``n_latent`` optionally bounds both label ranges (a check, it does not change the value).
    ``skip_unknown=True`` scores only the steps whose true label is known (``true_x >= 0``;
    real data labelled from the future of a trace leaves its last steps unknown).
    """
    if not isinstance(skip_unknown, (bool, np.bool_)):
        raise InvalidConfigError(f"skip_unknown: expected True or False, got {skip_unknown!r}")
    if skip_unknown:
        tx = true_x.x if isinstance(true_x, Trajectories) else true_x
        px = pred_x.x if isinstance(pred_x, Trajectories) else pred_x
        tx = np.asarray(_labels_allow_missing("true_x", tx))
        px = np.asarray(_labels_allow_missing("pred_x", px))
        if tx.shape != px.shape:
            raise InvalidDataError(f"pred_x: has {px.size} steps but true_x has {tx.size}")
        known = tx >= 0
        if not np.any(known):
            raise InvalidDataError("true_x: no step has a known label (all are -1)")
        true_x, pred_x = tx[known], px[known]
    t, p = _pair(true_x, pred_x)
    n_true = _size("n_latent", n_latent, t)
    if matching is None:
        m = match_latent(t, p, n_true, _size("n_latent", n_latent, p))
    else:
        m = np.asarray(matching)
        if m.ndim != 1 or m.shape[0] < n_true:
            raise InvalidConfigError(
                f"matching: expected one entry per true state (>= {n_true}), got shape {m.shape}"
            )
        # The matching may come from another data set (training), so it may name more
        # states than these labels use; only its form is checked.
        m = _check_matching(m, m.shape[0], np.iinfo(np.int64).max)
    return float(np.mean(m[t] != p))


def kl_rows(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``KL(p || q)`` along the last axis. Terms with ``p = 0`` add 0; ``q = 0`` where ``p > 0``
    gives ``inf`` (an honest answer: the learned model rules out what happens)."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, p * (np.log(np.where(p > 0, p, 1.0)) - np.log(q)), 0.0)
    return terms.sum(axis=-1)


def _weighted(kl: np.ndarray, w: np.ndarray) -> float:
    """``sum w * kl`` with ``w`` normalised; rows of weight 0 never count (even if inf)."""
    total = w.sum()
    if total == 0:
        raise InvalidDataError("data: holds no steps to weight the rows with")
    on = w > 0
    return float(np.sum(w[on] * kl[on]) / total)


def weighted_kl(true_model: AgentMarkovModel, learned_model: AgentMarkovModel,
                data: Trajectories, matching: Any = None) -> dict[str, float]:
    """Weighted KL divergences of ``T_x``, ``pi`` and ``b_x`` (Eq. 4.37-4.39).

    ``data`` must carry the true labels on every step; its relative counts weight the rows:
    ``eta_xsa`` over steps that have a successor (a ``T_x`` row emits ``x_{t+1}``) and ``eta_xs``
    over all steps. ``matching`` (length ``K_true``, see module doc; default identity) maps true
    to learned latent states, applied to both the conditioning ``x`` and the outcome ``x'`` of
    ``T_x``. A true state without partner (-1) gives ``inf`` wherever it carries weight.
    Returns ``{"T_x": ..., "pi": ..., "b_x": ...}``.
    """
    for name, mdl in (("true_model", true_model), ("learned_model", learned_model)):
        if not isinstance(mdl, AgentMarkovModel):
            raise InvalidModelError(f"{name}: expected an AgentMarkovModel, got {type(mdl).__name__}")
    if not isinstance(data, Trajectories):
        raise InvalidDataError(f"data: expected Trajectories, got {type(data).__name__}")
    K, S, A = true_model.n_latent, true_model.n_states, true_model.n_actions
    L = learned_model.n_latent
    if (learned_model.n_states, learned_model.n_actions) != (S, A):
        raise InvalidModelError(
            f"learned_model: has S={learned_model.n_states}, A={learned_model.n_actions} but "
            f"true_model has S={S}, A={A}"
        )
    if data.x is None or np.any(data.x < 0):
        raise InvalidDataError("data: the true latent label of every step is needed (x has -1 or is None)")
    data.check_against(S, A, K)
    if matching is None:
        if L != K:
            raise InvalidConfigError(
                f"matching: needed because the models have {K} and {L} latent states"
            )
        m = np.arange(K)
    else:
        m = _check_matching(matching, K, L)

    # Learned parameters moved into the true index space; an unmatched state gets q = 0,
    # so every row that needs it is inf.
    ok = m >= 0
    mm = np.where(ok, m, 0)
    b_hat = np.where(ok, learned_model.b_x[mm], 0.0)
    pi_hat = np.where(ok[:, None, None], learned_model.pi[mm], 0.0)
    Tl = learned_model.T_x_full()[mm][..., mm]  # (K, S, A, K): rows m(x), outcomes m(x')
    T_hat = np.where(ok[:, None, None, None] & ok[None, None, None, :], Tl, 0.0)

    x, s, a = data.x, data.s, data.a
    has_next = np.ones(data.n_steps, dtype=bool)
    has_next[data.offsets[1:] - 1] = False
    eta_xsa = np.zeros((K, S, A))
    np.add.at(eta_xsa, (x[has_next], s[has_next], a[has_next]), 1.0)
    eta_xs = np.zeros((K, S))
    np.add.at(eta_xs, (x, s), 1.0)

    kl_T = kl_rows(true_model.T_x_full(), T_hat)           # Eq. 4.37
    kl_pi = kl_rows(true_model.pi, pi_hat)                  # Eq. 4.38 (DESIGN.md erratum)
    return {
        "T_x": _weighted(kl_T, eta_xsa) if has_next.any() else float("nan"),
        "pi": _weighted(kl_pi, eta_xs),
        "b_x": float(kl_rows(true_model.b_x, b_hat)),     # Eq. 4.39
    }
