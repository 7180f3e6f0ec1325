"""Factor templates: the building blocks a task file names instead of listing every row.

* :func:`grid` -- a walker on a grid (the human of the kitchen tasks).
* :func:`joint_grid` -- a robot arm on a grid of joint angles, with macro actions (pour,
  hand over, refill) whose progress is part of the robot's state (thesis Sec. 5.6.2: the
  robot's state is its joint angles and the progress of its macro actions).
* :func:`flags` -- task progress as boolean flags and bounded counters changed by events
  (cups filled, drinks left in the pitcher, handovers done).

Each returns what :mod:`adacorl.task.spec` needs to build the factor; the same keywords
appear in task files (``human: {grid: {...}}``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InvalidTaskError
from .factor import NONE_EVENT, Factor
from ._shape import list_of, pair_of, table_of
from .limits import check_product

__all__ = ["grid", "joint_grid", "flags", "Macro", "FlagEnvironment"]


def _int(where: str, v: Any, lo: int = 0, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise InvalidTaskError(f"{where}: expected an integer, got {v!r}")
    if v < lo or (hi is not None and v >= hi):
        rng = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise InvalidTaskError(f"{where}: {int(v)} is outside {rng}")
    return int(v)


def _prob(where: str, v: Any) -> float:
    try:
        p = float(v)
    except (TypeError, ValueError):
        raise InvalidTaskError(f"{where}: expected a probability, got {v!r}") from None
    if not 0.0 <= p <= 1.0:
        raise InvalidTaskError(f"{where}: must lie in [0, 1], got {v!r}")
    return p


# --------------------------------------------------------------------------- grid walker
def grid(name: str, *, rows: int, cols: int, blocked: Sequence = (), slip: float = 0.0,
         actions: Sequence[str] = ("up", "down", "left", "right", "stay"),
         landmarks: Mapping[str, Sequence[int]] | None = None,
         events: Sequence[Mapping[str, Any]] = ()) -> Factor:
    """A walker on a ``rows x cols`` grid without the ``blocked`` cells.

    States are the free cells ``"r{row}c{col}"`` in row-major order. The first four
    ``actions`` move up, down, left and right (a move succeeds with ``1 - slip`` and stays
    put otherwise; into a wall or a blocked cell it stays put); further actions stay in
    place (working, waiting). Groups: each landmark (a cell), ``row{r}`` and ``col{c}``.
    ``events``: ``{at: cell or landmark, action: name, event: name}`` raises ``event`` when
    the walker takes ``action`` at ``at``; ``{at, leave: true, event}`` raises it when the
    walker steps off ``at`` (an outcome that changes cell).
    """
    where = f"{name}.grid"
    rows = _int(f"{where}.rows", rows, 1)
    cols = _int(f"{where}.cols", cols, 1)
    check_product(where, [rows, cols], f"cells ({rows:,} x {cols:,})")
    slip = _prob(f"{where}.slip", slip)
    actions = [str(a) for a in actions]
    if len(actions) < 4:
        raise InvalidTaskError(f"{where}.actions: needs the four moves up, down, left, right "
                               f"first, got {actions}")
    blocked_set = set()
    for i, rc in enumerate(list_of(f"{where}.blocked", blocked)):
        rc = pair_of(f"{where}.blocked[{i}]", rc)
        blocked_set.add((_int(f"{where}.blocked[{i}]", rc[0], 0, rows),
                         _int(f"{where}.blocked[{i}]", rc[1], 0, cols)))
    cells = [(r, c) for r in range(rows) for c in range(cols) if (r, c) not in blocked_set]
    if not cells:
        raise InvalidTaskError(f"{where}: every cell is blocked")
    index = {rc: i for i, rc in enumerate(cells)}
    names = [f"r{r}c{c}" for r, c in cells]
    groups: dict[str, list[int]] = {}
    for r in range(rows):
        groups[f"row{r}"] = [index[(r, c)] for c in range(cols) if (r, c) in index]
    for c in range(cols):
        groups[f"col{c}"] = [index[(r, c)] for r in range(rows) if (r, c) in index]
    for lm, rc in table_of(f"{name}.landmarks", landmarks).items():
        rc = pair_of(f"{name}.landmarks.{lm}", rc)
        rc = (_int(f"{name}.landmarks.{lm}[0]", rc[0], -2**62),
              _int(f"{name}.landmarks.{lm}[1]", rc[1], -2**62))
        if rc not in index:
            raise InvalidTaskError(f"{name}.landmarks.{lm}: {list(rc)} is not a free cell of "
                                   f"the {rows} x {cols} grid")
        groups[str(lm)] = [index[(int(rc[0]), int(rc[1]))]]
    ev_names = [NONE_EVENT]
    ev_at: dict[tuple[int, int], int] = {}
    leave_at: dict[int, int] = {}
    action_index = {a: i for i, a in enumerate(actions)}
    for i, spec in enumerate(list_of(f"{name}.events", events)):
        w = f"{name}.events[{i}]"
        spec = table_of(w, spec)
        try:
            at, ev = spec["at"], str(spec["event"])
            act = "leave" if spec.get("leave") is True else spec["action"]
        except (KeyError, TypeError, AttributeError):
            raise InvalidTaskError(f"{w}: expected {{at, action, event}} or {{at, leave: true, "
                                   f"event}}, got {spec!r}") from None
        if isinstance(at, str) and at in groups:
            cells_at = groups[at]
        elif isinstance(at, str) and at in names:
            cells_at = [names.index(at)]
        else:
            raise InvalidTaskError(f"{w}.at: unknown cell or landmark {at!r}")
        if act != "leave" and act not in action_index:
            raise InvalidTaskError(f"{w}.action: unknown action {act!r} (actions: {actions})")
        if ev not in ev_names:
            ev_names.append(ev)
        for s in cells_at:
            if act == "leave":
                leave_at[s] = ev_names.index(ev)
            else:
                ev_at[(s, action_index[act])] = ev_names.index(ev)
    moves = [(-1, 0), (1, 0), (0, -1), (0, 1)]
    S, A = len(cells), len(actions)
    width = 2 if slip > 0 else 1
    nxt = np.zeros((1, S, A, width), dtype=np.uint32)
    prob = np.zeros((1, S, A, width))
    ev = np.zeros((1, S, A, width), dtype=np.uint32)
    for s, (r, c) in enumerate(cells):
        for a in range(A):
            e = ev_at.get((s, a), 0)
            target = s
            if a < 4:
                r2, c2 = r + moves[a][0], c + moves[a][1]
                target = index.get((r2, c2), s)
            if target != s and slip > 0:
                nxt[0, s, a] = (target, s)
                prob[0, s, a] = (1.0 - slip, slip)
            else:
                nxt[0, s, a, 0] = target
                prob[0, s, a, 0] = 1.0
            ev[0, s, a, :] = e
            if s in leave_at and target != s:
                ev[0, s, a, 0] = leave_at[s]  # only the outcome that leaves the cell
    return Factor(name, tuple(names), tuple(actions), nxt, prob, ev, tuple(ev_names),
                  {g: np.array(v, dtype=np.int64) for g, v in groups.items()})


# --------------------------------------------------------------------------- joint grid
@dataclass(frozen=True)
class Macro:
    """A temporally extended robot action at a pose: ``steps`` uses of the ``use`` action
    complete it and raise ``event``. While the human is in ``paused_when_human_in`` the
    macro cannot advance (it waits)."""

    name: str
    pose: str
    steps: int
    event: str
    paused_when_human_in: tuple = ()


@dataclass
class JointGrid:
    """The robot factor of :func:`joint_grid` and what the task compiler needs of it."""

    factor: Factor
    macros: list[Macro]
    #: Robot states of each macro (its pose and its progress states).
    macro_states: dict[str, np.ndarray] = field(default_factory=dict)
    use_action: int = 0
    wait_action: int = 0


def joint_grid(name: str, *, joints: Sequence[int], poses: Mapping[str, Sequence[int]],
               macros: Sequence[Mapping[str, Any]] = (), regions: Mapping[str, Any] | None = None,
               wait: str = "wait", use: str = "use") -> JointGrid:
    """A robot arm on a grid of joint angles (``joints[i]`` values of joint ``i``).

    Configuration states ``"q{a}.{b}.{c}"`` (first joint slowest); for every macro with
    ``steps > 1`` the progress states ``"{macro}@{k}"``, ``k = 1..steps-1``. Actions: per
    joint ``"j{i}+"`` and ``"j{i}-"`` (one grid step, clamped at the limits), ``wait`` and
    ``use``. ``use`` at a macro's pose starts it, at a progress state advances it, the last
    use completes it (back at the pose, raising the macro's event) and elsewhere does
    nothing; ``wait`` holds a macro; a move aborts it. Groups: every pose, every macro
    (its pose and progress states) and every region ``{box: [[lo, hi], ...]}`` (inclusive
    per joint; the progress states of macros posed inside count too).
    """
    where = f"{name}.joint_grid"
    if isinstance(joints, (str, bytes)) or not isinstance(joints, Sequence):
        raise InvalidTaskError(f"{where}.joints: expected a list of joint sizes, got {joints!r}")
    dims = [_int(f"{where}.joints[{i}]", j, 1) for i, j in enumerate(joints)]
    if not dims:
        raise InvalidTaskError(f"{where}.joints: needs at least one joint")
    n_cfg = check_product(f"{where}.joints", dims,
                          f"joint configurations ({' x '.join(f'{d:,}' for d in dims)})")
    strides = [int(np.prod(dims[i + 1:])) for i in range(len(dims))]

    def cfg_index(w: str, q: Sequence[int]) -> int:
        if len(q) != len(dims):
            raise InvalidTaskError(f"{w}: expected {len(dims)} joint values, got {list(q)}")
        return sum(_int(f"{w}[{i}]", v, 0, dims[i]) * strides[i] for i, v in enumerate(q))

    pose_idx = {str(p): cfg_index(f"{name}.poses.{p}", list_of(f"{name}.poses.{p}", q))
                for p, q in table_of(f"{name}.poses", poses).items()}
    ms: list[Macro] = []
    for i, m in enumerate(list_of(f"{name}.macros", macros)):
        w = f"{name}.macros[{i}]"
        m = table_of(w, m)
        try:
            mac = Macro(str(m["name"]), str(m["pose"]), _int(f"{w}.steps", m["steps"], 1),
                        str(m["event"]), tuple(list_of(f"{w}.paused_when_human_in",
                                              m.get("paused_when_human_in"))))
        except KeyError as exc:
            raise InvalidTaskError(f"{w}: missing {exc.args[0]!r} (need name, pose, steps, "
                                   "event)") from None
        if mac.pose not in pose_idx:
            raise InvalidTaskError(f"{w}.pose: unknown pose {mac.pose!r} (poses: "
                                   f"{sorted(pose_idx)})")
        other = [o for o in ms if pose_idx[o.pose] == pose_idx[mac.pose]]
        if other:
            same = "" if other[0].pose == mac.pose else (
                f" ({other[0].name!r} at pose {other[0].pose!r}, the same joint values)")
            raise InvalidTaskError(f"{w}.pose: pose {mac.pose!r} already has a macro{same}")
        if any(o.name == mac.name for o in ms):
            raise InvalidTaskError(f"{w}.name: macro {mac.name!r} is defined twice")
        ms.append(mac)
    check_product(f"{where}", [n_cfg + sum(m.steps - 1 for m in ms)],
                  f"robot states ({n_cfg:,} configurations and the macros' progress)")
    names = ["q" + ".".join(str(v) for v in q) for q in itertools.product(*map(range, dims))]
    progress: dict[str, list[int]] = {}
    for mac in ms:
        progress[mac.name] = list(range(len(names), len(names) + mac.steps - 1))
        names += [f"{mac.name}@{k}" for k in range(1, mac.steps)]
    actions = [f"j{i + 1}{sign}" for i in range(len(dims)) for sign in ("+", "-")]
    actions += [str(wait), str(use)]
    i_wait, i_use = len(actions) - 2, len(actions) - 1
    events = [NONE_EVENT]
    for mac in ms:
        if mac.event in events:
            raise InvalidTaskError(f"{name}.macros: event {mac.event!r} is raised by two macros")
        events.append(mac.event)
    S, A = len(names), len(actions)
    nxt = np.zeros((1, S, A, 1), dtype=np.uint32)
    prob = np.ones((1, S, A, 1))
    ev = np.zeros((1, S, A, 1), dtype=np.uint32)
    # Configuration states: moves, wait, use.
    grid_q = np.array(list(itertools.product(*map(range, dims))), dtype=np.int64)
    cfg = np.arange(n_cfg)
    for j in range(len(dims)):
        up = np.where(grid_q[:, j] + 1 < dims[j], cfg + strides[j], cfg)
        down = np.where(grid_q[:, j] > 0, cfg - strides[j], cfg)
        nxt[0, :n_cfg, 2 * j, 0] = up
        nxt[0, :n_cfg, 2 * j + 1, 0] = down
    nxt[0, :n_cfg, i_wait, 0] = cfg
    nxt[0, :n_cfg, i_use, 0] = cfg
    for k, mac in enumerate(ms):
        pose = pose_idx[mac.pose]
        prog = progress[mac.name]
        e = events.index(mac.event)
        if mac.steps == 1:
            ev[0, pose, i_use, 0] = e
        else:
            nxt[0, pose, i_use, 0] = prog[0]
            for step, s in enumerate(prog):
                nxt[0, s, :, 0] = nxt[0, pose, :, 0]  # a move aborts: as from the pose
                nxt[0, s, i_wait, 0] = s
                last = step == len(prog) - 1
                nxt[0, s, i_use, 0] = pose if last else prog[step + 1]
                if last:
                    ev[0, s, i_use, 0] = e
            # The pose's move rows were copied before the pose's "use" row was changed.
            for s in prog:
                for a in range(2 * len(dims)):
                    nxt[0, s, a, 0] = nxt[0, pose, a, 0]
    groups: dict[str, np.ndarray] = {p: np.array([i]) for p, i in pose_idx.items()}
    macro_states = {}
    for mac in ms:
        st = np.array([pose_idx[mac.pose]] + progress[mac.name], dtype=np.int64)
        if mac.name in groups:
            raise InvalidTaskError(f"{name}.macros: macro {mac.name!r} has the name of a pose")
        groups[mac.name] = st
        macro_states[mac.name] = st
    for rname, spec in table_of(f"{name}.regions", regions).items():
        w = f"{name}.regions.{rname}"
        box = spec.get("box") if isinstance(spec, Mapping) else None
        if not isinstance(box, (list, tuple)) or len(box) != len(dims):
            raise InvalidTaskError(f"{w}: expected {{box: [[lo, hi] x {len(dims)}]}}, got {spec!r}")
        inside = np.ones(n_cfg, dtype=bool)
        for j, lh in enumerate(box):
            lh = pair_of(f"{w}.box[{j}]", lh, "[lo, hi]")
            lo, hi = (_int(f"{w}.box[{j}]", v, 0, dims[j]) for v in lh)
            inside &= (grid_q[:, j] >= lo) & (grid_q[:, j] <= hi)
        members = list(np.flatnonzero(inside))
        for mac in ms:
            if inside[pose_idx[mac.pose]]:
                members += progress[mac.name]
        if rname in groups:
            raise InvalidTaskError(f"{w}: the name is already a pose or macro")
        groups[str(rname)] = np.array(sorted(members), dtype=np.int64)
    factor = Factor(name, tuple(names), tuple(actions), nxt, prob, ev, tuple(events), groups)
    return JointGrid(factor, ms, macro_states, i_use, i_wait)


# --------------------------------------------------------------------------- flags
@dataclass
class FlagEnvironment:
    """Task progress as flags and counters (see :func:`flags`)."""

    names: tuple[str, ...]
    values: np.ndarray            # (S_E, n_flags + n_counters) ints
    columns: tuple[str, ...]      # flag names then counter names
    initial: int
    terminal: np.ndarray          # (S_E,) bool
    #: per event name: next-state index per state (deterministic rules)
    effects: dict[str, np.ndarray]
    #: the first ``n_flags`` columns are flags, the rest counters
    n_flags: int = 0

    @property
    def counters(self) -> tuple[str, ...]:
        return self.columns[self.n_flags:]

    def state(self, **values: int) -> int:
        want = np.array([values[c] for c in self.columns])
        hit = np.flatnonzero((self.values == want).all(axis=1))
        return int(hit[0])


def _cond(where: str, value: Any, lo: int, hi: int):
    """A counter condition: an int, ``[lo, hi]``, or a string ``">=1"`` / ``"<=2"`` ..."""
    if isinstance(value, bool):
        return lambda v: v == int(value)
    if isinstance(value, (int, np.integer)):
        return lambda v: v == int(value)
    if isinstance(value, (list, tuple)) and len(value) == 2:
        a, b = (_int(f"{where}[{k}]", x, -2**62) for k, x in enumerate(value))
        return lambda v: a <= v <= b
    if isinstance(value, str):
        for op in (">=", "<=", "==", "!=", ">", "<"):
            if value.strip().startswith(op):
                try:
                    n = int(value.strip()[len(op):])
                except ValueError:
                    break
                return {">=": lambda v: v >= n, "<=": lambda v: v <= n,
                        "==": lambda v: v == n, "!=": lambda v: v != n,
                        ">": lambda v: v > n, "<": lambda v: v < n}[op]
    raise InvalidTaskError(f"{where}: expected a value, [lo, hi] or a comparison like '>=1', "
                           f"got {value!r}")


def flags(name: str, *, flags: Sequence[str] = (), counters: Mapping[str, Any] | None = None,
          initial: Mapping[str, Any] | None = None, rules: Sequence[Mapping[str, Any]] = (),
          terminal: Mapping[str, Sequence[str]] | None = None) -> FlagEnvironment:
    """Task progress as boolean ``flags`` and ``counters`` (``{name: max}`` or
    ``{name: [min, max]}``), all combinations being states.

    ``rules``: ``{on: event, if: {flag: bool, counter: cond}, then: {flag: bool, counter:
    value or "+k"/"-k"}}``; an event applies the first rule whose condition holds and
    otherwise changes nothing. ``terminal``: ``{all: [flags]}``, ``{any: [flags]}`` or
    ``{when: {flag or counter: condition}}`` (all conditions hold).
    """
    where = f"{name}.flags"
    flags = list_of(f"{where}.flags", flags)
    cols: list[str] = [str(f) for f in flags]
    ranges: list[tuple[int, int]] = [(0, 1)] * len(cols)
    for c, spec in table_of(f"{name}.counters", counters).items():
        if str(c) in cols:
            raise InvalidTaskError(f"{name}.counters.{c}: the name is already a flag")
        if isinstance(spec, (list, tuple)) and len(spec) == 2:
            lo, hi = (_int(f"{name}.counters.{c}[{k}]", v, -2**62) for k, v in enumerate(spec))
        elif isinstance(spec, Mapping):
            if "max" not in spec:
                raise InvalidTaskError(f"{name}.counters.{c}: missing 'max'")
            lo = _int(f"{name}.counters.{c}.min", spec.get("min", 0), -2**62)
            hi = _int(f"{name}.counters.{c}.max", spec["max"], -2**62)
        else:
            lo, hi = 0, _int(f"{name}.counters.{c}", spec, 0)
        if hi < lo:
            raise InvalidTaskError(f"{name}.counters.{c}: max {hi} is below min {lo}")
        cols.append(str(c))
        ranges.append((lo, hi))
    if not cols:
        raise InvalidTaskError(f"{where}: needs at least one flag or counter")
    n_flags = len(flags)
    check_product(where, [hi - lo + 1 for lo, hi in ranges],
                  f"progress states ({len(flags)} flags, {len(ranges) - len(flags)} counters)")
    values = np.array(list(itertools.product(*[range(lo, hi + 1) for lo, hi in ranges])),
                      dtype=np.int64)
    col_index = {c: i for i, c in enumerate(cols)}

    def label(row: np.ndarray) -> str:
        on = [cols[i] for i in range(n_flags) if row[i]]
        parts = ["+".join(on) if on else "-"] if n_flags else []
        parts += [f"{cols[i]}={row[i]}" for i in range(n_flags, len(cols))]
        return "|".join(parts)

    names = tuple(label(r) for r in values)
    lookup = {tuple(r): i for i, r in enumerate(values)}
    init = values[0].copy()
    for i in range(n_flags, len(cols)):
        init[i] = ranges[i][0]
    for c, v in table_of(f"{name}.initial", initial).items():
        if c not in col_index:
            raise InvalidTaskError(f"{name}.initial: unknown flag or counter {c!r}")
        i = col_index[c]
        lo, hi = ranges[i]
        v = int(bool(v)) if i < n_flags else _int(f"{name}.initial.{c}", v, -2**62)
        if not lo <= v <= hi:
            raise InvalidTaskError(f"{name}.initial.{c}: {v} is outside [{lo}, {hi}]")
        init[i] = v
    effects: dict[str, np.ndarray] = {}
    parsed: dict[str, list] = {}
    for k, rule in enumerate(list_of(f"{name}.rules", rules)):
        w = f"{name}.rules[{k}]"
        if not isinstance(rule, Mapping) or "on" not in rule:
            raise InvalidTaskError(f"{w}: expected {{on, if, then}}, got {rule!r}")
        conds = []
        for c, v in table_of(f"{w}.if", rule.get("if")).items():
            if c not in col_index:
                raise InvalidTaskError(f"{w}.if: unknown flag or counter {c!r}")
            i = col_index[c]
            conds.append((i, _cond(f"{w}.if.{c}", bool(v) if i < n_flags else v, *ranges[i])))
        sets = []
        for c, v in table_of(f"{w}.then", rule.get("then")).items():
            if c not in col_index:
                raise InvalidTaskError(f"{w}.then: unknown flag or counter {c!r}")
            i = col_index[c]
            if i < n_flags:
                sets.append((i, "set", int(bool(v))))
            elif isinstance(v, str):
                k_ = v.strip()
                if k_[:1] not in ("+", "-") or not k_[1:].isdigit():
                    raise InvalidTaskError(f"{w}.then.{c}: expected a value, '+k' or '-k', "
                                           f"got {v!r}")
                sets.append((i, "add", int(k_)))
            else:
                sets.append((i, "set", _int(f"{w}.then.{c}", v, ranges[i][0], ranges[i][1] + 1)))
        parsed.setdefault(str(rule["on"]), []).append((w, conds, sets))
    for ev, rs in parsed.items():
        out = np.arange(len(values))
        for s, row in enumerate(values):
            for w, conds, sets in rs:
                if all(f(row[i]) for i, f in conds):
                    new = row.copy()
                    for i, kind, v in sets:
                        new[i] = new[i] + v if kind == "add" else v
                        lo, hi = ranges[i]
                        if not lo <= new[i] <= hi:
                            raise InvalidTaskError(
                                f"{w}.then: takes {cols[i]} to {new[i]} in state "
                                f"{names[s]!r}, outside [{lo}, {hi}] (add a condition)")
                    out[s] = lookup[tuple(new)]
                    break
        effects[ev] = out
    term = np.zeros(len(values), dtype=bool)
    terminal = table_of(f"{name}.terminal", terminal)
    if terminal:
        if len(terminal) != 1 or next(iter(terminal)) not in ("all", "any", "when"):
            raise InvalidTaskError(f"{name}.terminal: expected {{all: [...]}}, {{any: [...]}} or "
                                   f"{{when: {{flag or counter: condition}}}}, got {terminal!r}")
        mode, members = next(iter(terminal.items()))
        if mode == "when":
            if not isinstance(members, Mapping) or not members:
                raise InvalidTaskError(f"{name}.terminal.when: expected conditions, got "
                                       f"{members!r}")
            term = np.ones(len(values), dtype=bool)
            for c, v in members.items():
                if c not in col_index:
                    raise InvalidTaskError(f"{name}.terminal.when: unknown flag or counter {c!r}")
                i = col_index[c]
                f = _cond(f"{name}.terminal.when.{c}", bool(v) if i < n_flags else v, *ranges[i])
                term &= np.array([f(row[i]) for row in values])
            return FlagEnvironment(names, values, tuple(cols), lookup[tuple(init)], term, effects,
                                   n_flags)
        idx = []
        for f in list_of(f"{name}.terminal.{mode}", members):
            if not isinstance(f, str) or f not in col_index or col_index[f] >= n_flags:
                raise InvalidTaskError(f"{name}.terminal: unknown flag {f!r}")
            idx.append(col_index[f])
        hit = values[:, idx] == 1
        term = hit.all(axis=1) if mode == "all" else hit.any(axis=1)
    return FlagEnvironment(names, values, tuple(cols), lookup[tuple(init)], term, effects,
                                   n_flags)
