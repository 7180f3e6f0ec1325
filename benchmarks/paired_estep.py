"""Two builds of the extension on the E-step benchmark, paired: one process, calls alternated
(a tool for comparing builds; `make bench` runs the `bench_*.py` scripts only).

On a shared host the CPU time of one E-step moves by a factor of two within the hour (the
kernel waits on cache misses in a cache other tenants share), so builds are compared in one
process, call by call: ``OLD.so`` and ``NEW.so`` are loaded side by side under the module
name ``adacorl._core`` and called in alternating order on the problem of ``bench_estep.py``
(1,000 traces x 200 steps, K = 5, S = 50, A = 100; T_x on (x, s, a) and stationary) and on
its one-trace K = 20 call. Prints, per problem and build, the median, 25th percentile and
minimum CPU time of a call, the median of the paired differences, and the largest difference
of the log normalisers between the builds.

Run: ``RAYON_NUM_THREADS=1 .venv/bin/python benchmarks/paired_estep.py OLD.so NEW.so
[--calls 150]``; a build's ``.so`` is ``python/adacorl/_core.abi3.so`` of a checkout after
``make build`` (copy it aside before building the other).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time

import numpy as np
from bench_estep import N, _problem

from adacorl.amm.inference import _kernel_args


def _load(path: str):
    spec = importlib.util.spec_from_file_location("adacorl._core", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"build: cannot load {path!r} as an extension module")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _paired(mods, args, calls: int) -> list[np.ndarray]:
    """CPU ms of ``calls`` calls of each build, the order alternating call by call."""
    times: list[list[float]] = [[] for _ in mods]
    for rep in range(calls):
        for i in (rep % 2, 1 - rep % 2):
            c0 = time.process_time()
            mods[i].amm_forward_backward(*args, return_gamma=False)
            times[i].append((time.process_time() - c0) * 1e3)
    return [np.array(t) for t in times]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="the extension module (.so) of the first build")
    ap.add_argument("new", help="the extension module (.so) of the second build")
    ap.add_argument("--calls", type=int, default=100, help="calls of each build per problem")
    args = ap.parse_args(argv)
    if args.calls < 1:
        ap.error(f"--calls must be at least 1, got {args.calls}")
    mods = [_load(args.old), _load(args.new)]
    model, data, (lb, lt, lp) = _problem()
    lt_stat = np.log(model.T_x.mean(axis=(1, 2)))[:, None, None, :]
    _, small, (sb, st, sp) = _problem(1, N, 20)
    problems = {"full T_x": (data, lb, lt, lp), "stationary T_x": (data, lb, lt_stat, lp),
                "one trace, K = 20": (small, sb, st, sp)}
    for name, (d, b, t, p) in problems.items():
        kargs = _kernel_args(d, b, t, p, True, True)
        lz = [m.amm_forward_backward(*kargs, return_gamma=False)[0] for m in mods]
        times = _paired(mods, kargs, args.calls)
        print(f"{name}: largest log-normaliser difference {np.abs(lz[1] - lz[0]).max():.3g}")
        for label, t_ in zip(("old", "new"), times):
            print(f"  {label}: median {np.median(t_):.2f} ms, p25 {np.percentile(t_, 25):.2f}, "
                  f"min {t_.min():.2f}")
        d = times[1] - times[0]
        # The median is robust to the host's bursts; the trimmed mean and its standard error
        # say how far the difference stands out of the noise.
        core = np.sort(d)[len(d) // 10: len(d) - len(d) // 10]
        se = core.std(ddof=1) / np.sqrt(len(core)) if len(core) > 1 else float("nan")
        print(f"  paired difference (new - old), median: {np.median(d):+.2f} ms; "
              f"10 %-trimmed mean {core.mean():+.2f} +- {se:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
