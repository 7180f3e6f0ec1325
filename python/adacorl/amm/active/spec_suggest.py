"""Specification suggestions: PS1 / PS3 statements to confirm, from a fitted posterior.

A developer knows rules a learner would profit from ("x = 2 never follows x = 4", "x = 1
lasts at least 5 steps") but may not think of writing them down. :func:`suggest_specs` lists
the candidate statements of two kinds (thesis Sec. 5.3.2; Sec. 4.10 asks for queries about
"high-level specifications" beyond labels):

* PS1 ``i -> {j}`` impossible, for every ordered pair ``i != j``;
* PS3 ``i`` lasts at least ``t`` steps, ``t`` the posterior-mean stay rounded down
  (candidates only where that mean is >= 2 steps).

For each, from the expected transition counts ``u`` of the training traces under ``q(x)``
and ``e = prior + u`` (the natural parameter the global step of ``T_x`` maximises over,
Eq. 4.34; a row's weight ``w_r = sum_k u[r, k]``, as in wKL, Eq. 4.37):

* ``evidence`` -- what the data say about it, in nats: the loss ``D(e) = L(lambda'; e) -
  L(lambda_0; e)`` of confirming it, with ``L(lambda; e) = (e - lambda) . grad ln B(lambda)
  + ln B(lambda)`` summed over the rows of ``T_x`` (the CVI objective of Eq. 4.34),
  ``lambda_0`` the one-step posterior under the learner's specifications and ``lambda'``
  with this statement added (CVI on the same ``e``), minus the same loss under the prior
  alone, ``D(prior)`` (rows the data never visit cancel). Positive: the data agree with the
  statement more than the prior does; very negative: they contradict it. It sums over
  every row the statement binds, so many rows that agree can outweigh a few that do not;
  ``status`` is therefore ``"contradicts"`` when ``evidence < -1`` nat or, for a PS1, when
  the fit expects the forbidden transition at least once in the data
  (``expected_count >= 1``), else ``"supports"``;
* ``change`` -- how much confirming it would change the fit: the weighted KL over the rows
  of ``T_x`` from ``lambda_0`` to ``lambda'``.

Candidates are ranked by ``change`` (largest first): a statement the data already support
changes little; one they contradict changes much, and the developer rejects it or learns
something about the data. Statements already among the learner's specifications, and those
that cannot hold together with them (infeasible), are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.special import digamma, gammaln

from ..._validate import positive_float, positive_int
from ...errors import InfeasibleConstraintsError, InvalidConfigError, InvalidDataError
from ..constraints import DEFAULT_ZERO_EPS, Constraint, ConstraintSet
from ..data import Trajectories
from ..estep import LocalStep
from ..specs import PS1, PS3, resolve_constraints
from ..vi import global_update, kl_dirichlet

__all__ = ["SpecSuggestion", "suggest_specs", "statement"]


@dataclass(frozen=True)
class SpecSuggestion:
    """One candidate: ``spec`` (a :class:`PS1` or :class:`PS3`), ``text``, ``evidence``
    (nats, <= 0), ``status``, ``change`` (>= 0), and what the fit says: ``mean`` (the
    weighted posterior mean of ``theta_ij`` / ``theta_ii``) and ``expected_count`` (expected
    transitions ``i -> j`` / stays in ``i`` in the training traces)."""

    spec: Any
    text: str
    evidence: float
    status: str
    change: float
    mean: float
    expected_count: float

    def to_dict(self) -> dict[str, Any]:
        return {"spec": repr(self.spec), "text": self.text, "evidence": self.evidence,
                "status": self.status, "change": self.change, "mean": self.mean,
                "expected_count": self.expected_count}


def statement(spec, names: Sequence[str] | None = None) -> str:
    """A PS1 / PS3 as a sentence, with latent ``names`` where given."""
    name = (lambda i: names[i]) if names else (lambda i: f"x = {i}")
    if isinstance(spec, PS1):
        return f"{', '.join(name(j) for j in spec.targets)} never follows {name(spec.i)}"
    return f"{name(spec.i)} lasts >= {spec.t:g} steps"


def _existing(constraints) -> list:
    if constraints is None:
        return []
    if isinstance(constraints, (list, tuple)):
        return list(constraints)
    if isinstance(constraints, (ConstraintSet, Constraint)):
        return [constraints]
    raise InvalidConfigError("constraints: suggest_specs adds statements to PS1-PS4 / C1-C4 "
                             f"inputs, not to a {type(constraints).__name__}")


def _known(specs: list) -> set:
    out = set()
    for s in specs:
        if isinstance(s, PS1) and s.s is None and s.a is None:
            out.update(("PS1", s.i, j) for j in s.targets)
        elif isinstance(s, PS3) and s.s is None and s.a is None:
            out.add(("PS3", s.i))
    return out


def suggest_specs(learner, data: Trajectories, *, top: int | None = None,
                  eps: float = DEFAULT_ZERO_EPS, names: Sequence[str] | None = None
                  ) -> list[SpecSuggestion]:
    """Candidate PS1 / PS3 statements for the fitted ``learner`` (an :class:`AMMLearner`
    with ``posterior_``) on its training ``data``, ranked by ``change`` (module doc);
    ``top`` keeps the first ones; ``eps``: the PS1 bound; ``names``: latent names for
    the text."""
    post = getattr(learner, "posterior_", None)
    if not hasattr(learner, "model_") or post is None:
        raise InvalidConfigError(f"learner: {type(learner).__name__} is not fitted (or has no "
                                 "Dirichlet posterior_); call fit(data, T_s) first")
    if not isinstance(data, Trajectories):
        raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got "
                               f"{type(data).__name__}")
    if top is not None:
        top = positive_int("top", top)
    eps = positive_float("eps", eps)
    if eps >= 1:
        raise InvalidConfigError(f"eps: expected a number in (0, 1), got {eps!r}")
    K, S, A = post.n_latent, post.n_states, post.n_actions
    data.check_against(S, A, K)
    if names is not None and len(names) != K:
        raise InvalidConfigError(f"names: expected {K} latent names, got {len(names)}")
    prior = learner.prior_
    lam = post.T_x
    if lam.shape[0] == 1:
        raise InvalidConfigError("learner: T_x does not depend on x (tx_depends_on without "
                                 "'x'), so PS1 / PS3 statements about x have no rows")
    shapes = {n: v.shape for n, v in prior.items()}
    counts = LocalStep(data, shapes)(post.expected_log()).counts
    u = counts["T_x"].reshape(K, -1, K)  # (K, Sx*Ax, K)
    w = u.sum(axis=2)  # expected transitions out of each row
    lamr = lam.reshape(K, -1, K)
    tot = lamr.sum(axis=2)
    existing = _existing(learner.constraints)
    known = _known(existing)
    dep = learner.tx_depends_on_
    base = _one_step(prior, counts, existing, K, S, A, dep)
    e = prior.T_x.reshape(-1, K) + counts["T_x"].reshape(-1, K)
    e0 = prior.T_x.reshape(-1, K)
    zero = {n: np.zeros_like(v) for n, v in counts.items()}
    base_L = _objective(base.T_x.reshape(-1, K), e)
    base0_L = _objective(_one_step(prior, zero, existing, K, S, A, dep).T_x.reshape(-1, K), e0)
    cands = []
    for i in range(K):
        wi = w[i]
        if wi.sum() <= 0:
            continue
        mean_row = (wi[:, None] * lamr[i] / tot[i][:, None]).sum(axis=0) / wi.sum()
        for j in range(K):
            if j != i and ("PS1", i, j) not in known:
                cands.append((PS1(i, (j,), eps=eps), float(mean_row[j]),
                              float(u[i, :, j].sum())))
        stay = float(mean_row[i])
        d = 1.0 / max(1.0 - stay, 1e-12)
        if d >= 2 and ("PS3", i) not in known:
            cands.append((PS3(i, float(np.floor(d))), stay, float(u[i, :, i].sum())))
    wr = w.reshape(-1)
    out = []
    for spec, mean, n in cands:
        try:
            new = _one_step(prior, counts, existing + [spec], K, S, A, dep)
            new0 = _one_step(prior, zero, existing + [spec], K, S, A, dep)
        except InfeasibleConstraintsError:
            continue
        lam_new = new.T_x.reshape(-1, K)
        kl = kl_dirichlet(lam_new, base.T_x.reshape(-1, K))
        change = float((wr * kl).sum() / wr.sum()) if wr.sum() > 0 else 0.0
        ev = (_objective(lam_new, e) - base_L) - (
            _objective(new0.T_x.reshape(-1, K), e0) - base0_L)
        out.append(SpecSuggestion(spec, statement(spec, names), ev,
                                  "contradicts" if ev < -1.0 or (
                                      isinstance(spec, PS1) and n >= 1.0) else "supports",
                                  max(change, 0.0), mean, n))
    out.sort(key=lambda c: (-c.change, c.text))
    return out[:top] if top is not None else out


def _objective(lam: np.ndarray, e: np.ndarray) -> float:
    """``sum_r (e_r - lam_r) . (psi(lam_r) - psi(sum lam_r)) + ln B(lam_r)`` (Eq. 4.34)."""
    grad = digamma(lam) - digamma(lam.sum(axis=1, keepdims=True))
    log_b = gammaln(lam).sum(axis=1) - gammaln(lam.sum(axis=1))
    return float(((e - lam) * grad).sum() + log_b.sum())


def _one_step(prior, counts, specs: list, K: int, S: int, A: int, dep):
    solver, _ = resolve_constraints(specs or None, K, S, A, dep)
    return global_update(prior, counts, solver)
