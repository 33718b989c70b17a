"""CLAC: the Capacity-Limited Actor-Critic (Malloy et al.; PAPER.md sections 1-2).

CLAC maximises ``E[sum_t r(s_t, a_t) - beta * I(pi)]`` with the per-sample information

    I(s, a) = log pi(u|s) - log pi_mu(u)          (PAPER.md 1; KL(pi || pi_mu) in expectation)

at the pre-tanh sample ``u`` of ``a = tanh(u)``, where ``pi_mu`` is the marginal action
distribution (:class:`~algos.information.Marginal`), moved towards the policy's pre-tanh
``N(mu_s, sigma_s^2)`` in every state the agent acts in (PAPER.md 2).

``I`` enters the shared actor-critic (:mod:`algos.base`) in its three places, each marked there:
the soft target ``min Q'(s', a') - beta I(s', a')`` (or the value target in the v1 form), the
policy loss ``E[beta I(s, a) - min Q(s, a)]``, and the automatic beta's loss
``-log(beta) (I - C)``. This module supplies ``I`` (:meth:`CLAC._regulariser`) and the
marginal's update (:meth:`CLAC._sample_action`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch as th

from algos.base import RegularisedSAC
from algos.coefficient import Coefficient
from algos.information import Marginal, information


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

    coef_log_name: ClassVar[str] = "beta"
    cost_log_name: ClassVar[str | None] = "mutual_information"

    marginal: Marginal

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
        self.marginal_lr = marginal_lr
        super().__init__(policy, env, value_network=value_network, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self.marginal = Marginal(int(np.prod(self.action_space.shape)), self.marginal_lr, self.device)

    def _make_coefficient(self) -> Coefficient:
        return Coefficient(self.mut_inf_coef, self.target_capacity, self.lr_schedule(1), self.device)

    def _regulariser(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        if not self.marginal.started:
            raise RuntimeError("CLAC trained before its marginal saw a state; learning_starts must be reached first")
        actions, _ = self.actor.action_log_prob(obs)  # SB3's sampling path: a = tanh(u), u ~ N(mu_s, sigma_s)
        u = self.actor.action_dist.gaussian_actions
        policy = self.actor.action_dist.distribution
        info = information(u, policy.mean, policy.variance, self.marginal.mean, self.marginal.var)
        return actions, info.reshape(-1, 1)

    def _policy_moments(self, obs: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
        """The policy's pre-tanh mean and variance in each observed state, shape ``[n_envs, action_dim]``."""
        with th.no_grad():
            obs_tensor, _ = self.policy.obs_to_tensor(obs)
            mean, log_std, _ = self.actor.get_action_dist_params(obs_tensor)
        return mean, th.exp(2.0 * log_std)

    def _update_marginal(self) -> tuple[th.Tensor, th.Tensor] | None:
        """Fold the policy in the states about to be acted in into the marginal (after learning_starts)."""
        if self.num_timesteps < self.learning_starts or self._last_obs is None:
            return None
        mean, var = self._policy_moments(self._last_obs)  # type: ignore[arg-type]
        for m, v in zip(mean, var, strict=True):  # one update per environment step
            self.marginal.update(m, v)
        return mean, var

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        self._update_marginal()
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def _record_extra(self) -> None:
        self.logger.record("train/marginal_mean", float(self.marginal.mean.mean().item()))
        self.logger.record("train/marginal_std", float(self.marginal.std.mean().item()))

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "marginal"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return state_dicts, [*variables, "marginal.mean", "marginal.var", "marginal.count"]
