"""Thesis Table 6.1 with simulated participants (Sec. 6.11): deciding if, when and what to
communicate in the shared-workspace task.

The thesis measured 15 people; here at least 15 simulated participants, each a
non-Markovian person who is not the robot's model, drawn from the documented population of
:mod:`adacorl.domains.participants` (speed, preferred intent order, rationality, compliance
per message type and cup, responsivity, truthfulness, how often they head for the robot's
stations) with the fixed ``population_seed``; the drawn population is written to the run
folder. Each does every condition twice in a row, in an order counterbalanced over the six
orders of the three conditions:

* **Silent** -- the robot POMDP without communication;
* **Hand-crafted** -- the silent POMDP for actions, rules for messages;
* **POMDP-based** -- actions and messages planned jointly (:mod:`adacorl.comm`).

The robot's models are the same for every participant: the study's task
(``SharedWorkspace.study()``, 39,936 task states, the thesis's 39,816; joint POMDP
31.9 M states and 13 actions, docs/comm.md), an interim human model learned by supervised
AMM learning from 16 traces of the default sandwich maker without communication, and the
developer's communication spec (compliance 0.8, responses 0.9 / 0.9 / 0.01, Eq. 6.1 with
rho_a = 1, rho_b = 15, h_RC = 3 s = 4 steps). Columns: the thesis's team reward (-1 a step,
-10 a step within the safety radius; one step is 0.75 s here against the thesis's 0.3 s,
so our rewards are about 2.5 times smaller in size for the same duration), task time, robot
messages and safety-stop steps, mean +- s.e. over participants (each the mean of its two
repetitions); the Friedman test over conditions and pairwise Wilcoxon signed-rank tests as
in Sec. 6.11.2 (scipy.stats). Every episode lands in the run folder, written atomically; a
rerun resumes.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_json, atomic_write_text
from .._readers import read_json
from ._common import cached_json, open_run_folder
from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError

__all__ = ["Config", "THESIS_TABLE_6_1", "run", "participants"]

CONDITIONS = ("silent", "hand-crafted", "pomdp")
LABELS = {"silent": "Silent", "hand-crafted": "Hand-crafted", "pomdp": "POMDP-based"}

# Unhelkar (2020), Table 6.1: human participants (N = 15), shared workspace task.
THESIS_TABLE_6_1 = {
    "silent": {"reward": (-292.2, 24.4), "time_s": (95.4, 4.0), "messages": (0.0, 0.0)},
    "hand-crafted": {"reward": (-312.2, 19.5), "time_s": (98.7, 3.8), "messages": (4.4, 0.1)},
    "pomdp": {"reward": (-236.4, 11.2), "time_s": (88.4, 2.8), "messages": (5.4, 0.3)},
}
THESIS_FRIEDMAN = {"chi2": 9.09, "p": 0.01}


METRICS = ("reward", "time_s", "messages", "safety_stops")
#: The population's seed, fixed before the first run (docs/comm.md lists its people).
POPULATION_SEED = 2026


@dataclass(frozen=True)
class Config:
    """A run's settings (written to ``config.json``; a resumed run must match)."""

    participants: int = 15
    repetitions: int = 2
    budget: float | None = 0.3
    max_trials: int | None = None
    K: int = 500
    n_train: int = 16
    seed: int = 0
    population_seed: int = POPULATION_SEED
    max_steps: int = 240
    bounds_tolerance: float = 1e-3
    size: str = "study"
    value_sample: float = 0.1
    workers: int = 0

    def __post_init__(self) -> None:
        for n in ("participants", "repetitions", "K", "n_train", "max_steps"):
            positive_int(n, getattr(self, n))
        positive_int("workers", self.workers, minimum=0)
        if self.budget is None and self.max_trials is None:
            raise InvalidConfigError("budget: None needs max_trials to bound the search")
        if self.budget is not None:
            positive_float("budget", self.budget)
        if self.max_trials is not None:
            positive_int("max_trials", self.max_trials)
        positive_int("population_seed", self.population_seed, minimum=0)
        if not 0.0 <= positive_float("value_sample", self.value_sample, allow_zero=True) <= 1.0:
            raise InvalidConfigError(f"value_sample: a share in [0, 1], got "
                                     f"{self.value_sample!r}")
        if self.size not in ("study", "tiny"):
            raise InvalidConfigError(f"size: expected 'study' (the study's size) or 'tiny' "
                                     f"(tests), got {self.size!r}")

    @property
    def step_seconds(self) -> float:
        from ..domains.kitchen import STUDY_STEP_SECONDS

        return STUDY_STEP_SECONDS

    @property
    def h(self) -> int:
        from ..domains.kitchen import STUDY_H_RC

        return STUDY_H_RC if self.size == "study" else 3

    def identity(self) -> dict:
        d = asdict(self)
        d.pop("workers")
        return d | {"step_seconds": self.step_seconds}

    def kitchen(self):
        from ..domains.kitchen import SharedWorkspace

        if self.size == "tiny":
            return SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2,
                                         refill_steps=1)
        return SharedWorkspace.study()


