"""Population training: K members of one built-in agent trained together, weights stacked on a member axis.

Every network of the K members is one set of tensors with a leading member axis (:mod:`algos.stacked`:
``[K, in, out]`` weights, ``[K, 1, out]`` biases; the twin critics ``[K * 2, ...]``), evaluated with one
``torch.baddbmm`` per layer. Each member has its own replay buffer rows (:class:`Replay`,
``[K, N, ...]``), its own random generators (numpy for the buffer's minibatches and the warm-up
actions, torch for the policy's noise, numpy for MIRL's exploration), its own marginal and coefficient
(one :class:`~algos.information.Marginal` and one :class:`~algos.coefficient.Coefficient` with a member
axis) and its own environment. Nothing couples members: each loss is a per-member mean
(:mod:`algos.losses`), their sum gives every member exactly its own gradient, and one Adam over stacked
tensors is then exactly per-member Adam (Adam is elementwise; the step count is shared because members
step together). There is no cross-member clipping or normalisation.

The agent is its :class:`~algos.definition.Definition`, the update :func:`algos.update.gradient_step`:
the same objects and the same function the SB3 classes run with one member, so nothing here depends on
which agent it trains. :class:`Population` is built from K freshly made ``algos.CLAC/SAC/MIRL`` models
(:mod:`algos.bridge`), takes every setting from them, and writes member k back into such a model
(:meth:`Population.export`). Member k of a population and the SB3 agent built with seed k draw the same
random numbers the same way, so they follow the same trajectory: the same transitions, losses and
weights over a whole ``learn()`` (tests/algos/test_trainers_agree.py).

Precision: ``"fp32"`` (exact, the default) or ``"bf16"``: the hidden layers' matrix products run
under ``torch.autocast(bfloat16)``; the output layers of the policy, critics and value networks,
the targets, log-probabilities, losses, Adam's state and the master weights stay float32.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from algos import policy, update
from algos.base import NonFiniteError, RegularisedSAC
from algos.bridge import HeadView, check_supported, head, settings
from algos.coefficient import Coefficient
from algos.information import Marginal
from algos.stacked import StackedMLP, UnsupportedModel, linears, polyak

__all__ = [
    "PRECISIONS",
    "Batch",
    "Population",
    "Replay",
    "UnsupportedModel",
    "buffer_bytes",
    "check_supported",
    "native_bf16",
]

PRECISIONS = ("fp32", "bf16")
LOG_STD_MIN, LOG_STD_MAX = policy.LOG_STD_MIN, policy.LOG_STD_MAX  # SB3's clamp of the actor's log std


NATIVE_BF16_FLAGS = ("amx_bf16", "avx512_bf16")  # /proc/cpuinfo: the x86 units that multiply bf16 natively


def native_bf16(cpuinfo: str | Path = "/proc/cpuinfo") -> bool | None:
    """Whether this CPU multiplies bf16 natively (AMX-BF16 or AVX512-BF16 among its flags); None where unknown.

    Without either, oneDNN emulates bf16 matrix products in AVX-512 or AVX2 instructions, which is correct but
    usually slower than fp32: on a 2-core Skylake-SP VM the paper pendulum's population trained at 21
    member-steps/s per worker in bf16 against 47 in fp32 (``bench run --dry-run`` measures both).
    """
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return None  # not Linux, or no /proc
    flags = {word for line in text.splitlines() if line.startswith("flags") for word in line.split(":", 1)[-1].split()}
    if not flags:
        return None  # a CPU whose flags this file does not list (an ARM "Features" line): unknown
    return any(flag in flags for flag in NATIVE_BF16_FLAGS)


def buffer_bytes(members: int, buffer_size: int, obs_dim: int, action_dim: int, steps: int | None = None) -> int:
    """Bytes of the members' replay buffers (float32 observations, next observations, actions, reward, done).

    With ``steps`` given, a buffer never holds more than the steps it is trained for.
    """
    rows = min(buffer_size, steps) if steps is not None else buffer_size
    return members * rows * (2 * obs_dim + action_dim + 2) * 4


@dataclass
class Batch:
    """A minibatch per member: observations ``[K, B, obs]``, actions ``[K, B, act]``, the rest ``[K, B, 1]``."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    rewards: th.Tensor
    dones: th.Tensor


