"""SAC: the maximum-entropy actor-critic, as the paper's baseline."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from algos.base import RegularisedSAC
from algos.coefficient import Coefficient
from algos.definition import Definition


@dataclass(frozen=True)
class Entropy(Definition):
    """SAC: cost ``log pi(a|s)`` (the information against a uniform marginal, up to a constant)."""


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
    :param value_network: the paper's state-value form, or SB3's (see :class:`~algos.base.RegularisedSAC`)
    :param kwargs: any other argument of stable-baselines3's ``SAC`` (see :class:`~algos.base.RegularisedSAC`)
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        ent_coef: float | str = 0.2,
        target_entropy: float | str = "auto",
        value_network: bool = False,
        **kwargs: Any,
    ) -> None:
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        super().__init__(policy, env, value_network=value_network, **kwargs)

    def _make_coefficient(self) -> Coefficient:
        # "auto": -dim(A), the heuristic of Haarnoja et al. (2018, arXiv:1812.05905) and SB3's default; its sign is
        # questioned in DLR-RM/stable-baselines3#2013 (open; SB3 keeps -dim(A), as capbench does)
        if self.target_entropy == "auto":
            self.target_entropy = float(-np.prod(self.action_space.shape).astype(np.float32))
        self.target_entropy = float(self.target_entropy)
        # SB3's alpha loss -log(alpha) (log pi + H_target): cost log pi, budget -H_target
        return Coefficient(self.ent_coef, -self.target_entropy, self.lr_schedule(1), self.device)

    @property
    def definition(self) -> Definition:
        return Entropy()
