"""Table 4.2 / 4.3 over several seeds: paired differences from Unsup, pooled over all trials.

One seed's table (25 trials) cannot tell a gain of 0.01 from noise; the trials of a seed
are paired (every column fits the same traces), so the difference of a column from Unsup,
trial by trial, pooled over seeds, is what says whether an input helps. Each seed runs as
``adacorl reproduce`` would (same ``Config``, records kept under ``OUT/seed-S/`` so an
interrupted run resumes) and the script prints mean +- standard error of the differences.

    .venv/bin/python benchmarks/pool_seeds.py --table table-4.3 --seeds 0-3 \\
        --columns Unsup,Semi-Sup --config p_c=1.0 --config p_c_learner=0.99 --out DIR
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib
from pathlib import Path

import numpy as np

from adacorl.experiments.nonparametric import Config


METRICS = ("hamming_train", "hamming_test", "wkl_T_x", "wkl_pi", "wkl_b_x")
BASELINE = "Unsup"


def paired_differences(records, baseline: str = BASELINE) -> dict[str, dict[str, tuple]]:
    """``{column: {metric: (mean, standard error, n)}}`` of ``value - value of baseline``
    over the ``(seed, trial)`` pairs both have (records: dicts with ``seed``, ``trial``,
    ``column`` and the metrics; None values are skipped)."""
    by_key = {(r["seed"], r["trial"], r["column"]): r for r in records}
    columns = sorted({r["column"] for r in records} - {baseline, "MaxEnt"})
    out: dict[str, dict[str, tuple]] = {}
    for col in columns:
        out[col] = {}
        for m in METRICS:
            d = [r[m] - by_key[(s, t, baseline)][m]
                 for (s, t, c), r in by_key.items()
                 if c == col and (s, t, baseline) in by_key
                 and r[m] is not None and by_key[(s, t, baseline)][m] is not None]
            d = np.asarray(d, dtype=float)
            se = float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")
            out[col][m] = (float(d.mean()) if d.size else float("nan"), se, int(d.size))
    return out


def _seeds(text: str) -> list[int]:
    """``'0-3'`` or ``'0,2,5'`` as a list of seeds (argparse type: a bad value is its error)."""
    try:
        if "-" in text:
            lo, hi = text.split("-")
            seeds = list(range(int(lo), int(hi) + 1))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected '0-3' or '0,2,5', got {text!r}")
    return seeds


def run(table: str, seeds, columns, n_trials: int, config: dict, out: Path | None):
    mod = importlib.import_module(f"adacorl.experiments.{table.replace('-', '_').replace('.', '_')}")
    records = []
    for seed in seeds:
        where = None if out is None else out / f"seed-{seed}"
        res = mod.run(n_trials, seed, columns=columns, out=where, verbose=0, **config)
        records += [{**r, "seed": seed} for r in res.records]
        print(f"seed {seed}: {len(res.records)} fits in {res.seconds:.0f} s", flush=True)
    return records


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", default="table-4.3", choices=("table-4.2", "table-4.3"))
    ap.add_argument("--seeds", type=_seeds, default="0-3", help="'0-3' or '0,2,5'")
    ap.add_argument("--n-trials", type=int, default=25)
    ap.add_argument("--columns", default="Unsup,Semi-Sup,Hybrid Unsup,Hybrid Semi-Sup")
    ap.add_argument("--config", action="append", default=[],
                    help="a Config field, NAME=VALUE (Python literal), repeatable")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    fields = {f.name for f in dataclasses.fields(Config)} - {"table", "n_trials", "seed"}
    config = {}
    for item in args.config:
        name, _, value = (part.strip() for part in item.partition("="))
        if name not in fields:
            ap.error(f"--config: {name!r} is not a Config field ({', '.join(sorted(fields))})")
        try:
            config[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            ap.error(f"--config: {name}={value!r} is not a Python literal (strings need quotes)")
    columns = [c.strip() for c in args.columns.split(",") if c.strip()]
    if BASELINE not in columns:
        columns = [BASELINE] + columns
    records = run(args.table, args.seeds, columns, args.n_trials, config, args.out)
    diffs = paired_differences(records)
    print(f"\n{args.table}, seeds {args.seeds}, config {config or 'defaults'}: "
          f"difference from {BASELINE}, mean +- s.e. over trials")
    base = {m: np.mean([r[m] for r in records if r["column"] == BASELINE and r[m] is not None])
            for m in METRICS}
    print(f"| metric | {BASELINE} (mean) | " + " | ".join(diffs) + " |")
    print("| --- " * (2 + len(diffs)) + "|")
    for m in METRICS:
        cells = [f"{diffs[c][m][0]:+.3f} ± {diffs[c][m][1]:.3f}" for c in diffs]
        print(f"| {m} | {base[m]:.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
