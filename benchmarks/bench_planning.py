"""R-DESPOT benchmark: decision latency against the budget, and discounted return on
RockSample(7, 8), RockSample(15, 15) and Tag beside the published R-DESPOT figures
(Ye, Somani, Hsu & Lee, JAIR 2017).

Defaults are the full settings (1 s a step, K = 500, D = 90, 100 episodes each, 1,000
latency decisions at 0.3 s): hours on a small machine. Shrink with the flags, e.g.

    .venv/bin/python benchmarks/bench_planning.py --episodes 20 --time-budget 0.1

Prints a markdown section for benchmarks/RESULTS.md (``--out FILE`` also writes it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from adacorl._io import atomic_write_text
from adacorl.planning import DespotConfig, ParticleBelief, rock_sample, run_episode, solve, tag

# Published R-DESPOT mean +- standard error of the discounted return.
PUBLISHED = {
    "RockSample(7, 8)": (20.93, 0.30),
    "RockSample(15, 15)": (18.57, 0.30),
    "Tag": (-6.26, 0.28),
}
PROBLEMS = {
    "rs78": ("RockSample(7, 8)", lambda: rock_sample(7, 8)),
    "rs1515": ("RockSample(15, 15)", lambda: rock_sample(15, 15)),
    "tag": ("Tag", tag),
}


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def latency(args) -> dict:
    """Wall time of `planner.action` with the time budget only (no trial cap)."""
    model = PROBLEMS[args.latency_problem][1]()
    planner = solve(DespotConfig(K=args.K, D=args.D, time_budget=args.latency_budget,
                                 random_state=args.seed, default_policy=args.default_policy),
                    model)
    rng = np.random.default_rng(args.seed)
    belief = ParticleBelief(model, num_particles=args.K, seed=args.seed)
    times, trials, margins = [], [], []
    for i in range(args.latency_decisions):
        if i % 20 == 0:  # a fresh initial belief now and then, so the search is not trivial
            belief = ParticleBelief(model, num_particles=args.K, seed=int(rng.integers(1 << 62)))
        t0 = time.perf_counter()
        planner.plan(belief)
        times.append(time.perf_counter() - t0)
        trials.append(planner.action_info().trials)
        margins.append(planner.action_info().margin_s)
    t = np.array(times)
    return dict(problem=PROBLEMS[args.latency_problem][0], n=len(t), budget=args.latency_budget,
                p50=float(np.percentile(t, 50)), p99=float(np.percentile(t, 99)),
                max=float(t.max()), trials=float(np.mean(trials)),
                trials_p99=float(np.percentile(trials, 99)),
                over=int((t > args.latency_budget).sum()),
                margin_p50=float(np.percentile(margins, 50)), margin_max=float(max(margins)))


def returns(key: str, args) -> dict:
    name, make = PROBLEMS[key]
    model = make()
    planner = solve(DespotConfig(K=args.K, D=args.D, lambda_=args.lambda_,
                                 time_budget=args.time_budget, random_state=args.seed,
                                 default_policy=args.default_policy), model)
    records = []
    last = args.first_episode + args.episodes
    for ep in range(args.first_episode, last):
        t0 = time.perf_counter()
        e = run_episode(planner, max_steps=args.max_steps, num_particles=args.K,
                        interleaved=args.interleaved, random_state=args.seed * 100003 + ep)
        rec = dict(problem=name, episode=ep, seed=args.seed, K=args.K, D=args.D,
                   lambda_=args.lambda_, time_budget=args.time_budget,
                   discounted_return=float(e.discounted_return), steps=len(e.actions),
                   trials=int(sum(s.trials for s in e.search)),
                   search_s=float(sum(s.time_s for s in e.search)),
                   max_decision_s=float(max((s.time_s for s in e.search), default=0.0)),
                   wall_s=time.perf_counter() - t0)
        records.append(rec)
        if args.log:  # one whole line per episode: an interrupted run keeps what it finished
            with open(args.log, "a") as f:
                f.write(json.dumps(rec) + "\n")
                f.flush()
                os.fsync(f.fileno())
        print(f"  {name} episode {ep + 1}/{last}: return {e.discounted_return:.2f}"
              f" ({len(e.actions)} steps)", file=sys.stderr, flush=True)
    return summarize(records)


def summarize(records: list[dict]) -> dict:
    """Mean, standard error, trials per second of search time, steps and wall time."""
    r = np.array([x["discounted_return"] for x in records])
    se = float(r.std(ddof=1) / np.sqrt(len(r))) if len(r) > 1 else float("nan")
    secs = sum(x["search_s"] for x in records)
    return dict(problem=records[0]["problem"], episodes=len(r), mean=float(r.mean()), se=se,
                steps=sum(x["steps"] for x in records),
                trials_per_s=sum(x["trials"] for x in records) / secs if secs > 0 else float("nan"),
                max_decision_s=max(x["max_decision_s"] for x in records),
                wall_s=sum(x["wall_s"] for x in records))


def load_logs(paths: list[str]) -> dict[str, list[dict]]:
    """Per-episode records from JSONL logs, grouped by problem; a repeated episode counts once."""
    by: dict[str, dict[int, dict]] = {}
    for path in paths:
        with open(path) as f:
            for line in f:
                if line.strip():
                    rec = json.loads(line)
                    by.setdefault(rec["problem"], {})[rec["episode"]] = rec
    return {k: [v[e] for e in sorted(v)] for k, v in by.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--problems", default="rs78,rs1515,tag",
                   help="comma-separated subset of " + ",".join(PROBLEMS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--time-budget", type=float, default=1.0, help="seconds per step")
    p.add_argument("--K", type=int, default=500)
    p.add_argument("--D", type=int, default=90)
    p.add_argument("--lambda", dest="lambda_", type=float, default=0.0)
    p.add_argument("--max-steps", type=int, default=90)
    p.add_argument("--interleaved", action="store_true")
    p.add_argument("--default-policy", default="mode_mdp", choices=["mode_mdp", "scenario_mdp"],
                   help="rollout policy of the lower bound (scenario_mdp is clairvoyant)")
    p.add_argument("--latency-decisions", type=int, default=1000)
    p.add_argument("--latency-budget", type=float, default=0.3)
    p.add_argument("--latency-problem", default="rs78", choices=sorted(PROBLEMS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--first-episode", type=int, default=0,
                   help="episode index to start from (episode i uses seed*100003 + i), so "
                        "one benchmark can be split over processes")
    p.add_argument("--log", default=None, help="append one JSON line per episode to this file")
    p.add_argument("--from-logs", nargs="+", default=None, metavar="LOG",
                   help="run nothing: summarise per-episode JSONL logs into the returns table")
    p.add_argument("--out", default=None, help="also write the markdown section here")
    args = p.parse_args(argv)

    lines = ["## planning (R-DESPOT)", "",
             f"Machine: {os.cpu_count()} CPUs ({cpu_model()}), Python {platform.python_version()}.",
             "Command: `.venv/bin/python benchmarks/bench_planning.py "
             + " ".join(sys.argv[1:] if argv is None else argv) + "`", ""]
    if args.latency_decisions > 0:
        lat = latency(args)
        lines += [f"Decision latency, {lat['problem']}, {lat['n']} decisions, budget "
                  f"{lat['budget']} s (K = {args.K}): p50 {lat['p50']:.4f} s, p99 "
                  f"{lat['p99']:.4f} s, max {lat['max']:.4f} s; {lat['over']} decisions over "
                  f"the budget; adaptive time margin p50 {lat['margin_p50'] * 1e3:.1f} ms, max "
                  f"{lat['margin_max'] * 1e3:.1f} ms; {lat['trials']:.0f} trials "
                  f"per decision on average (p99 {lat['trials_p99']:.0f}).", ""]
    keys = [k for k in args.problems.split(",") if k]
    logged = load_logs(args.from_logs) if args.from_logs else None
    if logged is not None:
        keys = [k for k in PROBLEMS if PROBLEMS[k][0] in logged]
        # The header states the logged settings, not this command's defaults.
        settings = {(r["time_budget"], r["K"], r["D"], r["lambda_"])
                    for recs in logged.values() for r in recs}
        if len(settings) != 1:
            p.error(f"the logs mix settings (time_budget, K, D, lambda): {sorted(settings)}")
        args.time_budget, args.K, args.D, args.lambda_ = settings.pop()
    if keys and (args.episodes > 0 or logged):
        lines += [f"Discounted return, {args.time_budget} s a step, K = {args.K}, "
                  f"D = {args.D}, lambda = {args.lambda_}, at most {args.max_steps} steps, "
                  f"{args.default_policy} default policy, MDP upper bound"
                  + (", interleaved" if args.interleaved else "") + ":", "",
                  "| problem | episodes | ours (mean ± s.e.) | published R-DESPOT | trials/s |"
                  " steps | slowest decision s | wall s |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for k in keys:
            r = summarize(logged[PROBLEMS[k][0]]) if logged else returns(k, args)
            pub = PUBLISHED[r["problem"]]
            lines.append(f"| {r['problem']} | {r['episodes']} | {r['mean']:.2f} ± {r['se']:.2f}"
                         f" | {pub[0]:.2f} ± {pub[1]:.2f} | {r['trials_per_s']:.0f} |"
                         f" {r['steps']} | {r['max_decision_s']:.3f} | {r['wall_s']:.0f} |")
        lines.append("")
    text = "\n".join(lines)
    print(text)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
