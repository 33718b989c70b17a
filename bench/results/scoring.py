"""Scores: what the paper reports, and the interval estimates it lacks.

A seed's score on a split is the mean return of its evaluation episodes there. Per
(domain, agent, split), across seeds:

- ``mean``, ``std``: the paper's report; ``std`` is the sample standard deviation (ddof 1; 0 with one seed);
- ``iqm``: the interquartile mean (the mean of the middle 50%, ``scipy.stats.trim_mean(x, 0.25)``);
- ``ci_low``, ``ci_high``: a 95% percentile bootstrap interval of the IQM, resampling *seeds* (runs)
  with replacement, as rliable's stratified bootstrap does within one task (here every
  (domain, agent, split) cell is its own stratum, so the stratified and plain bootstraps agree);
- ``gap``: the generalisation gap, train mean minus this split's mean (0 on train);
- ``n_seeds``;
- ``worst``, ``cvar10`` (robustness, from the episodes): per seed, the lowest return over the split's draws
  and the CVaR of its lowest 10% (the mean of its ``ceil(0.1 n)`` lowest returns, at least one); across
  seeds their mean, each with a 95% percentile bootstrap interval of that mean over seeds
  (``worst_ci_low`` ... ``cvar10_ci_high``). Tail scores of a mean would hide the failures they exist to
  show, so they are taken per seed first.

``probability_of_improvement(x, y)`` is ``P(X > Y) + P(X = Y) / 2`` over all seed pairs
(rliable's, the Mann-Whitney statistic over n*m). ``paired_probability_of_improvement`` uses the
pairing the design provides instead: seed s of every agent met the same N-chain sequence and the
same frozen draws, so it compares seed s with seed s only.

One convention for spread everywhere (tables, error bars, curve bands): the sample standard
deviation across seeds, ddof 1, and 0 where only one seed has a value (:func:`seed_std`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy import stats

from domains.splits import SPLIT_NAMES

BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95
TAIL = 0.10  # CVaR's fraction: the lowest 10% of a seed's episode returns
#: the robustness statistics of a cell, computed from its episodes (:func:`tail_scores`)
TAIL_STATS = ("worst", "worst_ci_low", "worst_ci_high", "cvar10", "cvar10_ci_low", "cvar10_ci_high")


def iqm(x: Sequence[float]) -> float:
    return float(stats.trim_mean(np.asarray(x, dtype=float), 0.25))


def bootstrap_ci(
    x: Sequence[float], statistic: Any = iqm, reps: int = BOOTSTRAP_REPS, confidence: float = CONFIDENCE, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over resamples of ``x`` (seeds) with replacement."""
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    samples = x[rng.integers(0, x.size, size=(reps, x.size))]
    if statistic is iqm:  # the same trimmed mean, all resamples at once
        cut = int(0.25 * x.size)
        values = np.sort(samples, axis=1)[:, cut : x.size - cut].mean(axis=1)
    elif statistic is np.mean:
        values = samples.mean(axis=1)
    else:
        values = np.array([statistic(s) for s in samples])
    alpha = (1.0 - confidence) / 2.0
    return float(np.quantile(values, alpha)), float(np.quantile(values, 1.0 - alpha))


#: how many further bootstraps (generator seeds 1, 2, ...) estimate an interval's Monte-Carlo error
MC_REPEATS = 20


def interval_mc_error(
    x: Sequence[float], statistic: Any = iqm, reps: int = BOOTSTRAP_REPS, repeats: int = MC_REPEATS
) -> float:
    """The Monte-Carlo standard error of :func:`bootstrap_ci`'s endpoints over ``x``: the larger of the low and
    high endpoints' standard deviations (ddof 1) across ``repeats`` bootstraps with generator seeds 1 to
    ``repeats`` (the reported interval is seed 0's). 0 for one value or values all equal."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return 0.0
    ends = np.array([bootstrap_ci(x, statistic, reps, seed=k) for k in range(1, repeats + 1)])
    return float(ends.std(axis=0, ddof=1).max())


def error_decimals(error: float, finest: int = 2) -> int:
    """The decimals (negative: tens, hundreds, ...) at which a number with Monte-Carlo standard error ``error``
    is printed: its last digit is the one of the error's leading digit, so no digit shown is noise alone; at
    most ``finest`` decimals (an exact interval, error 0, gets ``finest``)."""
    if not error > 0 or not math.isfinite(error):
        return finest
    return min(finest, -math.floor(math.log10(error)))


def rounded(value: float, decimals: int) -> str:
    """``value`` at ``decimals`` (:func:`error_decimals`): ``5781.7`` at -2 is ``5800``."""
    return f"{round(value, decimals):.{max(decimals, 0)}f}"


def two_way_resamples(
    n_seeds: int, draws: Sequence[int], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The indices of a two-way bootstrap over seeds and shared draws: ``[reps, n_seeds]`` seed indices and,
    for each group of ``draws[k]`` draws, ``[reps, draws[k]]`` draw indices.

    One resampler serves every statistic whose seeds were all evaluated on the same frozen draws (claim 2's
    splits, "which parameter hurts", a sweep's starts): each resample draws seed indices once and each
    group's draw indices once, the same for every seed, agent and point, so what they share stays paired
    and a hard draw weighs on every seed at once (docs/harness.md, "What each interval resamples"). Seeds
    are drawn first, then the groups in the given order, from one generator; with one seed every seed index
    is 0 and no random number is spent on it."""
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, n_seeds, size=(reps, n_seeds))
    return seeds, [rng.integers(0, m, size=(reps, m)) for m in draws]


