"""Tables 5.1 / 5.2 (the closed-loop engine) on the small tasks: the hybrid inputs compile to
the constraints they promise and the ground truth satisfies them, the handover's test traces
hold intent sequences absent from training, and a run folder resumes to the same table."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.amm.specs import PS1, PS2, PS3, PS4, compile_specs
from adacorl.cli import app
from adacorl.domains.handover import HELD_OUT_RECIPE, TRAIN_RECIPE, Handover
from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidConfigError
from adacorl.experiments import closed_loop
from adacorl.experiments.closed_loop import Config


def _rows_hold(model, constraints) -> None:
    """Every constraint holds on every row it selects of ``model.T_x``."""
    T = model.T_x_full()
    K, S, A = model.n_latent, model.n_states, model.n_actions
    for c in constraints:
        xs = range(K) if c.x is None else np.atleast_1d(c.x)
        ss = range(S) if c.s is None else np.atleast_1d(c.s)
        aa = range(A) if c.a is None else np.atleast_1d(c.a)
        eq, coef, text = c.coefficients(K, 1e-3)
        for x in xs:
            for s in ss:
                for a in aa:
                    v = float(coef @ T[x, s, a])
                    assert (abs(v) < 1e-12) if eq else (v >= -1e-12), (c, x, s, a, text)


@pytest.mark.parametrize("domain", [SharedWorkspace.small(), Handover.small()],
                         ids=["shared_workspace", "handover"])
def test_hybrid_inputs_compile_to_the_intended_constraints(domain):
    specs = domain.hybrid_inputs()
    P = domain.human.next_intent()
    K, S, A = domain.human.n_latent, domain.human.n_states, domain.human.n_actions
    ps1 = [p for p in specs if isinstance(p, PS1)]
    ps2 = [p for p in specs if isinstance(p, PS2)]
    ps3 = [p for p in specs if isinstance(p, PS3)]
    # PS1: exactly the next goals the structure never takes; PS2 equal pairs; PS3 each goal.
    assert {(p.i, j) for p in ps1 for j in p.targets} == {
        (x, j) for x in range(K) for j in range(K) if j != x and P[x, j] == 0}
    assert all(P[p.i, p.j] == P[p.i, p.k] > 0 for p in ps2)
    assert sorted(p.i for p in ps3) == list(range(K))
    assert [p.t for p in sorted(ps3, key=lambda p: p.i)] == [lo for lo, _ in domain.human.durations]
    assert 10 <= len(specs) <= 20  # "about 10 high-level inputs" (thesis Sec. 5.6.3)
    compiled = compile_specs(specs, K, S, A)
    kinds = {c.kind for c in compiled.constraints}
    assert kinds == ({"upper", "lower", "ratio"} if ps2 else {"upper", "lower"})
    assert compiled.tx_depends_on is None
    # True knowledge: the hand-crafted (Markovian) model satisfies every constraint.
    _rows_hold(domain.hand_crafted(), compiled.constraints)
    # Hybrid-B adds PS4: the next goal depends on the previous goal only.
    b = compile_specs(specs + [PS4(("x",))], K, S, A)
    assert b.tx_depends_on == ("x",) and len(b.constraints) == len(compiled.constraints)


def _pairs(traces) -> set[tuple[int, int]]:
    """(cabinet, stove) intent pairs that follow each other in ``traces``."""
    out = set()
    for i in range(traces.n_traces):
        x = traces.x[traces.offsets[i]:traces.offsets[i + 1]]
        change = x[np.flatnonzero(np.diff(x)) + 1]
        seq = np.concatenate([x[:1], change])
        out |= {(int(p), int(q)) for p, q in zip(seq, seq[1:]) if p < 3}
    return out


def test_handover_test_traces_hold_sequences_absent_from_training():
    h = Handover.small()
    train = h.train_traces(8, seed=0)
    test = h.test_traces(8, seed=1)
    allowed = {(c, s) for c in range(3) for s in (3, 4) if TRAIN_RECIPE[c][s] > 0}
    held_out = {(c, s) for c in range(3) for s in (3, 4) if HELD_OUT_RECIPE[c][s] > 0}
    assert _pairs(train) == allowed
    half = test.n_traces // 2
    first = _pairs(type(test)(test.s[:test.offsets[test.n_traces - half]],
                              test.a[:test.offsets[test.n_traces - half]],
                              test.offsets[:test.n_traces - half + 1],
                              x=test.x[:test.offsets[test.n_traces - half]]))
    assert first == allowed
    assert _pairs(test) == allowed | held_out
    # The ground truth of the world mixes both (the full recipe).
    P = h.human.next_intent()
    assert all(P[c, s] == 0.5 for c in range(3) for s in (3, 4))


def _small(**kw) -> Config:
    base = dict(domain="shared_workspace", size="small", approaches=("Hand-crafted", "Hybrid-A"),
                n_models=2, n_train=6, n_test=4, n_labelled=2, episodes=2, budget=None,
                max_trials=3, K=30, max_iter=40, workers=1)
    base.update(kw)
    return Config(**base)


def _table(out) -> dict:
    rows = json.loads((out / "table-5.1.json").read_text())["rows"]
    return {a: {k: v for k, v in r.items()} for a, r in rows.items()}


def test_an_interrupted_run_resumes_to_the_same_table(tmp_path):
    from adacorl.experiments import table_5_1

    full = table_5_1.run(_small(), out=tmp_path / "a", verbose=0)
    # What a run killed after its first episode leaves behind: the models and one episode.
    part = tmp_path / "b"
    cfg = _small(workers=2)
    (part).mkdir()
    (part / "config.json").write_text(json.dumps(cfg.to_dict()))
    closed_loop.learn_models(cfg, part, verbose=0)
    closed_loop.run_job(cfg.to_dict(), str(part), "Hybrid-A", 1)
    resumed = table_5_1.run(cfg, out=part, verbose=0)
    assert _table(tmp_path / "a") == _table(part)
    assert resumed.rows == full.rows
    # Episode records are written beside their summaries, as Parquet.
    from adacorl.sim import load_records

    rec = load_records(part / "episodes" / "hybrid_a" / "001.parquet")[0]
    assert rec.meta == {"approach": "Hybrid-A", "episode": 1} and rec.steps > 0
    # The table's reward is the mean of its episodes.
    eps = [json.loads((part / "episodes" / "hybrid_a" / f"{j:03d}.json").read_text())
           for j in range(2)]
    assert resumed.rows["Hybrid-A"]["reward"] == pytest.approx(np.mean([e["reward"] for e in eps]))
    # Another configuration in the same folder is refused, naming the folder.
    with pytest.raises(InvalidConfigError, match="out"):
        table_5_1.run(_small(seed=1), out=part, verbose=0)


def test_config_errors_name_the_option():
    for kw, name in [({"domain": "lab"}, "domain"), ({"size": "huge"}, "size"),
                     ({"approaches": ("Oracle",)}, "approaches"),
                     ({"n_labelled": 9, "n_train": 4}, "n_labelled"),
                     ({"budget": None, "max_trials": None}, "budget"),
                     ({"episodes": 0}, "episodes")]:
        with pytest.raises(InvalidConfigError, match=name):
            _small(**kw)


def test_cli_runs_table_5_2_small_and_refuses_a_bad_size(tmp_path):
    out = tmp_path / "t52"
    res = CliRunner().invoke(app, [
        "reproduce", "table-5.2", "--size", "small", "--models", "1", "--episodes", "1",
        "--budget", "0", "--max-trials", "2", "--K", "20", "--workers", "1",
        "--approaches", "Hand-crafted", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "handovers" in res.output and (out / "table-5.2.csv").exists()
    doc = json.loads((out / "table-5.2.json").read_text())
    rows = doc["rows"]  # the column is named for what it holds; the thesis's reward is the
    assert 0 <= rows["Hand-crafted"]["handovers"] <= 3 and "metric" not in rows["Hand-crafted"]
    assert set(doc["thesis"]["Hand-crafted"]) >= {"team_reward", "handovers"}  # team reward
    assert "handover task" not in doc["notes"]["task"] and "small" in doc["notes"]["task"]
    assert "a handover" in doc["notes"]["reward"] and "handovers" in doc["notes"]["columns"]
    assert "reward: " in res.output  # the printout says what reward it ran with
    res = CliRunner().invoke(app, ["reproduce", "table-5.1", "--size", "huge", "--out",
                                   str(tmp_path / "x"), "--quiet"])
    assert res.exit_code == 2 and "size" in res.output
