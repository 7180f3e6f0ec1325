"""Dirichlet posteriors (and priors) over the AMM parameters (thesis Sec. 4.4.1, 4.4.3).

A :class:`DirichletPosterior` holds one Dirichlet parameter vector ``lambda`` per row of each
parameter, in the index order of :mod:`adacorl.amm.model` (outcome last):

* ``b_x``  shape ``(K,)``               -- ``q(b_x) = Dir(b_x)``                 (Eq. 4.25)
* ``T_x``  shape ``(Kx, Sx, Ax, K)``    -- ``q(T_x(.|x,s,a)) = Dir(T_x[x,s,a])`` (Eq. 4.15, 4.26)
* ``pi``   shape ``(K, S, A)``          -- ``q(pi(.|s,x)) = Dir(pi[x,s])``       (Eq. 4.27)

Size-1 axes of ``T_x`` tie rows (PS4 feature selection, DESIGN.md). The prior of the
Bayesian AMM is the same object (built by :func:`make_prior`), so ``global_update(prior,
counts)`` maps one posterior to the next.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Iterable, Mapping

import numpy as np
from scipy.special import digamma, gammaln

from .._validate import positive_array, positive_float
from ..errors import InvalidConfigError, InvalidModelError
from ._sizes import PiSizes
from .model import AgentMarkovModel

__all__ = ["DirichletPosterior", "make_prior", "tx_shape", "PARAM_NAMES"]

PARAM_NAMES = ("b_x", "T_x", "pi")
_FACTORS = ("x", "s", "a")
# Dirichlet concentrations a prior may take: far outside any useful prior, and inside what
# digamma / gammaln of sums over rows stay finite for (5e-324 or 1e305 gave inf and NaN).
CONCENTRATION_RANGE = (1e-12, 1e12)


def _expected_log(lam: np.ndarray) -> np.ndarray:
    """``E[ln theta] = psi(lambda) - psi(sum lambda)`` along the last axis (Dirichlet)."""
    return digamma(lam) - digamma(lam.sum(axis=-1, keepdims=True))


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class DirichletPosterior(PiSizes):
    """Dirichlet parameters ``b_x (K,)``, ``T_x (Kx, Sx, Ax, K)``, ``pi (K, S, A)``; all > 0."""

    b_x: np.ndarray
    T_x: np.ndarray
    pi: np.ndarray

    def __post_init__(self) -> None:
        arrays = {}
        for name in PARAM_NAMES:
            try:
                arr = np.array(getattr(self, name), dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InvalidModelError(f"{name}: cannot be read as a float array ({exc})") from None
            if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise InvalidModelError(
                    f"{name}: Dirichlet parameters must be finite and > 0 "
                    f"(min {np.nanmin(arr) if arr.size else 'n/a'}, shape {arr.shape})"
                )
            arrays[name] = arr
        b_x, T_x, pi = arrays["b_x"], arrays["T_x"], arrays["pi"]
        if b_x.ndim != 1 or pi.ndim != 3 or pi.shape[0] != b_x.shape[0]:
            raise InvalidModelError(
                f"pi: expected shape (K, S, A) with K = len(b_x) = {b_x.shape[0]}, got {pi.shape}"
            )
        K, S, A = pi.shape
        if T_x.ndim != 4 or T_x.shape[3] != K or any(
            got not in (1, full) for got, full in zip(T_x.shape[:3], (K, S, A))
        ):
            raise InvalidModelError(
                f"T_x: expected shape (K|1, S|1, A|1, K) = ({K}|1, {S}|1, {A}|1, {K}), got {T_x.shape}"
            )
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # sizes n_latent / n_states / n_actions: PiSizes

    def __repr__(self) -> str:
        return (f"DirichletPosterior(K={self.n_latent}, S={self.n_states}, A={self.n_actions}, "
                f"T_x shape={self.T_x.shape})")

    def items(self) -> Iterable[tuple[str, np.ndarray]]:
        """``(name, lambda)`` for ``b_x``, ``T_x``, ``pi`` in that order."""
        return ((name, getattr(self, name)) for name in PARAM_NAMES)

    # ------------------------------------------------------------------ moments
    def mean(self, T_s: np.ndarray, b_s: np.ndarray | None = None) -> AgentMarkovModel:
        """The posterior-mean AMM ``lambda / sum(lambda)`` row-wise, with the known ``T_s``."""
        norm = {name: lam / lam.sum(axis=-1, keepdims=True) for name, lam in self.items()}
        return AgentMarkovModel(b_x=norm["b_x"], T_x=norm["T_x"], T_s=T_s, pi=norm["pi"], b_s=b_s)

    def expected_log(self) -> dict[str, np.ndarray]:
        """``E_q[ln theta] = psi(lambda) - psi(sum lambda)`` per parameter (same shapes).

        These are the logs of the "tilde" parameters ``exp(E_q[ln theta])`` of Eq. 4.8 that the
        E-step (forward-backward) runs on; each row sums to less than 1 (subnormalised).
        Computed once per object (the arrays are read-only) and shared with the ELBO's KL.
        """
        return dict(self._expected_log)

    def log_beta(self) -> dict[str, np.ndarray]:
        """Per-row log normaliser ``ln B(lambda) = sum ln G(lambda) - ln G(sum lambda)``
        (shape ``lambda.shape[:-1]``), computed once per object."""
        return dict(self._log_beta)

    @cached_property
    def _expected_log(self) -> dict[str, np.ndarray]:
        return {name: _frozen(_expected_log(lam)) for name, lam in self.items()}

    @cached_property
    def _log_beta(self) -> dict[str, np.ndarray]:
        return {name: _frozen(gammaln(lam).sum(axis=-1) - gammaln(lam.sum(axis=-1)))
                for name, lam in self.items()}

    def replace(self, **arrays: np.ndarray) -> "DirichletPosterior":
        """A copy with some parameters replaced."""
        kw = dict(self.items())
        kw.update(arrays)
        return DirichletPosterior(**kw)


def tx_shape(n_latent: int, n_states: int, n_actions: int,
             tx_depends_on: Iterable[str] = _FACTORS) -> tuple[int, int, int, int]:
    """Shape of ``T_x`` when the next latent state depends only on ``tx_depends_on``
    (a subset of ``("x", "s", "a")``; PS4): dropped factors become size-1 axes."""
    if isinstance(tx_depends_on, str):
        tx_depends_on = (tx_depends_on,)
    try:
        dep = tuple(tx_depends_on)
    except TypeError:
        raise InvalidConfigError(
            f"tx_depends_on: expected a subset of ('x', 's', 'a'), got {tx_depends_on!r}"
        ) from None
    bad = [d for d in dep if not isinstance(d, str) or d not in _FACTORS]
    if bad or len(set(dep)) != len(dep):
        raise InvalidConfigError(
            f"tx_depends_on: expected distinct names among ('x', 's', 'a'), got {tx_depends_on!r}"
        )
    sizes = (n_latent, n_states, n_actions)
    return tuple(n if f in dep else 1 for f, n in zip(_FACTORS, sizes)) + (n_latent,)  # type: ignore


def _split_alpha(alpha: Any) -> tuple[Any, Any]:
    """``alpha`` is one value for b_x and T_x, or a mapping ``{"b_x": ..., "T_x": ...}``."""
    if isinstance(alpha, Mapping):
        extra = set(alpha) - {"b_x", "T_x"}
        if extra or not alpha:
            raise InvalidConfigError(
                f"alpha: a mapping must have keys among 'b_x', 'T_x', got {sorted(map(str, alpha))}"
            )
        return alpha.get("b_x", 1.0), alpha.get("T_x", 1.0)
    return alpha, alpha


def check_kappa(kappa: Any, tx_depends_on: Iterable[str] = _FACTORS) -> float:
    """``kappa`` as a float >= 0; a sticky prior needs ``T_x`` rows indexed by ``x``."""
    k = positive_float("kappa", kappa, allow_zero=True)
    if k > 0 and tx_shape(2, 1, 1, tx_depends_on)[0] == 1:
        raise InvalidConfigError(
            f"kappa: a sticky prior (kappa={kappa!r} > 0) adds mass to staying in the current "
            f"latent state, so T_x must depend on 'x'; tx_depends_on={tuple(tx_depends_on)!r}"
        )
    if k > CONCENTRATION_RANGE[1]:
        raise InvalidConfigError(f"kappa: must be <= {CONCENTRATION_RANGE[1]:g}, got {kappa!r}")
    return k


def make_prior(n_latent: int, n_states: int, n_actions: int, alpha: Any = 1.0, rho: Any = 1.0,
               tx_depends_on: Iterable[str] = _FACTORS, kappa: Any = 0.0) -> DirichletPosterior:
    """The Dirichlet prior of the Bayesian AMM (Eq. 4.25-4.27) as a :class:`DirichletPosterior`.

    ``alpha`` (initial state and transitions) and ``rho`` (policy) are scalars or arrays that
    broadcast to the parameter shapes: ``alpha`` to ``(K,)`` and to ``T_x``'s shape, ``rho`` to
    ``(K, S, A)``. For different initial-state and transition priors (e.g. a sticky
    ``(K, 1, 1, K)`` transition prior) pass ``alpha={"b_x": ..., "T_x": ...}``. Every entry
    must be finite and > 0. ``kappa >= 0`` adds the sticky mass ``kappa`` to each ``T_x``
    row's own latent state (Fox et al. 2011): ``T_x`` prior ``alpha + kappa e_x``.
    """
    K, S, A = n_latent, n_states, n_actions
    shape = tx_shape(K, S, A, tx_depends_on)
    kappa = check_kappa(kappa, tx_depends_on)
    a_b, a_t = _split_alpha(alpha)
    T_x = positive_array("alpha", a_t, shape, within=CONCENTRATION_RANGE)
    if kappa > 0:
        T_x = T_x + kappa * np.eye(K)[:, None, None, :]
    return DirichletPosterior(
        b_x=positive_array("alpha", a_b, (K,), within=CONCENTRATION_RANGE),
        T_x=T_x,
        pi=positive_array("rho", rho, (K, S, A), within=CONCENTRATION_RANGE),
    )
