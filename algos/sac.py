"""SAC: the maximum-entropy actor-critic, as the paper's baseline."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch as th

from algos.base import RegularisedSAC
from algos.coefficient import Coefficient


class SAC(RegularisedSAC):
    """stable-baselines3's SAC with the paper's settings and both value-network forms.

    The cost is ``log pi(a|s)`` of the squashed action (SB3's tanh-corrected log-probability):
    the information against a uniform marginal, up to a constant. With ``value_network=False``
    every update equals SB3's ``SAC`` on the same batch (tested).

    :param policy: the policy class or name (``"MlpPolicy"``)
    :param env: the environment
    :param ent_coef: the entropy coefficient alpha: a number (fixed; the paper uses 0.5 / 0.2 /
        2.0 for N-chain / Ant / pendulum) or ``"auto"`` / ``"auto_<init>"`` (tuned to
        ``target_entropy``). Default 0.2.
    :param target_entropy: the entropy target of the automatic alpha; ``"auto"`` is ``-dim(A)``
    :param value_network: see :class:`~algos.base.RegularisedSAC`
    :param kwargs: every other stable-baselines3 ``SAC`` parameter
    """

    coef_log_name: ClassVar[str] = "ent_coef"

    def __init__(
        self,
        policy: Any,
        env: Any,
        ent_coef: float | str = 0.2,
        target_entropy: float | str = "auto",
        value_network: bool = False,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            policy, env, ent_coef=ent_coef, target_entropy=target_entropy, value_network=value_network, **kwargs
        )

    def _make_coefficient(self) -> Coefficient:
        if self.target_entropy == "auto":
            self.target_entropy = float(-np.prod(self.action_space.shape).astype(np.float32))
        self.target_entropy = float(self.target_entropy)
        # SB3's alpha loss -log(alpha) (log pi + H_target): cost log pi, budget -H_target
        return Coefficient(self.ent_coef, -self.target_entropy, self.lr_schedule(1), self.device)

    def _regulariser(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        actions, log_prob = self.actor.action_log_prob(obs)
        return actions, log_prob.reshape(-1, 1)
