"""A replay of Overcooked games as one self-contained HTML page: the kitchen, both chefs
(with what they hold and which way they face), the pots' onions and timers, the counters,
and the planning robot's belief over the human's subtask, step by step under a slider.

:func:`game_doc` turns a :class:`~adacorl.overcooked.episode.GameLog` into plain JSON-able
data; :func:`replay_html` draws a list of them (the browser side only draws)."""

from __future__ import annotations

import html
import json
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidDataError

__all__ = ["game_doc", "replay_html"]

SUBTASKS = ("get_onion", "put_onion", "get_dish", "get_soup", "serve")


def game_doc(kitchen, grid: Sequence[str], log, *, title: str, robot: int,
             subtasks: Sequence[str] = SUBTASKS) -> dict[str, Any]:
    """The data of one game's replay (``log.states`` must hold every state)."""
    if len(log.states) != len(log.actions) + 1:
        raise InvalidDataError("log: play the game with keep_states=True to replay it")
    k = len(log.beliefs[0]) if log.beliefs is not None else 0
    return {"title": title, "grid": list(grid), "cells": [list(c) for c in kitchen.cells],
            "pots": [list(p) for p in kitchen.pots],
            "counters": [list(c) for c in kitchen.counters],
            "states": np.asarray(log.states).tolist(), "actions": np.asarray(log.actions).tolist(),
            "rewards": np.asarray(log.rewards).tolist(), "robot": robot,
            "beliefs": None if log.beliefs is None else np.round(log.beliefs, 4).tolist(),
            "subtasks": list(subtasks[:k]) if k == len(subtasks) else [f"x{i}" for i in range(k)]}


_JS = r"""
const OBJ = ["", "onion", "dish", "soup(1)", "soup(2)", "soup(3)"];
const COL = {"X": "#c8a978", "P": "#555", "O": "#f0c040", "D": "#ddd", "S": "#6c6"};
const ACT = ["N", "S", "E", "W", "stay", "interact"];
function draw(div, g, t) {
  const cs = 48, W = g.grid[0].length * cs, H = g.grid.length * cs;
  const st = g.states[t]; let svg = `<svg width="${W}" height="${H}">`;
  g.grid.forEach((row, y) => [...row].forEach((ch, x) => {
    const c = COL[ch] || "#fafafa";
    svg += `<rect x="${x*cs}" y="${y*cs}" width="${cs}" height="${cs}" fill="${c}" stroke="#999"/>`;
    if ("ODS".includes(ch)) svg += `<text x="${x*cs+18}" y="${y*cs+30}">${ch}</text>`;
  }));
  g.pots.forEach((p, k) => {
    const n = st[6 + 2*k], tick = st[7 + 2*k];
    svg += `<text x="${p[0]*cs+4}" y="${p[1]*cs+20}" fill="#fff" font-size="11">${n} on.</text>`;
    if (tick >= 0) svg += `<text x="${p[0]*cs+4}" y="${p[1]*cs+38}" fill="#ff0" font-size="11">${tick}/20</text>`;
  });
  const base = 6 + 2 * g.pots.length;
  g.counters.forEach((c, k) => { const o = st[base + k];
    if (o) svg += `<text x="${c[0]*cs+2}" y="${c[1]*cs+28}" font-size="10">${OBJ[o]}</text>`; });
  const dx = [0, 0, 1, -1], dy = [-1, 1, 0, 0];
  for (let i = 0; i < 2; i++) {
    const [x, y] = g.cells[st[3*i]], o = st[3*i+1], h = st[3*i+2];
    const cx = x*cs + cs/2, cy = y*cs + cs/2, col = i === g.robot ? "#36c" : "#c33";
    svg += `<circle cx="${cx}" cy="${cy}" r="14" fill="${col}"/>`;
    svg += `<line x1="${cx}" y1="${cy}" x2="${cx+dx[o]*20}" y2="${cy+dy[o]*20}" stroke="#000" stroke-width="3"/>`;
    if (h) svg += `<text x="${cx-16}" y="${cy+26}" font-size="10">${OBJ[h]}</text>`;
  }
  svg += "</svg>";
  let side = `<p>step ${t} / ${g.actions.length}; points so far ${g.rewards.slice(0, t).reduce((a, b) => a + b, 0)}</p>`;
  if (t < g.actions.length) side += `<p>actions: chef 0 ${ACT[g.actions[t][0]]}, chef 1 ${ACT[g.actions[t][1]]} (robot: chef ${g.robot}, blue)</p>`;
  if (g.beliefs && t < g.beliefs.length) {
    side += "<p>robot's belief over the human's subtask:</p>";
    g.beliefs[t].forEach((p, k) => { side += `<div><span style="display:inline-block;width:80px">${g.subtasks[k]}</span><span style="display:inline-block;background:#36c;height:10px;width:${Math.round(200*p)}px"></span> ${p.toFixed(2)}</div>`; });
  }
  div.querySelector(".view").innerHTML = `<div style="display:flex;gap:16px">${svg}<div>${side}</div></div>`;
}
document.querySelectorAll(".oc-game").forEach((div, i) => {
  const g = GAMES[i], s = div.querySelector("input");
  s.max = g.states.length - 1; s.oninput = () => draw(div, g, +s.value); draw(div, g, 0);
});
"""


def replay_html(games: Sequence[dict[str, Any]], title: str = "Overcooked replays") -> str:
    """One HTML page replaying ``games`` (:func:`game_doc` outputs)."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             "</title></head><body style='font-family:sans-serif'>",
             f"<h1>{html.escape(title)}</h1>"]
    for g in games:
        parts.append(f"<div class='oc-game'><h2>{html.escape(g['title'])}</h2>"
                     "<input type='range' min='0' value='0' style='width:600px'>"
                     "<div class='view'></div></div>")
    data = json.dumps(list(games)).replace("</", "<\\/")
    parts.append(f"<script>const GAMES = {data};{_JS}</script></body></html>")
    return "".join(parts)
