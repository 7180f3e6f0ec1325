"""The job behind ``adacorl export-pomdp``: a model named on the command line, written as
``.pomdp`` or ``.pomdpx`` for offline solvers (SARSOP's ``pomdpsol`` reads both), with a
size limit checked before writing."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import InvalidConfigError

__all__ = ["MODELS", "resolve_model", "export_model"]

MODELS = ("tiger", "tag", "laser_tag", "rock_sample:N,K", "a built-in task "
          "(its robot POMDP with the task's hand-crafted human)", "a .pomdp / .pomdpx file")


def resolve_model(spec: str):
    """The model named ``spec`` on the command line (errors name ``model``)."""
    from ..planning import laser_tag, rock_sample, tag, tiger

    simple = {"tiger": tiger, "tag": tag, "laser_tag": laser_tag}
    if spec in simple:
        return simple[spec]()
    m = re.fullmatch(r"rock_sample:(\d+),(\d+)", spec)
    if m:
        return rock_sample(int(m.group(1)), int(m.group(2)))
    from .tasks import BUILTIN_TASKS, resolve_task

    if spec in BUILTIN_TASKS:
        from ..robot.compile import compile as compile_robot

        task, dom = resolve_task(spec, "model")
        return compile_robot(task, dom.hand_crafted())
    suffix = Path(spec).suffix.lower()
    if suffix in (".pomdp", ".pomdpx"):
        from ..planning.pomdp_io import read_pomdp, read_pomdpx

        return (read_pomdp if suffix == ".pomdp" else read_pomdpx)(spec)
    raise InvalidConfigError(f"model: unknown model {spec!r}; expected one of: "
                             + "; ".join(MODELS))


def export_model(model: str, out: Path, *, format: str | None, max_bytes: int) -> str:
    """Write the model named ``model`` to ``out``; the line the command prints."""
    from .._io import check_output_file
    from ..planning.pomdp_io import export_pomdp as write

    if max_bytes < 0:
        raise InvalidConfigError(f"--max-bytes: must be >= 0, got {max_bytes}")
    check_output_file(out, "out")
    m = resolve_model(model)
    path = write(m, out, format=format, max_bytes=max_bytes or None)
    return (f"{m.name}: {m.num_states} states, {m.num_actions} actions, "
            f"{m.num_observations} observations -> {path} ({path.stat().st_size} bytes)")
