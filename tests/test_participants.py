"""The simulated study population (adacorl.domains.participants): the draws follow the
documented distributions (sampled moments), a seed fixes the people, and each person is a
ground-truth human whose behaviour follows their own numbers, not the robot's model."""

from __future__ import annotations

import numpy as np
import pytest

from adacorl import _core
from adacorl.comm import CostModel
from adacorl.domains.kitchen import STATION_NAMES, SharedWorkspace
from adacorl.domains.participants import (INFORM_SPREAD, POPULATION, draw_population,
                                          participant_human, population_moments)
from adacorl.errors import InvalidConfigError


def test_sampled_moments_match_the_documented_distributions():
    people = draw_population(20_000, seed=7)
    for name in POPULATION:
        if name == "p_inform":
            v = np.array([np.mean(p.p_inform) for p in people])
        else:
            v = np.array([getattr(p, name) for p in people])
        mean, var = population_moments(name)
        lo, hi = POPULATION[name][2]
        assert v.min() >= lo and v.max() <= hi, name
        if name == "p_inform":
            # the per-cup spread is uniform(-s, s) around the person's mean (clipped)
            var = var + INFORM_SPREAD ** 2 / 3 / 4
        se = np.sqrt(var / v.size)
        assert abs(v.mean() - mean) < 5 * se, (name, v.mean(), mean)
        assert v.var() == pytest.approx(var, rel=0.08), name
    cups = np.array([p.p_inform for p in people])
    dev = cups - cups.mean(axis=1, keepdims=True)
    assert np.abs(dev).max() <= 2 * INFORM_SPREAD + 1e-12


def test_a_seed_fixes_the_population_and_another_seed_changes_it():
    a, b = draw_population(15, seed=2026), draw_population(15, seed=2026)
    assert [p.to_dict() for p in a] == [p.to_dict() for p in b]
    c = draw_population(15, seed=2027)
    assert [p.to_dict() for p in a] != [p.to_dict() for p in c]
    # The first 15 of a larger population are not the same people (one draw per field),
    # so a run's size is part of its population: the run folder records it.
    assert len({p.index for p in a}) == 15


def test_bad_population_sizes_name_the_argument():
    with pytest.raises(InvalidConfigError, match="n"):
        draw_population(0)
    with pytest.raises(InvalidConfigError, match="n_cups"):
        draw_population(3, n_cups=0)


def _next_after_pantry(k, cm, person, runs=300, seed=0):
    """How often the person, finishing at the pantry with no message in effect, goes to
    each intent next (counted from the world's episodes with the robot waiting)."""
    human = participant_human(k, cm, person)
    counts = np.zeros(len(STATION_NAMES))
    wait = cm.task.robot_wait
    for r in range(runs):
        world = _core.World(cm.task.core, human, seed + r, True, [False] * cm.pomdp.num_actions,
                            cm.g)
        prev = None
        for _ in range(60):
            world.step(wait)
            x = int(world.latent)
            if prev == 0 and x != 0:
                counts[x] += 1
                break
            prev = x
    return counts / counts.sum()


def test_a_participant_heads_for_the_stations_by_its_own_numbers():
    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    cm = k.compile_comm(k.hand_crafted(), k.comm_spec(cost=CostModel(h=3)))
    base = draw_population(1, seed=3, n_cups=2)[0]
    from dataclasses import replace

    ketchup_lover = replace(base, p_ketchup=0.9, p_interfere=0.0)
    interferer = replace(base, p_ketchup=0.9, p_interfere=0.8)
    f = _next_after_pantry(k, cm, ketchup_lover)
    assert f[1] == pytest.approx(0.9, abs=0.06) and f[2] == pytest.approx(0.1, abs=0.06)
    # p_interfere sends them to the mustard station: 0.8 + 0.2 * 0.1 of the time.
    g = _next_after_pantry(k, cm, interferer)
    assert g[2] == pytest.approx(0.8 + 0.2 * 0.1, abs=0.06)
