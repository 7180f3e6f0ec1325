"""R-DESPOT benchmark: decision latency against the budget, and discounted return on
RockSample(7, 8), RockSample(15, 15) and Tag beside the published R-DESPOT figures
(Ye, Somani, Hsu & Lee, JAIR 2017).

Defaults are the full settings (1 s a step, K = 500, D = 90, 100 episodes each, 1,000
latency decisions at 0.3 s): hours on a small machine. Shrink with the flags, e.g.

    .venv/bin/python benchmarks/bench_planning.py --episodes 20 --time-budget 0.1

Prints a markdown section for benchmarks/RESULTS.md (``--out FILE`` also writes it).

Side by side with the reference C++ DESPOT (AdaCompNUS/despot, built by the user, e.g.
``cmake -DCMAKE_BUILD_TYPE=Release .. && make`` in its ``build`` folder):

    .venv/bin/python benchmarks/bench_planning.py --reference PATH/TO/despot/build \
        --problems rs78,rs1111,tag --episodes 20 --latency-decisions 0

runs both planners episode by episode (ours, then the reference's binary, alternately) and
reports returns, trials per step and trials per CPU-second of search. The reference stops
a search on the CPU time of its trials; ours on wall-clock time: the speed comparison is
on CPU time (ours: the process CPU time of the whole episode, belief updates and world
included, all search threads summed; the reference's: the CPU time its trials report).
``--bounds matched`` (the default) gives both the same bounds: the MDP upper bound, and
the "east" default policy on RockSample (a closed form in both) or the mode-MDP default
policy on Tag; ``--bounds own`` gives each its default bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time

import numpy as np

from adacorl._io import atomic_write_text
from adacorl.planning import DespotConfig, ParticleBelief, rock_sample, solve, tag
from adacorl.sim import run_pomdp_episode as run_episode

# Published R-DESPOT mean +- standard error of the discounted return.
PUBLISHED = {
    "RockSample(7, 8)": (20.93, 0.30),
    "RockSample(15, 15)": (18.57, 0.30),
    "Tag": (-6.26, 0.28),
}
PROBLEMS = {
    "rs78": ("RockSample(7, 8)", lambda: rock_sample(7, 8)),
    "rs1515": ("RockSample(15, 15)", lambda: rock_sample(15, 15)),
    "rs1111": ("RockSample(11, 11)", lambda: rock_sample(11, 11)),
    "tag": ("Tag", tag),
}

# The reference's binary and size options per problem (its (7, 8) and (11, 11) layouts are
# the published ones, as ours; its (15, 15) layout is random, so it is not compared).
REFERENCE = {
    "rs78": ("despot_rock_sample", ["--size", "7", "--number", "8"]),
    "rs1111": ("despot_rock_sample", ["--size", "11", "--number", "11"]),
    "tag": ("despot_tag", []),
}
# (our default policy, the reference's lower bound, its upper bound) per bounds choice.
BOUNDS = {
    "matched": {"rs78": (1, "EAST", "MDP"), "rs1111": (1, "EAST", "MDP"),
                "tag": ("mode_mdp", "MODE-MDP", "MDP")},
    "own": {"rs78": ("mode_mdp", "DEFAULT", "DEFAULT"), "rs1111": ("mode_mdp", "DEFAULT", "DEFAULT"),
            "tag": ("mode_mdp", "DEFAULT", "DEFAULT")},
}
BOUND_NAMES = {1: "east", "mode_mdp": "mode-MDP"}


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
                                 random_state=args.seed, default_policy=args.default_policy,
                                 threads=args.threads),
                    model)
    rng = np.random.default_rng(args.seed)
    belief = ParticleBelief(model, num_particles=args.K, seed=args.seed)
    times, trials, margins = [], [], []
    c0, w0, load0 = time.process_time(), time.perf_counter(), os.getloadavg()[0]
    for i in range(args.latency_decisions):
        if i % 20 == 0:  # a fresh initial belief now and then, so the search is not trivial
            belief = ParticleBelief(model, num_particles=args.K, seed=int(rng.integers(1 << 62)))
        t0 = time.perf_counter()
        planner.plan(belief)
        times.append(time.perf_counter() - t0)
        trials.append(planner.action_info().trials)
        margins.append(planner.action_info().margin_s)
    cpu_s, wall_s, load1 = time.process_time() - c0, time.perf_counter() - w0, os.getloadavg()[0]
    t = np.array(times)
    return dict(problem=PROBLEMS[args.latency_problem][0], n=len(t), budget=args.latency_budget,
                cpu_s=cpu_s, wall_s=wall_s, load=(load0, load1),
                p50=float(np.percentile(t, 50)), p99=float(np.percentile(t, 99)),
                max=float(t.max()), trials=float(np.mean(trials)),
                trials_p99=float(np.percentile(trials, 99)),
                over=int((t > args.latency_budget).sum()),
                margin_p50=float(np.percentile(margins, 50)), margin_max=float(max(margins)))


def thread_scaling(args) -> list[str]:
    """Trials and tree nodes a decision with 1 and with ``--scaling-threads`` search threads,
    alternately on the same fresh initial beliefs, at the latency budget."""
    lines = [f"Thread scaling, {args.latency_budget} s a decision (wall clock, adaptive margin), "
             f"K = {args.K}, D = {args.D}, {args.scaling_decisions} decisions each from fresh "
             f"initial beliefs, one thread and {args.scaling_threads} threads alternately:", "",
             "| problem | default policy | trials a decision, 1 thread | "
             f"{args.scaling_threads} threads | ratio | nodes a decision, 1 thread | "
             f"{args.scaling_threads} threads | CPU s a decision, 1 thread | "
             f"{args.scaling_threads} threads | wall s a decision, 1 thread | "
             f"{args.scaling_threads} threads | load average before, after |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key in [k for k in args.problems.split(",") if k]:
        model = PROBLEMS[key][1]()
        dp = BOUNDS["matched"].get(key, ("mode_mdp",))[0]
        planners = {t: solve(DespotConfig(K=args.K, D=args.D, time_budget=args.latency_budget,
                                          random_state=args.seed, default_policy=dp, threads=t),
                             model) for t in (1, args.scaling_threads)}
        stats = {t: [] for t in planners}
        load0 = os.getloadavg()[0]
        for i in range(args.scaling_decisions):
            belief = ParticleBelief(model, num_particles=args.K, seed=args.seed * 7919 + i)
            for t, planner in planners.items():
                c0, w0 = time.process_time(), time.perf_counter()
                planner.plan(belief)
                info = planner.action_info()
                stats[t].append((info.trials, info.num_nodes, time.process_time() - c0,
                                 time.perf_counter() - w0))
        m = {t: np.mean(np.array(v), axis=0) for t, v in stats.items()}
        one, many = m[1], m[args.scaling_threads]
        lines.append(f"| {PROBLEMS[key][0]} | {BOUND_NAMES.get(dp, dp)} | {one[0]:.0f} | "
                     f"{many[0]:.0f} | {many[0] / one[0]:.2f} | {one[1]:.0f} | {many[1]:.0f} | "
                     f"{one[2]:.3f} | {many[2]:.3f} | {one[3]:.3f} | {many[3]:.3f} | "
                     f"{load0:.2f}, {os.getloadavg()[0]:.2f} |")
    return lines + [""]


def returns(key: str, args) -> dict:
    name, make = PROBLEMS[key]
    model = make()
    planner = solve(DespotConfig(K=args.K, D=args.D, lambda_=args.lambda_,
                                 time_budget=args.time_budget, random_state=args.seed,
                                 default_policy=args.default_policy, threads=args.threads),
                    model)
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


def std_error(x: np.ndarray) -> float:
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def reuse_comparison(args) -> list[str]:
    """Episodes with and without the kept subtree (``reuse_min``), alternately, on the same
    episode seeds: paired returns, trials a step, and the share of decisions that kept one."""
    lines = [f"Kept subtrees (`reuse_min = {args.reuse_min}`) against a new tree every step, "
             f"{args.time_budget} s a step, K = {args.K}, D = {args.D}, {args.threads} search "
             f"thread(s), {args.reuse_episodes} episodes each on the same seeds, alternately:",
             "", "| problem | default policy | return, new tree | kept subtree | paired "
             "difference | trials a step, new tree | kept subtree | decisions that kept one |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key in [k for k in args.problems.split(",") if k]:
        name, make = PROBLEMS[key]
        model = make()
        dp = BOUNDS["matched"].get(key, ("mode_mdp",))[0]
        planners = {r: solve(DespotConfig(K=args.K, D=args.D, lambda_=args.lambda_,
                                          time_budget=args.time_budget, random_state=args.seed,
                                          default_policy=dp, threads=args.threads,
                                          reuse_min=r), model)
                    for r in (None, args.reuse_min)}
        rets = {r: [] for r in planners}
        trials = {r: [0, 0] for r in planners}
        kept = [0, 0]
        for ep in range(args.first_episode, args.first_episode + args.reuse_episodes):
            for r, planner in planners.items():
                e = run_episode(planner, max_steps=args.max_steps, num_particles=args.K,
                                random_state=args.seed * 100003 + ep)
                rets[r].append(float(e.discounted_return))
                trials[r][0] += sum(s.trials for s in e.search)
                trials[r][1] += len(e.search)
                if r is not None:
                    kept[0] += sum(s.reused_tree for s in e.search[1:])
                    kept[1] += max(len(e.search) - 1, 0)
            print(f"  {name} episode {ep + 1}: new tree {rets[None][-1]:.2f}, kept subtree "
                  f"{rets[args.reuse_min][-1]:.2f}", file=sys.stderr, flush=True)
        a, b = np.array(rets[None]), np.array(rets[args.reuse_min])
        lines.append(
            f"| {name} | {BOUND_NAMES.get(dp, dp)} | {a.mean():.2f} ± {std_error(a):.2f} | "
            f"{b.mean():.2f} ± {std_error(b):.2f} | {(b - a).mean():+.2f} ± "
            f"{std_error(b - a):.2f} | "
            f"{trials[None][0] / max(trials[None][1], 1):.0f} | "
            f"{trials[args.reuse_min][0] / max(trials[args.reuse_min][1], 1):.0f} | "
            f"{kept[0] / max(kept[1], 1):.0%} |")
    return lines + [""]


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


def find_binary(root: str, name: str) -> str:
    """The path of the reference's executable ``name`` below ``root``."""
    for d, _, files in os.walk(root):
        if name in files and os.access(os.path.join(d, name), os.X_OK):
            return os.path.join(d, name)
    raise SystemExit(f"--reference: no executable {name} below {root}")


