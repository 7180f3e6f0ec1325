"""Decisive messages (thesis Ch. 6): on a tiny task where the robot's best action depends on
the human's intent and the intent is uncertain, a free ask answered truthfully, an inform
always complied with, and a command always obeyed each pay; the POMDP robot (R-DESPOT on
the compiled joint POMDP) says it, and its value equals the optimum found by enumerating
every action and observation sequence with exact beliefs.

The task: the human walks m0 -> m1 -> a side (L or R) and stays there; the robot pours at one
side (three uses of ``pour``); a pour waits while the human is at its side, and the arm at
the human's side costs -10 a step. The human's side shows only when the human gets there,
so a robot that commits blind is wrong half the time, one that waits to see loses steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from adacorl.amm.model import AgentMarkovModel
from adacorl.comm import Ask, Command, CommSpec, CostModel, Inform, Responses, compile_comm
from adacorl.planning import DespotConfig, ExactBelief, bounds, solve
from adacorl.task import TaskBuilder

GAMMA = 0.95
FREE = CostModel(rho_a=1e-9, rho_b=1e-9, h=4, commitment_reward=0.0,
                 commitment_penalty=-5.0)
H_STATES = ("m0", "m1", "L", "R")
H_ACTS = ("fwd", "left", "right", "stay")
R_STATES = ("home", "atL", "p1L", "p2L", "atR", "p1R", "p2R")
R_ACTS = ("goL", "goR", "pour", "wait")


def _task():
    b = TaskBuilder("decisive", discount=GAMMA, horizon=40)
    b.human(list(H_STATES), list(H_ACTS), initial="m0")
    for s in H_STATES:
        for a in H_ACTS:
            nxt = {("m0", "fwd"): "m1", ("m1", "left"): "L", ("m1", "right"): "R"}.get((s, a), s)
            b.human_transition(s, a, nxt)
    b.robot(list(R_STATES), list(R_ACTS), wait="wait", events=["poured_L", "poured_R"],
            initial="home")
    for s in R_STATES:
        side = None if s == "home" else s[-1]
        b.robot_transition(s, "wait", s)
        b.robot_transition(s, "goL", "atL" if side != "L" else s)
        b.robot_transition(s, "goR", "atR" if side != "R" else s)
        if side is None:
            b.robot_transition(s, "pour", s)
            continue
        nxt = {"at": f"p1{side}", "p1": f"p2{side}"}.get(s[:2])
        if nxt is None:
            b.robot_transition(s, "pour", f"at{side}", event=f"poured_{side}")
        else:
            b.robot_transition(s, "pour", nxt)
        b.robot_transition(s, "pour", s, when_human_in=[side])   # the pour waits
    b.environment(["todo", "done"], terminal=["done"], initial="todo")
    b.environment_transition("todo", "poured_L", "done")
    b.environment_transition("todo", "poured_R", "done")
    b.safety([], halt=False)
    b.reward(step=-1.0, progress=[{"from": "todo", "to": "done", "reward": 10.0}],
             proximity=[{"human_in": ["L"], "robot_in": ["atL", "p1L", "p2L"], "reward": -10.0},
                        {"human_in": ["R"], "robot_in": ["atR", "p1R", "p2R"],
                         "reward": -10.0}])
    return b.build()


def _amm(decided: bool) -> tuple[AgentMarkovModel, tuple[str, ...]]:
    """``decided``: intents xL, xR fixed from the start (uniform); else x0 (undecided) at m0,
    choosing xL or xR 50/50 at m1."""
    S, A = len(H_STATES), len(H_ACTS)
    names = ("xL", "xR") if decided else ("x0", "xL", "xR")
    K = len(names)
    pi = np.zeros((K, S, A))
    pi[:, :, 3] = 1.0                       # stay
    for x, n in enumerate(names):
        pi[x, 0] = np.eye(A)[0]             # m0: forward
        if n == "xL":
            pi[x, 1] = np.eye(A)[1]
        if n == "xR":
            pi[x, 1] = np.eye(A)[2]
    T_x = np.tile(np.eye(K)[:, None, None, :], (1, S, A, 1)).copy()
    if not decided:
        T_x[0, 1, :, :] = [0.0, 0.5, 0.5]   # at m1 the undecided human picks a side
    T_s = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            nxt = {(0, 0): 1, (1, 1): 2, (1, 2): 3}.get((s, a), s)
            T_s[s, a, nxt] = 1.0
    b_x = np.full(K, 1.0 / K) if decided else np.eye(K)[0]
    return AgentMarkovModel(b_x, T_x, T_s, pi), names


def _compile(message, decided: bool):
    task = _task()
    amm, names = _amm(decided)
    spec = CommSpec(messages=(message,), cost=FREE, responses=Responses(1.0, 1.0, 0.0))
    return compile_comm(task, amm, spec, intents=names)


def _q(m, belief: dict, a: int, depth: int, leaf) -> float:
    """The value of ``belief`` (state -> probability) when ``a`` is done first and then
    the best of every action and observation sequence ``depth - 1`` steps deep, with exact
    Bayes updates; ``leaf`` (upper bounds) beyond."""
    q = 0.0
    branches: dict[int, dict[int, float]] = {}
    for s, p in belief.items():
        if m.is_terminal(s):
            continue
        q += p * m.reward(s, a)
        nxt, pr = m.transitions(s, a)
        for s2, p2 in zip(nxt, pr):
            s2 = int(s2)
            for said in range(m.human.n_latent + 1):
                o = m.observation(s2 // m.human.n_latent, said - 1 if said else None)
                po = m.obs_prob(o, s2, a)
                if po > 0:
                    branches.setdefault(o, {})
                    branches[o][s2] = branches[o].get(s2, 0.0) + p * p2 * po
    for o, joint in branches.items():
        mass = sum(joint.values())
        post = {s: v / mass for s, v in joint.items()}
        if not all(m.is_terminal(s) for s in post):
            q += GAMMA * mass * _enumerate(m, post, depth - 1, leaf)[0]
    return q


def _enumerate(m, belief: dict, depth: int, leaf) -> tuple[float, int]:
    """The optimal value of ``belief`` and its first action, ``depth`` steps enumerated."""
    if depth == 0:
        return sum(p * leaf[s] for s, p in belief.items()), -1
    qs = [_q(m, belief, a, depth, leaf) for a in range(m.num_actions)]
    return max(qs), int(np.argmax(qs))


def _check(cm, name: str):
    m = cm.pomdp
    b = bounds(m, tolerance=1e-10, verbose=0)
    start = ExactBelief(m, seed=0)
    K = m.human.n_latent
    b0 = {start.observed * K + x: float(p) for x, p in enumerate(start.probs) if p > 0}
    value, best = _enumerate(m, b0, 7, b.values)
    said = cm.message_action(name)
    # Decisive: the message is the optimum by enumeration, and no silent action comes close.
    assert best == said, cm.actions[best]
    silent = max(_q(m, b0, a, 7, b.values) for a in range(m.num_actions)
                 if a != said)
    assert value > silent + 1.0
    planner = solve(DespotConfig(K=200, D=20, epsilon_0=1e-7, time_budget=None,
                                 max_trials=4000, random_state=0), m, bounds=b)
    assert planner.root_action_values() is None          # before any decision
    assert planner.plan(start) == said
    info = planner.action_info()
    assert info.root_lower == pytest.approx(value, abs=1e-6)
    assert info.root_upper == pytest.approx(value, abs=1e-3)
    # The tree's value of the message is the enumerated one; every other root action's
    # upper bound is at most it (the search closed the gap: the message is best).
    tree = planner.root_action_values()
    assert tree[said][0] == pytest.approx(value, abs=1e-6)
    assert all(up <= value + 1e-3 for a, (_lo, up) in tree.items() if a != said)
    return value


def _path(rewards) -> float:
    return sum(GAMMA ** k * r for k, r in enumerate(rewards))


def test_a_free_truthful_ask_is_said_and_valued_as_enumerated():
    cm = _compile(Ask("ask"), decided=True)
    value = _check(cm, "ask")
    # By hand: ask (the arm holds), go to the other side, three pours: -1 a step, +10 done.
    assert value == pytest.approx(_path([-1 - 1e-9, -1, -1, -1, -1 + 10]), abs=1e-9)


def test_an_always_obeyed_command_is_said_and_valued_as_enumerated():
    cm = _compile(Command("go_right", target="xR", when_human_in=("m1",), compliance=1.0),
                  decided=False)
    value = _check(cm, "go_right")
    # Command at m0, then go left and pour while the human, sent right, never blocks.
    assert value == pytest.approx(_path([-1 - 1e-9, -1, -1, -1, -1 + 10]), abs=1e-9)


def test_an_always_complied_inform_is_said_and_valued_as_enumerated():
    cm = _compile(Inform("pour_left", event="poured_L", avoid=("xL",), compliance=1.0),
                  decided=False)
    value = _check(cm, "pour_left")
    assert value == pytest.approx(_path([-1 - 1e-9, -1, -1, -1, -1 + 10]), abs=1e-9)
