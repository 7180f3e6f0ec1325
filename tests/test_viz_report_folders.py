"""``adacorl report`` renders every kind of folder a user has: a simulate run of their own
non-grid task (replayed state by state), a table folder without ``config.json`` (Table
4.4), a Table 6.1 folder (numbers, one reward box per condition), an evaluate folder (its
summary and figure), the demo's folder; a damaged part is a note, not a failure."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.amm.model import AgentMarkovModel
from adacorl.cli import app
from adacorl.task import load_task
from adacorl.viz import report_run

RUN = CliRunner()
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

# A new user's own task: three positions, no grid and no joint grid to draw.
THREE = """
name: three_positions
discount: 0.95
horizon: 30
human:
  states: [left, middle, right]
  actions: [go_left, go_right, work]
  transitions:
    - {state: left, action: go_left, next: left}
    - {state: left, action: go_right, next: middle}
    - {state: middle, action: go_left, next: left}
    - {state: middle, action: go_right, next: right}
    - {state: right, action: go_left, next: middle}
    - {state: right, action: go_right, next: right}
    - {state: "*", action: work, next: "=", event: worked}
robot:
  states: [home, reach]
  actions: [wait, move]
  wait: wait
  transitions:
    - {state: "*", action: wait, next: "="}
    - {state: home, action: move, next: reach, event: delivered}
    - {state: reach, action: move, next: home}
environment:
  states: [todo, half, done]
  transitions:
    - {state: todo, on: delivered, next: half}
    - {state: half, on: worked, next: done}
  terminal: [done]
safety:
  near: [{human_in: [middle], robot_in: [reach]}]
