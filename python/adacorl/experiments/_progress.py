"""Progress of work that runs inside jobs (worker processes, Dask workers, or this process):
what a job is doing now, shown on the parent's progress bar.

Solving a robot POMDP's MDP bounds takes seconds to minutes before the first episode moves
the bar, and it runs inside a job, often in another process. A job reports through
:func:`job_status` (a callable for ``bounds(..., progress=...)``), which writes a small JSON
file into the run folder's ``.progress/`` (every worker sees the run folder: map_jobs
requires it); the parent's :func:`watch` polls that folder from a thread and hands a line
such as ``MDP bounds of Hybrid-A: 12/40 levels, 6 s`` to the bar. No callback crosses a
process and nothing runs inside the Rust solver's loop (the solver reports once per
progress level, with the GIL, between sweeps).
"""

from __future__ import annotations

import json
import os
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

__all__ = ["FOLDER", "job_status", "watch"]

FOLDER = ".progress"


def job_status(out: str | Path, label: str, *, every: float = 0.25
               ) -> Callable[[int, int, int, float], None]:
    """A ``progress(done, levels, sweeps, residual)`` callable that publishes ``label``'s
    state into ``out/.progress/`` (at most every ``every`` seconds; the file goes when the
    last level is done)."""
    path = Path(out) / FOLDER / f"{os.getpid()}-{threading.get_ident()}.json"
    t0 = time.perf_counter()
    last = [0.0]

    def report(done: int, levels: int, sweeps: int, residual: float) -> None:
        now = time.perf_counter()
        if done >= levels:
            path.unlink(missing_ok=True)
            return
        if now - last[0] < every:
            return
        last[0] = now
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps({"label": label, "done": done, "levels": levels,
                                       "seconds": now - t0}))
            os.replace(tmp, path)
        except OSError:  # progress is a courtesy: never fail the job over it
            pass

    return report


def _line(folder: Path) -> str:
    parts = []
    for p in sorted(folder.glob("*.json")):
        try:
            d = json.loads(p.read_text())
            parts.append(f"{d['label']}: {d['done']}/{d['levels']} levels, "
                         f"{d['seconds']:.0f} s")
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return "; ".join(parts[:2]) + (f" (+{len(parts) - 2} more)" if len(parts) > 2 else "")


@contextmanager
def watch(out: str | Path, show: Callable[[str], None], *, every: float = 0.5
          ) -> Iterator[None]:
    """While the block runs, call ``show(line)`` whenever what the jobs report changes
    (``""`` once nothing is being solved); the folder is removed afterwards."""
    folder = Path(out) / FOLDER
    stop = threading.Event()

    def loop() -> None:
        shown = None
        while not stop.wait(every):
            line = _line(folder) if folder.is_dir() else ""
            if line != shown:
                shown = line
                show(line)

    thread = threading.Thread(target=loop, name="adacorl-progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        if folder.is_dir():
            for p in folder.iterdir():
                p.unlink(missing_ok=True)
            try:
                folder.rmdir()
            except OSError:
                pass
