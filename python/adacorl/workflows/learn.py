"""``adacorl learn``: from a user's traces (Parquet or CSV) to an AMM, in a run folder.

The run folder holds ``config.json`` (the resolved options and the SHA-256 of every input
file), ``model.npz`` (the learned AMM, :meth:`AgentMarkovModel.save`), ``fit.json`` (ELBO
per iteration, iterations, convergence, time, sizes, labels used) and ``log.txt``. A rerun
with the same options and inputs reads the fit back instead of fitting again.

``T_s`` comes from ``task`` when one is given (the task's human dynamics, thesis Sec.
5.3.2); without one the sizes come from ``n_states`` / ``n_actions`` (default: one past the
largest index in the traces) and the fit runs without ``T_s``, which cannot change what is
learned (see :mod:`adacorl.amm.learners`); the saved model then carries the traces' empirical
``T_s`` (counts with add-``ts_smoothing`` smoothing), so that it can be sampled from.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._io import atomic_write_json
from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError
from .run_folder import file_digest, log, open_run

__all__ = ["LearnConfig", "LearnResult", "learn", "parse_labels", "empirical_T_s"]

INITS = ("kmeans", "random", "gibbs")


def parse_labels(spec: str, n_traces: int) -> np.ndarray | None:
    """Which traces keep their labels: ``"all"`` (None: keep them as they are), ``"none"``,
    or trace indices and ranges, e.g. ``"0,1,5-7"``."""
    text = str(spec).strip()
    if text == "all":
        return None
    if text == "none":
        return np.zeros(0, dtype=np.int64)
    keep: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        try:
            lo, _, hi = part.partition("-")
            a, b = int(lo), int(hi) if hi else int(lo)
        except ValueError:
            raise InvalidConfigError(f"labels: expected 'all', 'none' or trace indices and "
                                     f"ranges such as '0,1,5-7', got {spec!r}") from None
        if a < 0 or b < a or b >= n_traces:
            raise InvalidConfigError(f"labels: {part!r} is outside the traces 0..{n_traces - 1}")
        keep.update(range(a, b + 1))
    return np.array(sorted(keep), dtype=np.int64)


def empirical_T_s(data, n_states: int, n_actions: int, smoothing: float = 1.0) -> np.ndarray:
    """``T_s[s, a, s2]`` from the traces' transition counts plus ``smoothing`` per cell
    (shape ``(S, A, S)``; rows never seen are uniform)."""
    counts = np.full((n_states, n_actions, n_states), float(smoothing))
    for tr in data:
        s, a = np.asarray(tr.s), np.asarray(tr.a)
        if s.size > 1:
            np.add.at(counts, (s[:-1], a[:-1], s[1:]), 1.0)
    counts /= counts.sum(axis=2, keepdims=True)
    return counts


@dataclass(frozen=True)
class LearnConfig:
    """Options of ``adacorl learn`` (module docs)."""

    traces: str
    latent: int
    specs: str | None = None
    labels: str = "all"
    task: str | None = None
    n_states: int | None = None
    n_actions: int | None = None
    tx_depends_on: tuple[str, ...] = ("x", "s", "a")
    init: str = "kmeans"
    n_init: int = 1
    max_iter: int = 300
    tol: float = 1e-6
    alpha: float = 1.0
    rho: float = 1.0
    ts_smoothing: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        positive_int("latent", self.latent)
        for name in ("n_init", "max_iter"):
            positive_int(name, getattr(self, name))
        for name in ("n_states", "n_actions"):
            if getattr(self, name) is not None:
                positive_int(name, getattr(self, name))
        if self.init not in INITS:
            raise InvalidConfigError(f"init: expected one of {INITS}, got {self.init!r}")
        for name in ("tol", "alpha", "rho", "ts_smoothing"):
            positive_float(name, getattr(self, name))
        positive_int("seed", self.seed, minimum=0)
        object.__setattr__(self, "tx_depends_on", tuple(self.tx_depends_on))
        bad = [f for f in self.tx_depends_on if f not in ("x", "s", "a")]
        if bad or not self.tx_depends_on:
            raise InvalidConfigError(f"tx_depends_on: expected factors among x, s, a, got "
                                     f"{list(self.tx_depends_on)}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tx_depends_on"] = list(self.tx_depends_on)
        return d


@dataclass(frozen=True, eq=False)
class LearnResult:
    """What ``learn`` produced: the model, its run folder, and the fit summary."""

    model: Any
    out: Path
    summary: dict = field(default_factory=dict)
    resumed: bool = False


def _inputs(config: LearnConfig) -> dict[str, str]:
    d = {"traces": file_digest(config.traces, "traces")}
    if config.specs is not None:
        d["specs"] = file_digest(config.specs, "specs")
    if config.task is not None and Path(config.task).suffix:
        d["task"] = file_digest(config.task, "task")
    return d


def learn(config: LearnConfig, out: str | Path, *,
          progress: Callable[[int, float], None] | None = None,
          on_warning: Callable[[str], None] | None = None) -> LearnResult:
    """Fit the AMM of ``config`` into the run folder ``out`` (module docs).
    ``progress(iteration, elbo)`` is called after every VI iteration; ``on_warning(line)``
    for each labelled transition class a PS1 spec forbids (the fit still runs; the lines
    are also in ``log.txt`` and ``fit.json``'s ``warnings``)."""
    from ..amm.data import read_traces
    from ..amm.learners import AMMLearner
    from ..amm.model import AgentMarkovModel
    from ..amm.label_check import ps1_label_conflicts
    from ..amm.spec_files import read_spec_document

    if not isinstance(config, LearnConfig):
        raise InvalidConfigError(f"config: expected a LearnConfig, got {type(config).__name__}")
    digests = _inputs(config)  # checks the input files exist, before any work
    specs, names = (read_spec_document(config.specs, n_latent=config.latent)
                    if config.specs is not None else (None, []))
    task = None
    if config.task is not None:
        from .tasks import resolve_task

        task, _ = resolve_task(config.task)
    run = open_run(out, {**config.to_dict(), "inputs": digests, "command": "learn"})
    model_path, fit_path = run / "model.npz", run / "fit.json"
    if model_path.exists() and fit_path.exists():
        from ..experiments._common import cached_json

        done = cached_json(fit_path, ("elbo", "n_iter"))
        if done is not None:
            return LearnResult(AgentMarkovModel.load(model_path), run, done, resumed=True)
    data = read_traces(config.traces)
    keep = parse_labels(config.labels, data.n_traces)
    if keep is not None:
        data = data.keep_labels(keep)
    S = config.n_states or (task.sizes[0] if task is not None else int(data.s.max()) + 1)
    A = config.n_actions or (task.n_actions[0] if task is not None else int(data.a.max()) + 1)
    T_s = task.human_T_s() if task is not None else None
    if T_s is not None and (T_s.shape[0], T_s.shape[1]) != (S, A):
        raise InvalidConfigError(f"task: its human has S={T_s.shape[0]}, A={T_s.shape[1]} but "
                                 f"n_states/n_actions say {S}, {A}")
    data.check_against(S, A, config.latent)
    warnings = ps1_label_conflicts(specs or [], data, names=names or None)
    for line in warnings:
        log(run, f"warning: {line}")
        if on_warning is not None:
            on_warning(line)
    learner = AMMLearner(config.latent, constraints=specs, init=config.init,
                         n_init=config.n_init, max_iter=config.max_iter, tol=config.tol,
                         alpha=config.alpha, rho=config.rho,
                         tx_depends_on=config.tx_depends_on, random_state=config.seed)
    if progress is not None and "callback" in learner.get_params():
        learner.set_params(callback=lambda run_, it, elbo, change: progress(it, elbo))
    log(run, f"fit: {data.n_traces} traces, {data.n_steps} steps, {data.n_labels} labelled "
             f"steps, K={config.latent}, S={S}, A={A}")
    t0 = time.perf_counter()
    if T_s is not None:
        learner.fit(data, T_s)
        model = learner.model_
    else:
        learner.fit(data, n_states=S, n_actions=A)
        m = learner.model_
        model = AgentMarkovModel(m.b_x, m.T_x, empirical_T_s(data, S, A, config.ts_smoothing),
                                 m.pi, m.b_s)
    seconds = time.perf_counter() - t0
    elbo = [float(v) for v in np.asarray(learner.elbo_)]
    summary = {"elbo": elbo, "n_iter": int(learner.n_iter_), "converged": bool(
        learner.converged_), "seconds": seconds, "n_latent": model.n_latent,
        "n_states": S, "n_actions": A, "n_traces": int(data.n_traces),
        "n_steps": int(data.n_steps), "labelled_steps": int(data.n_labels),
        "T_s": "task" if T_s is not None else f"empirical (smoothing {config.ts_smoothing:g})",
        "constraints": [repr(c) for c in specs] if specs else [],
        # the names the report shows (x0.. / a0.. only where none were given)
        "latent_names": names or [f"x{k}" for k in range(model.n_latent)],
        "action_names": list(task.human.actions) if task is not None and len(
            task.human.actions) == A else [f"a{k}" for k in range(A)],
        "warnings": warnings}
    model.save(model_path)
    atomic_write_json(fit_path, json.loads(json.dumps(summary)))
    log(run, f"done: {summary['n_iter']} iterations, ELBO {elbo[-1]:.6g}, "
             f"converged {summary['converged']}, {seconds:.2f} s")
    return LearnResult(model, run, summary)
