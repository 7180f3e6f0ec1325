"""Long work shows progress: a job solving its MDP bounds (in this process, another process
or a Dask worker) reports through the run folder and the parent's bar shows it; plan takes
the state by name."""

from __future__ import annotations

import json
import time

from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.domains.kitchen import SharedWorkspace
from adacorl.experiments._progress import FOLDER, job_status, watch
from adacorl.planning import bounds
from adacorl.robot import compile

RUN = CliRunner()


def test_a_job_status_reaches_the_watcher_and_is_cleaned_up(tmp_path):
    lines: list[str] = []
    with watch(tmp_path, lines.append, every=0.05):
        report = job_status(tmp_path, "MDP bounds of Hybrid-A", every=0.0)
        report(3, 10, 4, 1e-2)
        time.sleep(0.3)
        assert lines and lines[-1].startswith("MDP bounds of Hybrid-A: 3/10 levels, ")
        report(10, 10, 5, 1e-4)  # done: its file goes, the line empties
        time.sleep(0.3)
        assert lines[-1] == ""
    assert not (tmp_path / FOLDER).exists()


def test_the_rust_solver_reports_each_level_through_bounds():
    k = SharedWorkspace.small()
    model = compile(k.task, k.hand_crafted())
    seen: list[tuple] = []
    b = bounds(model, verbose=0, progress=lambda *a: seen.append(a))
    done = [d for d, *_ in seen]
    levels = {n for _, n, _, _ in seen}
    assert len(levels) == 1 and done == sorted(done) and done[-1] == levels.pop()
    assert b.iterations > 0


def test_simulate_shows_the_bounds_on_its_bar(tmp_path, monkeypatch):
    from adacorl.experiments import _progress
    from adacorl.workflows import SimulateConfig, simulate

    # The small kitchen's bounds can finish before the parent's watcher polls (0.5 s) on an
    # idle machine: hold the solver at its first report (it reports with the GIL between
    # sweeps, and sleeping releases it) so the watcher sees the job whatever the speed.
    real = _progress.job_status

    def slow_status(out, label, **kw):
        report, held = real(out, label, **kw), []

        def hold(done, levels, sweeps, residual):
            report(done, levels, sweeps, residual)
            if done < levels and not held:
                held.append(True)
                time.sleep(1.2)

        return hold

    monkeypatch.setattr(_progress, "job_status", slow_status)
    lines: list[str] = []
    cfg = SimulateConfig(task="shared_workspace_small", episodes=1, budget=None,
                         max_trials=5, K=20, max_steps=3)
    simulate(cfg, tmp_path / "sim", on_status=lines.append)
    shown = [ln for ln in lines if ln]
    assert shown and all(ln.startswith("MDP bounds: ") for ln in shown), lines
    assert not (tmp_path / "sim" / FOLDER).exists()


def test_plan_takes_the_state_by_name_or_index():
    task = SharedWorkspace.small().task
    names = (task.human.states[7], task.robot.states[48], task.environment.states[1])
    base = ["plan", "--task", "shared_workspace_small", "--budget", "0", "--max-trials", "5",
            "--K", "20", "--quiet"]
    by_name = RUN.invoke(app, base + ["--state", ",".join(names)])
    assert by_name.exit_code == 0, by_name.output
    assert json.loads(by_name.output)["state"] == [7, 48, 1]
    mixed = RUN.invoke(app, base + ["--state", f"7,{names[1]},1"])
    assert json.loads(mixed.output)["state"] == [7, 48, 1]
    bad = RUN.invoke(app, base + ["--state", "7,nowhere,1"])
    assert bad.exit_code == 2 and "state: 'nowhere' is no robot state" in bad.output
    bad = RUN.invoke(app, base + ["--state", "7,48,99999"])
    assert bad.exit_code == 2 and "environment index 99999 is outside" in bad.output
