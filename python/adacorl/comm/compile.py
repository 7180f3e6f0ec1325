"""The robot's joint action and communication POMDP (thesis Sec. 6.9, Eq. 6.2-6.7).

``compile_comm(task, interim, spec)`` builds, from the task (step 1), the interim human
model learned without communication (step 2a), the developer's communication spec (cost,
compliance, responses; step 2b):

* **the communication state** ``s_RC = (latest, t_RC, s_RI)`` (Sec. 6.6.2): the latest
  message (or none), the steps since it ``t_RC`` (1 right after it, capped at ``h_RC``: a
  message ``h_RC`` or more steps after the last one, or the first, costs ``rho_a``) and the
  robot's communicated intent ``s_RI`` (none, or the inform whose announced subgoal is still
  outstanding). It rides in the task's progress factor, ``s_E' = (s_E, s_RC)``: its dynamics
  ``T_pc`` react to the robot's events like progress does (a message is an action of the
  robot whose arm holds still and which raises the event ``said_<message>``; ``s_RI`` is
  resolved by the events of the robot's subgoals: kept when the announced one happens,
  broken when another announced-able one happens first or a different intent is announced);
* **the reward** (Eq. 6.5-6.7): the task's, plus Eq. 6.1 for each message and the
  commitment reward or penalty of an inform, as rewards of ``s_E'`` transitions;
* **the human** over ``s_A = g(s, s_RC) = (s_H, context)`` with the context the message in
  effect (Sec. 6.7.1): a command while fresh (``t_RC < h_RC``), else the outstanding
  inform ``s_RI`` (its influence is temporally extended until the robot keeps or breaks it),
  else none: the interim ``pi`` and ``T_x`` where no message acts, the compliance
  tables where one does (Sec. 6.7.2);
* **the observation** of ``x_H`` (Sec. 6.8): what the human says after each step.

The result is a :class:`~adacorl.robot.RobotPomdp` over ``(s, s_RC, x_H)`` with actions
``A_R`` then ``A_RC``, computed on the fly like any robot POMDP (Eq. 6.2-6.4 are Eq.
5.1-5.6 with ``s_A = g(s, a_R, s_RC, a_RC)``), so its bounds, beliefs and planner are the
same machinery.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..amm.model import AgentMarkovModel
from ..errors import InvalidModelError
from ..robot.compile import RobotPomdp
from ..task.factor import NONE_EVENT, Factor
from ..task.model import Task
from .limits import check_comm_size
from .spec import Ask, Command, CommSpec, Inform, Override, check_grounding, message_cost

__all__ = ["CommModel", "compile_comm", "NONE"]

NONE = "none"


@dataclass(frozen=True, eq=False)
class CommModel:
    """The compiled communication model (module docs).

    ``task``: the task with ``s_E' = s_E * n_comm + s_RC``; ``pomdp``: the joint POMDP;
    ``human``: the AMM over ``s_A = s_H * n_contexts + context``; ``actions``: the robot's
    action names (task actions, then messages).
    """

    spec: CommSpec
    base: Task
    task: Task
    interim: AgentMarkovModel
    human: AgentMarkovModel
    pomdp: RobotPomdp
    g: np.ndarray
    slots: tuple[str, ...]
    contexts: tuple[str, ...]
    intents_ri: tuple[str, ...] = (NONE,)

    @property
    def h(self) -> int:
        return self.spec.cost.h

    @property
    def n_t(self) -> int:
        """Values of ``t_RC``: 1..h (at least two, so that a message's transition, to
        ``t_RC = 1``, is never also a silent one)."""
        return max(self.h, 2)

    @property
    def n_comm(self) -> int:
        """``|S_RC| = (1 + messages) * n_t * (1 + informs)``."""
        return len(self.slots) * self.n_t * len(self.intents_ri)

    @property
    def n_contexts(self) -> int:
        return len(self.contexts)

    @property
    def actions(self) -> tuple[str, ...]:
        return self.task.robot.actions

    def message_action(self, name: str) -> int:
        """The robot action that says message ``name``."""
        return self.task.n_actions[1] - len(self.spec.messages) + self.spec.names().index(name)

    def message_table(self) -> dict[int, tuple[str, str]]:
        """``{robot action: (kind, name)}`` of every message."""
        return {self.message_action(m.name): (m.kind, m.name) for m in self.spec.messages}

    def is_message(self, action: int) -> bool:
        return action >= self.base.n_actions[1]

    def comm_index(self, latest: str, t: int, intent: str = NONE) -> int:
        """The index of ``s_RC = (latest, t_RC, s_RI)`` (names; ``t`` is capped)."""
        return _rc_index(self.slots.index(latest), t, self.intents_ri.index(intent), self.n_t,
                         len(self.intents_ri))

    def comm_state(self, env_state: int) -> tuple[str, int, str]:
        """``(latest message or 'none', steps since it, communicated intent or 'none')`` of
        an extended progress state."""
        rc = env_state % self.n_comm
        nri = len(self.intents_ri)
        st, ri = divmod(rc, nri)
        slot, t = divmod(st, self.n_t)
        return self.slots[slot], t + 1, self.intents_ri[ri]

    def base_observed(self, observed: int) -> int:
        """The task state without the communication state."""
        h, r, e = self.task.split(observed)
        return self.base.core.join(h, r, e // self.n_comm)


def _rc_index(slot: int, t: int, ri: int, n_t: int, n_ri: int) -> int:
    return (slot * n_t + min(max(t, 1), n_t) - 1) * n_ri + ri


def _effects(spec: CommSpec, interim: AgentMarkovModel, base: Task, intents, human_groups):
    """The human's ``(T_x, pi)`` per context (0: no message in effect)."""
    K, S, A = interim.n_latent, interim.n_states, interim.n_actions
    T0 = np.array(interim.T_x_full(), dtype=np.float64)
    contexts = [NONE]
    T_list, pi_list = [T0], [np.array(interim.pi)]
    index = {n: i for i, n in enumerate(intents)}
    overrides = {o.message: o for o in spec.overrides}
    for m in spec.messages:
        if isinstance(m, Ask):
            continue
        T = T0.copy()
        stay = np.stack([T0[x, :, :, x] for x in range(K)])  # (K, S, A)
        if isinstance(m, Command):
            tgt = index[m.target]
            when = np.zeros(S, dtype=bool)
            for w in m.when_human_in:
                cells = human_groups[w] if w in human_groups else [
                    base.human.state(f"{m.name}.when_human_in", w)]
                when[cells] = True
            p = m.compliance
            for x in range(K):
                if x == tgt:
                    continue
                rows = T[x][when]                         # (n, A, K)
                leave = 1.0 - stay[x][when]               # (n, A)
                moved = rows * (1.0 - p)
                moved[..., x] = rows[..., x]
                moved[..., tgt] += p * leave
                T[x][when] = moved
        elif isinstance(m, Inform):
            avoid = np.zeros(K, dtype=bool)
            avoid[[index[a] for a in m.avoid]] = True
            p = m.compliance
            for x in range(K):
                rows = T[x]                               # (S, A, K)
                bad = avoid.copy()
                bad[x] = False
                keep = ~avoid
                keep[x] = False
                lost = p * rows[..., bad].sum(axis=-1)     # (S, A)
                mass = rows[..., keep].sum(axis=-1)
                ok = mass > 0
                new = rows.copy()
                new[..., bad] *= np.where(ok, 1.0 - p, 1.0)[..., None]
                scale = np.where(ok, (mass + lost) / np.where(ok, mass, 1.0), 1.0)
                new[..., keep] *= scale[..., None]
                T[x] = new
        pi = np.array(interim.pi)
        if m.name in overrides:
            o: Override = overrides[m.name]
            if o.T_x is not None:
                T = np.asarray(o.T_x, dtype=np.float64)
                if T.shape != (K, S, A, K):
                    raise InvalidModelError(f"overrides.{m.name}.T_x: expected shape "
                                            f"{(K, S, A, K)}, got {T.shape}")
            if o.pi is not None:
                pi = np.asarray(o.pi, dtype=np.float64)
                if pi.shape != (K, S, A):
                    raise InvalidModelError(f"overrides.{m.name}.pi: expected shape "
                                            f"{(K, S, A)}, got {pi.shape}")
        contexts.append(f"{m.kind}:{m.name}")
        T_list.append(T)
        pi_list.append(pi)
    return contexts, T_list, pi_list


