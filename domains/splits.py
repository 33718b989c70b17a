"""Splits: per parameter, a union of closed intervals of factors of the engine's nominal.

``train`` is the single point 1.0; the paper's ``random`` and ``extreme`` splits are
bands around it (PAPER.md section 4). A draw picks, for every parameter independently,
one interval with probability proportional to its width, then a factor uniformly inside.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

Interval = tuple[float, float]

SPLIT_NAMES = ("train", "random", "extreme")


@dataclass(frozen=True)
class Split:
    """A named region of parameter space: ``{parameter: ((lo, hi), ...)}`` in factors."""

    name: str
    intervals: Mapping[str, tuple[Interval, ...]]

    def __post_init__(self) -> None:
        for param, union in self.intervals.items():
            if not union:
                raise ValueError(f"split {self.name!r}: parameter {param!r} has no interval")
            for lo, hi in union:
                if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
                    raise ValueError(
                        f"split {self.name!r}: interval [{lo}, {hi}] of {param!r} must satisfy 0 < lo <= hi"
                    )

    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """One factor per parameter; an interval is chosen with probability proportional to its width."""
        draw: dict[str, float] = {}
        for param, union in self.intervals.items():
            lo, hi = union[0] if len(union) == 1 else union[_pick(union, rng)]
            draw[param] = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        return draw

    def contains(self, factors: Mapping[str, float]) -> bool:
        """Whether every factor this split constrains lies in one of its intervals."""
        return all(any(lo <= factors[param] <= hi for lo, hi in union) for param, union in self.intervals.items())

    def to_json(self) -> dict[str, list[list[float]]]:
        return {param: [[lo, hi] for lo, hi in union] for param, union in self.intervals.items()}


def _pick(union: tuple[Interval, ...], rng: np.random.Generator) -> int:
    """Index of an interval, with probability proportional to its width (equal odds among points)."""
    widths = [hi - lo for lo, hi in union]
    total = sum(widths)
    if total == 0:
        return int(rng.integers(len(union)))
    r = rng.random() * total
    for k, w in enumerate(widths):
        r -= w
        if r < 0:
            return k
    return len(union) - 1


def band_splits(
    names: Sequence[str],
    random: Mapping[str, Interval] | None = None,
    extreme: Mapping[str, tuple[Interval, ...]] | None = None,
) -> dict[str, Split]:
    """The paper's three splits over ``names``: train at 1.0, random 95-105%, extreme 90-95% U 105-110%.

    ``random`` and ``extreme`` override the band for single parameters (Ant's force).
    """
    random = dict(random or {})
    extreme = dict(extreme or {})
    return {
        "train": Split("train", {n: ((1.0, 1.0),) for n in names}),
        "random": Split("random", {n: (random.get(n, (0.95, 1.05)),) for n in names}),
        "extreme": Split("extreme", {n: extreme.get(n, ((0.90, 0.95), (1.05, 1.10))) for n in names}),
    }


def ant_splits() -> dict[str, Split]:
    """The paper's Ant table as factors, for every engine's Ant: friction, torso mass and gravity in the
    standard bands; force [0.84, 1.16] / [0.76, 0.84] U [1.16, 1.24], the table's power ranges
    [.42, .58] / [.38, .42] U [.58, .62] over its nominal 0.5 (PAPER.md 4)."""
    return band_splits(
        ("friction", "torso_mass", "force", "gravity"),
        random={"force": (0.84, 1.16)},
        extreme={"force": ((0.76, 0.84), (1.16, 1.24))},
    )


def stream_seed(*parts: int | str) -> np.random.SeedSequence:
    """A seed sequence from ints and strings that is the same in every process (no ``hash()``)."""
    return np.random.SeedSequence([p if isinstance(p, int) else zlib.crc32(p.encode()) for p in parts])
