"""AMM learners on real human data: the 2019 Overcooked-AI human-human games.

For every layout of :mod:`adacorl.datasets.overcooked` the learners are fitted on the
training games and scored on the test games (the dataset's own split), all with ``K = 5``
latent subtasks and ``T_x`` on ``(x, s, a)``:

* **BC** -- behaviour cloning, ``pi(a | s) = (n(s, a) + rho) / (n(s) + A rho)``: the
  baseline without latent state;
* **Sup** -- supervised: every training step labelled with its subtask (the unlabelled last
  steps of each trace, which have no subtask ahead, are trimmed: ``unlabelled_tail="trim"``);
* **Semi-Sup** -- a quarter of the training traces labelled (drawn per label draw), the rest
  inferred (labelled traces' unlabelled tails inferred too);
* **Hybrid** -- Semi-Sup plus the kitchen's task order as PS1 specifications
  (:func:`adacorl.datasets.overcooked.task_order_specs`), learned by CVI;
* **Unsup** -- no labels.

Metrics on the test split (labels never used for prediction):

* ``loglik`` -- the per-step predictive log-likelihood of the human's actions,
  ``mean_t ln p(a_t | s_0..t, a_0..t-1)`` (``AMMLearner.score(test, per_step=True)``; for BC
  ``mean ln pi(a_t | s_t)``), in nats per step;
* ``accuracy`` -- top-1 action accuracy of the same one-step predictive distribution;
* ``hamming`` -- the filtered-subtask Hamming distance: online decoding
  (``predict(test, method="filter")``) against the subtask labels, on the steps that have
  one, under the Munkres matching of the training traces (identity for the labelled
  columns, in effect); none for BC.

Mean and spread (sample standard deviation) over ``n_draws`` label draws: each draw picks
its labelled traces and the learners' seed from ``(seed, layout, draw)``; BC and Sup do not
depend on the draw and are fitted once.

:func:`run` writes a run folder atomically: ``config.json``, one JSON record per (layout,
column, draw) under ``records/`` (a rerun resumes from them), ``overcooked.json`` (summary
and records), ``overcooked.csv`` (summary), ``trials.csv``, ``overcooked.svg`` /
``overcooked.png`` (the plot), and prints a rich table. :func:`time_hybrid_fit` times one
hybrid fit (the speed measurement of docs/real_data.md).
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .._io import atomic_write, atomic_write_json, atomic_write_text
from .._validate import positive_float, positive_int
from ..amm.data import Trajectories
from ..errors import InvalidConfigError
from ._common import cached_json, clean, open_run_folder, print_table

__all__ = ["COLUMNS", "METRICS", "Config", "OvercookedResult", "run", "behaviour_cloning",
           "time_hybrid_fit", "GOALS"]

COLUMNS = ("BC", "Sup", "Semi-Sup", "Hybrid", "Unsup")
METRICS: tuple[tuple[str, str], ...] = (
    ("loglik", "test log-lik. (nat/step)"),
    ("accuracy", "top-1 action accuracy"),
    ("hamming", "filtered subtask Hamming"),
)
GOALS = ("Hybrid within 0.01 nat/step of Sup and above BC on every layout; Hybrid's filtered "
         "subtask Hamming below Semi-Sup's")
_DRAW_FREE = ("BC", "Sup")  # fitted once: they do not depend on the label draw
_RECORD_KEYS = ("layout", "column", "draw", "loglik", "accuracy", "hamming")


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (stored as ``config.json``; ``data_dir`` / ``cache_dir``
    say where the files are, not what is computed, and may differ on a resumed run, as may
    ``trust_data``: read pickles that are not the known 2019 files).

    ``layouts``: names from :data:`adacorl.datasets.overcooked.LAYOUTS`; ``held_object``: the
    state encoding; ``n_draws``: label draws; ``labelled_fraction``: share of training
    traces labelled in Semi-Sup / Hybrid (at least one); ``alpha`` / ``rho``: Dirichlet
    priors of ``b_x``, ``T_x`` / of ``pi`` (``rho`` also smooths BC); ``max_iter``, ``tol``,
    ``init``: the AMM learners' stopping rule and start; ``spec_eps``: the PS1 bound;
    ``max_traces`` / ``max_steps``: keep only the first traces / steps of each split (small
    runs and tests; None = all); ``columns``: a subset of :data:`COLUMNS`.
    """

    layouts: tuple[str, ...] = ("cramped_room", "asymmetric_advantages", "coordination_ring",
                                "forced_coordination", "counter_circuit")
    held_object: bool = False
    n_draws: int = 3
    labelled_fraction: float = 0.25
    seed: int = 0
    alpha: float = 1.0
    rho: float = 1.0
    max_iter: int = 300
    tol: float = 1e-6
    init: str = "kmeans"
    spec_eps: float = 1e-3
    max_traces: int | None = None
    max_steps: int | None = None
    columns: tuple[str, ...] = COLUMNS
    data_dir: str | None = field(default=None, compare=False)
    cache_dir: str | None = field(default=None, compare=False)
    trust_data: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        from ..datasets.overcooked import _check_layouts

        object.__setattr__(self, "layouts", _check_layouts(self.layouts))
        cols = tuple(self.columns)
        bad = [c for c in cols if c not in COLUMNS]
        if bad or not cols or len(set(cols)) != len(cols):
            raise InvalidConfigError(f"columns: expected distinct names among {COLUMNS}, "
                                     f"got {self.columns!r}")
        object.__setattr__(self, "columns", tuple(c for c in COLUMNS if c in cols))
        for name in ("held_object", "trust_data"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InvalidConfigError(f"{name}: expected True or False, got "
                                         f"{getattr(self, name)!r}")
        positive_int("n_draws", self.n_draws)
        positive_int("seed", self.seed, minimum=0)
        positive_int("max_iter", self.max_iter)
        positive_float("tol", self.tol, allow_zero=True)
        positive_float("alpha", self.alpha)
        positive_float("rho", self.rho)
        f = self.labelled_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f <= 1:
            raise InvalidConfigError(f"labelled_fraction: expected a number in (0, 1], got {f!r}")
        e = self.spec_eps
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not 0 < e < 1:
            raise InvalidConfigError(f"spec_eps: expected a number in (0, 1), got {e!r}")
        for name in ("max_traces", "max_steps"):
            v = getattr(self, name)
            if v is not None:
                positive_int(name, v, minimum=2 if name == "max_steps" else 1)
        from ..amm.learners import AMMLearner

        AMMLearner(5, alpha=self.alpha, rho=self.rho, max_iter=self.max_iter, tol=self.tol,
                   init=self.init)._check_config()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["layouts"], d["columns"] = list(self.layouts), list(self.columns)
        return d

    def identity(self) -> dict[str, Any]:
        d = self.to_dict()
        d.pop("data_dir")
        d.pop("cache_dir")
        d.pop("trust_data")
        return d


# ---------------------------------------------------------------------- the methods
def behaviour_cloning(train: Trajectories, n_states: int, n_actions: int,
                      rho: float = 1.0) -> np.ndarray:
    """``pi(a | s)`` from counts with a Dirichlet(``rho``) prior (its posterior mean),
    shape ``(S, A)``; an unseen state gets the uniform distribution."""
    positive_float("rho", rho)
    counts = np.bincount(np.ravel_multi_index((train.s, train.a), (n_states, n_actions)),
                         minlength=n_states * n_actions).reshape(n_states, n_actions) + rho
    return counts / counts.sum(axis=1, keepdims=True)


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence(list(parts)).generate_state(1, np.uint64)[0] >> 1)


