"""The local variational step (Eq. 4.8-4.17, 4.31-4.33) over one fixed dataset.

Traces labelled on every step need no inference (Sec. 4.5): their counts are exact and
their ``ln Z_i`` is the log-probability of the labelled path, ``sum counts * ln tilde``.
Every other trace (unlabelled, partially labelled, with or without change-points) goes to
the Rust forward-backward in one call, labels clamping and change-points weighting the
messages. :class:`LocalStep` splits the data once so each VI iteration costs one kernel call
plus a few vector operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidDataError
from .counts import changepoint_log_prob, sequence_counts
from .data import Trajectories

__all__ = ["LocalStep", "LocalResult", "trace_steps"]


def trace_steps(data: Trajectories, traces: np.ndarray) -> np.ndarray:
    """Flat step indices of ``traces`` (in order), shape ``(sum of their lengths,)``."""
    if traces.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.concatenate([np.arange(data.offsets[i], data.offsets[i + 1]) for i in traces])


@dataclass(frozen=True)
class LocalResult:
    """``log_z``: ``sum_i ln Z_i`` over all traces (T_s terms excluded); ``counts``: expected
    sufficient statistics ``{"b_x", "T_x", "pi"}`` with the parameter shapes."""

    log_z: float
    counts: dict[str, np.ndarray]


class LocalStep:
    """Split ``data`` into fully labelled traces (exact) and the rest (forward-backward).

    ``shapes`` are the parameter shapes ``{"b_x": (K,), "T_x": (Kx, Sx, Ax, K),
    "pi": (K, S, A)}``. Attributes: ``labelled`` / ``rest`` (trace indices), ``rest_data``
    (a :class:`Trajectories` or None), ``rest_steps`` (flat steps of ``rest`` in ``data``),
    ``labelled_counts`` (exact counts of the labelled traces).
    """

    def __init__(self, data: Trajectories, shapes: dict[str, tuple[int, ...]]) -> None:
        self.data = data
        self.shapes = shapes
        if data.x is None:
            full = np.zeros(data.n_traces, dtype=bool)
        else:
            missing = np.add.reduceat((data.x < 0).astype(np.int64), data.offsets[:-1])
            full = missing == 0
        self.labelled = np.flatnonzero(full)
        self.rest = np.flatnonzero(~full)
        self.rest_steps = trace_steps(data, self.rest)
        self.rest_data = data.subset(self.rest) if self.rest.size else None
        if self.labelled.size:
            lab = data.subset(self.labelled)
            self.labelled_counts = sequence_counts(lab, lab.x, shapes)
            self._labelled_cp = changepoint_log_prob(lab, lab.x)
            if not np.isfinite(self._labelled_cp):
                raise InvalidDataError(
                    "c: change-points given with p_c = 1 contradict the labels x of a fully "
                    "labelled trace (such a trace has probability 0)"
                )
        else:
            self.labelled_counts = {k: np.zeros(v) for k, v in shapes.items()}
            self._labelled_cp = 0.0

    @property
    def needs_inference(self) -> bool:
        """False when every trace is fully labelled (supervised learning, Sec. 4.5)."""
        return self.rest.size > 0

    def labelled_log_z(self, log_params: dict[str, np.ndarray]) -> float:
        """``sum ln p(x, s, a, c | tilde)`` over the labelled traces (T_s excluded)."""
        if self.labelled.size == 0:
            return 0.0
        total = self._labelled_cp
        for name, u in self.labelled_counts.items():
            total += float(np.sum(u * np.broadcast_to(log_params[name], u.shape)))
        return total

    def __call__(self, log_params: dict[str, np.ndarray]) -> LocalResult:
        """One local step on log parameters ``{"b_x", "T_x", "pi"}`` (may be subnormalised)."""
        log_z = self.labelled_log_z(log_params)
        counts = dict(self.labelled_counts)
        if self.rest_data is not None:
            from .inference import forward_backward

            res = forward_backward(self.rest_data, log_params["b_x"], log_params["T_x"],
                                   log_params["pi"], use_labels=True, use_changepoints=True,
                                   return_gamma=False)
            lz = np.asarray(res.log_normalizer, dtype=np.float64)
            if not np.all(np.isfinite(lz)):
                i = int(self.rest[np.argmax(~np.isfinite(lz))])
                raise InvalidDataError(
                    f"data: trace {i} has probability 0 under the model (its labels x or "
                    f"change-points c with p_c = 1 cannot all hold)"
                )
            log_z += float(lz.sum())
            for name in counts:
                got = np.asarray(getattr(res.counts, name), dtype=np.float64)
                counts[name] = counts[name] + got if self.labelled.size else got
        return LocalResult(log_z=log_z, counts=counts)
