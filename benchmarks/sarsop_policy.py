"""SARSOP's output, read and used on our models: its bounds table (``pomdpsol``'s progress
rows) and its alpha-vector policy file, simulated closed loop on our model (the true state
stepped by the model's own ``step``, the belief updated exactly over the exported tables).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

# A progress row of pomdpsol: time, trials, backups, lower bound, upper bound, precision,
# alphas, beliefs.
ROW = re.compile(r"^\s*([0-9.]+)\s+(\d+)\s+(\d+)\s+(-?[0-9.e+-]+)\s+(-?[0-9.e+-]+)\s+"
                 r"([0-9.e+-]+)\s+(\d+)\s+(\d+)\s*$")


def read_bounds(text: str) -> dict:
    """The last progress row of a ``pomdpsol`` run: bounds at the initial belief."""
    rows = [m.groups() for m in map(ROW.match, text.splitlines()) if m]
    if not rows:
        raise ValueError("no progress row in pomdpsol's output:\n" + text[-2000:])
    t, trials, backups, lb, ub, prec, alphas, beliefs = rows[-1]
    return dict(time_s=float(t), trials=int(trials), lower=float(lb), upper=float(ub),
                precision=float(prec), alphas=int(alphas), beliefs=int(beliefs))


def read_policy(path, num_states: int) -> tuple[np.ndarray, np.ndarray]:
    """``(alphas (n, S), actions (n,))`` of a SARSOP policy file (dense or sparse vectors)."""
    root = ET.parse(path).getroot()
    av = root.find("AlphaVector")
    vecs, acts = [], []
    for v in av:
        a = int(v.get("action"))
        if v.tag == "Vector":
            x = np.array(v.text.split(), dtype=float)
        elif v.tag == "SparseVector":
            x = np.zeros(num_states)
            for e in v.iter("Entry"):
                i, val = e.text.split()
                x[int(i)] = float(val)
        else:
            continue
        if x.shape != (num_states,):
            raise ValueError(f"{path}: a vector of length {x.size}, expected {num_states}")
        vecs.append(x)
        acts.append(a)
    return np.array(vecs), np.array(acts)


def simulate(model, tables, alphas, actions, *, episodes: int, max_steps: int,
             seed: int) -> np.ndarray:
    """Discounted returns of the alpha-vector policy on ``model`` (module docs). With a
    mixed-observability model the initial belief is conditioned on the start state's
    observed part, as our planner's initial belief is."""
    S, A, _ = tables.sizes
    T = [tables.T[a::A].tocsr() for a in range(A)]  # rows s, for action a
    Oa = [tables.O[a * S:(a + 1) * S].tocsc() for a in range(A)]  # (S, O) per action
    H = model.num_hidden
    rng = np.random.default_rng(seed)
    gamma = model.discount
    out = np.empty(episodes)
    cdf = np.cumsum(tables.b0)
    for ep in range(episodes):
        s = int(min(np.searchsorted(cdf, rng.random() * cdf[-1], side="right"), S - 1))
        b = tables.b0.copy()
        if H:
            keep = (np.arange(S) // H) == (s // H)
            b = np.where(keep, b, 0.0)
        b /= b.sum()
        total, disc = 0.0, 1.0
        for _ in range(max_steps):
            a = int(actions[int(np.argmax(alphas @ b))])
            nxt, obs, r, term = model.step(s, a, float(rng.random()))
            total += disc * r
            disc *= gamma
            if term:
                break
            pred = T[a].T @ b  # Pr(s2 | b, a)
            like = Oa[a][:, [int(obs)]].toarray()[:, 0]
            b = pred * like
            z = b.sum()
            if z <= 0:
                raise ValueError(f"the observation {obs} has probability 0 under the "
                                 "exported tables: they are not the model's")
            b /= z
            s = int(nxt)
        out[ep] = total
    return out