def _truncate(data: Trajectories, max_traces: int | None, max_steps: int | None) -> Trajectories:
    if max_traces is not None and max_traces < data.n_traces:
        data = data.subset(np.arange(max_traces))
    if max_steps is None or int(data.lengths.max()) <= max_steps:
        return data
    parts = [(tr.s[:max_steps], tr.a[:max_steps], None if tr.x is None else tr.x[:max_steps])
             for tr in data]
    return Trajectories.from_lists([p[0] for p in parts], [p[1] for p in parts],
                                   x=[p[2] for p in parts] if data.x is not None else None)


def _learner(config: Config, seed: int, **kw: Any):
    from ..amm.learners import AMMLearner

    opts = dict(alpha=config.alpha, rho=config.rho, max_iter=config.max_iter, tol=config.tol,
                init=config.init, tx_depends_on=("x", "s", "a"), random_state=seed,
                unlabelled_tail="infer")
    opts.update(kw)
    return AMMLearner(5, **opts)


def _labelled(config: Config, n_traces: int, draw_seed: int) -> np.ndarray:
    n = max(1, int(round(config.labelled_fraction * n_traces)))
    return np.sort(np.random.default_rng(draw_seed).choice(n_traces, n, replace=False))


def _score_amm(learner, train: Trajectories, test: Trajectories) -> dict[str, Any]:
    from ..metrics import hamming_distance, match_latent

    unl = test.without_labels()
    proba = learner.predict_action_proba(unl)
    known = train.x >= 0
    m = match_latent(train.x[known], np.asarray(learner.labels_)[known], 5, 5)
    pred = learner.predict(unl, method="filter")
    return {
        "loglik": learner.score(unl, per_step=True),
        "accuracy": float(np.mean(np.argmax(proba, axis=1) == test.a)),
        "hamming": hamming_distance(test.x, pred, matching=m, skip_unknown=True),
        "n_iter": int(learner.n_iter_), "converged": bool(learner.converged_),
        "elbo": float(learner.elbo_[-1]),
    }


