"""A session's pages in order (thesis Sec. 5.6.4 / 6.11.1): consent, demographics, the
training trial, then for each condition of the participant's order its repetitions and the
questionnaire, the open questions, and the last page."""

from __future__ import annotations

from dataclasses import dataclass

from .studyfile import Study

__all__ = ["Stage", "stages_of"]


@dataclass(frozen=True)
class Stage:
    kind: str  # consent | demographics | episode | likert | open | done
    condition: str | None = None
    repetition: int = 0  # -1: the training trial
    number: int = 0  # the trial's number as the participant sees it (1-based), 0 for none


def stages_of(study: Study, order: list[str]) -> list[Stage]:
    out = [Stage("consent"), Stage("demographics"),
           Stage("episode", study.training_condition, -1, 0)]
    trial = 0
    for c in order:
        for r in range(study.repetitions):
            trial += 1
            out.append(Stage("episode", c, r, trial))
        out.append(Stage("likert", c))
    out += [Stage("open"), Stage("done")]
    return out
