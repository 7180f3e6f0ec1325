"""Labelling curves of active hybrid learning (issue: which traces to label next).

For each domain, unit (trace or segment), acquisition and seed, a labelling loop:

1. ``n_start`` randomly chosen training traces are labelled (the same ones for every
   acquisition of a seed), the AMM is fitted;
2. each round, ``learner.suggest(train, budget, unit, acquisition)`` picks the next
   ``batch`` traces, or ``segments_per_round`` segments of ``L`` steps with ``L`` the mean
   training trace length over ``segments_per_round`` (so a round labels about one trace's
   worth of steps in either unit); an oracle reveals their true labels and the learner is
   refitted, warm-started from the last fit (``fit(..., init=posterior_)``);
3. after every fit: wKL(T_x) (Eq. 4.37) against the reference model, and the Hamming
   distance of the decoded training traces and of the test traces (Munkres matching of the
   training traces, Sec. 4.9.1), against the number of labelled traces and labelled steps.

``random`` labels uniformly drawn units: the baseline. A ``Sup`` record per (domain, seed)
fits every training label: the fully supervised figure the goal is stated against.

Domains: ``sandwich`` (Table 4.4's simulated human, ``tx_depends_on=("x", "s")``),
``highway`` (Table 4.3's police car, ``K = 2`` learned parametrically) and ``overcooked``
(the 2019 human-human games of one layout, the subtask annotations of
:func:`adacorl.datasets.overcooked.subtask_labels` as the labels; the steps after a
trace's last subtask change have no annotation and are dropped). Overcooked has no true
model, so its wKL(T_x) is against the fully supervised fit (its own ``Sup`` is then 0).

The run folder (resumable): ``config.json``, ``records/<domain>-<unit>-<acquisition>-<seed>
.json`` (one per job, written by the job), ``active-learning.json`` (summary and curves),
``curves.csv``, ``active-learning.svg``. Jobs run serially, on ``workers`` processes or on
Dask (``scheduler``), like the other tables.

Goal of the issue: within 10 % of the fully supervised figure with >= 50 % fewer labels
than random. :func:`labels_to_reach` gives, per curve, the first number of labelled traces
(steps) whose mean over seeds is within 10 % of ``Sup``'s mean (``value <= 1.1 * sup``), or
None when the curve does not get there within its rounds (it then needs more than its last
count). ``goal_met`` is True only where that holds for certain (``n <= 0.5 * n_random``,
with ``n_random`` replaced by random's last count, a lower bound, where random never got
there), False where it fails for certain, None where the rounds cannot tell.
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_json, atomic_write_text
from .._validate import positive_int
from ..amm.active import ACQUISITIONS, UNITS
from ..errors import InvalidConfigError
from ._common import cached_json, clean, open_run_folder

__all__ = ["DOMAINS", "CRITERIA", "Config", "run", "run_job", "summarise", "labels_to_reach",
           "GOAL", "print_summary", "results_markdown", "reach_cell"]

DOMAINS = ("sandwich", "highway", "overcooked")
GOAL = ("within 10 % of the fully supervised figure with >= 50 % fewer labels than random")
_METRICS = ("wkl_T_x", "hamming_train", "hamming_test")


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (``config.json``). Per domain: training / test traces
    (``n_train``, ``n_test``: dicts by domain; Overcooked takes the first traces of its
    train / test split of ``layout``, at most ``max_steps`` steps each). Loop: ``n_start``
    labelled traces first, ``rounds`` rounds of ``batch`` traces or ``segments_per_round``
    segments (module doc).
    Learner: ``max_iter`` / ``tol`` (VI), ``n_samples`` (EIG draws), ``diversity``."""

    domains: tuple[str, ...] = DOMAINS
    units: tuple[str, ...] = ("trace", "segment")
    acquisitions: tuple[str, ...] = ("random", "entropy", "eig", "density")
    n_seeds: int = 10
    seed: int = 0
    n_train: tuple[tuple[str, int], ...] = (("sandwich", 10), ("highway", 10),
                                            ("overcooked", 10))
    n_test: tuple[tuple[str, int], ...] = (("sandwich", 8), ("highway", 10),
                                           ("overcooked", 6))
    layout: str = "cramped_room"
    max_steps: int | None = 400
    n_start: int = 1
    rounds: int = 8
    batch: int = 1
    segments_per_round: int = 10
    max_iter: int = 100
    tol: float = 1e-5
    n_samples: int = 32
    diversity: float = 0.5

    def __post_init__(self) -> None:
        for name, known in (("domains", DOMAINS), ("units", UNITS),
                            ("acquisitions", ACQUISITIONS)):
            vals = tuple(getattr(self, name))
            bad = [v for v in vals if v not in known]
            if bad or not vals or len(set(vals)) != len(vals):
                raise InvalidConfigError(f"{name}: expected distinct names among {known}, got "
                                         f"{getattr(self, name)!r}")
            object.__setattr__(self, name, vals)
        for name in ("n_train", "n_test"):
            d = dict(getattr(self, name))
            missing = [k for k in self.domains if k not in d]
            if missing:
                raise InvalidConfigError(f"{name}: no size for domain(s) {missing}")
            for k, v in d.items():
                positive_int(f"{name}[{k}]", v)
            object.__setattr__(self, name, tuple(sorted(d.items())))
        for name in ("n_seeds", "n_start", "rounds", "batch", "segments_per_round",
                     "max_iter", "n_samples"):
            positive_int(name, getattr(self, name))
        positive_int("seed", self.seed, minimum=0)
        if self.max_steps is not None:
            positive_int("max_steps", self.max_steps, minimum=2)
        for k, v in dict(self.n_train).items():
            if k in self.domains and self.n_start + self.rounds * self.batch > v:
                raise InvalidConfigError(
                    f"rounds: n_start + rounds * batch = {self.n_start + self.rounds * self.batch}"
                    f" traces exceed n_train[{k}] = {v}")

    def size(self, which: str, domain: str) -> int:
        return dict(getattr(self, which))[domain]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("domains", "units", "acquisitions"):
            d[k] = list(d[k])
        for k in ("n_train", "n_test"):
            d[k] = dict(getattr(self, k))
        return d


