"""A domain declaration: the task it builds, its parameter table and its splits."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from domains.parameters import Parameter
from domains.splits import Split

Draw = dict[str, Any]


@dataclass(frozen=True)
class Domain:
    """Everything capbench knows about one task.

    ``build(seed=..., **env_kwargs)`` returns the environment as it ships (with its time limit);
    ``seed`` is make()'s, for a task whose construction is random (the N-chain's hidden values).
    ``apply_after_reset`` says when parameters are written: PyBullet loads the robot and
    resets gravity inside its own ``reset``, so they go after it; MuJoCo's model fields
    survive a reset and derived constants must be recomputed before it, so they go before.
    ``complete`` adds what a draw implies beyond its factors (the N-chain redraws its
    hidden values when its Beta shape moves). ``settle`` runs after every write
    (MuJoCo: recompute the model's derived constants).
    ``revision`` counts changes to what the task *is* under an unchanged id (starting state, reward,
    model): a revision above 1 enters the identity of every run and leaderboard entry that uses the
    domain, so results of an earlier revision neither resume into a run of this one nor rank beside it.
    """

    id: str
    description: str
    engine: str
    raw_id: str
    build: Callable[..., gym.Env]
    parameters: tuple[Parameter, ...]
    splits: Mapping[str, Split]
    apply_after_reset: bool
    complete: Callable[[Draw, np.random.Generator], Draw] | None = None
    settle: Callable[[Any], None] | None = None
    notes: str = ""
    revision: int = 1

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def split(self, name: str) -> Split:
        if name not in self.splits:
            raise ValueError(f"unknown split {name!r} for domain {self.id!r}; known: {', '.join(self.splits)}")
        return self.splits[name]

    def draw(self, split: str | Split, rng: np.random.Generator) -> Draw:
        """One episode's parameters from a split, with everything the draw implies."""
        sampled: Draw = (split if isinstance(split, Split) else self.split(split)).sample(rng)
        return self.complete_draw(sampled, rng)

    def complete_draw(self, draw: Draw, rng: np.random.Generator) -> Draw:
        return self.complete(dict(draw), rng) if self.complete is not None else dict(draw)
