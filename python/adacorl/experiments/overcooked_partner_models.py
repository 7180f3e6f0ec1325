"""The models of the Overcooked partner evaluation, one set per kitchen (Carroll et al.
2019's protocol with our learners):

* the **human proxy**: behaviour cloning (:func:`adacorl.baselines.bc.fit_mlp_policy`) on the
  *test* games, the stand-in for a new person;
* the **BC partner**: the same on the *training* games, a robot that imitates people;
* the **AMM** the robot plans against: hybrid learning on the training games (labels on a
  quarter of the traces plus the kitchen's task-order specifications, CVI; as
  ``adacorl evaluate overcooked``'s Hybrid column), over each person's own state with the
  held object (``S = 16 n_cells``), ``T_x`` on ``(x, s, a)``;
* the **BC table** the "planning with the BC model" robot plans against: ``pi(a | s)`` from
  the training counts over the same states (the AMM without its subtask).

Held-out accuracy (top-1) of each cloned net is measured on the other split.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ..baselines.bc import MLPPolicy, fit_mlp_policy
from ..errors import InvalidConfigError
from ..overcooked.agents import HumanModel
from ..overcooked.data import game_rows
from ..overcooked.kitchen import Kitchen

__all__ = ["fit_bc_net", "fit_human_models", "save_models", "load_models"]


def _examples(layout: str, split: str, data_dir, cache_dir):
    k = Kitchen(layout)
    return game_rows(layout, split, data_dir=data_dir, cache_dir=cache_dir).examples(k)


def fit_bc_net(layout: str, role: str, *, seed: int = 0, max_iter: int = 200, data_dir=None,
               cache_dir=None) -> tuple[MLPPolicy, dict[str, Any]]:
    """``role="proxy"``: cloned from the test games, scored on the training games;
    ``role="bc"``: the reverse. Returns the net and its held-out scores."""
    if role not in ("proxy", "bc"):
        raise InvalidConfigError(f"role: expected 'proxy' or 'bc', got {role!r}")
    fit, held = ("test", "train") if role == "proxy" else ("train", "test")
    X, y = _examples(layout, fit, data_dir, cache_dir)
    Xh, yh = _examples(layout, held, data_dir, cache_dir)
    t0 = time.process_time()
    net = fit_mlp_policy(X, y, 6, max_iter=max_iter, random_state=seed)
    freq = np.bincount(y, minlength=6) + 1.0
    freq /= freq.sum()
    info = {f"{role}_fit_split": fit, f"{role}_n_fit": int(len(y)),
            f"{role}_fit_accuracy": net.accuracy(X, y),
            f"{role}_heldout_accuracy": net.accuracy(Xh, yh),
            f"{role}_heldout_loglik": net.log_likelihood(Xh, yh),
            f"{role}_marginal_heldout_loglik": float(np.mean(np.log(freq[yh]))),
            f"{role}_heldout_stay_share": float(np.mean(yh == 4)),
            f"{role}_fit_cpu_s": time.process_time() - t0}
    return net, info


def fit_human_models(layout: str, *, seed: int = 0, labelled_fraction: float = 0.25,
                     max_iter: int = 300, rho: float = 1.0, data_dir=None, cache_dir=None
                     ) -> tuple[HumanModel, HumanModel, dict[str, Any]]:
    """``(amm, bc_table, info)`` from the training games (labels drawn with ``seed``)."""
    from ..datasets.overcooked import load, task_order_specs
    from .overcooked import Config, _labelled, _learner, behaviour_cloning

    lay = load(layout, "train", held_object=True, data_dir=data_dir, cache_dir=cache_dir)
    test = load(layout, "test", held_object=True, data_dir=data_dir, cache_dir=cache_dir)
    cfg = Config(layouts=(layout,), held_object=True, max_iter=max_iter, rho=rho,
                 labelled_fraction=labelled_fraction, seed=seed)
    lab = _labelled(cfg, lay.traces.n_traces, seed)
    learner = _learner(cfg, seed, constraints=task_order_specs(cfg.spec_eps))
    t0 = time.process_time()
    learner.fit(lay.traces.keep_labels(lab), n_states=lay.n_states, n_actions=6)
    fit_s = time.process_time() - t0
    pi = behaviour_cloning(lay.traces, lay.n_states, 6, rho)
    unl = test.traces.without_labels()
    p = learner.predict_action_proba(unl)
    pb = pi[test.traces.s]
    info = {"layout": layout, "n_labelled": int(len(lab)), "n_traces": int(lay.traces.n_traces),
            "amm_fit_cpu_s": fit_s, "amm_n_iter": int(learner.n_iter_),
            "amm_test_loglik": float(learner.score(unl, per_step=True)),
            "amm_test_accuracy": float(np.mean(np.argmax(p, axis=1) == test.traces.a)),
            "bc_table_test_loglik": float(np.mean(np.log(pb[np.arange(len(pb)),
                                                            test.traces.a]))),
            "bc_table_test_accuracy": float(np.mean(np.argmax(pb, axis=1) == test.traces.a))}
    return HumanModel.from_amm(learner.model_, "amm"), HumanModel.from_bc_table(pi), info


def save_models(folder: Path, bc: MLPPolicy, amm: HumanModel, table: HumanModel) -> None:
    from .._io import atomic_write

    folder.mkdir(parents=True, exist_ok=True)
    bc.save(folder / "bc.npz")
    for name, h in (("amm", amm), ("bc_table", table)):
        def write(tmp, h=h):
            with open(tmp, "wb") as f:
                np.savez(f, b_x=h.b_x, T_x=h.T_x, pi=h.pi)

        atomic_write(folder / f"{name}.npz", write, name="out")


def load_models(folder: Path):
    """What :func:`save_models` wrote, or None when any file is missing."""
    names = ("bc.npz", "amm.npz", "bc_table.npz")
    if not all((folder / n).is_file() for n in names):
        return None
    bc = MLPPolicy.load(folder / "bc.npz")
    hs = []
    for name in ("amm", "bc_table"):
        z = np.load(folder / f"{name}.npz", allow_pickle=False)
        hs.append(HumanModel(z["b_x"], z["T_x"], z["pi"], name))
    return bc, hs[0], hs[1]