# ---------------------------------------------------------------------- domains
@dataclass(frozen=True)
class Problem:
    """One seed of a domain: fully labelled ``train`` / ``test``, ``T_s`` (or None),
    the reference model for wKL (None: the Sup fit), ``K`` and the learner's options."""

    train: Any
    test: Any
    T_s: Any
    truth: Any
    K: int
    options: dict


def _trim_unknown(data):
    """Drop the unlabelled steps (Overcooked: after a trace's last subtask change) and the
    traces left with fewer than 2 steps."""
    from ..amm.data import Trajectories

    keep = data.x >= 0
    parts = [(s[k], a[k], x[k]) for s, a, x, k in zip(data.split(data.s), data.split(data.a),
                                                     data.split(data.x), data.split(keep))
             if k.sum() >= 2]
    return Trajectories.from_lists([p[0] for p in parts], [p[1] for p in parts],
                                   x=[p[2] for p in parts])


def make_problem(config: Config, domain: str, seed: int) -> Problem:
    ss = np.random.SeedSequence([config.seed, DOMAINS.index(domain), seed])
    tr, te = (np.random.default_rng(s) for s in ss.spawn(2))
    n_tr, n_te = config.size("n_train", domain), config.size("n_test", domain)
    if domain == "sandwich":
        from ..domains.sandwich import SandwichTask

        task = SandwichTask()
        return Problem(task.generate(n_tr, seed=tr), task.generate(n_te, seed=te), task.T_s,
                       task.true_model(), task.n_latent, {"tx_depends_on": ("x", "s")})
    if domain == "highway":
        from ..domains.highway import Highway

        hw = Highway()
        return Problem(hw.generate(n_tr, seed=tr), hw.generate(n_te, seed=te), hw.T_s,
                       hw.true_model(), hw.n_latent, {})
    from ..datasets.overcooked import load

    def first(split: str, n: int):
        d = _trim_unknown(load(config.layout, split).traces)
        if config.max_steps is not None:
            d = _truncate(d, config.max_steps)
        return d.subset(np.arange(min(n, d.n_traces)))

    train, test = first("train", n_tr), first("test", n_te)
    lay = load(config.layout, "train")
    S, A = lay.n_states, lay.n_actions
    return Problem(train, test, None, None, lay.n_latent, {"n_states": S, "n_actions": A})


