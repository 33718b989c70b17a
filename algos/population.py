"""Population training: K members of one built-in agent trained together, weights stacked on a member axis.

Every network of the K members is one set of tensors with a leading member axis (``[K, in, out]``
weights, ``[K, 1, out]`` biases; the twin critics ``[K * 2, ...]``), evaluated with one
``torch.baddbmm`` per layer. Each member has its own replay buffer rows (``[K, N, ...]``), its own
random generators (numpy for sampling the buffer and the warm-up actions, torch for the policy's
noise, numpy for MIRL's exploration, as the SB3 classes use them), its own marginal, coefficient
and environment. Nothing couples members: each loss is a per-member mean (:mod:`algos.losses`),
their sum gives every member exactly its own gradient, and one Adam over stacked tensors is then
exactly per-member Adam (Adam is elementwise; the step count is shared because members step
together). There is no cross-member clipping or normalisation.

The SB3 classes stay the reference. :meth:`Population.from_models` stacks K freshly built
``algos.CLAC/SAC/MIRL`` models (so member k starts with the weights ``algos.make(..., seed=k)``
gives) and takes every setting from them; :meth:`Population.export` writes member k back into such
a model, so evaluation, traces, ``save`` and ``predict`` work on it unchanged. Given the same
weights, minibatch and noise, :meth:`Population.update` changes member k exactly as one
``RegularisedSAC._gradient_step`` changes the model (tested, both value-network forms, fixed and
automatic coefficients, float64 and float32).

Precision: ``"fp32"`` (exact, the default) or ``"bf16"``: the hidden layers' matrix products run
under ``torch.autocast(bfloat16)``; the output layers of the policy, critics and value networks,
the targets, log-probabilities, losses, Adam's state and the master weights stay float32.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from torch import nn

from algos import losses, policy
from algos.base import NonFiniteError, RegularisedSAC
from algos.clac import CLAC
from algos.information import information, update_marginal
from algos.mirl import MIRL

PRECISIONS = ("fp32", "bf16")
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's clamp of the actor's log std
SQUASH_EPSILON = 1e-6  # SB3's SquashedDiagGaussianDistribution epsilon
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


class UnsupportedModel(ValueError):
    """A model whose settings the population trainer does not implement (use the per-job SB3 trainer)."""


def kind_of(model: Any) -> str:
    for cls, name in ((MIRL, "mirl"), (CLAC, "clac")):
        if isinstance(model, cls):
            return name
    if isinstance(model, RegularisedSAC):
        return "sac"
    raise UnsupportedModel(f"{type(model).__name__} is not one of capbench's built-in agents (CLAC, SAC, MIRL)")


def buffer_bytes(members: int, buffer_size: int, obs_dim: int, action_dim: int, steps: int | None = None) -> int:
    """Bytes of the members' replay buffers (float32 observations, next observations, actions, reward, done).

    With ``steps`` given, a buffer never holds more than the steps it is trained for.
    """
    rows = min(buffer_size, steps) if steps is not None else buffer_size
    return members * rows * (2 * obs_dim + action_dim + 2) * 4


# --- stacked networks ----------------------------------------------------------------------------


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class StackedMLP(nn.Module):
    """``M`` MLPs of one shape: ``x [M, B, in] -> [M, B, out]`` with one ``baddbmm`` per layer."""

    def __init__(self, nets: Sequence[Sequence[nn.Linear]], activation: type[nn.Module]) -> None:
        super().__init__()
        depth = len(nets[0])
        if any(len(n) != depth for n in nets):
            raise UnsupportedModel("the members' networks differ in depth")
        self.weights = nn.ParameterList(
            nn.Parameter(th.stack([n[i].weight.detach().T.contiguous() for n in nets])) for i in range(depth)
        )
        self.biases = nn.ParameterList(
            nn.Parameter(th.stack([n[i].bias.detach().unsqueeze(0) for n in nets])) for i in range(depth)
        )
        self.activation = activation()
        self.autocast: str | None = None  # a device type: the hidden layers run in bfloat16 under autocast

    def forward(self, x: th.Tensor) -> th.Tensor:
        last = len(self.weights) - 1
        if self.autocast is not None and last > 0:
            with th.autocast(self.autocast, dtype=th.bfloat16):
                for w, b in zip(self.weights[:last], self.biases[:last], strict=True):
                    x = self.activation(th.baddbmm(b, x, w))
            x = x.float()
            return th.baddbmm(self.biases[last], x, self.weights[last])
        return policy.forward(x, list(self.weights), list(self.biases), self.activation)

    def write(self, index: int, layers: Sequence[nn.Linear]) -> None:
        """Copy network ``index`` of the stack into ``layers`` (an SB3 module's Linear layers)."""
        with th.no_grad():
            for w, b, layer in zip(self.weights, self.biases, layers, strict=True):
                layer.weight.copy_(w[index].T)
                layer.bias.copy_(b[index, 0])


def _polyak(params: Sequence[th.Tensor], targets: Sequence[th.Tensor], tau: float) -> None:
    with th.no_grad():  # as SB3's polyak_update, on the stacked tensors
        for param, target in zip(params, targets, strict=True):
            target.data.mul_(1 - tau)
            th.add(target.data, param.data, alpha=tau, out=target.data)


@dataclass
class Batch:
    """A minibatch per member: observations ``[K, B, obs]``, actions ``[K, B, act]``, the rest ``[K, B, 1]``."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    rewards: th.Tensor
    dones: th.Tensor


# --- the population -------------------------------------------------------------------------------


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
        self.kind = kind_of(models[0])
        first = models[0]
        for m in models:
            if kind_of(m) != self.kind:
                raise UnsupportedModel("a population's members must be one agent")
            check_supported(m)
            if _settings(m) != _settings(first):
                raise UnsupportedModel("a population's members must share every setting except their seed")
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

        actor_trunks = [_linears(m.actor.latent_pi) for m in models]
        self.actor = StackedMLP([[*trunk, _head(m)] for trunk, m in zip(actor_trunks, models, strict=True)], activation)
        self.n_critics = len(first.critic.q_networks)
        self.critic = StackedMLP([_linears(q) for m in models for q in m.critic.q_networks], activation)
        self.critic_target = StackedMLP([_linears(q) for m in models for q in m.critic_target.q_networks], activation)
        self.critic_target.requires_grad_(False)
        self.value = self.value_target = None
        if self.value_network:
            self.value = StackedMLP([_linears(m.value_net) for m in models], activation)
            self.value_target = StackedMLP([_linears(m.value_net_target) for m in models], activation)
            self.value_target.requires_grad_(False)
        for _, net in self._named_nets():
            net.to(self.device)
            net.autocast = self.device.type if precision == "bf16" else None

        adam = dict(first.policy.optimizer_kwargs)
        self.actor_optimizer = th.optim.Adam(self.actor.parameters(), lr=self.lr, **{"fused": True, **adam})
        self.critic_optimizer = th.optim.Adam(self.critic.parameters(), lr=self.lr, **{"fused": True, **adam})
        self.value_optimizer = (
            th.optim.Adam(self.value.parameters(), lr=self.lr, **{"fused": True, **adam})
            if self.value is not None
            else None
        )
        coefficient = first.coefficient
        self.automatic = coefficient.automatic
        self.budget = float(coefficient.budget) if self.automatic else 0.0
        self.log_coef = th.stack([m.coefficient.log_value.detach().reshape(1, 1) for m in models]).to(self.device)
        self.coef_optimizer = None
        if self.automatic:
            self.log_coef.requires_grad_(True)
            self.coef_optimizer = th.optim.Adam([self.log_coef], lr=self.lr)
        if self.kind != "sac":
            self.marginal_rate = float(first.marginal.rate)
            self.marginal_mean = th.stack([m.marginal.mean for m in models]).to(self.device)
            self.marginal_var = th.stack([m.marginal.var for m in models]).to(self.device)
            self.marginal_count = th.stack([m.marginal.count for m in models]).to(self.device)
        if self.kind == "mirl":
            self.beta_decay, self.epsilon = float(first.beta_decay), float(first.epsilon)
            self.explore_rngs = [np.random.default_rng(s) for s in self.seeds]

        # collection state
        self.num_timesteps = 0
        self.n_updates = 0
        self._buffer: dict[str, np.ndarray] | None = None
        self.pos, self.full = 0, False
        self.rngs = [np.random.default_rng(s) for s in self.seeds]
        self.generators = [th.Generator(device=self.device).manual_seed(s) for s in self.seeds]
        self._last_obs: np.ndarray | None = None
        self._episode_return = np.zeros(self.K)
        self._episode_length = np.zeros(self.K, dtype=np.int64)
        self.last_update: dict[str, th.Tensor] | None = None
        self.env_seconds = 0.0  # time spent stepping the members' environments (what overlapping could save)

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

    # --- the networks' forms --------------------------------------------------------------------

    def policy(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The pre-tanh mean and log std, ``[K, B, act]`` each (log std clamped as SB3 does)."""
        out = self.actor(obs)
        mean, log_std = out[..., : self.action_dim], out[..., self.action_dim :]
        return mean, th.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX)

    def _regulariser(self, obs: th.Tensor, eps: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Reparameterised squashed actions and their cost ``[K, B, 1]`` (SAC: log pi; CLAC/MIRL: information)."""
        mean, log_std = self.policy(obs)
        std = th.ones_like(mean) * log_std.exp()
        u = mean + eps * std
        actions = th.tanh(u)
        if self.kind == "sac":
            var = std**2
            log_prob = (-((u - mean) ** 2) / (2 * var) - std.log() - LOG_SQRT_2PI).sum(dim=-1)
            log_prob = log_prob - th.sum(th.log(1 - actions**2 + SQUASH_EPSILON), dim=-1)
            return actions, log_prob.unsqueeze(-1)
        if not bool((self.marginal_count > 0).all()):
            raise RuntimeError("a member trained before its marginal saw a state; learning_starts must be reached")
        info = information(u, mean, std.pow(2), self.marginal_mean.unsqueeze(1), self.marginal_var.unsqueeze(1))
        return actions, info.unsqueeze(-1)

    def _critics(self, net: StackedMLP, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """``[K, B, n_critics]``: the critics side by side, as ``th.cat(critic(obs, a), dim=1)`` in SB3."""
        x = th.cat([obs, actions], dim=-1)
        k, b, d = x.shape
        x = x.unsqueeze(1).expand(k, self.n_critics, b, d).reshape(k * self.n_critics, b, d)
        return net(x).reshape(k, self.n_critics, b).permute(0, 2, 1)

    # --- one update ------------------------------------------------------------------------------

    def update(
        self, batch: Batch, noise: tuple[th.Tensor, th.Tensor | None], gradient_step: int = 0
    ) -> dict[str, th.Tensor]:
        """One gradient step of every member on its own minibatch and noise ``(eps_pi, eps_next)``.

        The same computation, in the same order, as :meth:`algos.base.RegularisedSAC._gradient_step`
        (``gradient_step``: the index within one collection step's updates, as SB3's ``train`` counts
        it for ``target_update_interval``); returns each loss per member (``[K]``).
        """
        out: dict[str, th.Tensor] = {}
        eps_pi, eps_next = noise
        actions_pi, cost_pi = self._regulariser(batch.observations, eps_pi)
        coef = th.exp(self.log_coef.detach())
        out["coef"] = coef.reshape(-1)
        out["cost"] = cost_pi.detach().mean(dim=(-2, -1))

        if self.coef_optimizer is not None:  # PAPER 1, automatic coefficient: -log(coef) (cost - budget)
            coef_loss = losses.coefficient_loss(self.log_coef, cost_pi, self.budget)
            out["coef_loss"] = coef_loss.detach()
            self.coef_optimizer.zero_grad()
            coef_loss.sum().backward()
            self.coef_optimizer.step()

        with th.no_grad():
            if self.value_target is None:
                assert eps_next is not None
                next_actions, next_cost = self._regulariser(batch.next_observations, eps_next)
                next_qs = self._critics(self.critic_target, batch.next_observations, next_actions)
                next_q = losses.soft_value(next_qs, coef, next_cost)
            else:
                next_q = self.value_target(batch.next_observations)
            target_q = losses.td_target(batch.rewards, batch.dones, self.gamma, next_q)
        out["target_q"] = target_q.mean(dim=(-2, -1))

        current = self._critics(self.critic, batch.observations, batch.actions)
        critic_loss = losses.critic_loss([current[..., i : i + 1] for i in range(self.n_critics)], target_q)
        out["critic_loss"] = critic_loss.detach()
        self.critic_optimizer.zero_grad()
        critic_loss.sum().backward()
        self.critic_optimizer.step()

        q_pi = self._critics(self.critic, batch.observations, actions_pi)
        if self.value is not None:
            assert self.value_optimizer is not None
            with th.no_grad():
                value_target = losses.soft_value(q_pi, coef, cost_pi)
            value_loss = losses.value_loss(self.value(batch.observations), value_target)
            out["value_loss"] = value_loss.detach()
            self.value_optimizer.zero_grad()
            value_loss.sum().backward()
            self.value_optimizer.step()

        actor_loss = losses.policy_loss(coef, cost_pi, losses.min_q(q_pi))
        out["actor_loss"] = actor_loss.detach()
        params = list(self.actor.parameters())
        grads = th.autograd.grad(actor_loss.sum(), params)  # the actor's gradient only, not the critics'
        for p, g in zip(params, grads, strict=True):
            p.grad = g
        self.actor_optimizer.step()

        if gradient_step % self.target_update_interval == 0:
            if self.value is not None and self.value_target is not None:
                _polyak(list(self.value.parameters()), list(self.value_target.parameters()), self.tau)
            else:
                _polyak(list(self.critic.parameters()), list(self.critic_target.parameters()), self.tau)
        return out

    # --- collection ------------------------------------------------------------------------------

    def _allocate(self) -> dict[str, np.ndarray]:
        if self._buffer is None:
            k, n = self.K, self.buffer_size
            self._buffer = {
                "observations": np.zeros((k, n, self.obs_dim), np.float32),
                "next_observations": np.zeros((k, n, self.obs_dim), np.float32),
                "actions": np.zeros((k, n, self.action_dim), np.float32),
                "rewards": np.zeros((k, n), np.float32),
                "dones": np.zeros((k, n), np.float32),
            }
        return self._buffer

    def _add(self, obs: np.ndarray, next_obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, dones: np.ndarray):
        buf = self._allocate()
        buf["observations"][:, self.pos] = obs.reshape(self.K, -1)
        buf["next_observations"][:, self.pos] = next_obs.reshape(self.K, -1)
        buf["actions"][:, self.pos] = actions
        buf["rewards"][:, self.pos] = rewards
        buf["dones"][:, self.pos] = dones
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full, self.pos = True, 0

    def _sample(self) -> Batch:
        assert self._buffer is not None
        upper = self.buffer_size if self.full else self.pos
        idx = np.stack([rng.integers(0, upper, size=self.batch_size) for rng in self.rngs])
        rows = np.arange(self.K)[:, None]

        def take(name: str) -> th.Tensor:
            assert self._buffer is not None
            value = self._buffer[name][rows, idx]
            if value.ndim == 2:
                value = value[..., None]
            return th.as_tensor(value, device=self.device).to(self.dtype)

        return Batch(take("observations"), take("actions"), take("next_observations"), take("rewards"), take("dones"))

    def _obs_tensor(self, obs: np.ndarray) -> th.Tensor:
        return th.as_tensor(np.asarray(obs, np.float32).reshape(self.K, 1, -1), device=self.device).to(self.dtype)

    def _actions(self, obs: np.ndarray) -> np.ndarray:
        """Every member's action in ``[-1, 1]`` for its observation (what SB3 stores in its buffer)."""
        if self.num_timesteps < self.learning_starts:  # warm-up: uniform random actions
            return np.stack([rng.uniform(-1.0, 1.0, self.action_dim) for rng in self.rngs]).astype(np.float32)
        with th.no_grad():
            mean, log_std = self.policy(self._obs_tensor(obs))
            mean, log_std = mean[:, 0], log_std[:, 0]
            if self.kind != "sac":
                self._update_marginal(mean, th.exp(2.0 * log_std))
            if self.kind == "mirl":
                greedy = th.tanh(mean).cpu().numpy()
                m_mean, m_std = self.marginal_mean.cpu().numpy(), self.marginal_var.sqrt().cpu().numpy()
                scaled = np.empty_like(greedy)
                for k, rng in enumerate(self.explore_rngs):
                    u = rng.normal(m_mean[k], m_std[k], greedy[k : k + 1].shape)
                    explore = rng.random(1) < self.epsilon
                    scaled[k] = np.where(explore[:, None], np.tanh(u), greedy[k : k + 1])[0]
                return scaled.astype(np.float32)
            eps = self._noise(1)[:, 0]
            return th.tanh(mean + eps * log_std.exp()).float().cpu().numpy()

    def _update_marginal(self, mean: th.Tensor, var: th.Tensor) -> None:
        started = (self.marginal_count > 0).reshape(-1, 1)
        new_mean, new_var = update_marginal(self.marginal_mean, self.marginal_var, mean, var, self.marginal_rate)
        self.marginal_mean = th.where(started, new_mean, mean)
        self.marginal_var = th.where(started, new_var, var)
        self.marginal_count = self.marginal_count + 1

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

    def unscale(self, scaled: np.ndarray) -> np.ndarray:
        return self.low + 0.5 * (scaled + 1.0) * (self.high - self.low)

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
            actions = self.unscale(scaled).astype(np.float32)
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
            self._add(obs, stored, scaled, rewards, dones)
            self._last_obs = next_obs
            if self.kind == "mirl" and self.num_timesteps > self.learning_starts:
                with th.no_grad():
                    self.log_coef += math.log(1.0 - self.beta_decay)
            if self.num_timesteps > self.learning_starts:
                for gradient_step in range(self.gradient_steps):
                    self.last_update = self.train_step(gradient_step)
            if on_step is not None:
                on_step(self.num_timesteps)

    def train_step(self, gradient_step: int = 0) -> dict[str, th.Tensor]:
        """One update of every member on a minibatch of its own buffer, with noise from its own generator."""
        batch = self._sample()
        eps_pi = self._noise(self.batch_size)
        eps_next = self._noise(self.batch_size) if self.value_target is None else None
        out = self.update(batch, (eps_pi, eps_next), gradient_step)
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
        coef_name = "ent_coef" if self.kind == "sac" else "beta"
        names = {"coef": coef_name, "coef_loss": f"{coef_name}_loss", "cost": "mutual_information"}
        values = {
            f"train/{names.get(k, k)}": v.detach().float().cpu().tolist()
            for k, v in self.last_update.items()
            if not (k == "cost" and self.kind == "sac")
        }
        if self.kind != "sac":
            values["train/marginal_mean"] = self.marginal_mean.mean(dim=-1).float().cpu().tolist()
            values["train/marginal_std"] = self.marginal_var.sqrt().mean(dim=-1).float().cpu().tolist()
        return [{name: float(v[k]) for name, v in values.items()} for k in range(self.K)]

    # --- export, and state as data ---------------------------------------------------------------

    def export(self, k: int, model: RegularisedSAC) -> RegularisedSAC:
        """Write member ``k`` (weights, marginal, coefficient, counters) into ``model``, a model of the same agent."""
        if kind_of(model) != self.kind:
            raise ValueError(f"member {k} is a {self.kind} agent; cannot export it into a {type(model).__name__}")
        c = self.n_critics
        self.actor.write(k, [*_linears(model.actor.latent_pi), _HeadView(model)])
        for i, q in enumerate(model.critic.q_networks):
            self.critic.write(k * c + i, _linears(q))
        for i, q in enumerate(model.critic_target.q_networks):
            self.critic_target.write(k * c + i, _linears(q))
        if self.value is not None and self.value_target is not None:
            assert model.value_net is not None and model.value_net_target is not None
            self.value.write(k, _linears(model.value_net))
            self.value_target.write(k, _linears(model.value_net_target))
        with th.no_grad():
            model.coefficient.log_value.copy_(self.log_coef[k].reshape(1).to(model.device))
        if self.kind != "sac":
            model.marginal.mean = self.marginal_mean[k].detach().clone().to(model.device)
            model.marginal.var = self.marginal_var[k].detach().clone().to(model.device)
            model.marginal.count = self.marginal_count[k].detach().clone().to(model.device)
        if self.kind == "mirl":
            model.exploration_rng.bit_generator.state = self.explore_rngs[k].bit_generator.state
        model.num_timesteps = self.num_timesteps
        model._n_updates = self.n_updates
        return model

    def state(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, np.ndarray], dict[str, Any]]:
        """``(tensors, attributes, buffer arrays, buffer position)``: everything a resumed population needs."""
        tensors: dict[str, Any] = {
            "nets": {name: net.state_dict() for name, net in self._named_nets()},
            "optimizers": {name: opt.state_dict() for name, opt in self._named_optimizers()},
            "log_coef": self.log_coef.detach().cpu(),
            "generators": [g.get_state() for g in self.generators],
        }
        if self.kind != "sac":
            tensors["marginal"] = {
                "mean": self.marginal_mean.cpu(),
                "var": self.marginal_var.cpu(),
                "count": self.marginal_count.cpu(),
            }
        attributes = {
            "num_timesteps": self.num_timesteps,
            "n_updates": self.n_updates,
            "rngs": [rng.bit_generator.state for rng in self.rngs],
            "explore_rngs": [rng.bit_generator.state for rng in getattr(self, "explore_rngs", [])],
        }
        rows = self.buffer_size if self.full else self.pos
        arrays = {name: a[:, :rows] for name, a in (self._buffer or {}).items()}
        return tensors, attributes, arrays, {"pos": self.pos, "full": self.full, "rows": rows}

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
        if tuple(tensors["log_coef"].shape) != tuple(self.log_coef.shape):
            raise ValueError(f"the coefficients have shape {tuple(tensors['log_coef'].shape)}, not {self.K} members'")
        with th.no_grad():
            self.log_coef.copy_(tensors["log_coef"].to(self.device))
        if len(tensors["generators"]) != self.K:
            raise ValueError(f"{len(tensors['generators'])} generator states for {self.K} members")
        for g, s in zip(self.generators, tensors["generators"], strict=True):
            g.set_state(s)
        if self.kind != "sac":
            marginal = tensors["marginal"]
            self.marginal_mean = marginal["mean"].to(self.device, self.dtype)
            self.marginal_var = marginal["var"].to(self.device, self.dtype)
            self.marginal_count = marginal["count"].to(self.device)
        self.num_timesteps = int(attributes["num_timesteps"])
        self.n_updates = int(attributes["n_updates"])
        for rng, s in zip(self.rngs, attributes["rngs"], strict=True):
            rng.bit_generator.state = s
        for rng, s in zip(getattr(self, "explore_rngs", []), attributes["explore_rngs"], strict=True):
            rng.bit_generator.state = s
        if arrays is not None and position is not None:
            rows = int(position["rows"])
            if rows > self.buffer_size:
                raise ValueError(f"the saved buffers hold {rows} rows; this population's hold {self.buffer_size}")
            buf = self._allocate()
            for name, saved in arrays.items():
                if name not in buf or saved.shape[0] != self.K or saved.shape[2:] != buf[name].shape[2:]:
                    raise ValueError(f"replay array {name!r} does not fit this population's buffers")
                buf[name][:, :rows] = saved
            self.pos, self.full = int(position["pos"]), bool(position["full"])

    def _named_nets(self) -> list[tuple[str, StackedMLP]]:
        named = [("actor", self.actor), ("critic", self.critic), ("critic_target", self.critic_target)]
        if self.value is not None and self.value_target is not None:
            named += [("value", self.value), ("value_target", self.value_target)]
        return named

    def _named_optimizers(self) -> list[tuple[str, th.optim.Optimizer]]:
        named: list[tuple[str, th.optim.Optimizer]] = [
            ("actor", self.actor_optimizer),
            ("critic", self.critic_optimizer),
        ]
        if self.value_optimizer is not None:
            named.append(("value", self.value_optimizer))
        if self.coef_optimizer is not None:
            named.append(("coef", self.coef_optimizer))
        return named