def _seed(*parts: int) -> int:
    ss = np.random.SeedSequence([int(p) for p in parts])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def participants(config: Config) -> list:
    """The simulated participants (:func:`adacorl.domains.participants.draw_population`
    with the run's ``population_seed``)."""
    from ..domains.participants import draw_population

    return draw_population(config.participants, config.population_seed,
                           n_cups=config.kitchen().n_cups)


def schedule(config: Config) -> list[tuple[int, int, str, int]]:
    """``(participant, slot, condition, repetition)``: conditions in a counterbalanced order
    (the six permutations in turn), each repeated ``repetitions`` times in a row."""
    orders = list(itertools.permutations(CONDITIONS))
    jobs = []
    for p in range(config.participants):
        slot = 0
        for cond in orders[p % len(orders)]:
            for rep in range(config.repetitions):
                jobs.append((p, slot, cond, rep))
                slot += 1
    return jobs


_CACHE: dict = {}
_VALUES: dict = {}


def _values(config: Config):
    """The joint POMDP's per-state bounds ``(U, L)`` for the value records."""
    key = json.dumps(config.identity(), sort_keys=True)
    if key not in _VALUES:
        b = _models(config)[3]
        _VALUES.clear()
        _VALUES[key] = (np.asarray(b.upper_bound), np.asarray(b.observation_policy.values))
    return _VALUES[key]


def _models(config: Config):
    key = json.dumps(config.identity(), sort_keys=True)
    if key not in _CACHE:
        from ..amm.learners import AMMLearner
        from ..planning import bounds
        from ..robot import compile

        k = config.kitchen()
        train = k.traces(config.n_train, seed=_seed(config.seed, 62))
        learner = AMMLearner(k.human.n_latent, init="kmeans", tx_depends_on=("x", "s"),
                             random_state=_seed(config.seed, 63))
        learner.fit(train, k.task.human_T_s())  # supervised (all labels), Sec. 6.7.2
        interim = learner.model_
        from ..comm import CostModel

        cm = k.compile_comm(interim, k.comm_spec(cost=CostModel(h=config.h)))
        silent = compile(k.task, interim)
        _CACHE.clear()
        _CACHE[key] = (k, cm, silent, bounds(cm.pomdp, tolerance=config.bounds_tolerance,
                                             verbose=0),
                       bounds(silent, tolerance=config.bounds_tolerance, verbose=0))
    return _CACHE[key]