def _truncate(data, max_steps: int):
    from ..amm.data import Trajectories

    cut = lambda v: [p[:max_steps] for p in data.split(v)]  # noqa: E731
    return Trajectories.from_lists(cut(data.s), cut(data.a), x=cut(data.x))


# ---------------------------------------------------------------------- one job
def _learner(problem: Problem, config: Config, seed: int):
    from ..amm.learners import AMMLearner

    kw = {k: v for k, v in problem.options.items() if k not in ("n_states", "n_actions")}
    return AMMLearner(problem.K, max_iter=config.max_iter, tol=config.tol, random_state=seed,
                      unlabelled_tail="infer", **kw)


def _fit(learner, data, problem: Problem, init=None):
    sizes = {k: problem.options[k] for k in ("n_states", "n_actions") if k in problem.options}
    if problem.T_s is not None:
        return learner.fit(data, problem.T_s, init=init)
    return learner.fit(data, init=init, **sizes)


def _score(learner, problem: Problem, reference) -> dict[str, float]:
    from ..metrics import hamming_distance, match_latent, weighted_kl

    K = problem.K
    m = match_latent(problem.train.x, learner.labels_, K, learner.model_.n_latent)
    pred = learner.predict(problem.test.without_labels())
    ref = problem.truth if problem.truth is not None else reference
    wkl = weighted_kl(ref, learner.model_, problem.train, m)["T_x"] if ref is not None else 0.0
    return {"wkl_T_x": float(wkl),
            "hamming_train": hamming_distance(problem.train.x, learner.labels_, matching=m),
            "hamming_test": hamming_distance(problem.test.x, pred, matching=m)}


def _sup_fit(problem: Problem, config: Config, seed: int):
    """The fully supervised learner (every training label)."""
    learner = _learner(problem, config, seed)
    return _fit(learner, problem.train, problem)


def run_job(config: Config, domain: str, unit: str, acquisition: str, seed: int,
            out: str | None = None) -> dict[str, Any]:
    """One labelling curve (module doc); ``acquisition="Sup"`` the fully supervised fit.
    With ``out`` the record is written to ``out/records/`` (atomically) by the job."""
    t0, c0 = time.perf_counter(), time.process_time()
    problem = make_problem(config, domain, seed)
    learner_seed = int(np.random.SeedSequence([config.seed, 7, seed]).generate_state(1)[0])
    sup = _sup_fit(problem, config, learner_seed) if (
        acquisition == "Sup" or problem.truth is None) else None
    ref = None if sup is None else sup.model_  # the reference where there is no truth
    rec: dict[str, Any] = {"domain": domain, "unit": unit, "acquisition": acquisition,
                           "seed": seed}
    if acquisition == "Sup":
        rec["points"] = [{"n_traces": problem.train.n_traces, "n_steps": problem.train.n_steps,
                          **_score(sup, problem, ref), "n_iter": int(sup.n_iter_)}]
    else:
        rng = np.random.default_rng([config.seed, 11, seed])
        first = np.sort(rng.choice(problem.train.n_traces, config.n_start, replace=False))
        data = problem.train.without_labels()
        x = np.full(data.n_steps, -1, np.int64)
        for i in first:
            sl = slice(problem.train.offsets[i], problem.train.offsets[i + 1])
            x[sl] = problem.train.x[sl]
        data = data.with_labels(x)
        learner = _learner(problem, config, learner_seed)
        _fit(learner, data, problem)
        points = [_point(learner, data, problem, ref)]
        budget = config.batch if unit == "trace" else config.segments_per_round
        seg_len = max(1, int(round(problem.train.lengths.mean() / config.segments_per_round)))
        rec["segment_length"] = seg_len
        for r in range(config.rounds):
            from ..amm.active.units import make_units

            pool = int(np.sum(~make_units(data, unit, seg_len).labelled))
            if pool == 0:
                break
            sug = learner.suggest(data, budget=min(budget, pool), unit=unit,
                                  acquisition=acquisition, segment_length=seg_len,
                                  n_samples=config.n_samples, diversity=config.diversity,
                                  random_state=[config.seed, 13, seed, r])
            data = sug.label(data, problem.train.x)
            _fit(learner, data, problem, init=learner.posterior_)
            points.append(_point(learner, data, problem, ref))
        rec["points"] = points
    rec["seconds"] = time.perf_counter() - t0
    rec["cpu_seconds"] = time.process_time() - c0
    rec["commit"] = _commit()  # a resumed run may hold records of several commits
    if out is not None:
        atomic_write_json(Path(out) / "records" / _record_name(domain, unit, acquisition, seed),
                          clean(rec))
    return rec


