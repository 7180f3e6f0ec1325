"""Developer-level partial specifications PS1-PS4 of the latent dynamics (thesis Sec. 5.3.2).

Each specification compiles to C-type constraints (:mod:`adacorl.amm.constraints`) on the
rows ``T_x(. | x = i, s, a)`` or, for PS4, to tying of ``T_x`` through size-1 axes.
Sec. 5.3.2 maps PS1-PS3 to C-types inconsistently with Sec. 4.7.3; following DESIGN.md's
erratum they are mapped by meaning:

* :class:`PS1` transitions from ``i`` into the set ``X_n`` are impossible
  -> C3 ``theta_j <= eps`` for every ``j`` in ``X_n`` (an exact zero is out of a Dirichlet
  mean's reach, so a small ``eps``);
* :class:`PS2` from ``i``, ``j`` and ``k`` are equally likely -> C1 ``theta_j = 1 * theta_k``;
* :class:`PS3` at least ``t_i`` steps in ``i`` -> C4 ``theta_ii >= 1 - 1/t_i`` (a geometric
  stay with mean ``1 / (1 - theta_ii) >= t_i``);
* :class:`PS4` the next latent state depends only on a subset of ``{x, s, a}`` -> the learner's
  ``tx_depends_on`` (dropped factors become size-1 axes of ``T_x``).

By default PS1-PS3 hold in every known state and after every action (``s``/``a`` selectors
``None``); both may be narrowed. :func:`explain` shows what a list of specifications became.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import InvalidConfigError
from .constraints import DEFAULT_ZERO_EPS, Constraint, ConstraintSet, lower, ratio, upper

__all__ = ["PS1", "PS2", "PS3", "PS4", "CompiledSpecs", "compile_specs", "explain",
           "resolve_constraints", "check_constraints", "as_compiled"]

_FACTORS = ("x", "s", "a")


def _index(name: str, v: Any) -> int:
    if not isinstance(v, (bool, np.bool_)):
        try:
            return operator.index(v)
        except TypeError:  # floats, strings, arrays that are not one integer
            pass
    raise InvalidConfigError(f"{name}: expected a latent state index, got {v!r}")


def _check_latent(name: str, v: int, K: int) -> None:
    if not 0 <= v < K:
        raise InvalidConfigError(f"{name}: latent state {v} outside [0, {K})")


@dataclass(frozen=True)
class PS1:
    """Transitions from latent state ``i`` into any of ``targets`` (X_n) are impossible."""

    i: int
    targets: tuple[int, ...]
    eps: float = DEFAULT_ZERO_EPS
    s: Any = None
    a: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "i", _index("PS1.i", self.i))
        try:
            targets = tuple(sorted({_index("PS1.targets", t) for t in self.targets}))
        except TypeError:
            raise InvalidConfigError(
                f"PS1.targets: expected a set of latent states, got {self.targets!r}"
            ) from None
        if not targets:
            raise InvalidConfigError("PS1.targets: the set X_n is empty")
        object.__setattr__(self, "targets", targets)
        eps = float(self.eps)
        if not 0.0 < eps < 1.0:
            raise InvalidConfigError(f"PS1.eps: must lie in (0, 1), got {self.eps!r}")
        object.__setattr__(self, "eps", eps)

    def constraints(self, K: int) -> list[Constraint]:
        _check_latent("PS1.i", self.i, K)
        for t in self.targets:
            _check_latent("PS1.targets", t, K)
        note = repr(self)
        return [upper("T_x", j, self.eps, x=self.i, s=self.s, a=self.a, note=note)
                for j in self.targets]

    def __repr__(self) -> str:
        return f"PS1(transitions {self.i} -> {set(self.targets)} impossible, eps={self.eps:g})"


@dataclass(frozen=True)
class PS2:
    """From latent state ``i``, moving to ``j`` and to ``k`` is equally likely."""

    i: int
    j: int
    k: int
    s: Any = None
    a: Any = None

    def __post_init__(self) -> None:
        for name in ("i", "j", "k"):
            object.__setattr__(self, name, _index(f"PS2.{name}", getattr(self, name)))
        if self.j == self.k:
            raise InvalidConfigError(f"PS2.k: j and k must differ, both are {self.j}")

    def constraints(self, K: int) -> list[Constraint]:
        for name in ("i", "j", "k"):
            _check_latent(f"PS2.{name}", getattr(self, name), K)
        return [ratio("T_x", self.j, self.k, 1.0, x=self.i, s=self.s, a=self.a, note=repr(self))]

    def __repr__(self) -> str:
        return f"PS2({self.i} -> {self.j} as likely as {self.i} -> {self.k})"


@dataclass(frozen=True)
class PS3:
    """At least ``t`` steps (in expectation) are spent in latent state ``i`` once entered."""

    i: int
    t: float
    s: Any = None
    a: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "i", _index("PS3.i", self.i))
        try:
            t = float(self.t)
        except (TypeError, ValueError):
            raise InvalidConfigError(f"PS3.t: expected a duration >= 1, got {self.t!r}") from None
        if not (t >= 1.0 and t < float("inf")):
            raise InvalidConfigError(f"PS3.t: the minimum duration must be >= 1 step, got {self.t!r}")
        object.__setattr__(self, "t", t)

    @property
    def bound(self) -> float:
        """``1 - 1/t``: the least self-transition probability giving a mean stay of ``t``."""
        return 1.0 - 1.0 / self.t

    def constraints(self, K: int) -> list[Constraint]:
        _check_latent("PS3.i", self.i, K)
        return [lower("T_x", self.i, self.bound, x=self.i, s=self.s, a=self.a, note=repr(self))]

    def __repr__(self) -> str:
        return f"PS3(at least {self.t:g} steps in {self.i})"


@dataclass(frozen=True)
class PS4:
    """The next latent state depends only on ``depends_on``, a subset of ``("x", "s", "a")``."""

    depends_on: tuple[str, ...]

    def __post_init__(self) -> None:
        if isinstance(self.depends_on, str):
            raise InvalidConfigError(
                f"PS4.depends_on: expected a collection of factor names, got {self.depends_on!r}"
            )
        try:
            names = tuple(self.depends_on)
            bad = [n for n in names if not isinstance(n, str) or n not in _FACTORS]
        except TypeError:
            raise InvalidConfigError(
                f"PS4.depends_on: expected a collection of factor names, got {self.depends_on!r}"
            ) from None
        if bad:
            raise InvalidConfigError(
                f"PS4.depends_on: unknown factor(s) {bad}; choose from {list(_FACTORS)}"
            )
        object.__setattr__(self, "depends_on", tuple(f for f in _FACTORS if f in names))

    def __repr__(self) -> str:
        return f"PS4(T_x depends on {{{', '.join(self.depends_on)}}} only)"


@dataclass(frozen=True)
class CompiledSpecs:
    """The result of :func:`compile_specs`: the C-type ``constraints``, the tying
    ``tx_depends_on`` (None when no PS4 was given) and, per input, what it became."""

    constraints: ConstraintSet
    tx_depends_on: tuple[str, ...] | None
    entries: tuple[tuple[Any, tuple[Any, ...]], ...]


def compile_specs(specs: Iterable[Any], n_latent: int, n_states: int, n_actions: int, *,
                  zero_eps: float = DEFAULT_ZERO_EPS) -> CompiledSpecs:
    """Compile PS1-PS4 (and plain :class:`Constraint` / :class:`ConstraintSet` items, passed
    through) for a model of sizes ``(K, S, A)``; the result's constraints are validated."""
    K = int(n_latent)
    items: list[Constraint] = []
    entries = []
    tying: tuple[str, ...] | None = None
    for k, spec in enumerate(specs):
        try:
            if isinstance(spec, (PS1, PS2, PS3)):
                made = spec.constraints(K)
            elif isinstance(spec, PS4):
                if tying is not None and tying != spec.depends_on:
                    raise InvalidConfigError(
                        f"PS4.depends_on: two PS4 specifications disagree ({tying} vs "
                        f"{spec.depends_on})"
                    )
                tying = spec.depends_on
                entries.append((spec, (f"tx_depends_on={tying}",)))
                continue
            elif isinstance(spec, Constraint):
                made = [spec]
            elif isinstance(spec, ConstraintSet):
                made = list(spec)
            else:
                raise InvalidConfigError(
                    f"expected PS1-PS4, a Constraint or a ConstraintSet, got {type(spec).__name__}"
                )
        except InvalidConfigError as exc:
            raise InvalidConfigError(f"specs[{k}]: {exc}") from None
        items.extend(made)
        entries.append((spec, tuple(made)))
    cs = ConstraintSet(items, zero_eps=zero_eps)
    cs.validate(K, n_states, n_actions)
    return CompiledSpecs(constraints=cs, tx_depends_on=tying, entries=tuple(entries))


