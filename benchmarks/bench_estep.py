"""One AMM E-step (forward-backward + expected counts) against hmmlearn and dynamax.

Sizes (issue 2): 1,000 traces x 200 steps, K = 5 latent states, S = 50 states, A = 100
actions. Three implementations see the same traces:

* adacorl ``forward_backward`` (Rust, all traces in one call, counts for b_x, T_x, pi), with
  the AMM's input-dependent ``T_x`` of shape (K, S, A, K) and with a stationary one (K, 1, 1, K);
* hmmlearn ``CategoricalHMM(implementation="scaling")``: a stationary HMM whose symbol is
  the pair (s, a) (S * A = 5,000 symbols, emission ``pi[x, s, a] / S``), timed for one EM
  iteration (``fit`` with ``n_iter=1``) and for its E-step alone (``_do_estep``);
* dynamax ``hmm_smoother`` vmapped over traces with the per-step transition matrices
  ``T_x[:, s_t, a_t, :]`` gathered beforehand (float64, timed after the jit warm-up).

The log normalisers are cross-checked between the three before any figure is reported.

The adacorl rows are also timed on one rayon thread (a child process with
``RAYON_NUM_THREADS=1``): its CPU time is the cost of an E-step on one core, the figure the
goal of issue 14 is stated in, and the one to set against single-threaded hmmlearn. One
small call (one 200-step trace at K = 20, S = 50, A = 100, T_x on (x, s, a)) shows the fixed
cost of a call, beside numpy's ``exp`` of that T_x table.

Run: ``.venv/bin/python benchmarks/bench_estep.py [--repeats 5] [--write]``; ``--write``
replaces this benchmark's section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np
from _results import machine, write_section

from adacorl.amm import AgentMarkovModel
from adacorl.amm.inference import forward_backward

I, N, K, S, A = 1000, 200, 5, 50, 100


def _rows(rng, shape, conc=1.0):
    return rng.dirichlet(np.full(shape[-1], conc), size=shape[:-1])


def _best(fn, repeats):
    """Median and minimum wall time and median process CPU time of ``repeats`` calls (s).

    CPU time sums all threads; it is reported because the shared machine may be loaded.
    """
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), min(wall), statistics.median(cpu)


def _problem(n_traces=I, length=N, k=K, seed=0):
    rng = np.random.default_rng(seed)
    T_x = _rows(rng, (k, S, A, k), 0.5) * 0.5 + 0.5 * np.eye(k)[:, None, None, :]
    model = AgentMarkovModel(_rows(rng, (k,)), T_x, _rows(rng, (S, A, S), 0.2),
                             _rows(rng, (k, S, A), 0.3))
    data = model.sample(n_traces, length, seed=1).without_labels()  # unsupervised E-step
    with np.errstate(divide="ignore"):
        logs = np.log(model.b_x), np.log(model.T_x), np.log(model.pi)
    return model, data, logs


def _adacorl_rows(data, lb, lt, lp, lt_stat, repeats):
    """The adacorl timings: ``{name: (median wall, min wall, median CPU)}``."""
    out = {
        "full": _best(lambda: forward_backward(data, lb, lt, lp, return_gamma=False), repeats),
        "full_gamma": _best(lambda: forward_backward(data, lb, lt, lp), repeats),
        "stat": _best(lambda: forward_backward(data, lb, lt_stat, lp, return_gamma=False),
                      repeats),
    }
    _, small, (sb, st, sp) = _problem(1, N, 20)
    out["small"] = _best(lambda: forward_backward(small, sb, st, sp, return_gamma=False),
                         4 * repeats)
    out["small_exp"] = _best(lambda: np.exp(st), 4 * repeats)
    return out


def _one_thread(repeats):
    """The adacorl timings of a child process on one rayon thread."""
    # numpy's BLAS threads too: their spinning after a BLAS call would count as CPU time.
    env = dict(os.environ, RAYON_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    res = subprocess.run([sys.executable, __file__, "--adacorl-only", "--repeats",
                          str(repeats)], env=env, capture_output=True, text=True, check=True)
    return {k: tuple(v) for k, v in json.loads(res.stdout.splitlines()[-1]).items()}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    ap.add_argument("--adacorl-only", action="store_true",
                    help="time adacorl alone and print its timings as JSON (for the 1-thread run)")
    args, _ = ap.parse_known_args(argv)

    model, data, (lb, lt, lp) = _problem()
    T_x = model.T_x
    T_stat = T_x.mean(axis=(1, 2))  # stationary counterpart, for the HMM peers' model class
    lt_stat = np.log(T_stat)[:, None, None, :]
    rows, ref = [], {}

    # ------------------------------------------------------------------ adacorl
    ours = forward_backward(data, lb, lt, lp, return_gamma=False)
    ours_stat = forward_backward(data, lb, lt_stat, lp, return_gamma=False)
    if args.adacorl_only:
        print(json.dumps(_adacorl_rows(data, lb, lt, lp, lt_stat, args.repeats)))
        return 0
    all_t = _adacorl_rows(data, lb, lt, lp, lt_stat, args.repeats)
    one_t = _one_thread(args.repeats)
    names = {"full": "T_x (K,S,A,K), counts", "full_gamma": "T_x (K,S,A,K), counts + gamma",
             "stat": "T_x (K,1,1,K), counts"}
    for key, what in names.items():
        rows.append((f"adacorl forward_backward, {what}", all_t[key]))
        rows.append((f"adacorl forward_backward, {what}, 1 thread", one_t[key]))
    rows += [("adacorl forward_backward, 1 trace x 200, K=20, T_x (K,S,A,K), 1 thread",
              one_t["small"]),
             ("numpy exp of that T_x table (20 x 50 x 100 x 20)", one_t["small_exp"])]
    ref["ours"], ref["ours_full"] = all_t["stat"], all_t["full"]
    ref["ours_1t"], ref["ours_full_1t"] = one_t["stat"], one_t["full"]

    # ------------------------------------------------------------------ hmmlearn
    try:
        from hmmlearn.hmm import CategoricalHMM

        X = (data.s * A + data.a).reshape(-1, 1)
        lengths = data.lengths

        def make():
            h = CategoricalHMM(n_components=K, n_features=S * A, n_iter=1, tol=0.0,
                               implementation="scaling", init_params="", params="ste")
            h.startprob_, h.transmat_ = model.b_x.copy(), T_stat.copy()
            h.emissionprob_ = (model.pi / S).reshape(K, S * A)
            return h

        h = make()
        h._check()
        ll_h = h.score(X, lengths)
        want = ours_stat.log_normalizer.sum() - data.n_steps * np.log(S)
        if not np.isclose(ll_h, want, rtol=1e-9, atol=1e-6):
            print(f"hmmlearn log-likelihood {ll_h} differs from ours {want}", file=sys.stderr)
            return 1
        t_fit = _best(lambda: make().fit(X, lengths), args.repeats)
        t_est = _best(lambda: h._do_estep(X, lengths), args.repeats)
        rows += [("hmmlearn CategoricalHMM scaling, fit n_iter=1", t_fit),
                 ("hmmlearn CategoricalHMM scaling, E-step only", t_est)]
        ref["hmmlearn_fit"], ref["hmmlearn_estep"] = t_fit, t_est
    except ImportError as exc:
        print(f"hmmlearn unavailable ({exc}); install the bench extra", file=sys.stderr)

    # ------------------------------------------------------------------ dynamax
    try:
        import jax

        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp
        from dynamax.hidden_markov_model.inference import hmm_smoother

        s2, a2 = data.s.reshape(I, N), data.a.reshape(I, N)
        trans = jnp.asarray(np.moveaxis(T_x[:, s2[:, :-1], a2[:, :-1], :], 0, 2))  # (I,N-1,K,K)
        loglik = jnp.asarray(np.moveaxis(lp[:, s2, a2], 0, 2))  # (I, N, K)
        init = jnp.asarray(model.b_x)
        smooth = jax.jit(jax.vmap(hmm_smoother, in_axes=(None, 0, 0)))

        def run():
            post = smooth(init, trans, loglik)
            post.smoothed_probs.block_until_ready()
            return post

        post = run()  # compile
        if not np.allclose(np.asarray(post.marginal_loglik), ours.log_normalizer, atol=1e-6):
            print("dynamax log-likelihood differs from ours", file=sys.stderr)
            return 1
        t_dyn = _best(run, args.repeats)
        rows.append(("dynamax hmm_smoother (vmap, jit, x64), T_x per step", t_dyn))
        ref["dynamax"] = t_dyn
    except ImportError as exc:
        print(f"dynamax/jax unavailable ({exc}); install the bench extra", file=sys.stderr)

    # ------------------------------------------------------------------ report
    lines = ["| implementation | median wall s | min wall s | median CPU s |",
             "| --- | ---: | ---: | ---: |"]
    lines += [f"| {name} | {med:.4f} | {mn:.4f} | {cpu:.4f} |" for name, (med, mn, cpu) in rows]

    def ratio(peer, mine):
        return (f"{peer[0] / mine[0]:.1f}x on median wall, {peer[1] / mine[1]:.1f}x on min wall, "
                f"{peer[2] / mine[2]:.1f}x on CPU time")

    ratios = []
    if "hmmlearn_fit" in ref:
        ratios.append("hmmlearn fit (1 EM iteration) / ours, same stationary model: "
                      + ratio(ref["hmmlearn_fit"], ref["ours"]))
        ratios.append("hmmlearn E-step / ours, same stationary model: "
                      + ratio(ref["hmmlearn_estep"], ref["ours"]))
        ratios.append("hmmlearn E-step / ours on 1 thread, same stationary model: "
                      + ratio(ref["hmmlearn_estep"], ref["ours_1t"]))
        ratios.append("hmmlearn E-step (stationary) / ours on 1 thread with T_x (K,S,A,K): "
                      + ratio(ref["hmmlearn_estep"], ref["ours_full_1t"]))
    if "dynamax" in ref:
        ratios.append("dynamax hmm_smoother / ours, both with T_x per (s, a): "
                      + ratio(ref["dynamax"], ref["ours_full"]))
    mach = machine()
    text = "\n".join(lines + [""] + [f"- {r}" for r in ratios])
    print(f"E-step, {I} traces x {N} steps, K={K}, S={S}, A={A}; {mach}")
    print(text)
    if args.write:
        write_section("bench_estep", [
            "## AMM E-step (`bench_estep.py`)", "",
            f"One E-step over {I} traces x {N} steps, K = {K}, S = {S}, A = {A} "
            f"(ratios on median wall, min wall and CPU time).",
            f"Machine: {mach}. Command: `.venv/bin/python benchmarks/bench_estep.py --write`.",
            "", text, "",
            "Notes: hmmlearn runs single-threaded, adacorl on every rayon thread (rows without "
            "'1 thread') or on one (a child process with RAYON_NUM_THREADS=1); on a shared "
            "machine the wall times move with the load (see the load average above), the CPU "
            "times (all threads summed) less so. The hmmlearn rows solve a stationary HMM "
            "(the (K, 1, 1, K) row of ours); its E-step is the per-sequence `_do_estep`. dynamax "
            "receives pre-gathered (N-1, K, K) transition matrices and per-step log-likelihoods "
            "(gathering excluded from its time) and returns marginals and pairwise marginals; "
            "ours also sums the expected counts of b_x, T_x and pi."])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
