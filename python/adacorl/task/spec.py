"""From a task specification (a plain dict, as a task file holds it) to a :class:`Task`.

The specification has one section per part of the factored MMDP (thesis Sec. 5.2.2 maps a
developer's knowledge onto them)::

    name: shared_workspace
    discount: 0.95
    horizon: 600                      # optional
    human:        {grid: {...}} or {states, actions, transitions}; events, groups, initial
    robot:        {joint_grid: {...}} or {states, actions, transitions}; wait, initial
    environment:  {flags: {...}} or {states, transitions, terminal}; initial
    safety:       {near: [{human_in, robot_in}], halt: true}
    reward:       {step, near, proximity, human_action, robot_action, progress, flag_set,
                   counter_gain}

Explicit factors list their rows: ``{state, action, next, event}`` where ``state`` and
``action`` may be a name, an index, a list or ``"*"``, and ``next`` is a state, a map
``{state: probability}`` or a list ``[{to, p, event}]`` (``"="`` there names the row's own
state); unlisted pairs are an error unless
``default: stay``. Robot rows with ``when_human_in`` apply only while the human is in those
states. Environment rows react to events: ``{state, on: event, next}``, unlisted events
leave progress unchanged; when both agents raise events in one step the human's applies
first. Every error names the section, the state and the action at fault.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InvalidModelError, InvalidTaskError
from .factor import NONE_EVENT, Factor, RowTable, resolve_one, resolve_states
from ._shape import list_of, table_of
from .limits import check_factor_size, check_task_size
from .model import Task
from .templates import FlagEnvironment, JointGrid, flags, grid, joint_grid
from .writer import plain

__all__ = ["compile_spec", "plain"]

HERE = "="  # in ``next``: the row's own state

TOP_KEYS = ("name", "discount", "horizon", "human", "robot", "environment", "safety", "reward")


def _keys(where: str, d: Any, allowed: Sequence[str], required: Sequence[str] = ()) -> dict:
    if not isinstance(d, Mapping):
        raise InvalidTaskError(f"{where}: expected a table of keys, got {d!r}")
    unknown = [k for k in d if k not in allowed]
    if unknown:
        raise InvalidTaskError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(allowed)})")
    for k in required:
        if k not in d:
            raise InvalidTaskError(f"{where}: missing key {k!r}")
    return dict(d)


def _float(where: str, v: Any) -> float:
    if isinstance(v, bool):
        raise InvalidTaskError(f"{where}: expected a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InvalidTaskError(f"{where}: expected a number, got {v!r}") from None
    if not math.isfinite(x):
        raise InvalidTaskError(f"{where}: must be finite, got {v!r}")
    return x


def _refs(where: str, ref: Any, names: Sequence[str], index: Mapping[str, int],
          groups: Mapping[str, np.ndarray] | None = None) -> list[int]:
    """``"*"``, a name, an index, a group or a list of them, as indices."""
    if isinstance(ref, str) and ref == "*":
        return list(range(len(names)))
    if isinstance(ref, str) and groups and ref in groups:
        return [int(s) for s in groups[ref]]
    if isinstance(ref, (list, tuple)):
        out: list[int] = []
        for i, r in enumerate(ref):
            out += _refs(f"{where}[{i}]", r, names, index, groups)
        return out
    return [resolve_one(where, ref, names, index)]


def _mentions_here(nxt: Any) -> bool:
    """Whether ``next`` uses ``"="`` (the row's own state)."""
    if isinstance(nxt, Mapping):
        return HERE in nxt
    if isinstance(nxt, list):
        return any(isinstance(o, Mapping) and o.get("to") == HERE for o in nxt)
    return nxt == HERE


def _outcomes(where: str, nxt: Any, names: Sequence[str], index: Mapping[str, int],
              event: int, event_of, here: int | None = None,
              at: str = "") -> list[tuple[int, float, int]]:
    """``next`` of a row as ``[(state, p, event)]``; ``"="`` is ``here`` (the row's state)
    and ``at`` says which row the errors are about."""

    def ref(w: str, k: Any) -> int:
        if here is not None and k == HERE:
            return here
        return resolve_one(w, k, names, index)

    if isinstance(nxt, Mapping):
        out = [(ref(f"{where}.next", k), _float(f"{where}.next.{k}", p),
                event) for k, p in nxt.items()]
    elif isinstance(nxt, list) and nxt and isinstance(nxt[0], Mapping):
        out = []
        for i, o in enumerate(nxt):
            w = f"{where}.next[{i}]"
            o = _keys(w, o, ("to", "p", "event"), ("to",))
            ev = event_of(f"{w}.event", o["event"]) if "event" in o else event
            out.append((ref(f"{w}.to", o["to"]), _float(f"{w}.p", o.get("p", 1.0)), ev))
    else:
        out = [(ref(f"{where}.next", nxt), 1.0, event)]
    for s, p, _ in out:
        if p < 0:
            raise InvalidTaskError(f"{where}.next{at}: probability of {names[s]!r} is {p} < 0")
    total = sum(p for _, p, _ in out)
    if abs(total - 1.0) > 1e-6:
        raise InvalidTaskError(f"{where}.next{at}: probabilities sum to {total:.9g}, not 1")
    return out


def _per_state(ss: list[int], nxt: Any, index: Mapping[str, int]) -> list[list[int]]:
    """The row's states in the groups that share one outcome list (one group unless
    ``next`` uses ``"="``)."""
    if _mentions_here(nxt) and HERE not in index:
        return [[s] for s in ss]
    return [ss]


def _names_of(where: str, d: Mapping, key: str) -> list[str]:
    """A factor's names: a list of distinct names, or a count ``n >= 1`` (names 0..n-1),
    checked against :mod:`.limits` before the list is made."""
    v = d.get(key)
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        if v < 1:
            raise InvalidTaskError(f"{where}.{key}: a count must be at least 1, got {int(v)}")
        check_factor_size(f"{where}.{key}", int(v))
        return [str(i) for i in range(int(v))]
    if not isinstance(v, (list, tuple)) or not v:
        raise InvalidTaskError(f"{where}.{key}: expected a non-empty list of names or a count, "
                               f"got {v!r}")
    names = [str(x) for x in v]
    if len(set(names)) != len(names):
        seen: set[str] = set()
        dup = next(n for n in names if n in seen or seen.add(n))
        raise InvalidTaskError(f"{where}.{key}: the name {dup!r} is given twice; names must "
                               "be distinct")
    return names


def _explicit(where: str, d: Mapping, contexts_from_human: bool):
    """An explicit factor: ``(Factor, rows_when_human)``; the second lists the rows that
    apply only while the human is in given states (robot only)."""
    states = _names_of(where, d, "states")
    actions = _names_of(where, d, "actions")
    s_index = {n: i for i, n in enumerate(states)}
    a_index = {n: i for i, n in enumerate(actions)}
    events = [NONE_EVENT] + [str(e) for e in list_of(f"{where}.events", d.get("events"))
                             if str(e) != NONE_EVENT]
    groups_in = table_of(f"{where}.groups", d.get("groups"))
    groups = {}
    for g, members in groups_in.items():
        groups[str(g)] = np.array(sorted(set(_refs(f"{where}.groups.{g}", members, states,
                                                   s_index))), dtype=np.int64)

    def event_of(w: str, name: Any) -> int:
        name = str(name)
        if name not in events:
            events.append(name)
        return events.index(name)

    table = RowTable(1, len(states), len(actions))
    conditional: list[tuple[str, Any, list[int], list[int], list]] = []
    for i, row in enumerate(list_of(f"{where}.transitions", d.get("transitions"))):
        w = f"{where}.transitions[{i}]"
        allowed = ("state", "action", "next", "event") + (("when_human_in",)
                                                           if contexts_from_human else ())
        row = _keys(w, row, allowed, ("state", "action", "next"))
        ss = _refs(f"{w}.state", row["state"], states, s_index, groups)
        aa = _refs(f"{w}.action", row["action"], actions, a_index)
        ev = event_of(f"{w}.event", row["event"]) if "event" in row else 0
        at = f" (state {row['state']!r}, action {row['action']!r})"
        for part in _per_state(ss, row["next"], s_index):
            here = part[0] if part is not ss else None
            out = _outcomes(w, row["next"], states, s_index, ev, event_of, here, at)
            if "when_human_in" in row:
                conditional.append((w, row["when_human_in"], part, aa, out))
                continue
            for s in part:
                for a in aa:
                    table.set(0, s, a, list(out))
    default = d.get("default")
    if default not in (None, "stay", "error"):
        raise InvalidTaskError(f"{where}.default: expected 'stay' or 'error', got {default!r}")
    nxt, prob, ev = table.arrays(where, states, actions, stay_default=default == "stay")
    return Factor(where, tuple(states), tuple(actions), nxt, prob, ev, tuple(events),
                  groups), conditional


def _initial(where: str, spec: Any, factor: Factor, default: str = "uniform") -> np.ndarray:
    n = factor.n_states
    spec = default if spec is None else spec
    if isinstance(spec, str) and spec == "uniform":
        return np.full(n, 1.0 / n)
    if isinstance(spec, Mapping):
        b = np.zeros(n)
        for k, p in spec.items():
            members = resolve_states(f"{where}.{k}", [k], factor)
            b[members] += _float(f"{where}.{k}", p) / len(members)
    elif isinstance(spec, (list, tuple)) and len(spec) == n and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec):
        b = np.array([_float(f"{where}[{i}]", v) for i, v in enumerate(spec)])
    else:
        members = resolve_states(where, spec, factor)
        b = np.zeros(n)
        b[members] = 1.0 / len(members)
    if np.any(b < 0) or abs(b.sum() - 1.0) > 1e-6:
        raise InvalidTaskError(f"{where}: not a distribution (sums to {b.sum():.9g})")
    return b


