"""The nonparametric experiments of thesis Sec. 4.9.2 (Tables 4.2 and 4.3), shared machinery.

Per trial: training and test traces from the domain's true AMM (labels kept for scoring
only), then five columns learn from the same training traces
(:mod:`adacorl.experiments.table_4_2` / :mod:`adacorl.experiments.table_4_3` pick the domain):

* **MaxEnt** -- MaxEnt IRL (:mod:`adacorl.baselines.maxent_irl`) on the (s, a) traces; it has
  no latent state, so only wKL(pi) is defined (its ``pi(a|s)`` against every true
  ``pi(.|s, x)``); the other rows are undefined ("-");
* **Unsup** -- the iAMM (``AMMLearner(truncation=K)``) on the bare traces;
* **Semi-Sup** -- plus noisy change-points on ``n_changepoint_traces`` traces (``p_c``),
  derived from the true labels and flipped with probability ``1 - p_c`` (Eq. 4.30);
* **Hybrid Unsup** -- the iAMM plus the domain's global input as CVI constraints (C4 on the
  self-transition of every latent slot, ``T_x(x | x, s, a) >= no_switch_bound``, on rows where
  the agent does not switch, Sec. 4.7.3);
* **Hybrid Semi-Sup** -- both inputs.

Every AMM column shares prior, hyper-parameters, seed and stopping rule (thesis Sec. 4.9.1).
Metrics as for Table 4.4 (:func:`adacorl.experiments.table_4_4.evaluate`'s rows): Hamming
distance after Munkres matching of the ``K`` learned to the true latent states on the
training traces (the test traces reuse it), and wKL of ``T_x``, ``pi``, ``b_x``
(Eq. 4.37-4.39) weighted by the training data's true counts.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._validate import changepoint_confidence, flag, positive_float, positive_int
from ..amm.constraints import ConstraintSet
from ..amm.cvi import SelfTransitionSolver, self_transition_constraints
from ..amm.data import Trajectories
from ..amm.learners import AMMLearner
from ..amm.model import AgentMarkovModel
from ..amm.priors import gem_mean
from ..baselines.maxent_irl import MaxEntIRL
from ..errors import InvalidConfigError
from ..metrics import hamming_distance, match_latent, weighted_kl
from ._common import (
    clean, open_run_folder, print_table, run_trials, select_columns, summarise, summary_csv,
    trials_csv, write_results,
)
from .table_4_4 import METRICS, Column

__all__ = ["Config", "Trial", "COLUMNS", "TableResult", "run", "make_trial", "no_switch_constraints",
           "orderings", "UNCAPPED", "BETAS"]

AMM_COLUMNS = ("Unsup", "Semi-Sup", "Hybrid Unsup", "Hybrid Semi-Sup")
UNCAPPED = 10**9
"""The learner's iteration bound for ``Config.max_iter=None``: VI stops on ``tol`` alone."""

BETAS = ("learned", "prior-mean", "uniform")
"""How the iAMM columns treat the stick weights ``beta``: ``"learned"``, the point estimate
``beta*`` of thesis Sec. 4.3.2 (Algorithm 4.1 as published; Table 4.2's default), or
``"prior-mean"``, ``beta`` held at its GEM(gamma) mean ``E[beta]``
(:func:`adacorl.amm.priors.gem_mean`; Table 4.3's default). Why Highway needs the second:
the objective of ``beta*`` sums over every ``T_x`` row, and Highway has 600 rows a latent
slot, most of them without data. Without a global input ``beta*`` follows the occupancy of
the few rows with data and concentrates on one state step by step, so the iAMM columns end
with one or two states. With the global input on every slot (``T_x(x|x,s,a) >= 0.99`` on about 300 rows
a slot), the constrained rows pull every ``beta*_x`` alike and ``beta*`` goes uniform, so
the hybrid columns keep all five slots. Either way the auxiliary inputs cannot show
(benchmarks/RESULTS.md, Table 4.3). Line World has 15 rows a slot, all visited, and keeps
the thesis's orderings with ``beta*``. ``"uniform"`` holds ``beta`` at ``1 / (K + 1)`` for
every slot and the rest: where pyhsmm's direct-assignment truncation of the HDP-HMM
(Johnson and Willsky 2014), the library the thesis's learners extend (Sec. 4.9.1), starts
``beta``, and where its batch mean-field updates leave it (only its stochastic updates move
``beta``). Unvisited ``T_x`` rows then favour no slot; on Highway it changes the figures
little (benchmarks/RESULTS.md, Table 4.3)."""