def percentile_interval(values: np.ndarray, confidence: float = CONFIDENCE, axis: int = 0) -> tuple[Any, Any]:
    """The percentile bootstrap interval ``(low, high)`` of resampled ``values`` along ``axis``, leaving out
    resamples where the statistic is undefined (NaN)."""
    alpha = (1.0 - confidence) / 2.0
    return np.nanquantile(values, alpha, axis=axis), np.nanquantile(values, 1.0 - alpha, axis=axis)


def cvar(returns: Sequence[float], fraction: float = TAIL) -> float:
    """The mean of the ``ceil(fraction * n)`` lowest of ``n`` returns (at least one: with 10 draws and 10%,
    the worst); the lower tail's conditional value at risk, in the order-statistic form."""
    x = np.sort(np.asarray(returns, dtype=float))
    if x.size == 0:
        raise ValueError("CVaR of no returns")
    k = max(1, math.ceil(fraction * x.size - 1e-9))  # 10% of 50 is 5, not 6 after rounding
    return float(x[:k].mean())


def tail_scores(returns_by_seed: dict[int, Sequence[float]]) -> dict[str, float]:
    """:data:`TAIL_STATS` of one cell from ``{seed: [episode returns]}``: per seed the worst return and the
    CVaR of the lowest 10%, then their mean across seeds with a bootstrap interval of the mean."""
    seeds = sorted(returns_by_seed)
    out: dict[str, float] = {}
    for name, per_seed in (
        ("worst", [float(np.min(returns_by_seed[s])) for s in seeds]),
        ("cvar10", [cvar(returns_by_seed[s]) for s in seeds]),
    ):
        low, high = bootstrap_ci(per_seed, statistic=np.mean)
        out[name], out[f"{name}_ci_low"], out[f"{name}_ci_high"] = float(np.mean(per_seed)), low, high
    return out


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


