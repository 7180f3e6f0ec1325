"""Where the robots' planners run: threads of the web server's process (the default: the
planner releases the GIL) or workers of a Dask distributed cluster (one actor per live
game, so the web tier holds no planner and several machines can plan).

Both hand the server a game with the same three blocking calls, each returning plain data:
``plan()``, ``step(human_action, said)`` and ``snapshot()``; the server calls them in its
own threads so that its event loop never waits on a planner.
"""

from __future__ import annotations

import asyncio
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

from .robots import kitchen_of, new_loop
from .studyfile import Study

__all__ = ["GameCore", "LocalPlanners", "DaskPlanners", "cores"]


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover  (not Linux)
        return os.cpu_count() or 1


class GameCore:
    """One episode's closed loop with a person, restored to the committed ``steps``."""

    def __init__(self, study: Study, condition: str, seed: int, max_steps: int,
                 steps: Sequence[dict] = ()):
        self.study = study
        self.condition = study.condition(condition)
        self.loop = new_loop(study, self.condition, seed, max_steps)
        self.loop.restore(steps)
        self._released = False

    def close(self) -> None:
        """The episode ended: its planner serves the next one."""
        from .robots import release_planner

        if not self._released:
            self._released = True
            release_planner(self.study, self.condition, self.loop.policy.planner)

    def initial(self) -> tuple:
        return self.loop.state

    def plan(self) -> dict:
        a = self.loop.plan()
        return {"action": a, "decision_s": self.loop.last_decision_s,
                "trials": self.loop.last_trials}

    def step(self, human_action: int, said) -> dict:
        before = self.loop.state
        planned = self.loop.pending_action
        out = self.loop.step(human_action, said)
        return {"t": self.loop.t - 1, "before": list(before), "state": list(self.loop.state),
                "planned": planned if planned is not None else out.executed,
                "executed": out.executed, "stopped": out.stopped,
                "human_action": out.human_action, "said": out.said, "reward": out.reward,
                "terminal": out.terminal, "done": self.loop.done,
                "message": None if out.message is None else out.message[1],
                "belief": [float(v) for v in self.loop.belief],
                "decision_s": self.loop.last_decision_s, "search_s": self.loop.last_search_s,
                "trials": self.loop.last_trials}

    def snapshot(self) -> dict:
        return {"t": self.loop.t, "state": list(self.loop.state), "done": self.loop.done,
                "stop": self.loop.stop_engaged, "pid": os.getpid()}


class LocalPlanners:
    """Planners as threads of this process."""

    def __init__(self, threads: int):
        self.executor = ThreadPoolExecutor(max(1, threads), thread_name_prefix="planner")

    async def open(self, study: Study, condition: str, seed: int, max_steps: int,
                   steps: Sequence[dict]):
        core = await self.call(GameCore, study, condition, seed, max_steps, list(steps))
        return _LocalGame(self, core)

    async def call(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self.executor, fn, *args)

    def warm(self, study: Study) -> None:
        """Build every condition's robot now (the first participant does not wait)."""
        from .robots import robot_for

        kitchen_of(study)
        for c in study.conditions:
            robot_for(study, c)

    def close(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


class _LocalGame:
    def __init__(self, pool: LocalPlanners, core: GameCore):
        self.pool, self.core = pool, core

    async def plan(self) -> dict:
        return await self.pool.call(self.core.plan)

    async def step(self, a: int, said) -> dict:
        return await self.pool.call(self.core.step, a, said)

    async def snapshot(self) -> dict:
        return self.core.snapshot()

    async def close(self) -> None:
        self.core.close()


class GameActor:
    """A game living on a Dask worker (an actor); its ``plan`` runs in the actor's own
    thread so that many games on one worker plan at once."""

    def __init__(self, study: Study, condition: str, seed: int, max_steps: int, steps):
        self.core = GameCore(study, condition, seed, max_steps, steps)
        self.executor = ThreadPoolExecutor(1)

    async def plan(self) -> dict:
        return await asyncio.get_running_loop().run_in_executor(self.executor, self.core.plan)

    def step(self, a: int, said) -> dict:
        return self.core.step(a, said)

    def snapshot(self) -> dict:
        return self.core.snapshot()

    def close(self) -> None:
        self.core.close()
        self.executor.shutdown(wait=False)


class DaskPlanners:
    """Planners as actors on the workers of a Dask distributed cluster at ``address``
    (``"local:N"`` starts a local cluster of N worker processes)."""

    def __init__(self, address: str):
        from distributed import Client, LocalCluster

        self.cluster = None
        if address.startswith("local:"):
            n = int(address.split(":", 1)[1])
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=max(1, cores() // n),
                                        processes=True, dashboard_address=None)
            address = self.cluster.scheduler_address
        self.client = Client(address)
        self.executor = ThreadPoolExecutor(32, thread_name_prefix="dask-call")
        self.pids: set[int] = set()  # the processes games ran in

    async def call(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self.executor, fn, *args)

    async def open(self, study: Study, condition: str, seed: int, max_steps: int, steps):
        fut = self.client.submit(GameActor, study, condition, seed, max_steps, list(steps),
                                 actor=True)
        actor = await self.call(fut.result)
        game = _DaskGame(self, actor)
        self.pids.add((await game.snapshot())["pid"])
        return game

    def warm(self, study: Study) -> None:
        from .robots import robot_for

        def build(st):
            for c in st.conditions:
                robot_for(st, c)
            return True
        self.client.run(build, study)

    def workers(self) -> list[str]:
        return list(self.client.scheduler_info()["workers"])

    def cores(self) -> int:
        """The cores the cluster's workers offer (their threads)."""
        return sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"]
                   .values())

    def worker_pids(self) -> set[int]:
        return set(self.client.run(os.getpid).values())

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.executor.shutdown(wait=False)


class _DaskGame:
    def __init__(self, pool: DaskPlanners, actor):
        self.pool, self.actor = pool, actor

    async def plan(self) -> dict:
        return await self.pool.call(lambda: self.actor.plan().result())

    async def step(self, a: int, said) -> dict:
        return await self.pool.call(lambda: self.actor.step(a, said).result())

    async def snapshot(self) -> dict:
        return await self.pool.call(lambda: self.actor.snapshot().result())

    async def close(self) -> None:
        await self.pool.call(lambda: self.actor.close().result())
