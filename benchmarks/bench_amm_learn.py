"""Speed of the parametric AMM learners, and agreement with a peer (hmmlearn's VI).

Run: .venv/bin/python benchmarks/bench_amm_learn.py [--quick]

1. VI (AMMLearner) on a sandwich-sized problem: K = 5 intents, S = 40, A = 6,
   16 traces x 200 steps: wall time per iteration, split into local step / global step.
2. Blocked Gibbs (GibbsSampler) on the same data: time per sweep.
3. Peer check: an AMM with one known state (S = 1) and T_x tied to x is a categorical HMM,
   so our VI and hmmlearn's VariationalCategoricalHMM run the same algorithm. Both start
   from the same Dirichlet parameters; we compare their ELBO after every iteration and
   their time per iteration.
Results go to benchmarks/RESULTS.md (section "AMM learners").
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from adacorl._io import atomic_write_text
from adacorl.amm import AgentMarkovModel
from adacorl.amm.learners.gibbs import GibbsSampler
from adacorl.amm.learners import AMMLearner
from adacorl.amm.estep import LocalStep
from adacorl.amm.posterior import DirichletPosterior, make_prior
from adacorl.amm.vi import elbo, global_update


def random_amm(K: int, S: int, A: int, seed: int, tx_depends_on=("x", "s", "a")) -> AgentMarkovModel:
    rng = np.random.default_rng(seed)
    T_s = rng.dirichlet(np.full(S, 0.3), size=(S, A))
    pi = rng.dirichlet(np.full(A, 0.3), size=(K, S))
    shape = [K if "x" in tx_depends_on else 1, S if "s" in tx_depends_on else 1,
             A if "a" in tx_depends_on else 1]
    T_x = rng.dirichlet(np.full(K, 0.5), size=shape) * 0.2
    T_x += 0.8 * np.eye(K).reshape((K,) + (1,) * 2 + (K,)) if shape[0] == K else 0.8 / K
    T_x /= T_x.sum(-1, keepdims=True)
    return AgentMarkovModel(np.full(K, 1.0 / K), T_x, T_s, pi)


def median_time(fn, repeats: int = 5) -> float:
    """Median wall time of ``repeats`` calls (the CPUs are shared; the median resists noise)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_vi_and_gibbs(n_iter: int, n_sweeps: int) -> list[str]:
    K, S, A = 5, 40, 6
    m = random_amm(K, S, A, seed=0)
    data = m.sample(16, 200, seed=1).without_labels()
    fit = AMMLearner(K, max_iter=n_iter, tol=0.0, random_state=0)
    per_iter = median_time(lambda: fit.fit(data, m.T_s)) / n_iter
    prior = make_prior(K, S, A)
    plan = LocalStep(data, {n: lam.shape for n, lam in prior.items()})
    post = fit.posterior_
    local = plan(post.expected_log())
    t_local = median_time(lambda: plan(post.replace().expected_log()), 20)  # fresh digammas
    t_global = median_time(lambda: elbo(local.log_z, global_update(prior, local.counts), prior), 20)
    gibbs = GibbsSampler(K, n_samples=n_sweeps, burn_in=0, random_state=0)
    per_sweep = median_time(lambda: gibbs.fit(data, m.T_s)) / n_sweeps
    return [
        f"| VI iteration (whole fit of {n_iter} iterations incl. setup and decoding, / {n_iter}) "
        f"| {per_iter * 1e3:.2f} ms |",
        f"| VI local step (tilde parameters + forward-backward) | {t_local * 1e3:.2f} ms |",
        f"| VI global step + ELBO (KL) | {t_global * 1e3:.2f} ms |",
        f"| Gibbs sweep (Dirichlet draws + FFBS), {n_sweeps} sweeps | {per_sweep * 1e3:.2f} ms |",
    ]


