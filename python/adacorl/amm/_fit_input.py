"""Boundary checks shared by the AMM learners' ``fit`` (data, T_s, random_state)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_allocation, probability_table
from ..errors import InvalidConfigError, InvalidDataError, InvalidModelError
from .data import Trajectories

__all__ = ["check_fit_input", "rng_of"]


def check_fit_input(data: Any, T_s: Any, n_latent: int | None) -> np.ndarray:
    """Validate ``data`` against ``T_s`` (shape ``(S, A, S)``, rows sum to 1) and ``n_latent``.

    Returns a float64 copy of ``T_s``. Raises :class:`InvalidDataError` for a non-Trajectories
    ``data``, states/actions outside ``T_s``'s ``S``/``A``, or labels ``>= n_latent``;
    :class:`InvalidModelError` for a malformed ``T_s``.
    """
    if not isinstance(data, Trajectories):
        raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got {type(data).__name__}")
    # A private copy: models built from it freeze their arrays, the caller's must stay writable.
    arr = probability_table("T_s", T_s, (None, None, None), error=InvalidModelError).copy()
    if arr.shape[2] != arr.shape[0]:
        raise InvalidModelError(f"T_s: expected shape (S, A, S), got {arr.shape}")
    S, A = arr.shape[0], arr.shape[1]
    if int(data.s.max()) >= S:
        raise InvalidDataError(f"s: state {int(data.s.max())} in data is outside T_s's S = {S}")
    if int(data.a.max()) >= A:
        raise InvalidDataError(f"a: action {int(data.a.max())} in data is outside T_s's A = {A}")
    if n_latent is not None:
        # The largest tables a fit holds: T_x (K, S, A, K) with its posterior, pi, and the
        # per-step marginals of the E-step.
        entries = 3 * n_latent * n_latent * S * A + 3 * n_latent * S * A + \
            4 * n_latent * data.n_steps
        check_allocation("n_latent", f"a fit with K = {n_latent}, S = {S}, A = {A} over "
                         f"{data.n_steps} steps", 8 * entries)
    if n_latent is not None and data.x is not None and int(data.x.max()) >= n_latent:
        raise InvalidDataError(
            f"x: label {int(data.x.max())} in data is outside [0, n_latent = {n_latent})"
        )
    return arr


def rng_of(random_state: Any) -> np.random.Generator:
    """A numpy Generator from None, an int >= 0 or a Generator (used as is)."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None:
        return np.random.default_rng()
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        if random_state < 0:
            raise InvalidConfigError(f"random_state: must be >= 0, got {random_state}")
        return np.random.default_rng(int(random_state))
    raise InvalidConfigError(
        f"random_state: expected None, an int or a numpy Generator, got {random_state!r}"
    )