def _fit_column(config: Config, column: str, draw: int, layout_index: int, train, test,
                n_states: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    seed = _seed(config.seed, layout_index, draw)
    if column == "BC":
        pi = behaviour_cloning(train, n_states, 6, config.rho)
        p = pi[test.s]
        rec = {"loglik": float(np.mean(np.log(p[np.arange(test.n_steps), test.a]))),
               "accuracy": float(np.mean(np.argmax(p, axis=1) == test.a)), "hamming": None,
               "n_iter": 0, "converged": True, "elbo": None, "n_labels": 0}
    else:
        from ..datasets.overcooked import task_order_specs

        if column == "Sup":
            learner, data = _learner(config, seed, unlabelled_tail="trim"), train
        elif column == "Unsup":
            learner, data = _learner(config, seed), train.without_labels()
        else:
            lab = _labelled(config, train.n_traces, _seed(config.seed, layout_index, draw, 1))
            specs = task_order_specs(config.spec_eps) if column == "Hybrid" else None
            learner, data = _learner(config, seed, constraints=specs), train.keep_labels(lab)
        learner.fit(data, n_states=n_states, n_actions=6)
        rec = _score_amm(learner, train, test)
        rec["n_labels"] = int(data.n_labels)
    rec["fit_seconds"] = time.perf_counter() - t0
    return rec


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class OvercookedResult:
    """``records``: one dict per (layout, column, draw); ``summary[layout][column][metric]
    = {"mean", "sd", "n"}`` (``sd`` with ddof=1, 0 for one value; None where undefined)."""

    config: Config
    records: tuple[dict[str, Any], ...]
    summary: dict[str, dict[str, dict[str, dict[str, float | None]]]]
    seconds: float

    @classmethod
    def from_records(cls, config: Config, records: Sequence[dict[str, Any]],
                     seconds: float) -> "OvercookedResult":
        summary: dict = {}
        for lay in config.layouts:
            summary[lay] = {}
            for col in config.columns:
                rows = [r for r in records if r["layout"] == lay and r["column"] == col]
                summary[lay][col] = {}
                for key, _ in METRICS:
                    vals = [r[key] for r in rows if r[key] is not None]
                    if not vals:
                        summary[lay][col][key] = {"mean": None, "sd": None, "n": 0}
                        continue
                    v = np.asarray(vals, dtype=np.float64)
                    summary[lay][col][key] = {
                        "mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1
                        else 0.0, "n": int(v.size)}
        return cls(config, tuple(records), summary, seconds)

    def goals(self) -> dict[str, dict[str, bool | None]]:
        """Per layout: ``hybrid_near_sup`` (|Hybrid - Sup| <= 0.01 nat/step or above it),
        ``hybrid_above_bc``, ``specs_help_hamming`` (Hybrid's Hamming below Semi-Sup's);
        None where a column is missing."""
        out = {}
        for lay, cols in self.summary.items():
            def mean(col, key):
                c = cols.get(col, {}).get(key)
                return None if c is None else c["mean"]
            h, s, b = mean("Hybrid", "loglik"), mean("Sup", "loglik"), mean("BC", "loglik")
            hh, sh = mean("Hybrid", "hamming"), mean("Semi-Sup", "hamming")
            out[lay] = {
                "hybrid_near_sup": None if h is None or s is None else bool(h >= s - 0.01),
                "hybrid_above_bc": None if h is None or b is None else bool(h > b),
                "specs_help_hamming": None if hh is None or sh is None else bool(hh < sh),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        return clean({
            "experiment": "overcooked",
            "reference": "Carroll et al. (NeurIPS 2019), Overcooked-AI human-human games",
            "config": self.config.to_dict(), "metrics": [k for k, _ in METRICS],
            "summary": self.summary, "goals": self.goals(), "goal_text": GOALS,
            "records": list(self.records), "seconds": self.seconds,
        })

    def summary_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["layout", "column", "metric", "mean", "sd", "n"])
        for lay, cols in self.summary.items():
            for col, mets in cols.items():
                for key, _ in METRICS:
                    c = mets[key]
                    w.writerow([lay, col, key, "" if c["mean"] is None else repr(c["mean"]),
                                "" if c["sd"] is None else repr(c["sd"]), c["n"]])
        return buf.getvalue()

    def trials_csv(self) -> str:
        keys = ["layout", "column", "draw", "loglik", "accuracy", "hamming", "n_labels",
                "n_iter", "converged", "elbo", "fit_seconds"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(keys)
        for r in self.records:
            w.writerow(["" if r.get(k) is None else r.get(k) for k in keys])
        return buf.getvalue()

    def rich_table(self):
        from rich.table import Table

        c = self.config
        t = Table(title=f"Overcooked-AI human-human games (test split, {c.n_draws} label "
                        f"draws, {'cell x orientation x held' if c.held_object else 'cell x orientation'})",
                  caption="mean \u00b1 sd over label draws; loglik in nat/step", min_width=60)
        t.add_column("layout", no_wrap=True)
        t.add_column("metric", no_wrap=True)
        for col in c.columns:
            t.add_column(col, justify="right", no_wrap=True)
        for lay in c.layouts:
            for k, (key, label) in enumerate(METRICS):
                row = [lay if k == 0 else "", key]
                for col in c.columns:
                    v = self.summary[lay][col][key]
                    row.append("-" if v["mean"] is None else f"{v['mean']:.3f}\u00b1{v['sd']:.3f}")
                t.add_row(*row, end_section=k == len(METRICS) - 1)
        return t

    def markdown(self) -> str:
        """The table as Markdown (for benchmarks/RESULTS.md)."""
        c = self.config
        lines = ["| layout | metric | " + " | ".join(c.columns) + " |",
                 "| --- | --- | " + " | ".join("---:" for _ in c.columns) + " |"]
        for lay in c.layouts:
            for key, _ in METRICS:
                cells = []
                for col in c.columns:
                    v = self.summary[lay][col][key]
                    cells.append("-" if v["mean"] is None else f"{v['mean']:.3f} ± {v['sd']:.3f}")
                lines.append(f"| {lay} | {key} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def print(self, console=None) -> None:
        print_table(self.rich_table(), console, min_width=100)

    def figure(self):
        """Per layout, one point per learner with the spread over label draws as error bars:
        test log-likelihood (top; negative, so points on a free axis rather than bars hanging
        from a cut one) and filtered Hamming (bottom). Each learner keeps its colour from its
        name (:func:`adacorl.viz.colors.series_color`) whichever columns have values."""
        from ..viz import plots  # noqa: F401  (selects the Agg backend)
        from ..viz.colors import series_colors
        import matplotlib.pyplot as plt

        c = self.config
        colors = series_colors(c.columns)
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        x = np.arange(len(c.layouts))
        width = 0.8 / len(c.columns)
        for ax, key, label in ((axes[0], "loglik", "test log-lik. (nat/step)"),
                               (axes[1], "hamming", "filtered subtask Hamming")):
            for j, col in enumerate(c.columns):
                m = [self.summary[l][col][key]["mean"] for l in c.layouts]
                s = [self.summary[l][col][key]["sd"] for l in c.layouts]
                if all(v is None for v in m):
                    continue
                m = [np.nan if v is None else v for v in m]
                s = [0.0 if v is None else v for v in s]
                ax.errorbar(x + (j - (len(c.columns) - 1) / 2) * width, m, yerr=s, fmt="o",
                            color=colors[col], label=col, capsize=3, markersize=5,
                            gid=f"series:{col}")
            ax.set_ylabel(label)
            ax.grid(axis="y", alpha=0.3)
        axes[1].set_ylim(bottom=0)
        axes[0].legend(fontsize=8, ncol=len(c.columns))
        axes[1].set_xticks(x, c.layouts, rotation=15, fontsize=8)
        axes[0].set_title("AMM learners on the Overcooked-AI human-human games (test split)")
        fig.tight_layout()
        return fig

    def write(self, out: str | Path) -> dict[str, Path]:
        from ..viz.plots import to_svg

        out = Path(out)
        paths = {
            "json": atomic_write_text(out / "overcooked.json", json.dumps(
                self.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n"),
            "csv": atomic_write_text(out / "overcooked.csv", self.summary_csv()),
            "trials": atomic_write_text(out / "trials.csv", self.trials_csv()),
            "markdown": atomic_write_text(out / "overcooked.md", self.markdown()),
        }
        fig = self.figure()
        atomic_write(out / "overcooked.png", lambda tmp: fig.savefig(tmp, format="png", dpi=110))
        paths["png"] = out / "overcooked.png"
        paths["svg"] = atomic_write_text(out / "overcooked.svg", to_svg(fig))
        return paths


# ---------------------------------------------------------------------- the run
def _load(config: Config):
    from ..datasets.overcooked import load_layouts

    kw = dict(held_object=config.held_object, data_dir=config.data_dir,
              cache_dir=config.cache_dir, trust_data=config.trust_data)
    train = load_layouts(config.layouts, "train", **kw)
    test = load_layouts(config.layouts, "test", **kw)
    return train, test


def run(config: Config | None = None, out: str | Path = "results/overcooked", *,
        verbose: int = 1) -> OvercookedResult:
    """Run the evaluation into the run folder ``out`` (see the module doc); a folder that
    holds records of the same configuration is resumed (they are not recomputed)."""
    from rich.progress import Progress

    config = config or Config()
    out = open_run_folder(out, config.identity(), config.identity())  # paths are not identity
    train_all, test_all = _load(config)
    records: list[dict[str, Any]] = []
    jobs = [(li, lay, col, d) for li, lay in enumerate(config.layouts) for col in config.columns
            for d in range(1 if col in _DRAW_FREE else config.n_draws)]
    t0 = time.perf_counter()
    with Progress(disable=not verbose, transient=False) as bar:
        task = bar.add_task("overcooked", total=len(jobs))
        for li, lay, col, d in jobs:
            path = out / "records" / f"{lay}__{col}__{d}.json"
            rec = cached_json(path, _RECORD_KEYS)
            if rec is None:
                bar.update(task, description=f"overcooked: {lay} {col} draw {d + 1}")
                ds_tr, ds_te = train_all[lay], test_all[lay]
                train = _truncate(ds_tr.traces, config.max_traces, config.max_steps)
                test = _truncate(ds_te.traces, config.max_traces, config.max_steps)
                rec = {"layout": lay, "column": col, "draw": d}
                rec.update(_fit_column(config, col, d, li, train, test, ds_tr.n_states))
                atomic_write_json(path, clean(rec))
            records.append(rec)
            bar.advance(task)
    # draw-free columns count once per draw in the spread: their value is the same
    result = OvercookedResult.from_records(config, records, time.perf_counter() - t0)
    result.write(out)
    if verbose:
        result.print()
    return result


def time_hybrid_fit(layout: str = "asymmetric_advantages", *, held_object: bool = False,
                    init: str = "kmeans", with_T_s: bool = True, seed: int = 0,
                    data_dir: str | None = None, cache_dir: str | None = None
                    ) -> dict[str, Any]:
    """Time one Hybrid fit on a layout's training games (a quarter of the traces labelled,
    drawn with ``seed``; the task-order specs; ``T_x`` on ``(x, s, a)``; ``max_iter=300``,
    ``tol=1e-6``). ``with_T_s`` passes a uniform ``T_s`` (what a caller without dynamics
    would have given before ``T_s`` became optional: the ELBO, hence the relative stopping
    rule, includes its constant). Returns wall and CPU seconds of the fit, of its CVI global
    steps, the iterations, the final ELBO and the CVI statistics."""
    from ..amm.learners import AMMLearner
    from ..datasets.overcooked import load, task_order_specs

    ds = load(layout, "train", held_object=held_object, data_dir=data_dir, cache_dir=cache_dir)
    tr = ds.traces
    lab = np.sort(np.random.default_rng(seed).choice(tr.n_traces, max(1, tr.n_traces // 4),
                                                     replace=False))
    data = tr.keep_labels(lab)
    S = ds.n_states
    learner = AMMLearner(5, tx_depends_on=("x", "s", "a"), constraints=task_order_specs(),
                         max_iter=300, tol=1e-6, init=init, random_state=seed,
                         unlabelled_tail="infer")
    T_s = np.full((S, 6, S), 1.0 / S) if with_T_s else None
    t0, c0 = time.perf_counter(), time.process_time()
    learner.fit(data, T_s, n_states=S, n_actions=6)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    st = learner.row_solver_.stats_
    return {"layout": layout, "n_states": S, "n_rows": st[0].n_rows if st else 0,
            "fit_seconds": wall, "fit_cpu_seconds": cpu,
            "cvi_seconds": float(sum(s.seconds for s in st)),
            "cvi_cpu_seconds": float(sum(s.cpu_seconds for s in st)),
            "n_iter": int(learner.n_iter_), "elbo": float(learner.elbo_[-1]),
            "n_fast": int(sum(s.n_fast for s in st)), "n_slsqp": int(sum(s.n_slsqp for s in st)),
            "n_warm_optimal": int(sum(s.n_warm_optimal for s in st)),
            "T_x": learner.posterior_.T_x}