# --------------------------------------------------------------------------- sections
def _template_only(where: str, d: Mapping, template: str, allowed: Sequence[str]) -> None:
    """A template makes the factor's states, actions and rows: other keys would be ignored."""
    extra = [k for k in d if k != template and k not in allowed]
    if extra:
        raise InvalidTaskError(f"{where}: {extra[0]!r} cannot be combined with {template} (the "
                               f"template makes the factor; allowed beside it: "
                               f"{', '.join(allowed)})")


def _human(d: Any) -> Factor:
    d = _keys("human", d, ("grid", "states", "actions", "transitions", "events", "groups",
                           "initial", "default"))
    if "grid" in d:
        _template_only("human", d, "grid", ("groups", "initial"))
        g = _keys("human.grid", d["grid"], ("rows", "cols", "blocked", "slip", "actions",
                                            "landmarks", "events"), ("rows", "cols"))
        f = grid("human", **g)
        for gname, members in table_of("human.groups", d.get("groups")).items():
            f.groups[str(gname)] = resolve_states(f"human.groups.{gname}", members, f)
        return f
    f, cond = _explicit("human", d, False)
    return f


def _robot(d: Any):
    d = _keys("robot", d, ("joint_grid", "states", "actions", "transitions", "events", "groups",
                           "initial", "wait", "default"))
    if "joint_grid" in d:
        _template_only("robot", d, "joint_grid", ("initial",))
        jg = _keys("robot.joint_grid", d["joint_grid"],
                   ("joints", "poses", "macros", "regions", "wait", "use"), ("joints", "poses"))
        info: JointGrid = joint_grid("robot", **jg)
        return info.factor, [], info, info.wait_action
    f, cond = _explicit("robot", d, True)
    wait = None
    if d.get("wait") is not None:
        wait = f.action("robot.wait", d["wait"])
    return f, cond, None, wait


