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
from .._validate import positive_int, probability_table, real_number
from ..errors import InvalidModelError

Pomdp = _core.Pomdp

__all__ = ["Pomdp", "tiger", "rock_sample", "tag", "laser_tag", "LASER_TAG_MAP", "tabular_pomdp"]

# The map of laser_tag() (row y = 0 first, "#" an obstacle): the reference C++ DESPOT's
# random 7 x 11 map with 8 obstacles drawn with root seed 0.
LASER_TAG_MAP: tuple[str, ...] = tuple(_core.LASER_TAG_MAP)


def tiger(accuracy: float = 0.85, discount: float = 0.95) -> Pomdp:
    """Tiger: listen (-1, correct with ``accuracy``), open a door (+10 / -100, ends).

    States 0 tiger-left, 1 tiger-right, 2 done; actions 0 listen, 1 open-left,
    2 open-right; observations 0 hear-left, 1 hear-right, 2 none.
    """
    return _core.tiger(real_number("accuracy", accuracy), real_number("discount", discount))


def rock_sample(n: int = 7, k: int = 8) -> Pomdp:
    """RockSample(n, k) of Smith & Simmons (2004), sensor half-efficiency distance 20.

    (7, 8) and (11, 11) use the published layouts; other sizes a fixed seeded layout.
    Actions 0 north, 1 east, 2 south, 3 west, 4 sample, 5 + i check rock i;
    observations 0 none, 1 good, 2 bad. ``n`` in 2..=32 and ``k`` in 1..=16 must be ints
    (a float such as 2.5 is refused, not truncated).
    """
    return _core.rock_sample(positive_int("n", n, minimum=0, error=InvalidModelError),
                             positive_int("k", k, minimum=0, error=InvalidModelError))


def tag() -> Pomdp:
    """Tag of Pineau, Gordon & Thrun (2003): 29 cells, tag +10 / -10, move -1, discount 0.95."""
    return _core.tag()


def laser_tag(map=None, discount: float = 0.95) -> Pomdp:
    """LaserTag (Somani et al. 2013; Ye et al. 2017's third benchmark), as the reference C++
    DESPOT's example model: Tag on a 7 x 11 grid with 8 obstacles (``LASER_TAG_MAP``), the
    robot's own cell unknown, 8 laser beams read with folded Gaussian noise (sigma 2.5).

    States ``robot * N + opponent`` (N = 69 cells) and ``N * N`` (tagged, terminal);
    actions 0 north, 1 east, 2 south, 3 west, 4 tag; an observation packs the 8 readings
    (N, E, S, W, NE, SE, SW, NW) 7 bits each, 101 in every beam on the opponent's cell.
    ``map``: rows ``y = 0`` first, ``#`` an obstacle, rows of equal length.
    """
    if map is not None:
        if isinstance(map, str) or not all(isinstance(r, str) for r in map):
            raise InvalidModelError(f"map: expected a list of row strings, got {map!r}")
        map = list(map)
    return _core.laser_tag(map, real_number("discount", discount))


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
    T = _float_array("T", T)
    if T.ndim != 3 or T.shape[0] != T.shape[2]:
        raise InvalidModelError(f"T: expected shape (S, A, S), got {T.shape}")
    S, A = T.shape[0], T.shape[1]
    if A == 0:
        raise InvalidModelError("num_actions: the action set is empty (T has shape "
                                f"{T.shape})")
    T = probability_table("T", T, (S, A, S))
    O = probability_table("O", O, (A, S, None))
    R = _reward_table(R)
    if R.shape != (S, A) or not np.all(np.isfinite(R)):
        raise InvalidModelError(f"R: expected finite values of shape ({S}, {A}), got {R.shape}")
    b0, term = _b0_terminal(b0, terminal, S)
    gamma = _discount(discount)
    return _core.tabular_pomdp(
        np.ascontiguousarray(T), np.ascontiguousarray(O), np.ascontiguousarray(R),
        np.ascontiguousarray(b0), gamma, term, _num_hidden(num_hidden),
    )


