"""Beliefs the planner searches from (Rust objects).

``ParticleBelief(model, num_particles=N, seed=0)``
    Equally weighted particles; ``update(action, obs)`` steps every particle, weights it by
    ``Pr(obs | next, action)`` and resamples. It never empties: when no particle is
    consistent with ``obs`` it repairs the propagated particles with the model's proposal
    (e.g. Tag puts the opponent where it was seen) and otherwise keeps them unweighted;
    ``update`` returns which: ``"none"``, ``"proposal"`` or ``"unweighted"``.
``ExactBelief(model, seed=0)`` or ``ExactBelief(model, observed=o, probs=p)``
    Mixed observability (thesis Sec. 5.4): the observed part of the state and an exact
    distribution ``probs`` of shape ``(num_hidden,)`` over the hidden factor, updated by
    Bayes' rule over the explicit transitions.

Checks (each an :class:`~adacorl.errors.InvalidDataError` or ``InvalidConfigError`` naming
the argument):

* ``num_particles`` lies in ``1..=2**24``; explicit ``particles`` are states of ``model``;
  ``observed`` (with every hidden value ``probs`` gives mass) makes a state of ``model``.
* ``update(action, obs)`` takes ints only (not bools or floats), an action of the model and
  an observation in ``0..model.num_observations``. An observation out of range is an error;
  one in range that no particle explains is the fallback above, reported by the return
  value (e.g. RockSample's "good" after a move: ``"unweighted"``). The exact belief has no
  fallback: an observation of probability 0 is an error.
* A belief remembers the model it was built for (its fingerprint: name, sizes, discount and,
  for tabular and robot models, their tables): a planner of another model refuses it,
  while two models built alike (``tiger()`` twice) are the same model.
"""

from .. import _core

ParticleBelief = _core.ParticleBelief
ExactBelief = _core.ExactBelief

__all__ = ["ParticleBelief", "ExactBelief"]