def _environment(d: Any, human: Factor, robot: Factor):
    """``(Factor over event pairs, terminal, flag info or None)``."""
    d = _keys("environment", d, ("flags", "states", "transitions", "terminal", "initial",
                                 "groups"))
    clash = set(human.events[1:]) & set(robot.events[1:])
    if clash:
        raise InvalidTaskError(f"environment: event {sorted(clash)[0]!r} is raised by both the "
                               "human and the robot; give them different names")
    known = {e: ("human", i) for i, e in enumerate(human.events) if i}
    known.update({e: ("robot", i) for i, e in enumerate(robot.events) if i})
    flag_env: FlagEnvironment | None = None
    if "flags" in d:
        _template_only("environment", d, "flags", ("initial",))
        fl = _keys("environment.flags", d["flags"],
                   ("flags", "counters", "initial", "rules", "terminal"))
        flag_env = flags("environment", **fl)
        names = list(flag_env.names)
        terminal = flag_env.terminal.copy()
        # effect[event] = next state per state
        effects = {}
        for ev, out in flag_env.effects.items():
            if ev not in known:
                raise InvalidTaskError(f"environment.flags.rules: event {ev!r} is raised by "
                                       f"neither factor (human: {list(human.events[1:])}, "
                                       f"robot: {list(robot.events[1:])})")
            effects[ev] = [[(int(out[s]), 1.0)] for s in range(len(names))]
        groups = {}
        for i, col in enumerate(flag_env.columns):
            if i < len(fl.get("flags", [])):
                groups[col] = np.flatnonzero(flag_env.values[:, i] == 1)
        initial = np.zeros(len(names))
        initial[flag_env.initial] = 1.0
    else:
        names = _names_of("environment", d, "states")
        index = {n: i for i, n in enumerate(names)}
        groups = {str(g): np.array(sorted(set(_refs(f"environment.groups.{g}", m, names,
                                                     index))), dtype=np.int64)
                  for g, m in table_of("environment.groups", d.get("groups")).items()}
        effects = {}
        for i, row in enumerate(list_of("environment.transitions", d.get("transitions"))):
            w = f"environment.transitions[{i}]"
            row = _keys(w, row, ("state", "on", "next"), ("state", "on", "next"))
            ev = str(row["on"])
            if ev not in known:
                raise InvalidTaskError(f"{w}.on: event {ev!r} is raised by neither factor "
                                       f"(human: {list(human.events[1:])}, robot: "
                                       f"{list(robot.events[1:])})")
            eff = effects.setdefault(ev, [[(s, 1.0)] for s in range(len(names))])
            at = f" (state {row['state']!r}, on {ev!r})"
            ss = _refs(f"{w}.state", row["state"], names, index, groups)
            for part in _per_state(ss, row["next"], index):
                here = part[0] if part is not ss else None
                out = _outcomes(w, row["next"], names, index, 0, lambda w_, e_: 0, here, at)
                for s in part:
                    eff[s] = [(n, p) for n, p, _ in out]
        terminal = np.zeros(len(names), dtype=bool)
        for s in _refs("environment.terminal", d.get("terminal", []), names, index, groups):
            terminal[s] = True
        initial = None
    EH, ER = len(human.events), len(robot.events)
    SE = len(names)

    def effect(side: str, e_idx: int) -> list[list[tuple[int, float]]] | None:
        name = (human.events if side == "human" else robot.events)[e_idx]
        return effects.get(name) if e_idx else None

    rows: dict[tuple[int, int, int], list[tuple[int, float, int]]] = {}
    for s in range(SE):
        for eh in range(EH):
            after_h = effect("human", eh)
            mid = after_h[s] if after_h else [(s, 1.0)]
            for er in range(ER):
                after_r = effect("robot", er)
                acc: dict[int, float] = {}
                for m, pm in mid:
                    for n, pn in (after_r[m] if after_r else [(m, 1.0)]):
                        acc[n] = acc.get(n, 0.0) + pm * pn
                rows[(0, s, eh * ER + er)] = [(n, p, 0) for n, p in acc.items()]
    table = RowTable(1, SE, EH * ER, rows)
    pair_names = [f"({h}, {r})" for h in human.events for r in robot.events]
    nxt, prob, ev = table.arrays("environment", names, pair_names)
    env = Factor("environment", tuple(names), tuple(pair_names), nxt, prob, ev,
                 (NONE_EVENT,), groups)
    if initial is None:
        initial = _initial("environment.initial", d.get("initial"), env, default=names[0])
    elif d.get("initial") is not None:
        initial = _initial("environment.initial", d.get("initial"), env)
    return env, terminal, flag_env, initial


