"""MIRL: the paper's mutual-information-regularised variant of CLAC (docs/paper.md section 3).

As CLAC, with two differences from the authors' scripts: beta decays every environment
step after ``learning_starts`` (``beta <- beta * (1 - decay)``), and exploration is
epsilon-greedy: with probability ``epsilon`` the action is drawn from the marginal
``pi_mu`` (``tanh(u)``, ``u ~ N(mu_hat, sigma_hat^2)``), otherwise it is the policy's most
likely action ``tanh(mu_s)``. Neither the paper nor the code gives epsilon; capbench's
default 0.1 is the usual epsilon-greedy choice (docs/fidelity.md).
"""

from __future__ import annotations

from typing import Any

from algos.clac import CLAC
from algos.definition import DecayingInformation, Definition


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
