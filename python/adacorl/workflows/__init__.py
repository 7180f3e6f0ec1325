"""The product's workflows, each writing a resumable run folder: learn an AMM from traces,
simulate a robot planning with it, plan one decision (what ``adacorl learn`` / ``simulate``
/ ``plan`` run)."""

from .learn import LearnConfig, LearnResult, learn
from .simulate import SimulateConfig, plan_once, simulate
from .tasks import BUILTIN_TASKS, resolve_task

__all__ = ["LearnConfig", "LearnResult", "learn", "SimulateConfig", "simulate", "plan_once",
           "BUILTIN_TASKS", "resolve_task"]
