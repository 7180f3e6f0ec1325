"""Plots of adacorl's results (matplotlib, rendered to SVG for the HTML reports).

Each function takes plain arrays or adacorl objects and returns a matplotlib ``Figure``;
:func:`to_svg` renders one to a self-contained SVG string. Nothing here draws on screen:
the Agg backend is used, so plots work on machines without a display.
"""

from __future__ import annotations

import io
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
# SVG element ids from the content, not a random salt: the same run gives the same page.
matplotlib.rcParams["svg.hashsalt"] = "adacorl"
# Text as text (not glyph paths): the page is smaller, searchable and readable by a screen
# reader, and a label on a plot can be found in the page.
matplotlib.rcParams["svg.fonttype"] = "none"
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..amm.model import AgentMarkovModel  # noqa: E402
from ..errors import InvalidDataError, InvalidModelError  # noqa: E402
from .colors import series_colors  # noqa: E402

__all__ = ["to_svg", "elbo_figure", "parameter_figure", "belief_figure", "reward_figure"]


def to_svg(fig) -> str:
    """``fig`` as an SVG document (text), then closed."""
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})  # reproducible
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg"):]  # drop the XML prolog: the SVG is inlined in HTML


def elbo_figure(elbo: Sequence[float] | Mapping[str, Sequence[float]], *, title: str = "ELBO"):
    """The evidence lower bound per iteration (one curve, or one per named fit)."""
    curves = dict(elbo) if isinstance(elbo, Mapping) else {"fit": elbo}
    fig, ax = plt.subplots(figsize=(6, 3.2))
    colors = series_colors(curves)
    for name, values in curves.items():
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
            raise InvalidDataError(f"elbo[{name!r}]: expected a non-empty 1-D finite sequence, "
                                   f"got shape {v.shape}")
        ax.plot(np.arange(1, v.size + 1), v, marker="." if v.size < 60 else None, label=name,
                color=colors[str(name)])
    ax.set_xlabel("iteration")
    ax.set_ylabel("ELBO (nats)")
    ax.set_title(title)
    if len(curves) > 1:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _mean_rows(a: np.ndarray, axes: tuple[int, ...], weights: np.ndarray | None) -> np.ndarray:
    if weights is None:
        return a.mean(axis=axes)
    w = weights / weights.sum(axis=axes, keepdims=True).clip(min=1e-300)
    return (a * w).sum(axis=axes)