def aggregate_probability_of_improvement(
    tasks: Sequence[tuple[Sequence[float], Sequence[float]]], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """rliable's probability of improvement across tasks, ``(estimate, low, high)``: per task
    :func:`probability_of_improvement` of X's runs over Y's (all pairs), averaged over the tasks with equal
    weight, with a 95% percentile interval from rliable's stratified bootstrap (each agent's runs resampled with
    replacement within each task, independently; ``reps`` resamples)."""
    rng = np.random.default_rng(seed)
    estimate = float(np.mean([probability_of_improvement(x, y) for x, y in tasks]))
    per_task = []
    for x, y in tasks:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        xs = x[rng.integers(0, x.size, size=(reps, x.size))][:, :, None]
        ys = y[rng.integers(0, y.size, size=(reps, y.size))][:, None, :]
        per_task.append(((xs > ys) + 0.5 * (xs == ys)).mean(axis=(1, 2)))
    low, high = percentile_interval(np.mean(per_task, axis=0))
    return estimate, float(low), float(high)


def performance_profile(
    tasks: Sequence[Sequence[float]], taus: Sequence[float], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rliable's performance profile across tasks, ``(profile, low, high)`` at each threshold of ``taus``: per task
    the fraction of its runs (normalised scores) above the threshold, averaged over the tasks with equal weight,
    with a 95% percentile band from rliable's stratified bootstrap (each task's runs resampled with replacement
    within it; ``reps`` resamples)."""
    rng = np.random.default_rng(seed)
    thresholds = np.asarray(taus, dtype=float)
    runs = [np.asarray(scores, dtype=float) for scores in tasks]
    profile = np.mean([(scores[:, None] > thresholds).mean(axis=0) for scores in runs], axis=0)
    resampled = np.mean(
        [
            (scores[rng.integers(0, scores.size, size=(reps, scores.size))][:, :, None] > thresholds).mean(axis=1)
            for scores in runs
        ],
        axis=0,
    )  # [reps, taus]
    low, high = percentile_interval(resampled)
    return profile, np.asarray(low), np.asarray(high)


def paired_probability_of_improvement(x: dict[int, float], y: dict[int, float]) -> float:
    """``P(X_s > Y_s) + P(X_s = Y_s) / 2`` over the seeds ``s`` both agents have."""
    common = sorted(set(x) & set(y))
    if not common:
        return float("nan")
    a, b = np.array([x[s] for s in common]), np.array([y[s] for s in common])
    return float(((a > b) + 0.5 * (a == b)).mean())


def seed_std(values: np.ndarray) -> np.ndarray:
    """Per column of ``[seeds, points]`` (NaN where a seed has no value): the ddof-1 std, 0 with one seed."""
    values = np.asarray(values, dtype=float)
    present = (~np.isnan(values)).sum(axis=0)
    centred = np.where(np.isnan(values), 0.0, values - np.nanmean(values, axis=0, keepdims=True))
    with np.errstate(invalid="ignore", divide="ignore"):
        std = np.sqrt((centred**2).sum(axis=0) / (present - 1))
    return np.where(present > 1, std, 0.0)


def _order(item: tuple) -> tuple:
    (domain, agent, split, seed), _ = item
    rank = SPLIT_NAMES.index(split) if split in SPLIT_NAMES else len(SPLIT_NAMES)
    return domain, agent, rank, split, seed


def seed_returns(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[int, list[float]]]]]:
    """``{domain: {agent: {split: {seed: [episode returns, by draw]}}}}`` from stored evaluation episodes."""
    out: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(lambda: defaultdict(list))))
    for e in sorted(episodes, key=lambda e: (e["domain"], e["agent"], e["split"], e["seed"], e.get("idx", 0))):
        out[e["domain"]][e["agent"]][e["split"]][e["seed"]].append(e["return"])
    return {d: {a: {s: dict(v) for s, v in sp.items()} for a, sp in ag.items()} for d, ag in out.items()}


def seed_scores(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[int, float]]]]:
    """``{domain: {agent: {split: {seed: mean return}}}}`` from stored evaluation episodes."""
    returns: dict[tuple, list[float]] = defaultdict(list)
    for e in episodes:
        returns[(e["domain"], e["agent"], e["split"], e["seed"])].append(e["return"])
    out: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(dict)))
    for (domain, agent, split, seed), values in sorted(returns.items(), key=_order):
        out[domain][agent][split][seed] = float(np.mean(values))
    return {d: {a: dict(s) for a, s in v.items()} for d, v in out.items()}


def acts_deterministically(episodes_by_mode: dict[str, list[dict[str, Any]]]) -> dict[str, list[str]]:
    """``{domain: [agent]}``: the agents whose stochastic episodes are their deterministic ones, episode for
    episode (every seed, split and draw: the same return and length), as a deterministic policy's are (TD3's
    ``predict`` ignores ``deterministic``). Their stochastic scores say nothing new, and the report says so."""

    def by_agent(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[tuple, tuple]]:
        out: dict[tuple[str, str], dict[tuple, tuple]] = defaultdict(dict)
        for r in rows:
            out[r["domain"], r["agent"]][r["seed"], r["split"], r["idx"]] = (r["return"], r["length"])
        return out

    deterministic = by_agent(episodes_by_mode.get("deterministic", []))
    stochastic = by_agent(episodes_by_mode.get("stochastic", []))
    found: dict[str, list[str]] = defaultdict(list)
    for (domain, agent), rows in sorted(stochastic.items()):
        if rows and deterministic.get((domain, agent)) == rows:
            found[domain].append(agent)
    return dict(found)


def summarise(per_seed: dict[int, float], train_mean: float | None) -> dict[str, float]:
    x = np.array([per_seed[s] for s in sorted(per_seed)], dtype=float)
    low, high = bootstrap_ci(x)
    mean = float(x.mean())
    return {
        "mean": mean,
        "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
        "iqm": iqm(x),
        "ci_low": low,
        "ci_high": high,
        "gap": (train_mean - mean) if train_mean is not None else float("nan"),
        "n_seeds": int(x.size),
    }


def scores(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """``{domain: {agent: {split: {"mean", "std", "iqm", "ci_low", "ci_high", "gap", "n_seeds", "worst",
    "cvar10", and their intervals}}}}``."""
    episodes = list(episodes)
    returns = seed_returns(episodes)
    out: dict = {}
    for domain, agents in seed_scores(episodes).items():
        out[domain] = {}
        for agent, splits in agents.items():
            train = splits.get("train")
            train_mean = float(np.mean(list(train.values()))) if train else None
            out[domain][agent] = {
                split: {**summarise(per_seed, train_mean), **tail_scores(returns[domain][agent][split])}
                for split, per_seed in splits.items()
            }
    return out


def improvements(
    episodes: Iterable[dict[str, Any]], reference: str = "clac", paired: bool = False
) -> dict[str, dict[str, dict[str, float]]]:
    """``{domain: {split: {other_agent: P(reference > other)}}}`` over seed scores: over all seed pairs, or
    (``paired``) seed s against seed s."""
    out: dict = {}
    for domain, agents in seed_scores(episodes).items():
        if reference not in agents:
            continue
        out[domain] = {}
        for split, mine in agents[reference].items():
            out[domain][split] = {
                other: paired_probability_of_improvement(mine, theirs[split])
                if paired
                else probability_of_improvement(list(mine.values()), list(theirs[split].values()))
                for other, theirs in agents.items()
                if other != reference and split in theirs
            }
    return out
