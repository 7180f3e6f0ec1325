"""The AMM's priors: the Bayesian AMM's Dirichlet prior and the iAMM's HDP prior (Sec. 4.3).

The infinite AMM uses the HDP prior under the direct-assignment truncation.

Prior (Eq. 4.3-4.5): ``beta ~ GEM(gamma)``; every row of ``T_x`` and ``b_x`` ~ ``DP(alpha beta)``;
policy rows ``pi(.|s, x) ~ Dir(rho)``. The direct-assignment truncation at ``K`` (Johnson &
Willsky, ICML 2014; thesis Sec. 4.3.2) sets ``q(x) = 0`` for ``x > K`` and writes
``beta = (beta_1..beta_K, beta_rest)``, so each ``T_x``/``b_x`` row factor is
``Dir(lambda_1..lambda_K, lambda_rest)`` with prior ``Dir(alpha (beta_1:K, beta_rest))``.

The ``rest`` component never receives counts (no step is ever in a state beyond ``K``), so its
posterior parameter is ``alpha * beta_rest`` for every row; we keep it as one scalar
(:attr:`HDPPrior.rest`) beside a :class:`DirichletPosterior` over the first ``K`` outcomes.
It lowers ``E[ln theta_k] = psi(lambda_k) - psi(sum_k lambda_k + lambda_rest)`` (the tilde
parameters of Eq. 4.8 are subnormalised by it) and enters the KL terms of the ELBO.
The point model ``model_`` conditions on ``x <= K``: rows ``lambda_k / sum_{k<=K} lambda_k``.

``beta*`` (Sec. 4.3.2, following Johnson & Willsky) is a point estimate maximising the ELBO's
``beta`` terms subject to ``beta >= 0`` and ``sum beta = 1`` (:func:`update_beta`: damped
projected Newton, refined by scipy SLSQP when it misses the KKT conditions):

    J(beta) = ln p(v(beta); gamma) + sum_rows E_q[ln Dir(theta_row | alpha beta + kappa e_row)]

The point estimate is taken in the stick-breaking coordinates ``v`` (``v_k = beta_k /
r_{k-1}``, ``r_k = 1 - sum_{i<=k} beta_i``, ``v_k ~ Beta(1, gamma)``), as Liang et al. (EMNLP
2007) and bnpy do:

    ln p(v; gamma) = K ln gamma + (gamma - 1) ln beta_rest.

Why not the density of ``beta`` itself: GEM's density on the simplex carries the Jacobian
``1 / prod_k r_{k-1}``, i.e. the extra term ``-sum_{k=1}^{K-1} ln r_k``, which is unbounded as
the tail of the stick empties, so its "maximum" does not exist: every emptied state earns
about 23 nats at a 1e-10 floor, and the iAMM drifted to one state whatever the data (a
MAP estimate depends on the coordinates; in ``v`` the prior is bounded for ``gamma >= 1``,
flat for ``gamma = 1``). ``ln p(v(beta*))`` is what enters the iAMM's ELBO.

``kappa`` (default 0) is the sticky prior of Fox et al. (2011; the thesis's ref. [38]): the
``T_x`` row of latent state ``x`` gets ``alpha beta + kappa e_x`` (extra mass on staying in
``x``), the "different hyper-parameters for different rows of the transition matrix" of
Sec. 4.4.1. It lets a model whose ``T_x`` rows are indexed by ``(x, s, a)`` -- most of them
seen once or never in a small data set -- prefer persistent latent states a priori, where
``beta`` alone (shared by every row) cannot say "stay". ``b_x`` is never sticky.

The closed-form ``lambda`` step (Eq. 4.20) maximises the ELBO exactly in its block and the
``beta`` step never lowers it (a candidate that does not improve ``J`` is rejected), so the
iAMM's ELBO never decreases either. Each global step first moves ``beta`` (given the current
factors), then sets ``lambda = alpha beta + counts`` and ``lambda_rest = alpha beta_rest``.

CVI constraints (Sec. 4.7) act on the rows' first ``K`` outcomes: the row solver sees
``prior = alpha beta_1:K`` and the counts, as for the Bayesian AMM (the mean model
conditions on ``x <= K`` anyway).

:class:`ParametricPrior` (the Bayesian AMM's fixed Dirichlet prior, Sec. 4.4.1) and
:class:`HDPPrior` expose the same operations (``expected_log``, ``elbo``, ``update``,
``fitted``) so that one VI loop (:mod:`adacorl.amm.learners`) runs both; :func:`make_family`
picks one. The iAMM's merge moves live with the learners (:mod:`adacorl.amm.learners.merge`).
"""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np
from scipy.optimize import minimize
from scipy.special import digamma, gammaln, polygamma

