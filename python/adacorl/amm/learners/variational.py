"""``AMMLearner``: mean-field VI for the Bayesian AMM and the iAMM (thesis Alg. 4.1, Sec. 4.3-4.4.3).

One estimator covers every parametric variant of Table 4.1; what is learned follows from
what the data carries:

* no labels -> unsupervised VI (Sec. 4.4.3);
* labels on every step of every trace -> supervised (Sec. 4.5): the counts are exact, so a
  single global update gives the exact posterior ``prior + counts`` (no E-step);
* labels on some traces/steps -> semi-supervised (Sec. 4.6.1): labelled traces contribute
  exact counts, the others are inferred with labels clamped;
* change-points ``data.c`` with confidence ``data.p_c`` -> the likelihood of Eq. 4.30 enters
  the messages (Eq. 4.31-4.33) in the Rust forward-backward.

Each iteration does the local step (the E-step, :class:`adacorl.amm.estep.LocalStep`),
records the ELBO of the current global factors, then the global update of the prior family
(:mod:`adacorl.amm.priors`: the Dirichlet prior of the Bayesian AMM, or the HDP prior of the
iAMM with ``truncation=K``, whose ``beta*`` moves too). The iAMM adds merge moves after VI
(:mod:`adacorl.amm.learners.merge`).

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

from ..._validate import positive_float, positive_int
from ...errors import InvalidConfigError
from ..counts import log_T_s_total
from ..data import Trajectories
from ..estep import LocalStep
from ..init import INITS, kmeans_posterior
from ..posterior import DirichletPosterior, check_kappa, tx_shape
from ..priors import PriorFamily, check_latent, make_family
from ..specs import check_constraints, resolve_constraints
from ..vi import global_update
from .base import ELBO_RTOL, BaseLearner, FitSetup
from .gibbs import run_chain, sample_dirichlet_rows
from .merge import VIRun, merge_states

__all__ = ["AMMLearner", "ELBO_RTOL"]


class AMMLearner(BaseLearner):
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
    init : ``"kmeans"`` (default: ``lambda = prior + counts`` of a k-means clustering of
        windowed state/action histograms, labelled steps kept;
        :func:`adacorl.amm.init.kmeans_posterior`; on the sandwich task it ends VI at a higher
        ELBO than a random start in 10 of 10 trials and in ~60 instead of ~210 iterations,
        benchmarks/RESULTS.md "AMM initialisation"), ``"random"`` (``lambda = prior +
        labelled counts + random counts`` of the data's size from a seeded Generator) or
        ``"gibbs"`` (``lambda = prior + counts`` of the last
        sample of a ``gibbs_iter``-sweep blocked Gibbs chain, Alg. 4.2).
    tx_depends_on : factors the next latent state depends on (PS4), a subset of
        ``("x", "s", "a")``; dropped factors become size-1 axes of ``T_x``.
    constraints : ``None``, a :class:`adacorl.amm.constraints.ConstraintSet` (C1-C4), a list
        of :mod:`adacorl.amm.specs` PS1-PS4 / constraints, a :data:`adacorl.amm.vi.RowSolver`
        callable, or an object with a ``row_solver`` attribute holding one (CVI, Eq. 4.34); it
        replaces the closed-form global update for the rows it constrains. A PS4 sets
        ``tx_depends_on``.
    truncation, gamma, beta : the nonparametric iAMM (give ``truncation=K`` and leave
        ``n_latent=None``; :mod:`adacorl.amm.priors`): HDP prior truncated at ``K`` with stick
        concentration ``gamma`` (> 0) and DP concentration ``alpha`` (one number > 0);
        ``beta=None`` learns the point estimate ``beta*``, an array holds it fixed. Fitted
        extras: ``beta_``, ``occupancy_``, ``used_states_``, ``n_used_``.
    kappa : sticky self-transition mass (>= 0, default 0; Fox et al. 2011): the prior of
        every ``T_x`` row ``(x, s, a)`` becomes ``alpha + kappa e_x`` (iAMM: ``alpha beta +
        kappa e_x``), so latent states persist a priori. Useful when ``T_x`` depends on
        ``(x, s, a)`` and most rows are seen once or never (:mod:`adacorl.amm.priors`);
        needs ``"x"`` in ``tx_depends_on``.
    merge_moves : iAMM only: after VI converges, try merging duplicated latent states and
        keep a merge when it raises the ELBO (:func:`adacorl.amm.learners.merge.merge_states`).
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
                 max_iter: int = 300, tol: float = 1e-6, n_init: int = 1, init: str = "kmeans",
                 gibbs_iter: int = 50, init_iter: int | None = None,
                 tx_depends_on=("x", "s", "a"), constraints=None,
                 truncation: int | None = None, gamma: float = 1.0, beta=None, kappa: float = 0.0,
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
        self.kappa = kappa
        self.merge_moves = merge_moves
        self.unlabelled_tail = unlabelled_tail
        self.random_state = random_state
        self.verbose = verbose
        self.callback = callback

    _supports_start = True

    def __repr__(self) -> str:
        return f"AMMLearner(n_latent={self.n_latent!r}, init={self.init!r}, n_init={self.n_init!r})"

    # ------------------------------------------------------------------ step 1: setup
    def _check_config(self) -> int:
        K = check_latent(self.n_latent, self.truncation, self.gamma, self.alpha)
        self._check_max_iter()
        positive_float("tol", self.tol, allow_zero=True)
        positive_int("n_init", self.n_init)
        positive_int("gibbs_iter", self.gibbs_iter)
        self._check_verbose()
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
        check_kappa(self.kappa, self.tx_depends_on)
        check_constraints(self.constraints)
        return K

    def _check_max_iter(self) -> None:
        """Batch VI: ``max_iter`` caps the iterations of every start (an int >= 1)."""
        positive_int("max_iter", self.max_iter)

    def _setup(self, data: Any, T_s: Any, n_states: Any, n_actions: Any) -> FitSetup:
        setup = super()._setup(data, T_s, n_states, n_actions)
        setup.data, self.unlabelled_tail_, self.n_trimmed_steps_ = _handle_tail(
            setup.data, self.unlabelled_tail)
        self._bind_constraints(setup)
        return setup

    def _bind_constraints(self, setup: FitSetup) -> None:
        """C1-C4 / PS1-PS4 bound to the sizes (the LP feasibility check happens here, before
        any optimisation, CVI Sec. 4.7); sets ``row_solver_`` and ``tx_depends_on_``."""
        setup.solver, setup.tx_depends_on = resolve_constraints(
            self.constraints, setup.K, setup.n_states, setup.n_actions, self.tx_depends_on)
        self.tx_depends_on_ = setup.tx_depends_on
        self.row_solver_ = setup.solver

    def _family(self, setup: FitSetup) -> PriorFamily:
        """A fresh prior family (iAMM: ``beta*`` restarts from the GEM mean)."""
        return make_family(setup.K, setup.n_states, setup.n_actions, setup.tx_depends_on,
                           alpha=self.alpha, rho=self.rho, truncation=self.truncation,
                           gamma=self.gamma, beta=self.beta, kappa=self.kappa)

    # ------------------------------------------------------------------ step 2: VI
    def _infer(self, setup: FitSetup) -> tuple[VIRun, LocalStep]:
        data, solver = setup.data, setup.solver
        plan = LocalStep(data, {name: lam.shape for name, lam in self._family(setup).prior.items()})
        log_ts = log_T_s_total(data, setup.T_s) if self.T_s_given_ else 0.0
        best: VIRun | None = None
        best_run = 0
        n_runs = self.n_init if plan.needs_inference else 1  # supervised: one exact answer
        if setup.start is not None:  # a warm start is one start
            n_runs = 1
        short = self.init_iter if n_runs > 1 and self.init_iter is not None else None
        for run in range(n_runs):
            family = self._family(setup)
            lam0 = self._initial(plan, family.prior, setup)
            if solver is not None and plan.needs_inference:
                # CVI: start from the feasible posterior closest to the initial one (Eq. 4.34
                # with e = lambda0), so every recorded ELBO is that of a feasible posterior
                # (a warm start from a constrained fit may sit below the prior: clipped)
                lam0 = global_update(family.prior, {n: np.maximum(getattr(lam0, n) - p, 0.0)
                                                    for n, p in family.prior.items()}, solver)
            result = self._run_vi(plan, VIRun(lam0, [], False, family), solver, log_ts, run,
                                  short)
            if short is None:
                result = self._after_vi(plan, result, solver, log_ts, run)
            if best is None or result.elbos[-1] > best.elbos[-1]:
                best, best_run = result, run
        if short is not None and not best.converged and short < self.max_iter:
            # Continue the best short run; its first ELBO repeats the last one recorded.
            more = self._run_vi(plan, best, solver, log_ts, best_run, self.max_iter - short + 1)
            best = self._after_vi(plan, VIRun(more.posterior, list(best.elbos) + more.elbos[1:],
                                              more.converged, more.family),
                                  solver, log_ts, best_run)
        return best, plan

    def _initial(self, plan: LocalStep, prior: DirichletPosterior,
                 setup: FitSetup) -> DirichletPosterior:
        if not plan.needs_inference:
            return prior
        if setup.start is not None:
            return _check_start(setup.start, prior)
        rng = setup.rng
        if self.init == "kmeans":
            return kmeans_posterior(prior, setup.data, rng)
        if self.init == "gibbs":
            return run_chain(setup.data, setup.T_s, prior, rng, 1, self.gibbs_iter - 1).posterior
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

    def _run_vi(self, plan: LocalStep, start: VIRun, solver: Any, log_ts: float, run: int,
                max_iter: int | None = None) -> VIRun:
        """VI iterations from ``start.posterior`` (Alg. 4.1): E-step, ELBO, global step."""
        family, lam = start.family, start.posterior
        if not plan.needs_inference:  # Sec. 4.5: exact counts, one global step is exact
            lam = family.update(None, plan.labelled_counts, solver)
            value = family.elbo(plan.labelled_log_z(family.expected_log(lam)) + log_ts, lam)
            self._say(run, 1, value, None)
            return VIRun(lam, [value], True, family)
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
                                  f"iteration {it + 1}", RuntimeWarning, stacklevel=4)
                    warned = True
            elbos.append(value)
            self._say(run, it + 1, value, change)
            if change is not None and abs(change) < self.tol:
                return VIRun(lam, elbos, True, family)
            if it + 1 < max_iter:
                lam = family.update(lam, local.counts, solver)
        return VIRun(lam, elbos, False, family)

    def _after_vi(self, plan: LocalStep, result: VIRun, solver: Any, log_ts: float,
                  run: int) -> VIRun:
        """The iAMM's merge moves (a no-op for the Bayesian AMM, or without inference)."""
        if not (result.family.nonparametric and plan.needs_inference and self.merge_moves):
            return result
        return merge_states(result, plan, solver, log_ts,
                            lambda start: self._run_vi(plan, start, solver, log_ts, run))

    def _say(self, run: int, it: int, value: float, change: float | None) -> None:
        if self.callback is not None:
            self.callback(run, it, value, change)
        if self.verbose:
            extra = "" if change is None else f"  rel. change {change:+.3e}"
            print(f"AMMLearner init {run + 1}/{self.n_init} iter {it}: ELBO {value:.8g}{extra}",
                  flush=True)

    # ------------------------------------------------------------------ step 3: results
    def _set_fitted(self, setup: FitSetup, result: tuple[VIRun, LocalStep]) -> None:
        best, plan = result
        family, posterior = best.family, best.posterior
        self.prior_ = family.prior
        self.posterior_ = posterior
        self.elbo_ = np.asarray(best.elbos)
        self.n_iter_ = len(best.elbos)
        self.converged_ = best.converged
        self.model_ = posterior.mean(setup.T_s)
        self.n_latent_ = setup.K
        self.labels_ = self._decode(setup.full_data, "viterbi", use_labels=True,
                                    use_changepoints=True)
        occupancy = (plan(family.expected_log(posterior)).counts["pi"].sum(axis=(1, 2))
                     if family.nonparametric else None)
        for name, value in family.fitted(occupancy).items():
            setattr(self, name, value)


_TAILS = (None, "infer", "trim")


def _check_start(start, prior: DirichletPosterior) -> DirichletPosterior:
    """``fit(..., init=start)``: a posterior of the prior's shapes."""
    if not isinstance(start, DirichletPosterior):
        raise InvalidConfigError(f"init: expected a DirichletPosterior (e.g. a fitted "
                                 f"learner's posterior_), got {type(start).__name__}")
    for name, lam in prior.items():
        got = getattr(start, name).shape
        if got != lam.shape:
            raise InvalidConfigError(f"init: {name} has shape {got}, this fit needs {lam.shape}")
    return start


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
