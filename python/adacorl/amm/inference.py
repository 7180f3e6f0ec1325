"""Exact inference of the latent states of an AMM: pure functions over arrays.

Every function takes the traces (:class:`~adacorl.amm.data.Trajectories`, ``T`` steps in
``I`` traces) and log-parameters, index order outcome last (DESIGN.md):

* ``log_b_x``  ``(K,)``                      ``ln b_x[x]``
* ``log_T_x``  ``(K|1, S|1, A|1, K)``        ``ln T_x[x, s, a, x2]``; size-1 axes broadcast (PS4)
* ``log_pi``   ``(K, S, A)``                 ``ln pi(a | s, x)``

The parameters may be subnormalised (the variational "tilde" parameters
``exp(E[ln theta])`` of Eq. 4.8) and may hold ``-inf`` for impossible events. ``T_s`` is not
an argument: it multiplies every latent path of a trace by the same factor, so the caller
adds ``sum_t ln T_s(s_{t+1} | s_t, a_t)`` to ``log_normalizer`` when it needs the likelihood.

Labels (``data.x >= 0``) clamp their steps (Sec. 4.6.1); change-points ``data.c`` enter as
the observation model ``psi`` of Eq. 4.30 with confidence ``data.p_c``. The loops run in Rust
(``adacorl._core``) over all traces in one call.

Online use (a robot acting has only the past): :func:`forward_filter` is the forward pass
alone, normalised at every step, giving the filtered belief ``p(x_t | s_0..t, a_0..t)``, the
one-step prediction ``p(x_t | s_0..t, a_0..t-1)`` and the per-step predictive
log-probability of the action ``ln p(a_t | s_0..t, a_0..t-1)``; :func:`filter_decode` is
its argmax. It runs in numpy, one vectorised step over all traces per time index (the
sequences here are short and few; the Rust kernels have no filtering entry point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._validate import seed_of
from ..errors import InvalidDataError, InvalidModelError
from .data import Trajectories

__all__ = [
    "ExpectedCounts",
    "Smoothed",
    "forward_backward",
    "viterbi",
    "marginal_decode",
    "ffbs",
    "Filtered",
    "forward_filter",
    "filter_decode",
]


@dataclass(frozen=True)
class ExpectedCounts:
    """Expected sufficient statistics under the posterior over latent paths, summed over traces.

    * ``b_x`` ``(K,)``: ``sum_i q(x_0 = j)`` (Eq. 4.22, with the erratum ``F[0,j] B[0,j] / Z``)
    * ``T_x`` shape of ``log_T_x``: ``sum_t q(x_t = j, x_{t+1} = k)`` at each ``(s_t, a_t)``
      (Eq. 4.16-4.17, change-point factor included as in Sec. 4.6.2); collapsed axes are pooled
    * ``pi`` ``(K, S, A)``: ``sum_t q(x_t = j) 1[s_t = s, a_t = a]`` (Eq. 4.23-4.24)
    """

    b_x: np.ndarray
    T_x: np.ndarray
    pi: np.ndarray


@dataclass(frozen=True)
class Smoothed:
    """Result of :func:`forward_backward`.

    * ``log_normalizer`` ``(I,)``: ``ln Z`` per trace, i.e. ``ln p(a_{0:N}, c | s_{0:N})``
      without ``T_s`` terms (Eq. 4.14); ``-inf`` for a trace that no latent path explains
    * ``gamma`` ``(T, K)`` or None: ``q(x_t = j)``; all zero on an impossible trace
    * ``counts``: :class:`ExpectedCounts`
    """

    log_normalizer: np.ndarray
    gamma: np.ndarray | None
    counts: ExpectedCounts


def _log_table(name: str, value, ndim: int) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``ndim`` axes (what the binding reads);
    its shape and values are checked by Rust (:func:`_check_log_params`)."""
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidModelError(f"{name}: cannot be read as a float array ({exc})") from None
    if arr.ndim != ndim:
        raise InvalidModelError(f"{name}: expected {ndim} dimensions, got shape {arr.shape}")
    return arr


def _check_log_params(log_b_x: np.ndarray, log_T_x: np.ndarray, log_pi: np.ndarray) -> None:
    """The one check of the log tables (shapes agree, entries finite or -inf), in Rust
    (``LogParams::check``, ``crates/core/src/amm/params.rs``): the kernels run it on every
    call, the numpy forward filter through this."""
    _core.amm_check_params(log_b_x, log_T_x, log_pi)


