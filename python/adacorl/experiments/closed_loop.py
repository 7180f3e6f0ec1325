"""The experiment engine of thesis Tables 5.1 and 5.2 (Sec. 5.6.3): human models learned
four ways, each turned into a robot that plans online, each run in closed loop against the
non-Markovian ground-truth human.

Protocol:

1. **Models.** *Hand-crafted*: the Markovian version of the ground truth. *Supervised*: all
   of 16 training traces labelled (Sec. 4.5). *Hybrid-A*: 4 of them labelled plus the
   domain's high-level inputs (PS1-PS3: goal sequences, minimum time at each goal).
   *Hybrid-B*: Hybrid-A plus PS4 (the next goal depends on the previous goal only). Each
   learned approach fits ``n_models`` models, model ``i`` on its own training draw; the one
   with the lowest test error (Munkres-matched Hamming distance of the Viterbi intents on
   the shared test traces, under the training matching) is kept.
2. **Alignment.** ``wKL(T_x)``, ``wKL(pi_H)`` of the kept model against the hand-crafted one
   (Eq. 4.37-4.38), weighted by the test traces' true labels.
3. **Closed loop.** Per approach: compile the robot POMDP (step 3), solve its bounds once,
   run ``episodes`` episodes of interleaved R-DESPOT at ``budget`` s a decision (step 4)
   against the ground-truth human. Episode ``j`` uses the same world seed for every
   approach (paired comparison) and planner seed ``(seed, j)``.
4. **Table.** Reward mean +- s.e., the task's own metric (safety-stop steps, handovers),
   ours beside the thesis's.

Everything lands in a run folder: ``config.json``, ``models/<approach>.npz`` and ``.json``,
``episodes/<approach>/<j>.parquet`` (the full records) and ``.json`` (their summary),
``<slug>.json`` / ``.csv``. Each file is written atomically and skipped when present, so a
rerun of an interrupted command resumes; the folder refuses a different configuration (and
an unreadable ``config.json``); a damaged model or episode file is recomputed, with a
warning.
Model fits and episodes run on a pool of processes (one search thread each, ``workers`` of
them) or on Dask (``scheduler``); every job seeds itself, so the backend does not change
the results.
Same seed, same table holds exactly with a trial cap (``max_trials``); with a time budget
the trials per decision follow the machine's load.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._io import atomic_write_json, atomic_write_text
from .._readers import read_json
from ._common import cached_json, open_run_folder
from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError

__all__ = ["Config", "APPROACHES", "ClosedLoopResult", "run", "learn_models", "run_job"]

APPROACHES = ("Hand-crafted", "Supervised", "Hybrid-A", "Hybrid-B")
DOMAINS = ("shared_workspace", "handover")


def _slug(name: str) -> str:
    return name.lower().replace(" ", "_").replace("-", "_")


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (written to ``config.json``; a resumed run must match).

    ``size``: ``"full"`` (the thesis's task) or ``"small"`` (same human and rules, a small
    arm); ``max_trials`` caps the search (with ``budget=None``, decisions no longer depend
    on the machine); ``workers=0`` uses every core.
    """

    domain: str = "shared_workspace"
    size: str = "full"
    approaches: tuple[str, ...] = APPROACHES
    n_models: int = 10
    n_train: int = 16
    n_test: int = 16
    n_labelled: int = 4
    episodes: int = 32
    budget: float | None = 0.3
    max_trials: int | None = None
    K: int = 500
    seed: int = 0
    max_iter: int = 300
    tol: float = 1e-6
    init: str = "kmeans"
    bounds_tolerance: float = 1e-3
    workers: int = 0

    def __post_init__(self) -> None:
        if self.domain not in DOMAINS:
            raise InvalidConfigError(f"domain: expected one of {DOMAINS}, got {self.domain!r}")
        if self.size not in ("full", "small"):
            raise InvalidConfigError(f"size: expected 'full' or 'small', got {self.size!r}")
        appr = tuple(self.approaches)
        bad = [a for a in appr if a not in APPROACHES]
        if bad or not appr or len(set(appr)) != len(appr):
            raise InvalidConfigError(f"approaches: expected distinct names of {APPROACHES}, "
                                     f"got {list(appr)}")
        object.__setattr__(self, "approaches", appr)
        for name in ("n_models", "n_train", "n_test", "n_labelled", "episodes", "K", "max_iter"):
            positive_int(name, getattr(self, name))
        positive_int("workers", self.workers, minimum=0)
        if self.n_labelled > self.n_train:
            raise InvalidConfigError(f"n_labelled: {self.n_labelled} > n_train = {self.n_train}")
        if self.budget is None and self.max_trials is None:
            raise InvalidConfigError("budget: None needs max_trials to bound the search")
        if self.budget is not None:
            positive_float("budget", self.budget)
        if self.max_trials is not None:
            positive_int("max_trials", self.max_trials)
        positive_float("bounds_tolerance", self.bounds_tolerance)
        positive_float("tol", self.tol)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidConfigError(f"seed: expected an int >= 0, got {self.seed!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["approaches"] = list(self.approaches)
        return d

    def identity(self) -> dict[str, Any]:
        """What must match for a run folder to be resumed (``workers`` may differ)."""
        d = self.to_dict()
        d.pop("workers")
        return d

    def domain_object(self):
        if self.domain == "shared_workspace":
            from ..domains.kitchen import SharedWorkspace

            return SharedWorkspace() if self.size == "full" else SharedWorkspace.small()
        from ..domains.handover import Handover

        return Handover() if self.size == "full" else Handover.small()


def _seed(*parts: int) -> int:
    ss = np.random.SeedSequence([int(p) for p in parts])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


# --------------------------------------------------------------------------- models
def _fit(domain, config: Config, approach: str, i: int, test):
    """Model ``i`` of a learned approach: ``(model, test error, learner)``."""
    from ..amm.learners import AMMLearner
    from ..amm.specs import PS4
    from ..metrics import hamming_distance, match_latent

    train = domain.train_traces(config.n_train, seed=_seed(config.seed, 1, i))
    K = domain.human.n_latent
    constraints = None
    data = train
    # The intent changes where the human is (the stations); PS4 narrows it for Hybrid-B.
    depends = ("x", "s")
    if approach in ("Hybrid-A", "Hybrid-B"):
        constraints = list(domain.hybrid_inputs())
        if approach == "Hybrid-B":
            constraints.append(PS4(("x",)))
            depends = ("x",)
        data = train.keep_labels(np.arange(config.n_labelled))
    learner = AMMLearner(K, constraints=constraints, init=config.init, max_iter=config.max_iter,
                         tol=config.tol, tx_depends_on=depends,
                         random_state=_seed(config.seed, 2, i))
    learner.fit(data, domain.task.human_T_s())
    m = match_latent(train.x, np.asarray(learner.labels_), K, learner.model_.n_latent)
    pred = np.asarray(learner.predict(test.without_labels()))
    err = hamming_distance(test.x, pred, matching=m)
    return learner.model_, err, m


def fit_job(config_dict: dict, approach: str, i: int):
    """Model ``i`` of ``approach`` (a job: the arguments are plain data)."""
    config = Config(**{**config_dict, "approaches": tuple(config_dict["approaches"])})
    domain = config.domain_object()
    test = domain.test_traces(config.n_test, seed=_seed(config.seed, 3))
    return i, _fit(domain, config, approach, i, test)


def _fits(config: Config, approach: str, scheduler: str | None) -> list:
    """The ``n_models`` fits of ``approach``, in model order, on the workers."""
    from ._parallel import map_jobs

    got: dict[int, Any] = {}
    map_jobs(fit_job, [(config.to_dict(), approach, i) for i in range(config.n_models)],
             workers=config.workers or os.cpu_count() or 1, scheduler=scheduler,
             on_done=lambda r: got.__setitem__(r[0], r[1]))
    return [got[i] for i in range(config.n_models)]


def learn_models(config: Config, out: Path, verbose: int = 1,
                 scheduler: str | None = None) -> dict[str, dict[str, Any]]:
    """Step 1-2 of the protocol: the kept model of every approach, saved under
    ``out/models`` (an approach already there is loaded, not refitted). The fits of an
    approach run on the workers (or on Dask, ``scheduler``)."""
    from ..metrics import weighted_kl

    domain = config.domain_object()
    test = domain.test_traces(config.n_test, seed=_seed(config.seed, 3))
    truth = domain.hand_crafted()
    info: dict[str, dict[str, Any]] = {}
    for approach in config.approaches:
        npz = out / "models" / f"{_slug(approach)}.npz"
        meta = out / "models" / f"{_slug(approach)}.json"
        done = cached_json(meta, _MODEL_KEYS)
        if done is not None and _loadable(npz):
            info[approach] = done
            continue
        t0 = time.perf_counter()
        if approach == "Hand-crafted":
            model, errors, chosen, matching = truth, [], None, np.arange(truth.n_latent)
        else:
            fits = _fits(config, approach, scheduler)
            errors = [float(f[1]) for f in fits]
            chosen = int(np.argmin(errors))
            model, _, matching = fits[chosen]
        # Learned states renamed to the true ones, so wKL and the robot's belief read alike.
        if approach != "Hand-crafted":
            model = _rename(model, matching)
        wkl = weighted_kl(truth, model, test)
        rec = {"approach": approach, "test_errors": errors, "chosen": chosen,
               "test_error": errors[chosen] if errors else 0.0,
               "wkl_T_x": float(wkl["T_x"]), "wkl_pi": float(wkl["pi"]),
               "seconds": time.perf_counter() - t0}
        model.save(npz)
        atomic_write_json(meta, rec)
        info[approach] = rec
        if verbose:
            print(f"{approach}: test error {rec['test_error']:.3f}, wKL(T_x) "
                  f"{rec['wkl_T_x']:.3f}, wKL(pi) {rec['wkl_pi']:.3f}", flush=True)
    return info


_MODEL_KEYS = ("approach", "test_error", "wkl_T_x", "wkl_pi")
_EPISODE_KEYS = ("approach", "episode", "reward", "team_reward", "steps", "done")


def _loadable(npz: Path) -> bool:
    """Whether a saved model can be read back (a damaged one is refitted, with a warning)."""
    import warnings

    from ..amm.model import AgentMarkovModel
    from ..errors import InvalidDataError, InvalidModelError

    if not npz.exists():
        return False
    try:
        AgentMarkovModel.load(npz)
    except (InvalidDataError, InvalidModelError) as exc:
        warnings.warn(f"{exc}; refitting it", RuntimeWarning, stacklevel=2)
        return False
    return True


def _rename(model, matching: np.ndarray):
    """``model`` with its latent states renamed so that true state ``k`` is learned state
    ``matching[k]`` (a permutation when the sizes agree)."""
    from ..amm.model import AgentMarkovModel

    m = np.asarray(matching)
    K = model.n_latent
    if sorted(m.tolist()) != list(range(K)):
        return model
    T = model.T_x
    T_full_idx = T[m] if T.shape[0] > 1 else T
    T_full_idx = T_full_idx[..., m]
    return AgentMarkovModel(model.b_x[m], T_full_idx, model.T_s, model.pi[m], model.b_s)


# --------------------------------------------------------------------------- episodes
_CACHE: dict[tuple, Any] = {}


def _robot(config: Config, out: Path, approach: str):
    """The compiled model and its bounds for ``approach`` (cached per process)."""
    key = (str(out), approach)
    if key not in _CACHE:
        from ..amm.model import AgentMarkovModel
        from ..planning import bounds
        from ..robot import compile

        domain = config.domain_object()
        human = AgentMarkovModel.load(out / "models" / f"{_slug(approach)}.npz")
        model = compile(domain.task, human)
        from ._progress import job_status

        b = bounds(model, tolerance=config.bounds_tolerance, verbose=0,
                   progress=job_status(out, f"MDP bounds of {approach}"))
        _CACHE.clear()  # one approach at a time per process: bounds are large
        _CACHE[key] = (domain, model, b)
    return _CACHE[key]


def run_job(config_dict: dict, out: str, approach: str, j: int) -> dict[str, Any]:
    """Episode ``j`` of ``approach``: record to Parquet, summary returned (and written)."""
    from ..planning import DespotConfig, solve
    from ..sim import run_episode, save_records

    config = Config(**{**config_dict, "approaches": tuple(config_dict["approaches"])})
    out_p = Path(out)
    base = out_p / "episodes" / _slug(approach)
    summary_path = base / f"{j:03d}.json"
    done = cached_json(summary_path, _EPISODE_KEYS)
    if done is not None:
        return done
    domain, model, b = _robot(config, out_p, approach)
    planner = solve(DespotConfig(K=config.K, time_budget=config.budget,
                                 max_trials=config.max_trials,
                                 random_state=_seed(config.seed, 4, j)), model, bounds=b)
    t0 = time.perf_counter()
    rec = run_episode(model, planner, domain.ground_truth(), random_state=_seed(config.seed, 5, j),
                      meta={"approach": approach, "episode": j})
    summary = {"approach": approach, "episode": j, "reward": rec.total_reward,
               "team_reward": domain.team_reward(rec), "steps": rec.steps, "done": rec.done,
               "safety_stops": rec.safety_stops, "wall_s": time.perf_counter() - t0,
               "trials_median": float(np.median(rec.trials)),
               "decision_p99_s": float(np.quantile(rec.decision_s, 0.99)),
               **domain.episode_metrics(rec)}
    save_records([rec], base / f"{j:03d}.parquet")
    atomic_write_json(summary_path, summary)
    return summary


def run_episodes(config: Config, out: Path, verbose: int = 1,
                 on_done: Callable[[dict], None] | None = None,
                 scheduler: str | None = None) -> list[dict[str, Any]]:
    """Step 3: every (approach, episode) job not yet on disk, on ``workers`` processes or on
    Dask (``scheduler``, :func:`adacorl.experiments._parallel.map_jobs`)."""
    from rich.progress import Progress

    from ._parallel import map_jobs
    from ._progress import watch

    jobs = [(a, j) for a in config.approaches for j in range(config.episodes)]
    todo = [(config.to_dict(), str(out), a, j) for a, j in jobs
            if cached_json(out / "episodes" / _slug(a) / f"{j:03d}.json", _EPISODE_KEYS,
                           warn=False) is None]
    with Progress(disable=not verbose) as bar:
        task_id = bar.add_task("episodes", total=len(jobs), completed=len(jobs) - len(todo))

        def done(s: dict) -> None:
            bar.advance(task_id)
            if on_done:
                on_done(s)

        with watch(out, lambda line: bar.update(task_id, description=(
                f"episodes ({line})" if line else "episodes"))):
            map_jobs(run_job, todo, workers=config.workers or os.cpu_count() or 1,
                     scheduler=scheduler, on_done=done)
    return [read_json(out / "episodes" / _slug(a) / f"{j:03d}.json") for a, j in jobs]


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ClosedLoopResult:
    """The table: ``rows[approach] = {metric: value}`` with ``thesis`` beside."""

    config: Config
    slug: str
    metric_name: str
    rows: dict[str, dict[str, Any]]
    thesis: dict[str, dict[str, float]]
    seconds: float
    out: Path = field(default=Path("."))
    metric_key: str = "metric"

    def notes(self):
        """What the table ran with (task size, reward definition, columns)."""
        from ._notes import TableNotes

        c = self.config
        dom = c.domain_object()
        budget = (f"{c.budget} s a decision" if c.budget else f"{c.max_trials} trials a "
                  "decision")
        task = (f"{c.domain} ({c.size}: {dom.task.n_states:,} task states), {c.episodes} "
                f"episodes an approach, best of {c.n_models} models, R-DESPOT K = {c.K}, "
                f"{budget}")
        return TableNotes(task=task, reward=dom.reward_description(), columns={
            "wKL(T_x)": "weighted KL of the model's T_x to the hand-crafted one (Eq. 4.37)",
            "wKL(pi_H)": "weighted KL of the model's pi to the hand-crafted one (Eq. 4.38)",
            "reward": "mean ± s.e. of the planner's own reward (ours only: the thesis's "
                      "is defined differently)",
            "team reward": "mean ± s.e. of the thesis's measure, its figure in brackets",
            self.metric_name: f"mean {self.metric_name} an episode, the thesis's in brackets",
            "steps": "mean steps an episode", "done": "share of episodes that finished"},
            thesis="the full task, 32 episodes an approach, best of 10 models, 0.3 s a "
                   "decision, team reward without the planner's bonus")

    def to_dict(self) -> dict[str, Any]:
        from ._common import clean

        key = self.metric_key

        def named(d: dict) -> dict:  # a column named for what it holds, not "metric"
            return {(key if k == "metric" else k): v for k, v in d.items()}

        # the thesis's reward is the team reward: it sits beside ours of the same definition
        thesis = {a: {({"reward": "team_reward", "reward_se": "team_reward_se"}.get(k)
                       or (key if k == "metric" else k)): v for k, v in t.items()}
                  for a, t in self.thesis.items()}
        return clean({"experiment": self.slug, "config": self.config.to_dict(),
                      "metric": self.metric_name, "metric_key": key,
                      "rows": {a: named(r) for a, r in self.rows.items()}, "thesis": thesis,
                      "seconds": self.seconds, "notes": self.notes().to_dict()})

    def table(self):
        from rich.table import Table

        t = Table(title=f"{self.slug}: ours (thesis) — {self.config.episodes} episodes per "
                        f"approach, {self.config.size} task")
        for col in ("model", "wKL(T_x)", "wKL(pi_H)", "reward", "team reward",
                    self.metric_name, "steps", "done"):
            t.add_column(col, justify="left" if col == "model" else "right")

        def f(v, fmt):
            return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

        for a, r in self.rows.items():
            th = self.thesis.get(a, {})
            t.add_row(a, f"{f(r['wkl_T_x'], '.3f')} ({f(th.get('wkl_T_x'), '.3f')})",
                      f"{f(r['wkl_pi'], '.3f')} ({f(th.get('wkl_pi'), '.3f')})",
                      f"{r['reward']:.1f} ± {r['reward_se']:.1f}",
                      f"{r['team_reward']:.1f} ± {r['team_reward_se']:.1f} "
                      f"({th.get('reward', float('nan')):.1f} ± {th.get('reward_se', float('nan')):.1f})",
                      f"{r['metric']:.2f} ({f(th.get('metric'), '.2f')})",
                      f"{r['steps']:.1f}", f"{r['done']:.2f}")
        return t

    def print(self, console=None) -> None:
        from ._common import print_table
        from ._notes import print_notes

        print_table(self.table(), console)
        print_notes(self.notes(), console)

    def csv(self) -> str:
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        keys = ["wkl_T_x", "wkl_pi", "test_error", "reward", "reward_se", "team_reward",
                "team_reward_se", "metric", "steps", "done", "episodes"]
        m = self.metric_key
        w.writerow(["approach"] + [m if k == "metric" else k for k in keys]
                   + ["thesis_team_reward", f"thesis_{m}"])
        for a, r in self.rows.items():
            th = self.thesis.get(a, {})
            w.writerow([a] + [r[k] for k in keys] + [th.get("reward"), th.get("metric")])
        return buf.getvalue()


def _mean_se(v: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(v, dtype=np.float64)
    se = float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else 0.0
    return float(a.mean()), se


def run(config: Config, out: str | Path, *, slug: str, metric: str, metric_name: str,
        thesis: dict[str, dict[str, float]], verbose: int = 1,
        scheduler: str | None = None) -> ClosedLoopResult:
    """The whole protocol (module docs) into the run folder ``out``; resumes what is there.
    ``scheduler``: None (``workers`` processes), ``"dask"`` (a local Dask cluster of
    ``workers`` processes) or a Dask scheduler's address."""
    from ._parallel import check_scheduler

    if not isinstance(config, Config):
        raise InvalidConfigError(f"config: expected a closed_loop.Config, got {config!r:.80}")
    check_scheduler(scheduler)
    out = open_run_folder(out, config.identity(), config.to_dict())
    t0 = time.perf_counter()
    info = learn_models(config, out, verbose, scheduler)
    episodes = run_episodes(config, out, verbose, scheduler=scheduler)
    rows: dict[str, dict[str, Any]] = {}
    for a in config.approaches:
        eps = [e for e in episodes if e["approach"] == a]
        reward, reward_se = _mean_se([e["reward"] for e in eps])
        team, team_se = _mean_se([e["team_reward"] for e in eps])
        rows[a] = {"wkl_T_x": info[a]["wkl_T_x"], "wkl_pi": info[a]["wkl_pi"],
                   "test_error": info[a]["test_error"], "reward": reward, "reward_se": reward_se,
                   "team_reward": team, "team_reward_se": team_se,
                   "metric": float(np.mean([e[metric] for e in eps])),
                   "steps": float(np.mean([e["steps"] for e in eps])),
                   "done": float(np.mean([e["done"] for e in eps])), "episodes": len(eps)}
    res = ClosedLoopResult(config, slug, metric_name, rows, thesis, time.perf_counter() - t0, out,
                           metric_key=metric)
    atomic_write_text(out / f"{slug}.json",
                      json.dumps(res.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n")
    atomic_write_text(out / f"{slug}.csv", res.csv())
    return res