def _safety(d: Any, human: Factor, robot: Factor) -> tuple[np.ndarray, bool]:
    d = _keys("safety", d or {}, ("near", "halt"))
    near = np.zeros((human.n_states, robot.n_states), dtype=bool)
    for i, pair in enumerate(list_of("safety.near", d.get("near"))):
        w = f"safety.near[{i}]"
        pair = _keys(w, pair, ("human_in", "robot_in"), ("human_in", "robot_in"))
        hs = resolve_states(f"{w}.human_in", pair["human_in"], human)
        rs = resolve_states(f"{w}.robot_in", pair["robot_in"], robot)
        near[np.ix_(hs, rs)] = True
    halt = d.get("halt", True)
    if not isinstance(halt, bool):
        raise InvalidTaskError(f"safety.halt: expected true or false, got {halt!r}")
    return near, halt


def _with_contexts(base: Factor, conditional, info: JointGrid | None, human: Factor,
                   near: np.ndarray, halt: bool):
    """The robot factor with one context per class of human states that change its rows.

    Conditions, applied in order (later ones win): rows given ``when_human_in``; macros
    paused while the human is in given states (``use`` holds); and with ``halt`` the safety
    stop (every action holds while the robot is within the safety radius)."""
    SH = human.n_states
    conds: list[tuple[np.ndarray, Any]] = []  # (human mask, apply(next, prob, event))

    def hold(rs: np.ndarray, acts: np.ndarray):
        def apply(nxt, prob, ev):
            for a in acts:
                nxt[rs, a, :] = 0
                nxt[rs, a, 0] = rs
                prob[rs, a, :] = 0.0
                prob[rs, a, 0] = 1.0
                ev[rs, a, :] = 0
        return apply

    for w, when, ss, aa, out in conditional:
        hmask = np.zeros(SH, dtype=bool)
        hmask[resolve_states(f"{w}.when_human_in", when, human)] = True

        def rows(nxt, prob, ev, ss=ss, aa=aa, out=out):
            for s in ss:
                for a in aa:
                    nxt[s, a, :] = 0
                    prob[s, a, :] = 0.0
                    ev[s, a, :] = 0
                    for m, (n, p, e) in enumerate(out):
                        nxt[s, a, m], prob[s, a, m], ev[s, a, m] = n, p, e
        conds.append((hmask, rows))
    if info is not None:
        for i, mac in enumerate(info.macros):
            if not mac.paused_when_human_in:
                continue
            hmask = np.zeros(SH, dtype=bool)
            hmask[resolve_states(f"robot.joint_grid.macros[{i}].paused_when_human_in",
                                 list(mac.paused_when_human_in), human)] = True
            conds.append((hmask, hold(info.macro_states[mac.name],
                                      np.array([info.use_action]))))
    if halt and near.any():
        for h in range(SH):
            rs = np.flatnonzero(near[h])
            if rs.size:
                hmask = np.zeros(SH, dtype=bool)
                hmask[h] = True
                conds.append((hmask, hold(rs, np.arange(base.n_actions))))
    signatures = [tuple(i for i, (m, _) in enumerate(conds) if m[h]) for h in range(SH)]
    unique = sorted(set(signatures), key=lambda sig: (len(sig), sig))
    context = np.array([unique.index(sig) for sig in signatures], dtype=np.int64)
    width = max([base.prob.shape[3]] + [len(c[4]) for c in conditional])
    C = len(unique)
    shape = (C, base.n_states, base.n_actions, width)
    nxt = np.zeros(shape, dtype=np.uint32)
    prob = np.zeros(shape)
    ev = np.zeros(shape, dtype=np.uint32)
    w0 = base.prob.shape[3]
    for c, sig in enumerate(unique):
        nxt[c, :, :, :w0] = base.next[0]
        prob[c, :, :, :w0] = base.prob[0]
        ev[c, :, :, :w0] = base.event[0]
        for i in sig:
            conds[i][1](nxt[c], prob[c], ev[c])
    robot = Factor("robot", base.states, base.actions, nxt, prob, ev, base.events, base.groups)
    return robot, context


