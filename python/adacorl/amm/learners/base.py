"""The one base of the AMM learners: options, the ``fit`` template, and using a fit.

``fit(data, T_s)`` is the same three steps for every learner (scikit-learn style: options in
``__init__``, ``fit`` returns self, fitted attributes end in ``_``):

1. :meth:`BaseLearner._setup` -- check the options and the data once, resolve ``T_s`` (or a
   uniform placeholder when it is left out), bind constraints to the sizes (CVI's LP
   feasibility check happens here, before any optimisation): a :class:`FitSetup`;
2. :meth:`BaseLearner._infer` -- the variant's inference (VI, SVI, Gibbs), returning what it
   found;
3. :meth:`BaseLearner._set_fitted` -- the fitted attributes.

Variants override steps, never ``fit`` itself: :class:`~.variational.AMMLearner` (VI for the
Bayesian AMM and the iAMM, Alg. 4.1), :class:`~.stochastic.StochasticAMMLearner` (SVI,
Eq. 4.21) and :class:`~.gibbs.GibbsSampler` (Alg. 4.2). Decoding and scoring a fitted
``model_`` (:meth:`predict`, :meth:`score`, ...) are shared.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._validate import positive_int
from ...errors import InvalidConfigError, InvalidDataError
from .._fit_input import check_fit_input, rng_of
from ..data import Trajectories
from ..model import AgentMarkovModel
from ..vi import RowSolver, resolve_T_s

__all__ = ["BaseLearner", "FitSetup", "ELBO_RTOL"]

ELBO_RTOL = 1e-9
"""Relative ELBO decrease treated as float noise (forward-backward sums of ~10^4 log terms
lose ~1e-12 relative); a larger decrease means a bug or a row solver that does not
maximise, and is reported once per fit with a ``RuntimeWarning``."""


@dataclass
class FitSetup:
    """What every inference step starts from: the data to fit (``data``; ``full_data`` as
    given, for decoding), ``T_s (S, A, S)`` checked against it, ``K`` latent states, the
    seeded Generator, the row solver (CVI) or None and the ``T_x`` tying used."""

    data: Any
    full_data: Any
    T_s: np.ndarray
    K: int
    rng: np.random.Generator
    solver: RowSolver | None = None
    tx_depends_on: tuple[str, ...] = ("x", "s", "a")
    start: Any = None  # a DirichletPosterior to start from (fit(..., init=...)), or None

    @property
    def n_states(self) -> int:
        return int(self.T_s.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.T_s.shape[1])


class BaseLearner(ABC):
    """Base of the AMM learners (module doc). A subclass lists its options as keyword
    arguments of ``__init__`` (stored under the same names) and overrides
    :meth:`_check_config`, :meth:`_infer` and :meth:`_set_fitted` (and :meth:`_setup` when
    it reads data differently)."""

    # ------------------------------------------------------------------ options
    @classmethod
    def _param_names(cls) -> tuple[str, ...]:
        names: list[str] = []
        for klass in reversed(cls.__mro__):
            init = klass.__dict__.get("__init__")
            if init is None or klass is object:
                continue
            for p in inspect.signature(init).parameters.values():
                if p.name != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) \
                        and p.name not in names:
                    names.append(p.name)
        return tuple(names)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> "BaseLearner":
        names = self._param_names()
        for name, value in params.items():
            if name not in names:
                raise InvalidConfigError(f"{name}: not a parameter of {type(self).__name__}")
            setattr(self, name, value)
        return self

    def _check_verbose(self) -> None:
        v = self.verbose
        positive_int("verbose", int(v) if isinstance(v, bool) else v, minimum=0)

    @abstractmethod
    def _check_config(self) -> int:
        """Validate the options; return ``K``."""

    # ------------------------------------------------------------------ the fit template
    _supports_start = False  # True where _infer can start from fit(..., init=posterior)

    def fit(self, data: Trajectories, T_s: np.ndarray | None = None, *,
            n_states: int | None = None, n_actions: int | None = None,
            init: Any = None) -> "BaseLearner":
        """Learn from ``data`` given the known-state dynamics ``T_s (S, A, S)``.

        ``T_s`` may be left out (it cannot change what is learned: it multiplies every latent
        path of a trace by the same factor); the sizes then come from ``n_states`` and
        ``n_actions``, which must cover ``data``, ``model_.T_s`` is a uniform placeholder and
        the reported ELBOs / log-likelihoods leave out the constant ``T_s`` term
        (``T_s_given_`` is False).

        ``init``: a :class:`~adacorl.amm.posterior.DirichletPosterior` of this model's shapes
        to start the inference from instead of the ``init`` option (a warm start: refit after
        adding labels from the last fit's ``posterior_``; one start, whatever ``n_init``).
        """
        if init is not None and not self._supports_start:
            raise InvalidConfigError(f"init: {type(self).__name__} cannot start from a "
                                     "posterior; leave init out")
        setup = self._setup(data, T_s, n_states, n_actions)
        setup.start = init
        result = self._infer(setup)
        self._set_fitted(setup, result)
        return self

    def _setup(self, data: Any, T_s: Any, n_states: Any, n_actions: Any) -> FitSetup:
        K = self._check_config()
        self.T_s_given_ = T_s is not None
        T_s = check_fit_input(data, resolve_T_s(data, T_s, n_states, n_actions), K)
        return FitSetup(data, data, T_s, K, rng_of(self.random_state),
                        tx_depends_on=tuple(self.tx_depends_on))

    @abstractmethod
    def _infer(self, setup: FitSetup) -> Any:
        """Run the variant's inference on the prepared fit."""

    @abstractmethod
    def _set_fitted(self, setup: FitSetup, result: Any) -> None:
        """Store the variant's fitted attributes."""

    # ------------------------------------------------------------------ active learning
    def suggest(self, traces: Trajectories, budget: int = 1, unit: str = "trace",
                acquisition: str = "entropy", **options: Any):
        """Which ``budget`` unlabelled traces (``unit="trace"``) or segments
        (``"segment"``) of ``traces`` to label next, ranked by ``acquisition``
        (``"entropy"``, ``"eig"``, ``"density"`` or ``"random"``) under the fitted
        posterior: an :class:`adacorl.amm.active.Suggestion`. ``options``: those of
        :func:`adacorl.amm.active.suggest` (``segment_length``, ``n_samples``,
        ``diversity``, ``beta``, ``candidates``, ``random_state``)."""
        from ..active import suggest

        return suggest(self, traces, budget, unit, acquisition, **options)

    # ------------------------------------------------------------------ using the fit
    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise InvalidConfigError(f"{type(self).__name__}: call fit(data, T_s) before using "
                                     "the model")

    def _decode(self, data: Trajectories, method: str, *, use_labels: bool,
                use_changepoints: bool) -> np.ndarray:
        from ..inference import filter_decode, marginal_decode, viterbi

        m: AgentMarkovModel = self.model_
        if not isinstance(data, Trajectories):
            raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got {type(data).__name__}")
        data.check_against(m.n_states, m.n_actions, m.n_latent if use_labels else None)
        logs = self._logs()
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
        acting alongside the human can know). By default only ``(s, a)`` are used, so labels
        carried by test data can be compared against the prediction honestly; pass
        ``use_labels`` / ``use_changepoints`` to condition on them.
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
        from ..inference import forward_backward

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
        from ..inference import forward_filter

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
