"""The actor-critic all three agents share: SB3's SAC with a pluggable regulariser.

The objective is ``E[sum_t r - coef * cost(s_t, a_t)]``. SAC's cost is ``log pi(a|s)``,
CLAC's the information ``I(s, a)``; the coefficient is one :class:`Coefficient` object,
fixed or automatic. Every loss is a pure function of :mod:`algos.losses` (shape-agnostic over
a leading member axis, so a population can share them). The cost enters in three places,
marked below with the equation of PAPER.md section 1 they implement: the soft target (or, in
the paper's SAC-v1 form with a state-value network, the value target), the policy loss, and the
coefficient loss.

Following sb3_contrib's CrossQ, only ``_setup_model``, ``train``, ``_sample_action`` /
``_on_step``, the save hooks and ``_setup_learn`` (for the logger alone, see
:func:`silent_logger`) are overridden; collection, replay, callbacks, VecEnvs, ``predict``,
``save`` and ``load`` are SB3's own.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3 import SAC as SB3SAC
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update

from algos import losses
from algos.coefficient import Coefficient


class NonFiniteError(FloatingPointError):
    """Training produced a NaN or infinity; raised before it can reach a checkpoint."""


def silent_logger(model: Any) -> Logger | None:
    """An in-memory logger for an SB3 model whose own would write nothing, else ``None``.

    With ``verbose=0``, no ``tensorboard_log`` and no logger set, SB3's ``learn()`` writes nothing, yet
    its ``configure()`` makes an empty ``/tmp/SB3-<time>`` directory on every call (thousands over a
    suite). This logger records the same values (``logger.name_to_value``, read by training traces)
    without a folder.
    """
    if getattr(model, "_custom_logger", True) or getattr(model, "verbose", 1) or model.tensorboard_log is not None:
        return None
    return Logger(folder=None, output_formats=[])


class RegularisedSAC(SB3SAC):
    """SB3 SAC whose entropy term is replaced by ``coef * cost`` from :meth:`_regulariser`.

    :param value_network: ``False`` (default): SB3's modern form, twin critics with target
        critics and a soft target over ``Q'``. ``True``: the paper's Algorithm 1 (SAC "v1"):
        a state-value network ``V`` with a Polyak target ``V'``; ``Q`` regresses to
        ``r + gamma (1 - d) V'(s')`` and ``V`` to ``min_i Q_i(s, a) - coef * cost(s, a)``.
        Same hidden layers as the critics; observations must be flat boxes.
    Every other parameter is SB3 SAC's (its defaults are already the paper's network settings:
    Adam 3e-4, gamma 0.99, buffer 1e6, 256x256 ReLU, batch 256, tau 0.005, learning_starts 100).
    """

    #: names under which the coefficient and the mean cost are logged (``train/<name>``)
    coef_log_name: ClassVar[str] = "coef"
    cost_log_name: ClassVar[str | None] = None

    coefficient: Coefficient
    value_net: th.nn.Module | None
    value_net_target: th.nn.Module | None

    def __init__(self, policy: Any, env: Any, *, value_network: bool = False, **kwargs: Any) -> None:
        init_model = kwargs.pop("_init_setup_model", True)
        super().__init__(policy, env, _init_setup_model=False, **kwargs)
        self.value_network = bool(value_network)
        if init_model:
            self._setup_model()

    # --- set-up -----------------------------------------------------------------------------

    def _make_coefficient(self) -> Coefficient:
        raise NotImplementedError

    def _setup_model(self) -> None:
        OffPolicyAlgorithm._setup_model(self)  # SB3 SAC's own would build its alpha; ours is below
        self._create_aliases()
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self.coefficient = self._make_coefficient()
        self.value_net = self.value_net_target = None
        self.value_optimizer: th.optim.Optimizer | None = None
        if self.value_network:
            if len(self.observation_space.shape or ()) != 1:
                raise ValueError(
                    f"value_network=True needs flat Box observations; got {self.observation_space}. "
                    "Use value_network=False (the modern form) for other observation spaces."
                )
            net_arch = self.policy.net_arch
            hidden = net_arch.get("qf", net_arch) if isinstance(net_arch, dict) else net_arch
            layers = create_mlp(self.observation_space.shape[0], 1, list(hidden), self.policy.activation_fn)
            self.value_net = th.nn.Sequential(*layers).to(self.device)
            self.value_net_target = th.nn.Sequential(
                *create_mlp(self.observation_space.shape[0], 1, list(hidden), self.policy.activation_fn)
            ).to(self.device)
            self.value_net_target.load_state_dict(self.value_net.state_dict())
            self.value_net_target.requires_grad_(False)
            self.value_optimizer = self.policy.optimizer_class(
                self.value_net.parameters(), lr=self.lr_schedule(1), **self.policy.optimizer_kwargs
            )

    # --- the regulariser ---------------------------------------------------------------------

    def _regulariser(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Reparameterised actions ``a ~ pi(.|s)`` (squashed) and their cost, shape ``[batch, 1]``."""
        raise NotImplementedError

    # --- training ----------------------------------------------------------------------------

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        optimizers += [o for o in (self.coefficient.optimizer, self.value_optimizer) if o is not None]
        self._update_learning_rate(optimizers)

        logs: dict[str, list[float]] = defaultdict(list)
        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            for name, value in self._gradient_step(replay_data, gradient_step).items():
                logs[name].append(value)
        self._n_updates += gradient_steps

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, values in logs.items():
            self.logger.record(f"train/{name}", float(np.mean(values)))
        self._record_extra()

    def _gradient_step(self, replay_data: ReplayBufferSamples, gradient_step: int) -> dict[str, float]:
        """One update of the coefficient, critics, value network (v1 form) and actor; returns the losses."""
        out: dict[str, float] = {}
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        if self.use_sde:
            self.actor.reset_noise()

        actions_pi, cost_pi = self._regulariser(replay_data.observations)
        coef = self.coefficient.value
        out[self.coef_log_name] = coef.item()
        if self.cost_log_name is not None:
            out[self.cost_log_name] = self._finite(cost_pi.mean().item(), self.cost_log_name)

        coef_loss = self.coefficient.loss(cost_pi)  # PAPER 1, automatic coefficient: -log(coef) (cost - budget)
        if coef_loss is not None:
            out[f"{self.coef_log_name}_loss"] = self._finite(coef_loss.item(), f"{self.coef_log_name}_loss")
            self.coefficient.step(coef_loss)

        with th.no_grad():
            if self.value_net_target is None:
                next_actions, next_cost = self._regulariser(replay_data.next_observations)
                next_qs = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q = losses.soft_value(next_qs, coef, next_cost)  # PAPER 1, soft target: min Q'(s', a') - coef cost
            else:
                next_q = self._value(self.value_net_target, replay_data.next_observations)  # PAPER 1, v1 form: V'(s')
            target_q = losses.td_target(replay_data.rewards, replay_data.dones, discounts, next_q)
        out["target_q"] = self._finite(target_q.mean().item(), "target_q")

        current_q = self.critic(replay_data.observations, replay_data.actions)
        critic_loss = losses.critic_loss(current_q, target_q)
        out["critic_loss"] = self._finite(critic_loss.item(), "critic_loss")
        self.critic.optimizer.zero_grad()
        critic_loss.backward()
        self.critic.optimizer.step()

        q_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1)

        if self.value_net is not None:
            assert self.value_optimizer is not None
            with th.no_grad():
                value_target = losses.soft_value(
                    q_pi, coef, cost_pi
                )  # PAPER 1, v1 form: V(s) <- min Q(s, a) - coef cost
            value_loss = losses.value_loss(self._value(self.value_net, replay_data.observations), value_target)
            out["value_loss"] = self._finite(value_loss.item(), "value_loss")
            self.value_optimizer.zero_grad()
            value_loss.backward()
            self.value_optimizer.step()

        actor_loss = losses.policy_loss(coef, cost_pi, losses.min_q(q_pi))  # PAPER 1, policy loss: E[coef cost - min Q]
        out["actor_loss"] = self._finite(actor_loss.item(), "actor_loss")
        self.actor.optimizer.zero_grad()
        actor_loss.backward()
        self.actor.optimizer.step()

        if gradient_step % self.target_update_interval == 0:
            if self.value_net is not None and self.value_net_target is not None:
                polyak_update(self.value_net.parameters(), self.value_net_target.parameters(), self.tau)
            else:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        return out

    def _value(self, net: th.nn.Module, obs: th.Tensor) -> th.Tensor:
        """``V(s)``, with the observations preprocessed as SB3's own networks see them (float32: the
        MuJoCo and dm_control domains observe float64)."""
        return net(preprocess_obs(obs, self.observation_space))

    def _record_extra(self) -> None:
        """Log what a subclass tracks beyond the losses (CLAC: its marginal)."""

    def _finite(self, value: float, quantity: str) -> float:
        if not math.isfinite(value):
            raise NonFiniteError(
                f"{type(self).__name__}: {quantity} is {value} at timestep {self.num_timesteps} "
                f"(gradient update {self._n_updates + 1}); training stopped before it reached a checkpoint. "
                "Check the environment's rewards and observations, or lower the learning rate."
            )
        return value

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        logger = silent_logger(self)
        if logger is None:
            return super()._setup_learn(*args, **kwargs)
        self._logger, self._custom_logger = logger, True  # SB3 keeps a custom logger instead of configuring one
        try:
            return super()._setup_learn(*args, **kwargs)
        finally:
            self._custom_logger = False  # as SB3 left it: a later verbose=1 learn() configures its own

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        action, buffer_action = super()._sample_action(learning_starts, action_noise, n_envs)
        return self._checked_actions(action, buffer_action)

    def _checked_actions(self, action: np.ndarray, buffer_action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not np.all(np.isfinite(action)):
            raise NonFiniteError(
                f"{type(self).__name__}: the action is {action.tolist()} at timestep {self.num_timesteps}; "
                "training stopped before it reached a checkpoint."
            )
        return action, buffer_action

    # --- saving ------------------------------------------------------------------------------

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "coefficient", "value_net", "value_net_target", "value_optimizer"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.coefficient.optimizer is not None:
            state_dicts.append("coefficient.optimizer")
        if self.value_net is not None:
            state_dicts += ["value_net", "value_net_target", "value_optimizer"]
        return state_dicts, ["coefficient.log_value"]