def _rewards(d: Any, human: Factor, robot: Factor, env: Factor, terminal: np.ndarray,
             near: np.ndarray, flag_env: FlagEnvironment | None) -> dict:
    d = _keys("reward", d or {}, ("step", "near", "proximity", "human_action", "robot_action",
                                  "progress", "flag_set", "counter_gain"))
    SH, SR, SE = human.n_states, robot.n_states, env.n_states
    r_env = np.zeros(SE)
    step = d.get("step", 0.0)
    if isinstance(step, Mapping):
        for k, v in step.items():
            r_env[resolve_states(f"reward.step.{k}", [k], env)] += _float(f"reward.step.{k}", v)
    else:
        r_env[:] = _float("reward.step", step)
    r_env[terminal] = 0.0
    prox = _float("reward.near", d.get("near", 0.0)) * near
    for i, item in enumerate(list_of("reward.proximity", d.get("proximity"))):
        w = f"reward.proximity[{i}]"
        item = _keys(w, item, ("human_in", "robot_in", "reward"), ("human_in", "robot_in",
                                                                    "reward"))
        hs = resolve_states(f"{w}.human_in", item["human_in"], human)
        rs = resolve_states(f"{w}.robot_in", item["robot_in"], robot)
        prox[np.ix_(hs, rs)] += _float(f"{w}.reward", item["reward"])

    def per_action(key: str, f: Factor, n_states: int) -> np.ndarray:
        out = np.zeros((n_states, f.n_actions))
        for a, v in table_of(f"reward.{key}", d.get(key)).items():
            out[:, f.action(f"reward.{key}", a)] += _float(f"reward.{key}.{a}", v)
        return out

    r_h = per_action("human_action", human, SH)
    r_r = per_action("robot_action", robot, SR)
    prog = np.zeros((SE, SE))
    for i, item in enumerate(list_of("reward.progress", d.get("progress"))):
        w = f"reward.progress[{i}]"
        item = _keys(w, item, ("from", "to", "reward"), ("to", "reward"))
        src = item.get("from", "*")
        fr = np.arange(SE) if src == "*" else resolve_states(f"{w}.from", src, env)
        to = resolve_states(f"{w}.to", item["to"], env)
        prog[np.ix_(fr, to)] += _float(f"{w}.reward", item["reward"])
    for flag, v in table_of("reward.flag_set", d.get("flag_set")).items():
        if flag_env is None or flag not in flag_env.columns:
            raise InvalidTaskError(f"reward.flag_set.{flag}: unknown flag (the environment "
                                   "needs a flags template)")
        i = flag_env.columns.index(flag)
        was = flag_env.values[:, i] == 0
        now = flag_env.values[:, i] == 1
        prog[np.ix_(was, now)] += _float(f"reward.flag_set.{flag}", v)
    for counter, v in table_of("reward.counter_gain", d.get("counter_gain")).items():
        if flag_env is None or counter not in flag_env.counters:
            raise InvalidTaskError(f"reward.counter_gain.{counter}: unknown counter (the "
                                   "environment needs a flags template with that counter)")
        i = flag_env.columns.index(counter)
        gain = flag_env.values[None, :, i] - flag_env.values[:, None, i]
        prog += _float(f"reward.counter_gain.{counter}", v) * np.maximum(gain, 0)
    return dict(env=r_env, proximity=prox, human=r_h, robot=r_r, progress=prog)