REF_TRIALS = re.compile(r"Trials: no\. / max length = (\d+) / \d+")
REF_CPU = re.compile(r"Time \(CPU s\): path / expansion / backup / total = \S+ / \S+ / \S+ / (\S+)")
REF_WALL = re.compile(r"Time spent in \S*Search\(\): (\S+)")
REF_RETURN = re.compile(r"Total discounted reward = (\S+)")


def reference_episode(binary: str, key: str, args, seed: int) -> dict:
    """One episode of the reference: its return and, per step, trials, CPU s, wall s."""
    _, extra = REFERENCE[key]
    _, lower, upper = BOUNDS[args.bounds][key]
    cmd = [binary, *extra, "--runs", "1", "-r", str(seed), "-t", str(args.time_budget),
           "-n", str(args.K), "-d", str(args.D), "-s", str(args.max_steps),
           "-p", str(args.lambda_), "-l", lower, "-u", upper, "-v", "3"]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True,
                         timeout=60 + 10 * args.max_steps * args.time_budget)
    text = out.stdout + out.stderr
    trials = [int(x) for x in REF_TRIALS.findall(text)]
    cpu = [float(x) for x in REF_CPU.findall(text)]
    wall = [float(x) for x in REF_WALL.findall(text)]
    ret = REF_RETURN.findall(text)
    if not ret or len(trials) != len(cpu):
        raise SystemExit(f"could not read the reference's output of {' '.join(cmd)}:\n"
                         + text[-2000:])
    return dict(discounted_return=float(ret[-1]), steps=len(trials), trials=sum(trials),
                cpu_s=sum(cpu), search_s=sum(wall), wall_s=time.perf_counter() - t0)


