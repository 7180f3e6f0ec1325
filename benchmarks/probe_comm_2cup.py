"""The issue's probe: docs/comm.md's 2-cup kitchen with rho_a = 0.01, rho_b = 1.5 and
compliance 1.0 (robot model and participant alike) - why does the POMDP robot say nothing?

Either the task (nothing left to tell: no message changes what the team earns) or the
planner (message actions undervalued by its bounds, default policy or search). Per decision
of ``--episodes`` closed-loop episodes of the POMDP robot this measures, on the belief the
robot holds:

* ``Q_up(a)``: each action's value under the MDP upper bound, ``sum_s b(s) [R(s, a) + gamma
  sum_s' T(s'|s, a) U(s')]`` (what the search starts from: an action whose ``Q_up`` is below
  the best action's lower bound is never worth searching);
* the best message's ``Q_up`` minus the best silent action's ``Q_up``;
* the value of perfect information about the intent, ``sum_x b(x) max_a Q_up(s, x, a) -
  max_a sum_x b(x) Q_up(s, x, a)`` (an upper bound on what any ask can earn);
* the root's lower and upper bounds at the end of the search, and the chosen action.

Then the same episodes with the robot forced to say each message once at the first decision
where it can (``--forced``) show what saying it earns in the world.

Run: ``.venv/bin/python benchmarks/probe_comm_2cup.py [--episodes 6] [--write]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def q_upper(m, belief, U) -> np.ndarray:
    """``Q_up(b, a)`` for every action (module docs); belief over joint states."""
    K = m.human.n_latent
    obs = belief.observed
    q = np.zeros(m.num_actions)
    per_x = np.zeros((K, m.num_actions))
    for x, p in enumerate(belief.probs):
        s = obs * K + x
        for a in range(m.num_actions):
            nxt, pr = m.transitions(s, a)
            v = m.reward(s, a) + m.discount * float(np.dot(pr, U[nxt.astype(np.int64)]))
            per_x[x, a] = v
            q[a] += p * v
    probs = np.asarray(belief.probs)
    vpi = float(probs @ per_x.max(axis=1) - q.max())
    return q, vpi


def episode(cm, planner, human, seed, U, force=None, max_steps=60):
    from adacorl import _core
    from adacorl.comm.policies import _asks
    from adacorl.planning import ExactBelief

    m = cm.pomdp
    world = _core.World(cm.task.core, human, seed, True, _asks(cm), cm.g)
    belief = ExactBelief(m, seed=seed)
    rows, total, said_msgs, forced_done = [], 0.0, [], False
    for t in range(max_steps):
        q, vpi = q_upper(m, belief, U)
        a = planner.plan(belief)
        info = planner.action_info()
        if force is not None and not forced_done and not world.stop_engaged:
            a, forced_done = cm.message_action(force), True
        msgs = [cm.message_action(n) for n in cm.spec.names()]
        silent = [i for i in range(m.num_actions) if i not in msgs]
        rows.append(dict(t=t, chosen=cm.actions[a], q_msg=float(q[msgs].max()),
                         q_silent=float(q[silent].max()), vpi=vpi,
                         lower=info.root_lower, upper=info.root_upper))
        executed, stopped, _ah, said, reward, terminal = world.step(a)
        total += reward
        if cm.is_message(executed):
            said_msgs.append(cm.actions[executed])
        obs = m.observation(world.observed, None if said is None else int(said))
        belief.update(executed, obs)
        if terminal:
            break
    return total, len(rows), said_msgs, rows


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
    U = np.asarray(b.values)
    from adacorl.comm.policies import run_comm_episode
    from adacorl.robot import compile as compile_robot

    silent = compile_robot(kitchen.task, kitchen.hand_crafted())
    b_silent = bounds(silent, tolerance=1e-6, verbose=0)

    def person():
        return kitchen.participant(cm, speed=1.0, p_command=1.0, p_inform=1.0, p_r=1.0,
                                   p_t=1.0, p_a=0.0)

    lines = []
    silent_totals = []
    for ep in range(args.episodes):
        planner = solve(DespotConfig(K=500, time_budget=None, max_trials=args.trials,
                                     random_state=ep), silent, bounds=b_silent)
        silent_totals.append(run_comm_episode("silent", cm, planner=planner, silent=silent,
                                              human=person(), random_state=100 + ep,
                                              max_steps=60).reward)
    summary = [f"| silent robot (no messages) | {', '.join(f'{v:.2f}' for v in silent_totals)}"
               " | | 0 | | |"]
    for force in [None] + list(spec.names()):
        totals, said_all, gaps, vpis, steps = [], [], [], [], []
        for ep in range(args.episodes):
            human = person()
            planner = solve(DespotConfig(K=500, time_budget=None, max_trials=args.trials,
                                         random_state=ep), cm.pomdp, bounds=b)
            total, n, said, rows = episode(cm, planner, human, 100 + ep, U, force)
            totals.append(total)
            steps.append(n)
            said_all += said
            gaps += [r["q_msg"] - r["q_silent"] for r in rows]
            vpis += [r["vpi"] for r in rows]
            if force is None and ep == 0:
                lines.append("| t | chosen | best message Q_up | best silent Q_up | VPI | root l | "
                             "root u |")
                lines.append("| --- | --- | --- | --- | --- | --- | --- |")
                for r in rows:
                    lines.append(f"| {r['t']} | {r['chosen']} | {r['q_msg']:.3f} | "
                                 f"{r['q_silent']:.3f} | {r['vpi']:.4f} | {r['lower']:.3f} | "
                                 f"{r['upper']:.3f} |")
        summary.append(f"| {force or 'planner (free choice)'} | "
                       f"{', '.join(f'{v:.2f}' for v in totals)} | {np.mean(steps):.1f} | "
                       f"{len(said_all)} | {max(gaps):+.3f} | {max(vpis):.4f} |")
        print(summary[-1], flush=True)
    head = ["| robot | episode rewards | steps | messages said | max (best message - best "
            "silent) Q_up | max VPI |", "| --- | --- | --- | --- | --- | --- |"]
    text = "\n".join(head + summary) + "\n\nDecisions of the first free episode:\n\n" + \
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