def bench_peer(n_iter: int) -> list[str]:
    try:
        from hmmlearn.vhmm import VariationalCategoricalHMM
    except ImportError:
        return ["| hmmlearn not installed (`make bench` installs it) | - |"]
    K, A = 4, 6
    m = random_amm(K, 1, A, seed=2, tx_depends_on=("x",))
    data = m.sample(16, 200, seed=3)
    data = data.without_labels()
    prior = make_prior(K, 1, A, alpha=1.0, rho=1.0, tx_depends_on=("x",))
    rng = np.random.default_rng(4)
    lam0 = DirichletPosterior(
        b_x=1.0 + rng.uniform(0, 16, K), T_x=1.0 + rng.uniform(0, 800, (K, 1, 1, K)),
        pi=1.0 + rng.uniform(0, 800, (K, 1, A)))
    # ours: the pure VI loop (local step, ELBO, global step)
    plan = LocalStep(data, {n: lam.shape for n, lam in prior.items()})
    ours, lam = [], lam0
    for _ in range(n_iter):
        local = plan(lam.expected_log())
        ours.append(elbo(local.log_z, lam, prior))
        lam = global_update(prior, local.counts)

    def our_loop() -> None:
        lam = lam0
        for _ in range(n_iter):
            local = plan(lam.expected_log())
            elbo(local.log_z, lam, prior)
            lam = global_update(prior, local.counts)

    t_ours = median_time(our_loop) / n_iter

    X = data.a.reshape(-1, 1)
    lengths = data.lengths

    def peer() -> "VariationalCategoricalHMM":
        h = VariationalCategoricalHMM(n_components=K, n_features=A, n_iter=1, tol=0.0,
                                      init_params="", params="ste", implementation="log")
        h.startprob_prior_ = prior.b_x.copy()
        h.transmat_prior_ = prior.T_x[:, 0, 0, :].copy()
        h.emissionprob_prior_ = prior.pi[:, 0, :].copy()
        h.startprob_posterior_ = lam0.b_x.copy()
        h.transmat_posterior_ = lam0.T_x[:, 0, 0, :].copy()
        h.emissionprob_posterior_ = lam0.pi[:, 0, :].copy()
        return h

    h = peer()
    theirs = []
    for _ in range(n_iter):
        h.fit(X, lengths)
        theirs.append(h.monitor_.history[-1])
    def their_loop() -> None:
        h = peer()
        h.n_iter = n_iter
        h.fit(X, lengths)

    t_theirs = median_time(their_loop) / n_iter
    diff = np.max(np.abs(np.asarray(ours) - np.asarray(theirs)) / np.abs(theirs))
    return [
        f"| HMM special case (K={K}, A={A}, 16 x 200): adacorl VI iteration (median of 5 runs) "
        f"| {t_ours * 1e3:.2f} ms |",
        f"| same, hmmlearn 0.3.3 VariationalCategoricalHMM iteration (median of 5 fits) "
        f"| {t_theirs * 1e3:.2f} ms |",
        f"| max relative ELBO difference over {n_iter} iterations (same start) | {diff:.2e} |",
    ]


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer iterations")
    args, _ = ap.parse_known_args()  # run_all.py may pass options meant for others
    n_iter, n_sweeps = (5, 5) if args.quick else (30, 30)
    rows = bench_vi_and_gibbs(n_iter, n_sweeps) + bench_peer(n_iter)
    header = [
        "", "## AMM learners (bench_amm_learn.py)", "",
        f"Machine: {cpu_name()} ({os.cpu_count()} logical CPUs, shared; load average "
        f"{os.getloadavg()[0]:.1f} at the start, so timings are noisy), Python "
        f"{sys.version.split()[0]}, numpy {np.__version__}. "
        f"Command: `.venv/bin/python benchmarks/bench_amm_learn.py{' --quick' if args.quick else ''}`",
        "", "| measurement | value |", "| --- | --- |",
    ]
    text = "\n".join(header + rows) + "\n"
    print(text)
    write_section(Path(__file__).with_name("RESULTS.md"), "## AMM learners", text)


def write_section(path: Path, title: str, text: str) -> None:
    """Replace this benchmark's section of RESULTS.md (from ``title`` to the next ``## ``)."""
    old = path.read_text() if path.exists() else "# Benchmark results\n"
    start = old.find("\n" + title)
    if start < 0:
        new = old.rstrip("\n") + "\n" + text
    else:
        end = old.find("\n## ", start + 1)
        new = old[:start].rstrip("\n") + "\n" + text + ("" if end < 0 else old[end:])
    atomic_write_text(path, new)


if __name__ == "__main__":
    main()