def compile_comm(task: Task, interim: AgentMarkovModel, spec: CommSpec, *,
                 intents: tuple[str, ...] | None = None) -> CommModel:
    """Compile the joint POMDP (module docs). ``intents`` names the human's latent states
    (landmarks for grounding; default: the task's human landmarks in AMM order)."""
    if not isinstance(task, Task):
        raise InvalidModelError(f"task: expected an adacorl.task.Task, got {type(task).__name__}")
    if not isinstance(interim, AgentMarkovModel):
        raise InvalidModelError(f"interim: expected an AgentMarkovModel, got "
                                f"{type(interim).__name__}")
    if not isinstance(spec, CommSpec):
        raise InvalidModelError(f"spec: expected a CommSpec, got {type(spec).__name__}")
    SH, SR, SE = task.sizes
    AH, AR = task.n_actions
    K = interim.n_latent
    if (interim.n_states, interim.n_actions) != (SH, AH):
        raise InvalidModelError(f"interim: the AMM has S={interim.n_states}, A="
                                f"{interim.n_actions}; the task's human factor {SH}, {AH}")
    if intents is None:
        intents = tuple(g for g in task.human.groups if len(task.human.groups[g]) == 1
                        and not g.startswith(("row", "col")))
    if len(intents) != K:
        raise InvalidModelError(f"intents: {K} latent states need {K} names, got {list(intents)}")
    human_groups = {g: list(v) for g, v in task.human.groups.items()}
    check_grounding(spec, intents, human_groups, task.human.states, task.robot.events)
    if task.robot_wait is None:
        raise InvalidModelError("task: a robot that talks holds its arm with its no-op "
                                "(robot_wait) while it speaks; the task has none")
    cost = spec.cost
    h = cost.h
    msgs = spec.messages
    M = len(msgs)
    slots = (NONE,) + tuple(m.name for m in msgs)
    informs = [i for i, m in enumerate(msgs) if isinstance(m, Inform)]
    intents_ri = (NONE,) + tuple(msgs[i].name for i in informs)
    ri_of_msg = {i: 1 + j for j, i in enumerate(informs)}
    n_t, n_ri = max(h, 2), len(intents_ri)
    check_comm_size(SH, SR, SE, len(task.human.events) * (len(task.robot.events) + M),
                    (len(slots), n_t, n_ri))
    NC = len(slots) * n_t * n_ri

    def rc(slot: int, t: int, ri: int) -> int:
        return _rc_index(slot, t, ri, n_t, n_ri)

    # --- robot: messages hold the arm (the wait rows) and raise said_<message> ---------
    rb = task.robot
    ER = len(rb.events)
    events = rb.events + tuple(f"said_{m.name}" for m in msgs)
    C, _, _, W = rb.prob.shape
    nxt = np.concatenate([rb.next] + [rb.next[:, :, task.robot_wait:task.robot_wait + 1]] * M,
                         axis=2)
    prob = np.concatenate([rb.prob] + [rb.prob[:, :, task.robot_wait:task.robot_wait + 1]] * M,
                          axis=2)
    ev = np.concatenate([rb.event] + [np.full((C, SR, 1, W), ER + i, dtype=np.uint32)
                                      for i in range(M)], axis=2)
    robot = Factor("robot", rb.states, rb.actions + tuple(m.name for m in msgs), nxt, prob, ev,
                   events, dict(rb.groups))
    # --- progress: (s_E, s_RC) and the communication rewards --------------------------
    env = task.environment
    EH = len(task.human.events)
    ER2 = ER + M
    # The robot events that resolve a commitment: inform i's own event keeps it; another
    # inform's event (another announced-able subgoal done first) breaks it.
    resolves = {rb.event_index[msgs[i].event]: ri_of_msg[i] for i in informs}
    n_rows = SE * NC
    shape_cols = EH * ER2
    rows_next: list[list[tuple[int, float]]] = []
    extra: dict[tuple[int, int], float] = {}   # (s_E' -> s_E'') communication reward

    def add(src: int, tgt: int, r: float) -> None:
        old = extra.setdefault((src, tgt), r)
        if old != r:  # one transition, two meanings: the progress reward cannot hold both
            raise InvalidModelError(f"spec: the communication rewards of one progress "
                                    f"transition disagree ({old} vs {r}); use a task whose "
                                    f"subgoal events change its progress")

    for e in range(SE):
        for r_c in range(NC):
            st, ri = divmod(r_c, n_ri)
            slot, t0 = divmod(st, n_t)
            t = t0 + 1
            src = e * NC + r_c
            for eh in range(EH):
                for er in range(ER2):
                    base_er = 0 if er >= ER else er
                    col = eh * ER + base_er
                    outs = [(int(env.next[0, e, col, j]), float(env.prob[0, e, col, j]))
                            for j in range(env.prob.shape[3]) if env.prob[0, e, col, j] > 0]
                    row = []
                    for e2, p in outs:
                        r, ri2 = 0.0, ri
                        if er >= ER:                      # message i = er - ER is said now
                            i = er - ER
                            r += message_cost(cost, msgs[i].kind, t)  # Eq. 6.1 at t_RC = t
                            if i in ri_of_msg:
                                ri2 = ri_of_msg[i]
                                if ri not in (0, ri2):        # announcing another breaks it
                                    r += cost.commitment_penalty
                            rc2 = rc(1 + i, 1, ri2)
                        else:
                            # A subgoal resolves the commitment when it changes the progress
                            # (a pour from an empty pitcher keeps nothing).
                            if ri and er in resolves and e2 != e:
                                r += (cost.commitment_reward if resolves[er] == ri
                                      else cost.commitment_penalty)
                                ri2 = 0
                            rc2 = rc(slot, t + 1, ri2)
                        row.append((e2 * NC + rc2, p))
                        add(src, e2 * NC + rc2, r)
                    rows_next.append(row)
    width = max(len(r) for r in rows_next)
    shape = (1, n_rows, shape_cols, width)
    e_next = np.zeros(shape, dtype=np.uint32)
    e_prob = np.zeros(shape)
    for i, row in enumerate(rows_next):
        s_, a_ = divmod(i, shape_cols)
        for j, (n2, p) in enumerate(row):
            e_next[0, s_, a_, j] = n2
            e_prob[0, s_, a_, j] = p
    names = tuple(f"{env.states[e]}|{slots[s]}@{t + 1}/{intents_ri[ri]}" for e in range(SE)
                  for s in range(len(slots)) for t in range(n_t) for ri in range(n_ri))
    pair_names = tuple(f"({a}, {b})" for a in task.human.events for b in events)
    env2 = Factor("environment", names, pair_names, e_next, e_prob,
                  np.zeros(shape, dtype=np.uint32), (NONE_EVENT,))
    terminal = np.repeat(task.terminal, NC)
    # --- rewards (Eq. 6.5-6.7: the task's plus R_c as rewards of s_E' transitions) -----
    rw = task.rewards
    r_env = np.repeat(rw["env"], NC)
    r_robot = np.concatenate([rw["robot"], np.zeros((SR, M))], axis=1)
    prog = np.kron(rw["progress"], np.ones((NC, NC)))
    if extra:
        idx = np.array(list(extra.keys()), dtype=np.int64)
        prog[idx[:, 0], idx[:, 1]] += np.fromiter(extra.values(), dtype=np.float64)
    rewards = dict(env=r_env, proximity=rw["proximity"], human=rw["human"], robot=r_robot,
                   progress=prog)
    b_e = np.zeros(SE * NC)
    b_e[np.flatnonzero(task.initial[2]) * NC + rc(0, h, 0)] = task.initial[2][task.initial[2] > 0]
    ext = Task(f"{task.name}+comm", task.human, robot, env2, task.robot_context, terminal,
               rewards, task.safety, (task.initial[0], task.initial[1], b_e), task.discount,
               task.horizon, task.robot_wait)
    # --- the human: s_A = (s_H, context) ---------------------------------------------
    contexts, T_list, pi_list = _effects(spec, interim, task, intents, human_groups)
    Cn = len(contexts)
    T_aug = np.stack(T_list, axis=2).reshape(K, SH * Cn, AH, K)
    pi_aug = np.stack(pi_list, axis=2).reshape(K, SH * Cn, AH)
    T_s = np.zeros((SH * Cn, AH, SH * Cn))
    TH = task.human_T_s()
    for c in range(Cn):
        T_s[c::Cn, :, c::Cn] = TH
    human = AgentMarkovModel(interim.b_x, T_aug, T_s, pi_aug)

    def ctx(i: int) -> int:
        m = msgs[i]
        key = f"{m.kind}:{m.name}"
        return contexts.index(key) if key in contexts else 0

    g = np.zeros((SE * NC, SH, 1), dtype=np.uint32)
    for r_c in range(NC):
        st, ri = divmod(r_c, n_ri)
        slot, t0 = divmod(st, n_t)
        c = 0
        if slot >= 1 and isinstance(msgs[slot - 1], Command) and t0 + 1 < h:
            c = ctx(slot - 1)              # a command is followed while it is fresh
        elif ri:
            c = ctx(informs[ri - 1])       # the outstanding announcement
        g[r_c::NC, :, 0] = np.arange(SH) * Cn + c
    asks = [False] * AR + [isinstance(m, Ask) for m in msgs]
    r = spec.responses
    pomdp = RobotPomdp(ext, human, g, responses=(asks, r.p_r, r.p_t, r.p_a))
    return CommModel(spec, task, ext, interim, human, pomdp, g, slots, tuple(contexts),
                     intents_ri)