def run_job(config_dict: dict, out: str, p: int, slot: int, cond: str, rep: int) -> dict:
    """One episode: its summary (also written to ``out/episodes``)."""
    from ..comm.policies import run_comm_episode
    from ..domains.participants import participant_human
    from ..planning import DespotConfig, solve

    config = Config(**config_dict)
    path = Path(out) / "episodes" / f"p{p:02d}_s{slot}_{cond}_{rep}.json"
    done = cached_json(path, _EPISODE_KEYS)
    if done is not None:
        return done
    k, cm, silent, b_comm, b_silent = _models(config)
    params = participants(config)[p]
    human = participant_human(k, cm, params)
    model, b = (cm.pomdp, b_comm) if cond == "pomdp" else (silent, b_silent)
    planner = solve(DespotConfig(K=config.K, time_budget=config.budget,
                                 max_trials=config.max_trials,
                                 random_state=_seed(config.seed, 64, p, slot)), model, bounds=b)
    t0 = time.perf_counter()
    decisions: list = []
    if cond == "pomdp":
        from .comm_values import run_pomdp_episode

        U, L = _values(config)
        ep = run_pomdp_episode(cm, planner, human, seed=_seed(config.seed, 65, p, slot),
                               max_steps=config.max_steps, U=U, L=L, sample=config.value_sample)
        decisions = ep.decisions
    else:
        ep = run_comm_episode(cond, cm, planner=planner, silent=silent, human=human,
                              random_state=_seed(config.seed, 65, p, slot),
                              max_steps=config.max_steps, rules=k.comm_rules(cm))
    said = [(t, a) for t, a in enumerate(ep.actions) if cm.is_message(cm.actions.index(a))]
    rec = {"participant": p, "slot": slot, "condition": cond, "repetition": rep,
           # the thesis's team reward: -1 a step, -10 a step within the safety radius
           "reward": k.step_reward * ep.steps + k.near_reward * ep.safety_stops,
           "planner_reward": ep.reward, "steps": ep.steps,
           "time_s": ep.steps * config.step_seconds, "done": ep.done,
           "messages": ep.messages, "answers": ep.answers, "safety_stops": ep.safety_stops,
           "wall_s": time.perf_counter() - t0,
           "said_messages": [{"t": t, "message": a} for t, a in said],
           "decisions": decisions,
           "participant_params": params.to_dict()}
    atomic_write_json(path, rec)
    return rec


_EPISODE_KEYS = ("participant", "condition", "reward", "time_s", "messages")


@dataclass(frozen=True)
class Table61Result:
    config: Config
    rows: dict
    tests: dict
    episodes: list
    seconds: float

    def to_dict(self) -> dict:
        from ._common import clean

        return clean({"experiment": "table-6.1", "config": asdict(self.config),
                      "rows": self.rows, "tests": self.tests, "thesis": {
                          c: {k: list(v) for k, v in d.items()}
                          for c, d in THESIS_TABLE_6_1.items()},
                      "thesis_friedman": THESIS_FRIEDMAN, "seconds": self.seconds})

    def print(self, console=None) -> None:
        from rich.table import Table

        from ._common import print_table

        c = self.config
        t = Table(title=f"Table 6.1: {c.participants} simulated participants x "
                        f"{c.repetitions} repetitions, {c.size} task, "
                        f"{c.step_seconds} s a step, robot decisions "
                        + (f"{c.budget} s" if c.budget else f"{c.max_trials} trials")
                        + " (thesis, marked *: 15 people, 0.3 s steps: its rewards count "
                        f"{c.step_seconds / 0.3:.1f}x as many steps for the same time)")
        for col in ("condition", "reward", "task time (s)", "robot messages",
                    "safety stops"):
            t.add_column(col, justify="left" if col == "condition" else "right")
        for c in CONDITIONS:
            r, th = self.rows[c], THESIS_TABLE_6_1[c]
            t.add_row(LABELS[c], *[f"{r[m][0]:.1f} ± {r[m][1]:.1f} ({th[m][0]:.1f} ± "
                                   f"{th[m][1]:.1f}*)" for m in ("reward", "time_s",
                                                                 "messages")],
                      f"{r['safety_stops'][0]:.1f} ± {r['safety_stops'][1]:.1f}")
        print_table(t, console)
        f = self.tests["friedman_reward"]
        w = self.tests["wilcoxon_reward"]
        print(f"Friedman on reward: chi2 = {f['chi2']:.2f}, p = {f['p']:.3g} (thesis*: chi2 = "
              f"{THESIS_FRIEDMAN['chi2']}, p = {THESIS_FRIEDMAN['p']}); Wilcoxon POMDP vs "
              f"Silent p = {w['pomdp_vs_silent']:.3g}, vs Hand-crafted p = "
              f"{w['pomdp_vs_hand-crafted']:.3g}")


