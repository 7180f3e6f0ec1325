"""Run folders: a run that never produced a result does not lock its folder, and a folder
that holds another configuration's results says what differs."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidConfigError
from adacorl.experiments._common import config_differences, open_run_folder

RUN = CliRunner()


def test_a_failed_learn_does_not_lock_its_folder(tmp_path):
    good = tmp_path / "traces.csv"
    SharedWorkspace.small().train_traces(3, seed=0).to_csv(good)
    text = good.read_text()
    bad = tmp_path / "t.csv"
    bad.write_text(text.replace("\n1,", "\n1,oops-", 1) if "\n1," in text else text + "x,y\n")
    args = ["learn", str(bad), "-K", "5", "--max-iter", "3", "-o", str(tmp_path / "run"),
            "--quiet"]
    res = RUN.invoke(app, args)
    assert res.exit_code == 2, res.output  # the CSV is refused...
    bad.write_text(text)  # ...the user fixes it and runs the same command
    res = RUN.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "restarted" in (tmp_path / "run" / "log.txt").read_text()
    res = RUN.invoke(app, args[:-1] + ["--seed", "3", "--quiet"])
    assert res.exit_code == 2
    assert "another configuration" in res.output and "seed: 0 before, 3 now" in res.output


def test_the_differences_are_named_inside_nested_parts(tmp_path):
    old = {"seed": 0, "inputs": {"traces": "aa", "specs": "bb"}, "K": 5}
    new = {"seed": 0, "inputs": {"traces": "cc", "specs": "bb"}, "K": 6, "tol": 1e-3}
    diff = config_differences(old, new)
    assert 'K: 5 before, 6 now' in diff and 'inputs.traces: "aa" before, "cc" now' in diff
    assert 'tol: "<absent>" before, 0.001 now' in diff
    open_run_folder(tmp_path, {"a": 1}, {"a": 1})
    (tmp_path / "result.json").write_text("{}")  # a result: now the folder is this run's
    with pytest.raises(InvalidConfigError, match=r"another configuration \(a: 1 before, 2 now\)"):
        open_run_folder(tmp_path, {"a": 2}, {"a": 2})
    assert json.loads((tmp_path / "config.json").read_text()) == {"a": 1}
