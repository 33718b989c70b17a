"""The domain registry: ``register`` once per task, then ``make``, ``splits``, ``eval_manifest``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from domains.domain import Domain, Draw
from domains.env import ParametrisedEnv
from domains.parameters import validate_params
from domains.splits import Split, stream_seed

_DOMAINS: dict[str, Domain] = {}
_LOADERS: dict[str, Callable[[], Domain]] = {}


def register(domain_id: str) -> Callable[[Callable[[], Domain]], Callable[[], Domain]]:
    """Register a domain factory under ``domain_id`` (and a gymnasium id, see :func:`gym_id`).

    The factory runs on first use.
    """

    def decorate(factory: Callable[[], Domain]) -> Callable[[], Domain]:
        if domain_id in _LOADERS:
            raise ValueError(f"domain {domain_id!r} is registered twice")
        _LOADERS[domain_id] = factory
        gym.register(
            id=gym_id(domain_id),
            entry_point="domains.registry:_make_for_gymnasium",
            kwargs={"domain_id": domain_id},
            disable_env_checker=True,
        )
        return factory

    return decorate


def gym_id(domain_id: str) -> str:
    """The gymnasium id: ``pybullet/double_pendulum`` -> ``capbench/pybullet-double-pendulum-v0``."""
    return "capbench/" + domain_id.replace("/", "-").replace("_", "-") + "-v0"


def list_domains() -> list[str]:
    """Every registered domain id."""
    return list(_LOADERS)


def get(domain_id: str) -> Domain:
    """The declaration of ``domain_id``; ``ValueError`` listing the known ids if there is none."""
    if domain_id not in _LOADERS:
        raise ValueError(f"unknown domain {domain_id!r}; known: {', '.join(_LOADERS)}")
    if domain_id not in _DOMAINS:
        _DOMAINS[domain_id] = _LOADERS[domain_id]()
    return _DOMAINS[domain_id]


def splits(domain_id: str) -> dict[str, Split]:
    """``{"train": Split, "random": Split, "extreme": Split}`` of a domain."""
    return dict(get(domain_id).splits)


def make(
    domain_id: str,
    split: str | None = None,
    params: Mapping[str, Any] | None = None,
    seed: int | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """Build a domain's environment.

    With ``split``, every reset draws new factors from it with the env's seeded
    generator; with ``params``, those factors are fixed (unnamed ones nominal, and they
    win over a split's draw). ``seed`` seeds the first reset and the spaces.
    """
    domain = get(domain_id)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None; got {seed!r}")
    seed = None if seed is None else int(seed)
    chosen = domain.split(split) if split is not None else None
    validate_params(domain.id, domain.parameters, params)  # names and factors, before an engine starts
    raw = domain.build(seed=seed, **env_kwargs)
    try:
        env = ParametrisedEnv(raw, domain, split=chosen, params=params, seed=seed)
    except ValueError:
        raw.close()
        raise
    if seed is not None:
        env.action_space.seed(seed)
        env.observation_space.seed(seed)
    return env


def eval_manifest(domain_id: str, split: str, n: int, seed: int = 0) -> list[Draw]:
    """The frozen list of ``n`` parameter draws evaluated on ``split``: the same for every agent.

    It depends only on the domain id, split name, ``n`` and ``seed`` (no ``hash()``), so it is
    identical across processes and machines.
    """
    domain = get(domain_id)
    chosen = domain.split(split)
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"eval_manifest needs a positive number of draws; got {n!r}")
    rng = np.random.default_rng(stream_seed(seed, domain_id, split, "capbench/manifest"))
    return [domain.draw(chosen, rng) for _ in range(n)]


def describe(domain_id: str) -> dict[str, Any]:
    """The domain's parameters (nominal read from the engine, field) and splits, as JSON-ready data."""
    domain = get(domain_id)
    env = make(domain_id, seed=0)
    try:
        _, info = env.reset(seed=0)
    finally:
        env.close()
    return {
        "engine": domain.engine,
        "wraps": domain.raw_id,
        "params": {
            p.name: {"nominal": info["physics"][p.name], "field": p.field, "scales": p.scales, "kind": p.kind}
            for p in domain.parameters
        },
        "splits": {name: s.to_json() for name, s in domain.splits.items()},
    }


def _make_for_gymnasium(domain_id: str, **kwargs: Any) -> gym.Env:
    return make(domain_id, **kwargs)
