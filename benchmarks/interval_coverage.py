"""Intervals on shared draws: how often each kind of 95% interval covers a true value of zero.

Every seed of every agent is evaluated on the same frozen draws (one manifest per split), and the
pendulum's returns are bimodal: an episode balances (about 9,000) or drops the pendulum (about 1,000),
and some draws' start states fail most seeds. This simulates that under two nulls and compares an
interval over seeds only (what both statistics used first) with one over seeds and draws together
(what they use now):

- **Which parameter hurts** (``bench.results.effects``): 50 random and 50 extreme draws of the paper's bands
  over four parameters; nothing depends on the factors. A draw fails every seed with probability
  ``--hard``, an episode fails on its own with probability ``--fail``. The quantity: the first
  parameter's effect per +10%; two-way: :func:`bench.results.effects.two_way_ci`.
- **Claim 2** (``bench.results.claims``): SAC's extreme gap minus CLAC's on 50 train and 50 extreme draws, the
  two agents alike in distribution (the true difference is 0). A draw fails both agents' seeds with
  probability ``--hard`` / 2, each agent's seeds alone on a further ``--hard`` / 2 of the draws (a
  policy's own blind spots), an episode on its own with ``--fail``, and a seed everywhere with 0.15 (a
  seed that never learned, the same seed for both agents). Two-way: :func:`bench.results.claims.two_way_interval`.

For each it prints the share of trials whose interval covers 0 (95% would be right), the median width,
and the ratio of widths, side by side.

    python benchmarks/interval_coverage.py [--trials 200] [--seeds 20] [--reps 500]

Measured 2026-12-16 on the development machine (200 trials, 20 seeds, 500 resamples): for the
parameter effect, seeds only covered 0 in 28% of trials and seeds and draws in 94% (the seed-only
interval 0.18 times as wide); for claim 2's gap difference, 43% and 95% (0.27 times as wide).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from bench.results import claims, effects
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


def claim_cells(rng: np.random.Generator, draws: int, seeds: int, hard: float, fail: float) -> dict:
    """Two alike agents' ``{(agent, split): {seed: {draw: return}}}`` on shared train and extreme draws."""
    both = {split: rng.random(draws) < hard / 2 for split in ("train", "extreme")}
    never_learned = rng.random(seeds) < 0.15
    cells = {}
    for agent in ("sac", "clac"):
        for split in ("train", "extreme"):
            own = rng.random(draws) < hard / 2
            failed = (both[split] | own)[None, :] | (rng.random((seeds, draws)) < fail) | never_learned[:, None]
            returns = np.where(failed, 1000.0, 9000.0) + rng.normal(0.0, 300.0, (seeds, draws))
            cells[(agent, split)] = {s: dict(enumerate(returns[s].tolist())) for s in range(seeds)}
    return cells


def claim_intervals(cells: dict, seeds: int, reps: int) -> dict[str, tuple[float, float]]:
    """SAC's extreme gap minus CLAC's: the interval over seeds only, and over seeds and draws."""
    gaps = {
        agent: {
            s: np.mean(list(cells[(agent, "train")][s].values())) - np.mean(list(cells[(agent, "extreme")][s].values()))
            for s in range(seeds)
        }
        for agent in ("sac", "clac")
    }
    _, low, high, _ = claims.paired_interval(gaps["sac"], gaps["clac"], claims.mean_difference)
    two_way = claims.two_way_interval(cells, claims.gap_difference("sac", "extreme"), reps=reps)
    assert two_way is not None
    return {"seeds only": (low, high), "seeds and draws": two_way}


def table(title: str, covered: dict[str, int], widths: dict[str, list[float]], trials: int) -> None:
    base = statistics.median(widths["seeds and draws"])
    print(title)
    print(f"{'interval':<18}{'covers 0':>10}{'median width':>14}{'width ratio':>13}")
    for name in covered:
        width = statistics.median(widths[name])
        print(f"{name:<18}{covered[name] / trials:>10.0%}{width:>14.0f}{width / base:>13.2f}")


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
    claim_covered = {"seeds only": 0, "seeds and draws": 0}
    claim_widths: dict[str, list[float]] = {"seeds only": [], "seeds and draws": []}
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
        cells = claim_cells(rng, args.per_split, args.seeds, args.hard, args.fail)
        for name, (low, high) in claim_intervals(cells, args.seeds, args.reps).items():
            claim_covered[name] += bool(low < 0.0 < high)
            claim_widths[name].append(high - low)

    print(f"{args.trials} null trials, {args.seeds} seeds, {args.reps} resamples")
    table(f"which parameter hurts: effect per +10%, {2 * args.per_split} shared draws", covered, widths, args.trials)
    table(
        f"claim 2: extreme gap, SAC - CLAC, {args.per_split} shared draws per split",
        claim_covered,
        claim_widths,
        args.trials,
    )


if __name__ == "__main__":
    main()