class Replay:
    """K members' replay buffers as ``[K, N, ...]`` float32 arrays, filled in step, sampled per member."""

    def __init__(self, members: int, size: int, obs_dim: int, action_dim: int) -> None:
        self.K, self.size, self.obs_dim, self.action_dim = members, size, obs_dim, action_dim
        self.arrays: dict[str, np.ndarray] | None = None  # allocated at the first transition
        self.pos, self.full = 0, False

    def allocate(self) -> dict[str, np.ndarray]:
        if self.arrays is None:
            k, n = self.K, self.size
            self.arrays = {
                "observations": np.zeros((k, n, self.obs_dim), np.float32),
                "next_observations": np.zeros((k, n, self.obs_dim), np.float32),
                "actions": np.zeros((k, n, self.action_dim), np.float32),
                "rewards": np.zeros((k, n), np.float32),
                "dones": np.zeros((k, n), np.float32),
            }
        return self.arrays

    def add(self, obs: np.ndarray, next_obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, dones: np.ndarray):
        buf = self.allocate()
        buf["observations"][:, self.pos] = obs.reshape(self.K, -1)
        buf["next_observations"][:, self.pos] = next_obs.reshape(self.K, -1)
        buf["actions"][:, self.pos] = actions
        buf["rewards"][:, self.pos] = rewards
        buf["dones"][:, self.pos] = dones
        self.pos += 1
        if self.pos == self.size:
            self.full, self.pos = True, 0

    def sample(self, rngs: Sequence[np.random.Generator], batch_size: int, dtype: th.dtype, device: th.device) -> Batch:
        """Member k's minibatch from its own rows, its indices from ``rngs[k]`` (as SB3 draws them, uniformly)."""
        assert self.arrays is not None
        upper = self.size if self.full else self.pos
        idx = np.stack([rng.integers(0, upper, size=batch_size) for rng in rngs])
        rows = np.arange(self.K)[:, None]

        def take(name: str) -> th.Tensor:
            assert self.arrays is not None
            value = self.arrays[name][rows, idx]
            if value.ndim == 2:
                value = value[..., None]
            return th.as_tensor(value, device=device).to(dtype)

        return Batch(take("observations"), take("actions"), take("next_observations"), take("rewards"), take("dones"))

    def state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The filled rows ``[K, rows, ...]`` and the position: what a resumed buffer needs."""
        rows = self.size if self.full else self.pos
        arrays = {name: a[:, :rows] for name, a in (self.arrays or {}).items()}
        return arrays, {"pos": self.pos, "full": self.full, "rows": rows}

    def restore(self, arrays: dict[str, np.ndarray], position: dict[str, Any]) -> None:
        rows = int(position["rows"])
        if rows > self.size:
            raise ValueError(f"the saved buffers hold {rows} rows; this population's hold {self.size}")
        buf = self.allocate()
        for name, saved in arrays.items():
            if name not in buf or saved.shape[0] != self.K or saved.shape[2:] != buf[name].shape[2:]:
                raise ValueError(f"replay array {name!r} does not fit this population's buffers")
            buf[name][:, :rows] = saved
        self.pos, self.full = int(position["pos"]), bool(position["full"])


class Population:
    """K members of one built-in agent, trained in lockstep; see the module docstring."""

    def __init__(
        self,
        models: Sequence[RegularisedSAC],
        *,
        precision: str = "fp32",
        device: str | th.device = "cpu",
    ) -> None:
        if not models:
            raise ValueError("a population needs at least one member")
        if precision not in PRECISIONS:
            raise ValueError(f"unknown precision {precision!r}; known: {', '.join(PRECISIONS)}")
        first = models[0]
        for m in models:
            if not isinstance(m, RegularisedSAC):
                raise UnsupportedModel(f"{type(m).__name__} is not a RegularisedSAC (CLAC, SAC, MIRL or a subclass)")
            if type(m) is not type(first):
                raise UnsupportedModel("a population's members must be one agent")
            check_supported(m)
            if settings(m) != settings(first):
                raise UnsupportedModel("a population's members must share every setting except their seed")
        self.definition = first.definition
        self.device = th.device(device)
        self.precision = precision
        self.K = len(models)
        self.seeds = [int(m.seed) if m.seed is not None else 0 for m in models]
        self.obs_dim = int(np.prod(first.observation_space.shape))
        self.action_dim = int(np.prod(first.action_space.shape))
        self.low = np.asarray(first.action_space.low, dtype=np.float64).reshape(-1)
        self.high = np.asarray(first.action_space.high, dtype=np.float64).reshape(-1)
        self.gamma, self.tau = float(first.gamma), float(first.tau)
        self.batch_size, self.gradient_steps = int(first.batch_size), int(first.gradient_steps)
        self.learning_starts = int(first.learning_starts)
        self.target_update_interval = int(first.target_update_interval)
        self.buffer_size = int(first.buffer_size)
        self.value_network = bool(first.value_network)
        self.lr = float(first.lr_schedule(1))
        self.dtype = first.actor.mu.weight.dtype
        activation = first.policy.activation_fn

        actor_trunks = [linears(m.actor.latent_pi) for m in models]
        self.actor = StackedMLP([[*trunk, head(m)] for trunk, m in zip(actor_trunks, models, strict=True)], activation)
        self.n_critics = len(first.critic.q_networks)
        self.critic = StackedMLP([linears(q) for m in models for q in m.critic.q_networks], activation)
        self.critic_target = StackedMLP([linears(q) for m in models for q in m.critic_target.q_networks], activation)
        self.critic_target.requires_grad_(False)
        self.value_net = self.value_net_target = None
        if self.value_network:
            self.value_net = StackedMLP([linears(m.value_net) for m in models], activation)
            self.value_net_target = StackedMLP([linears(m.value_net_target) for m in models], activation)
            self.value_net_target.requires_grad_(False)
        for _, net in self._named_nets():
            net.to(self.device)
            net.autocast = self.device.type if precision == "bf16" else None

        adam = dict(first.policy.optimizer_kwargs)
        self.actor_optimizer = th.optim.Adam(self.actor.parameters(), lr=self.lr, **{"fused": True, **adam})
        self.critic_optimizer = th.optim.Adam(self.critic.parameters(), lr=self.lr, **{"fused": True, **adam})
        self.value_optimizer = (
            th.optim.Adam(self.value_net.parameters(), lr=self.lr, **{"fused": True, **adam})
            if self.value_net is not None
            else None
        )
        self.coefficient = Coefficient.stack([m.coefficient for m in models], self.device)
        self.marginal = None
        if first.marginal is not None:
            self.marginal = Marginal.stack([m.marginal for m in models if m.marginal is not None], self.device)
        self.explore_rngs = [np.random.default_rng(s) for s in self.seeds] if self.definition.explores_with_rng else []

        # collection state
        self.num_timesteps = 0
        self.n_updates = 0
        self.replay = Replay(self.K, self.buffer_size, self.obs_dim, self.action_dim)
        self.seed(self.seeds)
        self._last_obs: np.ndarray | None = None
        self._episode_return = np.zeros(self.K)
        self._episode_length = np.zeros(self.K, dtype=np.int64)
        self.last_update: dict[str, th.Tensor] | None = None
        self.env_seconds = 0.0  # time spent stepping the members' environments (what overlapping could save)
        self._noise_queue: list[th.Tensor] = []  # noise handed to update(), used before any drawn

    # --- random numbers, per member -------------------------------------------------------------

    def seed(self, seeds: Sequence[int]) -> None:
        """Re-seed every member's buffer-sampling, warm-up and policy-noise generators (a chunk's start)."""
        self.rngs = [np.random.default_rng(int(s)) for s in seeds]
        self.generators = [th.Generator(device=self.device).manual_seed(int(s)) for s in seeds]

    def _noise(self, batch: int) -> th.Tensor:
        dtype = self.dtype
        return th.stack(
            [th.randn(batch, self.action_dim, generator=g, device=self.device, dtype=dtype) for g in self.generators]
        )

    # --- the networks, as algos.update.gradient_step sees them ------------------------------------

    def policy(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The pre-tanh mean and log std, ``[K, B, act]`` each (log std clamped as SB3 does)."""
        out = self.actor(obs)
        mean, log_std = out[..., : self.action_dim], out[..., self.action_dim :]
        return mean, th.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX)

    def noise(self, batch: int) -> th.Tensor:
        """``[K, batch, act]``: each member's noise from its own generator (or the next one handed to update)."""
        return self._noise_queue.pop(0) if self._noise_queue else self._noise(batch)

    def critics(self, obs: th.Tensor, actions: th.Tensor, target: bool = False) -> th.Tensor:
        """``[K, B, n_critics]``: the critics side by side, as ``th.cat(critic(obs, a), dim=1)`` in SB3."""
        net = self.critic_target if target else self.critic
        x = th.cat([obs, actions], dim=-1)
        k, b, d = x.shape
        x = x.unsqueeze(1).expand(k, self.n_critics, b, d).reshape(k * self.n_critics, b, d)
        return net(x).reshape(k, self.n_critics, b).permute(0, 2, 1)

    def value(self, obs: th.Tensor, target: bool = False) -> th.Tensor | None:
        net = self.value_net_target if target else self.value_net
        return None if net is None else net(obs)

    def polyak(self) -> None:
        if self.value_net is not None and self.value_net_target is not None:
            polyak(list(self.value_net.parameters()), list(self.value_net_target.parameters()), self.tau)
        else:
            polyak(list(self.critic.parameters()), list(self.critic_target.parameters()), self.tau)

    # --- one update ------------------------------------------------------------------------------

    def update(
        self, batch: Batch, noise: tuple[th.Tensor, th.Tensor | None] | None = None, gradient_step: int = 0
    ) -> dict[str, th.Tensor]:
        """One gradient step of every member on its own minibatch (:func:`algos.update.gradient_step`, the
        SB3 classes' update) with noise ``(eps_pi, eps_next)`` if given, else drawn from the members'
        generators; returns each quantity per member (``[K]``)."""
        self._noise_queue = [] if noise is None else [n for n in noise if n is not None]
        try:
            return update.gradient_step(self, batch, gradient_step, self.target_update_interval)
        finally:
            self._noise_queue = []

    # --- collection ------------------------------------------------------------------------------

    def _obs_tensor(self, obs: np.ndarray) -> th.Tensor:
        return th.as_tensor(np.asarray(obs, np.float32).reshape(self.K, 1, -1), device=self.device).to(self.dtype)

    def _actions(self, obs: np.ndarray) -> np.ndarray:
        """Every member's action in ``[-1, 1]`` for its observation (what SB3 stores in its buffer)."""
        if self.num_timesteps < self.learning_starts:  # warm-up: uniform random actions
            return np.stack([rng.uniform(-1.0, 1.0, self.action_dim) for rng in self.rngs]).astype(np.float32)
        definition = self.definition
        with th.no_grad():
            mean, log_std = self.policy(self._obs_tensor(obs))
            mean, log_std = mean[:, 0], log_std[:, 0]
            definition.observe(self.marginal, mean.unsqueeze(0), th.exp(2.0 * log_std).unsqueeze(0))  # [1, K, act]
            marginal = None if self.marginal is None else self.marginal.arrays()
            explore_rngs = self.explore_rngs or [None] * self.K
            scaled = np.empty((self.K, self.action_dim), np.float32)
            for k, generator in enumerate(self.generators):  # member k as one agent: its own noise and draws
                scaled[k] = definition.explore(
                    mean[k : k + 1],
                    log_std[k : k + 1],
                    lambda g=generator: th.randn(1, self.action_dim, generator=g, device=self.device, dtype=self.dtype),
                    None if marginal is None else (marginal[0][k], marginal[1][k]),
                    explore_rngs[k],
                )[0]
            return scaled

    def seed_noise(self, seeds: Sequence[int]) -> None:
        """Re-seed only the members' torch generators (the policy's noise), e.g. for a stochastic evaluation."""
        self.generators = [th.Generator(device=self.device).manual_seed(int(s)) for s in seeds]

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Every member's action for its observation ``[K, obs]``, in the environment's units:
        ``tanh`` of the policy's mean, or of a sample ``mean + std * eps`` with ``eps`` from the member's
        own torch generator (:meth:`seed_noise`). In float32 whatever the training precision (the master
        weights), so a bf16 run is evaluated on the weights it learned; the arithmetic is
        :class:`algos.policy.PolicyStack`'s, so :meth:`policies` evaluated there give the same actions."""
        autocast, self.actor.autocast = self.actor.autocast, None
        try:
            with th.no_grad():
                out = self.actor(self._obs_tensor(obs))
                return policy.actions(
                    out,
                    "squashed_gaussian",
                    self.action_dim,
                    deterministic,
                    lambda: self._noise(1)[:, 0],
                    self.low,
                    self.high,
                )
        finally:
            self.actor.autocast = autocast

    def policies(self) -> list[policy.Policy]:
        """Every member's actor as data (:class:`algos.policy.Policy`), as it stands now."""
        activation = policy.activation_name(self.actor.activation)
        low, high = self.low.astype(np.float32), self.high.astype(np.float32)
        with th.no_grad():
            weights = [w.detach().cpu().float().numpy() for w in self.actor.weights]
            biases = [b.detach().cpu().float().numpy() for b in self.actor.biases]
        return [
            policy.Policy(
                tuple(np.ascontiguousarray(w[k]) for w in weights),
                tuple(b[k, 0].copy() for b in biases),
                activation,
                "squashed_gaussian",
                low,
                high,
            )
            for k in range(self.K)
        ]

    def start_episodes(self, envs: Sequence[Any], seeds: Sequence[int] | None = None) -> None:
        """Start a new episode in every member's environment (a chunk's start; seeded when ``seeds``)."""
        chosen = [None] * self.K if seeds is None else [int(s) for s in seeds]
        obs = [env.reset(seed=s)[0] for env, s in zip(envs, chosen, strict=True)]
        self._last_obs = np.stack([np.asarray(o, np.float32).reshape(-1) for o in obs])
        self._episode_return[:] = 0.0
        self._episode_length[:] = 0

    def learn(
        self,
        envs: Sequence[Any],
        steps: int,
        on_episode: Callable[[int, int, float, int], None] | None = None,
        on_step: Callable[[int], None] | None = None,
    ) -> None:
        """Collect ``steps`` steps in every member's environment, one update per step after ``learning_starts``.

        As SB3's ``learn`` with ``train_freq=1``: the action is random before ``learning_starts``
        (CLAC/MIRL update their marginal from then on), the transition is stored (the episode's
        real last observation; only termination, not truncation, cuts the bootstrap), MIRL's beta
        decays, and once more than ``learning_starts`` steps are collected, every member takes
        ``gradient_steps`` updates. ``on_episode(member, timestep, return, length)`` is called at
        every episode's end, ``on_step(timestep)`` after every step.
        """
        if len(envs) != self.K:
            raise ValueError(f"a population of {self.K} needs {self.K} environments; got {len(envs)}")
        if self._last_obs is None:
            self.start_episodes(envs)
        for _ in range(steps):
            obs = self._last_obs
            assert obs is not None
            scaled = self._actions(obs)
            if not np.all(np.isfinite(scaled)):
                bad = sorted({int(k) for k in np.nonzero(~np.isfinite(scaled))[0]})
                raise NonFiniteError(
                    f"population member(s) {bad} (seeds {[self.seeds[k] for k in bad]}) chose a non-finite action "
                    f"at timestep {self.num_timesteps}; training stopped before it reached a checkpoint."
                )
            actions = policy.unscale(scaled, self.low, self.high)
            next_obs = np.empty_like(obs)
            stored = np.empty_like(obs)
            rewards = np.empty(self.K, np.float32)
            dones = np.zeros(self.K, np.float32)
            self.num_timesteps += 1
            started = time.perf_counter()
            for k, env in enumerate(envs):
                o, r, terminated, truncated, _ = env.step(actions[k])
                o = np.asarray(o, np.float32).reshape(-1)
                rewards[k] = r
                stored[k] = o
                dones[k] = float(terminated)
                self._episode_return[k] += float(r)
                self._episode_length[k] += 1
                if terminated or truncated:
                    if on_episode is not None:
                        on_episode(k, self.num_timesteps, float(self._episode_return[k]), int(self._episode_length[k]))
                    self._episode_return[k], self._episode_length[k] = 0.0, 0
                    o = np.asarray(env.reset()[0], np.float32).reshape(-1)
                next_obs[k] = o
            self.env_seconds += time.perf_counter() - started
            self.replay.add(obs, stored, scaled, rewards, dones)
            self._last_obs = next_obs
            self.definition.after_step(self.coefficient, self.num_timesteps, self.learning_starts)
            if self.num_timesteps > self.learning_starts:
                for gradient_step in range(self.gradient_steps):
                    self.last_update = self.train_step(gradient_step)
            if on_step is not None:
                on_step(self.num_timesteps)

    def train_step(self, gradient_step: int = 0) -> dict[str, th.Tensor]:
        """One update of every member on a minibatch of its own buffer, with noise from its own generator."""
        batch = self.replay.sample(self.rngs, self.batch_size, self.dtype, self.device)
        out = self.update(batch, None, gradient_step)
        self.n_updates += 1
        stacked = th.stack([v.float() for v in out.values()])
        if not bool(th.isfinite(stacked).all()):
            bad = sorted({int(k) for k in th.nonzero(~th.isfinite(stacked))[:, 1].tolist()})
            names = [n for n, v in out.items() if not bool(th.isfinite(v).all())]
            raise NonFiniteError(
                f"population member(s) {bad} (seeds {[self.seeds[k] for k in bad]}): {', '.join(names)} not finite "
                f"at timestep {self.num_timesteps} (gradient update {self.n_updates}); training stopped before it "
                "reached a checkpoint. Check the environment's rewards and observations, or lower the learning rate."
            )
        return out

    def logs(self) -> list[dict[str, float]]:
        """Every member's ``train/`` quantities of the last update, under the names its SB3 class logs them."""
        if self.last_update is None:
            return [{} for _ in range(self.K)]
        names = self.definition.log_names()
        values = {
            f"train/{names.get(k, k)}": v.detach().float().cpu().tolist()
            for k, v in self.last_update.items()
            if k != "cost" or "cost" in names
        }
        for name, v in self.definition.extra_logs(self.marginal).items():
            values[f"train/{name}"] = v.float().cpu().tolist()
        return [{name: float(v[k]) for name, v in values.items()} for k in range(self.K)]

    # --- export, and state as data ---------------------------------------------------------------

    def export(self, k: int, model: RegularisedSAC) -> RegularisedSAC:
        """Write member ``k`` (weights, marginal, coefficient, counters) into ``model``, a model of the same agent."""
        if not isinstance(model, RegularisedSAC) or model.definition != self.definition:
            raise ValueError(f"member {k} is a {self.definition} agent; cannot export it into a {type(model).__name__}")
        c = self.n_critics
        self.actor.write(k, [*linears(model.actor.latent_pi), HeadView(model)])
        for i, q in enumerate(model.critic.q_networks):
            self.critic.write(k * c + i, linears(q))
        for i, q in enumerate(model.critic_target.q_networks):
            self.critic_target.write(k * c + i, linears(q))
        if self.value_net is not None and self.value_net_target is not None:
            assert model.value_net is not None and model.value_net_target is not None
            self.value_net.write(k, linears(model.value_net))
            self.value_net_target.write(k, linears(model.value_net_target))
        with th.no_grad():
            model.coefficient.log_value.copy_(self.coefficient.log_value[k : k + 1].to(model.device))
        if self.marginal is not None and model.marginal is not None:
            mean, var, count = self.marginal.member(k)
            model.marginal.mean, model.marginal.var = mean.to(model.device), var.to(model.device)
            model.marginal.count = count.to(model.device)
        if self.definition.explores_with_rng:
            model.exploration_rng.bit_generator.state = self.explore_rngs[k].bit_generator.state
        model.num_timesteps = self.num_timesteps
        model._n_updates = self.n_updates
        return model

    def state(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, np.ndarray], dict[str, Any]]:
        """``(tensors, attributes, buffer arrays, buffer position)``: everything a resumed population needs."""
        tensors: dict[str, Any] = {
            "nets": {name: net.state_dict() for name, net in self._named_nets()},
            "optimizers": {name: opt.state_dict() for name, opt in self._named_optimizers()},
            "log_coef": self.coefficient.log_value.detach().cpu(),
            "generators": [g.get_state() for g in self.generators],
        }
        if self.marginal is not None:
            tensors["marginal"] = {
                "mean": self.marginal.mean.cpu(),
                "var": self.marginal.var.cpu(),
                "count": self.marginal.count.cpu(),
            }
        attributes = {
            "num_timesteps": self.num_timesteps,
            "n_updates": self.n_updates,
            "rngs": [rng.bit_generator.state for rng in self.rngs],
            "explore_rngs": [rng.bit_generator.state for rng in self.explore_rngs],
        }
        arrays, position = self.replay.state()
        return tensors, attributes, arrays, position

    def restore(
        self,
        tensors: dict[str, Any],
        attributes: dict[str, Any],
        arrays: dict[str, np.ndarray] | None,
        position: dict[str, Any] | None,
    ) -> None:
        """Fill this (freshly built) population from :meth:`state`'s output; ``ValueError`` if it does not fit."""
        nets = dict(self._named_nets())
        if set(tensors["nets"]) != set(nets):
            raise ValueError(f"networks {sorted(tensors['nets'])} are not this population's {sorted(nets)}")
        for name, net in nets.items():
            net.load_state_dict(tensors["nets"][name])
        for name, opt in self._named_optimizers():
            opt.load_state_dict(tensors["optimizers"][name])
        log_coef = self.coefficient.log_value
        if tuple(tensors["log_coef"].shape) != tuple(log_coef.shape):
            raise ValueError(f"the coefficients have shape {tuple(tensors['log_coef'].shape)}, not {self.K} members'")
        with th.no_grad():
            log_coef.copy_(tensors["log_coef"].to(self.device))
        if len(tensors["generators"]) != self.K:
            raise ValueError(f"{len(tensors['generators'])} generator states for {self.K} members")
        for g, s in zip(self.generators, tensors["generators"], strict=True):
            g.set_state(s)
        if self.marginal is not None:
            marginal = tensors["marginal"]
            self.marginal.mean = marginal["mean"].to(self.device, self.dtype)
            self.marginal.var = marginal["var"].to(self.device, self.dtype)
            self.marginal.count = marginal["count"].to(self.device)
        self.num_timesteps = int(attributes["num_timesteps"])
        self.n_updates = int(attributes["n_updates"])
        for rng, s in zip(self.rngs, attributes["rngs"], strict=True):
            rng.bit_generator.state = s
        for rng, s in zip(self.explore_rngs, attributes["explore_rngs"], strict=True):
            rng.bit_generator.state = s
        if arrays is not None and position is not None:
            self.replay.restore(arrays, position)

    def _named_nets(self) -> list[tuple[str, StackedMLP]]:
        named = [("actor", self.actor), ("critic", self.critic), ("critic_target", self.critic_target)]
        if self.value_net is not None and self.value_net_target is not None:
            named += [("value", self.value_net), ("value_target", self.value_net_target)]
        return named

    def _named_optimizers(self) -> list[tuple[str, th.optim.Optimizer]]:
        named: list[tuple[str, th.optim.Optimizer]] = [
            ("actor", self.actor_optimizer),
            ("critic", self.critic_optimizer),
        ]
        if self.value_optimizer is not None:
            named.append(("value", self.value_optimizer))
        if self.coefficient.optimizer is not None:
            named.append(("coef", self.coefficient.optimizer))
        return named
