"""One coefficient object: fixed, or tuned so the measured cost approaches its budget."""

import math

import pytest
import torch as th

from algos.coefficient import Coefficient


def run(coef, cost, steps=50):
    for _ in range(steps):
        coef.step(coef.loss(th.full((1, 8, 1), cost)))  # one member's batch of 8
    return coef.value.item()


def test_automatic_coefficient_rises_above_budget_and_falls_below():
    assert run(Coefficient("auto", budget=1.0, lr=0.01), cost=2.0) > 1.0
    assert run(Coefficient("auto", budget=1.0, lr=0.01), cost=0.5) < 1.0


def test_initial_value_of_automatic_coefficient():
    assert Coefficient("auto_0.5", budget=0.0, lr=0.01).value.item() == pytest.approx(0.5)


def test_fixed_coefficient_has_no_loss_and_scales():
    coef = Coefficient(0.2, budget=None, lr=0.01)
    assert coef.loss(th.ones(1, 3, 1)) is None and not coef.automatic
    coef.scale(0.5)
    assert coef.value.item() == pytest.approx(0.1)
    assert Coefficient(0.0, budget=None, lr=0.01).value.item() == 0.0


def test_sac_form_matches_sb3s_alpha_loss():
    log_prob, target_entropy = th.tensor([-1.0, 0.5, 2.0]), -1.0
    coef = Coefficient("auto_0.3", budget=-target_entropy, lr=0.01)
    log_ent_coef = coef.log_value.reshape(1)  # SB3's alpha is a (1,) tensor; ours one member's [1, 1, 1]
    sb3 = -(log_ent_coef * (log_prob.reshape(-1, 1) + target_entropy).detach()).mean()  # SB3 SAC's train
    th.testing.assert_close(coef.loss(log_prob.reshape(1, -1, 1)), sb3.reshape(1))
    assert math.isclose(coef.value.item(), 0.3, rel_tol=1e-6)


@pytest.mark.parametrize(
    "spec, budget, match",
    [
        ("fast", 1.0, "number, 'auto'"),
        ("auto_-1", 1.0, "positive"),
        ("auto", None, "needs a target"),
        (-0.5, None, ">= 0"),
    ],
)
def test_bad_coefficients(spec, budget, match):
    with pytest.raises(ValueError, match=match):
        Coefficient(spec, budget=budget, lr=0.01)
