"""Record the reference episodes of the closed loop (tests/data/loop_reference.npz).

Run once at commit 535d85f, before the loops were merged into one (issue 28), with
``.venv/bin/python tests/data/make_loop_reference.py``; tests/test_sim_loop_regression.py
replays the same scenarios through today's loop and demands identical states, actions and
rewards. Every planner is trial-capped (no time budget), so the episodes are a function of
the seeds alone. The file holds, per scenario ``name``, arrays ``name/field``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("loop_reference.npz")

#: The kitchen episodes: (name, human, seed, planner seed, interleaved, max_steps).
KITCHEN = [("kitchen_intent_s0", "intent", 0, 0, True, 60),
           ("kitchen_intent_s1", "intent", 1, 3, True, 60),
           ("kitchen_intent_s2_plain", "intent", 2, 1, False, 60),
           ("kitchen_amm_s3", "amm", 3, 2, True, 60)]
KITCHEN_FIELDS = ("human", "robot", "env", "latent", "belief", "human_action",
                  "robot_action", "robot_executed", "reward", "safety_stop", "said",
                  "belief_reset", "trials")
#: The communication episodes: (condition, seed, planner seed).
COMM = [(c, s, s + 10) for c in ("silent", "hand-crafted", "pomdp") for s in (0, 1, 2)]
COMM_STEPS = 40
#: The generic POMDP episodes: (name, model, belief, interleaved, seed).
POMDP = [("tiger_exact_s0", "tiger", "exact", False, 0),
         ("tiger_particle_s1", "tiger", "particle", False, 1),
         ("tiger_particle_s2_inter", "tiger", "particle", True, 2),
         ("rock_particle_s0", "rock", "particle", False, 0),
         ("rock_particle_s1_inter", "rock", "particle", True, 1)]


def kitchen_setup():
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import bounds
    from adacorl.robot import compile

    k = SharedWorkspace.small(n_cups=2)
    amm = k.hand_crafted()
    model = compile(k.task, amm)
    return k, amm, model, bounds(model, verbose=0)


def comm_setup():
    from adacorl.comm import CostModel
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.planning import bounds
    from adacorl.robot import compile

    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    spec = k.comm_spec(p_command=0.7, p_inform=0.6, cost=CostModel(h=3))
    cm = k.compile_comm(k.hand_crafted(), spec)
    silent = compile(k.task, k.hand_crafted())
    return k, cm, silent, bounds(cm.pomdp, verbose=0), bounds(silent, verbose=0)


def participant(k, cm, seed: int):
    """A talkative participant (tells its intent unasked a third of the time), slower on
    odd seeds, so the episodes differ and the listening robot hears something."""
    return k.participant(cm, speed=1.0 + 0.5 * (seed % 2), p_a=0.3, p_t=0.8)


def planner_config(seed: int, trials: int = 30):
    from adacorl.planning import DespotConfig

    return DespotConfig(K=50, time_budget=None, max_trials=trials, random_state=seed)


def pomdp_model(name: str):
    from adacorl.planning import rock_sample, tiger

    return tiger() if name == "tiger" else rock_sample(4, 3)


def main() -> None:
    from adacorl.comm.policies import run_comm_episode
    from adacorl.planning import run_episode as run_pomdp, solve
    from adacorl.sim import AmmHuman, run_episode

    out: dict[str, np.ndarray] = {}
    k, amm, model, b = kitchen_setup()
    for name, human, seed, pseed, inter, steps in KITCHEN:
        h = k.ground_truth() if human == "intent" else AmmHuman(amm)
        rec = run_episode(model, solve(planner_config(pseed), model, bounds=b), h,
                          random_state=seed, interleaved=inter, max_steps=steps)
        for f in KITCHEN_FIELDS:
            out[f"{name}/{f}"] = np.asarray(getattr(rec, f))
    k, cm, silent, b_comm, b_silent = comm_setup()
    for cond, seed, pseed in COMM:
        m, bb = (cm.pomdp, b_comm) if cond == "pomdp" else (silent, b_silent)
        ep = run_comm_episode(cond, cm, planner=solve(planner_config(pseed), m, bounds=bb),
                              silent=silent, human=participant(k, cm, seed), random_state=seed,
                              max_steps=COMM_STEPS, rules=k.comm_rules(cm))
        name = f"comm_{cond}_s{seed}"
        out[f"{name}/actions"] = np.array([cm.actions.index(a) for a in ep.actions])
        out[f"{name}/said"] = np.asarray(ep.said)
        out[f"{name}/summary"] = np.array([ep.reward, ep.steps, ep.done, ep.messages,
                                           ep.answers, ep.safety_stops], dtype=np.float64)
    for name, mname, belief, inter, seed in POMDP:
        ep = run_pomdp(solve(planner_config(seed, trials=20), pomdp_model(mname)),
                       max_steps=25, belief=belief, interleaved=inter, random_state=seed)
        out[f"{name}/states"] = np.asarray(ep.states)
        out[f"{name}/actions"] = np.asarray(ep.actions)
        out[f"{name}/observations"] = np.asarray(ep.observations)
        out[f"{name}/rewards"] = np.asarray(ep.rewards)
        out[f"{name}/trials"] = np.array([s.trials for s in ep.search])
    np.savez_compressed(OUT, **out)
    print(f"wrote {len(out)} arrays to {OUT.name}", file=sys.stderr)


if __name__ == "__main__":
    main()