def side_by_side(key: str, args) -> dict:
    """Episodes of ours and of the reference, alternately, with the same settings."""
    name, make = PROBLEMS[key]
    model = make()
    ours_policy = BOUNDS[args.bounds][key][0]
    planner = solve(DespotConfig(K=args.K, D=args.D, lambda_=args.lambda_,
                                 epsilon_0=1e-6,  # the reference stops at a gap of 1e-6
                                 time_budget=args.time_budget, random_state=args.seed,
                                 default_policy=ours_policy, threads=args.threads), model)
    binary = find_binary(args.reference, REFERENCE[key][0])
    records = {"ours": [], "reference": []}
    for ep in range(args.first_episode, args.first_episode + args.episodes):
        seed = args.seed * 100003 + ep
        c0, t0 = time.process_time(), time.perf_counter()
        e = run_episode(planner, max_steps=args.max_steps, num_particles=args.K,
                        random_state=seed)
        ours = dict(discounted_return=float(e.discounted_return), steps=len(e.actions),
                    trials=int(sum(s.trials for s in e.search)),
                    cpu_s=time.process_time() - c0,
                    search_s=float(sum(s.time_s for s in e.search)),
                    wall_s=time.perf_counter() - t0)
        ref = reference_episode(binary, key, args, seed % (1 << 31))
        for side, rec in (("ours", ours), ("reference", ref)):
            rec.update(problem=name, side=side, episode=ep, bounds=args.bounds,
                       threads=args.threads if side == "ours" else 1, K=args.K, D=args.D,
                       lambda_=args.lambda_, time_budget=args.time_budget)
            records[side].append(rec)
            if args.log:
                with open(args.log, "a") as f:
                    f.write(json.dumps(rec) + "\n")
        print(f"  {name} episode {ep + 1}: ours {ours['discounted_return']:.2f} "
              f"({ours['trials'] / max(ours['cpu_s'], 1e-9):.0f} trials/CPU s), reference "
              f"{ref['discounted_return']:.2f} ({ref['trials'] / max(ref['cpu_s'], 1e-9):.0f})",
              file=sys.stderr, flush=True)
    return {side: speed_summary(recs) for side, recs in records.items()}