def _float_array(name: str, x) -> np.ndarray:
    if np.iscomplexobj(x):
        raise InvalidModelError(f"{name}: expected real numbers, got complex values")
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidModelError(f"{name}: cannot be read as a float array ({exc})") from None


def _reward_table(R) -> np.ndarray:
    """``R`` as a float64 array; anything that is not real numbers is refused."""
    arr = np.asarray(R)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.integer) or
                                   np.issubdtype(arr.dtype, np.floating)):
        raise InvalidModelError(f"R: expected real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def _discount(discount) -> float:
    gamma = real_number("discount", discount)
    if not (0.0 < gamma <= 1.0):
        raise InvalidModelError(f"discount: must lie in (0, 1], got {discount!r}")
    return gamma


def _num_hidden(num_hidden) -> int | None:
    """``num_hidden`` as an int >= 1 (Rust checks that it divides the state count)."""
    if num_hidden is None:
        return None
    return positive_int("num_hidden", num_hidden, error=InvalidModelError)


def _b0_terminal(b0, terminal, S: int):
    """The checked initial belief (S,) and terminal mask (S,) or None."""
    b0 = probability_table("b0", b0, (S,))
    if terminal is None:
        return b0, None
    term = np.asarray(terminal)
    if term.shape != (S,):
        raise InvalidModelError(f"terminal: expected shape ({S},), got {term.shape}")
    if term.dtype != bool:
        flags = np.issubdtype(term.dtype, np.integer) and np.isin(term, (0, 1)).all()
        if not flags:
            raise InvalidModelError(f"terminal: expected booleans (or 0/1), got dtype "
                                    f"{term.dtype}")
    return b0, term.astype(bool)


def _csr(name: str, x, rows: int, cols: int):
    """``x`` (sparse or dense 2-D) as CSR triplets with sorted, summed duplicates."""
    if getattr(x, "dtype", None) is not None and np.dtype(x.dtype).kind in "cOUS":
        raise InvalidModelError(f"{name}: expected real probabilities, got dtype {x.dtype}")
    try:
        m = sp.csr_array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidModelError(f"{name}: cannot be read as a sparse matrix ({exc})") from None
    if m.shape != (rows, cols):
        raise InvalidModelError(f"{name}: expected sparse shape ({rows}, {cols}), got {m.shape}")
    m.sum_duplicates()  # also sorts the column indices of every row
    return (m.indptr.astype(np.int64), m.indices.astype(np.int64),
            np.ascontiguousarray(m.data, dtype=np.float64))


def _sparse_tabular(T, O, R, b0, discount, terminal, num_hidden) -> Pomdp:
    """T as (S * A, S) and O as (A * S, O), sparse; sizes from R (S, A) and O's columns."""
    R = _reward_table(R)
    if R.ndim != 2 or R.size == 0:
        raise InvalidModelError(f"R: expected shape (S, A), got {R.shape}")
    S, A = R.shape
    if not np.all(np.isfinite(R)):
        raise InvalidModelError("R: entries must be finite")
    if not sp.issparse(T):
        T = _float_array("T", T)
        if T.shape != (S, A, S):
            raise InvalidModelError(f"T: expected shape ({S}, {A}, {S}), got {T.shape}")
        T = T.reshape(S * A, S)
    if not sp.issparse(O):
        O = _float_array("O", O)
        if O.ndim != 3 or O.shape[:2] != (A, S):
            raise InvalidModelError(f"O: expected shape ({A}, {S}, O), got {O.shape}")
        O = O.reshape(A * S, O.shape[2])
    num_obs = O.shape[1]
    b0, term = _b0_terminal(b0, terminal, S)
    gamma = _discount(discount)
    return _core.tabular_pomdp_sparse(
        (S, A, num_obs), _csr("T", T, S * A, S), _csr("O", O, A * S, num_obs),
        np.ascontiguousarray(R), b0, gamma, term, _num_hidden(num_hidden))
