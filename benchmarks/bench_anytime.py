"""The anytime curve: mean discounted return ± s.e. against the time a step (0.01 ... 1 s)
for our R-DESPOT and the reference C++ DESPOT (AdaCompNUS/despot, built by the user) on
RockSample(11, 11), Tag and LaserTag, one thread each, matched bounds, episodes
interleaved (episode i at every budget, ours then the reference's, before episode i + 1).

Ours stops on the wall clock, the reference on the CPU time of its trials; both are
logged with the CPU time they used. Per step we also log where our time went outside the
search (belief update and world: the episode's wall time minus the decisions' wall time),
which is what limits us at the shortest budgets.

    .venv/bin/python benchmarks/bench_anytime.py --reference PATH/TO/despot/build \
        --episodes 4 --log anytime.jsonl --plot anytime.png --out anytime.md
    .venv/bin/python benchmarks/bench_anytime.py --from-logs anytime.jsonl --plot anytime.png

The reference's LaserTag draws its map from the run's seed; it is given ours
(``LASER_TAG_MAP``, the map it draws with root seed 0) through a parameter file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_planning import REF_CPU, REF_RETURN, REF_TRIALS, REF_WALL, find_binary  # noqa: E402

from adacorl._io import atomic_write_text  # noqa: E402
from adacorl.planning import (LASER_TAG_MAP, DespotConfig, laser_tag, rock_sample,  # noqa: E402
                              solve, tag)
from adacorl.sim import run_pomdp_episode as run_episode  # noqa: E402

BUDGETS = (0.01, 0.03, 0.1, 0.3, 1.0)
# name, model, reference binary and options, our default policy, the reference's -l / -u.
PROBLEMS = {
    "rs1111": ("RockSample(11, 11)", lambda: rock_sample(11, 11), "despot_rock_sample",
               ["--size", "11", "--number", "11"], 1, "EAST", "MDP"),
    "tag": ("Tag", tag, "despot_tag", [], "mode_mdp", "MODE-MDP", "MDP"),
    "laser_tag": ("LaserTag", laser_tag, "despot_laser_tag", ["-m", "{map}"], "mode_mdp",
                  "MODE-MDP", "MDP"),
}


def map_file(folder: Path) -> Path:
    """The reference's parameter file holding our LaserTag map."""
    p = folder / "laser_tag_map.txt"
    p.write_text(f"mapSize = {len(LASER_TAG_MAP)} {len(LASER_TAG_MAP[0])}\n"
                 + "\n".join(LASER_TAG_MAP) + "\n")
    return p


def ours_episode(planner, args, seed: int) -> dict:
    c0, w0 = time.process_time(), time.perf_counter()
    e = run_episode(planner, max_steps=args.max_steps, num_particles=args.K, random_state=seed)
    wall = time.perf_counter() - w0
    search = float(sum(s.time_s for s in e.search))
    steps = len(e.actions)
    return dict(discounted_return=float(e.discounted_return), steps=steps,
                trials=int(sum(s.trials for s in e.search)), cpu_s=time.process_time() - c0,
                wall_s=wall, search_s=search, outside_s=(wall - search) / max(steps, 1),
                fallbacks=int(sum(1 for f in e.fallbacks if f)))


def reference_episode(binary: str, extra: list[str], lower: str, upper: str, budget: float,
                      args, seed: int) -> dict:
    cmd = [binary, *extra, "--runs", "1", "-r", str(seed), "-t", str(budget), "-n",
           str(args.K), "-d", "90", "-s", str(args.max_steps), "-p", "0", "-l", lower, "-u",
           upper, "-v", "3"]
    c0, w0 = os.times(), time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True,
                         timeout=600 + 40 * args.max_steps * budget)
    c1 = os.times()
    text = out.stdout + out.stderr
    trials = [int(x) for x in REF_TRIALS.findall(text)]
    ret = REF_RETURN.findall(text)
    if not ret:
        raise SystemExit(f"could not read the reference's output of {' '.join(cmd)}:\n"
                         + text[-2000:])
    return dict(discounted_return=float(ret[-1]), steps=len(trials), trials=sum(trials),
                search_cpu_s=sum(float(x) for x in REF_CPU.findall(text)),
                search_s=sum(float(x) for x in REF_WALL.findall(text)),
                cpu_s=(c1.children_user - c0.children_user)
                + (c1.children_system - c0.children_system),
                wall_s=time.perf_counter() - w0)


