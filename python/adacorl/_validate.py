"""Boundary checks shared by every public entry point.

Each check raises the matching :mod:`adacorl.errors` class with a message that names the
argument and shows the offending value; nothing is clipped or renormalised silently.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InvalidConfigError, InvalidDataError, InvalidModelError

PROB_ATOL = 1e-6


def _show(value: Any) -> str:
    text = np.array2string(np.asarray(value), threshold=8, precision=6) if isinstance(
        value, np.ndarray
    ) else repr(value)
    return text if len(text) < 200 else text[:197] + "..."


def probability_table(name: str, value: Any, shape: tuple[int | None, ...] | None = None,
                      *, axis: int = -1, atol: float = PROB_ATOL,
                      error: type[Exception] = InvalidModelError) -> np.ndarray:
    """Return ``value`` as a float64 array whose rows (along ``axis``) are distributions.

    ``shape`` entries of ``None`` are free. Raises ``error`` naming ``name`` on a wrong
    shape, a non-finite or negative entry, or a row whose sum is not 1 within ``atol``.
    """
    if np.iscomplexobj(value):
        raise error(f"{name}: expected real probabilities, got complex values")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise error(f"{name}: cannot be read as a float array ({exc})") from None
    if shape is not None:
        if arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape)
        ):
            want_s = "(" + ", ".join("?" if w is None else str(w) for w in shape) + ")"
            raise error(f"{name}: expected shape {want_s}, got {arr.shape}")
    if arr.size == 0:
        raise error(f"{name}: is empty (shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise error(f"{name}: entry {idx} is not finite ({arr[idx]})")
    if np.any(arr < 0):
        idx = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise error(f"{name}: entry {idx} is negative ({arr[idx]})")
    with np.errstate(over="ignore"):  # entries near the float maximum: an inf sum, refused below
        sums = arr.sum(axis=axis)
    bad = np.abs(sums - 1.0) > atol
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise error(
            f"{name}: row {idx} sums to {float(sums[idx]):.9g}, not 1 (tolerance {atol:g})"
        )
    return arr


def index_array(name: str, value: Any, upper: int, *, allow_missing: bool = False,
                error: type[Exception] = InvalidDataError) -> np.ndarray:
    """Return ``value`` as a 1-D int64 array with entries in ``[0, upper)``.

    With ``allow_missing`` the entry -1 (unknown) is also accepted.
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise error(f"{name}: cannot be read as indices ({exc})") from None
    if arr.ndim != 1:
        raise error(f"{name}: expected a 1-D sequence of indices, got shape {arr.shape}")
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.dtype == np.bool_:
        raise error(f"{name}: expected integer indices, got booleans: {_show(arr)}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        # Whole-number floats are indices; beyond 2**62 a float is no longer exact.
        wide = arr.astype(np.float64) if np.issubdtype(arr.dtype, np.floating) else None
        if wide is not None and np.all(np.isfinite(wide)) and np.all(
            wide == np.round(wide)
        ) and np.all(np.abs(wide) < 2.0**62):
            arr = wide.astype(np.int64)
        else:
            raise error(f"{name}: expected integer indices, got dtype {arr.dtype}: {_show(arr)}")
    if arr.size and arr.dtype == np.uint64 and int(arr.max()) > np.iinfo(np.int64).max:
        i = int(np.argmax(arr > np.iinfo(np.int64).max))
        raise error(f"{name}: entry {i} is {int(arr[i])}, far outside [0, {upper})")
    arr = arr.astype(np.int64, copy=False)
    low = -1 if allow_missing else 0
    bad = (arr < low) | (arr >= upper)
    if np.any(bad):
        i = int(np.argmax(bad))
        allowed = f"[0, {upper})" + (" or -1 (unknown)" if allow_missing else "")
        raise error(f"{name}: entry {i} is {int(arr[i])}, outside {allowed}")
    return arr


def positive_int(name: str, value: Any, *, minimum: int = 1,
                 error: type[Exception] = InvalidConfigError) -> int:
    """Return ``value`` as an int ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise error(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise error(f"{name}: must be >= {minimum}, got {value}")
    return int(value)


def positive_float(name: str, value: Any, *, allow_zero: bool = False,
                   error: type[Exception] = InvalidConfigError) -> float:
    """Return ``value`` as a finite float ``> 0`` (or ``>= 0`` with ``allow_zero``).
    Strings and booleans are refused, not converted."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise error(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise error(f"{name}: must be finite and {bound}, got {value!r}")
    return v


def flag(name: str, value: Any, *, error: type[Exception] = InvalidConfigError) -> bool:
    """Return ``value`` (a Python or numpy bool) as a bool; ``"no"`` or ``2`` is refused
    rather than read as true."""
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{name}: expected True or False, got {value!r}")
    return bool(value)


def real_number(name: str, value: Any, *, error: type[Exception] = InvalidModelError) -> float:
    """Return ``value`` (an int or float, Python or numpy; never a bool or a string) as a
    float; its range is the caller's to check."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        raise error(f"{name}: expected a real number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise error(f"{name}: {value!r} is not representable as a float") from None


def open_probability(name: str, value: Any) -> float:
    """Return ``value`` as a float strictly inside ``(0, 1)`` (a domain's noise parameter)."""
    v = float(value)
    if not 0.0 < v < 1.0:
        raise InvalidConfigError(f"{name}: must lie in (0, 1), got {value!r}")
    return v


def changepoint_confidence(name: str, value: Any) -> float:
    """Return a change-point confidence ``p_c`` (Eq. 4.30) as a float in ``(0.5, 1]``: at 0.5
    an indicator says nothing, below it would say the opposite. A bool is refused, not read
    as 0 or 1."""
    try:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not 0.5 < v <= 1.0:
        raise InvalidConfigError(f"{name}: must be a number in (0.5, 1] (the change-points' "
                                 f"confidence), got {value!r}")
    return v


def positive_array(name: str, value: Any, shape: tuple[int, ...],
                   error: type[Exception] = InvalidConfigError, *,
                   within: tuple[float, float] | None = None) -> np.ndarray:
    """Broadcast ``value`` (scalar or array) to ``shape``; all entries finite and > 0 (and in
    ``within = (low, high)`` when given)."""
    if np.iscomplexobj(value) or isinstance(value, (str, bytes)) or np.asarray(
            value).dtype.kind in "bOSU":
        raise error(f"{name}: expected positive real numbers, got {_show(np.asarray(value))}")
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), shape).copy()
    except ValueError:
        raise error(
            f"{name}: cannot broadcast shape {np.shape(value)} to {shape}"
        ) from None
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise error(f"{name}: every entry must be finite and > 0, got {_show(np.asarray(value))}")
    if within is not None and (np.any(arr < within[0]) or np.any(arr > within[1])):
        raise error(f"{name}: every entry must lie in [{within[0]:g}, {within[1]:g}], got "
                    f"{_show(np.asarray(value))}")
    return arr


def seed_of(random_state: Any) -> int:
    """Turn ``random_state`` (None, int or numpy Generator) into a u64 seed for Rust."""
    if random_state is None:
        return int(np.random.default_rng().integers(0, 2**63))
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**63))
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        if random_state < 0:
            raise InvalidConfigError(f"random_state: must be >= 0, got {random_state}")
        return int(random_state) % (2**64)
    raise InvalidConfigError(
        f"random_state: expected None, an int or a numpy Generator, got {random_state!r}"
    )


def physical_memory_bytes() -> int:
    """This machine's physical memory (bytes; a large number where it cannot be read)."""
    import os

    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return 1 << 46


def check_allocation(name: str, what: str, n_bytes: int,
                     error: type[Exception] = InvalidConfigError) -> None:
    """Refuse, naming ``name``, an allocation of ``n_bytes`` (``what`` says of what) larger
    than the machine's physical memory: an error now instead of a MemoryError or a swapping
    machine later."""
    limit = physical_memory_bytes()
    if n_bytes > limit:
        raise error(f"{name}: {what} needs {n_bytes / 2**30:.3g} GiB, more than this "
                    f"machine's {limit / 2**30:.3g} GiB of memory")
