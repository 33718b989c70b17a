"""The wrapper that puts a domain's parameters into force, episode by episode, and ``make``, which builds a domain's
environment in it (and ``describe``, which reads the nominal physics from one)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from domains.domain import Domain, Draw
from domains.parameters import as_json_value, validate_params
from domains.registry import DomainUnavailable, get, unavailable
from domains.splits import Split, stream_seed

# Draws come from their own stream of the reset seed, so they never shift the task's own noise.
_DRAW_STREAM = "capbench/draws"


class ParametrisedEnv(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Applies one parameter draw per episode and reports it in ``info``.

    Each ``reset`` restores every parameter to its nominal, applies the episode's draw
    (from ``options["params"]``, else the fixed ``params``, else a new draw from the
    ``split``), reads the engine back and raises if a value did not take effect.
    ``info["params"]`` holds the factors in force, ``info["physics"]`` the absolute
    values read from the engine. Steps pass straight through.
    """

    def __init__(
        self,
        env: gym.Env,
        domain: Domain | str,
        split: Split | str | None = None,
        params: Mapping[str, Any] | None = None,
        seed: int | None = None,
    ) -> None:
        domain = get(domain) if isinstance(domain, str) else domain
        split = domain.split(split) if isinstance(split, str) else split
        # Recorded so that gymnasium can rebuild the env from its spec (check_env does).
        gym.utils.RecordConstructorArgs.__init__(
            self, domain=domain.id, split=None if split is None else split.name, params=params, seed=seed
        )
        gym.Wrapper.__init__(self, env)
        self.domain = domain
        self.split = split
        self.fixed = validate_params(domain.id, domain.parameters, params, env.unwrapped)
        self._pending_seed = seed
        self._draw_rng = np.random.default_rng(None if seed is None else stream_seed(seed, _DRAW_STREAM))
        self._nominal: dict[str, np.ndarray] | None = None
        self.params: dict[str, Any] = {}
        self.physics: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        options = dict(options or {})
        override = validate_params(
            self.domain.id, self.domain.parameters, options.pop("params", None), self.env.unwrapped
        )
        if seed is None and self._pending_seed is not None:
            seed = self._pending_seed
        self._pending_seed = None
        if seed is not None:
            self._draw_rng = np.random.default_rng(stream_seed(seed, _DRAW_STREAM))
        draw = self._next_draw(override)
        if self.domain.apply_after_reset:
            obs, info = self.env.reset(seed=seed, options=options or None)
            self._apply(draw)
        else:
            self._apply(draw)
            obs, info = self.env.reset(seed=seed, options=options or None)
        info = dict(info)
        info["params"] = dict(self.params)
        info["physics"] = dict(self.physics)
        return obs, info

    def _next_draw(self, override: Draw) -> Draw:
        if override:
            draw = {**self.fixed, **override}
        elif self.split is not None:
            draw = {**self.split.sample(self._draw_rng), **self.fixed}
        else:
            draw = dict(self.fixed)
        return self.domain.complete_draw(draw, self._draw_rng)

    def _apply(self, draw: Draw) -> None:
        u = self.env.unwrapped
        if self._nominal is None:
            self._nominal = {p.name: np.array(p.read(u), dtype=float) for p in self.domain.parameters}
        targets: dict[str, np.ndarray] = {}
        params: dict[str, Any] = {}
        for p in self.domain.parameters:
            if p.kind == "factor":
                factor = float(draw.get(p.name, 1.0))
                targets[p.name] = self._nominal[p.name] * factor
                params[p.name] = factor
            else:
                if p.name in draw:
                    value = draw[p.name]
                else:
                    value = p.nominal(u) if p.nominal is not None else self._nominal[p.name]
                targets[p.name] = np.array(value, dtype=float)
                params[p.name] = as_json_value(targets[p.name])
            p.write(u, targets[p.name])
        if self.domain.settle is not None:
            self.domain.settle(u)
        physics: dict[str, Any] = {}
        for p in self.domain.parameters:
            got, target = np.asarray(p.read(u), dtype=float), targets[p.name]
            # The engines store doubles: a written value reads back equal up to rounding.
            if got.shape != target.shape or not (np.abs(got - target) <= 1e-9 + 1e-6 * np.abs(target)).all():
                raise RuntimeError(
                    f"parameter {p.name!r} of {self.domain.id!r} did not take effect: wrote "
                    f"{as_json_value(target)} to {p.field}, the engine reads {as_json_value(got)}"
                )
            physics[p.name] = as_json_value(got)
        self.params, self.physics = params, physics


