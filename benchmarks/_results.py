"""What every benchmark shares: the machine's description, timing, and its own section of
benchmarks/RESULTS.md (between ``<!-- name:start -->`` and ``<!-- name:end -->``), written
atomically."""

from __future__ import annotations

import os
import platform
import re
import resource
import subprocess
import time
from pathlib import Path

from adacorl._io import atomic_write_text

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> str:
    """CPUs, model, rayon threads and the load average now (the 2 cores may be shared)."""
    threads = os.environ.get("RAYON_NUM_THREADS", f"all ({os.cpu_count()})")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{os.cpu_count()} CPUs, {cpu_model()}; rayon threads: {threads}; load average "
            f"at the end: {load:.1f}")


def peak_mb() -> float:
    """The process's peak resident memory so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed(fn):
    """``(fn(), wall seconds, process CPU seconds)``."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def commit() -> str:
    try:
        return subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], text=True,
                                       cwd=RESULTS.parent).strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write_section(name: str, lines: list[str]) -> None:
    """Replace (or append) the section ``name`` of RESULTS.md with ``lines``."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    section = "\n".join([start, *lines, end])
    body = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n"
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    body = pattern.sub(lambda _: section, body) if pattern.search(body) else (
        body.rstrip("\n") + "\n\n" + section + "\n")
    atomic_write_text(RESULTS, body)


def bench_args(doc: str, argv: list[str]):
    """The options every closed-loop planning benchmark takes."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=1000)
    ap.add_argument("--budget", type=float, default=0.3)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    return ap.parse_args(argv)


def decisions(episode, n: int, budget: float, extra=None) -> list[tuple[str, str]]:
    """Run ``episode(index, max_steps) -> EpisodeRecord`` until ``n`` decisions are timed;
    the latency, trials, gap and CPU rows of the table. ``extra(record) -> str`` adds a
    word per episode to the progress line."""
    import numpy as np

    times, trials, gaps = [], [], []
    ep, c_dec, w_dec = 0, 0.0, 0.0
    while len(times) < n:
        rec, w, c = timed(lambda: episode(ep, n - len(times)))
        c_dec, w_dec = c_dec + c, w_dec + w
        times += rec.decision_s.tolist()
        trials += rec.trials.tolist()
        gaps += rec.gap.tolist()
        ep += 1
        more = f", {extra(rec)}" if extra else ""
        print(f"episode {ep}: {rec.steps} steps, done {rec.done}, reward "
              f"{rec.total_reward:.1f}{more}; decisions so far {len(times)}", flush=True)
    t = np.array(times[:n])
    tr, gp = np.array(trials[:n]), np.array(gaps[:n])
    late = int(np.sum(t > budget))
    return [
        (f"{len(t)} decisions at {budget} s ({ep} episodes)",
         f"p50 {np.median(t):.4f} s, p99 {np.quantile(t, 0.99):.4f} s, max {t.max():.4f} s; "
         f"{late} over budget ({100 * late / len(t):.1f} %)"),
        ("trials per decision", f"median {np.median(tr):.0f}, mean {tr.mean():.1f}, min "
         f"{tr.min()}, max {tr.max()}"),
        ("root gap u - l at the end of a decision", f"median {np.median(gp):.3f}, p90 "
         f"{np.quantile(gp, 0.9):.3f}"),
        ("CPU time / wall time of the decision phase",
         f"{c_dec:.0f} s / {w_dec:.0f} s = {c_dec / w_dec:.2f} cores busy"),
    ]


def table(rows: list[tuple[str, str]]) -> str:
    return "\n".join(["| measurement | value |", "| --- | --- |"]
                     + [f"| {k} | {v} |" for k, v in rows])