def run(args, keys: list[str], budgets: list[float]) -> None:
    """Episode i of every problem at every budget (ours, then the reference's) before
    episode i + 1, so a run cut short still covers every problem and budget."""
    tmp = Path(tempfile.mkdtemp(prefix="anytime-"))
    mp = map_file(tmp)
    setup = {}
    for key in keys:
        name, make, binary, extra, ours_dp, lower, upper = PROBLEMS[key]
        model = make()
        planners = {b: solve(DespotConfig(K=args.K, D=90, time_budget=b, epsilon_0=1e-6,
                                          default_policy=ours_dp, random_state=args.seed,
                                          threads=1), model) for b in budgets}
        setup[key] = (name, planners, find_binary(args.reference, binary),
                      [x.replace("{map}", str(mp)) for x in extra], lower, upper)
    done = load([args.log]) if os.path.exists(args.log) else {}
    for ep in range(args.first_episode, args.first_episode + args.episodes):
        seed = args.seed * 100003 + ep
        for key in keys:
            name, planners, binary, extra, lower, upper = setup[key]
            for b in budgets:
                for side in ("ours", "reference"):
                    if ep in done.get(name, {}).get(side, {}).get(b, {}):
                        continue  # logged by an earlier run with the same seeds: resumed
                    if side == "ours":
                        rec = ours_episode(planners[b], args, seed)
                    else:
                        rec = reference_episode(binary, extra, lower, upper, b, args,
                                                seed % (1 << 31))
                    rec.update(problem=name, side=side, budget=b, episode=ep, K=args.K,
                               load=os.getloadavg()[0])
                    with open(args.log, "a") as f:
                        f.write(json.dumps(rec) + "\n")
                    print(f"  {name} episode {ep} {b} s {side}: {rec['discounted_return']:.2f}"
                          f" ({rec['steps']} steps, {rec['cpu_s']:.1f} CPU s, "
                          f"{rec['wall_s']:.1f} wall s)", file=sys.stderr, flush=True)


def load(paths) -> dict:
    """problem -> side -> budget -> episode -> record (a repeated episode counts once)."""
    by: dict = {}
    for path in paths:
        with open(path) as f:
            for line in f:
                if line.strip():
                    r = json.loads(line)
                    by.setdefault(r["problem"], {}).setdefault(r["side"], {}).setdefault(
                        r["budget"], {})[r["episode"]] = r
    return by


def stats(recs: list[dict]) -> dict:
    x = np.array([r["discounted_return"] for r in recs])
    steps = sum(r["steps"] for r in recs)
    return dict(n=len(x), mean=float(x.mean()),
                se=float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan"),
                cpu_step=sum(r["cpu_s"] for r in recs) / max(steps, 1),
                wall_step=sum(r["wall_s"] for r in recs) / max(steps, 1),
                trials_step=sum(r["trials"] for r in recs) / max(steps, 1),
                search_cpu_step=sum(r.get("search_cpu_s", r["cpu_s"]) for r in recs)
                / max(steps, 1),
                outside=float(np.mean([r.get("outside_s", np.nan) for r in recs])))


