"""Properties of the communication spec: whatever the cost model, responses and messages,
the answer is a spec or an adacorl error that is a ValueError, promptly; never another
exception type. Bounded under the "ci" profile, many more examples under `make fuzz`."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from adacorl.comm import Ask, Command, CommSpec, CostModel, Inform, Responses
from test_property_task import _check, _leaf  # noqa: F401  (the shared outcome check)

_num = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 10**12),
                 st.booleans(), st.text(max_size=3), st.none(), st.lists(st.floats(), max_size=3))


@given(rho_a=_num, rho_b=_num, h=_num, reward=_num, penalty=_num,
       per_type=st.dictionaries(st.sampled_from(["ask", "inform", "command", "x"]),
                                st.one_of(_num, st.tuples(_num, _num), st.tuples(_num)),
                                max_size=2),
       p=st.tuples(_num, _num, _num), compliance=_num,
       names=st.one_of(st.text(max_size=3), st.lists(st.text(max_size=3), max_size=2)))
def test_random_communication_specs_build_or_name_the_part(rho_a, rho_b, h, reward, penalty,
                                                           per_type, p, compliance, names):
    cost = _check(lambda: CostModel(rho_a=rho_a, rho_b=rho_b, h=h, commitment_reward=reward,
                                    commitment_penalty=penalty, per_type=per_type), "cost")
    responses = _check(lambda: Responses(*p), "responses")
    msgs = [_check(lambda: Inform("i", "ev", avoid=names, compliance=compliance), "inform"),
            _check(lambda: Command("c", "t", when_human_in=names, compliance=compliance),
                   "command"), Ask()]
    if cost is not None and responses is not None:
        spec = _check(lambda: CommSpec(tuple(m for m in msgs if m is not None), cost,
                                       responses), "spec")
        assert spec is None or spec.names()
