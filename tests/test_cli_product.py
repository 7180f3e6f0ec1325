"""The product commands on a user's own files: learn, simulate, plan, report; their run
folders resume; spec files; sweeps on a two-worker Dask cluster equal serial runs."""

from __future__ import annotations

import json
import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.amm.model import AgentMarkovModel
from adacorl.amm.spec_files import read_spec_file
from adacorl.amm.specs import PS1, PS3, PS4
from adacorl.cli import app
from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidConfigError
from adacorl.workflows import LearnConfig, SimulateConfig, learn, simulate
from adacorl.workflows.learn import empirical_T_s, parse_labels

RUN = CliRunner()
SPECS = """latent: [pantry, cook_ketchup, cook_mustard, wrap_red, wrap_yellow]
specs:
  - PS1: {i: pantry, targets: [wrap_red, wrap_yellow]}
  - PS3: {i: cook_ketchup, t: 3}
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("user")
    k = SharedWorkspace.small()
    tr = k.train_traces(6, seed=0)
    tr.to_parquet(d / "traces.parquet")
    tr.to_csv(d / "traces.csv")
    k.task.save(d / "task.toml")
    (d / "specs.yaml").write_text(SPECS)
    return d


def _invoke(args):
    res = RUN.invoke(app, [str(a) for a in args])
    return res


def test_learn_from_csv_with_specs_and_labels_then_resume(files, tmp_path):
    model = tmp_path / "model.npz"
    args = ["learn", files / "traces.csv", "-K", 5, "--specs", files / "specs.yaml",
            "--labels", "0,1", "--task", files / "task.toml", "-o", model, "--max-iter", 25,
            "--json"]
    res = _invoke(args)
    assert res.exit_code == 0, res.output
    s = json.loads(res.output)
    assert not s["resumed"] and s["n_latent"] == 5 and s["T_s"] == "task"
    assert s["labelled_steps"] > 0 and len(s["constraints"]) == 2
    m = AgentMarkovModel.load(model)
    run = tmp_path / "model"
    assert (run / "model.npz").exists() and (run / "fit.json").exists()
    assert (run / "config.json").exists() and "fit:" in (run / "log.txt").read_text()
    # The PS1 spec holds: pantry never goes straight to a wrapping station.
    assert m.T_x_full()[0, :, :, 3:].max() <= PS1(0, (3,)).eps + 1e-9  # "zero" is eps
    # The same command resumes; the ELBO never decreased over the fit.
    again = json.loads(_invoke(args).output)
    assert again["resumed"] and again["elbo"] == s["elbo"]
    elbo = json.loads((run / "fit.json").read_text())["elbo"]
    assert np.all(np.diff(elbo) >= -1e-6 * np.abs(elbo[:-1]))
    # Another configuration in the same run folder is refused.
    res = _invoke(args[:-1] + ["--seed", 3])
    assert res.exit_code == 2 and "another configuration" in res.output


def test_learn_from_parquet_without_a_task_uses_the_traces_sizes(files, tmp_path):
    res = _invoke(["learn", files / "traces.parquet", "-K", 5, "-o", tmp_path / "r",
                   "--max-iter", 5, "--labels", "none", "--quiet"])
    assert res.exit_code == 0, res.output
    fit = json.loads((tmp_path / "r" / "fit.json").read_text())
    assert fit["labelled_steps"] == 0 and fit["T_s"].startswith("empirical")
    m = AgentMarkovModel.load(tmp_path / "r" / "model.npz")
    assert m.T_s.shape == (fit["n_states"], 5, fit["n_states"])


@pytest.mark.parametrize("extra, word", [
    (["--labels", "3-99"], "labels"), (["--labels", "x"], "labels"),
    (["-K", 0], "latent"), (["--init", "magic"], "init"),
    (["--tx-depends-on", "x,q"], "--tx-depends-on: "), (["--task", "nope.toml"], "task"),
])
def test_learn_bad_options_are_one_line_and_exit_2(files, tmp_path, extra, word):
    res = _invoke(["learn", files / "traces.csv", "-K", 5, "-o", tmp_path / "r", *extra])
    assert res.exit_code == 2 and word in res.output, res.output
    assert not (tmp_path / "r" / "model.npz").exists()


def test_learn_refuses_missing_traces_before_any_work(tmp_path):
    res = _invoke(["learn", tmp_path / "none.csv", "-K", 2, "-o", tmp_path / "r"])
    assert res.exit_code == 2 and "traces" in res.output
    assert not (tmp_path / "r").exists()


def test_spec_file_with_names(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SPECS + "  - PS4: {depends_on: [x]}\n")
    specs = read_spec_file(p)
    assert specs[0] == PS1(0, (3, 4)) and specs[1] == PS3(1, 3.0)
    assert specs[2] == PS4(("x",))
    j = tmp_path / "s.json"
    j.write_text(json.dumps([{"PS3": {"i": 0, "t": 2}}]))
    assert read_spec_file(j) == [PS3(0, 2.0)]


@pytest.mark.parametrize("text, match", [
    ("specs: [{PS9: {i: 0}}]", "unknown specification"),
    ("specs: [{PS1: {i: 0, targets: [1], z: 2}}]", "unknown field"),
    ("specs: [{PS1: {i: pantry, targets: [1]}}]", "unknown latent state 'pantry'"),
    ("specs: [{PS3: {i: 0, t: 0.5}}]", "PS3.t"),
    ("specs: 3", "specs: expected a list"),
    ("nothing: 1", "unknown key"),
    ("specs: [", "not valid YAML"),
    ("specs: []", "holds no specification"),
])
def test_spec_file_errors_name_the_file_and_entry(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(InvalidConfigError, match=match) as e:
        read_spec_file(p)
    assert "bad.yaml" in str(e.value)


def test_parse_labels_and_empirical_T_s(files):
    assert parse_labels("all", 4) is None
    assert parse_labels("none", 4).size == 0
    assert parse_labels("0, 2-3", 4).tolist() == [0, 2, 3]
    from adacorl.amm.data import read_traces

    data = read_traces(files / "traces.parquet")
    T = empirical_T_s(data, 12, 5, smoothing=1e-9)
    assert np.allclose(T.sum(axis=2), 1.0)
    # The kitchen's walker is deterministic: a row seen in the traces puts (almost) all its
    # mass on the true next cell; a row never seen is uniform.
    true = SharedWorkspace.small().task.human_T_s()
    seen = T.max(axis=2) > 0.5
    assert seen.sum() > 20
    assert np.array_equal(T.argmax(axis=2)[seen], true.argmax(axis=2)[seen])
    assert np.allclose(T[~seen], 1.0 / 12)


def test_simulate_report_and_plan_on_the_users_files(files, tmp_path):
    model = tmp_path / "m.npz"
    SharedWorkspace.small().hand_crafted().save(model)
    out = tmp_path / "sim"
    args = ["simulate", "--task", files / "task.toml", "--human", model, "--episodes", 2,
            "--budget", 0, "--max-trials", 20, "--K", 40, "-o", out, "--quiet"]
    res = _invoke(args)
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["episodes"] == 2 and metrics["done"] == 1.0
    eps = sorted((out / "episodes").glob("*.parquet"))
    stamps = [p.stat().st_mtime_ns for p in eps]
    res = _invoke(args)  # resumes: nothing is rerun
    assert res.exit_code == 0 and [p.stat().st_mtime_ns for p in eps] == stamps
    assert json.loads((out / "metrics.json").read_text()) == metrics
    res = _invoke(["report", out])
    assert res.exit_code == 0 and (out / "report.html").exists()
    assert 'id="replay-0"' in (out / "report.html").read_text()
    res = _invoke(["plan", "--task", "shared_workspace_small", "--state", "7,48,1",
                   "--budget", 0, "--max-trials", 10, "--K", 30])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["state"] == [7, 48, 1] and d["search"]["trials"] == 10
    assert d["action_name"] in SharedWorkspace.small().task.robot.actions


@pytest.mark.parametrize("args, word", [
    (["simulate", "--task", "nope.toml"], "task"),
    (["simulate", "--task", "kitchen"], "task"),
    (["simulate", "--task", "shared_workspace_small", "--world", "martian"], "world"),
    (["simulate", "--task", "shared_workspace_small", "--budget", 0], "budget"),
    (["simulate", "--task", "shared_workspace_small", "--scheduler", "nowhere"], "scheduler"),
    (["plan", "--task", "shared_workspace_small", "--state", "1,2"], "state"),
    (["plan", "--task", "shared_workspace_small", "--state", "a,b,c"], "state"),
    (["report", "/nonexistent-run"], "run_dir"),
])
def test_product_command_errors(args, word, tmp_path):
    res = _invoke(args + (["-o", tmp_path / "o"] if args[0] == "simulate" else []))
    assert res.exit_code == 2 and word in res.output, res.output
    assert res.output.count("\n") <= 1


def test_a_two_worker_dask_cluster_gives_the_serial_results(tmp_path):
    pytest.importorskip("distributed")
    cfg = dict(task="shared_workspace_small", episodes=3, budget=None, max_trials=15, K=30)
    serial = simulate(SimulateConfig(**cfg, workers=1), tmp_path / "serial")
    dask = simulate(SimulateConfig(**cfg, workers=2), tmp_path / "dask", scheduler="dask")
    timing = ("decision_p99_s",)
    assert {k: v for k, v in serial.items() if k not in timing} == {
        k: v for k, v in dask.items() if k not in timing}
    for j in range(3):
        a = json.loads((tmp_path / "serial" / "episodes" / f"{j:03d}.json").read_text())
        b = json.loads((tmp_path / "dask" / "episodes" / f"{j:03d}.json").read_text())
        for k in ("wall_s", "decision_p99_s"):
            a.pop(k), b.pop(k)
        assert a == b


def test_closed_loop_sweep_on_dask_equals_serial(tmp_path):
    from adacorl.experiments import table_5_1
    from adacorl.experiments.closed_loop import Config

    kw = dict(domain="shared_workspace", size="small", approaches=("Hand-crafted", "Hybrid-A"),
              n_models=2, n_train=6, n_test=4, n_labelled=2, episodes=2, budget=None,
              max_trials=3, K=30, max_iter=40)
    a = table_5_1.run(Config(**kw, workers=1), out=tmp_path / "a", verbose=0)
    b = table_5_1.run(Config(**kw, workers=2), out=tmp_path / "b", verbose=0, scheduler="dask")
    assert a.rows == b.rows


def test_workflow_api_errors(files):
    with pytest.raises(InvalidConfigError, match="config"):
        learn({"traces": "x"}, "out")
    with pytest.raises(InvalidConfigError, match="config"):
        simulate("config", "out")
    with pytest.raises(InvalidConfigError, match="latent"):
        LearnConfig(traces="t.csv", latent=-1)
    with pytest.raises(InvalidConfigError, match="human"):
        simulate(SimulateConfig(task=str(files / "task.toml")), "o")  # a file has no human


def test_the_learner_reports_every_iteration_to_its_callback(files):
    from adacorl.amm.data import read_traces
    from adacorl.amm.learners import AMMLearner

    seen = []
    data = read_traces(files / "traces.parquet").without_labels()
    lr = AMMLearner(3, max_iter=6, tol=0, random_state=0,
                    callback=lambda run, it, elbo, change: seen.append((run, it, elbo)))
    lr.fit(data, n_states=12, n_actions=5)
    assert [it for _, it, _ in seen] == list(range(1, lr.n_iter_ + 1))
    assert [e for *_, e in seen] == pytest.approx(list(lr.elbo_))
    with pytest.raises(InvalidConfigError, match="callback"):
        AMMLearner(3, callback=5).fit(data, n_states=12, n_actions=5)


def test_written_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    from adacorl._io import atomic_write_text

    p = atomic_write_text(tmp_path / "x.txt", "hi")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_index_arrays_refuse_what_they_cannot_hold_exactly():
    from adacorl._validate import index_array
    from adacorl.errors import InvalidDataError

    for bad in ([True, False], [2.0**70], np.array([2**63], dtype=np.uint64), [0.5]):
        with pytest.raises(InvalidDataError, match="idx"):
            index_array("idx", bad, 10)
    assert index_array("idx", [1.0, 2.0], 10).tolist() == [1, 2]


def test_constraint_files_name_the_file_in_their_errors(tmp_path):
    from adacorl.amm.constraints import ConstraintSet

    bad = tmp_path / "rules.yaml"
    bad.write_text("constraints: [{kind: ratio}")
    with pytest.raises(InvalidConfigError, match="rules.yaml: not valid YAML"):
        ConstraintSet.from_yaml(bad)
    wrong = tmp_path / "rules.json"
    wrong.write_text('{"constraints": 3}')
    with pytest.raises(InvalidConfigError, match="rules.json: constraints: expected a list"):
        ConstraintSet.from_json(wrong)
