"""A small version of ``adacorl reproduce active-learning`` (resumable, Dask equals serial,
curves in the HTML report) and the ``suggest-labels`` / ``suggest-specs`` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.amm.spec_files import read_spec_file
from adacorl.cli import app
from adacorl.domains.highway import Highway
from adacorl.errors import InvalidConfigError
from adacorl.experiments import active_learning as al

SMALL = dict(domains=("sandwich", "highway"), n_seeds=2, rounds=2, max_iter=20,
             n_train=(("sandwich", 3), ("highway", 4)), n_test=(("sandwich", 2), ("highway", 2)),
             segments_per_round=3, n_samples=4)


def _records(folder):
    return {p.name: p.read_text() for p in sorted((folder / "records").glob("*.json"))}


def test_small_run_resumes_and_reports(tmp_path):
    cfg = al.Config(**SMALL)
    res = al.run(cfg, tmp_path / "run", verbose=0)
    recs = _records(tmp_path / "run")
    assert len(recs) == 2 * 2 * (1 + 2 * 4)  # domains x seeds x (Sup + units x acquisitions)
    s = res["summary"]
    for domain in ("sandwich", "highway"):
        for unit in ("trace", "segment"):
            for acq in ("random", "entropy", "eig", "density"):
                v = s[domain]["units"][unit][acq]
                assert v["n_seeds"] == 2 and len(v["curve"]["x"]) == 3  # start + 2 rounds
                assert np.all(np.diff(v["curve"]["x"]) > 0)  # labels only grow
                for k in ("wkl_T_x", "hamming_train", "hamming_test"):
                    assert all(np.isfinite(v["curve"][k]))
    for acq in ("entropy", "eig", "density"):  # the first fit is the same for every acquisition
        for k in ("wkl_T_x", "hamming_test"):
            assert s["sandwich"]["units"]["trace"][acq]["curve"][k][0] == \
                s["sandwich"]["units"]["trace"]["random"]["curve"][k][0]
    assert res["commit"] is None or len(res["commit"]) >= 7
    md = al.results_markdown(res)
    assert "**sandwich, segments**" in md and "| random |" in md and "gap:wkl_T_x" in md
    # a rerun reads every record back and changes none
    again = al.run(cfg, tmp_path / "run", verbose=0)
    assert _records(tmp_path / "run") == recs and again["summary"] == res["summary"]
    # another configuration in the same folder is refused
    with pytest.raises(InvalidConfigError, match="out: .* holds a run with another"):
        al.run(al.Config(**{**SMALL, "rounds": 1}), tmp_path / "run", verbose=0)
    from adacorl.viz.report import report_run

    page = report_run(tmp_path / "run").read_text()
    assert "Labelling curves" in page and "<svg" in page and "labels to 10 % of Sup" in page


def test_dask_gives_the_serial_records(tmp_path):
    cfg = al.Config(**{**SMALL, "domains": ("highway",), "n_seeds": 1,
                       "acquisitions": ("random", "eig")})
    al.run(cfg, tmp_path / "serial", verbose=0)
    al.run(cfg, tmp_path / "dask", workers=2, scheduler="dask", verbose=0)
    a, b = _records(tmp_path / "serial"), _records(tmp_path / "dask")
    assert a.keys() == b.keys()
    drop = ("seconds", "cpu_seconds")
    for k in a:
        ra, rb = json.loads(a[k]), json.loads(b[k])
        assert {x: v for x, v in ra.items() if x not in drop} == \
            {x: v for x, v in rb.items() if x not in drop}


def test_labels_to_reach_and_goal():
    assert al.labels_to_reach([1, 2, 3], [0.5, 0.2, 0.1], 0.2) == 2
    assert al.labels_to_reach([1, 2], [0.5, 0.4], 0.1) is None
    recs = []
    for acq, ys in (("random", [1.0, 0.8, 0.5, 0.2]), ("eig", [1.0, 0.15, 0.12, 0.1])):
        recs.append({"domain": "highway", "unit": "trace", "acquisition": acq, "seed": 0,
                     "points": [{"n_traces": i + 1, "n_steps": 40 * (i + 1), "wkl_T_x": y,
                                 "hamming_train": y, "hamming_test": y}
                                for i, y in enumerate(ys)]})
    recs.append({"domain": "highway", "unit": "trace", "acquisition": "Sup", "seed": 0,
                 "points": [{"n_traces": 10, "n_steps": 400, "wkl_T_x": 0.1,
                             "hamming_train": 0.1, "hamming_test": 0.1}]})
    cfg = al.Config(domains=("highway",), units=("trace",), acquisitions=("random", "eig"),
                    n_seeds=1)
    u = al.summarise(cfg, recs)["highway"]["units"]["trace"]
    assert u["eig"]["labels_to_reach"]["rel:wkl_T_x"] == 4  # 0.10 <= 0.11 at 4 traces
    assert u["random"]["labels_to_reach"]["rel:wkl_T_x"] is None  # not within 4 traces
    assert not u["random"]["reached"]["rel:wkl_T_x"]
    assert u["eig"]["goal_met"]["rel:wkl_T_x"] is None  # random needs > 4: 4 <= 0.5 * ? unknown
    assert u["eig"]["labels_to_reach"]["gap:wkl_T_x"] == 2  # 0.15 <= 0.1 + 0.1 * 0.9
    assert u["eig"]["goal_met"]["gap:wkl_T_x"] is True  # random > 4 traces, eig 2 <= 0.5 * 4
    assert al.reach_cell(u["random"], "rel:wkl_T_x") == ">4"
    assert al.reach_cell(u["eig"], "gap:wkl_T_x") == "2 (goal met)"
    # the rounds decide it both ways where both curves get there
    assert al._goal(3, 9, 6, 9, 10) is True and al._goal(4, 9, 6, 9, 10) is False
    assert al._goal(None, 9, 10, 12, 20) is False and al._goal(None, 4, 10, 12, 20) is None
    # random beyond its last count (9) but at most the total (20): 4 <= 4.5 for certain,
    # 11 > 10 never, 6 cannot be told
    assert al._goal(4, 9, None, 9, 20) is True and al._goal(11, 12, None, 9, 20) is False
    assert al._goal(6, 9, None, 9, 20) is None


def test_bad_config():
    with pytest.raises(InvalidConfigError, match="acquisitions: expected distinct names"):
        al.Config(acquisitions=("random", "bald"))
    with pytest.raises(InvalidConfigError, match=r"rounds: n_start \+ rounds \* batch = 12"):
        al.Config(rounds=11)
    with pytest.raises(InvalidConfigError, match="scheduler"):
        al.run(al.Config(**SMALL), "unused", scheduler="nowhere", verbose=0)


def test_missing_overcooked_data_is_refused_before_any_work(tmp_path, monkeypatch):
    from adacorl.errors import InvalidDataError

    monkeypatch.setenv("ADACORL_OVERCOOKED_DATA", str(tmp_path / "nowhere"))
    cfg = al.Config(**{**SMALL, "domains": ("sandwich", "overcooked"),
                       "n_train": (("sandwich", 3), ("overcooked", 3)),
                       "n_test": (("sandwich", 2), ("overcooked", 2))})
    with pytest.raises(InvalidDataError, match="data_dir: .* is not a folder"):
        al.run(cfg, tmp_path / "run", verbose=0)
    assert not (tmp_path / "run").exists()


# ------------------------------------------------------------------ the commands
@pytest.fixture(scope="module")
def traces(tmp_path_factory):
    d = tmp_path_factory.mktemp("active")
    Highway().generate(6, length=20, seed=1).to_csv(d / "traces.csv")
    return d


def _run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_suggest_labels_command(traces, tmp_path):
    args = ["suggest-labels", traces / "traces.csv", "-K", 2, "--labels", "0,1", "--budget", 2,
            "--unit", "segment", "--segment-length", 5, "--acquisition", "eig", "--n-samples", 4,
            "--max-iter", 20, "--json", "--out", tmp_path / "s.json"]
    res = _run(args)
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert [r["rank"] for r in got["picked"]] == [1, 2]
    assert all(r["trace"] >= 2 for r in got["picked"])  # traces 0, 1 are labelled
    assert json.loads((tmp_path / "s.json").read_text()) == got
    assert json.loads(_run(args).stdout) == got  # same seed, same answer
    table = _run([a for a in args if a not in ("--json",)][:-2])  # the table, no file
    assert table.exit_code == 0 and "label next (eig, segments)" in table.stdout


@pytest.mark.parametrize("extra,needle", [
    (["--unit", "step"], "error: --unit: expected one of"),
    (["--acquisition", "bald"], "error: --acquisition: expected one of"),
    (["--budget", 9], "error: --budget: 9 traces asked for but only 4 unlabelled"),
])
def test_suggest_labels_bad_input_is_one_line(traces, extra, needle):
    res = _run(["suggest-labels", traces / "traces.csv", "-K", 2, "--labels", "0,1",
                "--max-iter", 5, *extra])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(needle), res.stderr


def test_suggest_specs_command_writes_accepted_statements(traces, tmp_path):
    spec = tmp_path / "specs.yaml"
    res = _run(["suggest-specs", traces / "traces.csv", "-K", 2, "--top", 3, "--accept", "1",
                "--specs", spec, "--max-iter", 20, "--json"])
    assert res.exit_code == 0, res.output
    cands = json.loads(res.stdout)
    assert len(cands) <= 3 and cands[0]["change"] >= cands[-1]["change"]
    assert [repr(s) for s in read_spec_file(spec)] == [cands[0]["spec"]]
    res = _run(["suggest-specs", traces / "traces.csv", "-K", 2, "--accept", "1"])
    assert res.exit_code == 2 and res.stderr.startswith("error: --specs: give the spec file")


def test_suggest_specs_interactive_asks_about_each(traces, tmp_path):
    spec = tmp_path / "asked.yaml"
    res = CliRunner().invoke(app, [str(a) for a in (
        "suggest-specs", traces / "traces.csv", "-K", 2, "--top", 2, "--interactive",
        "--specs", spec, "--max-iter", 20)], input="n\ny\n")
    assert res.exit_code == 0, res.output
    assert res.output.count("accept?") == 2
    got = read_spec_file(spec)
    assert len(got) == 1  # the second candidate, accepted
    assert "statements to confirm" in res.output and "evidence" in res.output



def test_an_overcooked_curve(tmp_path, monkeypatch):
    """The human data path: subtask annotations as labels, wKL against the Sup fit."""
    import importlib.util

    if importlib.util.find_spec("overcooked_ai_py") is None:
        pytest.skip("the overcooked-ai package (the human data) is not installed")
    monkeypatch.setenv("ADACORL_CACHE_DIR", str(tmp_path / "cache"))
    cfg = al.Config(domains=("overcooked",), n_train=(("overcooked", 3),),
                    n_test=(("overcooked", 2),), max_steps=60, rounds=2, max_iter=10,
                    n_samples=4, n_seeds=1)
    rec = al.run_job(cfg, "overcooked", "segment", "entropy", 0)
    assert [p["n_traces"] for p in rec["points"]][0] == 1
    steps = [p["n_steps"] for p in rec["points"]]
    assert steps == sorted(steps) and steps[-1] > steps[0]
    assert all(0 <= p["hamming_test"] <= 1 and p["wkl_T_x"] >= 0 for p in rec["points"])
    sup = al.run_job(cfg, "overcooked", "trace", "Sup", 0)
    assert sup["points"][0]["wkl_T_x"] == pytest.approx(0.0, abs=1e-12)  # its own reference
