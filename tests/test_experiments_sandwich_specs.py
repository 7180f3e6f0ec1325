"""The sandwich task's high-level inputs (Table 4.4 hybrid column): ~20 of them, true for the
hand-crafted AMM, compiled to C3 (task order) and C4 (minimum durations)."""

import numpy as np
import pytest

from adacorl.amm.specs import PS1, PS3, compile_specs
from adacorl.domains.sandwich import SandwichTask
from adacorl.experiments.sandwich_specs import sandwich_high_level_inputs
from adacorl.errors import InvalidConfigError


def test_about_twenty_inputs_of_c3_and_c4():
    task = SandwichTask()
    specs = sandwich_high_level_inputs(task)
    assert 15 <= len(specs) <= 25
    assert sum(isinstance(s, PS1) for s in specs) == 14 and sum(isinstance(s, PS3) for s in specs) == 5
    cs = compile_specs(specs, task.n_latent, task.n_states, task.n_actions).constraints
    assert {c.kind for c in cs} == {"upper", "lower"}


def test_inputs_hold_for_the_hand_crafted_amm():
    task = SandwichTask()
    amm = task.true_model()
    cs = compile_specs(sandwich_high_level_inputs(task), task.n_latent, task.n_states,
                       task.n_actions).constraints
    comp = cs.compile(task.n_latent, task.n_states, task.n_actions, amm.T_x.shape)
    for g in comp.groups["T_x"]:
        theta = amm.T_x[tuple(g.rows.T)]
        assert np.all(theta @ g.A_in.T >= -1e-12)


def test_bad_domain():
    with pytest.raises(InvalidConfigError, match="domain"):
        sandwich_high_level_inputs(object())