def _point(learner, data, problem: Problem, ref) -> dict[str, Any]:
    lab = data.x >= 0
    n_traces = int(np.sum(np.add.reduceat(lab.astype(np.int64), data.offsets[:-1]) > 0))
    return {"n_traces": n_traces, "n_steps": int(lab.sum()), **_score(learner, problem, ref),
            "n_iter": int(learner.n_iter_)}


def _record_name(domain: str, unit: str, acquisition: str, seed: int) -> str:
    return f"{domain}-{unit}-{acquisition}-{seed:03d}.json"


# ---------------------------------------------------------------------- summary
def labels_to_reach(xs: list[float], ys: list[float], target: float) -> float | None:
    """The first ``x`` whose ``y <= target`` (None if none)."""
    for x, y in zip(xs, ys):
        if y is not None and y <= target:
            return x
    return None


CRITERIA = ("rel", "gap")
"""How "within 10 % of the fully supervised figure" is read: ``rel`` -- ``value <= 1.1 *
sup`` (unreachable where ``sup`` is 0: Overcooked's wKL against its own Sup fit, training
Hamming); ``gap`` -- the gap to Sup closed to a tenth of where the curves start,
``value <= sup + 0.1 * (start - sup)`` (``start``: the first fit, ``n_start`` labelled
traces, the same for every acquisition of a seed)."""


def summarise(config: Config, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean curves over seeds, the Sup figures, and labels-to-reach against the goal for each
    of :data:`CRITERIA` (module doc)."""
    out: dict[str, Any] = {}
    for domain in config.domains:
        sup = [r for r in records if r["domain"] == domain and r["acquisition"] == "Sup"]
        if not sup:
            continue
        sup_mean = {k: float(np.mean([r["points"][0][k] for r in sup])) for k in _METRICS}
        total = {"trace": float(np.mean([r["points"][0]["n_traces"] for r in sup])),
                 "segment": float(np.mean([r["points"][0]["n_steps"] for r in sup]))}
        d: dict[str, Any] = {"sup": sup_mean, "units": {}}
        for unit in config.units:
            u: dict[str, Any] = {}
            x_key = "n_traces" if unit == "trace" else "n_steps"
            for acq in config.acquisitions:
                rs = [r for r in records if (r["domain"], r["unit"], r["acquisition"]) ==
                      (domain, unit, acq)]
                if not rs:
                    continue
                n_pts = min(len(r["points"]) for r in rs)
                pts = np.array([[[p[k] for k in (x_key, *_METRICS)] for p in r["points"][:n_pts]]
                                for r in rs], dtype=np.float64)  # (seeds, points, 1 + metrics)
                mean = pts.mean(axis=0)
                sd = pts.std(axis=0, ddof=1) if len(rs) > 1 else np.zeros(pts.shape[1:])
                curve = {"x": mean[:, 0].tolist()}
                for m, key in enumerate(_METRICS):
                    curve[key] = mean[:, m + 1].tolist()
                    curve[key + "_sd"] = sd[:, m + 1].tolist()
                u[acq] = {"curve": curve, "n_seeds": len(rs)}
            starts = {k: float(np.mean([v["curve"][k][0] for v in u.values()])) for k in _METRICS}
            for acq, v in u.items():
                v["labels_to_reach"], v["reached"] = {}, {}
                for crit in CRITERIA:
                    for key in _METRICS:
                        s0, target = starts[key], sup_mean[key]
                        target = 1.1 * target if crit == "rel" else target + 0.1 * (s0 - target)
                        r = labels_to_reach(v["curve"]["x"], v["curve"][key], target)
                        v["reached"][f"{crit}:{key}"] = r is not None
                        v["labels_to_reach"][f"{crit}:{key}"] = r
            rand = u.get("random")
            for acq, v in u.items():
                v["goal_met"] = {k: (None if rand is None or acq == "random" else
                                     _goal(r, v["curve"]["x"][-1],
                                           rand["labels_to_reach"][k], rand["curve"]["x"][-1],
                                           total[unit]))
                                 for k, r in v["labels_to_reach"].items()}
            d["units"][unit] = u
        out[domain] = d
    return out


def _goal(mine: float | None, my_last: float, rand: float | None, rand_last: float,
          total: float) -> bool | None:
    """``mine <= 0.5 * rand`` where the rounds decide it. A count not reached within the
    rounds (None) is above that curve's last count and at most ``total`` (Sup, with every
    label, is there by definition)."""
    r_low, r_high = (rand, rand) if rand is not None else (rand_last, total)
    if mine is not None:
        if mine <= 0.5 * r_low:
            return True
        return False if mine > 0.5 * r_high else None
    return False if my_last >= 0.5 * r_high else None


# ---------------------------------------------------------------------- the run
def _jobs(config: Config):
    for domain in config.domains:
        for seed in range(config.n_seeds):
            yield domain, "trace", "Sup", seed
            for unit in config.units:
                for acq in config.acquisitions:
                    yield domain, unit, acq, seed


def _commit() -> str | None:
    """The checkout's commit, ``+dirty`` when tracked files differ from it (None outside a
    git checkout)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], capture_output=True, text=True, timeout=10,
                              cwd=Path(__file__).parent).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("+dirty" if dirty else "")) or None


