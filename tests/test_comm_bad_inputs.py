"""The communication spec refuses every bad input with a ValueError subclass naming the
part: bools as probabilities, strings as costs, malformed (rho_a, rho_b) pairs, a string
where a list of names belongs, and an interruption interval so large that the joint model
cannot exist (refused from the sizes, before anything is allocated)."""

from __future__ import annotations

import time

import pytest

from adacorl.comm import Command, CostModel, Inform, Responses
from adacorl.errors import InvalidModelError


@pytest.mark.parametrize("make, match", [
    (lambda: Responses(p_r=True), r"responses.p_r: expected a probability, got True"),
    (lambda: Inform("i", "poured", compliance=True), r"i.compliance: expected a probability"),
    (lambda: Inform("i", "poured", avoid="cup"), r"i.avoid: expected a list of names, got 'cup'"),
    (lambda: Command("c", "cup", when_human_in="pantry"), r"c.when_human_in: expected a list"),
    (lambda: CostModel(rho_a="1"), r"cost.rho_a: expected a number, got '1'"),
    (lambda: CostModel(rho_b="lots"), r"cost.rho_b: expected a number, got 'lots'"),
    (lambda: CostModel(commitment_penalty="-5"), r"cost.commitment_penalty: expected a number"),
    (lambda: CostModel(per_type={"ask": 3.0}), r"cost.per_type.ask: expected a pair \(rho_a, "
                                                 r"rho_b\), got 3.0"),
    (lambda: CostModel(per_type={"ask": (1.0,)}), r"cost.per_type.ask: expected a pair"),
    (lambda: CostModel(per_type={"ask": (True, 2.0)}), r"cost.per_type.ask.rho_a: expected a "
                                                        r"number, got True"),
    (lambda: CostModel(h=True), r"cost.h: expected an interval of >= 1 steps, got True"),
])
def test_bad_communication_inputs_are_named(make, match):
    with pytest.raises(InvalidModelError, match=match) as info:
        make()
    assert isinstance(info.value, ValueError)


def test_an_interval_too_large_for_the_joint_model_is_refused_at_once():
    from adacorl.comm import CommSpec, compile_comm
    from adacorl.domains.kitchen import SharedWorkspace

    k = SharedWorkspace.small()
    spec = CommSpec(messages=(Inform("inform_cup1", "poured_cup1"),),
                    cost=CostModel(h=10**9))
    t0 = time.perf_counter()
    with pytest.raises(InvalidModelError, match=r"cost.h: .* progress states \(S_E = 32 x 2 "
                                                r"message slots x 1,000,000,000 steps since "
                                                r"the last message x 2 announced intents\)"
                                                r".*shorter interruption"):
        compile_comm(k.task, k.hand_crafted(), spec)
    assert time.perf_counter() - t0 < 5  # no hang, nothing allocated