def _stats(episodes: list[dict], n_participants: int) -> tuple[dict, dict]:
    from scipy import stats

    per = {c: {m: np.zeros(n_participants) for m in METRICS} for c in CONDITIONS}
    for c in CONDITIONS:
        for m in METRICS:
            for p in range(n_participants):
                vals = [e[m] for e in episodes if e["participant"] == p and e["condition"] == c]
                per[c][m][p] = float(np.mean(vals))
    rows = {c: {m: (float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1
                    else 0.0) for m, v in d.items()} for c, d in per.items()}
    tests: dict[str, Any] = {}
    rew = [per[c]["reward"] for c in CONDITIONS]
    if n_participants >= 2:
        chi2, p = stats.friedmanchisquare(*rew)
        tests["friedman_reward"] = {"chi2": float(chi2), "p": float(p)}
        tests["wilcoxon_reward"] = {}
        for other in ("silent", "hand-crafted"):
            d = per["pomdp"]["reward"] - per[other]["reward"]
            pv = float(stats.wilcoxon(per["pomdp"]["reward"], per[other]["reward"]).pvalue) \
                if np.any(d != 0) else 1.0
            tests["wilcoxon_reward"][f"pomdp_vs_{other}"] = pv
    else:
        tests["friedman_reward"] = {"chi2": float("nan"), "p": float("nan")}
        tests["wilcoxon_reward"] = {"pomdp_vs_silent": float("nan"),
                                    "pomdp_vs_hand-crafted": float("nan")}
    return rows, tests


def run(config: Config | None = None, out: str | Path = "results/table-6.1",
        verbose: int = 1, scheduler: str | None = None) -> Table61Result:
    """Reproduce Table 6.1 with simulated participants into the run folder ``out``; the
    episodes run on ``workers`` processes or on Dask (``scheduler``: ``"dask"`` or an
    address)."""
    from ._parallel import check_scheduler, map_jobs

    config = config or Config()
    if not isinstance(config, Config):
        raise InvalidConfigError(f"config: expected a table_6_1.Config, got {config!r:.80}")
    check_scheduler(scheduler)
    out = open_run_folder(out, config.identity(),
                          config.identity() | {"workers": config.workers})
    atomic_write_json(out / "population.json",
                      {"seed": config.population_seed,
                       "participants": [p.to_dict() for p in participants(config)]})
    t0 = time.perf_counter()
    jobs = schedule(config)
    todo = [j for j in jobs
            if cached_json(out / "episodes" / f"p{j[0]:02d}_s{j[1]}_{j[2]}_{j[3]}.json",
                           _EPISODE_KEYS, warn=False) is None]
    from rich.progress import Progress

    with Progress(disable=not verbose) as bar:
        tid = bar.add_task("Table 6.1 episodes", total=len(jobs), completed=len(jobs) - len(todo))
        map_jobs(run_job, [(asdict(config), str(out), *j) for j in todo],
                 workers=config.workers or os.cpu_count() or 1, scheduler=scheduler,
                 on_done=lambda _r: bar.advance(tid))
    episodes = [read_json(out / "episodes" / f"p{p:02d}_s{s}_{c}_{r}.json")
                for p, s, c, r in jobs]
    rows, tests = _stats(episodes, config.participants)
    res = Table61Result(config, rows, tests, episodes, time.perf_counter() - t0)
    atomic_write_text(out / "table-6.1.json",
                      json.dumps(res.to_dict(), indent=2, sort_keys=True, allow_nan=False) + "\n")
    lines = ["condition,metric,mean,se,thesis_mean,thesis_se"]
    for c in CONDITIONS:
        for m in ("reward", "time_s", "messages"):
            th = THESIS_TABLE_6_1[c][m]
            lines.append(f"{c},{m},{rows[c][m][0]!r},{rows[c][m][1]!r},{th[0]},{th[1]}")
    atomic_write_text(out / "table-6.1.csv", "\n".join(lines) + "\n")
    return res