def _kernel_args(data: Trajectories, log_b_x, log_T_x, log_pi, use_labels: bool,
                 use_changepoints: bool, checked_by_rust: bool = True) -> tuple:
    """Convert at the boundary and return the positional arguments of the ``_core`` kernels.

    The ``_core`` kernels check the tables and the trace indices themselves (every entry, on
    every call): ``checked_by_rust=False`` runs the same checks here, for the numpy code that
    reads the arrays without Rust. Checking twice cost a tenth of an E-step (issue 14)."""
    if not isinstance(data, Trajectories):
        raise InvalidDataError(f"data: expected Trajectories, got {type(data).__name__}")
    log_pi = _log_table("log_pi", log_pi, 3)
    log_b_x = _log_table("log_b_x", log_b_x, 1)
    log_T_x = _log_table("log_T_x", log_T_x, 4)
    if not checked_by_rust:
        _check_log_params(log_b_x, log_T_x, log_pi)
        K, S, A = log_pi.shape
        data.check_against(S, A, K if use_labels else None)
    flat = np.ascontiguousarray  # the kernels read raw buffers; views of views may be strided
    x = flat(data.x) if use_labels and data.x is not None else None
    c = flat(data.c) if use_changepoints and data.c is not None else None
    p_c = data.p_c if c is not None else None
    return (flat(data.s), flat(data.a), flat(data.offsets), x, c, p_c, log_b_x, log_T_x, log_pi)


def forward_backward(data: Trajectories, log_b_x, log_T_x, log_pi, *, use_labels: bool = True,
                     use_changepoints: bool = True, return_gamma: bool = True) -> Smoothed:
    """Scaled forward-backward (Eq. 4.9-4.17, 4.31-4.33) over every trace in one call.

    Shapes: ``log_b_x (K,)``, ``log_T_x (K|1, S|1, A|1, K)``, ``log_pi (K, S, A)``.
    Returns :class:`Smoothed` with ``log_normalizer (I,)``, ``gamma (T, K)`` (None unless
    ``return_gamma``) and :class:`ExpectedCounts` (``T_x`` in the shape of ``log_T_x``).
    ``use_labels`` / ``use_changepoints`` switch the clamping by ``data.x`` and the
    change-point factor of ``data.c`` on or off.
    """
    args = _kernel_args(data, log_b_x, log_T_x, log_pi, use_labels, use_changepoints)
    log_z, gamma, u_b, u_t, u_pi = _core.amm_forward_backward(*args, return_gamma=return_gamma)
    return Smoothed(log_z, gamma, ExpectedCounts(u_b, u_t, u_pi))