def explain(specs: Iterable[Any] | CompiledSpecs, n_latent: int | None = None,
            n_states: int | None = None, n_actions: int | None = None) -> str:
    """A readable account of what each specification compiled to (one block per input)."""
    if not isinstance(specs, CompiledSpecs):
        if n_latent is None or n_states is None or n_actions is None:
            raise InvalidConfigError("explain: give the model sizes n_latent, n_states, n_actions")
        specs = compile_specs(specs, n_latent, n_states, n_actions)
    lines = []
    for spec, made in specs.entries:
        lines.append(repr(spec))
        lines.extend(f"  -> {m if isinstance(m, str) else repr(m)}" for m in made)
    lines.append(f"{len(specs.constraints)} constraints; tx_depends_on="
                 f"{specs.tx_depends_on if specs.tx_depends_on is not None else 'unchanged'}")
    return "\n".join(lines)


def _row_solver_of(constraints: Any):
    """The row solver ``constraints`` stands for, or None when it is C1-C4 / PS1-PS4 input."""
    if constraints is None or isinstance(constraints, (ConstraintSet, CompiledSpecs, list, tuple)):
        return None
    if callable(constraints):
        return constraints
    if callable(getattr(constraints, "row_solver", None)):
        return constraints.row_solver
    raise InvalidConfigError(
        f"constraints: expected None, a ConstraintSet, a list of PS1-PS4/Constraint items, "
        f"a row solver callable or an object with a row_solver method, got "
        f"{type(constraints).__name__}"
    )


