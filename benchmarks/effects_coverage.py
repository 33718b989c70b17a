"""Which-parameter-hurts intervals: how often each kind of 95% interval covers a true effect of zero.

Simulates the situation the report's regression faces (``bench.effects``): every seed is evaluated on
the same frozen draws, 50 from the paper's random split and 50 from its extreme split over four
parameters, and returns are bimodal (an episode balances, about 9,000, or drops the pendulum, about
1,000). Under the null nothing depends on the factors: a draw is hard for every seed with probability
``--hard`` (its start state), each episode also fails on its own with probability ``--fail``, plus
Gaussian noise. For each trial it computes the first parameter's effect per +10% and two intervals:

- over seeds only (the mean of the per-seed effects, seeds resampled; the first version's interval);
- over seeds and draws together (:func:`bench.effects.two_way_ci`, the report's).

It prints, for each, the share of trials whose interval covers 0 (95% would be right) and the median
width, side by side, with the ratio of widths.

    python benchmarks/effects_coverage.py [--trials 200] [--seeds 20] [--reps 500]

Measured 2026-12-16 on the development machine (200 trials, 20 seeds, 500 resamples): seeds only
covered 0 in 31% of trials, seeds and draws in 95%, and the seed-only interval was 0.18 times as wide
(docs/harness.md, "Which parameter hurts").
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from bench import effects
from domains.splits import band_splits

PARAMETERS = ("pole1_mass", "pole2_mass", "force", "gravity")


def manifest(rng: np.random.Generator, per_split: int) -> np.ndarray:
    """``[draws, parameters]`` factors: ``per_split`` random-split draws, then as many extreme ones."""
    splits = band_splits(PARAMETERS)
    draws = [splits[name].sample(rng) for name in ("random", "extreme") for _ in range(per_split)]
    return np.array([[d[p] for p in PARAMETERS] for d in draws])


def null_returns(rng: np.random.Generator, draws: int, seeds: int, hard: float, fail: float) -> np.ndarray:
    """``[draws, seeds]`` returns that depend on the draw and the episode, never on the factors."""
    hard_draw = rng.random(draws) < hard
    failed = hard_draw[:, None] | (rng.random((draws, seeds)) < fail)
    return np.where(failed, 1000.0, 9000.0) + rng.normal(0.0, 300.0, (draws, seeds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--per-split", type=int, default=50, help="draws per split (the paper's 50)")
    parser.add_argument("--reps", type=int, default=500, help="bootstrap resamples per interval")
    parser.add_argument("--hard", type=float, default=0.15, help="chance that a draw fails every seed")
    parser.add_argument("--fail", type=float, default=0.10, help="chance that an episode fails on its own")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    covered = {"seeds only": 0, "seeds and draws": 0}
    widths: dict[str, list[float]] = {"seeds only": [], "seeds and draws": []}
    for trial in range(args.trials):
        factors = manifest(rng, args.per_split)
        returns = null_returns(rng, len(factors), args.seeds, args.hard, args.fail)
        per_seed = effects.shift_effects(effects.fit(returns, factors))[0, 0]  # [seeds]
        means = per_seed[rng.integers(0, args.seeds, (args.reps, args.seeds))].mean(axis=1)
        intervals = {
            "seeds only": tuple(np.quantile(means, [0.025, 0.975])),
            "seeds and draws": tuple(x[0, 0] for x in effects.two_way_ci(returns, factors, reps=args.reps, seed=trial)),
        }
        for name, (low, high) in intervals.items():
            covered[name] += bool(low < 0.0 < high)
            widths[name].append(high - low)

    base = statistics.median(widths["seeds and draws"])
    print(f"{args.trials} null trials, {args.seeds} seeds on {2 * args.per_split} shared draws, {args.reps} resamples")
    print(f"{'interval':<18}{'covers 0':>10}{'median width':>14}{'width ratio':>13}")
    for name in covered:
        width = statistics.median(widths[name])
        print(f"{name:<18}{covered[name] / args.trials:>10.0%}{width:>14.0f}{width / base:>13.2f}")


if __name__ == "__main__":
    main()
