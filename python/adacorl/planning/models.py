"""POMDP models held by Rust: reference problems and a tabular model built from arrays.

Every model exposes a determinised generative step ``step(state, action, u) -> (next, obs,
reward, terminal)`` (``u`` uniform in ``[0, 1)``), ``num_actions``, ``discount`` and, where it
has them, ``num_states`` (explicit part, for value iteration) and ``num_hidden``
(mixed observability: observed part + hidden factor, for the exact belief).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .. import _core
from .._validate import probability_table
from ..errors import InvalidModelError

Pomdp = _core.Pomdp

__all__ = ["Pomdp", "tiger", "rock_sample", "tag", "tabular_pomdp"]


def tiger(accuracy: float = 0.85, discount: float = 0.95) -> Pomdp:
    """Tiger: listen (-1, correct with ``accuracy``), open a door (+10 / -100, ends).

    States 0 tiger-left, 1 tiger-right, 2 done; actions 0 listen, 1 open-left,
    2 open-right; observations 0 hear-left, 1 hear-right, 2 none.
    """
    return _core.tiger(float(accuracy), float(discount))


def rock_sample(n: int = 7, k: int = 8) -> Pomdp:
    """RockSample(n, k) of Smith & Simmons (2004), sensor half-efficiency distance 20.

    (7, 8) and (11, 11) use the published layouts; other sizes a fixed seeded layout.
    Actions 0 north, 1 east, 2 south, 3 west, 4 sample, 5 + i check rock i.
    """
    return _core.rock_sample(int(n), int(k))


def tag() -> Pomdp:
    """Tag of Pineau, Gordon & Thrun (2003): 29 cells, tag +10 / -10, move -1, discount 0.95."""
    return _core.tag()


def tabular_pomdp(T, O, R, b0, discount: float, *, terminal=None,
                  num_hidden: int | None = None) -> Pomdp:
    """An explicit POMDP from arrays (index order: conditioning first, outcome last).

    Parameters
    ----------
    T : array (S, A, S), or a scipy.sparse matrix (S * A, S)
        ``T[s, a, s2] = Pr(s2 | s, a)``; sparse: row ``s * A + a``.
    O : array (A, S, O), or a scipy.sparse matrix (A * S, O)
        ``O[a, s2, o] = Pr(o | s2, a)``; sparse: row ``a * S + s2``.
    R : array (S, A)
        Expected immediate reward.
    b0 : array (S,)
        Initial belief.
    discount : float in (0, 1]
    terminal : bool array (S,), optional
        Absorbing zero-reward states; an episode ends on entering one.
    num_hidden : int, optional
        Mixed observability: state ``s`` is ``(s // num_hidden observed, s % num_hidden
        hidden)``; the observation must determine the observed part.
    """
    if sp.issparse(T) or sp.issparse(O):
        return _sparse_tabular(T, O, R, b0, discount, terminal, num_hidden)
    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 3 or T.shape[0] != T.shape[2]:
        raise InvalidModelError(f"T: expected shape (S, A, S), got {T.shape}")
    S, A = T.shape[0], T.shape[1]
    if A == 0:
        raise InvalidModelError("num_actions: the action set is empty (T has shape "
                                f"{T.shape})")
    T = probability_table("T", T, (S, A, S))
    O = probability_table("O", O, (A, S, None))
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (S, A) or not np.all(np.isfinite(R)):
        raise InvalidModelError(f"R: expected finite values of shape ({S}, {A}), got {R.shape}")
    b0, term = _b0_terminal(b0, terminal, S)
    if not (0.0 < float(discount) <= 1.0):
        raise InvalidModelError(f"discount: must lie in (0, 1], got {discount!r}")
    return _core.tabular_pomdp(
        np.ascontiguousarray(T), np.ascontiguousarray(O), np.ascontiguousarray(R),
        np.ascontiguousarray(b0), float(discount), term,
        None if num_hidden is None else int(num_hidden),
    )


def _b0_terminal(b0, terminal, S: int):
    """The checked initial belief (S,) and terminal mask (S,) or None."""
    b0 = probability_table("b0", b0, (S,))
    if terminal is None:
        return b0, None
    term = np.asarray(terminal, dtype=bool)
    if term.shape != (S,):
        raise InvalidModelError(f"terminal: expected shape ({S},), got {term.shape}")
    return b0, term


def _csr(name: str, x, rows: int, cols: int):
    """``x`` (sparse or dense 2-D) as CSR triplets with sorted, summed duplicates."""
    m = sp.csr_array(x, dtype=np.float64)
    if m.shape != (rows, cols):
        raise InvalidModelError(f"{name}: expected sparse shape ({rows}, {cols}), got {m.shape}")
    m.sum_duplicates()  # also sorts the column indices of every row
    return (m.indptr.astype(np.int64), m.indices.astype(np.int64),
            np.ascontiguousarray(m.data, dtype=np.float64))


def _sparse_tabular(T, O, R, b0, discount, terminal, num_hidden) -> Pomdp:
    """T as (S * A, S) and O as (A * S, O), sparse; sizes from R (S, A) and O's columns."""
    R = np.asarray(R, dtype=np.float64)
    if R.ndim != 2 or R.size == 0:
        raise InvalidModelError(f"R: expected shape (S, A), got {R.shape}")
    S, A = R.shape
    if not np.all(np.isfinite(R)):
        raise InvalidModelError("R: entries must be finite")
    if not sp.issparse(T):
        T = np.asarray(T, dtype=np.float64)
        if T.shape != (S, A, S):
            raise InvalidModelError(f"T: expected shape ({S}, {A}, {S}), got {T.shape}")
        T = T.reshape(S * A, S)
    if not sp.issparse(O):
        O = np.asarray(O, dtype=np.float64)
        if O.ndim != 3 or O.shape[:2] != (A, S):
            raise InvalidModelError(f"O: expected shape ({A}, {S}, O), got {O.shape}")
        O = O.reshape(A * S, O.shape[2])
    num_obs = O.shape[1]
    b0, term = _b0_terminal(b0, terminal, S)
    return _core.tabular_pomdp_sparse(
        (S, A, num_obs), _csr("T", T, S * A, S), _csr("O", O, A * S, num_obs),
        np.ascontiguousarray(R), b0, float(discount), term,
        None if num_hidden is None else int(num_hidden))
