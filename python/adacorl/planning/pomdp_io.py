"""Writing a model for offline solvers and reading it back: Cassandra's ``.pomdp`` and
APPL's POMDPX (the input formats of SARSOP, Kurniawati, Hsu & Lee 2008).

The writers are Rust (:meth:`Pomdp.to_pomdp`, :meth:`Pomdp.to_pomdpx`): flat tables of
the explicit part, the observation distributions and the exact initial belief; terminal
states become zero-reward self-loops; a file over ``max_bytes`` (256 MB by default) is
refused before anything is written. :func:`export_pomdp` writes one to a path.

The readers here read what the writers write, plus the common explicit forms: ``.pomdp``
files with numbered or named states, actions and observations and ``T:`` / ``O:`` / ``R:``
entries with indices, and flat POMDPX files (one state variable, ``TBL`` entries without
wildcards). Anything else (``*`` wildcards, matrices, factored POMDPX) is refused with an
error naming the file and the line or element, never read wrongly. Rows must sum to one
as :func:`~adacorl.planning.tabular_pomdp` requires (within 1e-6).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .. import _core
from ..errors import InvalidConfigError, InvalidDataError
from .models import Pomdp, tabular_pomdp

__all__ = ["PomdpTables", "export_pomdp", "model_tables", "read_pomdp", "read_pomdpx",
           "read_pomdp_tables", "read_pomdpx_tables", "EXPORT_MAX_BYTES", "FORMATS"]

EXPORT_MAX_BYTES: int = _core.EXPORT_MAX_BYTES
FORMATS = ("pomdp", "pomdpx")


@dataclass(frozen=True)
class PomdpTables:
    """Flat tables: ``T`` CSR ``(S * A, S)`` (row ``s * A + a``), ``O`` CSR ``(A * S, O)``
    (row ``a * S + s2``), ``R`` ``(S, A)``, ``b0`` ``(S,)``, ``discount``."""

    T: sp.csr_array
    O: sp.csr_array
    R: np.ndarray
    b0: np.ndarray
    discount: float

    @property
    def sizes(self) -> tuple[int, int, int]:
        S, A = self.R.shape
        return S, A, self.O.shape[1]

    def to_model(self) -> Pomdp:
        """The tabular model of these tables."""
        return tabular_pomdp(self.T, self.O, self.R, self.b0, self.discount)


def model_tables(model: Pomdp, *, max_bytes: int | None = EXPORT_MAX_BYTES) -> PomdpTables:
    """The tables the writers write for ``model``."""
    d = model.export_tables(max_bytes=max_bytes)
    S, A, O = d["num_states"], d["num_actions"], d["num_obs"]
    return PomdpTables(T=sp.csr_array(d["T"][::-1], shape=(S * A, S)),
                       O=sp.csr_array(d["O"][::-1], shape=(A * S, O)),
                       R=np.asarray(d["R"]).reshape(S, A), b0=np.asarray(d["b0"]),
                       discount=float(d["discount"]))


def export_pomdp(model: Pomdp, path, *, format: str | None = None,
                 max_bytes: int | None = EXPORT_MAX_BYTES) -> Path:
    """Write ``model`` to ``path`` atomically; ``format`` ``"pomdp"`` or ``"pomdpx"``
    (default: from the suffix). Returns the path."""
    if format is None:
        format = Path(str(path)).suffix.lstrip(".").lower()
        if format not in FORMATS:
            raise InvalidConfigError(f"path: cannot tell the format from the suffix of "
                                     f"{str(path)!r}; name it .pomdp or .pomdpx, or give format")
    if format not in FORMATS:
        raise InvalidConfigError(f"format: expected one of {FORMATS}, got {format!r}")
    if not isinstance(model, Pomdp):
        raise InvalidConfigError(f"model: expected a Pomdp, got {type(model).__name__}")
    write = model.to_pomdp if format == "pomdp" else model.to_pomdpx
    return Path(write(path, max_bytes=max_bytes))


def read_pomdp(path) -> Pomdp:
    """The tabular model of a ``.pomdp`` file."""
    return read_pomdp_tables(path).to_model()


def read_pomdpx(path) -> Pomdp:
    """The tabular model of a flat ``.pomdpx`` file."""
    return read_pomdpx_tables(path).to_model()


def _open_text(path) -> tuple[str, str]:
    where = os.fspath(path)
    try:
        with open(where, encoding="latin-1") as f:
            return where, f.read()
    except OSError as exc:
        raise InvalidDataError(f"{where}: cannot be read ({exc.strerror})") from None


def _names(value: str, prefix: str, where: str, key: str) -> list[str]:
    words = value.split()
    if len(words) == 1 and words[0].isdigit():
        n = int(words[0])
        if n == 0:
            raise InvalidDataError(f"{where}: '{key}' is 0")
        return [f"{prefix}{i}" for i in range(n)]
    if not words:
        raise InvalidDataError(f"{where}: '{key}' lists nothing")
    return words


def _index(token: str, names: dict[str, int], where: str, line: int, what: str) -> int:
    if token in names:
        return names[token]
    if token.isdigit() and int(token) < len(names):
        return int(token)
    if token == "*":
        raise InvalidDataError(f"{where}:{line}: the wildcard '*' for the {what} is not "
                               "read by this reader (write every entry)")
    raise InvalidDataError(f"{where}:{line}: unknown {what} {token!r}")


def _number(token: str, where: str, line: int) -> float:
    try:
        v = float(token)
    except ValueError:
        raise InvalidDataError(f"{where}:{line}: expected a number, got {token!r}") from None
    if not np.isfinite(v):
        raise InvalidDataError(f"{where}:{line}: {token!r} is not finite")
    return v


def read_pomdp_tables(path) -> PomdpTables:
    """The tables of a ``.pomdp`` file (module docs for what it reads)."""
    where, text = _open_text(path)
    head: dict[str, tuple[str, int]] = {}
    entries: list[tuple[str, int, str]] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        raw = lines[i].split("#", 1)[0].strip()
        i += 1
        if not raw:
            continue
        key, sep, rest = raw.partition(":")
        key = key.strip()
        if not sep:
            raise InvalidDataError(f"{where}:{i}: expected 'key: value', got {raw[:60]!r} "
                                   "(matrix and vector forms of T:, O: and R: are not read)")
        if key in ("T", "O", "R"):
            entries.append((key, i, rest))
        elif key in ("discount", "values", "states", "actions", "observations", "start"):
            head[key] = (rest.strip(), i)
        else:
            raise InvalidDataError(f"{where}:{i}: unknown key {key!r}")
    for key in ("discount", "states", "actions", "observations"):
        if key not in head:
            raise InvalidDataError(f"{where}: no '{key}:' line")
    if head.get("values", ("reward", 0))[0] != "reward":
        raise InvalidDataError(f"{where}:{head['values'][1]}: only 'values: reward' is read")
    gamma = _number(head["discount"][0], where, head["discount"][1])
    st = _names(head["states"][0], "s", where, "states")
    ac = _names(head["actions"][0], "a", where, "actions")
    ob = _names(head["observations"][0], "o", where, "observations")
    S, A, O = len(st), len(ac), len(ob)
    sn, an, on = ({n: k for k, n in enumerate(v)} for v in (st, ac, ob))
    if "start" in head:
        vals, line = head["start"]
        b0 = np.array([_number(t, where, line) for t in vals.split()])
        if b0.shape != (S,):
            raise InvalidDataError(f"{where}:{line}: 'start:' lists {b0.size} probabilities "
                                   f"for {S} states")
    else:
        b0 = np.full(S, 1.0 / S)
    T: dict[tuple[int, int], float] = {}
    Ob: dict[tuple[int, int], float] = {}
    R = np.zeros((S, A))
    for key, line, rest in entries:
        parts = [p.strip() for p in rest.split(":")]
        if key == "R":
            if len(parts) != 4:
                raise InvalidDataError(f"{where}:{line}: expected 'R: a : s : * : * value'")
            last = parts[3].split()
            if parts[2] != "*" or len(last) != 2 or last[0] != "*":
                raise InvalidDataError(f"{where}:{line}: only rewards 'R: a : s : * : * r' "
                                       "(expected rewards) are read")
            a = _index(parts[0], an, where, line, "action")
            s = _index(parts[1], sn, where, line, "state")
            R[s, a] = _number(last[1], where, line)
            continue
        if len(parts) != 3 or len(parts[2].split()) != 2:
            raise InvalidDataError(f"{where}:{line}: expected '{key}: a : x : y probability' "
                                   "(matrix forms are not read)")
        y, p = parts[2].split()
        a = _index(parts[0], an, where, line, "action")
        if key == "T":
            s = _index(parts[1], sn, where, line, "state")
            s2 = _index(y, sn, where, line, "state")
            T[(s * A + a, s2)] = _number(p, where, line)
        else:
            s2 = _index(parts[1], sn, where, line, "state")
            o = _index(y, on, where, line, "observation")
            Ob[(a * S + s2, o)] = _number(p, where, line)
    return PomdpTables(T=_csr(T, (S * A, S)), O=_csr(Ob, (A * S, O)), R=R, b0=b0,
                       discount=gamma)


def _csr(entries: dict[tuple[int, int], float], shape) -> sp.csr_array:
    """CSR of the positive entries (a zero entry is no entry)."""
    keys = [k for k, v in entries.items() if v != 0.0]
    rows = np.array([k[0] for k in keys], dtype=np.int64)
    cols = np.array([k[1] for k in keys], dtype=np.int64)
    vals = np.array([entries[k] for k in keys], dtype=np.float64)
    m = sp.csr_array((vals, (rows, cols)), shape=shape)
    m.sort_indices()
    return m


def _child(elem, tag: str, where: str):
    c = elem.find(tag)
    if c is None:
        raise InvalidDataError(f"{where}: <{elem.tag}> has no <{tag}>")
    return c


def _values(var, prefix: str, where: str) -> list[str]:
    enum, num = var.find("ValueEnum"), var.find("NumValues")
    if enum is not None and (enum.text or "").split():
        return enum.text.split()
    if num is not None and (num.text or "").strip().isdigit() and int(num.text) > 0:
        return [f"{prefix}{i}" for i in range(int(num.text))]
    raise InvalidDataError(f"{where}: <{var.tag}> lists no values")


def _entries(cond, where: str, table: str):
    """``(instance words, numbers)`` of every ``<Entry>`` of a ``TBL`` parameter."""
    par = _child(cond, "Parameter", where)
    if par.get("type", "TBL") != "TBL":
        raise InvalidDataError(f"{where}: {table}: only type=\"TBL\" parameters are read")
    for k, e in enumerate(par.iter("Entry")):
        inst = (_child(e, "Instance", where).text or "").split()
        tab = e.find("ProbTable")
        if tab is None:
            tab = e.find("ValueTable")
        if tab is None:
            raise InvalidDataError(f"{where}: {table} entry {k} has no table")
        words = (tab.text or "").split()
        if words in (["uniform"], ["identity"]):
            raise InvalidDataError(f"{where}: {table} entry {k}: '{words[0]}' is not read")
        yield k, inst, [_number(w, where, 0) for w in words]


def read_pomdpx_tables(path) -> PomdpTables:
    """The tables of a flat ``.pomdpx`` file (module docs for what it reads)."""
    where, text = _open_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidDataError(f"{where}: not well-formed XML ({exc})") from None
    if root.tag != "pomdpx":
        raise InvalidDataError(f"{where}: the root element is <{root.tag}>, not <pomdpx>")
    gamma = _number((_child(root, "Discount", where).text or "").strip(), where, 0)
    var = _child(root, "Variable", where)
    svars = var.findall("StateVar")
    if len(svars) != 1 or len(var.findall("ObsVar")) != 1 or len(var.findall("ActionVar")) != 1:
        raise InvalidDataError(f"{where}: only flat models (one StateVar, ObsVar and "
                               f"ActionVar) are read; this one has {len(svars)} state variables")
    sv = svars[0]
    prev, curr = sv.get("vnamePrev"), sv.get("vnameCurr")
    st = _values(sv, "s", where)
    ob = _values(var.find("ObsVar"), "o", where)
    ac = _values(var.find("ActionVar"), "a", where)
    aname, oname = var.find("ActionVar").get("vname"), var.find("ObsVar").get("vname")
    S, A, O = len(st), len(ac), len(ob)
    sn, an, on = ({n: k for k, n in enumerate(v)} for v in (st, ac, ob))

    def idx(word, names, what, table, k):
        if word not in names:
            raise InvalidDataError(f"{where}: {table} entry {k}: unknown {what} {word!r}"
                                   + (" (wildcards are not read)" if word in "*-" else ""))
        return names[word]

    def cond(section: str, var_name: str, parents: list[str]):
        sec = _child(root, section, where)
        c = _child(sec, "CondProb" if section != "RewardFunction" else "Func", where)
        got_var = (_child(c, "Var", where).text or "").strip()
        got_par = (_child(c, "Parent", where).text or "").split()
        if got_var != var_name or got_par != parents:
            raise InvalidDataError(f"{where}: {section}: expected Var {var_name} given "
                                   f"{' '.join(parents)}, got {got_var} given {' '.join(got_par)}")
        return c

    c0 = cond("InitialStateBelief", prev, ["null"])
    b0 = None
    for k, inst, vals in _entries(c0, where, "InitialStateBelief"):
        if inst != ["-"] or len(vals) != S or b0 is not None:
            raise InvalidDataError(f"{where}: InitialStateBelief: expected one entry '-' with "
                                   f"{S} probabilities")
        b0 = np.array(vals)
    if b0 is None:
        raise InvalidDataError(f"{where}: InitialStateBelief has no entry")
    T: dict[tuple[int, int], float] = {}
    for k, inst, vals in _entries(cond("StateTransitionFunction", curr, [aname, prev]),
                                  where, "StateTransitionFunction"):
        if len(inst) != 3 or len(vals) != 1:
            raise InvalidDataError(f"{where}: StateTransitionFunction entry {k}: expected "
                                   "'action state next' and one probability")
        a = idx(inst[0], an, "action", "StateTransitionFunction", k)
        s = idx(inst[1], sn, "state", "StateTransitionFunction", k)
        s2 = idx(inst[2], sn, "state", "StateTransitionFunction", k)
        T[(s * A + a, s2)] = vals[0]
    Ob: dict[tuple[int, int], float] = {}
    for k, inst, vals in _entries(cond("ObsFunction", oname, [aname, curr]), where,
                                  "ObsFunction"):
        if len(inst) != 3 or len(vals) != 1:
            raise InvalidDataError(f"{where}: ObsFunction entry {k}: expected "
                                   "'action next observation' and one probability")
        a = idx(inst[0], an, "action", "ObsFunction", k)
        s2 = idx(inst[1], sn, "state", "ObsFunction", k)
        o = idx(inst[2], on, "observation", "ObsFunction", k)
        Ob[(a * S + s2, o)] = vals[0]
    rvar = _child(var, "RewardVar", where).get("vname")
    R = np.zeros((S, A))
    for k, inst, vals in _entries(cond("RewardFunction", rvar, [aname, prev]), where,
                                  "RewardFunction"):
        if len(inst) != 2 or len(vals) != 1:
            raise InvalidDataError(f"{where}: RewardFunction entry {k}: expected "
                                   "'action state' and one value")
        R[idx(inst[1], sn, "state", "RewardFunction", k),
          idx(inst[0], an, "action", "RewardFunction", k)] = vals[0]
    return PomdpTables(T=_csr(T, (S * A, S)), O=_csr(Ob, (A * S, O)), R=R, b0=b0,
                       discount=gamma)
