"""Result plumbing shared by the table experiments (Table 4.4 and the nonparametric Tables
4.2/4.3): column selection, the trial loop, per-column summaries, CSV/JSON writing and
printing. One place so both tables write and summarise their numbers the same way.

Run folders (Tables 5.1, 5.2, 6.1) resume an interrupted run: :func:`open_run_folder`
checks the folder and its ``config.json`` before any work (an unreadable ``config.json`` is
an error naming it: whose run the folder holds cannot be told), and :func:`cached_json`
reads what an earlier run finished (a damaged or incomplete file is recomputed, with a
warning naming it)."""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .._io import append_log_line, atomic_write_json, atomic_write_text, check_output_dir
from .._readers import read_json
from ..errors import InvalidConfigError, InvalidDataError

Metrics = Sequence[tuple[str, str]]


def clean(v: Any) -> Any:
    """JSON has no inf/nan: write them as null (the CSV keeps 'inf'/'nan')."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    return v


def select_columns(columns: Sequence[Any] | None, defaults: Sequence[Any], column_type: type) -> list:
    """``columns`` by name (looked up in ``defaults``) or as ``column_type`` objects; None
    gives ``defaults``. Names must be known and distinct."""
    if columns is None:
        return list(defaults)
    by_name = {c.name: c for c in defaults}
    chosen = []
    for c in columns:
        if isinstance(c, column_type):
            chosen.append(c)
        elif c in by_name:
            chosen.append(by_name[c])
        else:
            raise InvalidConfigError(f"columns: unknown column {c!r}; known: {sorted(by_name)}")
    if not chosen or len({c.name for c in chosen}) != len(chosen):
        raise InvalidConfigError(f"columns: need distinct columns, got {[c.name for c in chosen]}")
    return chosen


def run_trials(label: str, n_trials: int, cols: Sequence[Any], make_trial: Callable[[int], Any],
               run_trial: Callable[[Any, Any], dict[str, Any]],
               verbose: int, records_dir: Path | None = None) -> tuple[list[dict[str, Any]], float]:
    """Every column on every trial (trial-major), with an optional progress bar; returns the
    records and the wall-clock seconds.

    With ``records_dir`` each finished record is written there at once (atomically, one JSON
    file per trial and column) and a rerun reuses what it finds, so an interrupted run of
    hours resumes where it stopped (the caller checks that the folder holds the same
    configuration, :func:`open_run_folder`). Without a terminal, ``verbose`` prints one line
    per finished record instead of the bar."""
    import sys

    from rich.progress import Progress

    records: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    lines = bool(verbose) and not sys.stdout.isatty()
    with Progress(disable=not verbose or lines, transient=False) as bar:
        task_id = bar.add_task(label, total=n_trials * len(cols))
        for i in range(n_trials):
            trial = None
            for col in cols:
                path = None if records_dir is None else (
                    Path(records_dir) / f"trial-{i:03d}-{col.name.replace(' ', '_')}.json")
                rec = None if path is None else cached_json(path, ("trial", "column"))
                if rec is None:
                    bar.update(task_id, description=f"{label}: trial {i + 1}/{n_trials} {col.name}")
                    if trial is None:
                        trial = make_trial(i)
                    t1 = time.perf_counter()
                    rec = run_trial(trial, col)
                    if path is not None:
                        atomic_write_json(path, clean(rec))
                    if lines:
                        print(f"{label}: trial {i + 1}/{n_trials} {col.name} done in "
                              f"{time.perf_counter() - t1:.1f} s", flush=True)
                records.append(rec)
                bar.advance(task_id)
    return records, time.perf_counter() - t0


def summarise(columns: Sequence[str], records: Sequence[dict[str, Any]], metrics: Metrics,
              thesis: dict[str, dict[str, float | None]]) -> dict[str, dict[str, dict[str, float | None]]]:
    """``summary[column][metric] = {"mean", "sd", "thesis"}``: sd with ddof=1 when there are
    >= 2 trials; mean and sd None where any record leaves the metric undefined (None)."""
    summary: dict[str, dict[str, dict[str, float | None]]] = {}
    for name in columns:
        rows = [r for r in records if r["column"] == name]
        summary[name] = {}
        for key, _ in metrics:
            vals = [r[key] for r in rows]
            ref = thesis.get(name, {}).get(key)
            if any(x is None for x in vals):
                summary[name][key] = {"mean": None, "sd": None, "thesis": ref}
                continue
            arr = np.asarray(vals, dtype=np.float64)
            summary[name][key] = {"mean": float(arr.mean()),
                                  "sd": float(arr.std(ddof=1)) if arr.size > 1 else 0.0,
                                  "thesis": ref}
    return summary


def _cell(v: Any) -> Any:
    return "" if v is None else (repr(v) if isinstance(v, float) else v)


def summary_csv(summary: dict[str, dict[str, dict[str, Any]]], columns: Sequence[str],
                metrics: Metrics, n_trials: int) -> str:
    """One row per (metric, column): mean, sd, n_trials, thesis (empty where undefined)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "column", "mean", "sd", "n_trials", "thesis"])
    for key, _ in metrics:
        for name in columns:
            c = summary[name][key]
            w.writerow([key, name, _cell(c["mean"]), _cell(c["sd"]), n_trials, _cell(c["thesis"])])
    return buf.getvalue()


