import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl import InvalidConfigError
from adacorl.cli import app
from adacorl.experiments import nonparametric as npx
from adacorl.experiments import table_4_2, table_4_3


def _strip(records):
    return [{k: v for k, v in r.items() if k != "fit_seconds"} for r in records]


def test_table_4_2_small_run_writes_results_and_is_reproducible(tmp_path):
    kw = dict(max_iter=3, columns=["MaxEnt", "Unsup", "Semi-Sup"], truncation=3)
    res = table_4_2.run(n_trials=2, seed=1, out=tmp_path, **kw)
    again = table_4_2.run(n_trials=2, seed=1, **kw)
    assert _strip(res.records) == _strip(again.records)
    doc = json.loads((tmp_path / "table-4.2.json").read_text())
    assert doc["summary"]["MaxEnt"]["hamming_train"]["mean"] is None
    assert doc["summary"]["MaxEnt"]["wkl_pi"]["thesis"] == 1.08
    assert doc["summary"]["Unsup"]["wkl_T_x"]["thesis"] == 2.01
    assert doc["config"]["n_trials"] == 2 and len(doc["trials"]) == 6
    assert (tmp_path / "table-4.2.csv").read_text().startswith("metric,column,mean,sd")
    semi = [r for r in res.records if r["column"] == "Semi-Sup"]
    assert all(r["n_changepoints"] == 2 * 19 for r in semi)  # 2 traces of 20 steps
    for r in res.records:
        if r["column"] != "MaxEnt":
            assert 0 <= r["hamming_train"] <= 1 and r["wkl_pi"] >= 0


def test_hybrid_column_obeys_the_global_input():
    cfg = npx.Config(table="table-4.2", n_trials=1, max_iter=4, truncation=3)
    trial = npx.make_trial(cfg, table_4_2.DOMAIN, 0)
    learner, data = npx._hybrid_unsup(trial)
    learner.fit(data, trial.domain.T_s)
    T = learner.model_.T_x_full()
    for x in range(3):
        assert np.all(T[x][trial.no_switch][:, x] >= cfg.no_switch_bound - 1e-6)


def test_no_switch_constraints_cover_every_slot_and_row():
    mask = np.zeros((5, 3), dtype=bool)
    mask[1, [1, 2]] = True
    mask[3, 0] = True
    cs = npx.no_switch_constraints(mask, 4, 0.95)
    assert len(cs) == 2 * 4
    assert {c.kind for c in cs} == {"lower"} and all(c.i == c.x for c in cs)
    assert {(c.s, c.a) for c in cs} == {(1, (1, 2)), (3, (0,))}


def test_highway_global_input_is_half_the_road_without_switching():
    cfg = npx.Config(table="table-4.3", n_trials=1)
    halves = set()
    for index in range(6):
        trial = npx.make_trial(cfg, table_4_3.DOMAIN, index)
        p = trial.domain.decode(np.arange(trial.domain.n_states))[0]
        rows = np.flatnonzero(trial.no_switch.any(axis=1))
        half = tuple(np.unique(p[rows]).tolist())
        assert half in table_4_3.ROAD_HALVES
        assert not np.any(trial.no_switch & ~trial.domain.no_switch_mask())
        # every row of that half the mode cannot leave is given, and nothing else
        assert np.array_equal(trial.no_switch, trial.domain.no_switch_mask() & np.isin(p, half)[:, None])
        halves.add(half)
    assert len(halves) == 2


def test_highway_trial_sizes_follow_the_thesis():
    trial = npx.make_trial(npx.Config(table="table-4.3", n_trials=1), table_4_3.DOMAIN, 0)
    assert trial.domain.n_states == 200 and trial.domain.T_s.shape == (200, 3, 200)
    assert trial.train.n_traces == trial.test.n_traces == 5
    assert np.all(trial.train.lengths == 40) and np.all(trial.test.lengths == 40)


def test_table_4_3_small_run_is_reproducible_and_uses_the_inputs():
    kw = dict(max_iter=3, columns=["Unsup", "Hybrid Semi-Sup"], truncation=3)
    res = table_4_3.run(n_trials=1, seed=2, **kw)
    again = table_4_3.run(n_trials=1, seed=2, **kw)
    assert _strip(res.records) == _strip(again.records)
    unsup, hybrid = res.records
    assert unsup["n_changepoints"] == 0 and hybrid["n_changepoints"] == 2 * 39  # 2 traces of 40
    assert all(0 <= r["hamming_train"] <= 1 and r["wkl_pi"] >= 0 for r in res.records)
    assert res.summary["Hybrid Semi-Sup"]["wkl_T_x"]["thesis"] == 0.64


