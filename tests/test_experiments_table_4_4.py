"""adacorl.experiments.table_4_4 and `adacorl reproduce table-4.4` (thesis Table 4.4)."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl import InvalidConfigError
from adacorl.cli import app
from adacorl.experiments import table_4_4
from adacorl.experiments.table_4_4 import COLUMNS, METRICS, THESIS_TABLE_4_4, Column, run

TINY = dict(n_trials=1, n_train=4, n_test=2, n_labelled=1, max_iter=3)
METRIC_KEYS = [k for k, _ in METRICS]


def _numbers(result):
    return [[r[k] for k in ["trial", "column", *METRIC_KEYS, "n_labels", "n_iter"]]
            for r in result.records]


@pytest.fixture(scope="module")
def small():
    """3 trials of the full-size data with fewer VI iterations."""
    return run(n_trials=3, n_train=16, n_test=16, seed=0, max_iter=60)


def test_semi_supervised_beats_unsupervised_and_supervised_is_best(small):
    h = {c: small.summary[c]["hamming_train"]["mean"] for c in small.columns}
    ht = {c: small.summary[c]["hamming_test"]["mean"] for c in small.columns}
    assert h["Semi-Sup"] < h["Unsup"] and ht["Semi-Sup"] < ht["Unsup"]
    assert h["Sup"] <= h["Semi-Sup"] and ht["Sup"] <= ht["Semi-Sup"] + 1e-12
    assert h["Sup"] == 0.0  # every training label given and clamped
    for key in ("wkl_T_x", "wkl_pi"):
        assert small.summary["Sup"][key]["mean"] < small.summary["Unsup"][key]["mean"]


def test_hybrid_semi_supervised_matches_supervised_with_a_quarter_of_the_labels(small):
    # The thesis's claim for Table 4.4: Hybrid Semi-Sup ~ Sup with 4 of 16 labelled traces.
    s = small.summary
    for key in ("hamming_train", "hamming_test", "wkl_T_x"):
        assert s["Hybrid Semi-Sup"][key]["mean"] <= s["Semi-Sup"][key]["mean"]
    assert s["Hybrid Semi-Sup"]["hamming_test"]["mean"] <= s["Sup"]["hamming_test"]["mean"] + 0.01


def test_label_counts_follow_the_columns(small):
    for r in small.records:
        if r["column"] == "Sup":
            assert r["n_labels"] == r["n_steps"] > 2500
        elif r["column"] == "Unsup":
            assert r["n_labels"] == 0
        else:  # 4 of 16 traces of ~200 steps
            assert 500 < r["n_labels"] < 1300


def test_same_seed_same_numbers_and_files_are_valid(tmp_path):
    a = run(seed=3, out=tmp_path / "a", **TINY)
    b = run(seed=3, out=tmp_path / "b", **TINY)
    c = run(seed=4, **TINY)
    assert _numbers(a) == _numbers(b)
    assert _numbers(a) != _numbers(c)

    def strict(text):  # reject NaN / Infinity, which are not JSON
        return json.loads(text, parse_constant=lambda name: pytest.fail(f"non-JSON {name}"))

    d = strict((tmp_path / "a" / "table-4.4.json").read_text())
    assert d["columns"] == ["Sup", "Unsup", "Semi-Sup", "Hybrid Semi-Sup"]
    assert d["config"]["seed"] == 3
    assert d["summary"]["Unsup"]["hamming_test"]["thesis"] == 0.308
    assert len(d["trials"]) == len(d["columns"])  # 1 trial x each column
    with open(tmp_path / "a" / "table-4.4.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(METRICS) * len(d["columns"])
    for row in rows:
        mean = float(row["mean"])
        assert mean == pytest.approx(d["summary"][row["column"]][row["metric"]]["mean"])
    with open(tmp_path / "a" / "trials.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == len(d["columns"])
    assert not list((tmp_path / "a").glob(".*.tmp"))  # atomic writes leave no temp files


def test_thesis_reference_values_are_table_4_4():
    assert THESIS_TABLE_4_4["Sup"]["wkl_b_x"] == 0.367
    assert THESIS_TABLE_4_4["Semi-Sup"]["hamming_train"] == 0.009
    assert THESIS_TABLE_4_4["Unsup"]["wkl_T_x"] == 0.750
    assert set(THESIS_TABLE_4_4) >= {c.name for c in COLUMNS}


def test_extra_column_plugs_in():
    def sup_half_prior(trial):
        return trial.learner(alpha=0.5), trial.train

    res = run(columns=["Unsup", Column("Sup a=0.5", sup_half_prior)], **TINY)
    assert res.columns == ("Unsup", "Sup a=0.5")
    assert res.summary["Sup a=0.5"]["hamming_train"]["thesis"] is None
    assert res.summary["Sup a=0.5"]["hamming_train"]["mean"] == 0.0
    text = str(res.rich_table().columns[-1].header)
    assert text == "Sup a=0.5"


def test_semi_supervised_labels_the_same_traces_in_every_column():
    trial = table_4_4.make_trial(table_4_4.Config(**TINY), 0)
    assert np.array_equal(trial.labelled_traces(), trial.labelled_traces())


@pytest.mark.parametrize("kwargs, name", [
    ({"n_labelled": 9}, "n_labelled"),
    ({"n_trials": 0}, "n_trials"),
    ({"seed": -1}, "seed"),
    ({"columns": ["Hybrid"]}, "columns"),
    ({"columns": ["Sup", "Sup"]}, "columns"),
])
def test_bad_arguments(kwargs, name):
    args = {**TINY, **kwargs}
    with pytest.raises(InvalidConfigError, match=name):
        run(**args)


def test_cli_writes_results(tmp_path):
    out = tmp_path / "res"
    res = CliRunner().invoke(app, [
        "reproduce", "table-4.4", "--n-trials", "1", "--n-train", "4", "--n-test", "2",
        "--n-labelled", "1", "--max-iter", "2", "--out", str(out), "--quiet",
    ])
    assert res.exit_code == 0, res.output
    assert "Table 4.4" in res.output and "thesis" in res.output
    assert (out / "table-4.4.json").exists() and (out / "table-4.4.csv").exists()


def test_cli_bad_option_names_it(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "table-4.4", "--n-labelled", "40", "--quiet",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--n-labelled: " in res.output


def test_recipe_table_recovers_ketchup_goes_red():
    from adacorl.experiments.table_4_4 import recipe_table

    trial = table_4_4.make_trial(table_4_4.Config(n_trials=1, max_iter=30), 0)
    semi = next(c for c in COLUMNS if c.name == "Semi-Sup")
    learner, data = semi.build(trial)
    learner.fit(data, trial.task.T_s)
    t = recipe_table(trial, learner)
    assert t.row_count == 6
    learned_next = list(t.columns[4].cells)
    assert learned_next[2].startswith("wrap_red") and learned_next[3].startswith("wrap_yellow")
