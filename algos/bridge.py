"""What the population trainer takes from capbench's SB3 models, and what it gives back.

A population is built from K freshly made ``algos.CLAC/SAC/MIRL`` models (so member k starts with the
weights ``algos.make(..., seed=k)`` gives) and takes every setting from them; :func:`settings` is what
must agree between members, :func:`check_supported` what the population can run. Member k is written
back into such a model with :meth:`algos.population.Population.export`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from torch import nn

from algos.base import RegularisedSAC
from algos.stacked import UnsupportedModel


class HeadView:
    """The actor's two output layers (mean, log std) seen as one Linear layer ``[2 * act, in]``."""

    def __init__(self, model: RegularisedSAC) -> None:
        self.mu, self.log_std = model.actor.mu, model.actor.log_std
        self.weight = _Concat(self.mu.weight, self.log_std.weight)
        self.bias = _Concat(self.mu.bias, self.log_std.bias)


class _Concat:
    def __init__(self, a: th.Tensor, b: th.Tensor) -> None:
        self.a, self.b = a, b

    def copy_(self, value: th.Tensor) -> None:
        n = self.a.shape[0]
        self.a.copy_(value[:n])
        self.b.copy_(value[n:])


def head(model: RegularisedSAC) -> nn.Linear:
    """The mean and log-std layers as one Linear (their outputs side by side)."""
    mu, log_std = model.actor.mu, model.actor.log_std
    head = nn.Linear(mu.in_features, mu.out_features + log_std.out_features, dtype=mu.weight.dtype)
    with th.no_grad():
        head.weight.copy_(th.cat([mu.weight, log_std.weight]))
        head.bias.copy_(th.cat([mu.bias, log_std.bias]))
    return head


def settings(model: RegularisedSAC) -> tuple:
    coefficient = model.coefficient
    return (
        type(model),
        model.gamma,
        model.tau,
        model.batch_size,
        model.learning_starts,
        model.gradient_steps,
        model.target_update_interval,
        model.buffer_size,
        model.value_network,
        float(model.lr_schedule(1)),
        coefficient.automatic,
        coefficient.budget,
        float(coefficient.log_value.detach().reshape(-1)[0]),
        tuple(model.observation_space.shape or ()),
        tuple(model.action_space.shape or ()),
        repr(model.policy.net_arch),
        model.definition,
    )


def out_of_range(model: Any) -> list[str]:
    """The settings of an off-policy ``model`` outside the range training can use (``batch_size 0``: each names
    the key, its value and the range), which otherwise fail in a worker after the run has started."""
    found = []
    for key, low in (("batch_size", 1), ("buffer_size", 1), ("target_update_interval", 1), ("learning_starts", 0)):
        value = getattr(model, key, None)
        if value is not None and int(value) < low:
            found.append(f"{key} = {value} (must be at least {low})")
    for key, low, high, closed_low in (("tau", 0.0, 1.0, False), ("gamma", 0.0, 1.0, True)):
        value = getattr(model, key, None)
        if value is None:
            continue
        inside = (low <= float(value) if closed_low else low < float(value)) and float(value) <= high
        if not inside:
            found.append(f"{key} = {value} (must be in {'[' if closed_low else '('}{low:g}, {high:g}])")
    return found


def check_supported(model: RegularisedSAC) -> None:
    """``UnsupportedModel`` naming every setting of ``model`` the population trainer does not implement."""
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.torch_layers import FlattenExtractor

    problems = []
    if model.use_sde:
        problems.append("use_sde")
    if model.n_envs != 1:
        problems.append(f"{model.n_envs} environments per model")
    if (model.train_freq.frequency, model.train_freq.unit.value) != (1, "step"):
        problems.append(f"train_freq {model.train_freq}")
    if model.gradient_steps < 1:
        problems.append(f"gradient_steps {model.gradient_steps}")
    if type(model.replay_buffer) is not ReplayBuffer or model.optimize_memory_usage:
        problems.append("a replay buffer other than SB3's plain ReplayBuffer")
    if model.action_noise is not None:
        problems.append("action_noise")
    if float(model.lr_schedule(1)) != float(model.lr_schedule(0)):
        problems.append("a learning-rate schedule")
    if model.policy.optimizer_class is not th.optim.Adam:
        problems.append(f"optimizer {model.policy.optimizer_class.__name__}")
    if not isinstance(model.actor.features_extractor, FlattenExtractor) or model.policy.share_features_extractor:
        problems.append("a features extractor other than SB3's FlattenExtractor")
    if len(model.observation_space.shape or ()) != 1:
        problems.append(f"observation space {model.observation_space}")
    if not (np.all(np.isfinite(model.action_space.low)) and np.all(np.isfinite(model.action_space.high))):
        problems.append("an unbounded action space")
    if problems:
        raise UnsupportedModel(
            f"the population trainer does not implement {', '.join(problems)}; use --trainer sb3 for this agent"
        )