def check_constraints(constraints: Any) -> None:
    """Check that ``constraints`` is one of the kinds :func:`resolve_constraints` accepts
    (before the sizes are known: the learners' option check)."""
    _row_solver_of(constraints)


def as_compiled(constraints: Any, n_latent: int, n_states: int, n_actions: int) -> CompiledSpecs:
    """Every C1-C4 / PS1-PS4 input as the one type learners use, :class:`CompiledSpecs`:
    a :class:`ConstraintSet` (also what constraint files read into), a list of PS1-PS4 /
    :class:`Constraint` / :class:`ConstraintSet` items (also what spec files read into,
    :func:`adacorl.amm.spec_files.read_spec_file`), or a :class:`CompiledSpecs`."""
    if constraints is None:
        return CompiledSpecs(ConstraintSet(), None, ())
    if isinstance(constraints, CompiledSpecs):
        return constraints
    if isinstance(constraints, ConstraintSet):
        return CompiledSpecs(constraints, None, ())
    if isinstance(constraints, (list, tuple)):
        return compile_specs(constraints, n_latent, n_states, n_actions)
    raise InvalidConfigError(
        f"constraints: expected None, a ConstraintSet, a list of PS1-PS4/Constraint items "
        f"or a CompiledSpecs, got {type(constraints).__name__}"
    )


def resolve_constraints(constraints: Any, n_latent: int, n_states: int, n_actions: int,
                        tx_depends_on: Sequence[str], default_depends_on: Sequence[str]
                        = _FACTORS, **solver_options: Any):
    """The one place ``AMMLearner(constraints=...)`` is normalised: ``(row_solver | None,
    tx_depends_on)``.

    Accepts None, a row-solver callable or an object with a ``row_solver`` method (used as
    is), or C1-C4 / PS1-PS4 input (:func:`as_compiled`), compiled into a
    :class:`~adacorl.amm.cvi.CVIRowSolver`. A PS4 sets the tying; it conflicts with an
    explicit, different ``tx_depends_on``. Feasibility is checked here, before any
    optimisation.
    """
    from .cvi import CVIRowSolver
    from .posterior import tx_shape

    solver = _row_solver_of(constraints)
    if solver is not None:
        return solver, tuple(tx_depends_on)
    compiled = as_compiled(constraints, n_latent, n_states, n_actions)
    dep = tuple(tx_depends_on)
    if compiled.tx_depends_on is not None:
        if set(dep) != set(default_depends_on) and set(dep) != set(compiled.tx_depends_on):
            raise InvalidConfigError(
                f"tx_depends_on: {dep} conflicts with the PS4 specification "
                f"{compiled.tx_depends_on}"
            )
        dep = compiled.tx_depends_on
    if len(compiled.constraints) == 0:
        return None, dep
    shape = tx_shape(n_latent, n_states, n_actions, dep)
    solver = CVIRowSolver.from_constraints(compiled.constraints, n_latent, n_states, n_actions,
                                           shape, **solver_options)
    return solver, dep
