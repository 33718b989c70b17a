"""What a board's page costs to compute, and the two things that made it cheaper, each against what it replaced.

1. A breaking point's bootstrap: 2,000 resampled curves per side, each walked outward from nominal to where it
   crosses its line. One Python walk per curve (``crossing``, as before) against every curve at once
   (``crossings``); the values are checked equal, walk for walk.
2. A shipped suite resolved for its protocol: every call building the suite's jobs (as before) against the
   memoised copy ``official_resolved`` now returns.

Then one whole page (``verification.printed``: every table, interval, sweep and claim) of the committed cross-sim
board's PyBullet entries (both protocols). Medians of the repeats, all measured in this process.

    python benchmarks/board_speed.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from bench.boards import checks, schema, verification
from bench.plan.suite import load_suite, resolve
from bench.results import breaking

ROOT = Path(__file__).resolve().parents[1] / "leaderboards"


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    factors = [0.5, 0.625, 0.75, 0.875, 1.0, 1.25, 1.5, 1.75, 2.0]
    curves = 9000 - np.cumsum(rng.uniform(0, 2500, (2000, len(factors))), axis=1) * 0.3  # 2,000 resamples
    lines = rng.uniform(3000, 6000, 2000)

    def walks():
        return [
            breaking.crossing(factors, c, float(b), side) for c, b in zip(curves, lines, strict=True) for side in SIDES
        ]

    def batched():
        return [breaking.crossings(factors, curves, lines, side) for side in SIDES]

    one = np.array(walks()).reshape(2000, 2).T
    assert np.array_equal(one, np.array(batched())), "the batched walk differs from the walks"

    def resolve_each():
        return resolve(load_suite("cross-sim")).resolved

    def memoised():
        return schema.official_resolved("cross-sim")

    read, unreadable = checks.read_board(ROOT, "cross-sim")
    held, _ = verification.checked_entries("cross-sim", schema.official_resolved("cross-sim"), read, unreadable)
    pybullet = {n: e for n, e in held.items() if "-pybullet-" in n}

    rows = [
        ("breaking point, 2 sides x 2,000 curves", timed(walks, args.repeats), timed(batched, args.repeats)),
        ("cross-sim suite resolved", timed(resolve_each, args.repeats), timed(memoised, args.repeats)),
    ]
    page = timed(lambda: verification.printed("cross-sim", pybullet, 0.94), max(1, args.repeats // 2))
    print(f"{'what':<42} {'before (s)':>11} {'now (s)':>9} {'ratio':>7}")
    for what, before, now in rows:
        print(f"{what:<42} {before:>11.4f} {now:>9.4f} {before / now:>6.1f}x")
    print(f"\nthe page of cross-sim's {len(pybullet)} PyBullet entries, as now: {page:.1f} s (median)")


SIDES = ("below", "above")

if __name__ == "__main__":
    main()
