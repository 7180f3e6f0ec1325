"""The exception hierarchy of adacorl, rooted at :class:`AdacorlError`.

Bad input raises a ``ValueError`` subclass whose message names the argument and the bad
value. The Rust core raises the same classes (its error enum maps onto them by name).
"""

from __future__ import annotations

__all__ = [
    "AdacorlError",
    "InvalidModelError",
    "InvalidDataError",
    "InvalidConfigError",
    "InfeasibleConstraintsError",
    "InvalidTaskError",
    "InternalError",
]


class AdacorlError(Exception):
    """Base class of every error adacorl raises on purpose."""


class InvalidModelError(AdacorlError, ValueError):
    """A model parameter is malformed (shape, NaN, negative, unnormalised, out of range)."""


class InvalidDataError(AdacorlError, ValueError):
    """Data does not fit the model or is malformed (indices, lengths, empty sets)."""


class InvalidConfigError(AdacorlError, ValueError):
    """An estimator or solver option is outside its valid range."""


class InfeasibleConstraintsError(InvalidModelError):
    """Constraints on a parameter row cannot all hold at once."""


class InvalidTaskError(InvalidModelError):
    """A task specification (builder call or task file) is malformed; the message names the
    part at fault (the factor, the state, the action)."""


class InternalError(AdacorlError, RuntimeError):
    """A broken internal invariant (a bug in adacorl); please report it."""
