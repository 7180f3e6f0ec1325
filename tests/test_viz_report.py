"""Reports: plots, the episode replay's data, and the HTML page in a real browser
(headless Chromium from the system's packages, driven by Playwright)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from adacorl.domains.kitchen import STATION_NAMES, SharedWorkspace
from adacorl.errors import InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.planning import DespotConfig, bounds, solve
from adacorl.robot import compile
from adacorl.sim import run_episode, save_records
from adacorl.viz import (Report, belief_figure, elbo_figure, episode_frames, layout_of,
                         parameter_figure, report_run, reward_figure, to_svg)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def kitchen_run():
    k = SharedWorkspace.small()
    human = k.hand_crafted()
    model = compile(k.task, human)
    b = bounds(model, verbose=0)
    recs = []
    for seed in range(2):
        planner = solve(DespotConfig(K=50, time_budget=None, max_trials=30, random_state=seed),
                        model, bounds=b)
        recs.append(run_episode(model, planner, k.ground_truth(), random_state=seed))
    return k, human, recs


@pytest.fixture()
def run_dir(tmp_path, kitchen_run):
    k, human, recs = kitchen_run
    run = tmp_path / "run"
    (run / "models").mkdir(parents=True)
    json.dump({"domain": "shared_workspace", "size": "small", "budget": 0.3,
               "approaches": ["Hand-crafted", "Supervised"]}, open(run / "config.json", "w"))
    human.save(run / "models" / "hand_crafted.npz")
    human.save(run / "models" / "supervised.npz")
    json.dump({"elbo": [-10.0, -5.0, -4.0, -3.9]}, open(run / "models" / "supervised.json", "w"))
    for name in ("hand_crafted", "supervised"):
        d = run / "episodes" / name
        d.mkdir(parents=True)
        for j, rec in enumerate(recs):
            save_records([rec], d / f"{j:03d}.parquet")
            json.dump({"reward": rec.total_reward}, open(d / f"{j:03d}.json", "w"))
    json.dump({"rows": {"Hand-crafted": {"reward": -40.0, "reward_se": 1.0}},
               "thesis": {"Hand-crafted": {"reward": -213.8}}, "seconds": 12.0},
              open(run / "table-x.json", "w"))
    return run


def test_replay_frames_follow_the_record(kitchen_run):
    k, _, recs = kitchen_run
    rec = recs[0]
    d = episode_frames(k.task, rec, latent_names=STATION_NAMES)
    assert d["steps"] == rec.steps and len(d["frames"]) == rec.steps + 1
    lay = d["layout"]
    assert (lay["rows"], lay["cols"]) == (3, 4) and lay["joints"] == [8, 4, 3]
    assert {m["name"] for m in lay["landmarks"]} == set(STATION_NAMES)
    for t, f in enumerate(d["frames"]):
        assert f["human"] == [int(v) for v in k.task.human.states[rec.human[t]][1:].split("c")]
        assert np.isclose(sum(f["belief"]), 1.0, atol=1e-3)
        assert f["env"] == k.task.environment.states[rec.env[t]]
    # Rewards add up; the last frame has no actions (it is the final state).
    assert d["frames"][-1]["total_reward"] == pytest.approx(rec.total_reward, abs=1e-6)
    assert "robot_action" not in d["frames"][-1]
    json.dumps(d, allow_nan=False)


def test_a_macro_state_is_drawn_at_its_pose(kitchen_run):
    k, _, recs = kitchen_run
    lay = layout_of(k.task)
    d = episode_frames(k.task, recs[0])
    names = k.task.robot.states
    for f, r in zip(d["frames"], recs[0].robot):
        if names[r].startswith("pour_cup2@"):
            assert f["arm"] == lay["poses"]["at_cup2"]


def test_plots_render_to_svg(kitchen_run):
    k, human, recs = kitchen_run
    for fig in (elbo_figure({"a": [1.0, 2.0], "b": [0.5, 1.5, 1.6]}),
                parameter_figure(human, human, latent_names=STATION_NAMES),
                belief_figure(recs[0].belief, recs[0].latent, names=STATION_NAMES, dt=0.3),
                reward_figure({"x": [1.0, 2.0], "y": [3.0]})):
        svg = to_svg(fig)
        assert svg.startswith("<svg") and svg.rstrip().endswith("</svg>")


@pytest.mark.parametrize("call, err, match", [
    (lambda h, r: elbo_figure([]), InvalidDataError, "elbo"),
    (lambda h, r: elbo_figure([1.0, float("nan")]), InvalidDataError, "elbo"),
    (lambda h, r: parameter_figure("model"), InvalidModelError, "learned"),
    (lambda h, r: parameter_figure(h, state_weights=np.ones((2, 2))), InvalidDataError,
     "state_weights"),
    (lambda h, r: belief_figure(np.ones(3)), InvalidDataError, "belief"),
    (lambda h, r: belief_figure(r.belief, names=["a"]), InvalidDataError, "names"),
    (lambda h, r: belief_figure(r.belief, r.latent[:2]), InvalidDataError, "latent"),
    (lambda h, r: reward_figure({}), InvalidDataError, "rewards"),
    (lambda h, r: reward_figure({"a": [float("inf")]}), InvalidDataError, "rewards"),
    (lambda h, r: Report("t").replay({"x": 1}), InvalidDataError, "frames"),
    (lambda h, r: Report("t").figure("not svg"), InvalidDataError, "fig_or_svg"),
    (lambda h, r: report_run("/nonexistent-run"), InvalidConfigError, "run_dir"),
])
def test_bad_inputs_name_the_argument(kitchen_run, call, err, match):
    _, human, recs = kitchen_run
    with pytest.raises(err, match=match):
        call(human, recs[0])


def test_a_task_without_a_kitchen_is_replayed_state_by_state(kitchen_run):
    import dataclasses

    k, _, recs = kitchen_run
    spec = dict(k.task.spec)
    spec["robot"] = {"states": ["idle"]}  # no joint grid: nothing to draw an arm from
    task = dataclasses.replace(k.task, spec=spec)
    frames = episode_frames(task, recs[0])
    assert frames["layout"]["kind"] == "states"
    rec = recs[0]
    for t, f in enumerate(frames["frames"]):  # every state by name, as the record has it
        assert f["human_state"] == task.human.states[int(rec.human[t])]
        assert f["robot_state"] == task.robot.states[int(rec.robot[t])]
        assert "arm" not in f and "human" not in f
    assert layout_of(k.task)["kind"] == "kitchen"
    with pytest.raises(InvalidModelError, match="task"):
        layout_of("kitchen")


def test_report_of_a_run_folder(run_dir):
    out = report_run(run_dir)
    page = out.read_text()
    assert out == run_dir / "report.html"
    assert page.count("<svg") >= 5  # ELBO, a model, rewards, two belief plots
    assert page.count('id="replay-') == 2  # one episode per approach
    assert "-213.8" in page and "Configuration" in page
    # Self-contained: nothing is fetched from elsewhere.
    assert not re.search(r'(src|href)="(https?:)?//|url\((https?:)?//|@import', page)


def test_report_in_a_browser(run_dir):
    from playwright.sync_api import sync_playwright

    assert CHROMIUM is not None, "the system's chromium is missing: `make test` installs it"
    out = report_run(run_dir)
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(out.resolve().as_uri())
            page.wait_for_selector("#replay-0 svg.kitchen")
            assert page.locator("figure svg").count() >= 5
            assert page.get_attribute("#replay-0", "data-t") == "0"
            for _ in range(3):
                page.click("#replay-0 .step-forward")
            assert page.get_attribute("#replay-0", "data-t") == "3"
            page.click("#replay-0 .step-back")
            assert page.get_attribute("#replay-0", "data-t") == "2"
            info = page.text_content("#replay-0 .replay-info")
            assert info.startswith("t = 2")
            page.click("#replay-0 .step-back")
            page.click("#replay-0 .step-back")
            page.click("#replay-0 .step-back")  # clamps at the first frame
            assert page.get_attribute("#replay-0", "data-t") == "0"
            page.click("#replay-0 .play")
            page.wait_for_function(
                "Number(document.querySelector('#replay-0').dataset.t) >= 2", timeout=10_000)
            width = page.eval_on_selector("#replay-0 .belief-bar", "e => e.style.width")
            assert width.endswith("%")
        finally:
            browser.close()
    assert errors == []
