"""Labelling curves of the active-learning experiment (:mod:`adacorl.experiments.
active_learning`): wKL(T_x) and Hamming (test) against the labels given, one panel per
(domain, unit, metric), one line per acquisition (mean over seeds, a band of +- one sd),
the fully supervised figure as a dashed line; and their section of the HTML report."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["curves_figure", "add_to_report"]

_SHOWN = (("wkl_T_x", "wKL(T_x)"), ("hamming_test", "Hamming (test)"))


def curves_figure(summary: dict[str, Any]):
    """A matplotlib Figure of every curve of ``summary`` (the experiment's ``summary``)."""
    panels = [(d, u) for d, dv in summary.items() for u in dv["units"]]
    n = max(1, len(panels))
    fig, axes = plt.subplots(n, len(_SHOWN), figsize=(4.2 * len(_SHOWN), 2.8 * n),
                             squeeze=False)
    for row, (domain, unit) in enumerate(panels):
        d = summary[domain]
        for col, (key, label) in enumerate(_SHOWN):
            ax = axes[row, col]
            for acq, v in d["units"][unit].items():
                c = v["curve"]
                x, y, sd = (np.asarray(c[k], dtype=float) for k in ("x", key, key + "_sd"))
                style = dict(ls="--", color="0.4") if acq == "random" else {}
                line, = ax.plot(x, y, marker="o", ms=3, label=acq, **style)
                ax.fill_between(x, y - sd, y + sd, alpha=0.15, color=line.get_color())
            ax.axhline(d["sup"][key], color="k", lw=0.8, ls=":", label="Sup")
            ax.set_title(f"{domain}, {unit}s", fontsize=9)
            ax.set_xlabel("labelled traces" if unit == "trace" else "labelled steps")
            ax.set_ylabel(label)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def add_to_report(report, run) -> None:
    """The curves and the labels-to-reach table of ``run/active-learning.json``."""
    import json

    from ..experiments.active_learning import reach_cell

    path = run / "active-learning.json"
    if not path.is_file():
        report.text("active learning: no active-learning.json yet (the run has not finished)",
                    note=True)
        return
    result = json.loads(path.read_text(encoding="utf-8"))
    summary = result["summary"]
    report.heading("Labelling curves").figure(
        curves_figure(summary),
        caption="mean over seeds (band: +- 1 sd); dotted: fully supervised")
    rows = []
    for domain, d in summary.items():
        for unit, u in d["units"].items():
            for acq, v in u.items():
                row = {"domain": domain, "unit": unit, "acquisition": acq,
                       "seeds": v["n_seeds"]}
                for k in v["labels_to_reach"]:
                    row[f"{k} (labels to 10 % of Sup)"] = reach_cell(v, k)
                rows.append(row)
    report.table(rows)
    report.text(f"goal: {result.get('goal', '')}; commit {result.get('commit')}, machine "
                f"{result.get('machine')}, job time {result.get('job_seconds', 0):.0f} s",
                note=True)
