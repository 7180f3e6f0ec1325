"""Every plot takes a series' colour from its name, not from its place in the cycle.

The drawn artists are read back (their labels and face/line colours), so a plot that
skips a series or reorders them and thereby shifts a colour fails here."""

import numpy as np
from matplotlib.colors import to_hex

from adacorl.experiments.overcooked import COLUMNS, METRICS, Config, OvercookedResult
from adacorl.viz import elbo_figure, reward_figure
from adacorl.viz.colors import series_color, series_colors


def _records(layouts, columns, rng):
    recs = []
    for lay in layouts:
        for col in columns:
            for d in range(2):
                recs.append({"layout": lay, "column": col, "draw": d,
                             "loglik": float(-1.2 + rng.normal(0, 0.01)),
                             "accuracy": 0.5,
                             # BC has no latent state, so no Hamming: the skipped series
                             "hamming": None if col == "BC" else float(rng.uniform(0.3, 0.6))})
    return recs


def _drawn(ax):
    """``{label: hex colour}`` of the error-bar series (and lines) drawn on ``ax``."""
    out = {}
    for line in ax.get_lines():
        lab = line.get_label()
        if not lab.startswith("_"):
            out[lab] = to_hex(line.get_color())
    for cont in ax.containers:
        lab = cont.get_label()
        if not lab.startswith("_"):
            out[lab] = to_hex(cont.lines[0].get_color())
    return out


def test_overcooked_panels_colour_by_name_when_bc_is_skipped():
    layouts = ("cramped_room", "asymmetric_advantages")
    cfg = Config(layouts=layouts, n_draws=2)
    res = OvercookedResult.from_records(cfg, _records(layouts, COLUMNS, np.random.default_rng(0)),
                                        1.0)
    fig = res.figure()
    top, bottom = fig.axes[:2]
    ll, ham = _drawn(top), _drawn(bottom)
    assert set(ll) == set(COLUMNS)
    assert set(ham) == set(COLUMNS) - {"BC"}  # BC has no Hamming and is skipped there...
    for name in COLUMNS:
        assert ll[name] == series_color(name)
        if name != "BC":  # ...without moving anyone else's colour
            assert ham[name] == ll[name] == series_color(name)
    # the log-likelihood panel draws points with error bars, not bars from a cut axis
    assert not [p for p in top.patches if p.get_height() < 0]
    assert len(top.containers) == len(COLUMNS)
    assert {k for k, _ in METRICS} >= {"loglik", "hamming"}


def test_reward_and_elbo_plots_colour_by_name_in_any_order_and_subset():
    rng = np.random.default_rng(1)
    a = {n: rng.normal(size=5) for n in ("Hand-crafted", "Hybrid-B", "my approach")}
    b = {n: a[n] for n in ("my approach", "Hybrid-B")}  # other order, one series fewer
    for rewards in (a, b):
        ax = reward_figure(rewards).axes[0]
        drawn = {c.get_label(): to_hex(c.get_facecolor()[0]) for c in ax.collections}
        assert drawn == {n: series_color(n) for n in rewards}
        boxes = {p.get_gid(): to_hex(p.get_facecolor()) for p in ax.patches if p.get_gid()}
        assert boxes == {f"series:{n}": series_color(n) for n in rewards}
    for curves in ({"Unsup": [1, 2, 3], "Hybrid": [1, 2, 4]}, {"Hybrid": [3, 4]}):
        ax = elbo_figure(curves).axes[0]
        assert _drawn(ax) == {n: series_color(n) for n in curves}


def test_one_plot_never_shares_a_colour_and_names_are_stable():
    names = [f"series {i}" for i in range(15)]
    cols = series_colors(names)
    assert len(set(cols.values())) == len(names)
    assert series_color("series 3") == series_color("series 3")
    assert series_colors(["Unsup", "x"])["Unsup"] == series_color("Unsup")


def test_a_slug_is_the_same_series_as_its_name():
    assert series_color("hand_crafted") == series_color("Hand-crafted")
    assert series_color("hybrid_a") == series_color("Hybrid-A") != series_color("Hybrid-B")