# --- what the population takes from an SB3 model ------------------------------------------------


class _HeadView:
    """The actor's two output layers (mean, log std) seen as one Linear layer ``[2 * act, in]``."""

    def __init__(self, model: RegularisedSAC) -> None:
        self.mu, self.log_std = model.actor.mu, model.actor.log_std
        self.weight = _Concat(self.mu.weight, self.log_std.weight)
        self.bias = _Concat(self.mu.bias, self.log_std.bias)


class _Concat:
    def __init__(self, a: th.Tensor, b: th.Tensor) -> None:
        self.a, self.b = a, b

    def copy_(self, value: th.Tensor) -> None:
        n = self.a.shape[0]
        self.a.copy_(value[:n])
        self.b.copy_(value[n:])


def _head(model: RegularisedSAC) -> nn.Linear:
    """The mean and log-std layers as one Linear (their outputs side by side)."""
    mu, log_std = model.actor.mu, model.actor.log_std
    head = nn.Linear(mu.in_features, mu.out_features + log_std.out_features, dtype=mu.weight.dtype)
    with th.no_grad():
        head.weight.copy_(th.cat([mu.weight, log_std.weight]))
        head.bias.copy_(th.cat([mu.bias, log_std.bias]))
    return head


def _settings(model: RegularisedSAC) -> tuple:
    coefficient = model.coefficient
    return (
        type(model),
        model.gamma,
        model.tau,
        model.batch_size,
        model.learning_starts,
        model.gradient_steps,
        model.target_update_interval,
        model.buffer_size,
        model.value_network,
        float(model.lr_schedule(1)),
        coefficient.automatic,
        coefficient.budget,
        float(coefficient.log_value.detach().reshape(-1)[0]),
        tuple(model.observation_space.shape or ()),
        tuple(model.action_space.shape or ()),
        repr(model.policy.net_arch),
        getattr(model, "marginal_lr", None),
        getattr(model, "beta_decay", None),
        getattr(model, "epsilon", None),
    )


