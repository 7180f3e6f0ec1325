"""Constraints C1-C4 on rows of the AMM's policy ``pi`` and latent transition ``T_x``.

Thesis Sec. 4.7.3: each row ``theta`` of ``pi`` (chosen by ``(x, s)``, elements = actions) or
of ``T_x`` (chosen by ``(x, s, a)``, elements = next latent states) is a Multinomial with a
Dirichlet posterior ``Dir(lambda)``. Knowledge about ``theta`` constrains the posterior MEAN
``theta = lambda / sum(lambda)``, which makes every constraint linear and homogeneous in
``lambda`` (multiply through by ``sum(lambda)``):

* C1 ``ratio``  ``theta_i = b * theta_j``  ->  ``lambda_i - b * lambda_j = 0``
* C2 ``value``  ``theta_i = b``            ->  ``lambda_i - b * sum(lambda) = 0``
* C3 ``upper``  ``theta_i <= b``           ->  ``b * sum(lambda) - lambda_i >= 0``
* C4 ``lower``  ``theta_i >= b``           ->  ``lambda_i - b * sum(lambda) >= 0``

A selector picks rows: ``None`` (or ``"*"``) = every row along that axis, an int = one row,
a list/tuple = a set. Selectors are given in FULL index space (``x < K``, ``s < S``,
``a < A``); when ``T_x`` is tied through size-1 axes (PS4) a selector on a tied axis picks the
one shared row, so knowledge about ``s = 3`` constrains the row every ``s`` shares.

``pi`` rows have no ``a`` axis; ``a`` must stay ``None`` for them.

Exact zeros (``value`` with ``b = 0``, ``upper`` with ``b = 0``) cannot hold for a Dirichlet,
whose mean is strictly positive (DESIGN.md erratum): they compile to ``theta_i <= zero_eps``.
Likewise ``value``/``lower`` with ``b = 1`` compile to ``theta_i >= 1 - zero_eps``.

Each kind is one :class:`ConstraintKind` in :data:`KINDS` (its label, text, linear form,
value check and relaxation); nothing else matches kind names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from .._io import atomic_write
from ..errors import InvalidConfigError, InvalidModelError

__all__ = [
    "Constraint",
    "ConstraintSet",
    "CompiledConstraints",
    "RowGroup",
    "ratio",
    "value",
    "upper",
    "lower",
    "KINDS",
    "ConstraintKind",
    "PARAMS",
    "DEFAULT_ZERO_EPS",
]



@dataclass(frozen=True)
class ConstraintKind:
    """One kind of constraint on a row ``theta`` (a Dirichlet mean, thesis Sec. 4.7): its
    label, whether it relates ``theta_i`` to a second element ``theta_j``, how it reads and
    its linear form in ``lambda`` (homogeneous, so it holds for ``theta = lambda / sum``).

    ``relation(i, j, b) -> str`` is the text of the relation (``b`` already formatted);
    ``linear(i, j, b, n) -> (is_equality, c)`` the row ``c`` of ``c @ lambda == 0`` (an
    equality) or ``c @ lambda >= 0``; ``check_b(where, b)`` refuses a value ``b`` the kind
    cannot take (an ``InvalidConfigError`` naming ``where``); ``relax(b, zero_eps)``, where
    given, the kind and value imposed instead (the DESIGN.md erratum for exact zeros and
    ones, see the module docstring), or ``None`` to impose it as written.
    """

    label: str
    pairs: bool
    relation: Callable[[int, int | None, str], str]
    linear: Callable[[int, int | None, float, int], tuple[bool, np.ndarray]]
    check_b: Callable[[str, float], None]
    relax: Callable[[float, float], tuple[str, float] | None] | None = None


def _unit(n: int, i: int, scale: float, shift: float) -> np.ndarray:
    """``scale * e_i + shift * 1`` of length ``n``."""
    c = np.full(n, shift)
    c[i] += scale
    return c


def _probability(where: str, b: float) -> None:
    if not 0.0 <= b <= 1.0:
        raise InvalidConfigError(f"{where}.b: a probability bound must lie in [0, 1], got {b!r}")


def _positive_ratio(where: str, b: float) -> None:
    if b <= 0:
        raise InvalidConfigError(
            f"{where}.b: a ratio theta_i = b * theta_j needs b > 0, got {b!r}")


def _ratio_linear(i: int, j: int | None, b: float, n: int) -> tuple[bool, np.ndarray]:
    c = np.zeros(n)
    c[i] += 1.0
    c[j] -= b
    return True, c


def _zero_one(b: float, eps: float) -> tuple[str, float] | None:
    """An exact 0 is imposed as ``<= eps`` and an exact 1 as ``>= 1 - eps``."""
    if b == 0.0:
        return "upper", eps
    if b == 1.0:
        return "lower", 1.0 - eps
    return None


#: The kinds a :class:`Constraint` may have, by name: C1-C4 of thesis Sec. 4.7. A new kind
#: is one entry (see docs/architecture.md, "A constraint kind").
KINDS: dict[str, ConstraintKind] = {
    "ratio": ConstraintKind("C1", True, lambda i, j, b: f"theta[{i}] = {b} * theta[{j}]",
                            _ratio_linear, _positive_ratio),
    "value": ConstraintKind("C2", False, lambda i, j, b: f"theta[{i}] = {b}",
                            lambda i, j, b, n: (True, _unit(n, i, 1.0, -b)), _probability,
                            _zero_one),
    "upper": ConstraintKind("C3", False, lambda i, j, b: f"theta[{i}] <= {b}",
                            lambda i, j, b, n: (False, _unit(n, i, -1.0, b)), _probability,
                            lambda b, eps: ("upper", eps) if b == 0.0 else None),
    "lower": ConstraintKind("C4", False, lambda i, j, b: f"theta[{i}] >= {b}",
                            lambda i, j, b, n: (False, _unit(n, i, 1.0, -b)), _probability,
                            lambda b, eps: ("lower", 1.0 - eps) if b == 1.0 else None),
}
PARAMS = ("T_x", "pi")
DEFAULT_ZERO_EPS = 1e-3

Selector = int | tuple[int, ...] | None


def _norm_selector(field_name: str, sel: Any) -> Selector:
    """None / "*" -> None; int -> int; iterable of ints -> sorted tuple (may be empty)."""
    if sel is None or (isinstance(sel, str) and sel.strip() == "*"):
        return None
    if isinstance(sel, bool):
        raise InvalidConfigError(f"{field_name}: expected an index, a list of indices or '*', got {sel!r}")
    if isinstance(sel, (int, np.integer)):
        return int(sel)
    if isinstance(sel, (str, bytes)):
        raise InvalidConfigError(f"{field_name}: expected an index, a list of indices or '*', got {sel!r}")
    try:
        items = list(sel)
    except TypeError:
        raise InvalidConfigError(
            f"{field_name}: expected an index, a list of indices or '*', got {sel!r}"
        ) from None
    out = []
    for it in items:
        if isinstance(it, bool) or not isinstance(it, (int, np.integer)):
            raise InvalidConfigError(f"{field_name}: entries must be integers, got {it!r} in {sel!r}")
        out.append(int(it))
    return tuple(sorted(set(out)))


def _show_sel(sel: Selector) -> str:
    if sel is None:
        return "*"
    if isinstance(sel, int):
        return str(sel)
    return "{" + ",".join(str(v) for v in sel) + "}"


@dataclass(frozen=True)
class Constraint:
    """One constraint of type C1-C4 on every row its selectors pick.

    ``kind``: "ratio" (C1), "value" (C2), "upper" (C3), "lower" (C4); ``param``: "T_x" or
    "pi"; ``i``: the constrained element (next latent state for ``T_x``, action for ``pi``);
    ``j``: the other element of a ratio; ``b``: the bound/value/ratio; ``x``, ``s``, ``a``:
    row selectors; ``note``: free text (specs record where a constraint came from).
    """

    kind: str
    param: str
    i: int
    b: float
    j: int | None = None
    x: Selector = None
    s: Selector = None
    a: Selector = None
    note: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidConfigError(
                f"kind: expected one of {sorted(KINDS)}, got {self.kind!r}"
            )
        if self.param not in PARAMS:
            raise InvalidConfigError(f"param: expected 'T_x' or 'pi', got {self.param!r}")
        for name in ("i", "j"):
            v = getattr(self, name)
            if v is None and name == "j":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InvalidConfigError(f"{name}: expected an element index, got {v!r}")
            object.__setattr__(self, name, int(v))
        if KINDS[self.kind].pairs != (self.j is not None):
            raise InvalidConfigError(
                f"j: a ratio (C1) needs j and the other kinds must not have one "
                f"(kind={self.kind!r}, j={self.j!r})"
            )
        try:
            b = float(self.b)
        except (TypeError, ValueError):
            raise InvalidConfigError(f"b: expected a number, got {self.b!r}") from None
        object.__setattr__(self, "b", b)
        for name in ("x", "s", "a"):
            object.__setattr__(self, name, _norm_selector(name, getattr(self, name)))

    # ------------------------------------------------------------------ display
    def row_text(self) -> str:
        sels = [f"x={_show_sel(self.x)}", f"s={_show_sel(self.s)}"]
        if self.param == "T_x":
            sels.append(f"a={_show_sel(self.a)}")
        return f"{self.param}[{', '.join(sels)}]"

    def relation_text(self) -> str:
        return KINDS[self.kind].relation(self.i, self.j, f"{self.b:g}")

    def __repr__(self) -> str:
        return f"{KINDS[self.kind].label} {self.row_text()}: {self.relation_text()}"

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "param": self.param, "i": self.i, "b": self.b}
        if self.j is not None:
            d["j"] = self.j
        for name in ("x", "s", "a"):
            sel = getattr(self, name)
            d[name] = "*" if sel is None else (sel if isinstance(sel, int) else list(sel))
        if self.note is not None:
            d["note"] = self.note
        return d

    @classmethod
    def from_dict(cls, d: Any, where: str = "constraint") -> "Constraint":
        if not isinstance(d, dict):
            raise InvalidConfigError(f"{where}: expected a mapping, got {d!r}")
        allowed = {"kind", "param", "i", "j", "b", "x", "s", "a", "note"}
        extra = set(d) - allowed
        if extra:
            raise InvalidConfigError(f"{where}: unknown field(s) {sorted(extra)}")
        missing = {"kind", "param", "i", "b"} - set(d)
        if missing:
            raise InvalidConfigError(f"{where}: missing field(s) {sorted(missing)}")
        try:
            return cls(**{k: d[k] for k in d})
        except InvalidConfigError as exc:
            raise InvalidConfigError(f"{where}.{exc}") from None

    # ------------------------------------------------------------------ linear form
    def coefficients(self, n: int, zero_eps: float) -> tuple[bool, np.ndarray, str]:
        """``(is_equality, c, text)`` with ``c @ lambda == 0`` / ``>= 0`` on a row of ``n``.

        Applies the DESIGN.md erratum for exact zeros/ones (see the module docstring);
        ``text`` shows the relation actually imposed.
        """
        kind, b = self.kind, self.b
        relaxed = KINDS[kind].relax(b, zero_eps) if KINDS[kind].relax else None
        if relaxed is not None:
            kind, b = relaxed
        is_eq, c = KINDS[kind].linear(self.i, self.j, b, n)
        return is_eq, c, KINDS[kind].relation(self.i, self.j, f"{b:g}")


def _make(kind: str, param: str, i: int, b: float, j: int | None = None, *,
          x: Any = None, s: Any = None, a: Any = None, note: str | None = None) -> Constraint:
    return Constraint(kind, param, i, b, j, x=x, s=s, a=a, note=note)


def ratio(param: str, i: int, j: int, b: float, *, x: Any = None, s: Any = None,
          a: Any = None, note: str | None = None) -> Constraint:
    """C1: ``theta_i = b * theta_j`` on the selected rows of ``param``."""
    return _make("ratio", param, i, b, j, x=x, s=s, a=a, note=note)


def value(param: str, i: int, b: float, *, x: Any = None, s: Any = None, a: Any = None,
          note: str | None = None) -> Constraint:
    """C2: ``theta_i = b`` on the selected rows of ``param``."""
    return _make("value", param, i, b, x=x, s=s, a=a, note=note)


def upper(param: str, i: int, b: float, *, x: Any = None, s: Any = None, a: Any = None,
          note: str | None = None) -> Constraint:
    """C3: ``theta_i <= b`` on the selected rows of ``param``."""
    return _make("upper", param, i, b, x=x, s=s, a=a, note=note)


def lower(param: str, i: int, b: float, *, x: Any = None, s: Any = None, a: Any = None,
          note: str | None = None) -> Constraint:
    """C4: ``theta_i >= b`` on the selected rows of ``param``."""
    return _make("lower", param, i, b, x=x, s=s, a=a, note=note)


@dataclass(frozen=True)
class RowGroup:
    """Rows of one parameter that carry the same constraints.

    ``rows``: int array ``(R, d)`` of row indices into the (possibly tied) parameter array
    without its last axis (``d = 3`` for ``T_x``, 2 for ``pi``); ``A_eq`` ``(m_eq, n)`` and
    ``A_in`` ``(m_in, n)``: ``A_eq @ lambda = 0``, ``A_in @ lambda >= 0``; ``labels``: one
    text per constraint (equalities first), ``sources``: index of the originating
    :class:`Constraint` in the set for each of them.
    """

    param: str
    rows: np.ndarray
    A_eq: np.ndarray
    A_in: np.ndarray
    labels: tuple[str, ...]
    sources: tuple[int, ...]

    @property
    def n_rows(self) -> int:
        return int(self.rows.shape[0])


@dataclass(frozen=True)
class CompiledConstraints:
    """Constraints resolved against a model's sizes: ``groups[param]`` is a list of
    :class:`RowGroup`; ``shapes[param]`` the parameter array shape they index."""

    groups: dict[str, list[RowGroup]]
    shapes: dict[str, tuple[int, ...]]

    @property
    def n_rows(self) -> int:
        return sum(g.n_rows for gs in self.groups.values() for g in gs)

    def rows_of(self, param: str) -> list[RowGroup]:
        return self.groups.get(param, [])


def _check_index(where: str, value: int, upper_: int, what: str) -> None:
    if not 0 <= value < upper_:
        raise InvalidModelError(f"{where}: {what} index {value} outside [0, {upper_})")


def _expand(where: str, sel: Selector, size: int, what: str) -> list[int]:
    if sel is None:
        return list(range(size))
    if isinstance(sel, int):
        _check_index(where, sel, size, what)
        return [sel]
    if len(sel) == 0:
        raise InvalidConfigError(f"{where}: the selector is an empty set and matches no row")
    for v in sel:
        _check_index(where, v, size, what)
    return list(sel)


class ConstraintSet:
    """An ordered collection of :class:`Constraint`; serialisable to JSON/YAML.

    ``zero_eps`` replaces exact zeros (and ones) that no Dirichlet mean can reach.
    """

    def __init__(self, constraints: Iterable[Constraint] = (), *,
                 zero_eps: float = DEFAULT_ZERO_EPS) -> None:
        items = list(constraints)
        for k, c in enumerate(items):
            if not isinstance(c, Constraint):
                raise InvalidConfigError(
                    f"constraints[{k}]: expected a Constraint, got {type(c).__name__}"
                )
        try:
            eps = float(zero_eps)
        except (TypeError, ValueError):
            raise InvalidConfigError(f"zero_eps: expected a number, got {zero_eps!r}") from None
        if not 0.0 < eps < 0.5:
            raise InvalidConfigError(f"zero_eps: must lie in (0, 0.5), got {zero_eps!r}")
        self._items = tuple(items)
        self.zero_eps = eps

    # ------------------------------------------------------------------ container
    def __iter__(self) -> Iterator[Constraint]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, k: int) -> Constraint:
        return self._items[k]

    def __add__(self, other: "ConstraintSet | Sequence[Constraint]") -> "ConstraintSet":
        return ConstraintSet([*self._items, *other], zero_eps=self.zero_eps)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ConstraintSet) and self._items == other._items
                and self.zero_eps == other.zero_eps)

    def __repr__(self) -> str:
        if not self._items:
            return "ConstraintSet([])"
        body = "\n".join(f"  [{k}] {c!r}" for k, c in enumerate(self._items))
        return f"ConstraintSet(zero_eps={self.zero_eps:g}, [\n{body}\n])"

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        return {"zero_eps": self.zero_eps, "constraints": [c.to_dict() for c in self._items]}

    @classmethod
    def from_dict(cls, d: Any) -> "ConstraintSet":
        if isinstance(d, list):
            d = {"constraints": d}
        if not isinstance(d, dict) or "constraints" not in d:
            raise InvalidConfigError(
                "constraints: expected a mapping with a 'constraints' list (or a list)"
            )
        raw = d["constraints"]
        if not isinstance(raw, list):
            raise InvalidConfigError(f"constraints: expected a list, got {type(raw).__name__}")
        items = [Constraint.from_dict(c, f"constraints[{k}]") for k, c in enumerate(raw)]
        return cls(items, zero_eps=d.get("zero_eps", DEFAULT_ZERO_EPS))

    def to_json(self, path: str | Path | None = None) -> str:
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            atomic_write(path, lambda tmp: Path(tmp).write_text(text))
        return text

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> "ConstraintSet":
        text, where = _read_text(text_or_path)
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidConfigError(f"{where}: not valid JSON ({exc})") from None
        return _from_doc(cls, doc, where)

    def to_yaml(self, path: str | Path | None = None) -> str:
        import yaml

        text = yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)
        if path is not None:
            atomic_write(path, lambda tmp: Path(tmp).write_text(text))
        return text

    @classmethod
    def from_yaml(cls, text_or_path: str | Path) -> "ConstraintSet":
        import yaml

        text, where = _read_text(text_or_path)
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InvalidConfigError(f"{where}: not valid YAML ({' '.join(str(exc).split())})"
                                     ) from None
        return _from_doc(cls, doc, where)

    # ------------------------------------------------------------------ validation
    def validate(self, n_latent: int, n_states: int, n_actions: int) -> None:
        """Check every constraint against the model sizes ``(K, S, A)``; raise naming the
        field (``constraints[k].s`` etc.) on the first problem."""
        self.compile(n_latent, n_states, n_actions)

    def compile(self, n_latent: int, n_states: int, n_actions: int,
                tx_shape: tuple[int, ...] | None = None) -> CompiledConstraints:
        """Resolve selectors against sizes ``(K, S, A)`` and ``T_x``'s (tied) shape.

        Returns :class:`CompiledConstraints`: the constrained rows of each parameter, grouped
        by identical constraint structure (rows in a group share one feasibility check and one
        vectorised "already feasible?" test).
        """
        K, S, A = int(n_latent), int(n_states), int(n_actions)
        if tx_shape is None:
            tx_shape = (K, S, A, K)
        tx_shape = tuple(int(v) for v in tx_shape)
        shapes = {"T_x": tx_shape, "pi": (K, S, A)}
        per_row: dict[str, dict[tuple[int, ...], list[tuple[int, bool, np.ndarray, str]]]] = {
            "T_x": {}, "pi": {},
        }
        for k, c in enumerate(self._items):
            where = f"constraints[{k}]"
            self._check_values(where, c)
            n = K if c.param == "T_x" else A
            what_el = "latent state" if c.param == "T_x" else "action"
            _check_index(f"{where}.i", c.i, n, what_el)
            if c.j is not None:
                _check_index(f"{where}.j", c.j, n, what_el)
            xs = _expand(f"{where}.x", c.x, K, "latent state")
            ss = _expand(f"{where}.s", c.s, S, "state")
            if c.param == "T_x":
                as_ = _expand(f"{where}.a", c.a, A, "action")
                kx, sx, ax = tx_shape[:3]
                rows = {(x if kx > 1 else 0, s if sx > 1 else 0, a if ax > 1 else 0)
                        for x in xs for s in ss for a in as_}
            else:
                if c.a is not None:
                    raise InvalidConfigError(
                        f"{where}.a: pi rows are chosen by (x, s) only; a must be '*'/None, "
                        f"got {c.a!r}"
                    )
                rows = {(x, s) for x in xs for s in ss}
            is_eq, coef, text = c.coefficients(n, self.zero_eps)
            if not np.any(coef):  # theta_i = 1 * theta_i: holds for every row
                continue
            for r in rows:
                per_row[c.param].setdefault(r, []).append((k, is_eq, coef, text))
        groups: dict[str, list[RowGroup]] = {}
        for param, table in per_row.items():
            by_sig: dict[tuple, tuple[list, list]] = {}
            for r, items in table.items():
                items = sorted(items, key=lambda t: (not t[1], t[0]))
                sig = tuple((t[0], t[1], t[2].tobytes()) for t in items)
                by_sig.setdefault(sig, (items, []))[1].append(r)
            out = []
            for items, rows in by_sig.values():
                n = items[0][2].size
                eq = [t[2] for t in items if t[1]]
                ineq = [t[2] for t in items if not t[1]]
                out.append(RowGroup(
                    param=param,
                    rows=np.array(sorted(rows), dtype=np.int64).reshape(len(rows), -1),
                    A_eq=np.array(eq).reshape(len(eq), n),
                    A_in=np.array(ineq).reshape(len(ineq), n),
                    labels=tuple(f"constraints[{t[0]}] {t[3]}" for t in items),
                    sources=tuple(t[0] for t in items),
                ))
            if out:
                groups[param] = out
        return CompiledConstraints(groups=groups, shapes=shapes)

    @staticmethod
    def _check_values(where: str, c: Constraint) -> None:
        if not np.isfinite(c.b):
            raise InvalidConfigError(f"{where}.b: must be finite, got {c.b!r}")
        KINDS[c.kind].check_b(where, c.b)
        if KINDS[c.kind].pairs and c.i == c.j and c.b != 1.0:
            raise InvalidConfigError(
                f"{where}.j: theta_{c.i} = {c.b:g} * theta_{c.j} forces a zero element"
            )


def _from_doc(cls, doc: Any, where: str) -> "ConstraintSet":
    """``cls.from_dict(doc)`` with errors prefixed by the file they came from."""
    try:
        return cls.from_dict(doc)
    except InvalidConfigError as exc:
        if where == "constraints":
            raise
        raise InvalidConfigError(f"{where}: {exc}") from None


def _read_text(text_or_path: str | Path) -> tuple[str, str]:
    """The text and where it came from: a file's name, or ``"constraints"`` for text."""
    def read(p: Path) -> str:
        try:
            return p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidConfigError(f"constraints: cannot read {str(p)!r} ({exc})") from None

    if isinstance(text_or_path, Path):
        return read(text_or_path), text_or_path.name
    text = str(text_or_path)
    if "\n" not in text and len(text) < 4096:
        p = Path(text)
        if p.suffix.lower() in (".json", ".yaml", ".yml") and p.exists():
            return read(p), p.name
    return text, "constraints"