def compile_spec(spec: Mapping) -> Task:
    """Validate a task specification and compile it (module docs)."""
    try:
        spec = plain(spec)
    except RecursionError:
        raise InvalidTaskError("specification: nested too deeply (a task file is a few levels "
                               "of tables and lists)") from None
    d = _keys("task", spec, TOP_KEYS, ("human", "robot", "environment"))
    name = str(d.get("name", "task"))
    discount = _float("discount", d.get("discount", 0.95))
    if not 0.0 < discount <= 1.0:
        raise InvalidTaskError(f"discount: must lie in (0, 1], got {discount!r}")
    horizon = d.get("horizon")
    if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, int)
                                or horizon < 1):
        raise InvalidTaskError(f"horizon: expected an integer >= 1, got {horizon!r}")
    human = _human(d["human"])
    base, conditional, info, wait = _robot(d["robot"])
    env, terminal, flag_env, b_e = _environment(d["environment"], human, base)
    check_task_size(human.n_states, base.n_states, env.n_states)
    near, halt = _safety(d.get("safety"), human, base)
    robot, context = _with_contexts(base, conditional, info, human, near, halt)
    rewards = _rewards(d.get("reward"), human, robot, env, terminal, near, flag_env)
    b_h = _initial("human.initial", d["human"].get("initial"), human)
    robot_init_default = robot.states[0]
    b_r = _initial("robot.initial", d["robot"].get("initial"), robot,
                   default=robot_init_default)
    try:
        return Task(name, human, robot, env, context, terminal, rewards, near,
                    (b_h, b_r, b_e), discount, horizon, wait, spec=copy.deepcopy(spec))
    except InvalidTaskError:
        raise
    except InvalidModelError as exc:  # a check only the Rust core makes
        raise InvalidTaskError(str(exc)) from None
