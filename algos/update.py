"""One gradient step of the regularised actor-critic, written once for both trainers (docs/paper.md section 1).

:func:`gradient_step` updates the coefficient, the critics, the value network (the paper's v1 form)
and the actor, in that order, through a :class:`Networks` view of K members stacked on a leading axis,
``[K, batch, ...]``: the population trainer's (:class:`algos.population.Population`) or one agent's as
a population of one, ``K = 1`` (:class:`algos.base.RegularisedSAC`). The
losses are :mod:`algos.losses`' (each a per-member mean, so summing them gives every member exactly
its own gradient), the agent's cost is its :class:`~algos.definition.Definition`'s. The cost enters in
three places, marked below with the equation of docs/paper.md section 1 they implement.
"""

from __future__ import annotations

from typing import Any, Protocol

import torch as th

from algos import losses
from algos.coefficient import Coefficient
from algos.definition import Definition
from algos.information import Marginal


class Networks(Protocol):
    """What :func:`gradient_step` needs of a trainer: its networks, optimisers and the agent's parts."""

    definition: Definition
    coefficient: Coefficient
    marginal: Marginal | None
    gamma: float
    actor_optimizer: th.optim.Optimizer
    critic_optimizer: th.optim.Optimizer
    value_optimizer: th.optim.Optimizer | None

    def policy(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The pre-tanh mean and log std (clamped as SB3 clamps it)."""
        ...

    def noise(self, batch: int) -> th.Tensor:
        """Standard normal noise ``[K, batch, act]`` for the reparameterised samples, from each member's generator."""
        ...

    def critics(self, obs: th.Tensor, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """The critics (or the target critics) side by side in the last dimension, ``[K, batch, n]``."""
        ...

    def value(self, obs: th.Tensor, target: bool = False) -> th.Tensor | None:
        """``V(s)`` (or ``V'(s)``), ``[K, batch, 1]``, in the v1 form; ``None`` in the modern form."""
        ...

    def polyak(self) -> None:
        """Move the target networks (``V'`` in the v1 form, the critics' otherwise) towards their networks."""
        ...


def regulariser(nets: Networks, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Reparameterised squashed actions ``a = tanh(mean + eps * std)`` and their cost ``[K, batch, 1]``."""
    mean, log_std = nets.policy(obs)
    std = th.ones_like(mean) * log_std.exp()  # as SB3's DiagGaussianDistribution builds its scale
    u = mean + nets.noise(obs.shape[1]) * std  # obs [K, batch, ...]
    actions = th.tanh(u)
    return actions, nets.definition.cost(u, mean, std, actions, nets.marginal)


def gradient_step(nets: Networks, batch: Any, gradient_step: int, target_update_interval: int) -> dict[str, th.Tensor]:
    """One update of every member on its minibatch; returns each quantity detached, one value per member.

    ``batch`` has ``observations``, ``actions``, ``next_observations``, ``rewards``, ``dones`` (and
    optionally SB3's ``discounts``); ``gradient_step`` is the index within one collection step's
    updates, as SB3's ``train`` counts it for ``target_update_interval``.
    """
    out: dict[str, th.Tensor] = {}
    discounts = getattr(batch, "discounts", None)
    discounts = nets.gamma if discounts is None else discounts
    actions_pi, cost_pi = regulariser(nets, batch.observations)
    coef = nets.coefficient.value
    out["coef"] = coef.reshape(-1)
    out["cost"] = cost_pi.detach().mean(dim=(-2, -1))

    coef_loss = nets.coefficient.loss(cost_pi)  # docs/paper.md 1, automatic coefficient: -log(coef) (cost - budget)
    if coef_loss is not None:
        out["coef_loss"] = coef_loss.detach()
        nets.coefficient.step(coef_loss)

    with th.no_grad():
        next_value = nets.value(batch.next_observations, target=True)
        if next_value is None:
            next_actions, next_cost = regulariser(nets, batch.next_observations)
            next_qs = nets.critics(batch.next_observations, next_actions, target=True)
            next_q = losses.soft_value(next_qs, coef, next_cost)  # docs/paper.md 1, soft target: min Q' - coef cost
        else:
            next_q = next_value  # docs/paper.md 1, v1 form: V'(s')
        target_q = losses.td_target(batch.rewards, batch.dones, discounts, next_q)
    out["target_q"] = target_q.mean(dim=(-2, -1))

    current = nets.critics(batch.observations, batch.actions)
    critic_loss = losses.critic_loss([current[..., i : i + 1] for i in range(current.shape[-1])], target_q)
    out["critic_loss"] = critic_loss.detach()
    nets.critic_optimizer.zero_grad()
    critic_loss.sum().backward()
    nets.critic_optimizer.step()

    q_pi = nets.critics(batch.observations, actions_pi)
    if nets.value_optimizer is not None:
        with th.no_grad():
            value_target = losses.soft_value(q_pi, coef, cost_pi)  # docs/paper.md 1, v1: V <- min Q - coef cost
        value = nets.value(batch.observations)
        assert value is not None
        value_loss = losses.value_loss(value, value_target)
        out["value_loss"] = value_loss.detach()
        nets.value_optimizer.zero_grad()
        value_loss.sum().backward()
        nets.value_optimizer.step()

    actor_loss = losses.policy_loss(coef, cost_pi, losses.min_q(q_pi))  # docs/paper.md 1: E[coef cost - min Q]
    out["actor_loss"] = actor_loss.detach()
    params = [p for group in nets.actor_optimizer.param_groups for p in group["params"]]
    grads = th.autograd.grad(actor_loss.sum(), params)  # the actor's gradient only, not the critics'
    for p, g in zip(params, grads, strict=True):
        p.grad = g
    nets.actor_optimizer.step()

    if gradient_step % target_update_interval == 0:
        nets.polyak()
    return out
