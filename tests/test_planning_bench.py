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


def test_side_by_side_logs_are_summarised_pairwise(tmp_path, capsys):
    """--from-logs on --reference logs: only episodes both sides finished, once each."""
    import json

    bench = load_bench()
    common = dict(problem="Tag", bounds="matched", K=500, D=90, lambda_=0.0, time_budget=1.0)
    recs = []
    for ep, (ours, ref) in enumerate([(-5.0, -7.0), (-3.0, -9.0), (-4.0, None)]):
        recs.append(dict(common, side="ours", episode=ep, threads=1, discounted_return=ours,
                         steps=10, trials=1000, cpu_s=2.0, search_s=4.0))
        if ref is not None:
            recs.append(dict(common, side="reference", episode=ep, threads=1,
                             discounted_return=ref, steps=20, trials=500, cpu_s=5.0,
                             search_s=5.0))
    recs.append(recs[0])  # a repeated line counts once
    log = tmp_path / "sbs.jsonl"
    log.write_text("".join(json.dumps(r) + "\n" for r in recs))
    pairs = bench.load_side_by_side([str(log)])
    assert [len(pairs["Tag"][s]) for s in ("ours", "reference")] == [2, 2]
    assert bench.main(["--from-logs", str(log)]) == 0
    out = capsys.readouterr().out
    assert "Decision latency" not in out  # --from-logs only tabulates unless asked
    row = [line for line in out.splitlines() if line.startswith("| Tag")]
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    # ours: 2,000 trials / 4 CPU s = 500; reference: 1,000 / 10 = 100; ratio 5.00
    assert cells[2] == "2" and cells[3] == "-4.00 ± 1.00" and cells[4] == "-8.00 ± 1.00"
    assert cells[7:10] == ["500", "100", "5.00"]
    # per wall second of search: ours 2,000 / 8 s = 250, the reference's best rate 100
    assert cells[10:13] == ["250", "100", "2.50"]


def test_reuse_comparison_pairs_episodes_and_reports_kept_decisions(capsys):
    bench = load_bench()
    assert bench.main(["--problems", "tag", "--reuse-episodes", "2", "--reuse-min", "0.3",
                       "--time-budget", "0.02", "--K", "50", "--D", "20",
                       "--max-steps", "8"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| Tag |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # Returns as mean ± s.e. for both arms and their paired difference, and the share of
    # decisions that kept a subtree (how many depends on the machine's speed: the budget
    # is a clock; the reuse itself is tested with trial caps in test_planning_despot.py).
    for cell in cells[2:5]:
        mean, se = cell.split(" ± ")
        float(mean), float(se)
    assert cells[7].endswith("%") and 0 <= int(cells[7][:-1]) <= 100
    assert float(cells[5]) > 0 and float(cells[6]) > 0
    assert "paired" in out and "reuse_min = 0.3" in out