def trials_csv(records: Sequence[dict[str, Any]], metrics: Metrics, extra: Sequence[str]) -> str:
    """One row per record: trial, column, the metrics, then the ``extra`` keys."""
    keys = ["trial", "column"] + [k for k, _ in metrics] + list(extra)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for r in records:
        w.writerow([_cell(r[k]) for k in keys])
    return buf.getvalue()


def write_results(out: str | Path, slug: str, result_dict: dict[str, Any], summary: str,
                  trials: str) -> dict[str, Path]:
    """``<slug>.json``, ``<slug>.csv`` (summary) and ``trials.csv`` into ``out``, each
    atomically."""
    out = Path(out)
    text = json.dumps(result_dict, indent=2, sort_keys=True, allow_nan=False) + "\n"
    return {
        "json": atomic_write_text(out / f"{slug}.json", text),
        "csv": atomic_write_text(out / f"{slug}.csv", summary),
        "trials": atomic_write_text(out / "trials.csv", trials),
    }


def print_table(table: Any, console: Any = None, min_width: int = 100) -> None:
    """Print a rich ``table`` on ``console`` (default: a console at least ``min_width`` wide)."""
    from rich.console import Console

    if console is None:
        console = Console()
        console = Console(width=max(console.width, min_width))
    console.print(table)


# Files a run writes before (or besides) any result: a folder holding only these never
# produced anything, so another configuration may take it over.
_BOOKKEEPING = frozenset({"config.json", "log.txt", "report.html"})


def config_differences(old: dict[str, Any], new: dict[str, Any], *, limit: int = 4) -> str:
    """What differs between two configurations, as ``key: old -> new`` (first ``limit``)."""
    def short(v: Any) -> str:
        text = json.dumps(v, sort_keys=True)
        return text if len(text) <= 40 else text[:37] + "..."

    keys = sorted(set(old) | set(new))
    diffs = []
    for k in keys:
        a, b = old.get(k, "<absent>"), new.get(k, "<absent>")
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):  # e.g. the inputs' digests
            inner = config_differences(a, b, limit=limit)
            diffs.append(f"{k}.{inner}" if inner.count(":") == 1 else f"{k} ({inner})")
        else:
            diffs.append(f"{k}: {short(a)} before, {short(b)} now")
    more = f" and {len(diffs) - limit} more" if len(diffs) > limit else ""
    return "; ".join(diffs[:limit]) + more


def _has_results(out: Path) -> bool:
    return any(p.name not in _BOOKKEEPING for p in out.iterdir())


def open_run_folder(out: str | Path, identity: dict[str, Any], config: dict[str, Any], *,
                    ignore: Sequence[str] = ("workers",)) -> Path:
    """Check the run folder ``out`` before any work and write its ``config.json`` (a new
    run) or check it against ``identity`` (a resumed one: the same settings but those in
    ``ignore``, by default ``workers``).

    A folder of another configuration is refused with what differs, unless the run there
    never produced a result (it failed before its first one: only ``config.json`` and
    ``log.txt``); such a folder is taken over, with a line in ``log.txt``."""
    out = check_output_dir(out, "out")
    cfg_path = out / "config.json"
    if cfg_path.exists():
        old = read_json(cfg_path)
        if not isinstance(old, dict):
            raise InvalidDataError(f"{cfg_path}: holds {type(old).__name__}, not a run's "
                                   "configuration; use a new folder or delete it")
        for k in ignore:
            old.pop(k, None)
        new = json.loads(json.dumps(identity))
        if old != new:
            diff = config_differences(old, new)
            if _has_results(out):
                raise InvalidConfigError(
                    f"out: {str(out)!r} holds a run with another configuration ({diff}); "
                    "use a new folder or delete it")
            append_log_line(out / "log.txt", f"restarted: the earlier run here produced no result; "
                           f"configuration changed ({diff})")
            atomic_write_json(cfg_path, config)
    else:
        atomic_write_json(cfg_path, config)
    return out


def cached_json(path: Path, keys: Sequence[str] = (), *, warn: bool = True) -> Any | None:
    """What an earlier run wrote at ``path`` (a JSON object with ``keys``), or None when the
    file is absent, unreadable or incomplete; such a file is recomputed by the caller
    (``warn``: say so on stderr)."""
    import warnings

    if not path.exists():
        return None
    try:
        doc = read_json(path)
        if not isinstance(doc, dict) or any(k not in doc for k in keys):
            raise InvalidDataError(f"{path}: incomplete (expected an object with "
                                   f"{', '.join(keys) or 'fields'})")
    except InvalidDataError as exc:
        if warn:
            warnings.warn(f"{exc}; recomputing it", RuntimeWarning, stacklevel=2)
        return None
    return doc