from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError
from .posterior import DirichletPosterior, check_kappa, make_prior
from .vi import RowSolver, elbo, global_update, kl_dirichlet

__all__ = ["gem_mean", "stick_log_prior", "beta_objective", "update_beta", "ParametricPrior",
           "HDPPrior", "PriorFamily", "used_states", "check_latent", "make_family",
           "OCCUPANCY_THRESHOLD"]

OCCUPANCY_THRESHOLD = 0.02
"""A latent state counts as used when its expected occupancy (expected number of steps spent
in it, ``sum_t q(x_t = k)``, over the training data) is at least this fraction of all steps."""

_BETA_FLOOR = 1e-10


def _dp_concentration(alpha: Any) -> float:
    if isinstance(alpha, dict) or np.ndim(alpha) != 0:
        raise InvalidConfigError(
            f"alpha: the iAMM's DP concentration must be one number > 0, got {alpha!r}"
        )
    return positive_float("alpha", alpha)


# ---------------------------------------------------------------------- GEM(gamma)
def gem_mean(gamma: float, truncation: int) -> np.ndarray:
    """``E[beta]`` under GEM(gamma) truncated at ``K``: ``(beta_1..beta_K, beta_rest)``,
    ``E[beta_k] = (1/(1+gamma)) (gamma/(1+gamma))^(k-1)``; shape ``(K + 1,)``."""
    gamma = positive_float("gamma", gamma)
    K = positive_int("truncation", truncation)
    q = gamma / (1.0 + gamma)
    beta = np.empty(K + 1)
    beta[:K] = (1.0 - q) * q ** np.arange(K)
    beta[K] = q**K
    return beta


def stick_log_prior(beta: np.ndarray, gamma: float) -> tuple[float, np.ndarray]:
    """``ln p(v(beta); gamma)`` of the stick fractions ``v ~ Beta(1, gamma)`` of a truncated
    ``beta`` (shape ``(K+1,)``, last = rest; module doc) and its gradient with respect to
    every entry of ``beta`` (the simplex constraint is left to the caller)."""
    K = beta.size - 1
    value = K * np.log(gamma) + (gamma - 1.0) * np.log(beta[K])
    grad = np.zeros(K + 1)
    grad[K] = (gamma - 1.0) / beta[K]
    return float(value), grad


# ---------------------------------------------------------------------- beta*
def _row_weights(n_rows: int, n_own: np.ndarray | None, kappa: float, size: int):
    """Per component ``k``: rows whose prior on ``k`` is ``alpha beta_k`` and rows whose is
    ``alpha beta_k + kappa`` (the ``T_x`` rows of state ``k`` under a sticky prior)."""
    own = np.zeros(size)
    if kappa > 0 and n_own is not None:
        own[: n_own.size] = n_own
    return n_rows - own, own


