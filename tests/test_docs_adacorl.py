"""docs/adacorl.md: its pipeline example runs as written (small kitchen, short budget)."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "adacorl.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_pipeline_example_runs_and_finishes_the_task(capsys):
    code = next(b for b in _blocks() if "run_episode" in b)
    scope: dict = {}
    exec(compile(code, str(DOC), "exec"), scope)  # noqa: S102 - the documentation's own code
    record = scope["record"]
    assert record.done, "the robot fills every cup within the horizon"
    assert record.steps == record.reward.shape[0] and record.belief.shape[1] == 5
    out = capsys.readouterr().out
    assert str(record.steps) in out


def test_the_step_by_step_loop_example_runs(capsys):
    """The Loop example runs after the pipeline example, as the page reads."""
    blocks = _blocks()
    first = next(b for b in blocks if "run_episode(model" in b)
    loop = next(b for b in blocks if "ExternalTeammate()" in b)
    scope: dict = {}
    exec(compile(first, str(DOC), "exec"), scope)  # noqa: S102
    exec(compile(loop, str(DOC), "exec"), scope)  # noqa: S102
    rec = scope["rec"]
    assert scope["loop"].done and rec.steps == scope["loop"].t
    assert (rec.human_action == 0).all()
