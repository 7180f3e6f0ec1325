"""docs/environments.md: its Gymnasium, PettingZoo and Minari examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "environments.md"


def _block(word: str) -> str:
    return next(b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
                if word in b)


@pytest.mark.parametrize("word, name", [("make_kitchen_env", "total"), ("TeamEnv", "rewards"),
                                        ("export_minari", "dataset")])
def test_the_example_runs(word, name, capsys):
    scope: dict = {}
    exec(compile(_block(word), str(DOC), "exec"), scope)  # noqa: S102 - the docs' own code
    assert name in scope
    assert capsys.readouterr().out.strip()
    if name == "dataset":
        assert scope["dataset"].total_episodes == 1
