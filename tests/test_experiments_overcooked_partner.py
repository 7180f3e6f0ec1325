"""``adacorl evaluate overcooked-partner`` at a tiny size: the run folder, resuming, the
s.e. stopping rule, and errors naming the options as typed."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.errors import InvalidConfigError
from adacorl.experiments import overcooked_partner as op

TINY = dict(layouts=("cramped_room",), pairings=("bc", "ours", "greedy"), positions=(1,),
            seeds=1, min_games=2, max_games=2, horizon=30, time_budget=0.005, K=8, D=10,
            bc_max_iter=5, amm_max_iter=3)


def test_a_tiny_run_writes_and_resumes(tmp_path):
    cfg = op.Config(**TINY)
    res = op.run(cfg, tmp_path / "run", verbose=0)
    assert len(res.records) == 3 * 2  # pairings x games (one seed, one seat)
    assert {r["pairing"] for r in res.rows} == {"bc", "ours", "greedy"}
    ours = [r for r in res.records if r["pairing"] == "ours"]
    assert all("decision_p99_s" in r for r in ours)
    doc = json.loads((tmp_path / "run" / "overcooked_partner.json").read_text())
    assert doc["summary"][0]["published_PPO_BC"] == 163.9  # seat 1, cramped room
    assert "2019 rules" in (tmp_path / "run" / "overcooked_partner.md").read_text()
    page = (tmp_path / "run" / "replays.html").read_text()  # our first game, replayed
    assert "robot's belief over the human's subtask" in page and "get_onion" in page
    rep = json.loads((tmp_path / "run" / "replays" / "cramped_room__p1.json").read_text())
    assert len(rep["states"]) == 31 and len(rep["beliefs"]) == 30
    again = op.run(cfg, tmp_path / "run", verbose=0)  # resumed: the same records, no play
    assert [r["reward"] for r in again.records] == [r["reward"] for r in res.records]
    with pytest.raises(InvalidConfigError, match="another configuration"):
        op.run(op.Config(**{**TINY, "horizon": 31}), tmp_path / "run", verbose=0)


def test_the_stopping_rule():
    cfg = op.Config(**{**TINY, "min_games": 2, "max_games": 50, "se_target": 0.05})
    assert not op._done(cfg, [100.0])
    assert op._done(cfg, [100.0, 100.0])          # s.e. 0
    assert not op._done(cfg, [0.0, 200.0])        # s.e. = mean
    assert op._done(cfg, [0.0, 0.0])              # nothing scored: no s.e. target to meet
    assert op._done(cfg, list(np.arange(50.0)))   # max_games


@pytest.mark.parametrize("args, message", [
    (["--layouts", "kitchen"], "error: --layouts: unknown layout 'kitchen'"),
    (["--data-dir", "/nonexistent/folder"], "error: --data-dir:"),
    (["--positions", "0,2"], "error: --positions:"),
    (["--time-budget", "0"], "error: --time-budget:"),
    (["--pairings", "ppo"], "error: --pairings:"),
])
def test_cli_errors_name_the_option_as_typed(tmp_path, args, message):
    r = CliRunner().invoke(app, ["evaluate", "overcooked-partner", "--out",
                                 str(tmp_path / "o"), *args])
    assert r.exit_code == 2
    assert message in (r.stderr if hasattr(r, "stderr") else r.output)
