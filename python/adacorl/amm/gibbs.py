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

from typing import Any

import numpy as np

from .._validate import positive_int
from .counts import changepoint_log_prob, counts_log_prob, log_T_s_total, sequence_counts
from .data import Trajectories
from .local import LocalStep
from .model import AgentMarkovModel
from .posterior import DirichletPosterior, make_prior
from ._fit_input import check_fit_input, rng_of

__all__ = ["GibbsSampler", "sample_dirichlet_rows"]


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


class GibbsSampler:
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

    def fit(self, data: Trajectories, T_s: np.ndarray | None = None, *,
            n_states: int | None = None, n_actions: int | None = None) -> "GibbsSampler":
        """Sample from ``data`` given ``T_s (S, A, S)``. ``T_s`` may be left out (the draws
        never depend on it): the sizes then come from ``n_states`` / ``n_actions``,
        ``log_likelihood_`` leaves out its constant and ``model_.T_s`` is a uniform
        placeholder (``T_s_given_`` is False)."""
        from .vi import resolve_T_s

        K = positive_int("n_latent", self.n_latent)
        n_samples = positive_int("n_samples", self.n_samples)
        burn_in = positive_int("burn_in", self.burn_in, minimum=0)
        positive_int("verbose", int(self.verbose) if isinstance(self.verbose, bool) else self.verbose,
                     minimum=0)
        self.T_s_given_ = T_s is not None
        T_s = check_fit_input(data, resolve_T_s(data, T_s, n_states, n_actions), K)
        S, A = T_s.shape[0], T_s.shape[1]
        prior = make_prior(K, S, A, self.alpha, self.rho, self.tx_depends_on)
        rng = rng_of(self.random_state)
        self._run(data, T_s, prior, rng, n_samples, burn_in)
        return self

    def _run(self, data: Trajectories, T_s: np.ndarray, prior: DirichletPosterior,
             rng: np.random.Generator, n_samples: int, burn_in: int) -> None:
        from .inference import ffbs

        shapes = {name: lam.shape for name, lam in prior.items()}
        K = prior.n_latent
        plan = LocalStep(data, shapes)
        log_ts = log_T_s_total(data, T_s) if getattr(self, "T_s_given_", True) else 0.0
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
            if self.verbose:
                print(f"gibbs sweep {sweep + 1}/{burn_in + n_samples}: ln p(data, x | theta) = {ll:.6g}",
                      flush=True)
            if sweep >= burn_in:
                kept.append(theta)
                kept_x.append(x)
        self.theta_samples_ = {name: np.stack([th[name] for th in kept]) for name in theta}
        self._T_s = T_s
        self._models = None
        self.x_samples_ = np.stack(kept_x)
        self.x_ = kept_x[-1]
        self.log_likelihood_ = np.asarray(trace)
        mean = {name: v.mean(axis=0) for name, v in self.theta_samples_.items()}
        for name in mean:  # renormalise away float drift of the average (sums to 1 +- 1e-16)
            mean[name] = mean[name] / mean[name].sum(axis=-1, keepdims=True)
        self.model_ = AgentMarkovModel(mean["b_x"], mean["T_x"], T_s, mean["pi"])
        self.posterior_ = DirichletPosterior(**{n: lam + counts[n] for n, lam in prior.items()})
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

