"""``AMMLearner``: mean-field VI for the Bayesian AMM (thesis Alg. 4.1 with K = |X|, Sec. 4.4.3).

One estimator covers every parametric variant of Table 4.1; what is learned follows from
what the data carries:

* no labels -> unsupervised VI (Sec. 4.4.3);
* labels on every step of every trace -> supervised (Sec. 4.5): the counts are exact, so a
  single global update gives the exact posterior ``prior + counts`` (no E-step);
* labels on some traces/steps -> semi-supervised (Sec. 4.6.1): labelled traces contribute
  exact counts, the others are inferred with labels clamped;
* change-points ``data.c`` with confidence ``data.p_c`` -> the likelihood of Eq. 4.30 enters
  the messages (Eq. 4.31-4.33) in the Rust forward-backward.

Each iteration does the local step (:class:`adacorl.amm.local.LocalStep`), records the ELBO
of the current global factors, then the global update (:func:`adacorl.amm.vi.global_update`).

``T_s`` is optional: it multiplies every latent path of a trace by the same factor, so the
learned ``pi``, ``T_x`` and ``b_x`` never depend on it; it only adds the constant
``sum_t ln T_s(s_{t+1} | s_t, a_t)`` to every ELBO. ``fit(data)`` without it needs the sizes
(``n_states``, ``n_actions``) and reports ELBOs without that constant.

Scores for real data (see docs/real_data.md): ``score(data, per_step=True)`` is the mean
per-step predictive log-likelihood of the actions, ``mean_t ln p(a_t | s_0..t, a_0..t-1)``
(latent states marginalised, no ``T_s`` terms: what a robot predicting the human's next
action online is scored on); ``log_predictive(data)`` gives the per-step values and
``predict_action_proba(data)`` the whole predictive distribution of every action;
``predict(data, method="filter")`` decodes online (argmax of the forward filter).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError, InvalidDataError
from ._fit_input import check_fit_input, rng_of
from .counts import log_T_s_total
from .data import Trajectories
from .gibbs import GibbsSampler, sample_dirichlet_rows
from .init import INITS, kmeans_posterior
from .local import LocalStep
from .model import AgentMarkovModel
from .constraints import ConstraintSet
from .hdp import (PriorFamily, check_latent_config, make_family, merge_states,
                  summarize_family)
from .posterior import DirichletPosterior, tx_shape
from .specs import CompiledSpecs, resolve_constraints
from .vi import RowSolver, global_update, resolve_T_s

__all__ = ["AMMLearner", "ELBO_RTOL"]

ELBO_RTOL = 1e-9
"""Relative ELBO decrease treated as float noise (forward-backward sums of ~10^4 log terms
lose ~1e-12 relative); a larger decrease means a bug or a row solver that does not
maximise, and is reported once per fit with a ``RuntimeWarning``."""


class AMMLearner:
    """Variational Bayesian learner of an Agent Markov Model.

    Parameters
    ----------
    n_latent : ``K = |X|``, the number of latent states (>= 1).
    alpha : Dirichlet prior of ``b_x`` and the rows of ``T_x`` (Eq. 4.25-4.26): a scalar, an
        array broadcastable to both ``(K,)`` and ``T_x``'s shape, or
        ``{"b_x": ..., "T_x": ...}``; entries finite and > 0.
    rho : Dirichlet prior of the policy rows ``pi(.|s, x)`` (Eq. 4.27), broadcast to ``(K, S, A)``.
    max_iter, tol : stop after ``max_iter`` ELBO evaluations or once the relative ELBO change
        ``|L_k - L_{k-1}| / |L_{k-1}|`` falls below ``tol``. (Random starts on the sandwich
        task need ~210 iterations on average at ``tol=1e-6``, up to ~320; hence 300.)
    n_init : restarts; the run with the best ELBO is kept (never chosen by labels).
    init_iter : ``None`` runs every restart to the end; an int runs each of the ``n_init``
        starts for ``init_iter`` iterations, then only the best one on to ``max_iter``.
    init : ``"random"`` (``lambda = prior + labelled counts + random counts`` of the data's
        size from a seeded Generator), ``"gibbs"`` (``lambda = prior + counts`` of the last
        sample of a ``gibbs_iter``-sweep blocked Gibbs chain, Alg. 4.2) or ``"kmeans"``
        (``lambda = prior + counts`` of a k-means clustering of windowed state/action
        histograms, labelled steps kept; :func:`adacorl.amm.init.kmeans_posterior`).
    tx_depends_on : factors the next latent state depends on (PS4), a subset of
        ``("x", "s", "a")``; dropped factors become size-1 axes of ``T_x``.
    constraints : ``None``, a :class:`adacorl.amm.constraints.ConstraintSet` (C1-C4), a list
        of :mod:`adacorl.amm.specs` PS1-PS4 / constraints, a :data:`adacorl.amm.vi.RowSolver`
        callable, or an object with a ``row_solver`` attribute holding one (CVI, Eq. 4.34); it
        replaces the closed-form global update for the rows it constrains. A PS4 sets
        ``tx_depends_on``.
    truncation, gamma, beta : the nonparametric iAMM (give ``truncation=K`` and leave
        ``n_latent=None``; :mod:`adacorl.amm.hdp`): HDP prior truncated at ``K`` with stick
        concentration ``gamma`` (> 0) and DP concentration ``alpha`` (one number > 0);
        ``beta=None`` learns the point estimate ``beta*``, an array holds it fixed. Fitted
        extras: ``beta_``, ``occupancy_``, ``used_states_``, ``n_used_``.
    merge_moves : iAMM only: after VI converges, try merging duplicated latent states and
        keep a merge when it raises the ELBO (:func:`adacorl.amm.hdp.merge_states`).
    unlabelled_tail : what a fit does with traces that are labelled on every step but a
        trailing run of unlabelled ones (labels derived from the future of a trace leave the
        steps after its last event unknown). ``"infer"``: keep them; they are inferred with
        the labels clamped, so the fit runs VI iterations (semi-supervised) instead of the
        one exact supervised step. ``"trim"``: drop those trailing steps (the other traces
        are untouched), so a set of such traces is learned supervised, exactly, in one step.
        ``None`` (default): ``"infer"``, with a ``UserWarning`` when every trace is labelled
        but for such a tail (the fit would otherwise have been supervised). Fitted:
        ``unlabelled_tail_`` (what was done, None when there were no such tails) and
        ``n_trimmed_steps_``.
    random_state : None, int or numpy Generator (seeds the init and the Gibbs chain).
    verbose : 0 silent; >= 1 prints one line per iteration.
    callback : optional ``callback(run, iteration, elbo, change)``, called after every VI
        iteration (``run`` counts restarts from 0, ``change`` is the relative ELBO change or
        None on an iteration without one): progress bars, logging, early inspection.

    Fitted attributes
    -----------------
    posterior_ : :class:`DirichletPosterior` (Dirichlet parameters lambda).
    model_ : the posterior-mean :class:`AgentMarkovModel`.
    row_solver_ : the global step's row solver (a :class:`adacorl.amm.cvi.CVIRowSolver` for
        constraints, with per-call ``stats_``) or None; ``tx_depends_on_`` the tying used.
    elbo_ : ELBO of every iteration of the kept run (non-decreasing up to ``ELBO_RTOL``).
    labels_ : flat ``(T,)`` Viterbi path of the training traces under ``model_`` (using their
        labels and change-points).
    n_iter_, converged_ : iterations run and whether ``tol`` was met.
    prior_ : the prior as a :class:`DirichletPosterior`.
    T_s_given_ : False when ``fit`` ran without ``T_s``; ``model_.T_s`` is then a uniform
        placeholder (replace it before planning with the model) and ``elbo_`` leaves out the
        constant ``T_s`` term.

    Comparing ELBOs
    ---------------
    Every ``elbo_`` is ``E_q[ln p(data, x | theta)] + H[q(x)] - KL(q(theta) || p(theta))``
    for the same prior, so fits on the same data with the same prior and ``T_s`` (or all
    without it) are comparable as lower bounds on ``ln p(data)``: a constrained (CVI) fit
    optimises it over a restricted family (each row's mean meets the constraints), so its
    ELBO is at most the unconstrained fit's at the same optimum; that gap measures what the
    constraints cost the bound, not how right they are (use ``score(test, per_step=True)``
    for that). Fits on differently labelled data are NOT comparable: labels clamp ``x``,
    so a supervised ELBO bounds ``ln p(data, labels)``, a smaller number than an
    unsupervised one's ``ln p(data)``. Neither is a fit with ``T_s`` comparable with one
    without (they differ by the constant).
    """

    def __init__(self, n_latent: int | None = None, *, alpha: Any = 1.0, rho: Any = 1.0,
                 max_iter: int = 300, tol: float = 1e-6, n_init: int = 1, init: str = "random",
                 gibbs_iter: int = 50, init_iter: int | None = None,
                 tx_depends_on=("x", "s", "a"), constraints=None,
                 truncation: int | None = None, gamma: float = 1.0, beta=None,
                 merge_moves: bool = True, unlabelled_tail: str | None = None,
                 random_state=None, verbose: int = 0, callback=None) -> None:
        self.n_latent = n_latent
        self.alpha = alpha
        self.rho = rho
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.init = init
        self.gibbs_iter = gibbs_iter
        self.init_iter = init_iter
        self.tx_depends_on = tx_depends_on
        self.constraints = constraints
        self.truncation = truncation
        self.gamma = gamma
        self.beta = beta
        self.merge_moves = merge_moves
        self.unlabelled_tail = unlabelled_tail
        self.random_state = random_state
        self.verbose = verbose
        self.callback = callback

    # ------------------------------------------------------------------ sklearn plumbing
    _PARAMS = ("n_latent", "alpha", "rho", "max_iter", "tol", "n_init", "init", "gibbs_iter",
               "init_iter", "tx_depends_on", "constraints", "truncation", "gamma", "beta",
               "merge_moves", "unlabelled_tail", "random_state", "verbose", "callback")

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self._PARAMS}

    def set_params(self, **params: Any) -> "AMMLearner":
        for name, value in params.items():
            if name not in self._PARAMS:
                raise InvalidConfigError(f"{name}: not a parameter of AMMLearner")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        return f"AMMLearner(n_latent={self.n_latent!r}, init={self.init!r}, n_init={self.n_init!r})"

    # ------------------------------------------------------------------ fitting
    def _check_config(self) -> tuple[int, RowSolver | None]:
        K = check_latent_config(self)
        positive_int("max_iter", self.max_iter)
        positive_float("tol", self.tol, allow_zero=True)
        positive_int("n_init", self.n_init)
        positive_int("gibbs_iter", self.gibbs_iter)
        positive_int("verbose", int(self.verbose) if isinstance(self.verbose, bool) else self.verbose,
                     minimum=0)
        if self.init_iter is not None:
            positive_int("init_iter", self.init_iter)
        if self.callback is not None and not callable(self.callback):
            raise InvalidConfigError(f"callback: expected a callable, got {self.callback!r}")
        if not isinstance(self.init, str) or self.init not in INITS:
            raise InvalidConfigError(f"init: expected one of {INITS}, got {self.init!r}")
        if not isinstance(self.unlabelled_tail, (str, type(None))) or \
                self.unlabelled_tail not in _TAILS:
            raise InvalidConfigError(f"unlabelled_tail: expected one of {_TAILS}, got "
                                     f"{self.unlabelled_tail!r}")
        tx_shape(K, 1, 1, self.tx_depends_on)  # validates the names
        c = self.constraints
        if c is None or isinstance(c, (ConstraintSet, CompiledSpecs, list, tuple)):
            solver = None  # C1-C4 / PS1-PS4: bound to the model sizes in fit (CVI, Sec. 4.7)
        elif callable(c):
            solver = c
        elif callable(getattr(c, "row_solver", None)):
            solver = c.row_solver
        else:
            raise InvalidConfigError(
                f"constraints: expected None, a row solver callable or an object with a "
                f"row_solver method, got {type(c).__name__}"
            )
        return K, solver

    def fit(self, data: Trajectories, T_s: np.ndarray | None = None, *,
            n_states: int | None = None, n_actions: int | None = None) -> "AMMLearner":
        """Learn the posterior from ``data`` given the known-state dynamics ``T_s (S, A, S)``.

        ``T_s`` may be left out (it cannot change what is learned, see the module doc); the
        sizes then come from ``n_states`` and ``n_actions``, which must cover ``data``. The
        stopping rule ``tol`` is relative to ``|ELBO|``, which the ``T_s`` constant enlarges:
        without it a fit may take a few more iterations to the same fixed point.
        """
        K, solver = self._check_config()
        self.T_s_given_ = T_s is not None
        T_s = resolve_T_s(data, T_s, n_states, n_actions)
        T_s = check_fit_input(data, T_s, K)
        full_data = data
        data, self.unlabelled_tail_, self.n_trimmed_steps_ = _handle_tail(
            data, self.unlabelled_tail)
        S, A = T_s.shape[0], T_s.shape[1]
        if solver is None:  # LP feasibility check happens here, before any optimisation
            solver, tx_dep = resolve_constraints(self.constraints, K, S, A, self.tx_depends_on)
        else:
            tx_dep = tuple(self.tx_depends_on)
        self.tx_depends_on_ = tx_dep
        self.row_solver_ = solver
        rng = rng_of(self.random_state)
        prior = make_family(self, K, S, A, tx_dep).prior
        plan = LocalStep(data, {name: lam.shape for name, lam in prior.items()})
        log_ts = log_T_s_total(data, T_s) if self.T_s_given_ else 0.0

        best, best_run = None, 0
        n_runs = self.n_init if plan.needs_inference else 1  # supervised: one exact answer
        short = self.init_iter if n_runs > 1 and self.init_iter is not None else None
        for run in range(n_runs):
            family = make_family(self, K, S, A, tx_dep)  # iAMM: beta* restarts from the GEM mean
            lam0 = self._initial(plan, family.prior, data, T_s, rng)
            if solver is not None and plan.needs_inference:
                # CVI: start from the feasible posterior closest to the initial one (Eq. 4.34
                # with e = lambda0), so every recorded ELBO is that of a feasible posterior
                lam0 = global_update(family.prior, {n: getattr(lam0, n) - p
                                                    for n, p in family.prior.items()}, solver)
            result = self._run_vi(plan, family, lam0, solver, log_ts, run, short)
            if short is None:
                result = merge_states(self, plan, family, result, solver, log_ts, run)  # iAMM
            if best is None or result[1][-1] > best[1][-1]:
                best, best_run = result + (family,), run
        posterior, elbos, converged, family = best
        if short is not None and not converged and short < self.max_iter:
            # Continue the best short run; its first ELBO repeats the last one recorded.
            posterior, more, converged = self._run_vi(plan, family, posterior, solver, log_ts,
                                                      best_run, self.max_iter - short + 1)
            elbos = list(elbos) + more[1:]
            posterior, elbos, converged = merge_states(
                self, plan, family, (posterior, elbos, converged), solver, log_ts, best_run)
        prior = family.prior
        self.prior_ = prior
        self.posterior_ = posterior
        self.elbo_ = np.asarray(elbos)
        self.n_iter_ = len(elbos)
        self.converged_ = converged
        self.model_ = posterior.mean(T_s)
        self.n_latent_ = K
        self.labels_ = self._decode(full_data, "viterbi", use_labels=True,
                                    use_changepoints=True)
        summarize_family(self, family, plan, posterior)
        return self

    def _initial(self, plan: LocalStep, prior: DirichletPosterior, data: Trajectories,
                 T_s: np.ndarray, rng: np.random.Generator) -> DirichletPosterior:
        if not plan.needs_inference:
            return prior
        if self.init == "kmeans":
            return kmeans_posterior(prior, data, rng)
        if self.init == "gibbs":
            chain = GibbsSampler(prior.n_latent, self.alpha, self.rho, n_samples=1,
                                 burn_in=self.gibbs_iter - 1, tx_depends_on=self.tx_depends_on_,
                                 random_state=rng)
            chain._run(data, T_s, prior, rng, 1, self.gibbs_iter - 1)
            return chain.posterior_
        # Random counts sized like the unlabelled data: each row gets a random direction
        # (a Dir(1) draw) times the average number of unlabelled steps per row.
        n_free = plan.rest_steps.size
        lam = {}
        for name, lam_p in prior.items():
            n_rows = lam_p.size // lam_p.shape[-1]
            n_obs = plan.rest.size if name == "b_x" else n_free
            mass = max(1.0, n_obs / n_rows)
            noise = mass * sample_dirichlet_rows(np.ones_like(lam_p), rng)
            lam[name] = lam_p + plan.labelled_counts[name] + noise
        return DirichletPosterior(**lam)

    def _run_vi(self, plan: LocalStep, family: PriorFamily, lam: DirichletPosterior,
                solver: RowSolver | None, log_ts: float, run: int, max_iter: int | None = None
                ) -> tuple[DirichletPosterior, list[float], bool]:
        if not plan.needs_inference:  # Sec. 4.5: exact counts, one global step is exact
            lam = family.update(None, plan.labelled_counts, solver)
            value = family.elbo(plan.labelled_log_z(family.expected_log(lam)) + log_ts, lam)
            self._say(run, 1, value, None)
            return lam, [value], True
        elbos: list[float] = []
        warned = False
        max_iter = self.max_iter if max_iter is None else max_iter
        for it in range(max_iter):
            local = plan(family.expected_log(lam))
            value = family.elbo(local.log_z + log_ts, lam)
            change = None
            if elbos:
                prev = elbos[-1]
                change = (value - prev) / max(abs(prev), 1e-300)
                if change < -ELBO_RTOL and not warned:
                    warnings.warn(f"AMMLearner: ELBO decreased by {-change:.3g} (relative) at "
                                  f"iteration {it + 1}", RuntimeWarning, stacklevel=3)
                    warned = True
            elbos.append(value)
            self._say(run, it + 1, value, change)
            if change is not None and abs(change) < self.tol:
                return lam, elbos, True
            if it + 1 < max_iter:
                lam = family.update(lam, local.counts, solver)
        return lam, elbos, False

    def _say(self, run: int, it: int, value: float, change: float | None) -> None:
        if self.callback is not None:
            self.callback(run, it, value, change)
        if self.verbose:
            extra = "" if change is None else f"  rel. change {change:+.3e}"
            print(f"AMMLearner init {run + 1}/{self.n_init} iter {it}: ELBO {value:.8g}{extra}",
                  flush=True)

    # ------------------------------------------------------------------ using the fit
    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise InvalidConfigError("AMMLearner: call fit(data, T_s) before using the model")

    def _decode(self, data: Trajectories, method: str, *, use_labels: bool,
                use_changepoints: bool) -> np.ndarray:
        from .inference import filter_decode, marginal_decode, viterbi

        m: AgentMarkovModel = self.model_
        if not isinstance(data, Trajectories):
            raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got {type(data).__name__}")
        data.check_against(m.n_states, m.n_actions, m.n_latent if use_labels else None)
        with np.errstate(divide="ignore"):
            logs = (np.log(m.b_x), np.log(m.T_x), np.log(m.pi))
        kw = dict(use_labels=use_labels, use_changepoints=use_changepoints)
        if method == "viterbi":
            return np.asarray(viterbi(data, *logs, **kw)[0])
        if method == "marginal":
            return np.asarray(marginal_decode(data, *logs, **kw))
        if method == "filter":
            return np.asarray(filter_decode(data, *logs, **kw))
        raise InvalidConfigError(f"method: expected 'viterbi', 'marginal' or 'filter', got "
                                 f"{method!r}")

    def predict(self, data: Trajectories, method: str = "viterbi", *, use_labels: bool = False,
                use_changepoints: bool = False) -> np.ndarray:
        """Decode the latent states of ``data`` under ``model_``: flat ``(T,)``.

        ``method="viterbi"`` gives the most probable joint path, ``"marginal"`` the per-step
        most probable state given the whole trace (smoothing), ``"filter"`` the per-step
        most probable state given the trace up to that step (online decoding: what a robot
        acting alongside the human can know). By default only ``(s, a)`` are used, so labels carried by test
        data can be compared against the prediction honestly; pass ``use_labels`` /
        ``use_changepoints`` to condition on them.
        """
        self._check_fitted()
        return self._decode(data, method, use_labels=use_labels, use_changepoints=use_changepoints)

    def score(self, data: Trajectories, per_step: bool = False) -> float:
        """``ln p(data)`` under ``model_`` (latent states marginalised, labels and
        change-points ignored, ``T_s`` terms included); with ``per_step=True`` the mean
        per-step predictive log-likelihood of the actions instead,
        ``mean_t ln p(a_t | s_0..t, a_0..t-1)`` over every step of every trace (``T_s``
        terms left out: the human's actions only). That mean is ``sum_i ln Z_i / T`` of the
        forward pass, so it costs one forward-backward call."""
        self._check_fitted()
        if not isinstance(per_step, (bool, np.bool_)):
            raise InvalidConfigError(f"per_step: expected True or False, got {per_step!r}")
        if not per_step:
            return self.model_.log_likelihood(data)
        from .inference import forward_backward

        self._check_data(data)
        res = forward_backward(data.without_labels().with_changepoints(None, None),
                               *self._logs(), return_gamma=False)
        return float(np.sum(res.log_normalizer) / data.n_steps)

    def log_predictive(self, data: Trajectories) -> np.ndarray:
        """``ln p(a_t | s_0..t, a_0..t-1)`` under ``model_`` at every step, shape ``(T,)``
        (latent states marginalised by the forward filter; labels, change-points and ``T_s``
        left out). Its mean is ``score(data, per_step=True)``."""
        return self._filtered(data).log_predictive

    def predict_action_proba(self, data: Trajectories) -> np.ndarray:
        """The one-step predictive distribution of the action, ``p(a_t = a | s_0..t,
        a_0..t-1)``, shape ``(T, A)``: the filter's prediction of ``x_t`` (before ``a_t``)
        mixed over ``pi(. | s_t, x_t)``. Rows sum to 1."""
        res = self._filtered(data)
        pi = np.asarray(self.model_.pi)
        return np.einsum("tk,tka->ta", res.predicted, pi[:, data.s, :].transpose(1, 0, 2))

    def _filtered(self, data: Trajectories):
        from .inference import forward_filter

        self._check_fitted()
        self._check_data(data)
        return forward_filter(data.without_labels().with_changepoints(None, None),
                              *self._logs())

    def _logs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = self.model_
        with np.errstate(divide="ignore"):
            return np.log(m.b_x), np.log(m.T_x), np.log(m.pi)

    def _check_data(self, data: Trajectories) -> None:
        if not isinstance(data, Trajectories):
            raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got "
                                   f"{type(data).__name__}")
        data.check_against(self.model_.n_states, self.model_.n_actions)


_TAILS = (None, "infer", "trim")


def _handle_tail(data: Trajectories, how: str | None) -> tuple[Trajectories, str | None, int]:
    """Traces labelled on a non-empty prefix and unlabelled after it: trim or keep them
    (see ``unlabelled_tail``); returns ``(data to fit, what was done, steps trimmed)``."""
    if data.x is None:
        return data, None, 0
    known = data.x >= 0
    n_known = np.add.reduceat(known.astype(np.int64), data.offsets[:-1])
    # labels form a prefix of the trace iff the first n_known steps are the labelled ones
    pos = np.arange(data.n_steps) - np.repeat(data.offsets[:-1], data.lengths)
    prefix = np.add.reduceat((known & (pos < np.repeat(n_known, data.lengths))).astype(
        np.int64), data.offsets[:-1]) == n_known
    tails = prefix & (n_known > 0) & (n_known < data.lengths)
    if not np.any(tails):
        return data, None, 0
    n_tail = int(np.sum(data.lengths[tails] - n_known[tails]))
    if how == "trim":
        keep = ~np.repeat(tails, data.lengths) | known
        new_len = np.where(tails, n_known, data.lengths)
        offsets = np.concatenate([[0], np.cumsum(new_len)])
        c = None
        if data.c is not None:
            c = data.c[keep].copy()
            c[offsets[1:] - 1] = -1
        return Trajectories(data.s[keep], data.a[keep], offsets, data.x[keep], c,
                            data.p_c), "trim", n_tail
    all_tail = bool(np.all(tails | (n_known == data.lengths)))
    if how is None and all_tail:
        warnings.warn(
            f"AMMLearner: {int(tails.sum())} of {data.n_traces} traces end in unlabelled "
            f"steps ({n_tail} steps in all); they are inferred with the labels clamped, so "
            "this fit runs VI iterations (semi-supervised) instead of one exact supervised "
            "step. Pass unlabelled_tail='trim' to drop those steps, or 'infer' to keep them "
            "without this warning.", UserWarning, stacklevel=3)
    return data, "infer", 0
