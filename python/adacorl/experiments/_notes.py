"""What every reproduced table says about itself: the task and its size, the reward (or
metric) definition it ran with, what each column holds, and how that differs from the
thesis's setting.

A figure beside the thesis's on another scale (a small kitchen, another reward) misleads
unless the table says so, so every table builds one :class:`TableNotes` and shows it in
three places: under the printed table (:meth:`TableNotes.lines`), in its JSON (the
``"notes"`` key, :meth:`TableNotes.to_dict`) and on its report page (``adacorl report``
reads that key). One place, so a table added later states the same things the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

__all__ = ["TableNotes", "print_notes"]


@dataclass(frozen=True)
class TableNotes:
    """``task``: what ran, with its size; ``reward``: the reward / metric definition used;
    ``columns``: ``{column: what it holds}``; ``thesis``: the thesis's setting where ours
    differs ("" when it is the same)."""

    task: str
    reward: str
    columns: Mapping[str, str] = field(default_factory=dict)
    thesis: str = ""

    def lines(self) -> list[str]:
        out = [f"task: {self.task}"]
        if self.reward:
            out.append(f"reward: {self.reward}")
        if self.thesis:
            out.append(f"thesis: {self.thesis}")
        out += [f"  {name}: {meaning}" for name, meaning in self.columns.items()]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "reward": self.reward, "columns": dict(self.columns),
                "thesis": self.thesis}

    @classmethod
    def from_dict(cls, d: Any) -> "TableNotes | None":
        """The notes a result JSON holds, or None (an older file, or none)."""
        if not isinstance(d, dict) or not isinstance(d.get("task"), str):
            return None
        cols = d.get("columns") if isinstance(d.get("columns"), dict) else {}
        return cls(d["task"], str(d.get("reward") or ""), {str(k): str(v) for k, v in
                                                           cols.items()},
                   str(d.get("thesis") or ""))


def print_notes(notes: TableNotes, console: Any = None) -> None:
    """The notes under a printed table (dim, one item a line)."""
    from rich.console import Console

    console = console or Console()
    for line in notes.lines():
        console.print(line, style="dim", markup=False, highlight=False)
