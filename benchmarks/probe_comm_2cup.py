"""The issue's probe: docs/comm.md's 2-cup kitchen with rho_a = 0.01, rho_b = 1.5 and
compliance 1.0 (robot model and participant alike) - why does the POMDP robot say nothing?

Either the task (nothing left to tell: no message changes what the team earns) or the
planner (message actions undervalued by its bounds, default policy or search). Each
decision of ``--episodes`` closed-loop episodes of the POMDP robot is logged with the values
of :mod:`adacorl.experiments.comm_values` (each message's and the best silent action's
one-step bounds, the value of perfect information about the intent, the root's bounds);
the silent robot and the robot forced to say each message at its first decision run
against the same participants (compliance 1.0, truthful and responsive) for comparison.

Run: ``.venv/bin/python benchmarks/probe_comm_2cup.py [--episodes 6] [--write]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)

    from _results import commit, machine, write_section

    from adacorl.comm import CostModel
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import DespotConfig, bounds, solve

    kitchen = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    spec = kitchen.comm_spec(p_command=1.0, p_inform=1.0,
                             cost=CostModel(rho_a=0.01, rho_b=1.5, h=3))
    cm = kitchen.compile_comm(kitchen.hand_crafted(), spec)
    b = bounds(cm.pomdp, tolerance=1e-6, verbose=0)
    U = np.asarray(b.upper_bound)
    from adacorl.comm.policies import run_comm_episode
    from adacorl.robot import compile as compile_robot

    silent = compile_robot(kitchen.task, kitchen.hand_crafted())
    b_silent = bounds(silent, tolerance=1e-6, verbose=0)

    def person():
        return kitchen.participant(cm, speed=1.0, p_command=1.0, p_inform=1.0, p_r=1.0,
                                   p_t=1.0, p_a=0.0)

    from adacorl.experiments.comm_values import run_pomdp_episode

    L = np.asarray(b.observation_policy.values)
    lines = []
    silent_totals = []
    for ep in range(args.episodes):
        planner = solve(DespotConfig(K=500, time_budget=None, max_trials=args.trials,
                                     random_state=ep), silent, bounds=b_silent)
        silent_totals.append(run_comm_episode("silent", cm, planner=planner, silent=silent,
                                              human=person(), random_state=100 + ep,
                                              max_steps=60).reward)
    summary = [f"| silent robot (no messages) | {', '.join(f'{v:.2f}' for v in silent_totals)}"
               " | | 0 | | | |"]
    for force in [None] + list(spec.names()):
        totals, said, gaps, vpis, steps, searched = [], 0, [], [], [], 0
        for ep in range(args.episodes):
            planner = solve(DespotConfig(K=500, time_budget=None, max_trials=args.trials,
                                         random_state=ep), cm.pomdp, bounds=b)
            e = run_pomdp_episode(cm, planner, person(), seed=100 + ep, max_steps=60, U=U,
                                  L=L, sample=1.0, force=force)
            totals.append(e.reward)
            steps.append(e.steps)
            said += e.messages
            for d in e.decisions:
                best_msg_u = max(u for _l, u in d["messages_q"].values())
                gaps.append(best_msg_u - d["best_silent_q"][0])
                searched += int(best_msg_u > d["best_silent_q"][0])
                vpis.append(d["vpi"])
            if force is None and ep < 2:
                lines += [f"Episode {ep} (reward {e.reward:.2f}):", "",
                          "| t | chosen | best message [Q_L, Q_U] | best silent [Q_L, Q_U] | "
                          "VPI | root [l, u] |", "| --- | --- | --- | --- | --- | --- |"]
                for d in e.decisions:
                    name, (lo, up) = max(d["messages_q"].items(), key=lambda kv: kv[1][1])
                    sl, su = d["best_silent_q"]
                    lines.append(f"| {d['t']} | {d['chosen']} | {name} [{lo:.2f}, {up:.2f}] | "
                                 f"{d['best_silent']} [{sl:.2f}, {su:.2f}] | {d['vpi']:.3f} | "
                                 f"[{d['root_lower']:.2f}, {d['root_upper']:.2f}] |")
                lines.append("")
        summary.append(f"| {force or 'POMDP robot (free choice)'} | "
                       f"{', '.join(f'{v:.2f}' for v in totals)} | {np.mean(steps):.1f} | "
                       f"{said} | {max(gaps):+.3f} | {searched} of {len(gaps)} | "
                       f"{max(vpis):.3f} |")
        print(summary[-1], flush=True)
    head = ["| robot | episode rewards | mean steps | messages said | max (best message Q_U - "
            "best silent Q_L) | decisions where a message could beat silence | max VPI |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    text = "\n".join(head + summary) + "\n\nDecisions of the free robot:\n\n" + \
        "\n".join(lines)
    print(text)
    if args.write:
        write_section("probe_comm_2cup", [
            "## Probe: the 2-cup kitchen says nothing (`probe_comm_2cup.py`)", "",
            f"Machine: {machine()}. Commit {commit()}. Command: `.venv/bin/python "
            f"benchmarks/probe_comm_2cup.py --episodes {args.episodes} --trials {args.trials} "
            "--write`.", "", text])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
