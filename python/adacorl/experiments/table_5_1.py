"""Thesis Table 5.1: the shared-workspace task in closed loop (Sec. 5.6.3).

Hand-crafted, supervised and hybrid (A: PS1-PS3, B: + PS4) human models, each compiled
into the robot's POMDP and planned on with interleaved R-DESPOT at 0.3 s a decision, 32
episodes each against the non-Markovian ground-truth human; the table gives the models'
alignment (wKL of ``T_x`` and ``pi_H``), the reward and the safety-stop steps. The engine
is :mod:`adacorl.experiments.closed_loop`.

Reward columns: ``reward`` is what the planner optimised (-1 a step, -10 a step in the
safety radius, +20 a cup filled); ``team reward`` drops the cup reward, the thesis's
measure (-1 a step until done, collisions penalised), beside the thesis's figure.
"""

from __future__ import annotations

from pathlib import Path

from .closed_loop import Config, ClosedLoopResult, run as run_closed_loop

__all__ = ["THESIS_TABLE_5_1", "run"]

# Unhelkar (2020), MIT PhD thesis, Table 5.1 (simulation, 32 episodes, best of 10 models).
THESIS_TABLE_5_1: dict[str, dict[str, float]] = {
    "Hand-crafted": {"wkl_T_x": 0.0, "wkl_pi": 0.0, "reward": -213.8, "reward_se": 22.2,
                     "metric": 0.03},
    "Supervised": {"wkl_T_x": 0.011, "wkl_pi": 0.041, "reward": -223.6, "reward_se": 27.4,
                   "metric": 0.94},
    "Hybrid-A": {"wkl_T_x": 0.014, "wkl_pi": 0.042, "reward": -184.5, "reward_se": 23.1,
                 "metric": 0.09},
    "Hybrid-B": {"wkl_T_x": 0.015, "wkl_pi": 0.042, "reward": -208.9, "reward_se": 25.7,
                 "metric": 0.03},
}


def run(config: Config | None = None, out: str | Path = "results/table-5.1",
        verbose: int = 1, scheduler: str | None = None) -> ClosedLoopResult:
    """Reproduce Table 5.1 into the run folder ``out`` (resumes an interrupted run)."""
    config = config or Config(domain="shared_workspace")
    return run_closed_loop(config, out, slug="table-5.1", metric="safety_stops",
                           metric_name="safety stops", thesis=THESIS_TABLE_5_1, verbose=verbose,
                           scheduler=scheduler)
