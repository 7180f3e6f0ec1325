"""``adacorl evaluate overcooked-partner``: robot partners scored with a human proxy in the
five Overcooked kitchens (Carroll et al., NeurIPS 2019's protocol: horizon 400, 20 points a
soup, the proxy cloned from the held-out human games, both seats, several seeds).

Pairings, each with the proxy in the other seat:

* ``bc`` -- the BC partner (cloned from the training games);
* ``plan_bc`` -- R-DESPOT planning against the BC table of the training games ("planning
  with the BC model");
* ``ours`` -- R-DESPOT planning against the hybrid-learned AMM, the human's subtask hidden
  and filtered each step;
* ``proxy`` -- the proxy with a second copy of itself (the human-human reference);
* ``greedy`` -- the scripted greedy chef (the planners' rollout policy), for reference.

Games per (layout, pairing, seat) grow in rounds of one game a seed until the standard
error of the mean reward is at most ``se_target`` of the mean (or ``max_games``); a
pairing that scores 0 stops at ``min_games``. Every game is one JSON record under
``records/`` (a rerun resumes from them); models are fitted once per layout and seed under
``models/``. ``workers > 1`` spreads games over a Dask ``LocalCluster``.

The package's cooking rules (1.1.0: a pot is started by hand, at any count) are not the
study's (a full pot started itself); the published figures were measured under the
study's, so they stand beside ours for scale, not as a like-for-like comparison.
``auto_cook=True`` plays the study's rules.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .._io import atomic_write_json, atomic_write_text
from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError
from ._common import cached_json, clean, open_run_folder

__all__ = ["PAIRINGS", "PUBLISHED", "Config", "run", "make_agents", "summarise"]

PAIRINGS = ("bc", "plan_bc", "ours", "proxy", "greedy")
# Carroll et al. (2019) result files, reward with the proxy, robot in seat 0 / 1 (older rules).
PUBLISHED = {
    "PPO_BC": {"cramped_room": (156.4, 163.9), "asymmetric_advantages": (72.6, 178.8),
               "coordination_ring": (126.4, 129.8), "forced_coordination": (58.9, 76.9),
               "counter_circuit": (69.5, 57.6)},
    "planning with BC (approx.)": {"cramped_room": (160.0, 180.0),
                                   "asymmetric_advantages": (300.0, 260.0)},
}
_KEYS = ("layout", "pairing", "position", "seed", "game", "reward", "soups")


@dataclass(frozen=True)
class Config:
    """Everything that fixes a run (``config.json``; ``data_dir`` / ``cache_dir`` /
    ``workers`` may differ on a resumed run). ``time_budget``: seconds a planner decision
    (R-DESPOT with ``K`` scenarios, depth ``D``); ``discount`` / ``shaping``: the planners'
    model (shaping: Overcooked's shaped rewards, planning only)."""

    layouts: tuple[str, ...] = ("cramped_room", "asymmetric_advantages", "coordination_ring",
                                "forced_coordination", "counter_circuit")
    pairings: tuple[str, ...] = PAIRINGS
    positions: tuple[int, ...] = (0, 1)
    seeds: int = 5
    min_games: int = 5
    max_games: int = 100
    se_target: float = 0.05
    horizon: int = 400
    time_budget: float = 0.1
    K: int = 64
    D: int = 40
    discount: float = 0.97
    shaping: float = 1.0
    auto_cook: bool = False
    bc_max_iter: int = 200
    amm_max_iter: int = 300
    workers: int = field(default=1, compare=False)
    data_dir: str | None = field(default=None, compare=False)
    cache_dir: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        from ..overcooked.kitchen import check_layout

        lays = tuple(check_layout(x, "layouts") for x in self.layouts)
        if not lays:
            raise InvalidConfigError("layouts: no layout named")
        object.__setattr__(self, "layouts", tuple(dict.fromkeys(lays)))
        bad = [p for p in self.pairings if p not in PAIRINGS]
        if bad or not self.pairings:
            raise InvalidConfigError(f"pairings: expected names among {list(PAIRINGS)}, got "
                                     f"{list(self.pairings)!r}")
        object.__setattr__(self, "pairings", tuple(p for p in PAIRINGS if p in self.pairings))
        if not self.positions or any(p not in (0, 1) for p in self.positions):
            raise InvalidConfigError(f"positions: expected 0 and/or 1, got {self.positions!r}")
        for name, lo in (("seeds", 1), ("min_games", 1), ("max_games", 1), ("horizon", 1),
                         ("K", 1), ("D", 1), ("bc_max_iter", 1), ("amm_max_iter", 1),
                         ("workers", 1)):
            positive_int(name, getattr(self, name), minimum=lo)
        if self.max_games < self.min_games:
            raise InvalidConfigError(f"max_games: must be at least min_games = "
                                     f"{self.min_games}, got {self.max_games}")
        positive_float("time_budget", self.time_budget)
        positive_float("se_target", self.se_target)
        positive_float("shaping", self.shaping, allow_zero=True)
        d = self.discount
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 < d <= 1:
            raise InvalidConfigError(f"discount: expected a number in (0, 1], got {d!r}")

    def identity(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("workers", "data_dir", "cache_dir"):
            d.pop(k)
        return json.loads(json.dumps(d))


# ---------------------------------------------------------------------- one game
def _models(config: Config, out: Path, layout: str, seed: int):
    """The proxy (one a layout) and the seed's BC partner, AMM and BC table, fitted once and
    kept under ``out/models``."""
    from ..baselines.bc import MLPPolicy
    from .overcooked_partner_models import (fit_bc_net, fit_human_models, load_models,
                                            save_models)

    kw = dict(data_dir=config.data_dir, cache_dir=config.cache_dir)
    base = out / "models" / layout
    if not (base / "proxy.npz").is_file():
        proxy, info = fit_bc_net(layout, "proxy", seed=0, max_iter=config.bc_max_iter, **kw)
        proxy.save(base / "proxy.npz")
        atomic_write_json(base / "proxy.json", clean(info))
    proxy = MLPPolicy.load(base / "proxy.npz")
    folder = base / f"seed{seed}"
    got = load_models(folder)
    if got is not None:
        return (proxy, *got)
    bc, info_bc = fit_bc_net(layout, "bc", seed=seed + 1, max_iter=config.bc_max_iter, **kw)
    amm, table, info_h = fit_human_models(layout, seed=seed, max_iter=config.amm_max_iter, **kw)
    save_models(folder, bc, amm, table)
    atomic_write_json(folder / "info.json", clean({**info_bc, **info_h}))
    return proxy, bc, amm, table


def make_agents(config: Config, pairing: str, models, position: int):
    """``(chef 0, chef 1)`` of one pairing with the robot in ``position``."""
    from ..overcooked.agents import BCAgent, GreedyAgent, PlannerAgent
    from ..planning.despot import DespotConfig

    proxy, bc, amm, table = models
    dc = DespotConfig(K=config.K, D=config.D, time_budget=config.time_budget,
                      upper_bound="reward_range", default_policy="mode_mdp")
    robot = {
        "bc": lambda: BCAgent(bc, "bc"),
        "proxy": lambda: BCAgent(proxy, "proxy"),
        "greedy": GreedyAgent,
        "plan_bc": lambda: PlannerAgent(table, dc, discount=config.discount,
                                        shaping=config.shaping, name="plan_bc"),
        "ours": lambda: PlannerAgent(amm, dc, discount=config.discount,
                                     shaping=config.shaping, name="ours"),
    }[pairing]()
    human = BCAgent(proxy, "proxy")
    return (robot, human) if position == 0 else (human, robot)


def play_one(config: Config, out: str, layout: str, pairing: str, position: int, seed: int,
             game: int) -> dict[str, Any]:
    """Play one game and return its record (a Dask task: everything from arguments)."""
    from ..overcooked.episode import play
    from ..overcooked.kitchen import Kitchen

    models = _models(config, Path(out), layout, seed)
    agents = make_agents(config, pairing, models, position)
    t0 = time.perf_counter()
    kitchen = Kitchen(layout, config.auto_cook)
    replay = pairing == "ours" and seed == 0 and game == 0
    log = play(kitchen, agents, horizon=config.horizon, keep_states=replay,
               seed=int(np.random.SeedSequence([seed, game, position, 17]).generate_state(1)[0]))
    if replay:
        write_replay(Path(out), kitchen, log, layout, position, config)
    rec = {"layout": layout, "pairing": pairing, "position": position, "seed": seed,
           "game": game, "reward": log.reward, "soups": log.soups,
           "wall_s": time.perf_counter() - t0}
    if log.decision_s:
        d = np.array(log.decision_s)
        rec.update(decision_p50_s=float(np.percentile(d, 50)),
                   decision_p99_s=float(np.percentile(d, 99)))
    return rec


def write_replay(out: Path, kitchen, log, layout: str, position: int, config: Config) -> None:
    """The replay data of one of our games (``replays/<layout>__p<seat>.json``)."""
    from ..datasets.overcooked import load
    from ..viz.overcooked_replay import game_doc

    grid = load(layout, "train", data_dir=config.data_dir, cache_dir=config.cache_dir).grid
    doc = game_doc(kitchen, grid, log, robot=position,
                   title=f"{layout}: ours (chef {position}) with the proxy, {log.reward:.0f} points")
    atomic_write_json(out / "replays" / f"{layout}__p{position}.json", doc)


def write_replay_page(out: Path) -> Path | None:
    """``replays.html`` of every replay the run wrote (None when there is none)."""
    from .._readers import read_json
    from ..viz.overcooked_replay import replay_html

    docs = [read_json(p) for p in sorted((out / "replays").glob("*.json"))]
    if not docs:
        return None
    atomic_write_text(out / "replays.html", replay_html(docs, "Overcooked: our robot's games"))
    return out / "replays.html"


# ---------------------------------------------------------------------- the grid
def _path(out: Path, key: tuple) -> Path:
    lay, pair, pos, seed, game = key
    return out / "records" / f"{lay}__{pair}__p{pos}__s{seed}__g{game}.json"


def _se(x: Sequence[float]) -> float:
    x = np.asarray(x, dtype=float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("inf")


def _done(config: Config, rewards: list[float]) -> bool:
    n = len(rewards)
    if n < config.min_games:
        return False
    if n >= config.max_games:
        return True
    m = float(np.mean(rewards))
    return m <= 0 or _se(rewards) <= config.se_target * m


def summarise(config: Config, records: Sequence[dict]) -> list[dict[str, Any]]:
    rows = []
    for lay in config.layouts:
        for pair in config.pairings:
            for pos in config.positions:
                rs = [r for r in records if (r["layout"], r["pairing"], r["position"]) ==
                      (lay, pair, pos)]
                if not rs:
                    continue
                rew = [r["reward"] for r in rs]
                row = {"layout": lay, "pairing": pair, "position": pos, "games": len(rs),
                       "reward": float(np.mean(rew)), "reward_se": _se(rew),
                       "soups": float(np.mean([r["soups"] for r in rs]))}
                dec = [r["decision_p99_s"] for r in rs if "decision_p99_s" in r]
                if dec:
                    row["decision_p50_s"] = float(np.median([r["decision_p50_s"] for r in rs]))
                    row["decision_p99_s"] = float(np.max(dec))
                pub = PUBLISHED["PPO_BC"].get(lay)
                row["published_PPO_BC"] = None if pub is None else pub[pos]
                pb = PUBLISHED["planning with BC (approx.)"].get(lay)
                row["published_planning_BC"] = None if pb is None else pb[pos]
                rows.append(row)
    return rows


def _markdown(rows: Sequence[dict]) -> str:
    head = ("| layout | pairing | seat | games | reward (± s.e.) | soups | published PPO_BC | "
            "published planning-BC | decision p50 / p99 |\n|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        se = r["reward_se"]
        se_s = "" if not np.isfinite(se) else f" ± {se:.1f}"
        dec = (f"{1e3 * r['decision_p50_s']:.0f} / {1e3 * r['decision_p99_s']:.0f} ms"
               if "decision_p50_s" in r else "")
        f = (lambda v: "" if v is None else f"{v:.1f}")
        lines.append(f"| {r['layout']} | {r['pairing']} | {r['position']} | {r['games']} | "
                     f"{r['reward']:.1f}{se_s} | {r['soups']:.2f} | {f(r['published_PPO_BC'])} | "
                     f"{f(r['published_planning_BC'])} | {dec} |")
    note = ("\nRules: ours are the overcooked-ai 1.1.0 rules (a pot starts cooking by an "
            "interaction, at any onion count)" if True else "")
    return head + "\n".join(lines) + note + "; the published figures used the 2019 rules " \
        "(a full pot starts by itself).\n"


@dataclass
class PartnerResult:
    config: Config
    records: list
    rows: list
    seconds: float

    def print(self, console=None) -> None:
        from rich.console import Console
        from rich.table import Table

        t = Table(title="Overcooked partners with the human proxy (reward per 400 steps)")
        for c in ("layout", "pairing", "seat", "games", "reward ± s.e.", "soups", "PPO_BC pub.",
                  "plan-BC pub."):
            t.add_column(c)
        for r in self.rows:
            se = r["reward_se"]
            t.add_row(r["layout"], r["pairing"], str(r["position"]), str(r["games"]),
                      f"{r['reward']:.1f}" + (f" ± {se:.1f}" if np.isfinite(se) else ""),
                      f"{r['soups']:.2f}",
                      "" if r["published_PPO_BC"] is None else f"{r['published_PPO_BC']:.1f}",
                      "" if r["published_planning_BC"] is None else
                      f"{r['published_planning_BC']:.1f}")
        (console or Console(width=140)).print(t)


def run(config: Config | None = None, out: str | Path = "results/overcooked_partner", *,
        verbose: int = 1) -> PartnerResult:
    """Run (or resume) the evaluation into the run folder ``out``."""
    from rich.progress import Progress

    config = config or Config()
    out = open_run_folder(out, config.identity(), config.identity())
    t0 = time.perf_counter()
    records: dict[tuple, dict] = {}
    cells = [(lay, pair, pos) for lay in config.layouts for pair in config.pairings
             for pos in config.positions]
    client = None
    if config.workers > 1:
        from dask.distributed import Client, LocalCluster

        client = Client(LocalCluster(n_workers=config.workers, threads_per_worker=1,
                                     processes=True, dashboard_address=None))
    try:
        with Progress(disable=not verbose) as bar:
            task = bar.add_task("overcooked-partner", total=None)
            # models first, in this process (workers then only read them)
            for lay in config.layouts:
                for seed in range(config.seeds):
                    bar.update(task, description=f"models: {lay} seed {seed}")
                    _models(config, out, lay, seed)
            game = 0
            while True:
                todo = []
                for cell in cells:
                    rs = [r["reward"] for k, r in records.items() if k[:3] == cell]
                    if game > 0 and _done(config, rs):
                        continue
                    for seed in range(config.seeds):
                        key = (*cell, seed, game)
                        rec = cached_json(_path(out, key), _KEYS)
                        if rec is None:
                            todo.append(key)
                        else:
                            records[key] = rec
                if not todo and all(_done(config, [r["reward"] for k, r in records.items()
                                                   if k[:3] == c]) for c in cells):
                    break
                bar.update(task, description=f"games: round {game + 1}, {len(todo)} to play",
                           total=len(records) + len(todo), completed=len(records))
                for key, rec in _map(client, config, out, todo):
                    atomic_write_json(_path(out, key), clean(rec))
                    records[key] = rec
                    bar.advance(task)
                game += 1
                if game >= config.max_games:
                    break
    finally:
        if client is not None:
            client.close()
    recs = sorted(records.values(), key=lambda r: (r["layout"], r["pairing"], r["position"],
                                                   r["seed"], r["game"]))
    rows = summarise(config, recs)
    result = PartnerResult(config, recs, rows, time.perf_counter() - t0)
    atomic_write_json(out / "overcooked_partner.json",
                      clean({"config": config.identity(), "summary": rows, "records": recs}))
    atomic_write_text(out / "overcooked_partner.md", _markdown(rows))
    write_replay_page(out)
    return result


def _map(client, config: Config, out: Path, keys: list):
    if client is None:
        for key in keys:
            yield key, play_one(config, str(out), *key)
        return
    from dask.distributed import as_completed

    futs = {client.submit(play_one, config, str(out), *key, pure=False): key for key in keys}
    for fut in as_completed(futs):
        yield futs[fut], fut.result()
