"""``adacorl study analyze``: the thesis's tables from a study's database (Sec. 5.6.4 and
6.11.2): objective measures (Table 6.1: reward, task time, robot messages; Table 5.4:
reward, handovers) as mean +- s.e. over participants, each participant's value the mean of
their repetitions (the training trial left out); the Likert items (Tables 5.5 / 6.2) as
medians. The Friedman test over conditions (three or more), then Wilcoxon signed-rank
tests of the last condition (the thesis's proposed robot) against each other one, over the
participants who finished every condition.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass

import numpy as np

from .db import Database
from .export import episode_rows
from .studyfile import Study

__all__ = ["analyze", "Analysis"]


def _tests(per: dict[str, np.ndarray], names: list[str]) -> dict:
    from scipy import stats

    out: dict = {"friedman": None, "wilcoxon": {}}
    n = len(next(iter(per.values()))) if per else 0
    if n >= 2 and len(names) >= 3:
        try:
            chi2, p = stats.friedmanchisquare(*[per[c] for c in names])
            out["friedman"] = {"chi2": float(chi2), "p": float(p)}
        except ValueError:
            pass
    if n >= 1 and len(names) >= 2:
        last = names[-1]
        for other in names[:-1]:
            d = per[last] - per[other]
            out["wilcoxon"][f"{last} vs {other}"] = float(
                stats.wilcoxon(per[last], per[other]).pvalue) if np.any(d != 0) else 1.0
    return out


@dataclass
class Analysis:
    study: Study
    participants: int
    objective: dict  # measure -> condition -> (mean, se)
    objective_tests: dict
    subjective: dict  # item -> condition -> median
    subjective_tests: dict

    def measures(self) -> list[tuple[str, str]]:
        if self.study.task == "handover":
            return [("reward", "Reward"), ("handovers", "Handovers")]
        return [("reward", "Reward"), ("time_s", "Task time (s)"),
                ("messages", "Number of robot comm.")]

    @property
    def titles(self) -> tuple[str, str]:
        if self.study.task == "handover":
            return ("Table 5.4 (objective)", "Table 5.5 (subjective, medians)")
        return ("Table 6.1 (objective)", "Table 6.2 (subjective, medians)")

    def _p(self, t: dict) -> str:
        f = t.get("friedman")
        s = "Friedman: " + ("n/a" if f is None else f"chi2 = {f['chi2']:.2f}, p = {f['p']:.3g}")
        for k, v in t.get("wilcoxon", {}).items():
            s += f"; Wilcoxon {k}: p = {v:.3g}"
        return s

    def text(self) -> str:
        conds = [c.name for c in self.study.conditions]
        lines = [f"{self.study.name}: {self.participants} participants who finished every "
                 "condition", "", self.titles[0]]
        w = max(len(c) for c in conds) + 2
        head = "".ljust(26) + "".join(c.rjust(max(w, 18)) for c in conds)
        lines.append(head)
        for key, label in self.measures():
            row = label.ljust(26)
            for c in conds:
                m, se = self.objective[key][c]
                row += f"{m:.1f} ± {se:.1f}".rjust(max(w, 18))
            lines.append(row)
            lines.append("  " + self._p(self.objective_tests[key]))
        lines += ["", self.titles[1], "".ljust(8) + "".join(c.rjust(max(w, 14)) for c in conds)]
        for it in self.study.items:
            row = it.id.ljust(8)
            for c in conds:
                v = self.subjective[it.id][c]
                row += ("-" if v is None or math.isnan(v) else f"{v:g}").rjust(max(w, 14))
            lines.append(row + "   " + it.text)
            lines.append("  " + self._p(self.subjective_tests[it.id]))
        return "\n".join(lines) + "\n"

    def html(self) -> str:
        conds = [c.name for c in self.study.conditions]
        e = html.escape
        th = "".join(f"<th>{e(c)}</th>" for c in conds)
        obj = "".join(
            f"<tr><td>{e(label)}</td>" + "".join(
                f"<td>{self.objective[k][c][0]:.1f} ± {self.objective[k][c][1]:.1f}</td>"
                for c in conds) + f"<td>{e(self._p(self.objective_tests[k]))}</td></tr>"
            for k, label in self.measures())
        sub = "".join(
            f"<tr><td>{e(it.id)}</td><td>{e(it.text)}</td>" + "".join(
                "<td>" + ("-" if self.subjective[it.id][c] is None or
                          math.isnan(self.subjective[it.id][c])
                          else f"{self.subjective[it.id][c]:g}") + "</td>" for c in conds)
            + f"<td>{e(self._p(self.subjective_tests[it.id]))}</td></tr>"
            for it in self.study.items)
        return (f"<!doctype html><html><head><meta charset='utf-8'><title>{e(self.study.name)}"
                "</title><style>body{font-family:sans-serif}td,th{padding:3px 8px;"
                "border-bottom:1px solid #ddd}</style></head><body>"
                f"<h1>{e(self.study.name)}</h1><p>{self.participants} participants</p>"
                f"<h2>{e(self.titles[0])}</h2><table><tr><th></th>{th}<th>tests</th></tr>"
                f"{obj}</table><h2>{e(self.titles[1])}</h2><table><tr><th></th><th></th>{th}"
                f"<th>tests</th></tr>{sub}</table></body></html>\n")

    def to_dict(self) -> dict:
        return {"participants": self.participants, "objective": self.objective,
                "objective_tests": self.objective_tests, "subjective": self.subjective,
                "subjective_tests": self.subjective_tests}


def analyze(db: Database, study: Study) -> Analysis:
    conds = [c.name for c in study.conditions]
    eps = [r for r in episode_rows(db, study) if not r["training"]]
    by: dict = {}
    for r in eps:
        by.setdefault(r["participant"], {}).setdefault(r["condition"], []).append(r)
    likert: dict = {}
    who = {row.id: i + 1 for i, row in enumerate(db.table("sessions"))}
    for r in db.table("responses"):
        if r.kind == "likert":
            likert.setdefault(who[r.session_id], {}).setdefault(r.condition, {})[r.item] = \
                json.loads(r.value)
    complete = sorted(p for p, d in by.items() if all(c in d for c in conds))
    objective, otests = {}, {}
    keys = ["reward", "handovers"] if study.task == "handover" else ["reward", "time_s",
                                                                     "messages"]
    for k in keys:
        per = {c: np.array([np.mean([e[k] for e in by[p][c]]) for p in complete])
               for c in conds}
        objective[k] = {c: (float(v.mean()) if v.size else float("nan"),
                            float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0)
                        for c, v in per.items()}
        otests[k] = _tests(per, conds) if complete else {"friedman": None, "wilcoxon": {}}
    subjective, stests = {}, {}
    rated = sorted(p for p, d in likert.items() if all(c in d for c in conds))
    for it in study.items:
        per = {c: np.array([likert[p][c][it.id] for p in rated], dtype=float) for c in conds}
        subjective[it.id] = {c: float(np.median(v)) if v.size else None for c, v in per.items()}
        stests[it.id] = _tests(per, conds) if rated else {"friedman": None, "wilcoxon": {}}
    return Analysis(study, len(complete), objective, otests, subjective, stests)