def beta_objective(beta: np.ndarray, alpha: float, gamma: float, n_rows: int,
                   sum_elog: np.ndarray, kappa: float = 0.0,
                   n_own: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """``J(beta)`` (module doc) and its gradient, up to terms free of ``beta``.

    ``sum_elog`` (K+1,) is ``sum_rows E_q[ln theta_row]`` over the ``n_rows`` DP rows (every
    ``T_x`` row and ``b_x``), rest component last; ``n_own`` (K,) counts the ``T_x`` rows of
    each latent state (only used when ``kappa > 0``).
    """
    prior, g_prior = stick_log_prior(beta, gamma)
    plain, own = _row_weights(n_rows, n_own, kappa, beta.size)
    ab = alpha * beta
    value = (prior - float(np.dot(plain, gammaln(ab))) - float(np.dot(own, gammaln(ab + kappa)))
             + float(np.dot(ab, sum_elog)))
    grad = g_prior - alpha * (plain * digamma(ab) + own * digamma(ab + kappa)) + alpha * sum_elog
    return float(value), grad


def _newton_beta(beta: np.ndarray, alpha: float, gamma: float, n_rows: int,
                 sum_elog: np.ndarray, kappa: float, n_own: np.ndarray | None,
                 max_steps: int = 50) -> np.ndarray:
    """Ascent on the simplex with the diagonal Newton direction of the row terms
    (``d2J/dbeta_k^2 ~ -alpha^2 (plain_k psi'(alpha beta_k) + own_k psi'(alpha beta_k +
    kappa))``), projected onto ``sum = 0`` and damped by backtracking so that ``J`` never
    decreases and ``beta`` stays > 0."""
    b = beta.copy()
    plain, own = _row_weights(n_rows, n_own, kappa, b.size)
    f, g = beta_objective(b, alpha, gamma, n_rows, sum_elog, kappa, n_own)
    for _ in range(max_steps):
        h = -(alpha**2 * (plain * polygamma(1, alpha * b) + own * polygamma(1, alpha * b + kappa))
              + 1.0 / b**2)
        inv = 1.0 / h
        mu = np.sum(g * inv) / np.sum(inv)
        d = -(g - mu) * inv
        neg = d < 0
        step = 1.0 if not neg.any() else min(1.0, 0.9 * float(np.min(-b[neg] / d[neg])))
        for _ in range(40):
            cand = np.maximum(b + step * d, _BETA_FLOOR)
            cand /= cand.sum()
            f_new, g_new = beta_objective(cand, alpha, gamma, n_rows, sum_elog, kappa, n_own)
            if f_new >= f:
                break
            step *= 0.5
        else:
            return b
        done = f_new - f <= 1e-13 * max(abs(f), 1.0)
        b, f, g = cand, f_new, g_new
        if done:
            break
    return b


def update_beta(beta: np.ndarray, alpha: float, gamma: float, n_rows: int,
                sum_elog: np.ndarray, kappa: float = 0.0,
                n_own: np.ndarray | None = None) -> np.ndarray:
    """``beta* = argmax J`` over the simplex (entries >= 1e-10), started from ``beta``.

    A damped projected-Newton ascent (fast, never lowers ``J``) runs first; if its result does
    not meet the KKT conditions (equal gradient over the free entries) scipy's SLSQP refines
    it. The objective is scaled by ``1/n_rows`` for conditioning, and a candidate that does
    not improve on the start is rejected (so the ELBO cannot drop).
    """
    scale = 1.0 / max(n_rows, 1)

    def fun(b):
        v, g = beta_objective(np.maximum(b, _BETA_FLOOR), alpha, gamma, n_rows, sum_elog,
                              kappa, n_own)
        return -v * scale, -g * scale

    start = np.clip(beta, _BETA_FLOOR, None)
    start = start / start.sum()
    newton = _newton_beta(start, alpha, gamma, n_rows, sum_elog, kappa, n_own)
    grad = fun(newton)[1]
    free = newton > 10 * _BETA_FLOOR
    tol = 1e-5 * max(1.0, float(np.abs(grad[free]).max()))
    if np.ptp(grad[free]) < tol and np.all(grad[~free] >= grad[free].min() - tol):
        return newton
    res = minimize(fun, newton, jac=True, method="SLSQP",
                   bounds=[(_BETA_FLOOR, 1.0)] * beta.size,
                   constraints=[{"type": "eq", "fun": lambda b: np.sum(b) - 1.0,
                                 "jac": lambda b: np.ones_like(b)}],
                   options={"maxiter": 100, "ftol": 1e-11})
    cand = np.clip(res.x, _BETA_FLOOR, None)
    cand = cand / cand.sum()
    best = cand if fun(cand)[0] <= fun(newton)[0] else newton
    return best if fun(best)[0] <= fun(start)[0] else start


# ---------------------------------------------------------------------- prior families
class ParametricPrior:
    """The Bayesian AMM's fixed Dirichlet prior (Sec. 4.4.1) behind the family interface."""

    nonparametric = False

    def __init__(self, prior: DirichletPosterior) -> None:
        self.prior = prior

    def fitted(self, occupancy: np.ndarray | None = None) -> dict[str, Any]:
        """The family's fitted attributes for the learner: ``beta_ = None``, ``n_used_ = K``."""
        return {"beta_": None, "n_used_": self.prior.n_latent}

    def expected_log(self, lam: DirichletPosterior) -> dict[str, np.ndarray]:
        return lam.expected_log()

    def elbo(self, log_z: float, lam: DirichletPosterior) -> float:
        return elbo(log_z, lam, self.prior)

    def update(self, lam: DirichletPosterior | None, counts: Any, solver: RowSolver | None,
               step: float = 1.0) -> DirichletPosterior:
        """``lambda <- (1 - step) lambda + step (prior + counts)`` (Eq. 4.20-4.21)."""
        target = global_update(self.prior, counts, solver)
        if step == 1.0 or lam is None:
            return target
        return DirichletPosterior(**{name: (1.0 - step) * getattr(lam, name) + step * new
                                     for name, new in target.items()})


class HDPPrior:
    """The iAMM prior truncated at ``K`` (module doc) with its point estimate ``beta``.

    ``beta``: None (start at the GEM mean and learn ``beta*``) or a fixed array: shape
    ``(K+1,)`` with the rest last, or ``(K,)`` meaning ``beta_rest = 0`` (then no rest
    component at all: with ``beta`` uniform this is the Bayesian AMM with ``alpha / K``).
    ``kappa`` (>= 0): the sticky self-transition mass of every ``T_x`` row (module doc).
    Stateful: :meth:`update` moves ``beta`` and the posterior's rest parameter.
    """

    nonparametric = True

    def __init__(self, truncation: int, n_states: int, n_actions: int, *, alpha: Any = 1.0,
                 gamma: float = 1.0, rho: Any = 1.0, tx_depends_on: Iterable[str] = ("x", "s", "a"),
                 beta: Any = None, kappa: Any = 0.0) -> None:
        self.K = positive_int("truncation", truncation)
        self.gamma = positive_float("gamma", gamma)
        self.alpha = _dp_concentration(alpha)
        self.rho = rho
        self.tx_depends_on = tx_depends_on
        self.kappa = check_kappa(kappa, tx_depends_on)
        self.S, self.A = n_states, n_actions
        self.learn_beta = beta is None
        if beta is None:
            self.beta = gem_mean(self.gamma, self.K)
        else:
            self.beta = self._check_beta(beta)
        self.prior = self._make_prior()
        self.lam_rest = self.alpha * self.beta[self.K]

    def _check_beta(self, beta: Any) -> np.ndarray:
        b = np.asarray(beta, dtype=np.float64)
        if b.ndim != 1 or b.size not in (self.K, self.K + 1):
            raise InvalidConfigError(
                f"beta: expected shape ({self.K},) or ({self.K + 1},) (rest last), got {b.shape}"
            )
        if b.size == self.K:
            b = np.append(b, 0.0)
        if not np.all(np.isfinite(b)) or np.any(b[: self.K] <= 0) or b[self.K] < 0 or abs(
            b.sum() - 1.0
        ) > 1e-9:
            raise InvalidConfigError(
                f"beta: entries must be > 0 (rest >= 0) and sum to 1, got {b}"
            )
        return b

    def _make_prior(self) -> DirichletPosterior:
        ab = self.alpha * self.beta[: self.K]
        return make_prior(self.K, self.S, self.A, alpha=ab, rho=self.rho,
                          tx_depends_on=self.tx_depends_on, kappa=self.kappa)

    @property
    def rest(self) -> float:
        """``lambda_rest`` of every ``b_x`` / ``T_x`` row factor (0 = no rest component)."""
        return self.lam_rest

    # ------------------------------------------------------------------ family interface
    def _elog_dp(self, lam: np.ndarray, rest: float) -> np.ndarray:
        return digamma(lam) - digamma(lam.sum(axis=-1, keepdims=True) + rest)

    def expected_log(self, lam: DirichletPosterior) -> dict[str, np.ndarray]:
        """``E_q[ln theta]`` with the rest component in the normaliser of b_x and T_x rows."""
        out = lam.expected_log()
        if self.lam_rest > 0:
            out["b_x"] = self._elog_dp(lam.b_x, self.lam_rest)
            out["T_x"] = self._elog_dp(lam.T_x, self.lam_rest)
        return out

    def _kl_rows(self, lam: np.ndarray, prior: np.ndarray) -> float:
        lam, prior = np.broadcast_arrays(lam, prior)
        if self.lam_rest <= 0 and self.beta[self.K] <= 0:
            return float(kl_dirichlet(lam, prior).sum())
        shape = lam.shape[:-1] + (1,)
        lam_f = np.concatenate([lam, np.full(shape, self.lam_rest)], axis=-1)
        pri_f = np.concatenate([prior, np.full(shape, self.alpha * self.beta[self.K])], axis=-1)
        return float(kl_dirichlet(lam_f, pri_f).sum())

    def elbo(self, log_z: float, lam: DirichletPosterior) -> float:
        """``sum ln Z - sum KL(rows) + ln p(v(beta*))`` (the last only when ``beta`` is
        learned; module doc)."""
        value = float(np.sum(log_z))
        value -= self._kl_rows(lam.b_x, self.prior.b_x) + self._kl_rows(lam.T_x, self.prior.T_x)
        value -= float(kl_dirichlet(lam.pi, self.prior.pi).sum())
        if self.learn_beta:
            value += stick_log_prior(self.beta, self.gamma)[0]
        return value

    def _sum_elog(self, lam: DirichletPosterior) -> tuple[int, np.ndarray]:
        """Rows of the DP factors and ``sum_rows E_q[ln theta_row]`` (K+1,), rest last."""
        total = np.zeros(self.K + 1)
        n_rows = 0
        for arr in (lam.b_x, lam.T_x):
            rows = arr.reshape(-1, self.K)
            full = np.concatenate([rows, np.full((rows.shape[0], 1), self.lam_rest)], axis=1)
            total += (digamma(full) - digamma(full.sum(axis=1, keepdims=True))).sum(axis=0)
            n_rows += rows.shape[0]
        return n_rows, total

    def update(self, lam: DirichletPosterior | None, counts: Any, solver: RowSolver | None,
               step: float = 1.0) -> DirichletPosterior:
        """One global step: ``beta* `` given the current factors (when learned), then
        ``lambda <- (1 - step) lambda + step (alpha beta + counts)`` (Eq. 4.20-4.21)."""
        if self.learn_beta and lam is not None:
            n_rows, sum_elog = self._sum_elog(lam)
            # T_x rows per latent state (axis 0 of T_x), sticky on their own state
            n_own = np.full(self.K, lam.T_x[0].size // self.K, dtype=np.float64)
            self.beta = update_beta(self.beta, self.alpha, self.gamma, n_rows, sum_elog,
                                    self.kappa, n_own)
            self.prior = self._make_prior()
        target = global_update(self.prior, counts, solver)
        rest = self.alpha * self.beta[self.K]
        if step == 1.0 or lam is None:
            self.lam_rest = rest
            return target
        self.lam_rest = (1.0 - step) * self.lam_rest + step * rest
        return DirichletPosterior(**{name: (1.0 - step) * getattr(lam, name) + step * new
                                     for name, new in target.items()})


    def fitted(self, occupancy: np.ndarray) -> dict[str, Any]:
        """The iAMM's fitted attributes for the learner: ``beta_`` (K+1,), ``occupancy_`` (K,)
        expected steps per latent state, ``used_states_`` and ``n_used_`` (the rule of
        :data:`OCCUPANCY_THRESHOLD`)."""
        used = used_states(occupancy)
        return {"beta_": self.beta.copy(), "occupancy_": np.asarray(occupancy),
                "used_states_": used, "n_used_": int(used.size)}


def used_states(occupancy: np.ndarray, threshold: float = OCCUPANCY_THRESHOLD) -> np.ndarray:
    """Indices of latent states whose expected occupancy (shape ``(K,)``, expected steps per
    state) is at least ``threshold`` times the total (see :data:`OCCUPANCY_THRESHOLD`)."""
    occ = np.asarray(occupancy, dtype=np.float64)
    return np.flatnonzero(occ >= threshold * occ.sum())


# ---------------------------------------------------------------------- choosing a family
PriorFamily = ParametricPrior | HDPPrior
"""What a learner's VI loop needs of a prior: ``prior``, ``nonparametric``,
``expected_log(lam)``, ``elbo(log_z, lam)``, ``update(lam, counts, solver, step=1.0)`` and
``fitted(occupancy)``."""


def check_latent(n_latent: Any, truncation: Any, gamma: Any, alpha: Any) -> int:
    """``K`` from ``n_latent`` (Bayesian AMM) or ``truncation`` (iAMM), validating ``gamma``
    and ``alpha`` for the iAMM. Exactly one of the two must be given."""
    if truncation is not None:
        if n_latent is not None:
            raise InvalidConfigError(
                f"truncation: give n_latent (Bayesian AMM) or truncation (iAMM), not both "
                f"(n_latent={n_latent!r}, truncation={truncation!r})"
            )
        K = positive_int("truncation", truncation)
        positive_float("gamma", gamma)
        _dp_concentration(alpha)
        return K
    if n_latent is None:
        raise InvalidConfigError(
            "n_latent: the number of latent states is required (got None); for the "
            "nonparametric iAMM give truncation=K instead"
        )
    return positive_int("n_latent", n_latent)


def make_family(K: int, S: int, A: int, tx_depends_on: Iterable[str], *, alpha: Any,
                rho: Any, truncation: int | None = None, gamma: float = 1.0,
                beta: Any = None, kappa: Any = 0.0) -> PriorFamily:
    """The prior family: :class:`HDPPrior` when ``truncation`` is set (the iAMM, ``K`` its
    truncation), else the Bayesian AMM's Dirichlet prior (:class:`ParametricPrior`)."""
    if truncation is not None:
        return HDPPrior(K, S, A, alpha=alpha, gamma=gamma, rho=rho, tx_depends_on=tx_depends_on,
                        beta=beta, kappa=kappa)
    return ParametricPrior(make_prior(K, S, A, alpha, rho, tx_depends_on, kappa=kappa))
