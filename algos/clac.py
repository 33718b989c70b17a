"""CLAC: the Capacity-Limited Actor-Critic (Malloy et al.; docs/paper.md sections 1-2).

CLAC maximises ``E[sum_t r(s_t, a_t) - beta * I(pi)]`` with the per-sample information

    I(s, a) = log pi(u|s) - log pi_mu(u)          (docs/paper.md 1; KL(pi || pi_mu) in expectation)

at the pre-tanh sample ``u`` of ``a = tanh(u)``, where ``pi_mu`` is the marginal action
distribution (:class:`~algos.information.Marginal`), moved towards the policy's pre-tanh
``N(mu_s, sigma_s^2)`` in every state the agent acts in (docs/paper.md 2).

``I`` is this agent's :class:`~algos.definition.Information` (its cost and the marginal's update,
written once for both trainers); it enters the shared update (:func:`algos.update.gradient_step`) in
its three places: the soft target ``min Q'(s', a') - beta I(s', a')`` (or the value target in the v1
form), the policy loss ``E[beta I(s, a) - min Q(s, a)]``, and the automatic beta's loss
``-log(beta) (I - C)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import torch as th

from algos.base import RegularisedSAC
from algos.coefficient import Coefficient
from algos.definition import Definition
from algos.information import Marginal, information


@dataclass(frozen=True)
class Information(Definition):
    """CLAC: cost ``I(s, a)`` against the marginal ``pi_mu``, which follows the policy at rate ``rate``."""

    rate: float = 2e-3
    coef_name: ClassVar[str] = "beta"
    cost_name: ClassVar[str | None] = "mutual_information"

    @property
    def marginal_rate(self) -> float | None:
        return self.rate

    def cost(
        self, u: th.Tensor, mean: th.Tensor, std: th.Tensor, actions: th.Tensor, marginal: Marginal | None
    ) -> th.Tensor:
        if marginal is None or not marginal.started:
            raise RuntimeError("trained before the marginal saw a state; learning_starts must be reached first")
        # each member's marginal [K, 1, act] broadcasts over its batch [K, batch, act]
        m_mean, m_var = marginal.mean.unsqueeze(-2), marginal.var.unsqueeze(-2)
        return information(u, mean, std.pow(2), m_mean, m_var).unsqueeze(-1)

    def observe(self, marginal: Marginal | None, mean: th.Tensor, var: th.Tensor) -> None:
        assert marginal is not None
        for m, v in zip(mean, var, strict=True):  # [n, K, act]: n states per member, one update each
            marginal.update(m, v)

    def extra_logs(self, marginal: Marginal | None) -> dict[str, th.Tensor]:
        assert marginal is not None
        return {"marginal_mean": marginal.mean.mean(dim=-1), "marginal_std": marginal.var.sqrt().mean(dim=-1)}


class CLAC(RegularisedSAC):
    """Capacity-Limited Actor-Critic, a stable-baselines3 algorithm.

    :param policy: the policy class or name (``"MlpPolicy"``)
    :param env: the environment
    :param mut_inf_coef: beta: a number (fixed; the paper uses 0.5 / 0.2 / 2.0 for N-chain /
        Ant / pendulum) or ``"auto"`` / ``"auto_<init>"``, tuned so the measured information
        approaches ``target_capacity``. Default 0.2.
    :param target_capacity: the capacity C in nats for an automatic beta (required then)
    :param marginal_lr: the marginal's rate ``alpha_m`` (the authors' ``learning_rate_phi``, 2e-3)
    :param value_network: see :class:`~algos.base.RegularisedSAC`
    :param kwargs: every other parameter of :class:`~algos.base.RegularisedSAC` (SB3 SAC's but ``ent_coef`` and
        ``target_entropy``, which are SAC's alpha: CLAC refuses them)
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        mut_inf_coef: float | str = 0.2,
        target_capacity: float | None = None,
        marginal_lr: float = 2e-3,
        value_network: bool = False,
        **kwargs: Any,
    ) -> None:
        self.mut_inf_coef = mut_inf_coef
        self.target_capacity = target_capacity
        self.marginal_lr = marginal_lr  # checked by the Marginal built from it
        super().__init__(policy, env, value_network=value_network, **kwargs)

    @property
    def definition(self) -> Definition:
        return Information(self.marginal_lr)

    def _make_coefficient(self) -> Coefficient:
        return Coefficient(self.mut_inf_coef, self.target_capacity, self.lr_schedule(1), self.device)
