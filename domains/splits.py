"""Splits: per parameter, a union of closed intervals of factors of the engine's nominal.

``train`` is the single point 1.0; the paper's ``random`` and ``extreme`` splits are
bands around it (docs/paper.md section 4). A draw picks, for every parameter independently,
one interval with probability proportional to its width, then a factor uniformly inside.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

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


def union_text(union: Sequence[Sequence[float]]) -> str:
    """A union of intervals for people: ``[0.5, 1.5]``, ``0.8`` (a point), ``[0.9, 0.95] U [1.05, 1.1]``."""
    return " U ".join(f"{lo:g}" if lo == hi else f"[{lo:g}, {hi:g}]" for lo, hi in union)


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
    [.42, .58] / [.38, .42] U [.58, .62] over its nominal 0.5 (docs/paper.md 4)."""
    return band_splits(
        ("friction", "torso_mass", "force", "gravity"),
        random={"force": (0.84, 1.16)},
        extreme={"force": ((0.76, 0.84), (1.16, 1.24))},
    )


def parse_ranges(name: str, spec: Any, parameters: Sequence[str] | None = None) -> Split:
    """A split a suite defines (``[split_ranges.NAME]``): ``{parameter: range}``, each range one factor
    (``0.8``: that point), ``[lo, hi]`` (uniform), or ``[[lo, hi], [lo, hi], ...]`` (a union of intervals,
    like the extreme split's two-sided band; an interval is chosen with probability proportional to its
    width). Parameters not named stay nominal. ``parameters`` (the domain's) makes an unknown name an error.
    ``ValueError`` names the split, the parameter and what is wrong."""
    from domains.parameters import FACTOR_RANGE

    where = f"split_ranges.{name}"
    if not isinstance(spec, Mapping) or not spec:
        raise ValueError(f"{where}: give at least one parameter's range, e.g. friction = [0.5, 1.5]")
    lo_ok, hi_ok = FACTOR_RANGE
    intervals: dict[str, tuple[Interval, ...]] = {}
    for param, value in spec.items():
        if parameters is not None and param not in parameters:
            raise ValueError(f"{where}.{param}: unknown parameter; this domain's are {', '.join(parameters)}")
        union = _intervals(value)
        if union is None:
            raise ValueError(
                f"{where}.{param}: must be a factor (0.8), a range [lo, hi] or a union of ranges "
                f"[[lo, hi], [lo, hi]]; got {value!r}"
            )
        for lo, hi in union:
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"{where}.{param}: [{lo}, {hi}] is not finite")
            if lo > hi:
                raise ValueError(f"{where}.{param}: [{lo}, {hi}] is inverted (lo > hi); write [{hi}, {lo}]")
            if not (lo_ok <= lo and hi <= hi_ok):
                raise ValueError(
                    f"{where}.{param}: [{lo}, {hi}] leaves the factors an engine takes, [{lo_ok}, {hi_ok}] "
                    "(multiples of the engine's nominal, 1.0 = as shipped)"
                )
        intervals[param] = union
    return Split(name, intervals)


def _intervals(value: Any) -> tuple[Interval, ...] | None:
    """``value`` as a union of ``(lo, hi)``, or ``None`` when it has none of the accepted shapes."""

    def number(x: Any) -> bool:
        return isinstance(x, int | float) and not isinstance(x, bool)

    if number(value):
        return ((float(value), float(value)),)
    if isinstance(value, list | tuple) and len(value) == 2 and all(number(x) for x in value):
        return ((float(value[0]), float(value[1])),)
    if (
        isinstance(value, list | tuple)
        and value
        and all(isinstance(v, list | tuple) and len(v) == 2 and all(number(x) for x in v) for v in value)
    ):
        return tuple((float(lo), float(hi)) for lo, hi in value)
    return None


def stream_seed(*parts: int | str) -> np.random.SeedSequence:
    """A seed sequence from ints and strings that is the same in every process (no ``hash()``)."""
    return np.random.SeedSequence([p if isinstance(p, int) else zlib.crc32(p.encode()) for p in parts])
