"""When does talking pay (experiments/comm_map.py): a one-cell map runs, its advantages are
the paired differences of its episodes, a lost cell resumes to the same map, the heat maps
are written, and bad grids or options are refused naming the part."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.errors import InvalidConfigError
from adacorl.experiments import comm_map


def test_a_small_map_pairs_its_episodes_and_resumes(tmp_path):
    cfg = comm_map.Config(compliance=(0.95,), plausible=(2,), rho_a=(0.1,), episodes=2,
                          max_trials=10, K=10, max_steps=25, workers=1)
    a = comm_map.run(cfg, out=tmp_path / "a", verbose=0)
    (cell,) = a.cells
    for other in ("silent", "hand-crafted"):
        d = np.array(cell["rewards"]["pomdp"]) - np.array(cell["rewards"][other])
        assert cell[f"vs_{other}"][0] == pytest.approx(d.mean())
        assert cell[f"vs_{other}"][1] == pytest.approx(d.std(ddof=1) / np.sqrt(2))
    assert cell["messages"]["silent"] == [0, 0]
    for other in ("silent", "hand-crafted"):
        assert (tmp_path / "a" / f"comm-map-vs-{other}.svg").read_text().startswith("<?xml")
    saved = json.loads((tmp_path / "a" / "comm-map.json").read_text())
    assert saved["cells"][0]["rewards"] == cell["rewards"]
    # A lost cell is recomputed to the same numbers (seeded, trial-capped searches).
    next((tmp_path / "a" / "cells").glob("*.json")).unlink()
    b = comm_map.run(cfg, out=tmp_path / "a", verbose=0)
    assert b.cells[0]["rewards"] == cell["rewards"]


def test_the_recipe_offers_that_many_intents_after_the_pantry():
    for n in (1, 2, 3, 4):
        P = comm_map._recipe(n)
        assert np.allclose(P.sum(axis=1), 1.0)
        assert np.count_nonzero(P[0]) == n


@pytest.mark.parametrize("field, value, needle", [
    ("compliance", (1.5,), "compliance"), ("compliance", (True,), "compliance"),
    ("compliance", (), "compliance"), ("plausible", (5,), "plausible"),
    ("plausible", (1.5,), "plausible"), ("rho_a", (0.0,), "rho_a"),
    ("rho_a", ("1",), "rho_a"), ("episodes", 0, "episodes"),
])
def test_bad_grids_name_the_part(field, value, needle):
    with pytest.raises(InvalidConfigError, match=needle):
        comm_map.Config(**{field: value})


def test_cli_refuses_a_bad_list_in_one_line(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "comm-map", "--compliance", "0.3,abc",
                                   "--out", str(tmp_path / "m")])
    assert res.exit_code == 2, res.output
    line = res.stderr.strip()
    assert line.startswith("error: ") and "--compliance" in line and "abc" in line
    assert "\n" not in line and not (tmp_path / "m").exists()
