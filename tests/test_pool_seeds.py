"""benchmarks/pool_seeds.py: paired differences from Unsup pooled over seeds."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "pool_seeds.py"


@pytest.fixture(scope="module")
def pool():
    spec = importlib.util.spec_from_file_location("pool_seeds", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rec(seed, trial, column, h):
    return {"seed": seed, "trial": trial, "column": column, "hamming_train": h,
            "hamming_test": h, "wkl_T_x": h, "wkl_pi": h, "wkl_b_x": None}


def test_differences_are_paired_by_seed_and_trial(pool):
    recs = [_rec(0, 0, "Unsup", 0.5), _rec(0, 0, "Semi-Sup", 0.4),
            _rec(1, 0, "Unsup", 0.2), _rec(1, 0, "Semi-Sup", 0.3),
            _rec(1, 1, "Unsup", 0.6), _rec(1, 1, "Semi-Sup", 0.3),
            _rec(2, 0, "Semi-Sup", 0.9),  # no Unsup fit of this trial: not paired
            _rec(0, 0, "MaxEnt", 1.0)]
    d = pool.paired_differences(recs)
    assert list(d) == ["Semi-Sup"]
    mean, se, n = d["Semi-Sup"]["hamming_train"]
    diffs = np.array([-0.1, 0.1, -0.3])
    assert n == 3 and mean == pytest.approx(diffs.mean())
    assert se == pytest.approx(diffs.std(ddof=1) / np.sqrt(3))
    assert d["Semi-Sup"]["wkl_b_x"][2] == 0  # undefined values are skipped


def test_a_small_run_pools_every_seed(pool, capsys):
    pool.main(["--seeds", "0,1", "--n-trials", "1", "--columns", "Semi-Sup",
               "--config", "max_iter=2", "--config", "truncation=3"])
    out = capsys.readouterr().out
    assert "seed 0: 2 fits" in out and "seed 1: 2 fits" in out
    assert "| hamming_train |" in out and "Semi-Sup" in out


@pytest.mark.parametrize("argv,says", [
    (["--config", "p_cc=1.0"], "'p_cc' is not a Config field"),
    (["--config", "beta=prior-mean"], "is not a Python literal"),
    (["--seeds", "0-x"], "expected '0-3' or '0,2,5'"),
    (["--seeds", "3-1"], "expected '0-3' or '0,2,5'"),
])
def test_bad_arguments_are_named(pool, capsys, argv, says):
    with pytest.raises(SystemExit) as exc:
        pool.main(argv)
    assert exc.value.code == 2 and says in capsys.readouterr().err
