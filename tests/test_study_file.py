"""The study file, the balanced Latin square and the least-filled cell."""

from __future__ import annotations

import itertools

import pytest

from adacorl.errors import InvalidConfigError
from adacorl.study import TABLE_5_3, balanced_latin_square, least_filled, load_study, parse_study
from adacorl.study.stages import stages_of

from _study_helpers import TINY, tiny_toml


def test_defaults_are_the_thesis_design(tmp_path):
    st = load_study(tiny_toml(tmp_path / "s.toml"))
    assert st.items == TABLE_5_3 and len(st.items) == 9 and st.scale == 7
    assert [i.id for i in st.items if i.reverse] == ["Q3", "Q7", "Q8", "Q9"]
    kinds = [s.kind for s in stages_of(st, ["Silent", "Hand-crafted"])]
    assert kinds == ["consent", "demographics", "episode", "episode", "likert", "episode",
                     "likert", "open", "done"]


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_balanced_latin_square_oracle(n):
    rows = balanced_latin_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for pos in range(n):  # each condition equally often in each position
        counts = [sum(r[pos] == c for r in rows) for c in range(n)]
        assert len(set(counts)) == 1
    follows = {(a, b): 0 for a, b in itertools.permutations(range(n), 2)}
    for r in rows:  # each condition right after each other one equally often
        for a, b in zip(r, r[1:]):
            follows[(a, b)] += 1
    assert len(set(follows.values())) == 1


def test_least_filled_takes_the_first_of_equals():
    assert least_filled([2, 1, 1, 3]) == 1
    assert least_filled([0, 0]) == 0


@pytest.mark.parametrize("patch, word", [
    ({"study": {"task": "kitchen"}}, "study.task"),
    ({"study": {"size": "huge"}}, "study.size"),
    ({"study": {"budget": 1.0, "step_seconds": 0.5}}, "study.budget"),
    ({"study": {"repetitions": 0}}, "study.repetitions"),
    ({"study": {"colour": "red"}}, "study.colour"),
    ({"conditions": []}, "conditions"),
    ({"conditions": [{"name": "A", "robot": "psychic"}]}, "conditions[0].robot"),
    ({"conditions": [{"name": "A"}, {"name": "A"}]}, "conditions[1].name"),
    ({"conditions": [{"name": "A", "model": "m.pkl"}]}, "conditions[0].model"),
    ({"training": {"condition": "Nope"}}, "training.condition"),
    ({"questionnaire": {"scale": 1}}, "questionnaire.scale"),
    ({"questionnaire": {"items": [{"id": "Q 1", "text": "x"}]}}, "questionnaire.items[0].id"),
])
def test_bad_fields_are_named(patch, word):
    d = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in TINY.items()}
    for k, v in patch.items():
        if isinstance(v, dict):
            d[k] = {**d.get(k, {}), **v}
        else:
            d[k] = v
    with pytest.raises(InvalidConfigError, match=word.replace("[", r"\[").replace("]", r"\]")):
        parse_study(d)


def test_handover_refuses_communication_robots():
    d = {"study": {"task": "handover"}, "conditions": [{"name": "A", "robot": "pomdp"}]}
    with pytest.raises(InvalidConfigError, match=r"conditions\[0\]\.robot"):
        parse_study(d)


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InvalidConfigError, match="no study file"):
        load_study(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\n")
    with pytest.raises(InvalidConfigError, match="not valid TOML"):
        load_study(bad)
