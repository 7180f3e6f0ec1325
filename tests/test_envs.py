"""Gymnasium, PettingZoo and Minari interfaces of the kitchen tasks."""

from __future__ import annotations

import os

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

from adacorl.domains.kitchen import SharedWorkspace
from adacorl.envs import RobotEnv, TeamEnv, export_minari, make_kitchen_env
from adacorl.errors import InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.sim import AmmHuman


@pytest.fixture(scope="module")
def kitchen():
    return SharedWorkspace.small()


def test_robot_env_passes_the_gymnasium_checker(kitchen):
    env = RobotEnv(kitchen.task, kitchen.ground_truth(), max_steps=40)
    check_env(env, skip_render_check=True)


def test_robot_env_with_a_talking_human_passes_the_checker(kitchen):
    human = AmmHuman(kitchen.hand_crafted(), talk=(0.9, 0.9, 0.2))
    env = RobotEnv(kitchen.task, human, n_said=5, max_steps=30)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    said = []
    for _ in range(30):
        obs, *_rest, info = env.step(env.task.robot_wait)
        assert obs["said"] == info["said"] + 1
        said.append(info["said"])
    assert max(said) >= 0, "an unprompted tell of 0.2 a step is heard within 30 steps"


def test_robot_env_steps_the_world(kitchen):
    env = RobotEnv(kitchen.task, kitchen.ground_truth(), render_mode="ansi")
    obs, info = env.reset(seed=3)
    assert obs.shape == (3,) and env.observation_space.contains(obs)
    total, steps = 0.0, 0
    rng = np.random.default_rng(0)
    while True:
        obs, r, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
        total += r
        steps += 1
        if info["safety_stop"]:
            assert info["executed"] == kitchen.task.robot_wait
        if term or trunc:
            break
    assert trunc and steps == kitchen.horizon  # a random arm does not fill four cups
    assert env.render().startswith(f"t={steps} ")
    with pytest.raises(InvalidConfigError, match="reset"):
        env.step(0)


def test_same_seed_same_episode(kitchen):
    def roll(seed):
        env = make_kitchen_env("small", max_steps=25)
        obs, _ = env.reset(seed=seed)
        out = [obs.tolist()]
        for t in range(25):
            obs, *_ = env.step(t % env.action_space.n)
            out.append(obs.tolist())
        return out

    assert roll(5) == roll(5)
    assert roll(5) != roll(6)


def test_a_human_factory_gives_a_new_participant_per_episode(kitchen):
    seen = []

    def factory(seed):
        seen.append(seed)
        return kitchen.ground_truth()

    env = RobotEnv(kitchen.task, factory, max_steps=5)
    env.reset(seed=0)
    env.reset()
    assert len(seen) == 2 and seen[0] != seen[1]


@pytest.mark.parametrize("make, err, match", [
    (lambda k: RobotEnv("task", k.ground_truth()), InvalidModelError, "task"),
    (lambda k: RobotEnv(k.task, "human"), InvalidModelError, "human"),
    (lambda k: RobotEnv(k.task, k.ground_truth(), max_steps=0), InvalidConfigError, "max_steps"),
    (lambda k: RobotEnv(k.task, k.ground_truth(), max_steps=2.5), InvalidConfigError,
     "max_steps"),
    (lambda k: RobotEnv(k.task, k.ground_truth(), render_mode="human"), InvalidConfigError,
     "render_mode"),
    (lambda k: RobotEnv(k.task, k.ground_truth(), n_said=-1), InvalidConfigError, "n_said"),
    (lambda k: RobotEnv(k.task, lambda s: "nobody", max_steps=3).reset(seed=0),
     InvalidModelError, r"human\(seed\)"),
    (lambda k: RobotEnv(k.task, k.ground_truth()).step(0), InvalidConfigError, "reset"),
    (lambda k: _stepped(RobotEnv(k.task, k.ground_truth()), 99), InvalidConfigError, "action"),
    (lambda k: _stepped(RobotEnv(k.task, k.ground_truth()), True), InvalidConfigError, "action"),
    (lambda k: make_kitchen_env("huge"), InvalidConfigError, "size"),
    (lambda k: TeamEnv(None), InvalidModelError, "task"),
    (lambda k: TeamEnv(k.task, max_steps=-3), InvalidConfigError, "max_steps"),
    (lambda k: _team(k).step({"robot": 0}), InvalidConfigError, "human"),
    (lambda k: _team(k).step({"robot": 0, "human": 9}), InvalidConfigError, "human"),
    (lambda k: _team(k).observation_space("dog"), InvalidConfigError, "agent"),
])
def test_bad_inputs_name_the_argument(kitchen, make, err, match):
    with pytest.raises(err, match=match):
        make(kitchen)


def _stepped(env, action):
    env.reset(seed=0)
    return env.step(action)


def _team(k):
    env = TeamEnv(k.task, max_steps=10)
    env.reset(seed=0)
    return env


def test_team_env_passes_the_pettingzoo_tests(kitchen):
    parallel_api_test(TeamEnv(kitchen.task, max_steps=60), num_cycles=300)
    parallel_seed_test(lambda: TeamEnv(kitchen.task, max_steps=60))


def test_team_env_applies_the_safety_stop(kitchen):
    task = kitchen.task
    env = TeamEnv(task, max_steps=400)
    rng = np.random.default_rng(0)
    stops = 0
    for ep in range(30):
        obs, _ = env.reset(seed=ep)
        while env.agents:
            h, r, _e = obs["robot"]
            near = bool(task.core.near(int(h), int(r)))
            acts = {a: int(rng.integers(env.action_space(a).n)) for a in env.agents}
            obs2, rew, term, trunc, infos = env.step(acts)
            assert infos["robot"]["safety_stop"] == near
            if near:
                stops += 1
                assert infos["robot"]["executed"] == task.robot_wait
            assert rew["human"] == rew["robot"]
            if env.agents:
                obs = obs2
    assert stops > 0, "random agents meet within the safety radius at least once"


def test_human_records_export_to_minari(tmp_path, kitchen):
    import minari

    from adacorl.planning import DespotConfig, bounds, solve
    from adacorl.robot import compile
    from adacorl.sim import run_episode

    model = compile(kitchen.task, kitchen.hand_crafted())
    b = bounds(model, verbose=0)
    planner = solve(DespotConfig(K=50, time_budget=None, max_trials=20), model, bounds=b)
    recs = [run_episode(model, planner, kitchen.ground_truth(), random_state=s, max_steps=m)
            for s, m in ((0, None), (1, 10))]
    ds = export_minari(recs, kitchen.task, "kitchen/human-v0", tmp_path)
    assert ds.total_episodes == 2 and ds.total_steps == sum(r.steps for r in recs)
    os.environ["MINARI_DATASETS_PATH"] = str(tmp_path)
    try:
        eps = list(minari.load_dataset("kitchen/human-v0").iterate_episodes())
    finally:
        os.environ.pop("MINARI_DATASETS_PATH")
    for ep, rec in zip(eps, recs):
        np.testing.assert_array_equal(ep.observations[:, 0], rec.human)
        np.testing.assert_array_equal(ep.actions, rec.human_action)
        np.testing.assert_array_equal(ep.infos["latent"].ravel(), rec.latent)
        assert bool(ep.terminations[-1]) == rec.done and bool(ep.truncations[-1]) != rec.done
    with pytest.raises(InvalidDataError, match="records"):
        export_minari([], kitchen.task, "kitchen/none-v0", tmp_path)
    with pytest.raises(InvalidConfigError, match="dataset_id"):
        export_minari(recs, kitchen.task, "no version", tmp_path)