def viterbi(data: Trajectories, log_b_x, log_T_x, log_pi, *, use_labels: bool = True,
            use_changepoints: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The most probable latent path of each trace (max-product form of Eq. 4.10 / 4.32).

    Returns ``(path (T,), log_prob (I,))``, ``log_prob`` being ``max_x ln p(x, a, c | s)``
    without ``T_s`` terms. A trace no path explains gets ``-1`` throughout and ``-inf``.
    Ties go to the lowest latent index.
    """
    args = _kernel_args(data, log_b_x, log_T_x, log_pi, use_labels, use_changepoints)
    return _core.amm_viterbi(*args)


def marginal_decode(data: Trajectories, log_b_x, log_T_x, log_pi, *, use_labels: bool = True,
                    use_changepoints: bool = True) -> np.ndarray:
    """``argmax_j gamma[t, j]`` at every step, shape ``(T,)`` (``-1`` on impossible traces)."""
    res = forward_backward(data, log_b_x, log_T_x, log_pi, use_labels=use_labels,
                           use_changepoints=use_changepoints, return_gamma=True)
    path = np.argmax(res.gamma, axis=1).astype(np.int64)
    dead = np.repeat(~np.isfinite(res.log_normalizer), data.lengths)
    path[dead] = -1
    return path


def ffbs(data: Trajectories, log_b_x, log_T_x, log_pi, seed, *, use_labels: bool = True,
         use_changepoints: bool = True) -> np.ndarray:
    """One sample of every trace's latent path from its exact posterior, shape ``(T,)``.

    Forward filtering, backward sampling (the latent-state step of the blocked Gibbs sampler,
    Alg. 4.2 line 6). ``seed`` is an int, None or a numpy Generator; the same int gives the same
    sample whatever the thread count. A trace no path explains gets ``-1`` throughout.
    """
    args = _kernel_args(data, log_b_x, log_T_x, log_pi, use_labels, use_changepoints)
    return _core.amm_ffbs(*args, seed_of(seed))


@dataclass(frozen=True)
class Filtered:
    """Result of :func:`forward_filter` (``T`` steps, ``K`` latent states, ``I`` traces).

    * ``log_predictive`` ``(T,)``: ``ln z_t``, the log-probability of step ``t``'s evidence
      given the past: without labels and change-points ``ln p(a_t | s_0..t, a_0..t-1)`` (no
      ``T_s`` term); with them, also the probability of the label ``x_t`` and of the
      change-point ``c_{t-1}``. Summed over a trace it is that trace's ``log_normalizer``.
    * ``predicted`` ``(T, K)``: ``p(x_t | evidence before step t)`` (before ``a_t``, the label
      ``x_t`` and ...); each row sums to 1 (all zero once a trace is impossible)
    * ``filtered`` ``(T, K)``: ``p(x_t | evidence up to step t)``; rows sum to 1 (or are zero)
    * ``log_normalizer`` ``(I,)``: ``ln Z`` per trace, as :func:`forward_backward` gives it
    """

    log_predictive: np.ndarray
    predicted: np.ndarray
    filtered: np.ndarray
    log_normalizer: np.ndarray


def forward_filter(data: Trajectories, log_b_x, log_T_x, log_pi, *, use_labels: bool = True,
                   use_changepoints: bool = True) -> Filtered:
    """The normalised forward pass (Eq. 4.9-4.10, 4.31-4.32) of every trace: :class:`Filtered`.

    Shapes as in :func:`forward_backward`. At step ``t`` the message ``m_t = f_{t-1} T_x(.|.,
    s_{t-1}, a_{t-1}) [* psi(c_{t-1})]`` (``m_0 = b_x``) is weighted by the evidence ``e_t(x) =
    pi(a_t | s_t, x) [* 1(x = label)]``; ``z_t = sum m_t e_t`` and ``f_t = m_t e_t / z_t``. The
    parameters may be subnormalised, so ``z_t`` then also carries their deficit.
    """
    s, a, offsets, x, c, p_c, log_b, log_tx, log_p = _kernel_args(
        data, log_b_x, log_T_x, log_pi, use_labels, use_changepoints, checked_by_rust=False)
    K = log_p.shape[0]
    b, tx, pi = np.exp(log_b), np.exp(log_tx), np.exp(log_p)
    T = s.size
    lengths = np.diff(offsets)
    starts = offsets[:-1]
    log_pred = np.empty(T)
    predicted = np.zeros((T, K))
    filtered = np.zeros((T, K))
    f = None
    order = np.argsort(-lengths, kind="stable")  # traces still running at t: a prefix of order
    n_t = int(lengths.max())
    n_live = lengths.size - np.searchsorted(np.sort(lengths), np.arange(n_t), side="right")
    zero = np.zeros(order.size, dtype=np.int64)
    for t in range(n_t):
        live = order[:n_live[t]]
        idx = starts[live] + t
        if t == 0:
            m = np.broadcast_to(b, (live.size, K)).copy()
        else:
            prev = idx - 1
            f = f[:live.size]
            si = s[prev] if tx.shape[1] > 1 else zero[:live.size]
            ai = a[prev] if tx.shape[2] > 1 else zero[:live.size]
            rows = np.moveaxis(tx[:, si, ai, :], 0, 1)  # (n, Kx, K)
            if rows.shape[1] == 1:
                rows = np.broadcast_to(rows, (live.size, K, K))
            if c is not None:
                cp = c[prev]
                known = cp >= 0
                if np.any(known):
                    same = np.eye(K, dtype=bool)[None]
                    agree = (cp[known, None, None] == 1) == same
                    psi = np.ones((live.size, K, K))
                    psi[known] = np.where(agree, p_c, 1.0 - p_c)
                    rows = rows * psi
            m = np.einsum("nk,nkl->nl", f, rows)
        tot = m.sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            predicted[idx] = np.where(tot > 0, m / np.where(tot > 0, tot, 1.0), 0.0)
        e = pi[:, s[idx], a[idx]].T  # (n, K)
        if x is not None:
            lab = x[idx]
            clamp = (lab[:, None] < 0) | (lab[:, None] == np.arange(K)[None, :])
            e = e * clamp
        joint = m * e
        z = joint.sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            log_pred[idx] = np.log(z)
            f = np.where(z[:, None] > 0, joint / np.where(z > 0, z, 1.0)[:, None], 0.0)
        filtered[idx] = f
    log_z = np.add.reduceat(log_pred, starts)
    return Filtered(log_pred, predicted, filtered, log_z)


def filter_decode(data: Trajectories, log_b_x, log_T_x, log_pi, *, use_labels: bool = True,
                  use_changepoints: bool = True) -> np.ndarray:
    """``argmax_j p(x_t = j | evidence up to t)`` at every step, shape ``(T,)`` (online
    decoding; ``-1`` on the steps of a trace from where it becomes impossible)."""
    res = forward_filter(data, log_b_x, log_T_x, log_pi, use_labels=use_labels,
                         use_changepoints=use_changepoints)
    path = np.argmax(res.filtered, axis=1).astype(np.int64)
    path[res.filtered.sum(axis=1) == 0] = -1
    return path
