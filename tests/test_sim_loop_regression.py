"""The one closed loop (issue 28) gives the episodes the three former runners gave: the
scenarios of tests/data/make_loop_reference.py, recorded before the change, replayed
through today's loop with the same seeds, must match step for step (states, actions,
observations, rewards, what was said, the belief, the planner's trial counts)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from adacorl.comm.policies import run_comm_episode
from adacorl.planning import solve
from adacorl.sim import AmmHuman, run_episode, run_pomdp_episode

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
import make_loop_reference as ref  # noqa: E402

REF = np.load(DATA / "loop_reference.npz")


def same(name: str, field: str, got) -> None:
    want = REF[f"{name}/{field}"]
    got = np.asarray(got)
    assert got.shape == want.shape, f"{name}/{field}: shape {got.shape} != {want.shape}"
    assert np.array_equal(got, want), f"{name}/{field} differs at step " \
        f"{int(np.argmax(got.reshape(len(got), -1) != want.reshape(len(want), -1)) or 0)}"


@pytest.fixture(scope="module")
def kitchen():
    return ref.kitchen_setup()


@pytest.mark.parametrize("case", ref.KITCHEN, ids=[c[0] for c in ref.KITCHEN])
def test_kitchen_episodes_are_unchanged(kitchen, case):
    k, amm, model, b = kitchen
    name, human, seed, pseed, inter, steps = case
    h = k.ground_truth() if human == "intent" else AmmHuman(amm)
    rec = run_episode(model, solve(ref.planner_config(pseed), model, bounds=b), h,
                      random_state=seed, interleaved=inter, max_steps=steps)
    for f in ref.KITCHEN_FIELDS:
        same(name, f, getattr(rec, f))


def test_communication_conditions_are_unchanged():
    k, cm, silent, b_comm, b_silent = ref.comm_setup()
    heard = 0
    for cond, seed, pseed in ref.COMM:
        m, bb = (cm.pomdp, b_comm) if cond == "pomdp" else (silent, b_silent)
        ep = run_comm_episode(cond, cm, planner=solve(ref.planner_config(pseed), m, bounds=bb),
                              silent=silent, human=ref.participant(k, cm, seed),
                              random_state=seed, max_steps=ref.COMM_STEPS,
                              rules=k.comm_rules(cm))
        name = f"comm_{cond}_s{seed}"
        same(name, "actions", [cm.actions.index(a) for a in ep.actions])
        same(name, "said", ep.said)
        same(name, "summary", np.array([ep.reward, ep.steps, ep.done, ep.messages,
                                        ep.answers, ep.safety_stops], dtype=np.float64))
        heard += ep.answers
    assert heard > 0  # the listening robot's Bayes step was exercised


@pytest.mark.parametrize("case", ref.POMDP, ids=[c[0] for c in ref.POMDP])
def test_model_simulated_episodes_are_unchanged(case):
    name, mname, belief, inter, seed = case
    ep = run_pomdp_episode(solve(ref.planner_config(seed, trials=20), ref.pomdp_model(mname)),
                           max_steps=25, belief=belief, interleaved=inter, random_state=seed)
    same(name, "states", ep.states)
    same(name, "actions", ep.actions)
    same(name, "observations", ep.observations)
    same(name, "rewards", ep.rewards)
    same(name, "trials", [s.trials for s in ep.search])
