"""MIRL: the paper's mutual-information-regularised variant of CLAC (PAPER.md section 3).

As CLAC, with two differences from the authors' scripts: beta decays every environment
step after ``learning_starts`` (``beta <- beta * (1 - decay)``), and exploration is
epsilon-greedy: with probability ``epsilon`` the action is drawn from the marginal
``pi_mu`` (``tanh(u)``, ``u ~ N(mu_hat, sigma_hat^2)``), otherwise it is the policy's most
likely action ``tanh(mu_s)``. Neither the paper nor the code gives epsilon; capbench's
default 0.1 is the usual epsilon-greedy choice (docs/fidelity.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from algos.clac import CLAC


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

    def _setup_model(self) -> None:
        super()._setup_model()
        if not hasattr(self, "exploration_rng"):
            self.exploration_rng = np.random.default_rng(self.seed)

    def _on_step(self) -> None:
        super()._on_step()
        if self.num_timesteps > self.learning_starts:
            self.coefficient.scale((1.0 - self.beta_decay) ** self.n_envs)

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        moments = self._update_marginal()
        if moments is None:  # warm-up: SB3's uniform random actions
            return super(CLAC, self)._sample_action(learning_starts, action_noise, n_envs)
        mean, _ = moments
        greedy = th.tanh(mean).cpu().numpy()
        u = self.exploration_rng.normal(self.marginal.mean.cpu().numpy(), self.marginal.std.cpu().numpy(), greedy.shape)
        explore = self.exploration_rng.random(n_envs) < self.epsilon
        scaled = np.where(explore[:, None], np.tanh(u), greedy).astype(np.float32)
        return self._checked_actions(self.policy.unscale_action(scaled), scaled)
