"""robot.compile (thesis Sec. 5.4, Eq. 5.1-5.7) against brute force on a tiny task.

The oracle never reads the compiled task: the tiny task's dynamics are written out below
from its specification (human slip, robot rows, the `when_human_in` halt, the safety stop,
events applied human first, rewards), and the dense POMDP is built by enumerating a_H, the
factors' outcomes and x' per Eq. 5.3-5.7.
"""

import itertools

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel
from adacorl.errors import InvalidModelError
from adacorl.planning import ExactBelief
from adacorl.robot import RobotPomdp, compile
from adacorl.task import TaskBuilder

# ---------------------------------------------------------------------------- the tiny task
CELLS = ("c0", "c1", "c2")
H_ACTS = ("left", "right", "stay")
R_STATES = ("home", "cup", "pouring")
R_ACTS = ("wait", "move", "pour")
ENV = ("empty", "half", "full")
SLIP = 0.2
P_START = 0.7     # a pour at the cup starts with this probability
P_DONE = 0.6      # a pour in progress finishes with this probability
P_HELP = 0.5      # the human's help (staying at c1) fills half the jug with this probability
P_SPILL = 0.8     # with spill=True, staying at c0 empties a half jug with this probability
GAMMA = 0.9
K = 2
SH, SR, SE = len(CELLS), len(R_STATES), len(ENV)
AH, AR = len(H_ACTS), len(R_ACTS)
NEAR = {(1, 1)}                       # human at c1 while the robot is at the cup
HALT_POUR_WHEN = {2}                  # the pour halts while the human is at c2


def tiny_builder(*, initial_human="uniform", halt=True, spill=False) -> TaskBuilder:
    """``spill``: staying at c0 spills a half jug (progress then has a cycle, one level)."""
    b = TaskBuilder("tiny", discount=GAMMA, horizon=30)
    b.human(list(CELLS), list(H_ACTS), events=["help"] + (["spill"] if spill else []),
            initial=initial_human)
    for i, c in enumerate(CELLS):
        for a, d in (("left", -1), ("right", 1)):
            j = min(max(i + d, 0), SH - 1)
            b.human_transition(c, a, c if j == i else {CELLS[j]: 1 - SLIP, c: SLIP})
        event = {"c1": "help", "c0": "spill" if spill else None}.get(c)
        b.human_transition(c, "stay", c, **({"event": event} if event else {}))
    b.robot(list(R_STATES), list(R_ACTS), wait="wait", events=["poured"], initial="home")
    for s in R_STATES:
        b.robot_transition(s, "wait", s)
    b.robot_transition("home", "move", "cup")
    b.robot_transition(["cup", "pouring"], "move", "home")
    b.robot_transition("home", "pour", "home")
    b.robot_transition("cup", "pour", {"pouring": P_START, "cup": 1 - P_START})
    b.robot_transition("pouring", "pour", [{"to": "cup", "p": P_DONE, "event": "poured"},
                                           {"to": "pouring", "p": 1 - P_DONE}])
    b.robot_transition("pouring", "pour", "pouring", when_human_in=["c2"])
    b.environment(list(ENV), terminal=["full"], initial="empty")
    b.environment_transition("empty", "poured", "half")
    b.environment_transition("half", "poured", "full")
    b.environment_transition("empty", "help", {"empty": 1 - P_HELP, "half": P_HELP})
    if spill:
        b.environment_transition("half", "spill", {"empty": P_SPILL, "half": 1 - P_SPILL})
    b.safety([(["c1"], ["cup"])], halt=halt)
    b.reward(step=-1.0, near=-5.0, human_action={"stay": 0.25}, robot_action={"move": -0.5},
             proximity=[{"human_in": ["c0"], "robot_in": ["pouring"], "reward": 0.5}],
             progress=[{"from": "*", "to": "full", "reward": 10.0},
                       {"from": "empty", "to": "half", "reward": 3.0}])
    return b


def tiny_task(**kw):
    return tiny_builder(**kw).build()


# The specification written out by hand: (next, probability, event) lists.
def human_rows(h, ah, spill=False):
    if H_ACTS[ah] == "stay":
        return [(h, 1.0, "help" if h == 1 else ("spill" if spill and h == 0 else None))]
    j = min(max(h + (-1 if H_ACTS[ah] == "left" else 1), 0), SH - 1)
    return [(h, 1.0, None)] if j == h else [(j, 1 - SLIP, None), (h, SLIP, None)]


