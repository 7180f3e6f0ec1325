"""Blocked Gibbs sampler for the Bayesian AMM (thesis Alg. 4.2, Sec. 4.4.2).

Each sweep draws the global parameters from their Dirichlet full conditionals given the
current latent sequences (``b_x ~ Dir(alpha + n_0)``, ``T_x(.|x,s,a) ~ Dir(alpha + n_xsa)``,
``pi(.|s,x) ~ Dir(rho + n_xs)``; lines 3-5), then redraws every latent sequence at once by
forward filtering-backward sampling (line 6; Rust, :func:`adacorl.amm.inference.ffbs`), with
labels clamped and change-points weighting the messages (Eq. 4.30). Fully labelled traces
are never resampled (Sec. 4.5). Row draws use the Gamma representation of the Dirichlet on
a seeded numpy Generator; each FFBS call gets a u64 seed from the same Generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._validate import positive_int
from ..counts import changepoint_log_prob, counts_log_prob, log_T_s_total, sequence_counts
from ..data import Trajectories
from ..estep import LocalStep
from ..model import AgentMarkovModel
from ..posterior import DirichletPosterior, make_prior
from .base import BaseLearner, FitSetup

__all__ = ["GibbsSampler", "GibbsChain", "run_chain", "sample_dirichlet_rows"]


def sample_dirichlet_rows(lam: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw ``theta ~ Dir(lam[..., :])`` per row (last axis), same shape as ``lam``."""
    g = rng.standard_gamma(lam)
    tot = g.sum(axis=-1, keepdims=True)
    bad = np.flatnonzero(tot.ravel() <= 0)  # every Gamma underflowed: tiny parameters
    if bad.size:
        flat_g = g.reshape(-1, lam.shape[-1])
        flat_lam = lam.reshape(-1, lam.shape[-1])
        for r in bad:
            flat_g[r] = rng.dirichlet(flat_lam[r])
        tot = g.sum(axis=-1, keepdims=True)
    return g / tot


