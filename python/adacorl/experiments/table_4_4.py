"""Thesis Table 4.4: state inference and model alignment on the simulated sandwich task.

Reproduces Unhelkar (2020), Sec. 4.9.3, Table 4.4: the Bayesian AMM (``K = |X| = 5``) is
learned from 16 training traces of the non-Markovian simulated human
(:mod:`adacorl.domains.sandwich`) in several input settings (the *columns*), and compared
with the hand-crafted AMM over 10 trials:

* **Sup.** -- labels on every training step (about 3200 labels);
* **Unsup.** -- no labels;
* **Semi-Sup.** -- labels on 4 training traces (about 800 labels).

Rows (Sec. 4.9.1): normalised Hamming distance after Munkres matching on the training
traces (the learner's decoded ``labels_``) and on 16 test traces (``learner.predict`` on
the unlabelled test traces, scored under the *training* matching, as the thesis reuses the
correspondence), and the weighted KL divergences of ``T_x``, ``pi``, ``b_x`` (Eq. 4.37-4.39)
between the hand-crafted and the learned posterior-mean AMM, weighted by the counts of the
training data under its true labels.

Every column uses the same prior, hyper-parameters, initialisation seed and stopping rule
(the thesis: "identical priors, hyper-parameters, initialization and termination
conditions"). To add a column (e.g. the CVI engineer's "Hybrid Semi-Sup."), append a
:class:`Column` to :data:`COLUMNS`: a name plus a function ``build(trial) -> (learner,
data)`` that returns an unfitted learner and the training data it sees.

Reading used: ``tx_depends_on=("x", "s")`` by default. The hand-crafted AMM's intent changes
only with the position (its ``T_x`` has shape ``(K, S, 1, K)``), and the developer who names
the intents knows this; the thesis does not say which features its learner kept, and with
``("x", "s", "a")`` the ~3200 steps spread over 5x more ``T_x`` rows. Pass
``tx_depends_on=("x", "s", "a")`` for the untied model.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._io import check_output_dir
from .._validate import positive_array, positive_int
from ..amm.data import Trajectories
from ..domains.sandwich import SandwichTask
from ..errors import InvalidConfigError
from ..metrics import hamming_distance, match_latent, weighted_kl
from ._common import (
    clean, print_table, run_trials, select_columns, summarise, summary_csv, trials_csv,
    write_results,
)

__all__ = [
    "THESIS_TABLE_4_4", "METRICS", "Config", "Trial", "Column", "COLUMNS", "Table44Result",
    "run", "run_trial", "recipe_table",
]

# Unhelkar (2020), "Effective Information Sharing for Human-Robot Collaboration", MIT PhD
# thesis, Table 4.4 (sandwich preparation task, simulated data, mean of ten trials).
THESIS_TABLE_4_4: dict[str, dict[str, float]] = {
    "Sup": {"hamming_train": 0.000, "hamming_test": 0.002, "wkl_T_x": 0.011,
            "wkl_pi": 0.041, "wkl_b_x": 0.367},
    "Unsup": {"hamming_train": 0.304, "hamming_test": 0.308, "wkl_T_x": 0.750,
              "wkl_pi": 0.717, "wkl_b_x": 1.011},
    "Semi-Sup": {"hamming_train": 0.009, "hamming_test": 0.010, "wkl_T_x": 0.023,
                 "wkl_pi": 0.053, "wkl_b_x": 0.368},
    "Hybrid Semi-Sup": {"hamming_train": 0.000, "hamming_test": 0.002, "wkl_T_x": 0.014,
                        "wkl_pi": 0.042, "wkl_b_x": 0.368},
}

METRICS: tuple[tuple[str, str], ...] = (
    ("hamming_train", "Hamming (train)"),
    ("hamming_test", "Hamming (test)"),
    ("wkl_T_x", "wKL(T_x)"),
    ("wkl_pi", "wKL(pi)"),
    ("wkl_b_x", "wKL(b_x)"),
)


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (stored in the results). Learner options are shared by all
    columns: ``alpha``/``rho`` Dirichlet priors, ``max_iter``/``tol`` stopping rule,
    ``n_init``/``init`` initialisation (see :class:`adacorl.amm.AMMLearner`).

    ``init="kmeans"`` (:func:`adacorl.amm.init.kmeans_posterior`): on the 10 default trials
    its VI run ends at a higher ELBO than a random start in 10 of 10 trials (mean -2619 vs
    -2670; VI started from the true labels ends at -2625) and halves the Unsup Hamming
    distance (0.25 vs 0.46); the start never sees the true labels. ``max_iter=300``: random
    starts need ~210 iterations on average at ``tol=1e-6`` (k-means starts ~60, at most ~100).
    See benchmarks/RESULTS.md (bench_amm_init.py)."""

    n_trials: int = 10
    n_train: int = 16
    n_test: int = 16
    n_labelled: int = 4
    seed: int = 0
    alpha: float = 1.0
    rho: float = 1.0
    max_iter: int = 300
    tol: float = 1e-6
    n_init: int = 1
    init: str = "kmeans"
    init_iter: int | None = None
    tx_depends_on: tuple[str, ...] = ("x", "s")
    task: SandwichTask = field(default_factory=SandwichTask)

    def __post_init__(self) -> None:
        positive_int("n_trials", self.n_trials)
        positive_int("n_train", self.n_train)
        positive_int("n_test", self.n_test)
        positive_int("n_labelled", self.n_labelled)
        positive_int("max_iter", self.max_iter)
        positive_int("n_init", self.n_init)
        if self.init_iter is not None:
            positive_int("init_iter", self.init_iter)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InvalidConfigError(f"seed: expected an int >= 0, got {self.seed!r}")
        if self.n_labelled > self.n_train:
            raise InvalidConfigError(
                f"n_labelled: {self.n_labelled} labelled traces asked for but n_train = {self.n_train}"
            )
        if not isinstance(self.task, SandwichTask):
            raise InvalidConfigError(f"task: expected a SandwichTask, got {type(self.task).__name__}")
        object.__setattr__(self, "tx_depends_on", tuple(self.tx_depends_on))
        # The learner's options, checked now as every column's learner will check them, so
        # that a bad one stops the run before its first trial, not in the middle of it.
        for name in ("alpha", "rho"):
            positive_array(name, getattr(self, name), np.shape(getattr(self, name)))
        from ..amm.learners import AMMLearner

        AMMLearner(self.task.n_latent, alpha=self.alpha, rho=self.rho, max_iter=self.max_iter,
                   tol=self.tol, n_init=self.n_init, init=self.init, init_iter=self.init_iter,
                   tx_depends_on=self.tx_depends_on)._check_config()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tx_depends_on"] = list(self.tx_depends_on)
        d["task"] = {k: (list(map(list, v)) if k in ("stations", "durations") else v)
                     for k, v in asdict(self.task).items()}
        return d


