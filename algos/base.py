"""The actor-critic all three agents share, as a stable-baselines3 algorithm.

The objective is ``E[sum_t r - coef * cost(s_t, a_t)]``. What differs between the agents (the
cost, the exploration, the marginal, MIRL's decay, the logged names) is each one's
:class:`~algos.definition.Definition`; the coefficient is one :class:`Coefficient` object, fixed or
automatic; the update is :func:`algos.update.gradient_step`, the same function the population
trainer runs over K members: one agent is a population of one (:class:`_SingleAgent` gives the
update its tensors with a member axis of 1, ``[1, batch, ...]``, and its marginal and coefficient
hold one member), so no code asks which of the two it was given.

Like sb3_contrib's CrossQ (sb3_contrib/crossq/crossq.py), the class is an ``OffPolicyAlgorithm`` of
its own with SB3 SAC's policies, defaults and save layout, and goes through SB3's set-up: its
``_setup_model`` calls ``OffPolicyAlgorithm._setup_model`` by ``super()``, then builds what replaces
SAC's entropy coefficient. Only ``_setup_model``, ``train``, ``_sample_action`` / ``_on_step``, the
save hooks and ``_setup_learn`` (for the logger alone, see :func:`silent_logger`) are its own;
collection, replay, callbacks, VecEnvs, ``predict``, ``save`` and ``load`` are SB3's.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC as SB3SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy, ContinuousCritic
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update
from stable_baselines3.sac.policies import Actor, SACPolicy

from algos import policy, update
from algos.coefficient import Coefficient
from algos.definition import Definition
from algos.information import Marginal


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


class RegularisedSAC(OffPolicyAlgorithm):
    """SB3's SAC with its entropy term replaced by ``coef * cost``, the cost its :attr:`definition`'s.

    :param value_network: ``False`` (default): SB3's modern form, twin critics with target
        critics and a soft target over ``Q'``. ``True``: the paper's Algorithm 1 (SAC "v1"):
        a state-value network ``V`` with a Polyak target ``V'``; ``Q`` regresses to
        ``r + gamma (1 - d) V'(s')`` and ``V`` to ``min_i Q_i(s, a) - coef * cost(s, a)``.
        Same hidden layers as the critics; observations must be flat boxes.
    :param target_update_interval: the target networks move every this many gradient steps (SAC's)
    Every other parameter is SB3 ``OffPolicyAlgorithm``'s with SB3 SAC's defaults, which are already
    the paper's network settings (Adam 3e-4, gamma 0.99, buffer 1e6, 256x256 ReLU, batch 256, tau
    0.005, learning_starts 100); the policies are SAC's (``"MlpPolicy"``, ``"CnnPolicy"``,
    ``"MultiInputPolicy"``). SAC's ``ent_coef`` and ``target_entropy`` belong to :class:`algos.SAC`.

    Its random numbers are drawn as the population trainer draws a member's (docs/agents.md): the
    warm-up actions and the minibatch indices from ``self.rng`` (``numpy.random.default_rng(seed)``),
    the policy's noise from ``self.generator`` (a torch generator seeded with ``seed``), MIRL's
    exploration from ``self.exploration_rng``; ``set_random_seed`` re-seeds the first two. So member k
    of a population and this agent built with seed k follow the same trajectory (tested).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = dict(SB3SAC.policy_aliases)
    policy: SACPolicy
    actor: Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic
    coefficient: Coefficient
    marginal: Marginal | None
    value_net: th.nn.Module | None
    value_net_target: th.nn.Module | None
    rng: np.random.Generator
    generator: th.Generator

    def __init__(
        self,
        policy: Any,
        env: Any,
        *,
        value_network: bool = False,
        target_update_interval: int = 1,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        if kwargs.get("use_sde"):
            raise ValueError(
                f"{type(self).__name__} does not support use_sde: its cost needs the pre-tanh Gaussian sample "
                "of the policy, which gSDE does not draw"
            )
        kwargs = {"learning_rate": 3e-4, "train_freq": 1, **kwargs}  # SB3 SAC's defaults, as its __init__ passes them
        super().__init__(policy, env, **kwargs, supported_action_spaces=(spaces.Box,), support_multi_env=True)
        self.value_network = bool(value_network)
        self.target_update_interval = target_update_interval
        if _init_setup_model:
            self._setup_model()

    # --- the agent ---------------------------------------------------------------------------

    @property
    def definition(self) -> Definition:
        """What makes this agent itself (:mod:`algos.definition`): its cost, exploration and hooks."""
        raise NotImplementedError

    def _make_coefficient(self) -> Coefficient:
        raise NotImplementedError

    # --- set-up -----------------------------------------------------------------------------

    def _setup_model(self) -> None:
        super()._setup_model()  # SB3's: the policy, the replay buffer, the schedules
        self._create_aliases()
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self.coefficient = self._make_coefficient()
        definition = self.definition
        rate = definition.marginal_rate
        self.marginal = None if rate is None else Marginal(int(np.prod(self.action_space.shape)), rate, self.device)
        if definition.explores_with_rng and not hasattr(self, "exploration_rng"):
            self.exploration_rng = np.random.default_rng(self.seed)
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

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Any:
        """SB3's ``learn``; TensorBoard runs are named after the agent's class, as SB3 SAC names its own "SAC"."""
        return super().learn(
            total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def set_random_seed(self, seed: int | None = None) -> None:
        """SB3's seeding, plus the agent's own generators (the warm-up, minibatches and the policy's noise)."""
        super().set_random_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.generator = th.Generator(device=self.device)
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(seed)

    def _noise(self, batch: int) -> th.Tensor:
        """``[batch, act]`` standard normal noise from the agent's generator (the reparameterised samples)."""
        return th.randn(
            batch,
            int(np.prod(self.action_space.shape)),
            generator=self.generator,
            device=self.device,
            dtype=self.actor.mu.weight.dtype,
        )

    # --- training ----------------------------------------------------------------------------

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        optimizers += [o for o in (self.coefficient.optimizer, self.value_optimizer) if o is not None]
        self._update_learning_rate(optimizers)

        logs: dict[str, list[float]] = defaultdict(list)
        for gradient_step in range(gradient_steps):
            for name, value in self._gradient_step(self._sample_batch(batch_size), gradient_step).items():
                logs[name].append(value)
        self._n_updates += gradient_steps

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for name, values in logs.items():
            self.logger.record(f"train/{name}", float(np.mean(values)))
        for name, value in self.definition.extra_logs(self.marginal).items():
            self.logger.record(f"train/{name}", float(value.item()))

    def _sample_batch(self, batch_size: int) -> ReplayBufferSamples:
        """A minibatch, its indices drawn from ``self.rng`` as a population member draws them (SB3's plain
        replay buffer); another buffer samples itself, with numpy's global generator."""
        buffer = self.replay_buffer
        assert buffer is not None
        if type(buffer) is not ReplayBuffer or buffer.optimize_memory_usage:
            return buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[return-value]
        upper = buffer.buffer_size if buffer.full else buffer.pos
        return buffer._get_samples(self.rng.integers(0, upper, size=batch_size), env=self._vec_normalize_env)

    def _gradient_step(self, replay_data: ReplayBufferSamples, gradient_step: int) -> dict[str, float]:
        """One update of the coefficient, critics, value network (v1 form) and actor
        (:func:`algos.update.gradient_step`); returns what it logs, under the definition's names (a
        non-finite value stops training here)."""
        nets = _SingleAgent(self)
        out = update.gradient_step(nets, nets.batch(replay_data), gradient_step, self.target_update_interval)
        names = self.definition.log_names()
        values = {}
        for key, value in out.items():
            name = names.get(key, key)
            values[name] = self._finite(float(value[0].item()), name)  # the one member's
        if "cost" not in names:  # SAC's log pi: checked, not logged
            values.pop("cost", None)
        return values

    def _value(self, net: th.nn.Module, obs: th.Tensor) -> th.Tensor:
        """``V(s)``, with the observations preprocessed as SB3's own networks see them (float32: the
        MuJoCo and dm_control domains observe float64)."""
        return net(preprocess_obs(obs, self.observation_space))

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
        """The actions to collect with, drawn as a population member draws them: uniform in ``[-1, 1]``
        from ``self.rng`` during the warm-up, then the definition's (the marginal first folds in the policy
        in the states about to be acted in). Returns (environment actions, actions in ``[-1, 1]``)."""
        if action_noise is not None:
            raise ValueError(f"{type(self).__name__} explores as its definition says; action_noise is not supported")
        act = int(np.prod(self.action_space.shape))
        if self.num_timesteps < learning_starts or self._last_obs is None:
            scaled = self.rng.uniform(-1.0, 1.0, (n_envs, act)).astype(np.float32)
        else:
            definition = self.definition
            with th.no_grad():
                obs_tensor, _ = self.policy.obs_to_tensor(self._last_obs)  # type: ignore[arg-type]
                mean, log_std, _ = self.actor.get_action_dist_params(obs_tensor)
                definition.observe(self.marginal, mean.unsqueeze(1), th.exp(2.0 * log_std).unsqueeze(1))  # [n, 1, act]
                marginal = None if self.marginal is None else self.marginal.arrays()
                scaled = definition.explore(
                    mean, log_std, lambda: self._noise(n_envs), marginal, getattr(self, "exploration_rng", None)
                )
        space = self.action_space
        action = policy.unscale(scaled, space.low.reshape(-1), space.high.reshape(-1))  # as the population does
        return self._checked_actions(action.reshape((n_envs, *space.shape)), scaled)

    def _on_step(self) -> None:
        super()._on_step()
        self.definition.after_step(self.coefficient, self.num_timesteps, self.learning_starts, self.n_envs)

    def _checked_actions(self, action: np.ndarray, buffer_action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not np.all(np.isfinite(action)):
            raise NonFiniteError(
                f"{type(self).__name__}: the action is {action.tolist()} at timestep {self.num_timesteps}; "
                "training stopped before it reached a checkpoint."
            )
        return action, buffer_action

    # --- saving ------------------------------------------------------------------------------

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "actor",  # aliases of the policy's networks, saved with it (as SB3 SAC excludes them)
            "critic",
            "critic_target",
            "coefficient",
            "marginal",
            "generator",
            "value_net",
            "value_net_target",
            "value_optimizer",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.coefficient.optimizer is not None:
            state_dicts.append("coefficient.optimizer")
        if self.value_net is not None:
            state_dicts += ["value_net", "value_net_target", "value_optimizer"]
        variables = ["coefficient.log_value"]
        if self.marginal is not None:
            variables += ["marginal.mean", "marginal.var", "marginal.count"]
        return state_dicts, variables


class _SingleAgent:
    """One agent as :func:`algos.update.gradient_step` sees a population of one: every tensor with a member
    axis of 1 (``[1, batch, ...]``), its marginal and coefficient the one member's. SB3's networks see
    ``[batch, ...]``, as they always do."""

    def __init__(self, model: RegularisedSAC) -> None:
        self.model = model
        self.definition = model.definition
        self.coefficient = model.coefficient
        self.marginal = model.marginal
        self.gamma = model.gamma
        self.actor_optimizer = model.actor.optimizer
        self.critic_optimizer = model.critic.optimizer
        self.value_optimizer = model.value_optimizer

    @staticmethod
    def batch(samples: ReplayBufferSamples) -> ReplayBufferSamples:
        """SB3's minibatch ``[batch, ...]`` as a population of one's, ``[1, batch, ...]`` (views, no copies)."""
        return ReplayBufferSamples(*(None if x is None else x.unsqueeze(0) for x in samples))

    def policy(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        mean, log_std, _ = self.model.actor.get_action_dist_params(obs[0])
        return mean.unsqueeze(0), log_std.unsqueeze(0)

    def noise(self, batch: int) -> th.Tensor:
        return self.model._noise(batch).unsqueeze(0)

    def critics(self, obs: th.Tensor, actions: th.Tensor, target: bool = False) -> th.Tensor:
        critic = self.model.critic_target if target else self.model.critic
        return th.cat(critic(obs[0], actions[0]), dim=1).unsqueeze(0)

    def value(self, obs: th.Tensor, target: bool = False) -> th.Tensor | None:
        net = self.model.value_net_target if target else self.model.value_net
        return None if net is None else self.model._value(net, obs[0]).unsqueeze(0)

    def polyak(self) -> None:
        model = self.model
        if model.value_net is not None and model.value_net_target is not None:
            polyak_update(model.value_net.parameters(), model.value_net_target.parameters(), model.tau)
        else:
            polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
            polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)