def _log(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(p)


@dataclass
class GibbsChain:
    """One chain's kept draws: ``theta {"b_x": (n, K), "T_x": (n, Kx, Sx, Ax, K), "pi": (n,
    K, S, A)}``, latent sequences ``x (n, T)``, ``ln p(data, x | theta)`` of every sweep
    (burn-in included) and ``posterior`` = prior + counts of the last sequence."""

    theta: dict[str, np.ndarray]
    x: np.ndarray
    log_likelihood: np.ndarray
    posterior: DirichletPosterior


def run_chain(data: Trajectories, T_s: np.ndarray, prior: DirichletPosterior,
              rng: np.random.Generator, n_samples: int, burn_in: int, *,
              log_ts: float | None = None, verbose: int = 0) -> GibbsChain:
    """Alg. 4.2 on ``data``: ``burn_in`` discarded sweeps, then ``n_samples`` kept.
    ``log_ts`` is the constant ``T_s`` term of the log-likelihoods (default: computed from
    ``T_s``; 0 when ``T_s`` is a placeholder)."""
    from ..inference import ffbs

    shapes = {name: lam.shape for name, lam in prior.items()}
    K = prior.n_latent
    plan = LocalStep(data, shapes)
    log_ts = log_T_s_total(data, T_s) if log_ts is None else log_ts
    # Line 1: random latent sequences where not labelled.
    x = rng.integers(0, K, size=data.n_steps)
    if data.x is not None:
        x = np.where(data.x >= 0, data.x, x)
    kept, kept_x, trace = [], [], []
    counts = sequence_counts(data, x, shapes)
    for sweep in range(burn_in + n_samples):
        theta = {name: sample_dirichlet_rows(lam + counts[name], rng)
                 for name, lam in prior.items()}  # lines 3-5
        logs = {name: _log(v) for name, v in theta.items()}
        if plan.rest_data is not None:  # line 6
            seed = int(rng.integers(0, 2**63))
            x = x.copy()
            x[plan.rest_steps] = ffbs(plan.rest_data, logs["b_x"], logs["T_x"], logs["pi"],
                                      seed, use_labels=True, use_changepoints=True)
            counts = sequence_counts(data, x, shapes)
        ll = counts_log_prob(counts, logs) + changepoint_log_prob(data, x) + log_ts
        trace.append(ll)
        if verbose:
            print(f"gibbs sweep {sweep + 1}/{burn_in + n_samples}: ln p(data, x | theta) = {ll:.6g}",
                  flush=True)
        if sweep >= burn_in:
            kept.append(theta)
            kept_x.append(x)
    return GibbsChain(
        theta={name: np.stack([th[name] for th in kept]) for name in kept[0]},
        x=np.stack(kept_x), log_likelihood=np.asarray(trace),
        posterior=DirichletPosterior(**{n: lam + counts[n] for n, lam in prior.items()}))


class GibbsSampler(BaseLearner):
    """Blocked Gibbs sampler with FFBS for the Bayesian AMM (Alg. 4.2).

    Parameters
    ----------
    n_latent : number of latent states ``K = |X|``.
    alpha, rho : Dirichlet prior parameters for ``b_x``/``T_x`` and ``pi`` (see
        :func:`adacorl.amm.posterior.make_prior`: scalars, broadcastable arrays, or
        ``alpha={"b_x": ..., "T_x": ...}``).
    n_samples : sweeps kept after ``burn_in`` discarded sweeps.
    tx_depends_on : PS4 tying of ``T_x`` (size-1 axes).
    random_state : None, int or numpy Generator.

    Fitted attributes
    -----------------
    samples_ : list of ``n_samples`` :class:`AgentMarkovModel` draws (after burn-in).
    theta_samples_ : the same draws as stacked arrays ``{"b_x": (n, K), "T_x": (n, Kx, Sx,
        Ax, K), "pi": (n, K, S, A)}``.
    x_samples_ : ``(n_samples, T)`` int array of the latent sequences drawn with them.
    x_ : ``(T,)`` the last latent sequence.
    model_ : the Monte Carlo posterior-mean AMM (average of ``samples_``; a single chain does
        not switch labels between well-separated states, so averaging is meaningful there).
    posterior_ : :class:`DirichletPosterior` ``prior + counts(x_)``, the full conditional of
        the parameters given the last sequence (used to seed VI, ``init="gibbs"``).
    labels_ : ``(T,)`` the per-step most frequent state over ``x_samples_``.
    log_likelihood_ : ``ln p(data, x | theta)`` of every sweep (burn-in included).
    """

    def __init__(self, n_latent: int, alpha: Any = 1.0, rho: Any = 1.0, n_samples: int = 100,
                 burn_in: int = 50, random_state=None, *, tx_depends_on=("x", "s", "a"),
                 verbose: int = 0) -> None:
        self.n_latent = n_latent
        self.alpha = alpha
        self.rho = rho
        self.n_samples = n_samples
        self.burn_in = burn_in
        self.tx_depends_on = tx_depends_on
        self.random_state = random_state
        self.verbose = verbose

    def __repr__(self) -> str:
        return f"GibbsSampler(n_latent={self.n_latent!r}, n_samples={self.n_samples!r})"

    def _check_config(self) -> int:
        K = positive_int("n_latent", self.n_latent)
        positive_int("n_samples", self.n_samples)
        positive_int("burn_in", self.burn_in, minimum=0)
        self._check_verbose()
        return K

    def _infer(self, setup: FitSetup) -> GibbsChain:
        prior = make_prior(setup.K, setup.n_states, setup.n_actions, self.alpha, self.rho,
                           self.tx_depends_on)
        return run_chain(setup.data, setup.T_s, prior, setup.rng, int(self.n_samples),
                         int(self.burn_in), log_ts=None if self.T_s_given_ else 0.0,
                         verbose=self.verbose)

    def _set_fitted(self, setup: FitSetup, chain: GibbsChain) -> None:
        K = setup.K
        self.theta_samples_ = chain.theta
        self._T_s = setup.T_s
        self._models = None
        self.x_samples_ = chain.x
        self.x_ = chain.x[-1]
        self.log_likelihood_ = chain.log_likelihood
        mean = {name: v.mean(axis=0) for name, v in chain.theta.items()}
        for name in mean:  # renormalise away float drift of the average (sums to 1 +- 1e-16)
            mean[name] = mean[name] / mean[name].sum(axis=-1, keepdims=True)
        self.model_ = AgentMarkovModel(mean["b_x"], mean["T_x"], setup.T_s, mean["pi"])
        self.posterior_ = chain.posterior
        votes = np.stack([(self.x_samples_ == k).sum(axis=0) for k in range(K)])
        self.labels_ = np.argmax(votes, axis=0)
        self.n_latent_ = K

    @property
    def samples_(self) -> list[AgentMarkovModel]:
        """The kept draws as models (built on first access from ``theta_samples_``)."""
        if not hasattr(self, "theta_samples_"):
            raise AttributeError("samples_: call fit(data, T_s) first")
        if self._models is None:
            th = self.theta_samples_
            self._models = [AgentMarkovModel(th["b_x"][i], th["T_x"][i], self._T_s, th["pi"][i])
                            for i in range(th["pi"].shape[0])]
        return self._models