def table(by: dict) -> list[str]:
    lines = ["| problem | s a step | episodes | ours | reference | trials a step, ours | "
             "reference | CPU s a step, ours | reference (its process) | reference (its trials) | "
             "wall s a step, ours | reference | ours outside the search, s a step |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for problem, sides in by.items():
        for b in sorted(set(sides.get("ours", {})) & set(sides.get("reference", {}))):
            both = sorted(set(sides["ours"][b]) & set(sides["reference"][b]))
            if not both:
                continue
            o = stats([sides["ours"][b][e] for e in both])
            r = stats([sides["reference"][b][e] for e in both])
            lines.append(f"| {problem} | {b} | {o['n']} | {o['mean']:.2f} ± {o['se']:.2f} | "
                         f"{r['mean']:.2f} ± {r['se']:.2f} | {o['trials_step']:.0f} | "
                         f"{r['trials_step']:.0f} | {o['cpu_step']:.3f} | {r['cpu_step']:.3f} | "
                         f"{r['search_cpu_step']:.3f} | "
                         f"{o['wall_step']:.3f} | {r['wall_step']:.3f} | {o['outside']:.4f} |")
    return lines


def goal(by: dict) -> list[str]:
    out = []
    for problem, sides in by.items():
        try:
            both = sorted(set(sides["ours"][0.1]) & set(sides["reference"][1.0]))
        except KeyError:
            continue
        if not both:
            continue
        o = stats([sides["ours"][0.1][e] for e in both])
        r = stats([sides["reference"][1.0][e] for e in both])
        verdict = "met" if o["mean"] >= r["mean"] else (
            "not met, within 2 s.e." if r["mean"] - o["mean"] <= 2 * np.hypot(o["se"], r["se"])
            else "NOT met")
        out.append(f"- {problem}: ours at 0.1 s {o['mean']:.2f} ± {o['se']:.2f} against the "
                   f"reference at 1 s {r['mean']:.2f} ± {r['se']:.2f} ({len(both)} paired "
                   f"episodes): {verdict}.")
    return out


def plot(by: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(by), figsize=(4.2 * len(by), 3.4), squeeze=False)
    colours = {"ours": "tab:blue", "reference": "tab:orange"}
    for ax, (problem, sides) in zip(axes[0], by.items()):
        for side in ("ours", "reference"):
            bs = sorted(sides.get(side, {}))
            st = [stats(list(sides[side][b].values())) for b in bs]
            ax.errorbar(bs, [s["mean"] for s in st], yerr=[s["se"] for s in st], marker="o",
                        capsize=3, color=colours[side],
                        label="ours (R-DESPOT, Rust)" if side == "ours" else "reference DESPOT")
        ax.set_xscale("log")
        ax.set_xlabel("time a step (s)")
        ax.set_ylabel("discounted return")
        ax.set_title(problem)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", default=None, help="the reference DESPOT's build folder "
                   "(default: $DESPOT_SRC/build)")
    p.add_argument("--problems", default=",".join(PROBLEMS))
    p.add_argument("--budgets", default=",".join(map(str, BUDGETS)))
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--first-episode", type=int, default=0)
    p.add_argument("--K", type=int, default=500)
    p.add_argument("--max-steps", type=int, default=90)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log", default="anytime.jsonl", help="per-episode JSONL (appended)")
    p.add_argument("--from-logs", nargs="+", default=None, help="tabulate logs, run nothing")
    p.add_argument("--plot", default=None, help="write the curve as a PNG here")
    p.add_argument("--out", default=None, help="also write the markdown section here")
    args = p.parse_args(argv)
    keys = [k for k in args.problems.split(",") if k]
    if any(k not in PROBLEMS for k in keys):
        p.error(f"--problems: expected some of {','.join(PROBLEMS)}")
    budgets = [float(b) for b in args.budgets.split(",") if b]
    if args.from_logs is None:
        if args.reference is None and os.environ.get("DESPOT_SRC"):
            args.reference = os.path.join(os.environ["DESPOT_SRC"], "build")
        if args.reference is None:
            print("bench_anytime: skipped, no reference DESPOT (give --reference or set "
                  "DESPOT_SRC; --from-logs tabulates a log)")
            return 0
        run(args, keys, budgets)
    by = load(args.from_logs or [args.log])
    if args.plot:
        plot(by, args.plot)
    lines = ["## planning: the anytime curve against the reference DESPOT", "",
             f"Machine: {os.cpu_count()} CPUs, Python {platform.python_version()}, shared with "
             "other jobs (the load average is logged per episode).",
             "Command: `.venv/bin/python benchmarks/bench_anytime.py "
             + " ".join(sys.argv[1:] if argv is None else argv) + "`", "",
             *table(by), "", "Goal (ours at 0.1 s >= the reference at 1 s):", *goal(by), ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
