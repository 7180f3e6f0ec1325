"""The Gymnasium and PettingZoo wrappers of the Rust kitchen pass their libraries' checkers,
and a step agrees with the kitchen's own."""

import numpy as np
import pytest

from adacorl.envs import OvercookedEnv, OvercookedParallelEnv
from adacorl.errors import InvalidConfigError


def test_gymnasium_checker_and_a_greedy_teammate():
    from gymnasium.utils.env_checker import check_env

    env = OvercookedEnv("coordination_ring", position=1, horizon=50)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    total, steps = 0.0, 0
    rng = np.random.default_rng(0)
    while True:
        obs, r, term, trunc, info = env.step(int(rng.integers(6)))
        total += r
        steps += 1
        if term or trunc:
            break
    assert steps == 50 and env.observation_space.contains(obs)
    with pytest.raises(InvalidConfigError, match="action"):
        env.step(7)
    with pytest.raises(InvalidConfigError, match="position"):
        OvercookedEnv(position=2)


def test_pettingzoo_parallel_api_and_the_kitchens_step():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(OvercookedParallelEnv("cramped_room", horizon=30), num_cycles=40)
    env = OvercookedParallelEnv("cramped_room", horizon=5)
    obs, infos = env.reset(seed=1)
    s0 = infos["chef_0"]["state"]
    _, rew, _, trunc, infos = env.step({"chef_0": 5, "chef_1": 3})
    want = env.kitchen.step(s0, 5, 3)[0]
    assert np.array_equal(infos["chef_0"]["state"], want)
    with pytest.raises(InvalidConfigError, match="actions"):
        env.step({"chef_0": 0})
