"""Table 4.4's hybrid column: high-level inputs for the sandwich task (thesis Sec. 4.9.3).

"For hybrid learning, around twenty high-level inputs describing the task structure and
minimum duration of each activity are used to specify the partial knowledge of the
transition function T_x via the constraints C3 and C4." What a developer who knows the
recipe can say, as partial specifications (:mod:`adacorl.amm.specs`):

* task order (PS1 -> C3), one input per move the recipe never makes: after fetching comes a
  cooking station, after ketchup the red napkin, after mustard the yellow one, after wrapping
  the pantry; so e.g. ``fetch -> wrap_red`` is near-impossible, ``T_x(wrap_red | fetch) <=
  eps``. With the default recipe that is 2 + 3 + 3 + 3 + 3 = 14 inputs;
* minimum activity durations (PS3 -> C4), one per intent: the activity lasts at least the
  lower end ``lo`` of its duration interval, ``T_x(x | x) >= 1 - 1/lo``.

Together 19 inputs. Both hold for the hand-crafted AMM in every known state (off the
station it keeps its intent with probability 1; at the station it stays with probability
``1 - 2 / (lo + hi) >= 1 - 1/lo``), so they are true knowledge, not hints. They apply to the
rows ``T_x(. | x, s)`` of every ``s``, whatever ``tx_depends_on`` the learner uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..amm.specs import PS1, PS3
from ..errors import InvalidConfigError

__all__ = ["sandwich_high_level_inputs", "hybrid_semi_supervised", "DEFAULT_EPS"]

DEFAULT_EPS = 1e-3
"""Upper bound standing for "impossible" (a Dirichlet mean cannot be exactly 0)."""


def sandwich_high_level_inputs(domain: Any, *, eps: float = DEFAULT_EPS) -> list[PS1 | PS3]:
    """The ~20 high-level inputs of the hybrid column for ``domain`` (a
    :class:`adacorl.domains.sandwich.SandwichTask`): one :class:`PS1` per move absent from
    the recipe, then one :class:`PS3` per intent. Pass the list as
    ``AMMLearner(constraints=...)``; :func:`adacorl.amm.specs.explain` shows the C3/C4 they
    become."""
    for attr in ("next_intent", "durations", "n_latent"):
        if not hasattr(domain, attr):
            raise InvalidConfigError(
                f"domain: expected a SandwichTask (missing {attr!r}), got {type(domain).__name__}"
            )
    recipe = np.asarray(domain.next_intent())
    K = int(domain.n_latent)
    inputs: list[PS1 | PS3] = []
    for x in range(K):
        for j in range(K):
            if j != x and recipe[x, j] == 0.0:
                inputs.append(PS1(x, (j,), eps=eps))
    for x, (lo, _hi) in enumerate(domain.durations):
        inputs.append(PS3(x, lo))
    return inputs


def hybrid_semi_supervised(trial: Any):
    """Build function of Table 4.4's "Hybrid Semi-Sup." column: the semi-supervised data
    (labels on the trial's ``n_labelled`` traces) plus :func:`sandwich_high_level_inputs`.

    ``trial`` is an :class:`adacorl.experiments.table_4_4.Trial`; returns
    ``(unfitted learner, training data)`` as its ``Column.build`` expects."""
    specs = sandwich_high_level_inputs(trial.task)
    return trial.learner(constraints=specs), trial.train.keep_labels(trial.labelled_traces())
