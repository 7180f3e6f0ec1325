"""``adacorl learn`` checks names and specs against the data: a spec file naming another
number of latent states than ``--latent`` is refused, labels that break a PS1 spec are
warned about (with where), and the learn report shows the given names."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from adacorl.amm.data import Trajectories
from adacorl.amm.label_check import ps1_label_conflicts
from adacorl.amm.spec_files import read_spec_document
from adacorl.amm.specs import PS1, PS3
from adacorl.cli import app
from adacorl.errors import InvalidConfigError

RUN = CliRunner()


def _traces(tmp_path):
    # two traces; trace 1 goes 0 -> 2 at its step 2, which "PS1: 0 -> {2}" forbids
    s = [np.array([0, 1, 2, 1, 0]), np.array([1, 1, 0, 2, 2, 1])]
    a = [np.array([0, 1, 1, 0, 1]), np.array([1, 0, 0, 1, 0, 1])]
    x = [np.array([0, 0, 1, 1, 1]), np.array([1, 1, 0, 2, 2, 2])]
    tr = Trajectories.from_lists(s, a, x)
    tr.to_csv(tmp_path / "t.csv")
    return tr


def test_ps1_conflicts_name_the_spec_and_the_places(tmp_path):
    tr = _traces(tmp_path)
    lines = ps1_label_conflicts([PS1(0, (2,)), PS1(1, (2,)), PS3(0, 2)], tr,
                                names=["a", "b", "c"])
    assert lines == ["labels break PS1 ('a' -> {'c'} impossible): 1 labelled step(s) make "
                     "that transition (trace 1 step 2)"]
    assert ps1_label_conflicts([PS1(0, (2,), s=[1])], tr) == []  # (s_t = 0 there)
    assert ps1_label_conflicts([PS1(0, (2,))], tr.without_labels()) == []


def test_a_spec_file_naming_other_latent_states_than_K_is_refused(tmp_path):
    p = tmp_path / "specs.yaml"
    p.write_text("latent: [a, b, c]\nspecs:\n  - PS1: {i: a, targets: [c]}\n")
    with pytest.raises(InvalidConfigError, match=r"names 3 latent states \(a, b, c\) but the "
                                                 r"model has latent = 2 \(--latent\)"):
        read_spec_document(p, n_latent=2)
    specs, names = read_spec_document(p, n_latent=3)
    assert names == ["a", "b", "c"] and len(specs) == 1
    q = tmp_path / "idx.yaml"
    q.write_text("specs:\n  - PS3: {i: 4, t: 2}\n")
    with pytest.raises(InvalidConfigError, match=r"idx.yaml: specs\[0\]: .*latent state 4 "
                                                 r"outside \[0, 2\).*--latent"):
        read_spec_document(q, n_latent=2)


def test_learn_warns_refuses_and_names_through_the_cli(tmp_path):
    _traces(tmp_path)
    specs = tmp_path / "specs.yaml"
    specs.write_text("latent: [pantry, cook]\nspecs:\n  - PS1: {i: pantry, targets: [cook]}\n")
    base = ["learn", str(tmp_path / "t.csv"), "--specs", str(specs), "--max-iter", "3",
            "--quiet"]
    res = RUN.invoke(app, base + ["-K", "3", "-o", str(tmp_path / "r3")])
    assert res.exit_code == 2 and res.output.startswith("error: specs.yaml: latent: names 2")
    specs.write_text("latent: [pantry, cook, wrap]\n"
                     "specs:\n  - PS1: {i: pantry, targets: [wrap]}\n")
    res = RUN.invoke(app, base + ["-K", "3", "-o", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "warning: labels break PS1 ('pantry' -> {'wrap'} impossible)" in res.output
    fit = json.loads((tmp_path / "r" / "fit.json").read_text())
    assert fit["latent_names"] == ["pantry", "cook", "wrap"] and len(fit["warnings"]) == 1
    assert "warning: labels break PS1" in (tmp_path / "r" / "log.txt").read_text()
    res = RUN.invoke(app, ["report", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    page = (tmp_path / "r" / "report.html").read_text()
    assert ">pantry<" in page and ">wrap<" in page and ">x0<" not in page
    assert "warning: labels break PS1" in page