def run(config: Config | None = None, out: str | Path = "results/active-learning", *,
        workers: int = 1, scheduler: str | None = None, verbose: int = 1) -> dict[str, Any]:
    """Run (or resume) the experiment into the run folder ``out``; returns the result dict
    (also ``active-learning.json``)."""
    from rich.progress import Progress

    from ._parallel import check_scheduler, map_jobs

    config = Config() if config is None else config
    if not isinstance(config, Config):
        raise InvalidConfigError(f"config: expected an active_learning.Config, got "
                                 f"{type(config).__name__}")
    scheduler = check_scheduler(scheduler)
    positive_int("workers", workers)
    if "overcooked" in config.domains:  # the data are there, before any work
        from ..datasets.overcooked import find_data_dir

        find_data_dir()
    ident = {"experiment": "active-learning", **config.to_dict()}
    folder = open_run_folder(out, ident, ident)
    jobs, records = [], []
    for job in _jobs(config):
        rec = cached_json(folder / "records" / _record_name(*job), ("points",))
        if rec is None:
            jobs.append(job)
        else:
            records.append(rec)
    t0, commit = time.perf_counter(), _commit()  # the code that runs, before any work
    with Progress(disable=not verbose) as bar:
        tid = bar.add_task("active learning", total=len(jobs) + len(records),
                           completed=len(records))

        def done(rec: dict[str, Any]) -> None:
            records.append(rec)
            bar.update(tid, advance=1, description=f"{rec['domain']} {rec['unit']} "
                                                   f"{rec['acquisition']} seed {rec['seed']}")

        map_jobs(run_job, [(config, *j, str(folder)) for j in jobs], workers=workers,
                 scheduler=scheduler, on_done=done)
    records.sort(key=lambda r: (r["domain"], r["unit"], r["acquisition"], r["seed"]))
    result = {"experiment": "active-learning", "goal": GOAL, "config": config.to_dict(),
              "summary": summarise(config, records), "records": records,
              "wall_seconds_this_run": time.perf_counter() - t0,
              "job_seconds": float(sum(r["seconds"] for r in records)),
              "job_cpu_seconds": float(sum(r["cpu_seconds"] for r in records)),
              "commit": commit,
              "record_commits": sorted({str(r.get("commit")) for r in records}),
              "machine": f"{platform.node()} ({platform.machine()}, "
                                              f"{os.cpu_count()} CPUs)"}
    atomic_write_json(folder / "active-learning.json", clean(result))
    atomic_write_text(folder / "curves.csv", _curves_csv(result["summary"]))
    from ..viz.active_curves import curves_figure
    from ..viz.plots import to_svg

    atomic_write_text(folder / "active-learning.svg", to_svg(curves_figure(result["summary"])))
    return result


