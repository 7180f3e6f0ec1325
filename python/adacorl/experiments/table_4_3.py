"""Thesis Table 4.3: nonparametric AMM learning in the Highway domain (Sec. 4.9.2).

As Table 4.2 (five training and five test traces a trial, 25 trials, change-points on two
traces with ``p_c = 0.9``) with the police car of :mod:`adacorl.domains.highway`: 200
observable states, traces of 40 steps. The global input, which the thesis does not spell out
for this domain, follows Line World's ("a region where the agent does not switch"): per trial,
one randomly chosen half of the road -- the left shoulder and lane 1, or lane 2 and the right
shoulder -- on whose rows the mode never switches (no race in sight, no car caught;
:meth:`adacorl.domains.highway.Highway.no_switch_mask`), given to the hybrid columns as C4
constraints on ``T_x``. VI runs until the ELBO converges unless ``max_iter`` caps it.
The stick weights ``beta`` are held at their GEM mean (``beta="prior-mean"``), not learned:
with the point estimate ``beta*`` every iAMM column loses its second mode or keeps all five
slots, whatever the inputs (:data:`adacorl.experiments.nonparametric.BETAS` says why;
``beta="learned"`` runs Algorithm 4.1's ``beta*`` as Table 4.2 does).
Machinery: :mod:`adacorl.experiments.nonparametric`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..domains.highway import Highway
from . import nonparametric as npx

__all__ = ["THESIS_TABLE_4_3", "DOMAIN", "DEFAULT_BETA", "ROAD_HALVES", "run"]

# Unhelkar (2020), "Effective Information Sharing for Human-Robot Collaboration", MIT PhD
# thesis, Table 4.3 (Highway, mean of 25 trials); None = undefined ("-").
THESIS_TABLE_4_3: dict[str, dict[str, float | None]] = {
    "MaxEnt": {"hamming_train": None, "hamming_test": None, "wkl_T_x": None,
               "wkl_pi": 1.04, "wkl_b_x": None},
    "Unsup": {"hamming_train": 0.56, "hamming_test": 0.63, "wkl_T_x": 2.11,
              "wkl_pi": 0.48, "wkl_b_x": 1.67},
    "Semi-Sup": {"hamming_train": 0.36, "hamming_test": 0.44, "wkl_T_x": 1.12,
                 "wkl_pi": 0.38, "wkl_b_x": 1.75},
    "Hybrid Unsup": {"hamming_train": 0.48, "hamming_test": 0.55, "wkl_T_x": 1.03,
                     "wkl_pi": 0.38, "wkl_b_x": 1.50},
    "Hybrid Semi-Sup": {"hamming_train": 0.35, "hamming_test": 0.42, "wkl_T_x": 0.64,
                        "wkl_pi": 0.33, "wkl_b_x": 1.58},
}


DEFAULT_BETA = "prior-mean"
"""Table 4.3's ``beta`` (module doc); Table 4.2 keeps ``"learned"``."""

ROAD_HALVES = ((0, 1), (2, 3))
"""Police positions of each half of the road (shoulder and lane) a global input may cover."""


def _no_switch_rows(domain: Highway, rng: np.random.Generator) -> np.ndarray:
    half = ROAD_HALVES[int(rng.integers(len(ROAD_HALVES)))]
    p = domain.decode(np.arange(domain.n_states))[0]
    return domain.no_switch_mask() & np.isin(p, half)[:, None]


DOMAIN = npx.Domain("Highway", Highway, THESIS_TABLE_4_3, _no_switch_rows,
                    "Unhelkar (2020), MIT PhD thesis, Sec. 4.9.2, Table 4.3")


def run(n_trials: int = 25, seed: int = 0, *, columns=None, out=None, verbose: int = 0,
        workers: int = 1, scheduler: str | None = None, **config: Any) -> npx.TableResult:
    """Run Table 4.3; ``config`` as for :func:`adacorl.experiments.table_4_2.run`
    (``max_iter=None``, the default: VI until the relative ELBO change is below ``tol``),
    except that ``beta`` defaults to ``"prior-mean"`` (module doc)."""
    config.setdefault("beta", DEFAULT_BETA)
    cfg = npx.Config(table="table-4.3", n_trials=n_trials, seed=seed, **config)
    return npx.run(DOMAIN, cfg, columns=columns, out=out, verbose=verbose, workers=workers,
                   scheduler=scheduler)
