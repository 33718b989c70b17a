"""The losses are pure functions with one meaning for one agent and for a population of K members."""

import pytest
import torch as th

from algos import losses

K, B = 3, 7


@pytest.fixture
def batch():
    g = th.Generator().manual_seed(0)

    def r(*shape):
        return th.randn(*shape, generator=g, dtype=th.float64)

    return {
        "qs": r(K, B, 2),
        "cost": r(K, B, 1),
        "coef": r(K, 1, 1).exp(),
        "rewards": r(K, B, 1),
        "dones": (r(K, B, 1) > 0.8).double(),
        "pred": r(K, B, 1),
        "target": r(K, B, 1),
    }


def test_closed_forms(batch):
    qs, cost, coef = batch["qs"][0], batch["cost"][0], batch["coef"][0]
    low = th.minimum(qs[:, :1], qs[:, 1:])
    th.testing.assert_close(losses.soft_value(qs, coef, cost), low - coef * cost)  # docs/paper.md 1: min Q - beta I
    target = losses.td_target(batch["rewards"][0], batch["dones"][0], 0.99, low)
    th.testing.assert_close(target, batch["rewards"][0] + 0.99 * (1 - batch["dones"][0]) * low)
    pred, y = batch["pred"][0], batch["target"][0]
    th.testing.assert_close(
        losses.critic_loss([pred, 2 * pred], y), 0.5 * (((pred - y) ** 2).mean() + ((2 * pred - y) ** 2).mean())
    )
    th.testing.assert_close(losses.value_loss(pred, y), 0.5 * ((pred - y) ** 2).mean())
    th.testing.assert_close(losses.policy_loss(coef, cost, low), (coef * cost - low).mean())
    log_coef = coef.log().requires_grad_(True)
    loss = losses.coefficient_loss(log_coef, cost, 0.5)
    loss.backward()
    th.testing.assert_close(log_coef.grad, -(cost - 0.5).mean().reshape(1, 1))  # grows while cost > budget


def test_a_leading_member_axis_gives_each_member_its_own_loss(batch):
    stacked = {
        "soft_value": losses.soft_value(batch["qs"], batch["coef"], batch["cost"]),
        "critic": losses.critic_loss([batch["pred"], batch["pred"] ** 2], batch["target"]),
        "value": losses.value_loss(batch["pred"], batch["target"]),
        "policy": losses.policy_loss(batch["coef"], batch["cost"], losses.min_q(batch["qs"])),
        "coef": losses.coefficient_loss(batch["coef"].log(), batch["cost"], 0.3),
    }
    assert stacked["critic"].shape == stacked["policy"].shape == stacked["coef"].shape == (K,)
    for k in range(K):
        one = {key: v[k] for key, v in batch.items()}
        th.testing.assert_close(stacked["soft_value"][k], losses.soft_value(one["qs"], one["coef"], one["cost"]))
        th.testing.assert_close(
            stacked["critic"][k], losses.critic_loss([one["pred"], one["pred"] ** 2], one["target"])
        )
        th.testing.assert_close(stacked["value"][k], losses.value_loss(one["pred"], one["target"]))
        th.testing.assert_close(
            stacked["policy"][k], losses.policy_loss(one["coef"], one["cost"], losses.min_q(one["qs"]))
        )
        th.testing.assert_close(stacked["coef"][k], losses.coefficient_loss(one["coef"].log(), one["cost"], 0.3))


def test_summed_member_losses_give_each_member_exactly_its_own_gradient(batch):
    pred = batch["pred"].clone().requires_grad_(True)
    losses.value_loss(pred, batch["target"]).sum().backward()
    for k in range(K):
        alone = batch["pred"][k].clone().requires_grad_(True)
        losses.value_loss(alone, batch["target"][k]).backward()
        th.testing.assert_close(pred.grad[k], alone.grad, rtol=0, atol=1e-15)
