"""Thesis Table 5.2: the handover task in closed loop (Sec. 5.6.3).

As Table 5.1 (:mod:`adacorl.experiments.table_5_1`) on the handover task: the robot hands
the missing ingredient over where and when the human will be, three times an episode; half
of the test traces follow intent sequences absent from training. Columns: wKL of ``T_x``
and ``pi_H``, reward (-1 a step, -10 a step in the safety radius, +20 a handover: the
thesis's measure) and completed handovers.
"""

from __future__ import annotations

from pathlib import Path

from .closed_loop import Config, ClosedLoopResult, run as run_closed_loop

__all__ = ["THESIS_TABLE_5_2", "run"]

# Unhelkar (2020), MIT PhD thesis, Table 5.2 (simulation, 32 episodes, best of 10 models).
THESIS_TABLE_5_2: dict[str, dict[str, float]] = {
    "Hand-crafted": {"wkl_T_x": 0.0, "wkl_pi": 0.0, "reward": -163.8, "reward_se": 3.0,
                     "metric": 2.0},
    "Supervised": {"wkl_T_x": 0.066, "wkl_pi": 0.051, "reward": -174.1, "reward_se": 5.4,
                   "metric": 1.4},
    "Hybrid-A": {"wkl_T_x": 0.035, "wkl_pi": 0.055, "reward": -174.4, "reward_se": 2.6,
                 "metric": 1.5},
    "Hybrid-B": {"wkl_T_x": 0.030, "wkl_pi": 0.052, "reward": -168.4, "reward_se": 3.0,
                 "metric": 1.7},
}


def run(config: Config | None = None, out: str | Path = "results/table-5.2",
        verbose: int = 1, scheduler: str | None = None) -> ClosedLoopResult:
    """Reproduce Table 5.2 into the run folder ``out`` (resumes an interrupted run)."""
    config = config or Config(domain="handover")
    return run_closed_loop(config, out, slug="table-5.2", metric="handovers",
                           metric_name="handovers", thesis=THESIS_TABLE_5_2, verbose=verbose,
                           scheduler=scheduler)