def held_beta(beta: str, gamma: float, truncation: int) -> np.ndarray | None:
    """The learner's fixed ``beta`` (shape ``(truncation + 1,)``) for a :data:`BETAS` choice,
    or None for ``"learned"``."""
    if beta == "prior-mean":
        return gem_mean(gamma, truncation)
    if beta == "uniform":
        return np.full(truncation + 1, 1.0 / (truncation + 1))
    return None


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (stored with the results). ``truncation``, ``alpha``,
    ``gamma``, ``rho``, ``max_iter``, ``tol``, ``n_init`` configure every iAMM column alike;
    ``kappa`` is the sticky prior's mass (0: the thesis's HDP prior); ``merge_moves=False``
    (default) runs the thesis's Algorithm 4.1 as published, without the learner's merge
    moves (with them, Highway fits end with one latent state: on 5 traces of 40 steps the
    ELBO prefers one state; benchmarks/RESULTS.md, Table 4.3);
    ``max_iter=None`` (default) runs VI until the relative ELBO change falls below ``tol``
    (the thesis's termination condition, Sec. 4.9.1), an int caps the iterations;
    ``cvi_solver`` picks how the hybrid columns solve their constraints (see
    :meth:`Trial.constraints`); ``beta`` is how every iAMM column treats the stick weights
    (see :data:`BETAS`); ``p_c`` is how often a change-point indicator is right and
    ``p_c_learner`` the confidence the Semi-Sup learners are told (``None``: ``p_c``, as the
    thesis; set apart, they show how much the change-points' worth rests on the learner's
    trust in them)."""

    table: str
    n_trials: int = 25
    n_train: int = 5
    n_test: int = 5
    n_changepoint_traces: int = 2
    p_c: float = 0.9
    p_c_learner: float | None = None
    truncation: int = 5
    alpha: float = 1.0
    gamma: float = 1.0
    rho: float = 1.0
    kappa: float = 0.0
    merge_moves: bool = False
    max_iter: int | None = None
    tol: float = 1e-6
    n_init: int = 1
    no_switch_bound: float = 0.99
    maxent_l2: float = 1e-2
    cvi_solver: str = "batched"
    beta: str = "learned"
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_trials", "n_train", "n_test", "truncation", "n_init"):
            positive_int(name, getattr(self, name))
        if self.max_iter is not None:
            positive_int("max_iter", self.max_iter)
        positive_int("n_changepoint_traces", self.n_changepoint_traces, minimum=0)
        for name in ("alpha", "gamma", "rho"):
            positive_float(name, getattr(self, name))
        positive_float("tol", self.tol, allow_zero=True)
        positive_float("kappa", self.kappa, allow_zero=True)
        flag("merge_moves", self.merge_moves)
        positive_float("maxent_l2", self.maxent_l2, allow_zero=True)
        if self.n_changepoint_traces > self.n_train:
            raise InvalidConfigError(
                f"n_changepoint_traces: {self.n_changepoint_traces} traces asked for but "
                f"n_train = {self.n_train}"
            )
        changepoint_confidence("p_c", self.p_c)
        if self.p_c_learner is not None:
            changepoint_confidence("p_c_learner", self.p_c_learner)
        if not 0.0 < float(self.no_switch_bound) < 1.0:
            raise InvalidConfigError(
                f"no_switch_bound: must lie in (0, 1), got {self.no_switch_bound!r}"
            )
        if not isinstance(self.beta, str) or self.beta not in BETAS:
            raise InvalidConfigError(
                f"beta: expected one of {', '.join(map(repr, BETAS))}, got {self.beta!r}"
            )
        if self.cvi_solver not in ("batched", "slsqp"):
            raise InvalidConfigError(
                f"cvi_solver: expected 'batched' or 'slsqp', got {self.cvi_solver!r}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InvalidConfigError(f"seed: expected an int >= 0, got {self.seed!r}")


@dataclass(frozen=True)
class Domain:
    """What a table needs of its domain: the object, the thesis numbers and the global input
    (``no_switch_rows(domain, rng) -> (S, A) bool`` mask of rows where nobody switches)."""

    name: str
    make: Callable[[], Any]
    thesis: dict[str, dict[str, float | None]]
    no_switch_rows: Callable[[Any, np.random.Generator], np.ndarray]
    reference: str


@dataclass(frozen=True)
class Trial:
    """One trial: the domain, labelled train/test traces, the shared learner seed and the
    rows of the global input (chosen per trial)."""

    index: int
    config: Config
    domain: Any
    train: Trajectories
    test: Trajectories
    changepoint_traces: np.ndarray
    changepoint_seed: int
    no_switch: np.ndarray
    learner_seed: int

    def learner(self, **overrides: Any) -> AMMLearner:
        c = self.config
        beta = held_beta(c.beta, c.gamma, c.truncation)
        kw = dict(truncation=c.truncation, alpha=c.alpha, gamma=c.gamma, rho=c.rho, kappa=c.kappa,
                  beta=beta, merge_moves=c.merge_moves,
                  max_iter=UNCAPPED if c.max_iter is None else c.max_iter, tol=c.tol,
                  n_init=c.n_init, random_state=self.learner_seed)
        kw.update(overrides)
        return AMMLearner(**kw)

    def with_changepoints(self) -> Trajectories:
        """The training traces without labels, change-points on ``changepoint_traces``: each
        indicator right with probability ``p_c``; the learner is told ``p_c_learner``
        (``None``: ``p_c``, the thesis's setup) as the confidence of Eq. 4.30."""
        c = self.config
        data = self.train.changepoints_from_labels(
            self.changepoint_traces, c.p_c, random_state=self.changepoint_seed
        ).without_labels()
        if c.p_c_learner is not None:
            data = data.with_changepoints(data.c, c.p_c_learner)
        return data

    def constraints(self) -> ConstraintSet | SelfTransitionSolver:
        """The global input for a hybrid learner: C4 constraints (``cvi_solver="slsqp"``: the
        general :class:`~adacorl.amm.cvi.CVIRowSolver`) or the same constraints solved by the
        ready-made :class:`~adacorl.amm.cvi.SelfTransitionSolver` (default, same optimum)."""
        c = self.config
        if c.cvi_solver == "slsqp":
            return no_switch_constraints(self.no_switch, c.truncation, c.no_switch_bound)
        return SelfTransitionSolver(self.no_switch, c.truncation, c.no_switch_bound)


def no_switch_constraints(mask: np.ndarray, n_latent: int, bound: float) -> ConstraintSet:
    """C4 ``T_x(x | x, s, a) >= bound`` for every latent slot ``x < n_latent`` and every row
    ``(s, a)`` of ``mask`` (shape ``(S, A)``): "here the agent keeps its latent state",
    knowledge that needs no names for the latent states (it holds for every slot)."""
    return self_transition_constraints(mask, n_latent, bound)


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def make_trial(config: Config, domain: Domain, index: int) -> Trial:
    """Trial ``index``: its data and choices follow from ``(config.seed, index)``."""
    dom = domain.make()
    train_ss, test_ss, learner_ss, choice_ss = np.random.SeedSequence([config.seed, index]).spawn(4)
    rng = np.random.default_rng(choice_ss)
    train = dom.generate(config.n_train, seed=_int_seed(train_ss))
    return Trial(
        index=index, config=config, domain=dom, train=train,
        test=dom.generate(config.n_test, seed=_int_seed(test_ss)),
        changepoint_traces=np.sort(rng.choice(config.n_train, config.n_changepoint_traces,
                                              replace=False)),
        changepoint_seed=int(rng.integers(2**62)),
        no_switch=domain.no_switch_rows(dom, rng),
        learner_seed=_int_seed(learner_ss),
    )


# ---------------------------------------------------------------------- columns
def _maxent(trial: Trial):
    return MaxEntIRL(l2=trial.config.maxent_l2), trial.train.without_labels()


def _unsup(trial: Trial):
    return trial.learner(), trial.train.without_labels()


def _semi(trial: Trial):
    return trial.learner(), trial.with_changepoints()


def _hybrid_unsup(trial: Trial):
    return trial.learner(constraints=trial.constraints()), trial.train.without_labels()


def _hybrid_semi(trial: Trial):
    return trial.learner(constraints=trial.constraints()), trial.with_changepoints()


COLUMNS: list[Column] = [
    Column("MaxEnt", _maxent, "MaxEnt IRL on the (s, a) traces"),
    Column("Unsup", _unsup, "iAMM, traces only"),
    Column("Semi-Sup", _semi, "iAMM + noisy change-points on 2 traces (right with probability "
           "p_c, the thesis: 0.9)"),
    Column("Hybrid Unsup", _hybrid_unsup, "iAMM + global input (CVI)"),
    Column("Hybrid Semi-Sup", _hybrid_semi, "iAMM + change-points + global input"),
]


def evaluate(trial: Trial, learner: Any) -> dict[str, float | None]:
    """The five metrics (None where undefined: MaxEnt has no latent state)."""
    true_model = trial.domain.true_model()
    K_true = true_model.n_latent
    if isinstance(learner, MaxEntIRL):
        flat = AgentMarkovModel(np.full(K_true, 1.0 / K_true), np.full((K_true, 1, 1, K_true),
                                1.0 / K_true), true_model.T_s, learner.policy_table(K_true))
        wkl = weighted_kl(true_model, flat, trial.train, np.arange(K_true))
        return {"hamming_train": None, "hamming_test": None, "wkl_T_x": None,
                "wkl_pi": wkl["pi"], "wkl_b_x": None}
    truth = trial.train.x
    pred = np.asarray(learner.labels_)
    m = match_latent(truth, pred, K_true, learner.model_.n_latent)
    pred_test = np.asarray(learner.predict(trial.test.without_labels()))
    wkl = weighted_kl(true_model, learner.model_, trial.train, m)
    return {"hamming_train": hamming_distance(truth, pred, matching=m),
            "hamming_test": hamming_distance(trial.test.x, pred_test, matching=m),
            "wkl_T_x": wkl["T_x"], "wkl_pi": wkl["pi"], "wkl_b_x": wkl["b_x"]}


def run_trial(trial: Trial, column: Column) -> dict[str, Any]:
    learner, data = column.build(trial)
    t0 = time.perf_counter()
    learner.fit(data, trial.domain.T_s)  # the Domain protocol's property (domains/base.py)
    seconds = time.perf_counter() - t0
    rec: dict[str, Any] = {"trial": trial.index, "column": column.name}
    rec.update(evaluate(trial, learner))
    rec.update({"n_changepoints": int(data.n_changepoints),
                "n_used": int(getattr(learner, "n_used_", 0)),
                "n_iter": int(learner.n_iter_), "fit_seconds": seconds})
    return rec


# ---------------------------------------------------------------------- results
def orderings(summary: dict[str, dict[str, dict[str, Any]]], which: str) -> dict[str, dict[str, bool | None]]:
    """Per metric, the thesis's claims checked on ``which`` ("mean" = ours or "thesis"):
    ``aux_improves`` (Semi-Sup, Hybrid Unsup and Hybrid Semi-Sup each below Unsup),
    ``hybrid_semi_best`` (Hybrid Semi-Sup lowest of the AMM columns) and, for wKL(pi),
    ``amm_beats_maxent`` (every AMM column below MaxEnt). None where a value is missing."""
    out: dict[str, dict[str, bool | None]] = {}
    for key, _ in METRICS:
        v = {c: summary.get(c, {}).get(key, {}).get(which) for c in summary}
        amm = {c: v[c] for c in AMM_COLUMNS if c in v}
        res: dict[str, bool | None] = {}
        if (any(x is None or not math.isfinite(x) for x in amm.values()) or "Unsup" not in amm
                or len(amm) < 2):
            res["aux_improves"] = res["hybrid_semi_best"] = None
        else:
            res["aux_improves"] = all(amm[c] < amm["Unsup"] for c in amm if c != "Unsup")
            res["hybrid_semi_best"] = ("Hybrid Semi-Sup" in amm
                                       and amm["Hybrid Semi-Sup"] == min(amm.values()))
        if key == "wkl_pi" and v.get("MaxEnt") is not None and amm:
            res["amm_beats_maxent"] = all(x is not None and x < v["MaxEnt"] for x in amm.values())
        out[key] = res
    return out


@dataclass(frozen=True)
class TableResult:
    """Per-trial ``records``; ``summary[column][metric] = {"mean", "sd", "thesis"}`` (sd with
    ddof=1 over trials; None where the metric is undefined for the column)."""

    config: Config
    domain: str
    reference: str
    columns: tuple[str, ...]
    records: tuple[dict[str, Any], ...]
    summary: dict[str, dict[str, dict[str, float | None]]]
    seconds: float
    notes: Any = None

    @classmethod
    def from_records(cls, config: Config, domain: Domain, columns: Sequence[str],
                     records: Sequence[dict[str, Any]], seconds: float) -> "TableResult":
        from ._notes import learning_notes

        summary = summarise(columns, records, METRICS, domain.thesis)
        cols = [c for c in COLUMNS if c.name in columns]
        notes = learning_notes(domain.name, domain.make(), config.n_train, config.n_test,
                               config.n_trials, cols, thesis=f"{domain.reference} (25 trials)")
        return cls(config, domain.name, domain.reference, tuple(columns), tuple(records),
                   summary, seconds, notes)

    @property
    def slug(self) -> str:
        return self.config.table

    def to_dict(self) -> dict[str, Any]:
        return clean({
            "experiment": self.slug, "domain": self.domain, "reference": self.reference,
            "config": asdict(self.config), "columns": list(self.columns),
            "metrics": [k for k, _ in METRICS], "summary": self.summary,
            "orderings": {"ours": orderings(self.summary, "mean"),
                          "thesis": orderings(self.summary, "thesis")},
            "trials": list(self.records), "seconds": self.seconds,
            "notes": None if self.notes is None else self.notes.to_dict(),
        })

    def summary_csv(self) -> str:
        return summary_csv(self.summary, self.columns, METRICS, self.config.n_trials)

    def trials_csv(self) -> str:
        return trials_csv(self.records, METRICS, ["n_changepoints", "n_used", "n_iter", "fit_seconds"])

    def write(self, out: str | Path) -> dict[str, Path]:
        """``<table>.json``, ``<table>.csv`` (summary) and ``trials.csv``, each atomically."""
        return write_results(out, self.slug, self.to_dict(), self.summary_csv(), self.trials_csv())

    def rich_table(self):
        from rich.table import Table

        t = Table(title=f"{self.slug} ({self.domain}, {self.config.n_trials} trials)",
                  caption=f"thesis: {self.reference}; ordering: aux<Unsup / HybSemi best")
        t.add_column("metric", no_wrap=True)
        t.add_column("", no_wrap=True)
        for name in self.columns:
            t.add_column(name, justify="right", no_wrap=True)
        t.add_column("order", no_wrap=True)
        ours_o, thesis_o = orderings(self.summary, "mean"), orderings(self.summary, "thesis")
        flag = lambda d: "/".join("-" if v is None else ("y" if v else "n")  # noqa: E731
                                  for v in d.values())
        for key, label in METRICS:
            ours, thesis = [label, "ours"], ["", "thesis"]
            for name in self.columns:
                c = self.summary[name][key]
                ours.append("\u2014" if c["mean"] is None else f"{c['mean']:.2f}\u00b1{c['sd']:.2f}")
                thesis.append("\u2014" if c["thesis"] is None else f"{c['thesis']:.2f}")
            t.add_row(*ours, flag(ours_o[key]))
            t.add_row(*thesis, flag(thesis_o[key]), style="dim", end_section=True)
        return t

    def print(self, console=None) -> None:
        from ._notes import print_notes

        print_table(self.rich_table(), console, min_width=120)
        if self.notes is not None:
            print_notes(self.notes, console)


def _select(columns: Sequence[Column | str] | None) -> list[Column]:
    return select_columns(columns, COLUMNS, Column)


def run(domain: Domain, config: Config, *, columns: Sequence[Column | str] | None = None,
        out: str | Path | None = None, verbose: int = 0, workers: int = 1,
        scheduler: str | None = None) -> TableResult:
    """Run every trial and column; the same config gives the same numbers. With ``out``
    every finished (trial, column) is kept under ``out/records/`` and a rerun with the same
    configuration resumes from there (another configuration is refused). ``workers`` /
    ``scheduler``: trials on processes or Dask (the same numbers)."""
    import functools

    from ._parallel import check_scheduler

    check_scheduler(scheduler)
    positive_int("workers", workers, minimum=0)
    cols = _select(columns)
    records_dir = None
    if out is not None:  # before any work, not after it; a rerun resumes (_common.run_trials)
        identity = {"config": asdict(config), "domain": domain.name,
                    "columns": [c.name for c in cols]}
        records_dir = open_run_folder(out, identity, identity, ignore=()) / "records"
    records, seconds = run_trials(config.table, config.n_trials, cols,
                                  functools.partial(make_trial, config, domain), run_trial,
                                  verbose, records_dir,
                                  workers=workers or os.cpu_count() or 1, scheduler=scheduler)
    result = TableResult.from_records(config, domain, [c.name for c in cols], records, seconds)
    if out is not None:
        result.write(out)
    return result
