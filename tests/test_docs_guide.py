"""docs/guide.md: every command of the guide runs as written, in order, on its example data."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

from typer.testing import CliRunner

from adacorl.cli import app

DOC = Path(__file__).resolve().parents[1] / "docs" / "guide.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", DOC.read_text(), re.S)


def test_every_command_of_the_guide_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for code in _blocks("python"):
        exec(compile(code, str(DOC), "exec"), {})  # noqa: S102 - the guide's own code
    (tmp_path / "specs.yaml").write_text(_blocks("yaml")[0])
    commands = [line for block in _blocks("bash") for line in block.splitlines()
                if line.startswith("adacorl ")]
    assert [c.split()[1] for c in commands] == ["learn", "simulate", "report", "report", "plan"]
    runner = CliRunner()
    outputs = []
    for cmd in commands:
        res = runner.invoke(app, shlex.split(cmd)[1:])
        assert res.exit_code == 0, f"{cmd}\n{res.output}"
        outputs.append(res.output)
    assert (tmp_path / "model.npz").exists() and (tmp_path / "model" / "fit.json").exists()
    assert json.loads((tmp_path / "sim" / "metrics.json").read_text())["episodes"] == 2
    assert (tmp_path / "sim" / "report.html").exists()
    assert "ELBO" in (tmp_path / "model" / "report.html").read_text()
    decision = json.loads(outputs[-1])
    assert decision["state"] == [7, 48, 1] and decision["action_name"]
