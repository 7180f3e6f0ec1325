"""The human's side of closed-loop episodes as a Minari dataset (offline RL / imitation).

Each :class:`adacorl.sim.EpisodeRecord` becomes one Minari episode seen from the human:
observations the task state ``(s_H, s_R, s_E)`` (``MultiDiscrete``, ``steps + 1`` of them),
actions the human's (``Discrete(A_H)``), rewards the team's, ``terminations`` set on the
last step of an episode that finished the task and ``truncations`` on one that ran out of
steps; ``infos["latent"]``, shape ``(steps + 1, 1)``, holds the human's true intent per
observation (the label a learner of the human's model would recover; a column, since
Minari's Arrow format stores per-step infos as arrays). Datasets are written in Minari's Arrow format
under ``root`` (Minari's ``MINARI_DATASETS_PATH``).
"""

from __future__ import annotations

import os
import re
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InvalidConfigError, InvalidDataError, InvalidModelError
from ..task import Task

__all__ = ["export_minari"]


@contextmanager
def _datasets_path(root: Path):
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def export_minari(records: Sequence, task: Task, dataset_id: str, root: str | Path, *,
                  author: str | None = None, description: str | None = None):
    """Write ``records`` as the Minari dataset ``dataset_id`` (e.g. ``"kitchen/human-v0"``)
    under ``root``; returns the ``MinariDataset``. An existing dataset of that id is an
    error (Minari never overwrites)."""
    import minari
    from gymnasium import spaces
    from minari.data_collector import EpisodeBuffer

    if not isinstance(task, Task):
        raise InvalidModelError(f"task: expected an adacorl.task.Task, got {type(task).__name__}")
    if not isinstance(dataset_id, str) or not re.fullmatch(r"[\w/.-]+-v\d+", dataset_id):
        raise InvalidConfigError(f"dataset_id: expected a Minari id like 'kitchen/human-v0', "
                                 f"got {dataset_id!r}")
    records = list(records)
    if not records:
        raise InvalidDataError("records: no episode given")
    SH, SR, SE = task.sizes
    AH = task.n_actions[0]
    buffers = []
    for i, rec in enumerate(records):
        n = int(np.asarray(rec.reward).shape[0])
        obs = np.stack([np.asarray(rec.human), np.asarray(rec.robot), np.asarray(rec.env)],
                       axis=1).astype(np.int64)
        if obs.shape[0] != n + 1 or n == 0:
            raise InvalidDataError(f"records[{i}]: expected steps + 1 = {n + 1} states, got "
                                   f"{obs.shape[0]}")
        if (obs < 0).any() or (obs >= np.array([SH, SR, SE])).any():
            raise InvalidDataError(f"records[{i}]: states outside the task's sizes {(SH, SR, SE)}")
        acts = np.asarray(rec.human_action, dtype=np.int64)
        if acts.shape != (n,) or (acts < 0).any() or (acts >= AH).any():
            raise InvalidDataError(f"records[{i}]: human_action must hold {n} actions in [0, {AH})")
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        (term if bool(rec.done) else trunc)[-1] = True
        buffers.append(EpisodeBuffer(
            id=i, observations=list(obs), actions=list(acts),
            rewards=list(np.asarray(rec.reward, dtype=np.float64)),
            terminations=list(term), truncations=list(trunc),
            infos={"latent": np.asarray(rec.latent, dtype=np.int64)[:, None]}))
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    with _datasets_path(root), warnings.catch_warnings():
        # Minari warns about every metadata field left empty (permalink, e-mail, ...).
        warnings.filterwarnings("ignore", category=UserWarning, module=r"minari\.")
        return minari.create_dataset_from_buffers(
            dataset_id, buffers,
            observation_space=spaces.MultiDiscrete(np.array([SH, SR, SE], dtype=np.int64)),
            action_space=spaces.Discrete(AH), algorithm_name="adacorl simulated human",
            author=author, description=description or f"the human's side of {task.name}",
            data_format="arrow")
