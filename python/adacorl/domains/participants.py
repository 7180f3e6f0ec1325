"""Simulated study participants who are not the robot's model (thesis Sec. 6.11.1).

The robot of the communication study plans with the interim AMM (learned from traces of
the default sandwich maker, without communication) and the communication spec's compliance
and responses. Each participant here is a different, non-Markovian person drawn from the
documented distributions of :data:`POPULATION`:

* ``speed``: how long each activity takes relative to the default, lognormal (median 1,
  sigma 0.2, clipped to [0.6, 1.6]): people differ by about +-20 % in task tempo;
* ``p_ketchup``: the preferred intent order, the chance of cooking at the ketchup station
  after fetching (Beta(2, 2), mean 0.5: some prefer ketchup, some mustard; the default
  model's 0.5 is the population mean, not each person's);
* ``rationality``: how directly they walk (the softmax's inverse temperature, uniform on
  [2, 5]; the default 3);
* ``p_command``: compliance with "Please make the next sandwich at <station>" where it can
  be followed (at the pantry), Beta(6, 2), mean 0.75 (the spec: 0.8);
* ``p_inform``: compliance with "I am going to pour at cup k", per cup (the context: which
  stations the announcement asks them to keep clear), the participant's mean ~ Beta(5, 3)
  (mean 0.625; the spec: 0.8) and each cup's value that mean +- uniform 0.1, clipped;
* ``p_r``, ``p_t``, ``p_a``: responsivity Beta(9, 1) (mean 0.9), truthfulness of what the
  robot hears Beta(19, 1) (mean 0.95), unprompted tell Beta(1, 99) (mean 0.01) (the spec:
  0.9, 0.9, 0.01);
* ``p_interfere``: how often they head for the robot's next station: with no message in
  effect, finishing at the pantry they go to the mustard cooking station (it blocks cups
  1-3, the most of the robot's cups) with this probability, Beta(2, 8), mean 0.2. The
  participant sees the robot's messages, not its arm (its ``s_A`` is its cell and the
  message in effect), so the station that blocks most cups stands for "the robot's next".

These distributions were fixed before the first run and are not tuned on any result; the
population of a run is drawn from its seed (:func:`draw_population`) and written to the
run folder.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .._validate import positive_int, seed_of

__all__ = ["POPULATION", "ParticipantParams", "draw_population", "participant_human",
           "population_moments"]

#: The documented distributions (name -> (family, parameters, clip)).
POPULATION: dict[str, tuple[str, tuple, tuple]] = {
    "speed": ("lognormal", (0.0, 0.2), (0.6, 1.6)),
    "p_ketchup": ("beta", (2.0, 2.0), (0.0, 1.0)),
    "rationality": ("uniform", (2.0, 5.0), (2.0, 5.0)),
    "p_command": ("beta", (6.0, 2.0), (0.0, 1.0)),
    "p_inform": ("beta", (5.0, 3.0), (0.0, 1.0)),
    "p_r": ("beta", (9.0, 1.0), (0.0, 1.0)),
    "p_t": ("beta", (19.0, 1.0), (0.0, 1.0)),
    "p_a": ("beta", (1.0, 99.0), (0.0, 1.0)),
    "p_interfere": ("beta", (2.0, 8.0), (0.0, 1.0)),
}
#: Each cup's inform compliance: the participant's mean plus uniform(-SPREAD, SPREAD).
INFORM_SPREAD = 0.1


@dataclass(frozen=True)
class ParticipantParams:
    """One participant (module docs); ``p_inform`` has one value per cup."""

    index: int
    speed: float
    p_ketchup: float
    rationality: float
    p_command: float
    p_inform: tuple[float, ...]
    p_r: float
    p_t: float
    p_a: float
    p_interfere: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["p_inform"] = list(self.p_inform)
        return d


def _draw(rng: np.random.Generator, name: str, n: int) -> np.ndarray:
    fam, par, (lo, hi) = POPULATION[name]
    if fam == "lognormal":
        v = rng.lognormal(par[0], par[1], n)
    elif fam == "beta":
        v = rng.beta(par[0], par[1], n)
    else:
        v = rng.uniform(par[0], par[1], n)
    return np.clip(v, lo, hi)


def draw_population(n: int, seed: Any = 0, n_cups: int = 4) -> list[ParticipantParams]:
    """``n`` participants drawn from :data:`POPULATION` with ``seed`` (the same seed, the
    same people)."""
    n = positive_int("n", n)
    n_cups = positive_int("n_cups", n_cups)
    rng = np.random.default_rng(seed_of(seed))
    cols = {name: _draw(rng, name, n) for name in POPULATION}
    spread = rng.uniform(-INFORM_SPREAD, INFORM_SPREAD, (n, n_cups))
    per_cup = np.clip(cols["p_inform"][:, None] + spread, 0.0, 1.0)
    return [ParticipantParams(
        index=i, speed=float(cols["speed"][i]), p_ketchup=float(cols["p_ketchup"][i]),
        rationality=float(cols["rationality"][i]), p_command=float(cols["p_command"][i]),
        p_inform=tuple(float(v) for v in per_cup[i]), p_r=float(cols["p_r"][i]),
        p_t=float(cols["p_t"][i]), p_a=float(cols["p_a"][i]),
        p_interfere=float(cols["p_interfere"][i])) for i in range(n)]


def population_moments(name: str) -> tuple[float, float]:
    """The analytic mean and variance of :data:`POPULATION`'s ``name`` (before clipping;
    the clips cut off less than 0.1 % of the mass), for the tests of the draws."""
    fam, par, _ = POPULATION[name]
    if fam == "lognormal":
        mu, s = par
        mean = float(np.exp(mu + s * s / 2))
        return mean, float((np.exp(s * s) - 1) * np.exp(2 * mu + s * s))
    if fam == "beta":
        a, b = par
        return a / (a + b), a * b / ((a + b) ** 2 * (a + b + 1))
    lo, hi = par
    return (lo + hi) / 2, (hi - lo) ** 2 / 12


def participant_human(kitchen, cm, p: ParticipantParams):
    """The participant ``p`` as a ground-truth simulated human of the communication model
    ``cm`` (:meth:`SharedWorkspace.participant` with this person's numbers)."""
    human = replace(kitchen.human, p_ketchup=p.p_ketchup, rationality=p.rationality)
    return kitchen.participant(cm, speed=p.speed, p_command=p.p_command,
                               p_inform=p.p_inform, p_r=p.p_r, p_t=p.p_t, p_a=p.p_a,
                               p_interfere=p.p_interfere, human=human)