def _curves_csv(summary: dict[str, Any]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["domain", "unit", "acquisition", "x", *_METRICS, "n_seeds"])
    for domain, d in summary.items():
        for unit, u in d["units"].items():
            for acq, v in u.items():
                c = v["curve"]
                for i, x in enumerate(c["x"]):
                    w.writerow([domain, unit, acq, x, *(repr(c[k][i]) for k in _METRICS),
                                v["n_seeds"]])
        w.writerow([domain, "-", "Sup", "all", *(repr(d["sup"][k]) for k in _METRICS), ""])
    return buf.getvalue()


def reach_cell(v: dict[str, Any], key: str) -> str:
    """``"618 (goal met)"``, ``">9"``, ... for one acquisition's summary ``v``."""
    r, g = v["labels_to_reach"][key], v["goal_met"][key]
    text = f"{r:.0f}" if r is not None else f">{v['curve']['x'][-1]:.0f}"
    return text + ("" if g is None else (" (goal met)" if g else " (not met)"))


_reach_cell = reach_cell


def print_summary(result: dict[str, Any], console=None) -> None:
    """A rich table per domain and unit: final figures and the labels each acquisition needs
    to come within 10 % of Sup (each criterion of :data:`CRITERIA`; ">n": not within the
    rounds; "goal met" / "not met": >= 50 % fewer labels than random or not, where the rounds
    tell)."""
    from rich.table import Table

    from ._common import print_table

    for domain, d in result["summary"].items():
        for unit, u in d["units"].items():
            what = "traces" if unit == "trace" else "steps"
            t = Table(title=f"{domain}, {unit}s: labelled {what} to come within 10 % of Sup "
                            f"(Sup: " + ", ".join(f"{k} {v:.3f}" for k, v in d["sup"].items())
                            + ")")
            t.add_column("acquisition")
            for k in _METRICS:
                t.add_column(f"{k} last", justify="right")
            keys = [f"{c}:{k}" for c in CRITERIA for k in _METRICS]
            for k in keys:
                t.add_column(k, justify="right")
            for acq, v in u.items():
                row = [acq] + [f"{v['curve'][k][-1]:.3f}" for k in _METRICS]
                for k in keys:
                    row.append(_reach_cell(v, k))
                t.add_row(*row)
            print_table(t, console, min_width=160)


def results_markdown(result: dict[str, Any]) -> str:
    """The run as markdown tables (benchmarks/RESULTS.md): per domain and unit, the mean
    curve of wKL(T_x) and Hamming (test) per acquisition, then the labels each needs to come
    within 10 % of Sup under both readings, and whether that is >= 50 % fewer than random."""
    out = []
    for domain, d in result["summary"].items():
        sup = d["sup"]
        for unit, u in d["units"].items():
            what = "traces" if unit == "trace" else "steps"
            out.append(f"**{domain}, {unit}s** (Sup: wKL(T_x) {sup['wkl_T_x']:.3f}, Hamming "
                       f"train {sup['hamming_train']:.3f}, test {sup['hamming_test']:.3f}; "
                       f"mean of {next(iter(u.values()))['n_seeds']} seeds)\n")
            xs = next(iter(u.values()))["curve"]["x"]
            out.append(f"| labelled {what} | " + " | ".join(f"{x:.0f}" for x in xs) + " |")
            out.append("| --- |" + " --- |" * len(xs))
            for key, label in (("wkl_T_x", "wKL(T_x)"), ("hamming_test", "Hamming test")):
                for acq, v in u.items():
                    out.append(f"| {label}, {acq} | " + " | ".join(
                        f"{y:.3f}" for y in v["curve"][key]) + " |")
            out.append("")
            keys = [f"{c}:{k}" for c in CRITERIA for k in ("wkl_T_x", "hamming_test")]
            out.append(f"| {what} to 10 % of Sup | " + " | ".join(keys) + " |")
            out.append("| --- |" + " --- |" * len(keys))
            for acq, v in u.items():
                out.append(f"| {acq} | " + " | ".join(_reach_cell(v, k) for k in keys) + " |")
            out.append("")
    return "\n".join(out)
