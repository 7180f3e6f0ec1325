"""``adacorl suggest-labels`` and ``adacorl suggest-specs``: active hybrid learning on a
user's traces (docs/active_learning.md).

Both fit the AMM the way ``adacorl learn`` does (same options: labels kept, spec file,
task, tying, init) and then ask the fit:

* :func:`suggest_labels` -- which traces or segments to label next
  (:meth:`adacorl.amm.AMMLearner.suggest`);
* :func:`suggest_specs` -- which PS1 / PS3 statements to confirm
  (:func:`adacorl.amm.active.spec_suggest.suggest_specs`); :func:`accept_specs` writes the
  accepted ones into the spec file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidConfigError
from .learn import parse_labels

__all__ = ["FitOptions", "fit_traces", "suggest_labels", "suggest_specs", "accept_specs",
           "parse_picks"]


@dataclass(frozen=True)
class FitOptions:
    """The fit behind a suggestion (as ``adacorl learn``'s options)."""

    traces: str
    latent: int
    specs: str | None = None
    labels: str = "all"
    task: str | None = None
    tx_depends_on: tuple[str, ...] = ("x", "s", "a")
    init: str = "kmeans"
    max_iter: int = 300
    tol: float = 1e-6
    seed: int = 0


def fit_traces(opts: FitOptions):
    """``(fitted AMMLearner, the traces it saw, latent names of the spec file or None)``."""
    from ..amm.data import read_traces
    from ..amm.learners import AMMLearner
    from ..amm.spec_files import read_spec_file
    from .learn import LearnConfig

    LearnConfig(traces=opts.traces, latent=opts.latent, specs=opts.specs, labels=opts.labels,
                task=opts.task, tx_depends_on=opts.tx_depends_on, init=opts.init,
                max_iter=opts.max_iter, tol=opts.tol, seed=opts.seed)  # checks the options
    specs, names = None, None
    if opts.specs is not None and Path(opts.specs).exists():
        specs = read_spec_file(opts.specs)
        names = _latent_names(opts.specs)
    data = read_traces(opts.traces)
    keep = parse_labels(opts.labels, data.n_traces)
    if keep is not None:
        data = data.keep_labels(keep)
    T_s = None
    if opts.task is not None:
        from .tasks import resolve_task

        task, _ = resolve_task(opts.task)
        T_s = task.human_T_s()
    learner = AMMLearner(opts.latent, constraints=specs, init=opts.init, max_iter=opts.max_iter,
                         tol=opts.tol, tx_depends_on=opts.tx_depends_on,
                         random_state=opts.seed, unlabelled_tail="infer")
    if T_s is not None:
        learner.fit(data, T_s)
    else:
        learner.fit(data, n_states=int(data.s.max()) + 1, n_actions=int(data.a.max()) + 1)
    return learner, data, names


def _latent_names(path: str) -> list[str] | None:
    from ..amm.spec_files import _load

    doc = _load(Path(path))
    names = doc.get("latent") if isinstance(doc, dict) else None
    return list(names) if names else None


def suggest_labels(opts: FitOptions, *, budget: int, unit: str, acquisition: str,
                   segment_length: int = 10, n_samples: int = 64, diversity: float = 0.5,
                   seed: int = 0) -> dict[str, Any]:
    """The fit's suggestion as a JSON-ready dict: ``picked`` rows (rank, trace, first and
    last step within the trace, score) and the fit's summary."""
    from ..amm.active.suggest import suggest  # checks the request before the fit

    learner, data, _ = fit_traces(opts)
    sug = suggest(learner, data, budget, unit, acquisition, segment_length=segment_length,
                  n_samples=n_samples, diversity=diversity, random_state=seed)
    return {"acquisition": acquisition, "unit": unit, "budget": budget,
            "picked": sug.rows(), "n_traces": int(data.n_traces),
            "labelled_steps": int(data.n_labels), "n_iter": int(learner.n_iter_),
            "elbo": float(learner.elbo_[-1])}


def suggest_specs(opts: FitOptions, *, top: int = 10, eps: float = 1e-3):
    """The ranked :class:`~adacorl.amm.active.spec_suggest.SpecSuggestion` list."""
    from ..amm.active.spec_suggest import suggest_specs as ranked

    learner, data, names = fit_traces(opts)
    return ranked(learner, data, top=top, eps=eps, names=names)


def parse_picks(text: str, n: int, name: str = "accept") -> list[int]:
    """``"none"``, ``"all"`` or 1-based ranks such as ``"1,3"`` -> 0-based indices."""
    t = str(text).strip()
    if t == "none":
        return []
    if t == "all":
        return list(range(n))
    try:
        picks = [int(p) for p in t.split(",") if p.strip()]
    except ValueError:
        raise InvalidConfigError(f"{name}: expected 'none', 'all' or ranks such as '1,3', got "
                                 f"{text!r}") from None
    bad = [p for p in picks if not 1 <= p <= n]
    if bad or not picks:
        raise InvalidConfigError(f"{name}: rank {bad[0] if bad else text!r} is outside 1..{n}")
    return sorted({p - 1 for p in picks})


def accept_specs(path: str | Path, suggestions: Sequence[Any], picks: Sequence[int]) -> Path:
    """Write the picked suggestions' statements into the spec file ``path``."""
    from ..amm.active.spec_io import add_specs

    return add_specs(path, [suggestions[i].spec for i in np.asarray(picks, dtype=int)])
