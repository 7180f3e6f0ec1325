"""docs/comm.md: its example runs as written and talks through the joint POMDP."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "comm.md"


def test_comm_example_runs_and_finishes_the_task(capsys):
    code = next(b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
                if "run_comm_episode" in b)
    scope: dict = {}
    exec(compile(code, str(DOC), "exec"), scope)  # noqa: S102 - the documentation's own code
    ep, cm = scope["ep"], scope["cm"]
    assert ep.done and ep.condition == "pomdp"
    assert len(ep.actions) == ep.steps and len(ep.said) == ep.steps
    assert ep.messages == sum(cm.is_message(cm.actions.index(a)) for a in ep.actions)
    assert "ask" in cm.actions and str(cm.pomdp.num_states) in capsys.readouterr().out
