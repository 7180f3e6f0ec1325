"""The ``Domain`` protocol: what every AMM learning domain provides, so a new domain is one file.

A domain is a simulated agent with a hand-crafted AMM: its sizes, its known-state dynamics,
the true model and a generator of labelled traces. The experiments (Tables 4.2-4.4) and the
learners need nothing else. Implemented by :class:`~adacorl.domains.line_world.LineWorld`,
:class:`~adacorl.domains.highway.Highway` and
:class:`~adacorl.domains.sandwich.SandwichTask`; checked by ``tests/test_domains_protocol.py``.

The kitchen tasks (:mod:`~adacorl.domains.kitchen`, :mod:`~adacorl.domains.handover`) are
robot tasks (a factored MMDP plus a simulated human), not AMM domains: their human is a
:class:`~adacorl.domains.sandwich.SandwichTask`, which is one.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..amm.data import Trajectories
from ..amm.model import AgentMarkovModel

__all__ = ["Domain"]


@runtime_checkable
class Domain(Protocol):
    """An AMM learning domain (module doc).

    ``n_states``, ``n_actions``, ``n_latent``: ``S``, ``A``, ``K`` (ints). ``T_s``: the
    known-state dynamics ``T_s[s, a, s2]``, shape ``(S, A, S)``. ``true_model()``: the
    hand-crafted :class:`AgentMarkovModel` (``T_s`` as above). ``generate(n_traces,
    length=None, seed=None)``: ``n_traces`` traces with their true latent states ``x``;
    ``length`` is the number of steps of every trace (``None``: the domain's default);
    domains whose episodes end naturally (the sandwich task ends with the last sandwich)
    ignore it and say so; ``seed`` is None, an int >= 0 or a numpy Generator, and the same
    seed gives the same traces.
    """

    @property
    def n_states(self) -> int: ...

    @property
    def n_actions(self) -> int: ...

    @property
    def n_latent(self) -> int: ...

    @property
    def T_s(self) -> np.ndarray: ...

    def true_model(self) -> AgentMarkovModel: ...

    def generate(self, n_traces: int, length: int | None = None,
                 seed: Any = None) -> Trajectories: ...