def observed_names(domain_id: str) -> list[str]:
    """The parameters ``observe_params=True`` appends to the observation, in this order: the domain's factor
    parameters as it declares them (``bench domains ID`` lists them)."""
    return [p.name for p in get(domain_id).parameters if p.kind == "factor"]


class ObservedParams(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The observation with each factor parameter's factor in force appended (:func:`observed_names` order):
    the engine's value read back after the episode's draw over its nominal, so the agent sees the physics it
    acts in (CARL's "context visible"). Constant within an episode; 1.0 for a parameter at its nominal."""

    def __init__(self, env: ParametrisedEnv) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        self.names = observed_names(env.domain.id)
        space = env.observation_space
        if not self.names:
            raise ValueError(f"{env.domain.id!r} has no factor parameters to observe (observe_params)")
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"observe_params needs a flat Box observation; {env.domain.id!r} has {space}")
        n = len(self.names)
        self.observation_space = gym.spaces.Box(
            np.concatenate([space.low, np.zeros(n)]).astype(space.dtype),
            np.concatenate([space.high, np.full(n, np.inf)]).astype(space.dtype),
            dtype=space.dtype,
        )
        self.factors = np.ones(n, dtype=space.dtype)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        wrapped: ParametrisedEnv = self.env  # type: ignore[assignment]
        nominal = wrapped._nominal or {}
        factors = []
        for name in self.names:
            got, base = np.asarray(wrapped.physics[name], dtype=float), np.asarray(nominal[name], dtype=float)
            shown = base != 0  # a zero nominal (a massless site) has no factor; every other element has the same
            factors.append(float(np.mean(got[shown] / base[shown])) if shown.any() else 1.0)
        self.factors = np.asarray(factors, dtype=self.observation_space.dtype)
        return self.observation(obs), info

    def observation(self, observation: Any) -> np.ndarray:
        return np.concatenate([np.asarray(observation).reshape(-1), self.factors]).astype(self.observation_space.dtype)


def make(
    domain_id: str,
    split: str | Split | None = None,
    params: Mapping[str, Any] | None = None,
    seed: int | None = None,
    observe_params: bool = False,
    **env_kwargs: Any,
) -> gym.Env:
    """Build a domain's environment.

    With ``split`` (a name, or a :class:`Split` a suite defines), every reset draws new factors from it with
    the env's seeded
    generator; with ``params``, those factors are fixed (unnamed ones nominal, and they
    win over a split's draw). ``seed`` seeds the first reset and the spaces. ``observe_params``: the
    observation ends with each factor parameter's factor in force (:class:`ObservedParams`).
    """
    domain = get(domain_id)
    if (why := unavailable(domain_id)) is not None:
        raise DomainUnavailable(why)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None; got {seed!r}")
    seed = None if seed is None else int(seed)
    chosen = domain.split(split) if isinstance(split, str) else split
    validate_params(domain.id, domain.parameters, params)  # names and factors, before an engine starts
    raw = domain.build(seed=seed, **env_kwargs)
    try:
        env = ParametrisedEnv(raw, domain, split=chosen, params=params, seed=seed)
    except ValueError:
        raw.close()
        raise
    if observe_params:
        env = ObservedParams(env)
    if seed is not None:
        env.action_space.seed(seed)
        env.observation_space.seed(seed)
    return env


def describe(domain_id: str) -> dict[str, Any]:
    """The domain's parameters (nominal read from the engine, field) and splits, as JSON-ready data.

    A domain whose engine is not installed here is described from its declaration: nominals are
    None and ``unavailable`` says why (otherwise it is None).
    """
    domain = get(domain_id)
    why = unavailable(domain_id)
    physics: dict[str, Any] = {}
    if why is None:
        env = make(domain_id, seed=0)
        try:
            _, info = env.reset(seed=0)
        finally:
            env.close()
        physics = info["physics"]
    return {
        "engine": domain.engine,
        "wraps": domain.raw_id,
        "revision": domain.revision,
        "unavailable": why,
        "params": {
            p.name: {"nominal": physics.get(p.name), "field": p.field, "scales": p.scales, "kind": p.kind}
            for p in domain.parameters
        },
        "splits": {name: s.to_json() for name, s in domain.splits.items()},
    }


def _make_for_gymnasium(domain_id: str, **kwargs: Any) -> gym.Env:
    return make(domain_id, **kwargs)
