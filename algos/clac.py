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

from typing import Any

from algos.base import RegularisedSAC
from algos.coefficient import Coefficient
from algos.definition import Definition, Information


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
    :param kwargs: every other stable-baselines3 ``SAC`` parameter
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