@dataclass(frozen=True)
class Trial:
    """What a column sees in one trial: the task, the fully labelled training and test traces
    (true intents), the learner seed shared by all columns, and a Generator of its own for
    choices such as which traces keep their labels (the same in every column)."""

    index: int
    config: Config
    train: Trajectories
    test: Trajectories
    learner_seed: int
    label_seed: int

    @property
    def task(self) -> SandwichTask:
        return self.config.task

    def rng(self) -> np.random.Generator:
        """A fresh Generator for this trial's data choices (same draws for every column)."""
        return np.random.default_rng(self.label_seed)

    def learner(self, **overrides: Any):
        """An unfitted :class:`AMMLearner` with the shared configuration (``overrides`` win,
        e.g. ``constraints=...`` for a hybrid column)."""
        from ..amm.learners import AMMLearner

        c = self.config
        kw = dict(alpha=c.alpha, rho=c.rho, max_iter=c.max_iter, tol=c.tol, n_init=c.n_init,
                  init=c.init, init_iter=c.init_iter, tx_depends_on=c.tx_depends_on,
                  random_state=self.learner_seed)
        kw.update(overrides)
        return AMMLearner(self.task.n_latent, **kw)

    def labelled_traces(self) -> np.ndarray:
        """The ``n_labelled`` training traces whose labels a semi-supervised column keeps."""
        return np.sort(self.rng().choice(self.config.n_train, self.config.n_labelled, replace=False))


@dataclass(frozen=True)
class Column:
    """One column of the table: ``build(trial) -> (unfitted learner, training data)``."""

    name: str
    build: Callable[[Trial], tuple[Any, Trajectories]]
    description: str = ""


def _supervised(trial: Trial):
    return trial.learner(), trial.train


def _unsupervised(trial: Trial):
    return trial.learner(), trial.train.without_labels()


def _semi_supervised(trial: Trial):
    return trial.learner(), trial.train.keep_labels(trial.labelled_traces())


def _hybrid_semi_supervised(trial: Trial):
    # Sec. 4.7 / Table 4.4: the semi-supervised data plus the developer's high-level inputs.
    from .sandwich_specs import hybrid_semi_supervised

    return hybrid_semi_supervised(trial)


