"""What can be labelled: whole traces or segments (runs of consecutive steps of one trace).

A *unit* is a half-open run of flat steps ``[start, end)`` inside one trace. ``unit="trace"``
gives one unit per trace; ``unit="segment"`` cuts every trace into consecutive windows of
``segment_length`` steps (the last one of a trace may be shorter). Labelling a unit reveals
``x`` on all of its steps (Anderson & Moore 2005 label single steps; Tomanek & Hahn 2009
label uncertain sub-sequences: segments of length 1 are steps).

A unit is *labelled* when any of its steps already carries a label; only unlabelled units
are candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import positive_int
from ...errors import InvalidConfigError
from ..data import Trajectories

__all__ = ["UNITS", "Units", "make_units"]

UNITS = ("trace", "segment")


@dataclass(frozen=True)
class Units:
    """``n`` units: ``trace (n,)``, ``start (n,)``, ``end (n,)`` (flat step indices,
    ``[start, end)``) and ``labelled (n,)`` (any step of the unit carries a label)."""

    kind: str
    trace: np.ndarray
    start: np.ndarray
    end: np.ndarray
    labelled: np.ndarray

    @property
    def n(self) -> int:
        return int(self.trace.size)

    @property
    def lengths(self) -> np.ndarray:
        return self.end - self.start

    def steps(self, u: int) -> np.ndarray:
        """Flat steps of unit ``u``."""
        return np.arange(self.start[u], self.end[u])

    def step_unit(self, n_steps: int) -> np.ndarray:
        """Unit of every flat step, shape ``(T,)``."""
        return np.repeat(np.arange(self.n), self.lengths)[:n_steps]


def check_unit(unit) -> str:
    if not isinstance(unit, str) or unit not in UNITS:
        raise InvalidConfigError(f"unit: expected one of {UNITS}, got {unit!r}")
    return unit


def make_units(data: Trajectories, unit: str = "trace", segment_length: int = 10) -> Units:
    """The units of ``data`` (module doc)."""
    unit = check_unit(unit)
    if unit == "trace":
        start, end = data.offsets[:-1].copy(), data.offsets[1:].copy()
        trace = np.arange(data.n_traces)
    else:
        L = positive_int("segment_length", segment_length)
        n_seg = -(-data.lengths // L)  # ceil
        trace = np.repeat(np.arange(data.n_traces), n_seg)
        first = np.repeat(np.cumsum(n_seg) - n_seg, n_seg)
        k = np.arange(trace.size) - first
        start = data.offsets[trace] + k * L
        end = np.minimum(start + L, data.offsets[trace + 1])
    start = start.astype(np.int64)
    end = end.astype(np.int64)
    if data.x is None:
        labelled = np.zeros(trace.size, dtype=bool)
    else:
        known = np.concatenate([[0], np.cumsum(data.x >= 0)])
        labelled = known[end] - known[start] > 0
    return Units(unit, trace.astype(np.int64), start, end, labelled)
