"""SVI memory benchmark: stream minibatches of Highway traces from a Parquet file.

Writes 10,000 (and 40,000) Highway traces of 40 steps to Parquet in chunks (the generator
never holds the whole set either), then, each in a fresh subprocess so that the peak RSS
(``ru_maxrss``) belongs to that run alone:

* ``svi-stream``: ``StochasticAMMLearner`` (Bayesian AMM K=2 and iAMM truncation 5) reading
  batches of 100 traces from the file for one epoch;
* ``vi-in-memory``: the whole file loaded as :class:`Trajectories` and one batch-VI fit
  (``max_iter=3``), for comparison.

Bounded memory means: the streaming runs' peak RSS does not grow with the number of traces.
Run: ``.venv/bin/python benchmarks/bench_svi.py`` (add ``--quick`` for 2,000/8,000 traces).
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
import numpy as np
from adacorl.domains.highway import Highway
mode, path, kind = sys.argv[1], sys.argv[2], sys.argv[3]
hw = Highway()
kw = dict(n_latent=2) if kind == "amm" else dict(truncation=5)
t = time.perf_counter()
if mode == "svi-stream":
    from adacorl.amm.learners.stochastic import StochasticAMMLearner
    fit = StochasticAMMLearner(**kw, batch_size=100, n_epochs=1, random_state=0).fit(path, hw.T_s)
    steps = int(fit.n_iter_)
else:
    from adacorl.amm.data import Trajectories
    from adacorl.amm.learners import AMMLearner
    data = Trajectories.read_parquet(path)
    fit = AMMLearner(**kw, max_iter=3, tol=0.0, merge_moves=False, random_state=0).fit(data, hw.T_s)
    steps = int(fit.n_iter_)
print(json.dumps({"seconds": time.perf_counter() - t, "steps": steps,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def write_dataset(path: Path, n_traces: int, chunk: int = 1000) -> None:
    from adacorl.amm.learners.stochastic import write_parquet_stream
    from adacorl.domains.highway import Highway

    hw = Highway()
    chunks = (hw.generate(min(chunk, n_traces - lo), seed=lo).without_labels()
              for lo in range(0, n_traces, chunk))
    write_parquet_stream(path, chunks, row_group_size=chunk)


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = (2000, 8000) if quick else (10000, 40000)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            path = Path(tmp) / f"highway-{n}.parquet"
            t = time.perf_counter()
            write_dataset(path, n)
            print(f"wrote {n} traces in {time.perf_counter() - t:.1f} s "
                  f"({path.stat().st_size / 1e6:.1f} MB)", flush=True)
            for mode in ("svi-stream", "vi-in-memory"):
                for kind in ("amm", "iamm"):
                    out = subprocess.run([sys.executable, "-c", CHILD, mode, str(path), kind],
                                         check=True, capture_output=True, text=True)
                    rec = json.loads(out.stdout.strip().splitlines()[-1])
                    rec.update({"n_traces": n, "mode": mode, "model": kind})
                    rows.append(rec)
                    print(f"{n:>6} traces  {mode:<13} {kind:<5} peak RSS {rec['peak_rss_mb']:7.1f} MB"
                          f"  {rec['seconds']:6.1f} s  ({rec['steps']} steps)", flush=True)
    print(json.dumps({"machine": platform.platform(), "python": platform.python_version(),
                      "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