COLUMNS: list[Column] = [
    Column("Sup", _supervised, "labels on every training step"),
    Column("Unsup", _unsupervised, "no labels"),
    Column("Semi-Sup", _semi_supervised, "labels on n_labelled training traces"),
    Column("Hybrid Semi-Sup", _hybrid_semi_supervised,
           "labels on n_labelled traces + ~20 high-level inputs (task order C3, durations C4)"),
]
"""The default columns, in table order; append a :class:`Column` to add one."""


def make_trial(config: Config, index: int) -> Trial:
    """Trial ``index`` of ``config``: its data and seeds follow from ``(config.seed, index)``."""
    ss = np.random.SeedSequence([config.seed, index])
    train_ss, test_ss, learner_ss, label_ss = ss.spawn(4)
    task = config.task
    return Trial(
        index=index, config=config,
        train=task.generate(config.n_train, seed=np.random.default_rng(train_ss)),
        test=task.generate(config.n_test, seed=np.random.default_rng(test_ss)),
        learner_seed=int(learner_ss.generate_state(1, np.uint64)[0] >> np.uint64(1)),
        label_seed=int(label_ss.generate_state(1, np.uint64)[0]),
    )


def evaluate(trial: Trial, learner: Any) -> dict[str, float]:
    """The five metrics of a learner fitted on ``trial``'s training traces."""
    K = trial.task.n_latent
    truth = trial.train.x
    pred_train = np.asarray(learner.labels_)
    m = match_latent(truth, pred_train, K, learner.model_.n_latent)
    pred_test = np.asarray(learner.predict(trial.test.without_labels()))
    wkl = weighted_kl(trial.task.true_model(), learner.model_, trial.train, m)
    return {
        "hamming_train": hamming_distance(truth, pred_train, matching=m),
        "hamming_test": hamming_distance(trial.test.x, pred_test, matching=m),
        "wkl_T_x": wkl["T_x"], "wkl_pi": wkl["pi"], "wkl_b_x": wkl["b_x"],
    }


def run_trial(trial: Trial, column: Column) -> dict[str, Any]:
    """Fit ``column``'s learner on ``trial`` and score it: one record of the results."""
    learner, data = column.build(trial)
    t0 = time.perf_counter()
    learner.fit(data, trial.task.T_s)
    seconds = time.perf_counter() - t0
    rec: dict[str, Any] = {"trial": trial.index, "column": column.name}
    rec.update(evaluate(trial, learner))
    rec.update({"n_labels": int(data.n_labels), "n_steps": int(data.n_steps),
                "n_iter": int(learner.n_iter_), "converged": bool(learner.converged_),
                "fit_seconds": seconds})
    return rec


@dataclass(frozen=True)
class Table44Result:
    """Per-trial ``records`` and the mean / sd (ddof=1 when there are >= 2 trials) of every
    metric per column in ``summary[column][metric] = {"mean", "sd", "thesis"}``."""

    config: Config
    columns: tuple[str, ...]
    records: tuple[dict[str, Any], ...]
    summary: dict[str, dict[str, dict[str, float | None]]]
    seconds: float

    @classmethod
    def from_records(cls, config: Config, columns: Sequence[str],
                     records: Sequence[dict[str, Any]], seconds: float) -> "Table44Result":
        summary = summarise(columns, records, METRICS, THESIS_TABLE_4_4)
        return cls(config, tuple(columns), tuple(records), summary, seconds)

    def notes(self):
        from ._notes import learning_notes

        return learning_notes("sandwich task", self.config.task, self.config.n_train, self.config.n_test,
                              self.config.n_trials, [c for c in COLUMNS if c.name in
                                                     self.columns],
                              thesis="Unhelkar (2020), Table 4.4: 10 trials, 16 + 16 traces")

    def to_dict(self) -> dict[str, Any]:
        return clean({
            "notes": self.notes().to_dict(),
            "experiment": "table-4.4",
            "reference": "Unhelkar (2020), MIT PhD thesis, Sec. 4.9.3, Table 4.4",
            "config": self.config.to_dict(), "columns": list(self.columns),
            "metrics": [k for k, _ in METRICS], "summary": self.summary,
            "trials": list(self.records), "seconds": self.seconds,
        })

    def summary_csv(self) -> str:
        return summary_csv(self.summary, self.columns, METRICS, self.config.n_trials)

    def trials_csv(self) -> str:
        return trials_csv(self.records, METRICS,
                          ["n_labels", "n_steps", "n_iter", "converged", "fit_seconds"])

    def write(self, out: str | Path) -> dict[str, Path]:
        """Write ``table-4.4.json``, ``table-4.4.csv`` (summary) and ``trials.csv`` into
        ``out``, each atomically."""
        return write_results(out, "table-4.4", self.to_dict(), self.summary_csv(),
                             self.trials_csv())

    def rich_table(self):
        """A :class:`rich.table.Table`: per metric a row of ours (mean +- sd over trials) and
        a row of the thesis value, one table column per learner column (stays narrow)."""
        from rich.table import Table

        t = Table(title=f"Table 4.4 (sandwich, {self.config.n_trials} trials)",
                  caption="thesis: Unhelkar (2020), Table 4.4", min_width=50)
        t.add_column("metric", no_wrap=True)
        t.add_column("", no_wrap=True)
        for name in self.columns:
            t.add_column(name, justify="right", no_wrap=True)
        for key, label in METRICS:
            ours, thesis = [label, "ours"], ["", "thesis"]
            for name in self.columns:
                c = self.summary[name][key]
                ours.append(f"{c['mean']:.3f}\u00b1{c['sd']:.3f}")
                thesis.append("-" if c["thesis"] is None else f"{c['thesis']:.3f}")
            t.add_row(*ours)
            t.add_row(*thesis, style="dim", end_section=True)
        return t

    def print(self, console=None) -> None:
        """Print :meth:`rich_table` (at least 100 columns wide, so a 4th column fits) and
        what the table ran with (task size, metrics, columns)."""
        from ._notes import print_notes

        print_table(self.rich_table(), console, min_width=100)
        print_notes(self.notes(), console)


