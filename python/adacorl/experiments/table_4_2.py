"""Thesis Table 4.2: nonparametric AMM learning in Line World (Sec. 4.9.2).

Five training traces of 20 steps and five test traces per trial, 25 trials; change-points on
2 traces with ``p_c = 0.9``; the global input is a randomly chosen region of the grid where
the agent does not switch its goal (:meth:`adacorl.domains.line_world.LineWorld.
random_no_switch_region`), given to the hybrid columns as C4 constraints on ``T_x``.
Machinery: :mod:`adacorl.experiments.nonparametric`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..domains.line_world import LineWorld
from . import nonparametric as npx

__all__ = ["THESIS_TABLE_4_2", "DOMAIN", "run"]

# Unhelkar (2020), "Effective Information Sharing for Human-Robot Collaboration", MIT PhD
# thesis, Table 4.2 (Line World, mean of 25 trials); None = undefined ("-").
THESIS_TABLE_4_2: dict[str, dict[str, float | None]] = {
    "MaxEnt": {"hamming_train": None, "hamming_test": None, "wkl_T_x": None,
               "wkl_pi": 1.08, "wkl_b_x": None},
    "Unsup": {"hamming_train": 0.51, "hamming_test": 0.53, "wkl_T_x": 2.01,
              "wkl_pi": 0.77, "wkl_b_x": 0.85},
    "Semi-Sup": {"hamming_train": 0.39, "hamming_test": 0.40, "wkl_T_x": 1.38,
                 "wkl_pi": 0.56, "wkl_b_x": 0.87},
    "Hybrid Unsup": {"hamming_train": 0.30, "hamming_test": 0.30, "wkl_T_x": 0.98,
                     "wkl_pi": 0.41, "wkl_b_x": 0.53},
    "Hybrid Semi-Sup": {"hamming_train": 0.13, "hamming_test": 0.14, "wkl_T_x": 0.43,
                        "wkl_pi": 0.19, "wkl_b_x": 0.51},
}


def _no_switch_rows(domain: LineWorld, rng: np.random.Generator) -> np.ndarray:
    return domain.no_switch_mask(domain.random_no_switch_region(rng))


DOMAIN = npx.Domain("Line World", LineWorld, THESIS_TABLE_4_2, _no_switch_rows,
                    "Unhelkar (2020), MIT PhD thesis, Sec. 4.9.2, Table 4.2")


def run(n_trials: int = 25, seed: int = 0, *, columns=None, out=None, verbose: int = 0,
        workers: int = 1, scheduler: str | None = None, **config: Any) -> npx.TableResult:
    """Run Table 4.2; ``config`` holds the other :class:`~adacorl.experiments.nonparametric.
    Config` fields (``truncation``, ``max_iter``, ``tol``, ``n_init``, ...). By default
    (``max_iter=None``) VI runs until the relative ELBO change falls below ``tol`` (1e-6), as
    the thesis does; ``max_iter=50`` gives the capped runs of earlier versions."""
    cfg = npx.Config(table="table-4.2", n_trials=n_trials, seed=seed, **config)
    return npx.run(DOMAIN, cfg, columns=columns, out=out, verbose=verbose, workers=workers,
                   scheduler=scheduler)
