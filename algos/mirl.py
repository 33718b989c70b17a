"""MIRL: the paper's mutual-information-regularised variant of CLAC (docs/paper.md section 3).

As CLAC, with two differences from the authors' scripts: beta decays every environment
step after ``learning_starts`` (``beta <- beta * (1 - decay)``), and exploration is
epsilon-greedy: with probability ``epsilon`` the action is drawn from the marginal
``pi_mu`` (``tanh(u)``, ``u ~ N(mu_hat, sigma_hat^2)``), otherwise it is the policy's most
likely action ``tanh(mu_s)``. Neither the paper nor the code gives epsilon; capbench's
default 0.1 is the usual epsilon-greedy choice (docs/fidelity.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th

from algos.clac import CLAC, Information
from algos.coefficient import Coefficient
from algos.definition import Definition, MarginalArrays, Noise, Rng


@dataclass(frozen=True)
class DecayingInformation(Information):
    """MIRL: CLAC's cost, ``beta <- beta (1 - decay)`` every step after the warm-up, and epsilon-greedy
    exploration: with probability ``epsilon`` ``tanh(u)``, ``u ~ pi_mu``, otherwise ``tanh(mu_s)``."""

    decay: float = 3.3e-4
    epsilon: float = 0.1
    explores_with_rng: ClassVar[bool] = True

    def explore(
        self, mean: th.Tensor, log_std: th.Tensor, noise: Noise, marginal: MarginalArrays, rng: Rng
    ) -> np.ndarray:
        assert marginal is not None and rng is not None
        greedy = th.tanh(mean).cpu().numpy()
        u = rng.normal(marginal[0], marginal[1], greedy.shape)
        explore = rng.random(len(greedy)) < self.epsilon
        return np.where(explore[:, None], np.tanh(u), greedy).astype(np.float32)

    def after_step(self, coefficient: Coefficient, num_timesteps: int, learning_starts: int, steps: int = 1) -> None:
        if num_timesteps > learning_starts:
            coefficient.scale((1.0 - self.decay) ** steps)


class MIRL(CLAC):
    """CLAC with a decaying beta and epsilon-greedy exploration from the marginal.

    :param beta_decay: the per-step decay of beta (3.3e-4 in the authors' scripts)
    :param epsilon: the probability of an exploratory action drawn from the marginal
    :param kwargs: every :class:`~algos.clac.CLAC` parameter
    """

    def __init__(self, policy: Any, env: Any, beta_decay: float = 3.3e-4, epsilon: float = 0.1, **kwargs: Any):
        if not 0.0 <= beta_decay < 1.0:
            raise ValueError(f"beta_decay must be in [0, 1); got {beta_decay}")
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1]; got {epsilon}")
        self.beta_decay = beta_decay
        self.epsilon = epsilon
        super().__init__(policy, env, **kwargs)

    @property
    def definition(self) -> Definition:
        return DecayingInformation(self.marginal_lr, self.beta_decay, self.epsilon)
