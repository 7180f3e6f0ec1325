"""The Agent Markov Model (thesis Sec. 4.1.2, Eq. 4.2).

Parameters follow DESIGN.md's index order, outcome last:

* ``b_x[x]``            initial latent distribution, shape ``(K,)``
* ``T_x[x, s, a, x2]``  latent transition ``T_x(x_{t+1} | x_t, s_t, a_t)``, shape
  ``(K|1, S|1, A|1, K)``; size-1 axes broadcast (PS4: the next latent state depends only on
  the kept features)
* ``T_s[s, a, s2]``     known-state transition, shape ``(S, A, S)``
* ``pi[x, s, a]``       policy ``pi(a | s, x)``, shape ``(K, S, A)``
* ``b_s[s]``            optional initial known-state distribution used by :meth:`sample`
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write
from .._readers import existing_file, short
from .._validate import positive_int, probability_table, seed_of
from ..errors import InvalidConfigError, InvalidDataError, InvalidModelError
from .data import Trajectories
from ._sizes import PiSizes

__all__ = ["AgentMarkovModel"]


def _log(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(p)


@dataclass(frozen=True, eq=False)
class AgentMarkovModel(PiSizes):
    """An AMM ``(X, S, A, b_x, T_x, T_s, pi)``; validated on construction (rows sum to 1)."""

    b_x: np.ndarray
    T_x: np.ndarray
    T_s: np.ndarray
    pi: np.ndarray
    b_s: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        T_s = probability_table("T_s", self.T_s, (None, None, None))
        S, A = T_s.shape[0], T_s.shape[1]
        if T_s.shape[2] != S:
            raise InvalidModelError(f"T_s: expected shape (S, A, S), got {T_s.shape}")
        pi = probability_table("pi", self.pi, (None, S, A))
        K = pi.shape[0]
        b_x = probability_table("b_x", self.b_x, (K,))
        T_x = probability_table("T_x", self.T_x, (None, None, None, K))
        for axis, (got, full, what) in enumerate(zip(T_x.shape[:3], (K, S, A), ("K", "S", "A"))):
            if got not in (1, full):
                raise InvalidModelError(
                    f"T_x: axis {axis} has size {got}; expected 1 or {what} = {full} "
                    f"(shape must be (K|1, S|1, A|1, K), got {T_x.shape})"
                )
        b_s = None if self.b_s is None else probability_table("b_s", self.b_s, (S,))
        for name, arr in (("b_x", b_x), ("T_x", T_x), ("T_s", T_s), ("pi", pi), ("b_s", b_s)):
            if arr is not None:
                arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # sizes n_latent / n_states / n_actions: PiSizes

    def T_x_full(self) -> np.ndarray:
        """``T_x`` broadcast to the full shape ``(K, S, A, K)``."""
        K, S, A = self.n_latent, self.n_states, self.n_actions
        return np.broadcast_to(self.T_x, (K, S, A, K))

    def __repr__(self) -> str:
        return (f"AgentMarkovModel(K={self.n_latent}, S={self.n_states}, A={self.n_actions}, "
                f"T_x shape={self.T_x.shape})")

    # ------------------------------------------------------------------ generative use
    def sample(self, n_traces: int, length: int, seed: int | None = None,
               s0: int | np.ndarray | None = None) -> Trajectories:
        """Draw ``n_traces`` traces of ``length`` steps each, with their true labels ``x``.

        ``s0`` fixes the initial known state (an int) or gives its distribution (shape
        ``(S,)``); by default ``b_s`` is used, or the uniform distribution when it is None.
        Runs in Rust (``_core.amm_sample``); the same seed gives the same traces.
        """
        from .. import _core

        n_traces = positive_int("n_traces", n_traces)
        length = positive_int("length", length)
        S = self.n_states
        if s0 is None:
            b_s = self.b_s if self.b_s is not None else np.full(S, 1.0 / S)
        elif isinstance(s0, (int, np.integer)) and not isinstance(s0, bool):
            if not 0 <= s0 < S:
                raise InvalidConfigError(f"s0: state {s0} outside [0, {S})")
            b_s = np.zeros(S)
            b_s[int(s0)] = 1.0
        else:
            b_s = probability_table("s0", s0, (S,), error=InvalidConfigError)
        s, a, x = _core.amm_sample(
            np.ascontiguousarray(self.b_x), np.ascontiguousarray(self.T_x),
            np.ascontiguousarray(self.T_s), np.ascontiguousarray(self.pi),
            np.ascontiguousarray(b_s), n_traces, length, seed_of(seed),
        )
        offsets = np.arange(n_traces + 1, dtype=np.int64) * length
        return Trajectories(s, a, offsets, x=x)

    def log_likelihood_per_trace(self, data: Trajectories) -> np.ndarray:
        """``log p(s_{1:N}, a_{0:N} | s_0, model)`` per trace, shape ``(I,)``, marginalising x.

        Labels and change-points in ``data`` are ignored (this scores the behaviour itself);
        ``T_s`` terms are included (Eq. 4.8).
        """
        from .inference import forward_backward

        if not isinstance(data, Trajectories):
            raise InvalidDataError(f"data: expected Trajectories, got {type(data).__name__}")
        data.check_against(self.n_states, self.n_actions)
        res = forward_backward(
            data.without_labels().with_changepoints(None, None),
            _log(self.b_x), _log(self.T_x), _log(self.pi), return_gamma=False,
        )
        return res.log_normalizer + self._log_T_s_per_trace(data)

    def log_likelihood(self, data: Trajectories) -> float:
        """Total log-likelihood of ``data`` (sum of :meth:`log_likelihood_per_trace`)."""
        return float(np.sum(self.log_likelihood_per_trace(data)))

    def _log_T_s_per_trace(self, data: Trajectories) -> np.ndarray:
        """Sum over each trace of ``log T_s(s_{t+1} | s_t, a_t)``, shape ``(I,)``."""
        T = data.n_steps
        nxt = np.ones(T, dtype=bool)
        nxt[data.offsets[1:] - 1] = False  # last step of each trace has no successor
        idx = np.flatnonzero(nxt)
        with np.errstate(divide="ignore"):
            terms = np.log(self.T_s[data.s[idx], data.a[idx], data.s[idx + 1]])
        per_step = np.zeros(T)
        per_step[idx] = terms
        return np.add.reduceat(per_step, data.offsets[:-1])

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write the parameters atomically to an ``.npz`` file."""
        arrays = {"b_x": self.b_x, "T_x": self.T_x, "T_s": self.T_s, "pi": self.pi}
        if self.b_s is not None:
            arrays["b_s"] = self.b_s

        def _w(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)

        return atomic_write(path, _w)

    @classmethod
    def load(cls, path: str | Path) -> "AgentMarkovModel":
        """Read a model written by :meth:`save`. A missing, truncated or foreign file, a
        missing array or one that is not numeric raises :class:`InvalidDataError` naming the
        file and the array; arrays that do not form a model raise
        :class:`InvalidModelError` naming the file and the parameter."""
        import zipfile
        import zlib

        p = existing_file(path, ".npz model file")
        read_errors = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile,
                       zlib.error, NotImplementedError)
        try:
            with open(p, "rb") as fh:
                magic = fh.read(6)
            if magic == b"\x93NUMPY":
                raise InvalidDataError(f"{p}: holds a single .npy array, not an .npz model "
                                       f"file (arrays {', '.join(_ARRAYS)})")
            if magic[:4] not in (b"PK\x03\x04", b"PK\x05\x06"):
                raise InvalidDataError(f"{p}: not an .npz model file (no zip header: the file "
                                       f"starts with {magic!r})")
            z = np.load(p, allow_pickle=False)
        except read_errors as exc:
            if isinstance(exc, InvalidDataError):
                raise
            raise InvalidDataError(f"{p}: not a readable .npz model file ({short(exc)})") from None
        arrays: dict[str, np.ndarray | None] = {}
        with z:
            for name in _ARRAYS + ("b_s",):
                if name not in z.files:
                    if name == "b_s":
                        arrays[name] = None
                        continue
                    raise InvalidDataError(f"{p}: array {name!r} is missing (the file holds "
                                           f"{sorted(z.files)})")
                try:
                    arr = z[name]
                except read_errors as exc:
                    if "allow_pickle" in str(exc):
                        raise InvalidDataError(f"{p}: array {name!r} holds Python objects "
                                               "(pickled data), which adacorl does not load; "
                                               "expected numbers") from None
                    raise InvalidDataError(f"{p}: array {name!r} cannot be read "
                                           f"({short(exc)})") from None
                if arr.dtype.kind not in "fiu":
                    raise InvalidDataError(f"{p}: array {name!r} has dtype {arr.dtype}, "
                                           "expected numbers")
                arrays[name] = arr
        try:
            return cls(**arrays)
        except InvalidModelError as exc:
            raise InvalidModelError(f"{p}: {exc}") from None


_ARRAYS = ("b_x", "T_x", "T_s", "pi")
