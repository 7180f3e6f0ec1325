"""LaserTag: the model against an independent Python oracle of its definition (map, moves,
the opponent's escape, laser ranges, folded-Gaussian readings), drawn observations against
their probabilities, a planner's decision on it, and its bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adacorl.errors import InvalidModelError
from adacorl.planning import LASER_TAG_MAP, DespotConfig, ParticleBelief, laser_tag, solve

DIRS = [(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, -1), (-1, 1)]


def erf_7_1_26(x):
    """Abramowitz & Stegun 7.1.26, the reference DESPOT's error function."""
    t = 1 / (1 + 0.3275911 * abs(x))
    y = 1 - t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (
        -1.453152027 + t * 1.061405429)))) * math.exp(-x * x)
    return math.copysign(y, x)


def test_the_error_function_is_within_its_published_accuracy():
    for x in np.linspace(-4, 4, 81):
        assert abs(erf_7_1_26(x) - math.erf(x)) < 1.5e-7


class Oracle:
    """LaserTag written out from its definition (module docs of laser_tag.rs)."""

    def __init__(self, rows):
        self.rows = rows
        self.cells = [(x, y) for y, r in enumerate(rows) for x, c in enumerate(r) if c != "#"]
        self.index = {c: i for i, c in enumerate(self.cells)}
        self.N = len(self.cells)

    def free(self, x, y):
        return (x, y) in self.index

    def move(self, c, d):
        x, y = self.cells[c]
        nx, ny = x + DIRS[d][0], y + DIRS[d][1]
        return self.index.get((nx, ny), c)

    def opponent(self, r, o):
        (rx, ry), (ox, oy) = self.cells[r], self.cells[o]
        out = {}

        def add(dx, dy, p):
            c = self.index.get((ox + dx, oy + dy), o)
            out[c] = out.get(c, 0.0) + p

        if ox == rx:
            add(1, 0, 0.2), add(-1, 0, 0.2)
        else:
            add(1 if ox > rx else -1, 0, 0.4)
        if oy == ry:
            add(0, 1, 0.2), add(0, -1, 0.2)
        else:
            add(0, 1 if oy > ry else -1, 0.4)
        add(0, 0, 0.2)
        return out

    def transitions(self, s, a):
        r, o = divmod(s, self.N)
        if a == 4 and r == o:
            return {self.N * self.N: 1.0}
        r2 = self.move(r, a) if a < 4 else r
        return {r2 * self.N + o2: p for o2, p in self.opponent(r, o).items()}

    def laser(self, r, o, d):
        x, y = self.cells[r]
        k = 1
        while True:
            c = (x + DIRS[d][0] * k, y + DIRS[d][1] * k)
            if c not in self.index or self.index[c] == o:
                break
            k += 1
        return k * math.hypot(*DIRS[d])

    def reading_prob(self, dist, k):
        if k >= dist:
            return 0.0
        phi = lambda z: 0.5 * (1 + erf_7_1_26(z / (math.sqrt(2) * 2.5)))  # noqa: E731
        hi = min(dist, k + 1) - dist
        return 2 * (phi(hi) - (phi(k - dist) if k > 0 else 0.0))

    def obs_prob(self, obs, s):
        r, o = divmod(s, self.N)
        same = sum(101 << (7 * d) for d in range(8))
        if r == o:
            return float(obs == same)
        return math.prod(self.reading_prob(self.laser(r, o, d), (obs >> (7 * d)) & 127)
                         for d in range(8))


@pytest.fixture(scope="module")
def model():
    return laser_tag()


def test_transitions_and_rewards_match_the_oracle(model):
    orc = Oracle(LASER_TAG_MAP)
    assert orc.N == 69 and model.num_states == 69 * 69 + 1
    rng = np.random.default_rng(0)
    for _ in range(400):
        s, a = int(rng.integers(orc.N ** 2)), int(rng.integers(5))
        nxt, p = model.transitions(s, a)
        ours = dict(zip(map(int, nxt), p))
        want = orc.transitions(s, a)
        assert set(ours) == set(want)
        assert all(abs(ours[k] - want[k]) < 1e-12 for k in want)
        r, o = divmod(s, orc.N)
        assert model.reward(s, a) == (-1.0 if a < 4 else (10.0 if r == o else -10.0))


def test_observation_probabilities_match_the_oracle(model):
    orc = Oracle(LASER_TAG_MAP)
    rng = np.random.default_rng(1)
    for _ in range(300):
        s, a = int(rng.integers(orc.N ** 2)), int(rng.integers(4))
        nxt, obs, _, term = model.step(s, a, float(rng.random()))
        assert not term
        want = orc.obs_prob(obs, nxt)
        assert want > 0 and model.obs_prob(obs, nxt, a) == pytest.approx(want, rel=1e-12)
        # A reading one past the beam's range is impossible.
        d = int(rng.integers(8))
        r, o = divmod(nxt, orc.N)
        if r != o:
            far = math.ceil(orc.laser(r, o, d))
            bad = (obs & ~(127 << (7 * d))) | (far << (7 * d))
            assert model.obs_prob(bad, nxt, a) == 0.0


def test_drawn_readings_follow_their_probabilities(model):
    orc = Oracle(LASER_TAG_MAP)
    s, a, n = 10 * orc.N + 50, 1, 6000
    rng = np.random.default_rng(2)
    counts: dict[tuple[int, int], int] = {}
    for _ in range(n):
        nxt, obs, _, _ = model.step(s, a, float(rng.random()))
        key = (nxt, obs & 127)  # beam 0 (north)
        counts[key] = counts.get(key, 0) + 1
    for nxt, p in orc.transitions(s, a).items():
        r, o = divmod(nxt, orc.N)
        if r == o:
            continue
        dist = orc.laser(r, o, 0)
        for k in range(math.ceil(dist)):
            want = p * orc.reading_prob(dist, k)
            got = counts.get((nxt, k), 0) / n
            assert abs(got - want) < 4 * math.sqrt(want * (1 - want) / n) + 1e-3


def test_a_decision_on_laser_tag(model):
    planner = solve(DespotConfig(K=100, time_budget=None, max_trials=20, random_state=0),
                    model)
    b = ParticleBelief(model, num_particles=100, seed=0)
    a = planner.plan(b)
    info = planner.action_info()
    assert 0 <= a < 5 and info.trials == 20
    assert info.root_lower <= info.root_upper + 1e-9


def test_bad_inputs_name_the_argument():
    with pytest.raises(InvalidModelError, match="map: expected a list of row strings"):
        laser_tag("....")
    with pytest.raises(InvalidModelError, match="map: expected rows of equal"):
        laser_tag(["...", ".."])
    with pytest.raises(InvalidModelError, match="map: needs at least two free cells"):
        laser_tag(["#.", "##"])
    with pytest.raises(InvalidModelError, match="discount: must lie in"):
        laser_tag(discount=0.0)
    small = laser_tag(["...", "..."], discount=0.9)
    assert small.num_states == 37 and small.discount == 0.9
