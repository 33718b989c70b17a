"""The domain registry: ``register`` once per task; then ``get`` a declaration, its ``splits``, its ``eval_manifest``.

The environments themselves are built in :mod:`domains.env` (``make``), which imports this module; this module
imports no environment."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from domains.domain import Domain, Draw
from domains.splits import Split, stream_seed

_DOMAINS: dict[str, Domain] = {}
_LOADERS: dict[str, Callable[[], Domain]] = {}
_REQUIRES: dict[str, Requirement] = {}


@dataclass(frozen=True)
class Requirement:
    """A module a domain's engine needs that may be missing on some installs, and what to tell the user then."""

    module: str
    missing: Callable[[], str]  # why it is missing here and what to do, e.g. which Python versions have it


class DomainUnavailable(ValueError):
    """The domain is registered but its engine cannot run in this installation (the message says why)."""


def register(
    domain_id: str, requires: Requirement | None = None
) -> Callable[[Callable[[], Domain]], Callable[[], Domain]]:
    """Register a domain factory under ``domain_id`` (and a gymnasium id, see :func:`gym_id`).

    The factory runs on first use. ``requires`` names an engine module that may be absent (the
    declaration, its parameters' names and its splits stay readable; building it is refused).
    """

    def decorate(factory: Callable[[], Domain]) -> Callable[[], Domain]:
        if domain_id in _LOADERS:
            raise ValueError(f"domain {domain_id!r} is registered twice")
        _LOADERS[domain_id] = factory
        if requires is not None:
            _REQUIRES[domain_id] = requires
        gym.register(
            id=gym_id(domain_id),
            entry_point="domains.env:_make_for_gymnasium",
            kwargs={"domain_id": domain_id},
            disable_env_checker=True,
        )
        return factory

    return decorate


def gym_id(domain_id: str) -> str:
    """The gymnasium id: ``pybullet/double_pendulum`` -> ``capbench/pybullet-double-pendulum-v0``."""
    return "capbench/" + domain_id.replace("/", "-").replace("_", "-") + "-v0"


def list_domains() -> list[str]:
    """Every registered domain id, whether or not its engine is installed here (see :func:`unavailable`)."""
    return list(_LOADERS)


def unavailable(domain_id: str) -> str | None:
    """Why ``domain_id``'s engine cannot run in this installation (naming what to do), or None if it can."""
    get(domain_id)
    requirement = _REQUIRES.get(domain_id)
    if requirement is None or importlib.util.find_spec(requirement.module) is not None:
        return None
    needs = f"domain {domain_id!r} needs the module {requirement.module!r}"
    return f"{needs}, which is not installed: {requirement.missing()}"


def available_domains() -> list[str]:
    """The registered domains whose engine is installed here."""
    return [d for d in _LOADERS if unavailable(d) is None]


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


def split_of(domain_id: str, name: str, ranges: Mapping[str, Any] | None = None) -> Split:
    """The split ``name`` of a domain: one a suite defines (``ranges``: ``{name: {parameter: [[lo, hi], ...]}}``,
    as a resolved suite carries them) or the domain's own."""
    if ranges and name in ranges:
        return Split(name, {p: tuple((float(lo), float(hi)) for lo, hi in u) for p, u in ranges[name].items()})
    return get(domain_id).split(name)


def eval_manifest(domain_id: str, split: str | Split, n: int, seed: int = 0) -> list[Draw]:
    """The frozen list of ``n`` parameter draws evaluated on ``split`` (a name, or a :class:`Split` a suite
    defines): the same for every agent.

    It depends only on the domain id, split (its name and ranges), ``n`` and ``seed`` (no ``hash()``), so it
    is identical across processes and machines.
    """
    domain = get(domain_id)
    chosen = domain.split(split) if isinstance(split, str) else split
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"eval_manifest needs a positive number of draws; got {n!r}")
    rng = np.random.default_rng(stream_seed(seed, domain_id, chosen.name, "capbench/manifest"))
    return [domain.draw(chosen, rng) for _ in range(n)]