def _select(columns: Sequence[Column | str] | None) -> list[Column]:
    return select_columns(columns, COLUMNS, Column)


def run(n_trials: int = 10, n_train: int = 16, n_test: int = 16, seed: int = 0, *,
        columns: Sequence[Column | str] | None = None, out: str | Path | None = None,
        verbose: int = 0, workers: int = 1, scheduler: str | None = None,
        **config: Any) -> Table44Result:
    """Run the experiment; the same arguments give the same numbers.

    ``config`` holds the other :class:`Config` fields (``n_labelled``, ``max_iter``, ``tol``,
    ``alpha``, ``rho``, ``n_init``, ``init``, ``init_iter``, ``tx_depends_on``, ``task``).
    ``columns`` picks columns by name or gives :class:`Column` objects (default
    :data:`COLUMNS`). With ``out`` the results are written there (see :meth:`Table44Result.write`). ``verbose >= 1`` shows a
    progress bar.
    """
    import functools
    import os

    from ._parallel import check_scheduler

    cfg = Config(n_trials=n_trials, n_train=n_train, n_test=n_test, seed=seed, **config)
    cols = _select(columns)
    check_scheduler(scheduler)
    positive_int("workers", workers, minimum=0)
    if out is not None:  # before any work, not after it
        check_output_dir(out, "out")
    records, seconds = run_trials("Table 4.4", cfg.n_trials, cols,
                                  functools.partial(make_trial, cfg), run_trial, verbose,
                                  workers=workers or os.cpu_count() or 1, scheduler=scheduler)
    result = Table44Result.from_records(cfg, [c.name for c in cols], records, seconds)
    if out is not None:
        result.write(out)
    return result


def recipe_table(trial, learner):
    """Per intent: mean steps at its station and the likeliest next intent, true vs learned
    (learned states renamed by the Munkres matching of the training labels)."""
    from rich.table import Table

    from ..domains.sandwich import INTENTS, INTERACT

    task = trial.task
    m = match_latent(trial.train.x, learner.labels_, task.n_latent, learner.model_.n_latent)
    true_T = task.true_model().T_x_full()
    learned_T = learner.model_.T_x_full()
    t = Table(title="What Hybrid Semi-Sup learned about the recipe (trial 1)")
    for col in ("intent", "steps at station", "", "next intent", ""):
        t.add_column(col)
    t.add_row("", "true", "learned", "true", "learned", style="dim")
    for x, name in enumerate(INTENTS):
        s = task.station_states[x]
        true_row = true_T[x, s, INTERACT]
        row = learned_T[m[x], s, INTERACT][m] if m[x] >= 0 else None

        def nxt(r):
            r = r.copy()
            r[x] = 0.0
            k = int(r.argmax())
            return f"{INTENTS[k]} ({r[k] / r.sum():.2f})"

        t.add_row(name, f"{1 / (1 - true_row[x]):.1f}",
                  "-" if row is None else f"{1 / max(1 - row[x], 1e-12):.1f}",
                  nxt(true_row), "-" if row is None else nxt(row))
    return t