reward: {step: -1, near: -5}
"""


@pytest.fixture(scope="module")
def own_task_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("own")
    (d / "three.yaml").write_text(THREE)
    task = load_task(d / "three.yaml")
    rng = np.random.default_rng(0)
    AgentMarkovModel(np.full(2, 0.5), rng.dirichlet(np.ones(2), size=(2, 3, 3)),
                     task.human_T_s(), rng.dirichlet(np.ones(3), size=(2, 3))).save(d / "h.npz")
    res = RUN.invoke(app, ["simulate", "--task", str(d / "three.yaml"), "--human",
                           str(d / "h.npz"), "--episodes", "2", "--budget", "0",
                           "--max-trials", "20", "--K", "30", "-o", str(d / "sim"), "--quiet"])
    assert res.exit_code == 0, res.output
    return d / "sim", task


def test_report_of_a_simulate_run_on_a_non_grid_task(own_task_run):
    run, task = own_task_run
    res = RUN.invoke(app, ["report", str(run)])
    assert res.exit_code == 0, res.output
    page = (run / "report.html").read_text()
    data = json.loads(re.search(r'class="replay-data">(.*?)</script>', page).group(1))
    assert data["layout"]["kind"] == "states"
    assert {f["human_state"] for f in data["frames"]} <= set(task.human.states)
    assert {f["env"] for f in data["frames"]} <= set(task.environment.states)
    assert data["dt"] == 0.3  # task time (the MMDP's step), not the planning budget


def test_the_state_replay_plays_in_a_browser_and_fits_1280_px(own_task_run):
    from playwright.sync_api import sync_playwright

    assert CHROMIUM is not None, "the system's chromium is missing: `make test` installs it"
    out = report_run(own_task_run[0])
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(out.resolve().as_uri())
            page.wait_for_selector("#replay-0 table.state-replay")
            assert page.locator("#replay-0 tr.current").count() == 1
            assert "play" in page.text_content("#replay-0 .play")
            page.click("#replay-0 .play")
            assert "pause" in page.text_content("#replay-0 .play")  # the button says so
            page.wait_for_function(
                "Number(document.querySelector('#replay-0').dataset.t) >= 1", timeout=5_000)
            page.click("#replay-0 .play")
            assert "play" in page.text_content("#replay-0 .play")
            assert page.evaluate("document.documentElement.scrollWidth") <= 1280
        finally:
            browser.close()
    assert errors == []


def test_a_table_folder_without_config_json_is_reported(tmp_path):
    from adacorl.experiments import table_4_4

    table_4_4.run(1, 4, 4, 0, out=tmp_path, columns=["Unsup"], max_iter=2)
    assert not (tmp_path / "config.json").exists()
    page = report_run(tmp_path).read_text()
    assert "table-4.4" in page and "Unsup" in page
    assert re.search(r"<td>\d\.\d+ ± [\d.]+ \(thesis \d\.\d+\)</td>", page)  # numbers


def test_a_table_6_1_folder_shows_numbers_and_a_box_per_condition(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"participants": 2}))
    rows = {c: {"reward": [10.0 + i, 1.5], "time_s": [60.0, 2.0], "messages": [i, 0.5]}
            for i, c in enumerate(("silent", "hand-crafted", "pomdp"))}
    (tmp_path / "table-6.1.json").write_text(json.dumps({
        "experiment": "table-6.1", "rows": rows, "tests": {"friedman_reward": {"chi2": 1.0,
                                                                               "p": 0.6}},
        "thesis": {"silent": {"reward": [-292.2, 24.4]}},
        "notes": {"task": "the small kitchen (39,816 states)", "reward": "-1 a step, +20 a cup",
                  "columns": {"reward": "mean ± s.e. over participants"}, "thesis": ""}}))
    (tmp_path / "episodes").mkdir()
    for i, c in enumerate(("silent", "hand-crafted", "pomdp") * 2):
        (tmp_path / "episodes" / f"p{i:02d}_{c}.json").write_text(json.dumps(
            {"condition": c, "reward": float(i)}))
    page = report_run(tmp_path).read_text()
    assert "<td>12 ± 1.5</td>" in page and "<td>-292.2 ± 24.4</td>" in page
    assert "the small kitchen (39,816 states)" in page and "-1 a step, +20 a cup" in page
    assert "friedman_reward chi2" in page
    for c in ("silent", "hand-crafted", "pomdp"):  # the reward plot's boxes, one each
        assert f'id="series:{c}' in page


def test_an_evaluate_folder_shows_its_summary_and_figure(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"layouts": ["cramped_room"]}))
    summary = {"cramped_room": {"Hybrid": {"loglik": {"mean": -1.2, "sd": 0.01, "n": 3},
                                           "hamming": {"mean": 0.41, "sd": 0.02, "n": 3}}}}
    (tmp_path / "overcooked.json").write_text(json.dumps({"summary": summary}))
    (tmp_path / "overcooked.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"/>')
    page = report_run(tmp_path).read_text()
    assert ('<td class="text">cramped_room</td><td class="text">Hybrid</td><td>-1.2 ± 0.01'
            '</td>') in page
    assert "Figure (overcooked)" in page


def test_a_damaged_part_is_a_note_and_the_page_renders(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"command": "learn"}))
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "m.npz").write_bytes(b"not a model")
    page = report_run(tmp_path).read_text()
    assert "models: not shown" in page and "Configuration" in page


def test_a_folder_that_is_no_run_is_named(tmp_path):
    res = RUN.invoke(app, ["report", str(tmp_path)])
    assert res.exit_code == 2 and "run_dir" in res.output and "no config.json" in res.output


def test_the_demo_leaves_a_run_folder_with_its_report(tmp_path, monkeypatch):
    import adacorl.demo

    monkeypatch.setattr(adacorl.demo, "DEMO", dict(n_train=4, n_labelled=1, episodes=1,
                                                   budget=0.02, seed=0))
    res = RUN.invoke(app, ["demo", "-o", str(tmp_path / "demo")])
    assert res.exit_code == 0, res.output
    run = tmp_path / "demo"
    assert "report.html" in res.output and (run / "report.html").exists()
    page = (run / "report.html").read_text()
    assert page.count('id="replay-') == 2 and "Hybrid (learned)" in page
    assert "-1 a step until every cup is full" in page  # the reward it ran with
    again = report_run(run).read_text()  # `adacorl report` on it gives the same page
    assert again == page
