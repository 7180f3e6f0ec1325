"""Which VI start finds the better optimum? (adacorl.amm.init on the sandwich task)

Run: .venv/bin/python benchmarks/bench_amm_init.py [--quick]

On the Table 4.4 trials (sandwich task, 16 unlabelled training traces, K = 5, T_x tied to
(x, s), max_iter = 500, tol = 1e-6) every start is run with the same learner seed and
scored by what a user can see -- the final ELBO -- and, for the record only, by the
Munkres-matched Hamming distance to the true intents. Starts: random, Gibbs (50 sweeps),
random with 10 short restarts (init_iter = 20), k-means on windowed histograms for a few
windows, and VI seeded with the true labels (an oracle, not a usable start). Then the Unsup
and Semi-Sup columns of Table 4.4 before (random, max_iter = 100) and after (the new
defaults). Results go to benchmarks/RESULTS.md (section "AMM initialisation").
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_amm_learn import cpu_name, write_section  # noqa: E402

from adacorl.amm import init as amm_init  # noqa: E402
from adacorl.amm.learners import AMMLearner  # noqa: E402
from adacorl.experiments import table_4_4  # noqa: E402
from adacorl.metrics import hamming_distance  # noqa: E402

WINDOWS = ((0, 10), (0, 5), (0, 20), (5, 5), (10, 10))


class _WindowLearner(AMMLearner):
    """AMMLearner whose k-means start uses another feature window (bench only)."""

    window = amm_init.DEFAULT_WINDOW

    def _initial(self, plan, prior, data, T_s, rng):
        return amm_init.kmeans_posterior(prior, data, rng, window=self.window)


class _OracleLearner(AMMLearner):
    """VI started from the counts of the true labels (an upper reference, not a method)."""

    truth = None

    def _initial(self, plan, prior, data, T_s, rng):
        return amm_init.posterior_from_labels(prior, data, self.truth)


def starts(trial):
    kw = dict(max_iter=500)
    yield "random", trial.learner(init="random", **kw)
    yield "gibbs (50 sweeps)", trial.learner(init="gibbs", **kw)
    yield "random, n_init=10, init_iter=20", trial.learner(init="random", n_init=10,
                                                           init_iter=20, **kw)
    for w in WINDOWS:
        L = _WindowLearner(**trial.learner(init="kmeans", **kw).get_params())
        L.window = w
        yield f"kmeans, window {w}" + (" (default)" if w == amm_init.DEFAULT_WINDOW else ""), L
    L = _OracleLearner(**trial.learner(**kw).get_params())
    L.truth = trial.train.x
    yield "oracle: VI from the true labels", L


def bench_starts(n_trials: int) -> list[str]:
    cfg = table_4_4.Config(n_trials=n_trials)
    res: dict[str, list[tuple[float, float, int, bool, float]]] = {}
    for i in range(n_trials):
        trial = table_4_4.make_trial(cfg, i)
        data = trial.train.without_labels()
        for name, learner in starts(trial):
            t0 = time.perf_counter()
            learner.fit(data, trial.task.T_s)
            sec = time.perf_counter() - t0
            h = hamming_distance(trial.train.x, learner.labels_, 5)
            res.setdefault(name, []).append(
                (learner.elbo_[-1], h, learner.n_iter_, learner.converged_, sec))
    best_random = np.array([r[0] for r in res["random"]])
    rows = ["| start | final ELBO (mean) | trials with ELBO > random | Hamming train (mean) "
            "| iterations mean / max | converged | fit s (mean) |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, v in res.items():
        a = np.array([r[:3] for r in v], dtype=float)
        wins = int(np.sum(a[:, 0] > best_random + 1e-9))
        rows.append(f"| {name} | {a[:, 0].mean():.1f} | {wins}/{n_trials} | {a[:, 1].mean():.3f} "
                    f"| {a[:, 2].mean():.0f} / {a[:, 2].max():.0f} | "
                    f"{sum(r[3] for r in v)}/{n_trials} | {np.mean([r[4] for r in v]):.2f} |")
    return rows


def bench_table(n_trials: int) -> list[str]:
    before = table_4_4.run(n_trials, columns=["Unsup", "Semi-Sup"], init="random", max_iter=100)
    after = table_4_4.run(n_trials, columns=["Unsup", "Semi-Sup"])
    rows = ["| column | metric | before (random, max_iter=100) | after (kmeans, max_iter=300) "
            "| thesis |", "| --- | --- | --- | --- | --- |"]
    for col in ("Unsup", "Semi-Sup"):
        for key, label in table_4_4.METRICS:
            b, a = before.summary[col][key], after.summary[col][key]
            rows.append(f"| {col} | {label} | {b['mean']:.3f} ± {b['sd']:.3f} | "
                        f"{a['mean']:.3f} ± {a['sd']:.3f} | {a['thesis']:.3f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="3 trials instead of 10")
    args, _ = ap.parse_known_args()
    n = 3 if args.quick else 10
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    rows = bench_starts(n)
    table = bench_table(n)
    header = [
        "", "## AMM initialisation (bench_amm_init.py)", "",
        f"Machine: {cpu_name()} ({os.cpu_count()} logical CPUs, shared; load average {load:.1f} "
        f"at the start), Python {sys.version.split()[0]}, numpy {np.__version__}. Command: "
        f"`.venv/bin/python benchmarks/bench_amm_init.py{' --quick' if args.quick else ''}` "
        f"({time.perf_counter() - t0:.0f} s).", "",
        f"Starts on the Unsup data of {n} Table 4.4 trials (K = 5, T_x tied to (x, s), "
        "max_iter = 500, tol = 1e-6, same learner seed). Pick by ELBO; the Hamming distance "
        "is shown for the record only (no start sees the labels, except the oracle row).", "",
    ]
    middle = ["", f"Table 4.4, {n} trials, before and after the new defaults "
              "(`.venv/bin/adacorl reproduce table-4.4 --columns Unsup,Semi-Sup "
              "[--init random --max-iter 100]`):", ""]
    text = "\n".join(header + rows + middle + table) + "\n"
    print(text)
    write_section(Path(__file__).with_name("RESULTS.md"), "## AMM initialisation", text)


if __name__ == "__main__":
    main()