def robot_rows(h, r, ar, halt=True):
    if halt and (h, r) in NEAR:  # the safety stop in the model: every action holds
        return [(r, 1.0, None)]
    name, act = R_STATES[r], R_ACTS[ar]
    if act == "wait":
        return [(r, 1.0, None)]
    if act == "move":
        return [(1, 1.0, None)] if name == "home" else [(0, 1.0, None)]
    if name == "home":
        return [(0, 1.0, None)]
    if name == "cup":
        return [(2, P_START, None), (1, 1 - P_START, None)]
    if h in HALT_POUR_WHEN:
        return [(2, 1.0, None)]
    return [(1, P_DONE, "poured"), (2, 1 - P_DONE, None)]


def env_rows(e, eh, er):
    """Human's event first, then the robot's."""
    dist = {e: 1.0}
    for ev in (eh, er):
        out = {}
        for s, p in dist.items():
            if ev == "help" and s == 0:
                succ = {0: 1 - P_HELP, 1: P_HELP}
            elif ev == "spill" and s == 1:
                succ = {0: P_SPILL, 1: 1 - P_SPILL}
            elif ev == "poured" and s in (0, 1):
                succ = {s + 1: 1.0}
            else:
                succ = {s: 1.0}
            for s2, q in succ.items():
                out[s2] = out.get(s2, 0.0) + p * q
        dist = out
    return list(dist.items())


def terminal(e):
    return ENV[e] == "full"


def task_reward(h, r, e, ah, ar, e2):
    if terminal(e):
        return 0.0
    rew = -1.0 + (-5.0 if (h, r) in NEAR else 0.0) + (0.5 if (h, r) == (0, 2) else 0.0)
    rew += 0.25 if H_ACTS[ah] == "stay" else 0.0
    rew += -0.5 if R_ACTS[ar] == "move" else 0.0
    rew += 10.0 if ENV[e2] == "full" and e2 != e else 0.0
    rew += 3.0 if (e, e2) == (0, 1) else 0.0
    return rew


def human_T_dense():
    T = np.zeros((SH, AH, SH))
    for h in range(SH):
        for a in range(AH):
            for h2, p, _ in human_rows(h, a):
                T[h, a, h2] += p
    return T


def task_index(h, r, e):
    return h + SH * (r + SR * e)


def tiny_amm(seed=7, *, n_states=SH, n_actions=AH, k=K, T_s=None):
    rng = np.random.default_rng(seed)
    pi = rng.dirichlet(np.ones(n_actions), size=(k, n_states))
    T_x = rng.dirichlet(np.ones(k), size=(k, n_states, n_actions))
    b_x = rng.dirichlet(np.ones(k))
    if T_s is None:
        T_s = human_T_dense() if n_states == SH and n_actions == AH else \
            np.full((n_states, n_actions, n_states), 1.0 / n_states)
    return AgentMarkovModel(b_x, T_x, T_s, pi)


def dense_pomdp(amm, g=None, halt=True, spill=False):
    """``T[s, a, s2]``, ``R[s, a]`` of the robot POMDP by enumeration (Eq. 5.3-5.7), states
    ``task_index * K + x``; ``g[e, h, a_R]`` (full shape) maps to the AMM's states; ``halt``:
    the task's model holds the robot within the safety radius."""
    k = amm.n_latent
    pi, Tx = amm.pi, amm.T_x_full()
    S = SH * SR * SE * k
    T = np.zeros((S, AR, S))
    R = np.zeros((S, AR))
    for h, r, e, x in itertools.product(range(SH), range(SR), range(SE), range(k)):
        s = task_index(h, r, e) * k + x
        for ar in range(AR):
            if terminal(e):
                T[s, ar, s] = 1.0
                continue
            sa = h if g is None else int(g[e, h, ar])
            for ah in range(AH):
                pa = pi[x, sa, ah]
                for h2, ph, eh in human_rows(h, ah, spill):
                    for r2, pr, er in robot_rows(h, r, ar, halt):
                        for e2, pe in env_rows(e, eh, er):
                            w = pa * ph * pr * pe
                            R[s, ar] += w * task_reward(h, r, e, ah, ar, e2)
                            for x2 in range(k):
                                T[s, ar, task_index(h2, r2, e2) * k + x2] += w * Tx[x, sa, ah, x2]
    return T, R


