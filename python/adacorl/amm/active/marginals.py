"""Per-step and pairwise posterior marginals of the latent path: pure functions over arrays.

The acquisitions of :mod:`adacorl.amm.active` score what the fitted posterior ``q(x)`` still
leaves uncertain. ``q(x)`` of a trace is a Markov chain (the local factor of Eq. 4.8, run on
the "tilde" parameters ``exp(E_q[ln theta])``), so two kinds of marginals describe it fully:

* ``gamma (T, K)``: ``q(x_t = j)`` (the Rust forward-backward, Eq. 4.9-4.14);
* ``xi (T, K, K)``: ``q(x_t = j, x_{t+1} = k)``, zero on the last step of each trace.

``xi`` comes from the normalised forward message ``f_t`` (:func:`adacorl.amm.inference.
forward_filter`) and ``gamma_{t+1}``: with ``R_t(j, k) = T_x(k | j, s_t, a_t) psi(c_t | j, k)``
(Eq. 4.30) and ``m_{t+1}(k) = sum_j f_t(j) R_t(j, k)``,
``xi_t(j, k) = f_t(j) R_t(j, k) gamma_{t+1}(k) / m_{t+1}(k)`` (the backward message cancels
out of the ratio, so no second pass is needed).

From them the exact entropy of the latent path over any run of steps ``[a, b)`` of one trace
is ``H(x_a) + sum_{t=a}^{b-2} H(x_{t+1} | x_t)`` (chain rule for a Markov chain):
:func:`step_entropies` returns both terms per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data import Trajectories
from ..inference import forward_backward, forward_filter

__all__ = ["Marginals", "posterior_marginals", "step_entropies", "transition_rows"]


@dataclass(frozen=True)
class Marginals:
    """``gamma (T, K)``, ``xi (T, K, K)`` (``xi[t]`` pairs step ``t`` with ``t + 1`` of the
    same trace; zero on each trace's last step) and ``log_normalizer (I,)``."""

    gamma: np.ndarray
    xi: np.ndarray
    log_normalizer: np.ndarray


def transition_rows(data: Trajectories, log_T_x: np.ndarray) -> np.ndarray:
    """``R_t(j, k)`` of every step, shape ``(T, K, K)``: the ``T_x`` row at ``(s_t, a_t)``
    (size-1 axes broadcast, PS4) times the change-point factor ``psi(c_t | j, k)``
    (Eq. 4.30) where ``c_t`` is known. Rows of a trace's last step are unused."""
    tx = np.exp(np.asarray(log_T_x, dtype=np.float64))
    K = tx.shape[3]
    si = data.s if tx.shape[1] > 1 else np.zeros_like(data.s)
    ai = data.a if tx.shape[2] > 1 else np.zeros_like(data.a)
    rows = np.moveaxis(tx[:, si, ai, :], 0, 1)  # (T, Kx, K)
    rows = np.broadcast_to(rows, (data.n_steps, K, K)).copy()
    if data.c is not None and data.p_c is not None:
        known = data.c >= 0
        if np.any(known):
            same = np.eye(K, dtype=bool)[None]
            agree = (data.c[known, None, None] == 1) == same
            rows[known] *= np.where(agree, data.p_c, 1.0 - data.p_c)
    return rows


def posterior_marginals(data: Trajectories, log_b_x, log_T_x, log_pi) -> Marginals:
    """:class:`Marginals` of ``data`` (labels clamp, change-points weight) under the log
    parameters ``log_b_x (K,)``, ``log_T_x (K|1, S|1, A|1, K)``, ``log_pi (K, S, A)``."""
    smooth = forward_backward(data, log_b_x, log_T_x, log_pi, use_labels=True,
                              use_changepoints=True, return_gamma=True)
    filt = forward_filter(data, log_b_x, log_T_x, log_pi, use_labels=True,
                          use_changepoints=True)
    gamma = np.asarray(smooth.gamma, dtype=np.float64)
    T, K = gamma.shape
    xi = np.zeros((T, K, K))
    last = np.zeros(T, dtype=bool)
    last[data.offsets[1:] - 1] = True
    t = np.flatnonzero(~last)
    if t.size:
        joint = filt.filtered[t, :, None] * transition_rows(data, log_T_x)[t]  # (n, K, K)
        m = joint.sum(axis=1)  # (n, K)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(m > 0, gamma[t + 1] / np.where(m > 0, m, 1.0), 0.0)
        xi[t] = joint * ratio[:, None, :]
    return Marginals(gamma, xi, np.asarray(smooth.log_normalizer, dtype=np.float64))


def _xlogx(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0)


def step_entropies(marg: Marginals) -> tuple[np.ndarray, np.ndarray]:
    """``(h_marginal (T,), h_next (T,))`` in nats: ``H(x_t)`` under ``gamma`` and
    ``H(x_{t+1} | x_t)`` under ``xi`` (0 on each trace's last step)."""
    h_marg = -_xlogx(marg.gamma).sum(axis=1)
    h_joint = -_xlogx(marg.xi).sum(axis=(1, 2))
    h_next = h_joint - h_marg * (marg.xi.sum(axis=(1, 2)) > 0)
    return h_marg, np.maximum(h_next, 0.0)