def test_vi_runs_until_the_elbo_converges_by_default():
    cfg = npx.Config(table="table-4.3")
    assert cfg.max_iter is None and cfg.tol == 1e-6
    trial = npx.make_trial(cfg, table_4_3.DOMAIN, 0)
    assert trial.learner().max_iter == npx.UNCAPPED and trial.learner().tol == 1e-6
    capped = npx.make_trial(npx.Config(table="table-4.3", max_iter=7), table_4_3.DOMAIN, 0)
    assert capped.learner().max_iter == 7


def test_orderings_follow_the_thesis_claims():
    th = {c: {k: {"thesis": v} for k, v in vals.items()}
          for c, vals in table_4_2.THESIS_TABLE_4_2.items()}
    o = npx.orderings(th, "thesis")
    assert o["hamming_train"] == {"aux_improves": True, "hybrid_semi_best": True}
    assert o["wkl_pi"]["amm_beats_maxent"] is True
    assert o["wkl_b_x"]["aux_improves"] is False  # Semi-Sup 0.87 > Unsup 0.85 in the thesis


def test_bad_table_config_names_the_argument():
    with pytest.raises(InvalidConfigError, match="n_changepoint_traces"):
        table_4_2.run(n_trials=1, n_changepoint_traces=9)
    with pytest.raises(InvalidConfigError, match="truncation"):
        table_4_3.run(n_trials=1, truncation=0)
    with pytest.raises(InvalidConfigError, match="columns"):
        table_4_2.run(n_trials=1, columns=["Sup"])
    for bad in (0, 2.5, True):
        with pytest.raises(InvalidConfigError, match="max_iter"):
            table_4_3.run(n_trials=1, max_iter=bad)
    with pytest.raises(InvalidConfigError, match="tol"):
        table_4_3.run(n_trials=1, columns=["Unsup"], max_iter=1, tol=-1.0)