def model_rows(model):
    S = model.num_states
    T = np.zeros((S, model.num_actions, S))
    R = np.zeros((S, model.num_actions))
    for s in range(S):
        for a in range(model.num_actions):
            nxt, p = model.transitions(s, a)
            assert np.all(np.diff(nxt.astype(np.int64)) > 0), "successors merged and sorted"
            T[s, a, nxt] = p
            R[s, a] = model.reward(s, a)
    return T, R


@pytest.fixture(scope="module")
def task():
    return tiny_task()


@pytest.fixture(scope="module")
def amm():
    return tiny_amm()


@pytest.fixture(scope="module")
def model(task, amm):
    return compile(task, amm)


@pytest.fixture(scope="module")
def dense(amm):
    return dense_pomdp(amm)


# ---------------------------------------------------------------------------- the model
def test_the_task_compiles_to_the_handwritten_specification(task):
    assert task.sizes == (SH, SR, SE) and task.n_actions == (AH, AR)
    np.testing.assert_allclose(task.human_T_s(), human_T_dense(), atol=1e-12)
    assert task.robot_wait == R_ACTS.index("wait")
    want = np.zeros((SH, SR), dtype=bool)
    for h, r in NEAR:
        want[h, r] = True
    np.testing.assert_array_equal(task.safety, want)


def test_sizes_and_indexing(model, task, amm):
    assert isinstance(model, RobotPomdp)
    assert model.sizes == (SH, SR, SE, K)
    assert model.num_states == SH * SR * SE * K and model.num_actions == AR
    assert model.num_latent == K and model.num_hidden == K
    assert model.discount == pytest.approx(GAMMA)
    assert model.task is task and model.human is amm and model.g is None
    assert model.state("c2", "pouring", "half", 1) == task_index(2, 2, 1) * K + 1
    assert model.state(1, 0, 0, 0) == task_index(1, 0, 0) * K
    with pytest.raises(InvalidModelError, match="x: 2"):
        model.state(0, 0, 0, 2)


def test_transitions_equal_brute_force_for_every_state_and_action(model, dense):
    T, R = dense
    Tm, Rm = model_rows(model)
    assert np.count_nonzero(T) > 3 * T.shape[0] * AR  # not a trivial model
    np.testing.assert_allclose(Tm.sum(axis=2), 1.0, atol=1e-12)
    np.testing.assert_allclose(T.sum(axis=2), 1.0, atol=1e-12)
    assert np.all(Tm >= 0)
    np.testing.assert_allclose(Tm, T, atol=1e-12)
    np.testing.assert_allclose(Rm, R, atol=1e-12)


def test_without_halt_the_model_lets_the_robot_move_within_the_radius(amm):
    """``safety(halt=False)``: only the world stops the robot; the model does not."""
    model = compile(tiny_task(halt=False), amm)
    T, R = dense_pomdp(amm, halt=False)
    Tm, Rm = model_rows(model)
    np.testing.assert_allclose(Tm, T, atol=1e-12)
    np.testing.assert_allclose(Rm, R, atol=1e-12)
    assert np.abs(T - dense_pomdp(amm)[0]).max() > 0.5


def test_progress_with_a_cycle(amm):
    """The human's spill sends progress back: the same brute force holds."""
    task = tiny_task(spill=True)
    assert sorted(map(sorted, task.core.progress_levels())) == [[0, 1], [2]]
    model = compile(task, amm)
    T, R = dense_pomdp(amm, spill=True)
    Tm, Rm = model_rows(model)
    np.testing.assert_allclose(Tm, T, atol=1e-12)
    np.testing.assert_allclose(Rm, R, atol=1e-12)


def test_eq_5_2_factorisation_only_after_summing_the_human_action(model, dense, amm):
    """T_c couples s' and x' through a_H: the product of the marginals (Eq. 5.2 read
    literally) is a different model, and the compiled one is the joint sum."""
    T, _ = dense
    s = task_index(1, 0, 0) * K + 0
    row = T[s, R_ACTS.index("move")].reshape(-1, K)  # (task state', x')
    product = np.outer(row.sum(axis=1), row.sum(axis=0))
    assert np.abs(row - product).max() > 1e-3  # the tiny AMM's T_x depends on a_H
    nxt, p = model.transitions(s, R_ACTS.index("move"))
    got = np.zeros(row.size)
    got[nxt] = p
    np.testing.assert_allclose(got.reshape(-1, K), row, atol=1e-12)


