"""``adacorl simulate`` and ``adacorl plan``: a robot planning online with a human model on
a task, in closed-loop episodes against a simulated human; one decision from a state.

Simulate's run folder: ``config.json``, ``task.toml`` (the task, for the report's replay),
``models/human.npz`` (the robot's human model; ``models/true.npz`` too when the world's
human is a built-in task's ground truth, whose Markovian version it is),
``episodes/NNN.parquet`` (full records) and ``NNN.json`` (their summaries), ``metrics.json``
(mean ± s.e. over the episodes) and ``log.txt``. A rerun resumes: finished episodes are
read back. Episodes run on ``workers`` processes or on Dask (``scheduler``).

The world's human (``world``): ``"model"`` -- an AMM human acting as the robot's model says
(the model is right); ``"ground-truth"`` -- a built-in task's non-Markovian ground truth;
a path to an ``.npz`` AMM -- a human that acts as that model says (the robot's model is
wrong by as much as the two differ); ``"auto"`` -- the ground truth for a built-in task,
the model otherwise.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._io import atomic_write_json
from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError
from .run_folder import file_digest, log, open_run

__all__ = ["SimulateConfig", "simulate", "plan_once", "check_inputs"]

WORLDS = ("auto", "model", "ground-truth")
_EPISODE_KEYS = ("episode", "reward", "steps", "done")


@dataclass(frozen=True)
class SimulateConfig:
    """Options of ``adacorl simulate`` / ``plan`` (module docs). ``human=None`` uses a
    built-in task's hand-crafted model."""

    task: str
    human: str | None = None
    world: str = "auto"
    episodes: int = 10
    budget: float | None = 0.3
    max_trials: int | None = None
    K: int = 500
    D: int = 90
    interleaved: bool = True
    max_steps: int | None = None
    bounds_tolerance: float = 1e-3
    seed: int = 0
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("episodes", "K", "D"):
            positive_int(name, getattr(self, name))
        positive_int("workers", self.workers, minimum=0)
        positive_int("seed", self.seed, minimum=0)
        if self.budget is None and self.max_trials is None:
            raise InvalidConfigError("budget: None needs max_trials to bound the search")
        if self.budget is not None:
            positive_float("budget", self.budget)
        for name in ("max_trials", "max_steps"):
            if getattr(self, name) is not None:
                positive_int(name, getattr(self, name))
        positive_float("bounds_tolerance", self.bounds_tolerance)
        if not isinstance(self.interleaved, bool):
            raise InvalidConfigError(f"interleaved: expected a bool, got {self.interleaved!r}")
        if self.world not in WORLDS and not str(self.world).endswith(".npz"):
            raise InvalidConfigError(f"world: expected one of {WORLDS} or an .npz AMM, got "
                                     f"{self.world!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _seed(*parts: int) -> int:
    ss = np.random.SeedSequence([int(p) for p in parts])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def _setup(config: SimulateConfig):
    """``(task, domain, human model, world kind)`` with every input checked."""
    from ..amm.model import AgentMarkovModel
    from .tasks import resolve_task

    task, domain = resolve_task(config.task)
    if config.human is None:
        if domain is None:
            raise InvalidConfigError("human: a task file needs a human model (an .npz AMM)")
        human = domain.hand_crafted()
    else:
        file_digest(config.human, "human")
        human = AgentMarkovModel.load(config.human)
    world = config.world
    if world == "auto":
        world = "ground-truth" if domain is not None else "model"
    if world == "ground-truth" and domain is None:
        raise InvalidConfigError("world: 'ground-truth' needs a built-in task; a task file "
                                 "has no ground-truth human (use 'model' or an .npz AMM)")
    if world.endswith(".npz"):
        file_digest(world, "world")
    return task, domain, human, world


def check_inputs(config: SimulateConfig) -> None:
    """Check that the task, the human model and the world's human can be read (before any
    work; :func:`simulate` does it too)."""
    _setup(config)


_CACHE: dict[tuple, Any] = {}


def _robot(config: SimulateConfig, out: str):
    """The compiled robot POMDP and its bounds (once per process)."""
    key = (out, json_key(config))
    if key not in _CACHE:
        from ..amm.model import AgentMarkovModel
        from ..planning import bounds
        from ..robot import compile

        task, domain, _, world = _setup(config)
        human = AgentMarkovModel.load(Path(out) / "models" / "human.npz")
        model = compile(task, human)
        from ..experiments._progress import job_status

        b = bounds(model, tolerance=config.bounds_tolerance, verbose=0,
                   progress=job_status(out, "MDP bounds"))
        _CACHE.clear()
        _CACHE[key] = (task, domain, human, world, model, b)
    return _CACHE[key]


def json_key(config: SimulateConfig) -> str:
    import json

    return json.dumps(config.to_dict(), sort_keys=True)


def _world_human(domain, human, world: str):
    from ..amm.model import AgentMarkovModel
    from ..sim import AmmHuman

    if world == "ground-truth":
        return domain.ground_truth()
    if world == "model":
        return AmmHuman(human)
    return AmmHuman(AgentMarkovModel.load(world))


def run_episode_job(config_dict: dict, out: str, j: int) -> dict[str, Any]:
    """Episode ``j`` (a job of :func:`simulate`): record and summary written, summary
    returned."""
    from ..experiments._common import cached_json
    from ..planning import DespotConfig, solve
    from ..sim import run_episode, save_records

    config = SimulateConfig(**config_dict)
    base = Path(out) / "episodes"
    summary_path = base / f"{j:03d}.json"
    done = cached_json(summary_path, _EPISODE_KEYS)
    if done is not None:
        return done
    task, domain, human, world, model, b = _robot(config, out)
    planner = solve(DespotConfig(K=config.K, D=config.D, time_budget=config.budget,
                                 max_trials=config.max_trials,
                                 random_state=_seed(config.seed, 1, j)), model, bounds=b)
    t0 = time.perf_counter()
    rec = run_episode(model, planner, _world_human(domain, human, world),
                      max_steps=config.max_steps, interleaved=config.interleaved,
                      random_state=_seed(config.seed, 2, j), meta={"episode": j})
    summary = {"episode": j, "reward": rec.total_reward, "discounted_return":
               rec.discounted_return, "steps": rec.steps, "done": rec.done,
               "safety_stops": rec.safety_stops, "wall_s": time.perf_counter() - t0,
               "trials_median": float(np.median(rec.trials)),
               "decision_p99_s": float(np.quantile(rec.decision_s, 0.99))}
    save_records([rec], base / f"{j:03d}.parquet")
    atomic_write_json(summary_path, summary)
    return summary


def _mean_se(v) -> tuple[float, float]:
    a = np.asarray(v, dtype=np.float64)
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else 0.0


def simulate(config: SimulateConfig, out: str | Path, *, scheduler: str | None = None,
             on_episode: Callable[[dict], None] | None = None,
             on_status: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the episodes of ``config`` into the run folder ``out`` (module docs); returns
    the metrics (also written to ``metrics.json``). ``on_episode(summary)`` per finished
    episode; ``on_status(line)`` while a job solves its MDP bounds (``""`` when none is)."""
    from ..experiments._parallel import check_scheduler, map_jobs
    from ..experiments._progress import watch

    if not isinstance(config, SimulateConfig):
        raise InvalidConfigError(f"config: expected a SimulateConfig, got "
                                 f"{type(config).__name__}")
    check_scheduler(scheduler)
    task, domain, human, world = _setup(config)
    inputs = {k: file_digest(p, k) for k, p in (("task", config.task), ("human", config.human),
                                                ("world", config.world))
              if p is not None and Path(str(p)).suffix in (".toml", ".yaml", ".yml", ".npz")}
    run = open_run(out, {**config.to_dict(), "inputs": inputs, "command": "simulate"},
                   ignore=("workers",))
    (run / "models").mkdir(exist_ok=True)
    if not (run / "models" / "human.npz").exists():
        human.save(run / "models" / "human.npz")
    if world == "ground-truth" and not (run / "models" / "true.npz").exists():
        domain.hand_crafted().save(run / "models" / "true.npz")
    if not (run / "task.toml").exists():
        task.save(run / "task.toml")
    log(run, f"simulate: {config.episodes} episodes of {task.name}, world {world}")
    jobs = [(config.to_dict(), str(run), j) for j in range(config.episodes)]
    results: list[dict] = []

    def done(s: dict) -> None:
        results.append(s)
        if on_episode:
            on_episode(s)

    workers = config.workers or __import__("os").cpu_count() or 1
    with watch(run, on_status or (lambda _line: None)):
        map_jobs(run_episode_job, jobs, workers=workers, scheduler=scheduler, on_done=done)
    results.sort(key=lambda s: s["episode"])
    reward, reward_se = _mean_se([s["reward"] for s in results])
    metrics = {"episodes": len(results), "reward": reward, "reward_se": reward_se,
               "steps": float(np.mean([s["steps"] for s in results])),
               "done": float(np.mean([s["done"] for s in results])),
               "safety_stops": float(np.mean([s["safety_stops"] for s in results])),
               "decision_p99_s": float(max(s["decision_p99_s"] for s in results))}
    atomic_write_json(run / "metrics.json", metrics)
    log(run, f"done: reward {reward:.2f} ± {reward_se:.2f} over {len(results)} episodes")
    return metrics


def _state_index(task, factor: str, v: Any) -> int:
    """A factor's state given as an index (int or digits) or by name."""
    names = getattr(task, factor).states
    if isinstance(v, str) and not v.lstrip("-").isdigit():
        if v not in names:
            near = [n for n in names if n.startswith(v[:2])][:5] or list(names[:5])
            raise InvalidConfigError(f"state: {v!r} is no {factor} state (e.g. "
                                     f"{', '.join(near)}; {len(names)} in all)")
        return names.index(v)
    if isinstance(v, bool) or not isinstance(v, (int, np.integer, str)):
        raise InvalidConfigError(f"state: expected an index or a {factor} state name, got {v!r}")
    i = int(v)
    if not 0 <= i < len(names):
        raise InvalidConfigError(f"state: {factor} index {i} is outside 0..{len(names) - 1}")
    return i


def plan_once(config: SimulateConfig, state: tuple[int, int, int] | None = None,
              out: str | Path | None = None, *, verbose: int = 0) -> dict[str, Any]:
    """One decision of the robot from ``state`` = ``(s_H, s_R, s_E)`` (default: a draw of
    the task's initial state) with the prior belief over the human's intent: the action,
    its name and the search statistics (written to ``out/decision.json`` when given).
    ``verbose=1`` shows the MDP bounds' progress on stderr (seconds to a minute)."""
    from ..planning import DespotConfig, ExactBelief, bounds, solve
    from ..robot import compile

    task, _, human, _ = _setup(config)
    if out is not None:
        run = open_run(out, {**config.to_dict(), "state": list(state) if state else None,
                             "command": "plan"}, ignore=("workers",))
    model = compile(task, human)
    if state is None:
        rng = np.random.default_rng(config.seed)
        state = tuple(int(rng.choice(len(p), p=p)) for p in task.initial)
    if len(state) != 3:
        raise InvalidConfigError(f"state: expected (s_H, s_R, s_E), got {state!r}")
    state = tuple(_state_index(task, f, v) for f, v in zip(("human", "robot", "environment"),
                                                           state))
    observed = task.core.join(*state)
    b = bounds(model, tolerance=config.bounds_tolerance, verbose=verbose)
    planner = solve(DespotConfig(K=config.K, D=config.D, time_budget=config.budget,
                                 max_trials=config.max_trials, random_state=config.seed),
                    model, bounds=b)
    belief = ExactBelief(model, observed=observed, probs=list(human.b_x))
    a = planner.plan(belief)
    info = planner.action_info()
    result = {"state": [int(v) for v in state], "describe": task.describe(observed),
              "action": int(a), "action_name": task.robot.actions[a],
              "search": {k: (float(v) if isinstance(v, float) else v)
                         for k, v in asdict(info).items()}}
    if out is not None:
        atomic_write_json(run / "decision.json", result)
    return result