def check_supported(model: RegularisedSAC) -> None:
    """``UnsupportedModel`` naming every setting of ``model`` the population trainer does not implement."""
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.torch_layers import FlattenExtractor

    problems = []
    if model.use_sde:
        problems.append("use_sde")
    if model.n_envs != 1:
        problems.append(f"{model.n_envs} environments per model")
    if (model.train_freq.frequency, model.train_freq.unit.value) != (1, "step"):
        problems.append(f"train_freq {model.train_freq}")
    if model.gradient_steps < 1:
        problems.append(f"gradient_steps {model.gradient_steps}")
    if type(model.replay_buffer) is not ReplayBuffer or model.optimize_memory_usage:
        problems.append("a replay buffer other than SB3's plain ReplayBuffer")
    if model.action_noise is not None:
        problems.append("action_noise")
    if float(model.lr_schedule(1)) != float(model.lr_schedule(0)):
        problems.append("a learning-rate schedule")
    if model.policy.optimizer_class is not th.optim.Adam:
        problems.append(f"optimizer {model.policy.optimizer_class.__name__}")
    if not isinstance(model.actor.features_extractor, FlattenExtractor) or model.policy.share_features_extractor:
        problems.append("a features extractor other than SB3's FlattenExtractor")
    if len(model.observation_space.shape or ()) != 1:
        problems.append(f"observation space {model.observation_space}")
    if not (np.all(np.isfinite(model.action_space.low)) and np.all(np.isfinite(model.action_space.high))):
        problems.append("an unbounded action space")
    if problems:
        raise UnsupportedModel(
            f"the population trainer does not implement {', '.join(problems)}; use --trainer sb3 for this agent"
        )
