"""The paper's continuous N-chain (docs/paper.md section 4, settled from the authors' gym fork).

N states in a row, start in state 0. Each state hides a value ``h_s ~ Beta(a, b)``;
the action ``a in [-1, 1]`` maps to ``x = (a + 1) / 2`` and moves forward with
probability ``(1 - |x - h_s|) ** 12``, otherwise the agent stays. Reward is -1 per
step and 0 on the step that moves past the last state, which ends the episode; the
episode is cut at 100 steps. Perfect play therefore takes N steps and returns -(N - 1).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import TimeLimit

from domains.domain import Domain, Draw
from domains.parameters import Parameter
from domains.registry import register
from domains.splits import Split, stream_seed

N_STATES = 5
BETA_A = 10.0
BETA_B = 25.0
MAX_STEPS = 100
SHARPNESS = 12  # exponent of the forward probability


def forward_probability(action: float, hidden_value: float) -> float:
    """Probability of moving forward with ``action`` in a state with ``hidden_value``."""
    x = (float(np.clip(action, -1.0, 1.0)) + 1.0) / 2.0
    return (1.0 - abs(x - hidden_value)) ** SHARPNESS


class NChainEnv(gym.Env):
    """The continuous N-chain. The observation is the one-hot state index.

    Hidden values are fixed until changed on purpose: ``resample(rng)`` draws new ones from
    ``Beta(beta_a, beta_b)`` (``reset(options={"resample": True})`` does it with the env's
    generator); the capbench wrapper sets them per episode from ``params``.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - gymnasium's convention

    def __init__(
        self,
        n_states: int = N_STATES,
        beta_a: float = BETA_A,
        beta_b: float = BETA_B,
        hidden_values: Any = None,
        hidden_seed: int | np.random.SeedSequence | None = None,
    ) -> None:
        if n_states < 1:
            raise ValueError(f"n_states must be at least 1; got {n_states}")
        self.n_states = int(n_states)
        self.beta_a = float(beta_a)
        self.beta_b = float(beta_b)
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(self.n_states,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        if hidden_values is None:
            self.base_hidden_values = np.random.default_rng(hidden_seed).beta(
                self.beta_a, self.beta_b, size=self.n_states
            )
        else:
            self.base_hidden_values = check_hidden_values("hidden_values", hidden_values, self.n_states)
        self.hidden_values = self.base_hidden_values.copy()
        self.state = 0

    def resample(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Draw new hidden values from ``Beta(beta_a, beta_b)``; they stay until the next resample."""
        rng = self.np_random if rng is None else rng
        self.base_hidden_values = rng.beta(self.beta_a, self.beta_b, size=self.n_states)
        self.hidden_values = self.base_hidden_values.copy()
        return self.hidden_values.copy()

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_states, dtype=np.float32)
        obs[min(self.state, self.n_states - 1)] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if options and options.get("resample"):
            self.resample()
        self.state = 0
        return self._obs(), {"state": 0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = float(np.asarray(action, dtype=float).reshape(-1)[0])
        if not np.isfinite(a):
            raise ValueError(f"N-chain action must be finite; got {action!r}")
        if self.np_random.random() < forward_probability(a, float(self.hidden_values[self.state])):
            self.state += 1
        terminated = self.state >= self.n_states
        reward = 0.0 if terminated else -1.0
        return self._obs(), reward, terminated, False, {"state": self.state}


def check_hidden_values(name: str, value: Any, n: int | None = None) -> np.ndarray:
    """Hidden values: a list of finite numbers in [0, 1] (of length ``n`` when given)."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of numbers in [0, 1]; got {value!r}") from None
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name} must be finite numbers in [0, 1]; got {list(np.atleast_1d(value))!r}")
    if n is not None and arr.size != n:
        raise ValueError(f"{name} must have {n} entries (one per state); got {arr.size}")
    return arr


def _redraw_hidden(draw: Draw, rng: np.random.Generator) -> Draw:
    """A draw that moves the Beta shape implies new hidden values from the moved Beta."""
    fa, fb = float(draw.get("beta_a", 1.0)), float(draw.get("beta_b", 1.0))
    if "hidden_values" not in draw and (fa != 1.0 or fb != 1.0):
        draw["hidden_values"] = rng.beta(BETA_A * fa, BETA_B * fb, size=N_STATES).tolist()
    return draw


def _attr(name: str) -> Parameter:
    return Parameter(
        name=name,
        scales=f"shape parameter {name[-1]} of the Beta the hidden values are drawn from",
        field=f"NChainEnv.{name}",
        read=lambda u: np.array(getattr(u, name)),
        write=lambda u, v: setattr(u, name, float(v)),
    )


def _write_hidden(u: NChainEnv, value: np.ndarray) -> None:
    u.hidden_values = check_hidden_values("hidden_values", value, u.n_states)


def _check_param(name: str, value: Any, env: NChainEnv | None) -> np.ndarray:
    return check_hidden_values(name, value, N_STATES if env is None else env.n_states)


def _build(seed: int | None = None, **kwargs: Any) -> gym.Env:
    # The chain's hidden values follow from make()'s seed unless given: the same seed, the same chain.
    kwargs.setdefault("hidden_seed", None if seed is None else stream_seed(seed, "capbench/nchain-hidden"))
    return TimeLimit(NChainEnv(**kwargs), max_episode_steps=MAX_STEPS)


@register("nchain")
def nchain() -> Domain:
    return Domain(
        id="nchain",
        description="continuous N-chain (5 states, hidden values ~ Beta(10, 25), 100-step cap)",
        engine="python",
        raw_id="NChainEnv + TimeLimit(100)",
        build=_build,
        parameters=(
            Parameter(
                name="hidden_values",
                scales="the hidden value of each state (absolute, in [0, 1]; not a factor)",
                field="NChainEnv.hidden_values",
                read=lambda u: np.array(u.hidden_values),
                write=_write_hidden,
                kind="value",
                nominal=lambda u: u.base_hidden_values,
                check=_check_param,
            ),
            _attr("beta_a"),
            _attr("beta_b"),
        ),
        splits={
            "train": Split("train", {"beta_a": ((1.0, 1.0),), "beta_b": ((1.0, 1.0),)}),
            "random": Split("random", {"beta_a": ((0.9, 1.1),), "beta_b": ((0.9, 1.1),)}),
            "extreme": Split("extreme", {"beta_a": ((1.10, 1.25),), "beta_b": ((0.75, 0.90),)}),
        },
        apply_after_reset=True,
        complete=_redraw_hidden,
        notes="hidden values are redrawn from the shifted Beta whenever a draw moves its shape",
    )
