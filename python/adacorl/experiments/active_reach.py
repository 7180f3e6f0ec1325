"""One cell of the active-learning table: how many labels an acquisition needed to come
within 10 % of the fully supervised figure, and whether the goal was met. Its own module
so that the report (``viz.active_curves``) and the experiment share it without importing
each other."""

from __future__ import annotations

from typing import Any

__all__ = ["reach_cell"]


def reach_cell(v: dict[str, Any], key: str) -> str:
    """``"618 (goal met)"``, ``">9"``, ... for one acquisition's summary ``v``."""
    r, g = v["labels_to_reach"][key], v["goal_met"][key]
    text = f"{r:.0f}" if r is not None else f">{v['curve']['x'][-1]:.0f}"
    return text + ("" if g is None else (" (goal met)" if g else " (not met)"))