def test_terminal_progress_is_absorbing_with_zero_reward(model):
    for h, r, x in itertools.product(range(SH), range(SR), range(K)):
        s = task_index(h, r, 2) * K + x
        assert model.is_terminal(s)
        for a in range(AR):
            nxt, p = model.transitions(s, a)
            assert list(nxt) == [s] and list(p) == [1.0]
            assert model.reward(s, a) == 0.0
    assert not model.is_terminal(task_index(0, 0, 1) * K)


def test_safety_stop_and_halted_pour_in_the_model(model):
    # Within the radius every action holds the robot; the pour halts while the human is at c2.
    for a in range(AR):
        nxt, p = model.transitions(task_index(1, 1, 0) * K, a)
        assert {(int(s) // K) // SH % SR for s in nxt} == {1}
    nxt, p = model.transitions(task_index(2, 2, 0) * K + 1, R_ACTS.index("pour"))
    # The robot stays pouring, no "poured": progress does not move.
    tasks = {int(s) // K for s in nxt}
    assert {(t // SH) % SR for t in tasks} == {2}
    assert {t // (SH * SR) for t in tasks} == {0}


def test_step_samples_the_same_distribution(model, dense):
    """The determinised step (what R-DESPOT simulates) has the explicit transitions' law:
    over a midpoint grid of u, frequencies and mean rewards match T and R."""
    T, R = dense
    n = 3000
    us = (np.arange(n) + 0.5) / n
    rng = np.random.default_rng(1)
    for s in rng.choice(model.num_states, size=12, replace=False):
        for a in range(AR):
            counts = np.zeros(model.num_states)
            rew = 0.0
            for u in us:
                nxt, obs, r, term = model.step(int(s), a, float(u))
                assert obs == nxt // K
                assert term == model.is_terminal(nxt)
                counts[nxt] += 1
                rew += r
            np.testing.assert_allclose(counts / n, T[s, a], atol=0.01)
            assert rew / n == pytest.approx(R[s, a], abs=0.1)


def test_observation_pins_the_task_state(model):
    s = task_index(2, 1, 1) * K + 1
    assert model.obs_prob(task_index(2, 1, 1), s, 0) == 1.0
    assert model.obs_prob(task_index(2, 1, 0), s, 0) == 0.0
    assert model.obs_prob(task_index(2, 1, 1), s - 1, 0) == 1.0  # x is hidden


def test_initial_particles_follow_the_task_and_b_x(model, amm, task):
    parts = model.initial_particles(4000, 3).astype(np.int64)
    tasks, xs = parts // K, parts % K
    assert np.all(np.unique(tasks) == np.unique(tasks)[0])  # one observed task state
    h, r, e = task.split(int(tasks[0]))
    assert (r, e) == (0, 0)
    np.testing.assert_allclose(np.bincount(xs, minlength=K) / 4000, amm.b_x, atol=0.03)


# ---------------------------------------------------------------------------- g
def g_table():
    """s_A in {0: away, 1: beside the robot}: depends on progress, cell and robot action."""
    g = np.zeros((SE, SH, AR), dtype=np.int64)
    g[:, 1, :] = 1
    g[:, 2, R_ACTS.index("pour")] = 1     # a pour draws the human at c2 in
    g[1, 0, :] = 1                       # half full: the human at c0 comes over
    return g


def test_g_maps_task_states_to_the_amms_observed_states():
    amm2 = tiny_amm(11, n_states=2)
    g = g_table()
    model = compile(tiny_task(), amm2, g=g)
    assert model.g.shape == g.shape and model.g.dtype == np.uint32
    for e, h, a in itertools.product(range(SE), range(SH), range(AR)):
        assert model.observed_human(h, e, a) == g[e, h, a]
    T, R = dense_pomdp(amm2, g)
    Tm, Rm = model_rows(model)
    np.testing.assert_allclose(Tm, T, atol=1e-12)
    np.testing.assert_allclose(Rm, R, atol=1e-12)


def test_g_with_broadcast_axes():
    amm2 = tiny_amm(12, n_states=2)
    g1 = np.array([0, 1, 1], dtype=np.int32).reshape(1, SH, 1)  # s_A = (h != c0)
    model = compile(tiny_task(), amm2, g=g1)
    T, R = dense_pomdp(amm2, np.broadcast_to(g1, (SE, SH, AR)))
    Tm, Rm = model_rows(model)
    np.testing.assert_allclose(Tm, T, atol=1e-12)
    np.testing.assert_allclose(Rm, R, atol=1e-12)


# ---------------------------------------------------------------------------- the belief
def posterior_by_paths(T, b_x, obs, actions):
    """p(x_t | o_0..o_t, a_0..a_{t-1}) by summing over all latent paths x_0..x_t."""
    k = len(b_x)
    post = np.zeros(k)
    for path in itertools.product(range(k), repeat=len(obs)):
        w = b_x[path[0]]
        for i, a in enumerate(actions):
            w *= T[obs[i] * k + path[i], a, obs[i + 1] * k + path[i + 1]]
        post[path[-1]] += w
    assert post.sum() > 0
    return post / post.sum()


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_exact_belief_is_bayes_by_enumeration(model, dense, amm, seed):
    T, _ = dense
    belief = ExactBelief(model, seed=seed)
    np.testing.assert_allclose(belief.probs, amm.b_x, atol=1e-12)
    rng = np.random.default_rng(100 + seed)
    o = int(belief.observed)
    x = int(rng.choice(K, p=amm.b_x))
    obs, acts = [o], []
    for _ in range(7):
        a = int(rng.integers(AR))
        nxt, ob, _, term = model.step(o * K + x, a, float(rng.random()))
        assert ob == nxt // K
        assert belief.update(a, int(ob)) == "none"
        obs.append(int(ob))
        acts.append(a)
        o, x = int(ob), int(nxt % K)
        assert belief.observed == o
        np.testing.assert_allclose(belief.probs, posterior_by_paths(T, amm.b_x, obs, acts),
                                   atol=1e-10)
        if term:
            break


def test_exact_belief_rejects_an_impossible_observation(model):
    belief = ExactBelief(model, observed=task_index(0, 0, 0), probs=[0.5, 0.5])
    with pytest.raises(ValueError, match="obs"):  # the robot cannot jump to the cup and fill
        belief.update(R_ACTS.index("wait"), task_index(0, 1, 2))


# ---------------------------------------------------------------------------- errors
def test_error_amm_with_wrong_action_count(task):
    bad = tiny_amm(n_actions=AH + 1)
    with pytest.raises(InvalidModelError, match=r"human: the AMM has 4 actions.*3"):
        compile(task, bad)


def test_error_wrong_observable_state_count_without_g(task):
    bad = tiny_amm(n_states=SH + 1)
    with pytest.raises(InvalidModelError, match=r"human: .*4 observable states.*give g"):
        compile(task, bad)


def test_error_T_s_differs_from_the_task(task, amm):
    T_s = human_T_dense()
    T_s[1, 0] = [0.5, 0.5, 0.0]  # the task's slip is 0.2
    bad = AgentMarkovModel(amm.b_x, amm.T_x, T_s, amm.pi)
    with pytest.raises(InvalidModelError, match=r"human\.T_s: .*\(s=1, a=0, s'=\d\)"):
        compile(task, bad)


@pytest.mark.parametrize("shape", [(SE, SH), (SE, SH + 1, AR), (2, SH, AR), (SE, SH, 2),
                                   (1, SH, 1, 1)])
def test_error_g_with_bad_shape(task, shape):
    amm2 = tiny_amm(n_states=2)
    with pytest.raises(InvalidModelError, match=r"^g: expected shape"):
        compile(task, amm2, g=np.zeros(shape, dtype=np.int64))


def test_error_g_not_integer(task):
    amm2 = tiny_amm(n_states=2)
    with pytest.raises(InvalidModelError, match=r"^g: .*integer"):
        compile(task, amm2, g=np.zeros((1, SH, 1)))


@pytest.mark.parametrize("value", [2, -1])
def test_error_g_out_of_range(task, value):
    amm2 = tiny_amm(n_states=2)
    g = g_table()
    g[1, 2, 0] = value
    with pytest.raises(InvalidModelError, match=rf"^g: entry \(1, 2, 0\) is {value}"):
        compile(task, amm2, g=g)


def test_error_task_is_not_a_task(amm, task):
    with pytest.raises(InvalidModelError, match=r"^task: expected an adacorl.task.Task, got "
                                                r"FactoredTask"):
        compile(task.core, amm)
    with pytest.raises(InvalidModelError, match=r"^task: .*got dict"):
        compile({"human": {}}, amm)


def test_error_human_is_not_an_amm(task, amm):
    with pytest.raises(InvalidModelError, match=r"^human: expected an AgentMarkovModel, got "
                                                r"tuple"):
        compile(task, (amm.b_x, amm.T_x, amm.pi))


def test_errors_are_value_errors(task):
    with pytest.raises(ValueError):
        compile(task, tiny_amm(n_actions=2))
