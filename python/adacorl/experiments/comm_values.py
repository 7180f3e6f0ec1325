"""Why the POMDP robot talks or keeps silent: the planner's value of each message action
against the best silent action, per decision (Table 6.1's logs, the 2-cup probe).

For a belief ``b`` over joint states the planner's search starts from two bounds per
state: ``U`` (the MDP value, an upper bound) and ``L`` (the value of the observation-only
policy, a lower bound; R-DESPOT's default-policy value). One step of lookahead gives each
root action's bounds before the search (and the search tree's own ``[l, u]`` of each root
action after it, ``tree``),
``Q_U(b, a) = sum_s b(s) [R(s, a) + gamma sum_s' T(s'|s, a) U(s')]`` and ``Q_L`` alike with
``L``; the search ends with the root's own ``[l, u]``. A message that the search never says
has ``Q_U`` below the chosen action's ``Q_L`` (not worth searching) or was searched and lost.
``vpi`` is the value of perfect information about the intent under ``U``, an upper bound on
what an ask can earn.

:func:`run_pomdp_episode` runs one episode of the POMDP robot (full searches each step, in
the closed loop of :func:`adacorl.comm.policies.run_comm_episode`) and records these values
for every message said and for a seeded sample of silent decisions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


__all__ = ["root_values", "run_pomdp_episode", "PomdpEpisode"]


def root_values(m, belief, U: np.ndarray, L: np.ndarray) -> dict:
    """``q_upper``, ``q_lower`` (per action, lists) and ``vpi`` of ``belief`` (module docs)."""
    K = m.human.n_latent
    obs = belief.observed
    probs = np.asarray(belief.probs, dtype=np.float64)
    qu = np.zeros((K, m.num_actions))
    ql = np.zeros((K, m.num_actions))
    for x in np.flatnonzero(probs > 0):
        s = obs * K + int(x)
        for a in range(m.num_actions):
            nxt, pr = m.transitions(s, a)
            idx = nxt.astype(np.int64)
            r = m.reward(s, a)
            qu[x, a] = r + m.discount * float(pr @ U[idx])
            ql[x, a] = r + m.discount * float(pr @ L[idx])
    q_u, q_l = probs @ qu, probs @ ql
    return {"q_upper": q_u.tolist(), "q_lower": q_l.tolist(),
            "vpi": float(probs @ qu.max(axis=1) - q_u.max())}


def _tree_values(cm, planner, silent: list[int]) -> dict | None:
    """The search tree's ``[l, u]`` of each message and of the best silent action at the
    root after the decision (``Planner.root_action_values``), or None where the planner has none."""
    get = getattr(planner, "root_action_values", None)
    vals = get() if get is not None else None
    if not vals:
        return None
    out = {cm.actions[a]: [lo, up] for a, (lo, up) in vals.items() if cm.is_message(a)}
    best = max((a for a in vals if a in silent), key=lambda a: vals[a][0], default=None)
    if best is not None:
        out["best_silent"] = [cm.actions[best], *vals[best]]
    return out


@dataclass
class PomdpEpisode:
    reward: float
    steps: int
    done: bool
    messages: int
    answers: int
    safety_stops: int
    actions: list = field(default_factory=list)
    decisions: list = field(default_factory=list)


def run_pomdp_episode(cm, planner, human, *, seed: int, max_steps: int, U, L,
                      sample: float = 0.1, force: str | None = None) -> PomdpEpisode:
    """One episode of the POMDP robot in the closed loop (:class:`adacorl.sim.Loop`, the
    participant as its teammate) with the value records of the module docs: the robot
    searches on the loop's own belief each step (full searches); ``sample`` is the share of
    silent decisions recorded (seeded by ``seed``); ``force`` makes the robot say that
    message at its first decision (what saying it earns in the world)."""
    from ..planning import ExactBelief
    from ..sim import ExternalPolicy, Loop

    m = cm.pomdp
    rng = np.random.default_rng(seed)
    loop = Loop(m, ExternalPolicy(), human, max_steps=max_steps, random_state=seed, g=cm.g,
                messages=cm.message_table())
    msgs = [cm.message_action(n) for n in cm.spec.names()]
    silent = [a for a in range(m.num_actions) if a not in msgs]
    ep = PomdpEpisode(0.0, 0, False, 0, 0, 0)
    while not loop.done:
        t = loop.t
        belief = ExactBelief(m, observed=cm.task.core.join(*loop.state),
                             probs=list(loop.belief))
        a = planner.plan(belief)
        info = planner.action_info()
        if force is not None and t == 0:
            a = cm.message_action(force)
        if cm.is_message(a) or rng.random() < sample:
            v = root_values(m, belief, U, L)
            qu, ql = np.asarray(v["q_upper"]), np.asarray(v["q_lower"])
            best_silent = silent[int(np.argmax(ql[silent]))]
            ep.decisions.append({
                "t": t, "chosen": cm.actions[a], "said": bool(cm.is_message(a)),
                "root_lower": info.root_lower, "root_upper": info.root_upper,
                "best_silent": cm.actions[best_silent],
                "best_silent_q": [float(ql[best_silent]), float(qu[best_silent])],
                "messages_q": {cm.actions[i]: [float(ql[i]), float(qu[i])] for i in msgs},
                "vpi": v["vpi"], "tree": _tree_values(cm, planner, silent)})
        out = loop.step(robot_action=a)
        ep.reward += out.reward
        ep.steps += 1
        ep.safety_stops += int(out.stopped)
        ep.messages += int(cm.is_message(out.executed))
        ep.answers += int(out.said is not None)
        ep.actions.append(cm.actions[out.executed])
        if out.terminal:
            ep.done = True
    return ep
