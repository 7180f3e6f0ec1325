"""Communication at the study's size (thesis Sec. 6.11.1; issue: if, when and what to say).

The joint POMDP of the study's kitchen (``SharedWorkspace.study()``: 39,936 task states,
the communication spec of Sec. 6.4.2: 4 informs, 1 ask, 2 commands, h_RC = 3 s = 4 steps;
31.9 M states, 13 actions, docs/comm.md) with the hand-crafted interim human model and its
compliance and responses:

* compile time of the joint POMDP and its size;
* the MDP bounds (structured value iteration with the tabulated observation-only lower
  bound; a progress bar over the progress levels while they are solved): wall and CPU
  time, peak memory;
* ``--decisions`` full R-DESPOT decisions at ``--budget`` s (K = 500, D = 90) in closed-loop
  episodes against simulated participants: p50 / p99 / max latency, the share over budget,
  trials per decision, root gap, messages said.

Run: ``.venv/bin/python benchmarks/bench_comm.py [--decisions 1000] [--budget 0.3]
[--write]``; ``--write`` replaces this benchmark's section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import sys

from _results import bench_args, commit, decisions, machine, peak_mb, table, timed, write_section


def main(argv: list[str]) -> int:
    args = bench_args(__doc__, argv)

    from adacorl.comm import CostModel
    from adacorl.domains.kitchen import STUDY_H_RC, SharedWorkspace
    from adacorl.planning import DespotConfig, bounds, solve
    from adacorl.sim import run_episode

    rows: list[tuple[str, str]] = []
    base = peak_mb()
    kitchen = SharedWorkspace.study()
    spec = kitchen.comm_spec(cost=CostModel(h=STUDY_H_RC))
    cm, t_c, c_c = timed(lambda: kitchen.compile_comm(kitchen.hand_crafted(), spec))
    m = cm.pomdp
    rows.append(("joint POMDP", f"{cm.task.n_states:,} task states (base task "
                 f"{kitchen.task.n_states:,} x {cm.n_comm} communication states) x "
                 f"{cm.human.n_latent} intents = {m.num_states:,} states, {m.num_actions} "
                 f"actions ({len(cm.spec.messages)} messages)"))
    rows.append(("compile (extended task + context AMM + responses)",
                 f"{t_c:.2f} s wall, {c_c:.2f} s CPU"))
    b, t_b, c_b = timed(lambda: bounds(m, tolerance=args.tolerance, verbose=1))
    rows.append((f"MDP bounds (tolerance {args.tolerance:g}, with the tabulated lower bound)",
                 f"{t_b:.1f} s wall, {c_b:.1f} s CPU; {b.iterations} level sweeps; residual "
                 f"{b.residual:.2e}"))
    rows.append(("peak memory after the bounds", f"{peak_mb():.0f} MB (process; {base:.0f} MB "
                 "before building anything)"))
    print("\n".join(f"{k}: {v}" for k, v in rows), flush=True)

    def episode(ep: int, steps: int):
        human = kitchen.participant(cm, speed=1.0 + 0.1 * (ep % 3))
        planner = solve(DespotConfig(K=500, D=90, time_budget=args.budget, random_state=ep),
                        m, bounds=b)
        return run_episode(m, planner, human, max_steps=min(cm.task.horizon, steps), g=cm.g,
                           interleaved=False, random_state=1000 + ep)

    said = []

    def messages(rec) -> str:
        said.append(sum(cm.is_message(int(a)) for a in rec.robot_executed))
        return f"{said[-1]} messages"

    rows += decisions(episode, args.decisions, args.budget, messages)
    rows.append(("messages said", f"{sum(said)} in {len(said)} episodes"))
    text = table(rows)
    print(text)
    if args.write:
        write_section("bench_comm", [
            "## Communication POMDP at the study's size (`bench_comm.py`)", "",
            "The joint POMDP of thesis Sec. 6.11.1 (docs/comm.md); the issue's goal: decisions "
            "at 0.3 s with p99 <= 0.31 s on the ~31 M-state model.",
            f"Machine: {machine()}. Commit {commit()}. Command: "
            f"`.venv/bin/python benchmarks/bench_comm.py --decisions {args.decisions} "
            f"--budget {args.budget} --write`.", "", text, "",
            "Notes: the joint model is the study's (docs/comm.md: 39,936 task states x 160 "
            "communication states x 5 intents; the thesis about 31 M). Decisions are full "
            "searches (`interleaved=False`), each timed against the budget. The host's 2 cores "
            "are shared with other jobs."])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
