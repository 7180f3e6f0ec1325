"""The planning benchmark's side-by-side mode reads the reference DESPOT's output."""

import importlib.util
import os
import stat
from pathlib import Path
from types import SimpleNamespace

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_planning.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_planning", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


FAKE = """#!/bin/sh
# Prints what the reference prints at verbosity 3 for a two-step run, and its arguments.
echo "$@" > "$(dirname "$0")/args.txt"
cat <<'OUT'
INFO: Time (CPU s): path / expansion / backup / total = 0.001 / 0.09 / 0.0003 / 0.0995
INFO: Trials: no. / max length = 147 / 15
INFO: [RunStep] Time spent in N6despot6DESPOTE::Search(): 0.31
INFO: Time (CPU s): path / expansion / backup / total = 0.0002 / 0.1 / 4e-05 / 0.1025
INFO: Trials: no. / max length = 17 / 12
INFO: [RunStep] Time spent in N6despot6DESPOTE::Search(): 0.16
Total discounted reward = -3.25
OUT
"""


def test_reference_output_is_read_and_bounds_are_passed(tmp_path):
    bench = load_bench()
    binary = tmp_path / "examples" / "tag" / "despot_tag"
    binary.parent.mkdir(parents=True)
    binary.write_text(FAKE)
    binary.chmod(binary.stat().st_mode | stat.S_IXUSR)
    assert bench.find_binary(str(tmp_path), "despot_tag") == str(binary)
    args = SimpleNamespace(bounds="matched", time_budget=0.1, K=500, D=90, max_steps=90,
                           lambda_=0.0)
    rec = bench.reference_episode(str(binary), "tag", args, seed=7)
    assert rec["steps"] == 2 and rec["trials"] == 164
    assert rec["cpu_s"] == pytest.approx(0.202)
    assert rec["search_s"] == pytest.approx(0.47)
    assert rec["discounted_return"] == -3.25
    passed = (binary.parent / "args.txt").read_text().split()
    assert passed[passed.index("-l") + 1] == "MODE-MDP"
    assert passed[passed.index("-u") + 1] == "MDP"
    assert passed[passed.index("-r") + 1] == "7"


def test_missing_reference_binary_is_reported(tmp_path):
    bench = load_bench()
    with pytest.raises(SystemExit, match="despot_tag"):
        bench.find_binary(str(tmp_path), "despot_tag")
    with pytest.raises(SystemExit):
        bench.main(["--reference", str(tmp_path), "--problems", "rs1515", "--episodes", "1",
                    "--latency-decisions", "0"])
    assert os.path.isdir(tmp_path)
