"""Stochastic variational inference for the AMM and the iAMM (thesis Eq. 4.21; Hoffman et
al., JMLR 2013; Johnson & Willsky, ICML 2014).

Each step draws a minibatch ``B`` of traces, runs the local step on it (forward-backward on
the current tilde parameters, Eq. 4.8-4.17), scales its expected counts by ``D / |B|``
(``D`` = traces in the whole dataset) and moves every Dirichlet row part of the way to the
batch optimum:

    lambda <- (1 - nu_t) lambda + nu_t (prior + (D / |B|) u_B)                     (Eq. 4.21)

with ``nu_t = (tau + t)^(-kappa)``, ``t = 1, 2, ...``, ``tau >= 0`` and ``kappa`` in
``(0.5, 1]``, so that ``sum nu_t = inf`` and ``sum nu_t^2 < inf`` (Robbins-Monro). Rows with
CVI constraints use the constrained optimum of the batch (Eq. 4.34) as the target; the
C1-C4 constraints are linear in ``lambda``, so the blend stays feasible. The iAMM's
``beta*`` is re-optimised before every step, as in batch VI.

Data come from a :class:`Trajectories` (shuffled each epoch) or are streamed from a Parquet
file written by :meth:`Trajectories.to_parquet` / :func:`write_parquet_stream` (one row per
trace): each epoch visits the row groups in a random order and reads ``batch_size`` rows at
a time with ``pyarrow.parquet.ParquetFile.iter_batches``, so memory holds one batch and the
parameters, never the dataset.

Design choice: one estimator class, :class:`StochasticAMMLearner`, a variant of
:class:`AMMLearner` that overrides its setup, inference and result steps, with the same options (``n_latent`` or ``truncation``, priors,
constraints, ``init``) plus ``batch_size``, ``learning_rate`` and ``n_epochs``.
``learning_rate`` may also be a constant in ``(0, 1]``; a constant is not Robbins-Monro but
``learning_rate=1.0`` with the whole dataset as the batch is exactly batch VI.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ..._readers import open_parquet, require_columns, short
from ..._validate import positive_int
from ...errors import InvalidConfigError, InvalidDataError
from .._fit_input import check_fit_input, rng_of
from ..counts import log_T_s_total
from ..data import Trajectories
from ..estep import LocalStep
from ..posterior import DirichletPosterior
from ..vi import global_update
from .base import FitSetup
from .variational import AMMLearner

__all__ = ["StochasticAMMLearner", "step_sizes", "MinibatchSource", "write_parquet_stream"]


def _check_learning_rate(learning_rate: Any) -> tuple[float, float] | float:
    if isinstance(learning_rate, (int, float, np.floating)) and not isinstance(learning_rate, bool):
        v = float(learning_rate)
        if not 0.0 < v <= 1.0:
            raise InvalidConfigError(f"learning_rate: a constant step must lie in (0, 1], got {v}")
        return v
    try:
        tau, kappa = (float(v) for v in learning_rate)
    except (TypeError, ValueError):
        raise InvalidConfigError(
            f"learning_rate: expected (tau, kappa) or a constant in (0, 1], got {learning_rate!r}"
        ) from None
    if not np.isfinite(tau) or tau < 0:
        raise InvalidConfigError(f"learning_rate: tau must be >= 0, got {tau}")
    if not 0.5 < kappa <= 1.0:
        raise InvalidConfigError(
            f"learning_rate: kappa must lie in (0.5, 1] (Robbins-Monro), got {kappa}"
        )
    return tau, kappa


def step_sizes(learning_rate: Any, n_steps: int) -> np.ndarray:
    """``nu_t`` for ``t = 1..n_steps``: ``min(1, (tau + t)^(-kappa))`` or the constant."""
    lr = _check_learning_rate(learning_rate)
    if isinstance(lr, float):
        return np.full(n_steps, lr)
    tau, kappa = lr
    return np.minimum(1.0, (tau + np.arange(1, n_steps + 1)) ** (-kappa))


# ---------------------------------------------------------------------- data sources
class MinibatchSource:
    """Minibatches of traces from memory or from a Parquet file (module doc).

    ``n_traces`` is ``D``; :meth:`epoch` yields :class:`Trajectories` of at most
    ``batch_size`` traces covering the dataset once, in an order drawn from ``rng``.
    """

    def __init__(self, source: Trajectories | str | Path, batch_size: int) -> None:
        self.batch_size = positive_int("batch_size", batch_size)
        self.data: Trajectories | None = None
        self.path: Path | None = None
        if isinstance(source, Trajectories):
            self.data = source
            self.n_traces = source.n_traces
        elif isinstance(source, (str, Path)):
            self.path = Path(source)
            if not self.path.exists():
                raise InvalidDataError(f"data: no such Parquet file {str(self.path)!r}")
            pf = open_parquet(self.path, "data")
            self.n_traces = int(pf.metadata.num_rows)
            self.n_row_groups = int(pf.metadata.num_row_groups)
            if self.n_traces == 0:
                raise InvalidDataError(f"data: the Parquet file {str(self.path)!r} holds no traces")
            require_columns(pf.schema_arrow, ("s", "a"), str(self.path))
        else:
            raise InvalidDataError(
                f"data: expected Trajectories or a Parquet path, got {type(source).__name__}"
            )

    def epoch(self, rng: np.random.Generator) -> Iterator[Trajectories]:
        if self.data is not None:
            order = rng.permutation(self.n_traces)
            for lo in range(0, self.n_traces, self.batch_size):
                yield self.data.subset(np.sort(order[lo:lo + self.batch_size]))
            return
        import pyarrow as pa

        where = str(self.path)
        pf = open_parquet(self.path, "data")
        starts = np.concatenate([[0], np.cumsum([pf.metadata.row_group(g).num_rows
                                                 for g in range(self.n_row_groups)])])
        for g in rng.permutation(self.n_row_groups):
            batches = pf.iter_batches(batch_size=self.batch_size, row_groups=[int(g)])
            first_row = int(starts[g])
            while True:
                try:  # a file damaged past its footer fails only when a row group is read
                    batch = next(batches)
                except StopIteration:
                    break
                except (OSError, ValueError, EOFError, pa.ArrowException) as exc:
                    raise InvalidDataError(f"{where}: row group {int(g)} cannot be read "
                                           f"({short(exc)})") from None
                table = pa.Table.from_batches([batch]).replace_schema_metadata(
                    pf.schema_arrow.metadata)
                yield Trajectories.from_table(table, where, first_row)
                first_row += table.num_rows


def write_parquet_stream(path: str | Path, chunks: Iterator[Trajectories],
                         row_group_size: int = 1000) -> Path:
    """Write trajectories arriving in ``chunks`` to one Parquet file without holding them all
    (row groups of ``row_group_size`` traces); written to a temporary name, then renamed."""
    import pyarrow.parquet as pq

    from ..._io import atomic_write

    row_group_size = positive_int("row_group_size", row_group_size)

    def _w(tmp: str) -> None:
        writer = None
        try:
            for chunk in chunks:
                table = chunk.to_table()
                if writer is None:
                    writer = pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table, row_group_size=row_group_size)
        finally:
            if writer is not None:
                writer.close()
        if writer is None:
            raise InvalidDataError("chunks: no trajectories to write")

    return atomic_write(path, _w)


# ---------------------------------------------------------------------- the estimator
class StochasticAMMLearner(AMMLearner):
    """SVI version of :class:`AMMLearner` (module doc): the same options and setup, its own
    inference step (minibatches, Eq. 4.21) and fitted attributes. Extra parameters:

    batch_size : traces per minibatch (>= 1).
    learning_rate : ``(tau, kappa)`` with ``tau >= 0``, ``kappa`` in (0.5, 1] (default
        ``(1.0, 0.7)``), or a constant step in (0, 1].
    n_epochs : passes over the data (>= 1); ``max_iter`` additionally caps the total number
        of steps (None = no cap beyond the epochs).

    ``fit(data, T_s)`` takes a :class:`Trajectories` or the path of a Parquet file. Fitted
    attributes as :class:`AMMLearner`, except that ``elbo_`` holds each step's minibatch
    estimate ``(D/|B|) sum_B ln Z - KL`` (noisy; it need not increase), ``step_sizes_`` the
    ``nu_t`` used, and ``labels_`` is None when the data were streamed from a file.
    """

    def __init__(self, n_latent: int | None = None, *, batch_size: int = 100,
                 learning_rate: Any = (1.0, 0.7), n_epochs: int = 5, max_iter: int | None = None,
                 **kwargs: Any) -> None:
        super().__init__(n_latent, max_iter=max_iter, **kwargs)
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.n_epochs = n_epochs

    _supports_start = False  # SVI starts from its own init (fit takes no init=)

    def __repr__(self) -> str:
        return (f"StochasticAMMLearner(n_latent={self.n_latent!r}, truncation={self.truncation!r}, "
                f"batch_size={self.batch_size!r}, learning_rate={self.learning_rate!r})")

    # ------------------------------------------------------------------ step 1: setup
    def _check_config(self) -> int:
        K = super()._check_config()
        _check_learning_rate(self.learning_rate)
        positive_int("n_epochs", self.n_epochs)
        return K

    def _check_max_iter(self) -> None:
        """SVI: ``max_iter`` caps the minibatch steps; ``None`` leaves only ``n_epochs``."""
        if self.max_iter is not None:
            positive_int("max_iter", self.max_iter)

    def fit(self, data: Trajectories | str | Path, T_s: np.ndarray) -> "StochasticAMMLearner":
        """Learn from ``data`` (:class:`Trajectories` or a Parquet path) given ``T_s``."""
        return super().fit(data, T_s)

    def _setup(self, data: Any, T_s: Any, n_states: Any, n_actions: Any) -> FitSetup:
        K = self._check_config()
        source = MinibatchSource(data, self.batch_size)
        self.T_s_given_ = True
        rng = rng_of(self.random_state)  # the init draws from it exactly as AMMLearner's does
        T_s = check_fit_input(data if isinstance(data, Trajectories) else
                              _first_batch(source), T_s, K)
        setup = FitSetup(source, data, T_s, K, rng)
        self._bind_constraints(setup)
        return setup

    # ------------------------------------------------------------------ step 2: SVI
    def _infer(self, setup: FitSetup) -> dict[str, Any]:
        source: MinibatchSource = setup.data
        K, T_s, solver, rng = setup.K, setup.T_s, setup.solver, setup.rng
        n_epochs = int(self.n_epochs)
        cap = n_epochs * -(-source.n_traces // source.batch_size)
        if self.max_iter is not None:
            cap = min(cap, positive_int("max_iter", self.max_iter))
        rates = step_sizes(self.learning_rate, cap)
        shuffle = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])
        family = self._family(setup)
        D = source.n_traces
        lam: DirichletPosterior | None = None
        elbos: list[float] = []
        occupancy = np.zeros(K)
        t = 0
        for epoch in range(n_epochs):
            occupancy[:] = 0.0
            for batch in source.epoch(shuffle):
                if t >= cap:
                    break
                check_fit_input(batch, T_s, K)
                plan = LocalStep(batch, {n: v.shape for n, v in family.prior.items()})
                scale = D / batch.n_traces
                if lam is None:  # the learner's own init, its counts scaled to the dataset
                    lam0 = self._initial(plan, family.prior, FitSetup(batch, batch, T_s, K, rng))
                    extra = {n: scale * (getattr(lam0, n) - p) for n, p in family.prior.items()}
                    lam = (global_update(family.prior, extra, solver) if solver is not None
                           else DirichletPosterior(**{n: p + extra[n]
                                                      for n, p in family.prior.items()}))
                local = plan(family.expected_log(lam))
                log_ts = log_T_s_total(batch, T_s)
                elbos.append(family.elbo(scale * (local.log_z + log_ts), lam))
                counts = {n: scale * v for n, v in local.counts.items()}
                occupancy += local.counts["pi"].sum(axis=(1, 2))
                lam = family.update(lam, counts, solver, step=float(rates[t]))
                t += 1
            if self.verbose:
                print(f"StochasticAMMLearner epoch {epoch + 1}/{n_epochs}: {t} steps, "
                      f"nu = {rates[t - 1]:.4f}, minibatch ELBO {elbos[-1]:.8g}", flush=True)
            if t >= cap:
                break
        return {"family": family, "posterior": lam, "elbos": elbos, "rates": rates[:t],
                "occupancy": occupancy}

    # ------------------------------------------------------------------ step 3: results
    def _set_fitted(self, setup: FitSetup, result: dict[str, Any]) -> None:
        family, lam = result["family"], result["posterior"]
        self.prior_ = family.prior
        self.posterior_ = lam
        self.elbo_ = np.asarray(result["elbos"])
        self.step_sizes_ = result["rates"]
        self.n_iter_ = int(self.step_sizes_.size)
        self.converged_ = False
        self.model_ = lam.mean(setup.T_s)
        self.n_latent_ = setup.K
        data = setup.full_data
        self.labels_ = (self._decode(data, "viterbi", use_labels=True, use_changepoints=True)
                        if isinstance(data, Trajectories) else None)
        occupancy = result["occupancy"] if family.nonparametric else None
        for name, value in family.fitted(occupancy).items():
            setattr(self, name, value)


def _first_batch(source: MinibatchSource) -> Trajectories:
    """Some traces to validate ``T_s`` against before streaming starts."""
    return next(iter(source.epoch(np.random.default_rng(0))))
