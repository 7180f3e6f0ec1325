"""Simulated humans (Rust objects; each episode starts a fresh copy).

* :func:`AmmHuman` -- acts exactly as an Agent Markov Model says (Markovian).
* :func:`IntentHuman` -- the ground truth of thesis Sec. 5.6.3: intent-driven,
  bounded-rational motion ``pi(a | s, x)``; at its intent's landmark it works for a
  duration drawn uniformly from the intent's interval ``[lo, hi]`` (steps at the landmark,
  whatever the action), then the next intent follows ``next[x, x']``. Its time at a landmark
  is bounded, so it is not Markovian.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .._validate import positive_int, probability_table, real_number
from ..amm.model import AgentMarkovModel
from ..errors import InvalidModelError

__all__ = ["SimHuman", "AmmHuman", "IntentHuman"]

SimHuman = _core.SimHuman


def _probability(name: str, value) -> float:
    v = real_number(name, value)
    if not 0.0 <= v <= 1.0:
        raise InvalidModelError(f"{name}: must lie in [0, 1], got {value!r}")
    return v


def _talk(talk):
    if talk is None:
        return None
    try:
        p_r, p_t, p_a = talk
    except (TypeError, ValueError):
        raise InvalidModelError(f"talk: expected (p_r, p_t, p_a), got {talk!r}") from None
    return tuple(_probability(f"talk.{name}", v)
                 for name, v in (("p_r", p_r), ("p_t", p_t), ("p_a", p_a)))


def AmmHuman(model: AgentMarkovModel, *, talk=None) -> SimHuman:
    """A simulated human that follows ``model`` (``x_0 ~ b_x``, ``a ~ pi``, ``x' ~ T_x``).
    ``talk = (p_r, p_t, p_a)`` makes it answer and tell its intent (thesis Sec. 6.8)."""
    if not isinstance(model, AgentMarkovModel):
        raise InvalidModelError(f"model: expected an AgentMarkovModel, got {type(model).__name__}")
    return _core.amm_human(np.ascontiguousarray(model.b_x),
                           np.ascontiguousarray(model.T_x_full(), dtype=np.float64),
                           np.ascontiguousarray(model.pi), _talk(talk))


def IntentHuman(*, pi, b_x, landmark, duration, next, counts=None, effects=None,
                talk=None) -> SimHuman:
    """The non-Markovian ground truth (module docs).

    Parameters
    ----------
    pi : array (K, S, A)
        ``pi[x, s, a]``, the policy of each intent.
    b_x : array (K,)
        The first intent's distribution.
    landmark : int array (K,)
        The observable state where each intent's activity happens.
    duration : int array (K, 2)
        ``[lo, hi]`` steps of each activity, ``1 <= lo <= hi``.
    next : array (K, K)
        ``next[x, x']``: the intent after ``x`` is finished.
    counts : bool array (K,), optional
        Intents whose completion counts as a finished job (traces can stop after some).
    effects : list, optional
        Communication (thesis Sec. 6.7.2): one entry per context ``c`` of the robot's latest
        message, the human then observing ``s_A = s * C + c``: ``None`` (no effect),
        ``("redirect", target, when, p)`` (finishing where ``when[s]`` holds, go to
        ``target`` with probability ``p``) or ``("avoid", avoid, p)`` (with probability ``p``
        pick the next intent outside the ``avoid`` mask).
    talk : (p_r, p_t, p_a), optional
        Answer questions / tell unasked / truthfully (Sec. 6.8).
    """
    pi = probability_table("pi", pi, (None, None, None))
    K = pi.shape[0]
    b_x = probability_table("b_x", b_x, (K,))
    nxt = probability_table("next", next, (K, K))
    lm = np.asarray(landmark)
    u32 = np.iinfo(np.uint32).max
    if lm.shape != (K,) or not np.issubdtype(lm.dtype, np.integer) or (lm < 0).any() or \
            (lm > u32).any():
        raise InvalidModelError(f"landmark: expected {K} state indices >= 0, got {landmark!r}")
    dur = np.asarray(duration)
    if dur.shape != (K, 2) or not np.issubdtype(dur.dtype, np.integer) or (dur < 1).any() or \
            (dur > u32).any() or (dur[:, 1] < dur[:, 0]).any():
        raise InvalidModelError(f"duration: expected ({K}, 2) integers with 1 <= lo <= hi, "
                                f"got {np.asarray(duration).tolist()!r}")
    c = np.zeros(K, dtype=bool) if counts is None else np.asarray(counts, dtype=bool)
    if c.shape != (K,):
        raise InvalidModelError(f"counts: expected shape ({K},), got {c.shape}")
    eff = None
    if effects is not None:
        eff = []
        S = pi.shape[1]
        for i, e in enumerate(effects):
            if e is None:
                eff.append(("none", 0, [], [], 0.0))
            elif e[0] == "redirect" and len(e) == 4:
                when = np.asarray(e[2], dtype=bool)
                if when.shape != (S,):
                    raise InvalidModelError(f"effects[{i}]: 'when' needs shape ({S},)")
                target = positive_int(f"effects[{i}].target", e[1], minimum=0,
                                      error=InvalidModelError)
                if target >= K:
                    raise InvalidModelError(f"effects[{i}].target: intent {target} is outside "
                                            f"0..{K}")
                eff.append(("redirect", target, when.tolist(), [],
                            _probability(f"effects[{i}].p", e[3])))
            elif e[0] == "avoid" and len(e) == 3:
                avoid = np.asarray(e[1], dtype=bool)
                if avoid.shape != (K,):
                    raise InvalidModelError(f"effects[{i}]: 'avoid' needs shape ({K},)")
                eff.append(("avoid", 0, [], avoid.tolist(), _probability(f"effects[{i}].p", e[2])))
            else:
                raise InvalidModelError(f"effects[{i}]: expected None, ('redirect', target, "
                                        f"when, p) or ('avoid', avoid, p), got {e!r}")
    return _core.intent_human(np.ascontiguousarray(pi), np.ascontiguousarray(b_x),
                              np.ascontiguousarray(lm, dtype=np.uint32),
                              np.ascontiguousarray(dur, dtype=np.uint32),
                              np.ascontiguousarray(nxt), np.ascontiguousarray(c), eff,
                              _talk(talk))