def speed_summary(records: list[dict]) -> dict:
    r = np.array([x["discounted_return"] for x in records])
    steps = sum(x["steps"] for x in records)
    trials = sum(x["trials"] for x in records)
    return dict(episodes=len(r), mean=float(r.mean()),
                se=float(r.std(ddof=1) / np.sqrt(len(r))) if len(r) > 1 else float("nan"),
                steps=steps, trials_per_step=trials / max(steps, 1),
                per_cpu_s=trials / sum(x["cpu_s"] for x in records),
                per_wall_s=trials / sum(x["search_s"] for x in records))


def side_by_side_table(args, keys: list[str], logged: dict | None = None) -> list[str]:
    """The side-by-side table: episodes run now, or (``logged``) read from --log files."""
    lines = [f"Side by side with the reference C++ DESPOT, {args.time_budget} s a step (ours: "
             f"wall clock, {args.threads} search thread(s); reference: CPU time, one thread), "
             f"K = {args.K}, D = {args.D}, lambda = {args.lambda_}, at most {args.max_steps} "
             f"steps, {args.bounds} bounds, episodes interleaved:", "",
             "| problem | default policy | episodes | return, ours | return, reference |"
             " trials a step, ours | reference | trials per CPU s, ours | reference | ratio |"
             " trials per wall s of search, ours | reference | wall ratio |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for k in keys:
        if logged is None:
            r = side_by_side(k, args)
        else:
            r = {side: speed_summary(recs) for side, recs in logged[PROBLEMS[k][0]].items()}
        o, f = r["ours"], r["reference"]
        dp = BOUNDS[args.bounds][k]
        pol = f"{BOUND_NAMES.get(dp[0], dp[0])} / {dp[1]}"
        lines.append(
            f"| {PROBLEMS[k][0]} | {pol} | {o['episodes']} | {o['mean']:.2f} ± {o['se']:.2f} | "
            f"{f['mean']:.2f} ± {f['se']:.2f} | {o['trials_per_step']:.0f} | "
            f"{f['trials_per_step']:.0f} | {o['per_cpu_s']:.0f} | {f['per_cpu_s']:.0f} | "
            f"{o['per_cpu_s'] / f['per_cpu_s']:.2f} | {o['per_wall_s']:.0f} | "
            f"{f['per_wall_s']:.0f} | "
            f"{o['per_wall_s'] / max(f['per_wall_s'], f['per_cpu_s']):.2f} |")
    return lines + ["", "Wall ratio: our trials per wall second of search over the reference's "
                    "trials per second of search, taken as the larger of its wall-clock and its "
                    "CPU-time rate (a single thread cannot beat one CPU second a second, so this "
                    "is the figure most favourable to the reference).", ""]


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


def load_side_by_side(paths: list[str]) -> dict[str, dict[str, list[dict]]]:
    """Side-by-side records from --reference --log files: problem -> side -> episodes
    (a repeated episode counts once)."""
    by: dict[str, dict[str, dict[int, dict]]] = {}
    for path in paths:
        with open(path) as f:
            for line in f:
                if line.strip():
                    rec = json.loads(line)
                    by.setdefault(rec["problem"], {}).setdefault(rec["side"], {})[
                        rec["episode"]] = rec
    out = {}
    for problem, sides in by.items():
        both = sorted(set(sides.get("ours", {})) & set(sides.get("reference", {})))
        if both:  # only episodes both planners finished
            out[problem] = {side: [sides[side][e] for e in both] for side in ("ours", "reference")}
    return out


def emit(lines: list[str], args) -> int:
    """Print the markdown section (and write it to ``--out``); the exit status."""
    text = "\n".join(lines)
    print(text)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    return 0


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
    p.add_argument("--latency-decisions", type=int, default=None,
                   help="decisions of the latency benchmark (default 1,000; 0 with --from-logs, "
                        "which only tabulates logged episodes unless this is given)")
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
    p.add_argument("--reference", default=None, metavar="DIR",
                   help="a folder where the reference C++ DESPOT was built: run it beside "
                        "ours, episode by episode, on rs78, rs1111 and tag")
    p.add_argument("--bounds", default="matched", choices=sorted(BOUNDS),
                   help="with --reference: the same bounds for both, or each one's own")
    p.add_argument("--threads", type=int, default=1, help="our search threads (0: one per core)")
    p.add_argument("--scaling-decisions", type=int, default=0,
                   help="run only the thread-scaling comparison, this many decisions a problem")
    p.add_argument("--scaling-threads", type=int, default=2)
    p.add_argument("--reuse-episodes", type=int, default=0,
                   help="run only the kept-subtree comparison, this many episodes a problem")
    p.add_argument("--reuse-min", type=float, default=0.5,
                   help="with --reuse-episodes: DespotConfig.reuse_min of the kept-subtree runs")
    p.add_argument("--busy", action="store_true",
                   help="keep a second core busy (a spinning process) during the latency run")
    args = p.parse_args(argv)
    if args.latency_decisions is None:
        args.latency_decisions = 0 if args.from_logs else 1000

    lines = ["## planning (R-DESPOT)", "",
             f"Machine: {os.cpu_count()} CPUs ({cpu_model()}), Python {platform.python_version()}.",
             "Command: `.venv/bin/python benchmarks/bench_planning.py "
             + " ".join(sys.argv[1:] if argv is None else argv) + "`", ""]
    if args.reuse_episodes > 0:
        lines += reuse_comparison(args)
        return emit(lines, args)
    if args.scaling_decisions > 0:
        lines += thread_scaling(args)
        return emit(lines, args)
    if args.latency_decisions > 0:
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
        try:
            lat = latency(args)
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
        lines += [f"Decision latency, {lat['problem']}, {lat['n']} decisions, budget "
                  f"{lat['budget']} s (K = {args.K}, {args.threads} search thread(s)"
                  + (", a spinning process beside it" if args.busy else "") + f"): p50 {lat['p50']:.4f} s, p99 "
                  f"{lat['p99']:.4f} s, max {lat['max']:.4f} s; {lat['over']} decisions over "
                  f"the budget; adaptive time margin p50 {lat['margin_p50'] * 1e3:.1f} ms, max "
                  f"{lat['margin_max'] * 1e3:.1f} ms; {lat['trials']:.0f} trials "
                  f"per decision on average (p99 {lat['trials_p99']:.0f}); {lat['cpu_s']:.1f} "
                  f"CPU s in {lat['wall_s']:.1f} wall s (this process, the spinning one not "
                  f"counted); load average {lat['load'][0]:.2f} before, {lat['load'][1]:.2f} "
                  "after.", ""]
    keys = [k for k in args.problems.split(",") if k]
    if args.reference:
        bad = [k for k in keys if k not in REFERENCE]
        if bad:
            p.error(f"--reference compares {','.join(REFERENCE)} only, not {','.join(bad)}")
        lines += side_by_side_table(args, keys)
        return emit(lines, args)
    if args.from_logs and any('"side"' in open(path).readline() for path in args.from_logs):
        logged_pairs = load_side_by_side(args.from_logs)
        first = next(iter(next(iter(logged_pairs.values()))["ours"]))
        args.time_budget, args.K, args.D, args.lambda_ = (first["time_budget"], first["K"],
                                                          first["D"], first["lambda_"])
        args.threads, args.bounds = first["threads"], first["bounds"]
        keys = [k for k in REFERENCE if PROBLEMS[k][0] in logged_pairs]
        lines += side_by_side_table(args, keys, logged_pairs)
        return emit(lines, args)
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
            pub = PUBLISHED.get(r["problem"])
            pub_text = f"{pub[0]:.2f} ± {pub[1]:.2f}" if pub else "-"
            lines.append(f"| {r['problem']} | {r['episodes']} | {r['mean']:.2f} ± {r['se']:.2f}"
                         f" | {pub_text} | {r['trials_per_s']:.0f} |"
                         f" {r['steps']} | {r['max_decision_s']:.3f} | {r['wall_s']:.0f} |")
        lines.append("")
    return emit(lines, args)


if __name__ == "__main__":
    sys.exit(main())