def parameter_figure(learned: AgentMarkovModel, true: AgentMarkovModel | None = None, *,
                     latent_names: Sequence[str] | None = None,
                     action_names: Sequence[str] | None = None,
                     state_weights: np.ndarray | None = None):
    """Heatmaps of the learned ``T_x`` and ``pi`` beside the true ones.

    ``T_x(x' | x)`` is averaged over ``(s, a)`` and ``pi(a | x)`` over ``s``, uniformly or
    with ``state_weights`` of shape ``(K, S)`` (e.g. the data's visit counts), so that a
    model of any size gives one readable panel per parameter.
    """
    models = [("learned", learned)] + ([("true", true)] if true is not None else [])
    for name, m in models:
        if not isinstance(m, AgentMarkovModel):
            raise InvalidModelError(f"{name}: expected an AgentMarkovModel, got "
                                    f"{type(m).__name__}")
    K, S, A = learned.n_latent, learned.n_states, learned.n_actions
    if true is not None and (true.n_latent, true.n_states, true.n_actions) != (K, S, A):
        raise InvalidModelError(f"true: sizes (K, S, A) = {(true.n_latent, true.n_states, true.n_actions)}"
                                f" differ from the learned model's {(K, S, A)}")
    w = None
    if state_weights is not None:
        w = np.asarray(state_weights, dtype=np.float64)
        if w.shape != (K, S) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise InvalidDataError(f"state_weights: expected finite non-negative values of shape "
                                   f"({K}, {S}), got shape {w.shape}")
    xs = list(latent_names) if latent_names is not None else [f"x{k}" for k in range(K)]
    acts = list(action_names) if action_names is not None else [f"a{a}" for a in range(A)]
    fig, axes = plt.subplots(len(models), 2, figsize=(9, 3.2 * len(models)), squeeze=False)
    for row, (name, m) in enumerate(models):
        tx = m.T_x_full()  # (K, S, A, K)
        ws = None if w is None else np.broadcast_to(w[:, :, None, None], tx.shape)
        tx_avg = _mean_rows(tx, (1, 2), ws)
        wp = None if w is None else np.broadcast_to(w[:, :, None], m.pi.shape)
        pi_avg = _mean_rows(m.pi, (1,), wp)
        for col, (mat, xt, label) in enumerate(((tx_avg, xs, "T_x(x' | x)"),
                                                (pi_avg, acts, "pi(a | x)"))):
            ax = axes[row, col]
            im = ax.imshow(mat, vmin=0, vmax=1, cmap="viridis", aspect="auto")
            ax.set_yticks(range(K), xs, fontsize=7)
            ax.set_xticks(range(len(xt)), xt, fontsize=7, rotation=45, ha="right")
            ax.set_title(f"{name}: {label}", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return fig


def belief_figure(belief: np.ndarray, latent: np.ndarray | None = None, *,
                  names: Sequence[str] | None = None, dt: float = 1.0):
    """The robot's belief over the human's latent state per step (stacked), with the true
    latent state marked on top. ``belief`` has shape ``(T, K)``, ``latent`` ``(T,)``."""
    b = np.asarray(belief, dtype=np.float64)
    if b.ndim != 2 or b.shape[0] == 0 or not np.all(np.isfinite(b)):
        raise InvalidDataError(f"belief: expected a finite (T, K) array, got shape {b.shape}")
    T, K = b.shape
    names = list(names) if names is not None else [f"x{k}" for k in range(K)]
    if len(names) != K:
        raise InvalidDataError(f"names: {K} latent states need {K} names, got {len(names)}")
    t = np.arange(T) * dt
    fig, ax = plt.subplots(figsize=(8, 3.2))
    colors = plt.get_cmap("tab10")(np.arange(K) % 10)
    ax.stackplot(t, b.T, labels=names, colors=colors, alpha=0.85)
    if latent is not None:
        x = np.asarray(latent)
        if x.shape != (T,) or (x.size and (x.min() < -1 or x.max() >= K)):
            raise InvalidDataError(f"latent: expected ({T},) indices in [0, {K}), got shape "
                                   f"{x.shape}")
        on = x >= 0
        ax.scatter(t[on], np.full(on.sum(), 1.04), c=colors[x[on]], marker="|", s=40,
                   clip_on=False, label="true")
    ax.set_ylim(0, 1.08)
    ax.set_xlim(t[0], t[-1] if T > 1 else 1)
    ax.set_xlabel("time (s)" if dt != 1.0 else "step")
    ax.set_ylabel("belief")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


def reward_figure(rewards: Mapping[str, Sequence[float]], *, ylabel: str = "reward"):
    """The distribution of episode rewards per approach (box plot with the episodes)."""
    if not rewards:
        raise InvalidDataError("rewards: no approach given")
    names = list(rewards)
    data = []
    for n in names:
        v = np.asarray(rewards[n], dtype=np.float64)
        if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
            raise InvalidDataError(f"rewards[{n!r}]: expected a non-empty 1-D finite sequence")
        data.append(v)
    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 3.2))
    colors = series_colors(names)
    box = ax.boxplot(data, showmeans=True, patch_artist=True)
    for patch, n in zip(box["boxes"], names):
        patch.set_facecolor(colors[str(n)])
        patch.set_alpha(0.35)
        patch.set_gid(f"series:{n}")
    ax.set_xticks(range(1, len(names) + 1), names)
    rng = np.random.default_rng(0)  # jitter only; fixed so reports are reproducible
    for i, (n, v) in enumerate(zip(names, data), start=1):
        ax.scatter(i + rng.uniform(-0.12, 0.12, v.size), v, s=8, alpha=0.7,
                   color=colors[str(n)], label=str(n))
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)
    return fig