def test_cli_reproduce_table_4_2(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "table-4.2", "--n-trials", "1", "--max-iter", "2",
                                   "--columns", "MaxEnt,Unsup", "--quiet", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "table-4.2.json").exists()
    bad = CliRunner().invoke(app, ["reproduce", "table-4.3", "--truncation", "0", "--quiet",
                                   "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "truncation" in bad.output
    bad = CliRunner().invoke(app, ["reproduce", "table-4.3", "--max-iter", "0", "--quiet",
                                   "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "--max-iter: " in bad.output


def test_cli_help_documents_convergence_and_the_cap():
    for name in ("table-4.2", "table-4.3"):
        res = CliRunner().invoke(app, ["reproduce", name, "--help"], terminal_width=200)
        assert res.exit_code == 0
        text = " ".join(re.sub("[\u2500-\u257f]", " ", res.output).split())  # no box lines
        assert "--max-iter" in text and "until the relative ELBO change" in text


def test_batched_and_slsqp_cvi_give_the_same_hybrid_fit():
    fits = {}
    for solver in ("batched", "slsqp"):
        cfg = npx.Config(table="table-4.2", n_trials=1, max_iter=2, truncation=3, cvi_solver=solver)
        trial = npx.make_trial(cfg, table_4_2.DOMAIN, 1)
        learner, data = npx._hybrid_semi(trial)
        learner.merge_moves = False  # merges would amplify the solvers' 1e-7 differences
        fits[solver] = learner.fit(data, trial.domain.T_s)
    np.testing.assert_allclose(fits["batched"].posterior_.T_x, fits["slsqp"].posterior_.T_x,
                               rtol=1e-5)
    np.testing.assert_allclose(fits["batched"].elbo_, fits["slsqp"].elbo_, rtol=1e-7)


def test_table_run_resumes_from_its_records_and_refuses_another_config(tmp_path, monkeypatch):
    kw = dict(max_iter=3, columns=["MaxEnt", "Unsup"], truncation=3)
    first = table_4_2.run(n_trials=2, seed=2, out=tmp_path, **kw)
    files = sorted((tmp_path / "records").glob("trial-*.json"))
    assert len(files) == 4
    files[-1].unlink()  # as if interrupted before the last (trial, column) finished
    calls = []
    real = npx.run_trial
    monkeypatch.setattr(npx, "run_trial", lambda t, c: calls.append((t.index, c.name)) or real(t, c))
    again = table_4_2.run(n_trials=2, seed=2, out=tmp_path, **kw)
    assert calls == [(1, "Unsup")]  # only the missing record was recomputed
    assert _strip(again.records) == _strip(json.loads(json.dumps(first.to_dict()))["trials"])
    with pytest.raises(InvalidConfigError, match="another configuration"):
        table_4_2.run(n_trials=2, seed=3, out=tmp_path, **kw)


def test_table_4_3_holds_beta_at_the_gem_mean_and_table_4_2_learns_it():
    from adacorl.amm.priors import gem_mean

    kw = dict(n_trials=1, columns=["Unsup"], max_iter=2, truncation=3)
    assert table_4_3.run(**kw).config.beta == table_4_3.DEFAULT_BETA == "prior-mean"
    assert table_4_2.run(**kw).config.beta == "learned"
    cfg = npx.Config(table="table-4.3", n_trials=1, max_iter=3, truncation=3, gamma=2.0,
                     beta="prior-mean")
    trial = npx.make_trial(cfg, table_4_3.DOMAIN, 0)
    fit = trial.learner().fit(trial.train.without_labels(), trial.domain.T_s)
    np.testing.assert_array_equal(fit.beta_, gem_mean(2.0, 3))  # held, not moved
    learned = npx.make_trial(npx.Config(table="table-4.3", n_trials=1, max_iter=3, truncation=3),
                             table_4_3.DOMAIN, 0)
    fit = learned.learner().fit(learned.train.without_labels(), learned.domain.T_s)
    assert not np.allclose(fit.beta_, gem_mean(1.0, 3))  # beta* moves off the GEM mean


def test_uniform_beta_is_held_at_one_over_k_plus_one():
    cfg = npx.Config(table="table-4.3", n_trials=1, max_iter=3, truncation=3, beta="uniform")
    trial = npx.make_trial(cfg, table_4_3.DOMAIN, 0)
    fit = trial.learner().fit(trial.train.without_labels(), trial.domain.T_s)
    np.testing.assert_array_equal(fit.beta_, np.full(4, 0.25))  # K = 3 slots and the rest
    res = table_4_3.run(n_trials=1, columns=["Unsup"], max_iter=2, truncation=3, beta="uniform")
    assert res.config.beta == "uniform"


def test_bad_beta_choice_names_the_argument():
    for bad in ("mean", None, 0.5, np.full(5, 0.2)):  # an array is the learner's beta, not this
        with pytest.raises(InvalidConfigError, match="beta"):
            table_4_3.run(n_trials=1, beta=bad)
    res = CliRunner().invoke(app, ["reproduce", "table-4.3", "--beta", "fixed", "--quiet"])
    assert res.exit_code == 2 and "beta" in res.output


def test_cli_beta_option_overrides_the_table_default(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "table-4.3", "--n-trials", "1", "--max-iter", "2",
                                   "--truncation", "3", "--columns", "Unsup", "--beta", "learned",
                                   "--quiet", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "table-4.3.json").read_text())["config"]["beta"] == "learned"


def test_learner_is_told_p_c_learner_while_the_indicators_keep_p_c():
    def changepoints(**kw):
        cfg = npx.Config(table="table-4.3", n_trials=1, p_c=0.8, **kw)
        return npx.make_trial(cfg, table_4_3.DOMAIN, 0).with_changepoints()

    told = changepoints()
    assert told.p_c == 0.8
    trusted = changepoints(p_c_learner=1.0)
    assert trusted.p_c == 1.0
    assert np.array_equal(told.c, trusted.c)  # the same noisy indicators, only the trust differs
    trial = npx.make_trial(npx.Config(table="table-4.3", n_trials=1, p_c=1.0), table_4_3.DOMAIN, 0)
    exact = trial.with_changepoints()
    for i in trial.changepoint_traces:  # p_c = 1: each indicator is 1[x_{t+1} = x_t]
        lo, hi = trial.train.offsets[i], trial.train.offsets[i + 1]
        x = trial.train.x[lo:hi]
        assert np.array_equal(exact.c[lo:hi - 1], (x[1:] == x[:-1]).astype(np.int64))
    assert np.sum(told.c[told.c >= 0] != exact.c[exact.c >= 0]) > 0  # 0.8 flips some


def test_bad_p_c_names_the_argument():
    for name, bad in (("p_c", 0.5), ("p_c", 1.2), ("p_c_learner", 0.3), ("p_c_learner", True),
                      ("p_c_learner", "high")):
        with pytest.raises(InvalidConfigError, match=f"{name}: must be a number in"):
            npx.Config(table="table-4.3", **{name: bad})
    res = CliRunner().invoke(app, ["reproduce", "table-4.3", "--p-c-learner", "0.4", "--quiet"])
    assert res.exit_code == 2 and "--p-c-learner: " in res.output


def test_cli_p_c_options_reach_the_config(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "table-4.3", "--n-trials", "1", "--max-iter", "2",
                                   "--truncation", "3", "--columns", "Semi-Sup", "--p-c", "0.95",
                                   "--p-c-learner", "1", "--quiet", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    cfg = json.loads((tmp_path / "table-4.3.json").read_text())["config"]
    assert cfg["p_c"] == 0.95 and cfg["p_c_learner"] == 1.0
