"""A sweep's scores: at each point the mean over seeds with an interval over seeds and starts together, and the
breaking point on each side of nominal (where the mean curve first falls below a fraction of the nominal
return), with its interval from the same resamples; what is kept of nominal at each point, per agent and
between agents. :mod:`bench.results.sweep` says how the episodes are run.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bench.results import scoring
from bench.results.reference import DRAWS, floor_level, floor_text

FRACTION = 0.5  # the breaking line: this fraction of the nominal return


def threshold(nominal: float, fraction: float) -> float:
    """The return below which an agent counts as broken: ``fraction`` of its nominal return, measured down
    from it (so a negative nominal of -10 with fraction 0.5 gives -15)."""
    return nominal - (1.0 - fraction) * abs(nominal)


def crossing(factors: Sequence[float], means: Sequence[float], line: float, side: str) -> float:
    """Going outward from nominal on ``side`` (``"below"``: factors under 1, ``"above"``: over 1), the factor at
    which ``means`` first falls below ``line``, interpolated linearly between grid points; ``-inf``/``inf``
    when it never does within the grid. The walk starts at the grid point nearest 1.0 on that side, from
    the nominal return when that point is already below the line."""
    return float(crossings(factors, np.asarray(means, float)[None, :], np.array([line], float), side)[0])


def crossings(factors: Sequence[float], means: np.ndarray, lines: np.ndarray, side: str) -> np.ndarray:
    """:func:`crossing` of each row of ``means`` (``[curves, points]``) with its line (``lines``, ``[curves]``),
    computed for all rows at once (a breaking point's bootstrap walks 2,000 resampled curves per side), with
    the same arithmetic as one walk, so each value is the one :func:`crossing` gives that row."""
    f = np.asarray(factors, float)
    m = np.asarray(means, float)
    order = np.argsort(f)
    f, m = f[order], m[:, order]
    if side == "below":
        keep = f <= 1.0
        f, m = f[keep][::-1], m[:, keep][:, ::-1]
        beyond = -math.inf
    else:
        keep = f >= 1.0
        f, m = f[keep], m[:, keep]
        beyond = math.inf
    out = np.full(m.shape[0], beyond)
    if f.size == 0:
        return out
    line = np.asarray(lines, float)
    below = m < line[:, None]
    rows = np.flatnonzero(below.any(axis=1))  # the curves that cross within the grid
    first = below[rows].argmax(axis=1)  # the first point under the line on each
    at_start = first == 0  # already under at the point nearest nominal: that factor itself
    out[rows[at_start]] = f[0]
    rows, j = rows[~at_start], first[~at_start]
    x, y, prev_f, prev_m = f[j], m[rows, j], f[j - 1], m[rows, j - 1]
    out[rows] = prev_f + (prev_m - line[rows]) / (prev_m - y) * (x - prev_f)
    return out


def under_floor(nominal: float, fraction: float, floor: dict[str, float] | None) -> bool:
    """Whether the breaking line (``fraction`` of ``nominal``, :func:`threshold`) lies at or under ``floor``, the
    better of the trivial policies' returns on the domain's train split (:func:`bench.results.claims.floors`). Such a
    curve can fall all the way to what doing nothing scores without crossing its line, so a breaking point
    beyond the range says the agent never fell to that fraction, not that it is robust."""
    level = floor_level(floor or {})
    return math.isfinite(level) and threshold(nominal, fraction) <= level


#: marks a breaking point whose line lies at or under the floor (:func:`under_floor`), in every table
UNDER_FLOOR_MARK = "‡"


def under_floor_note(floor: dict[str, float]) -> str:
    """The footnote under a table with :data:`UNDER_FLOOR_MARK`."""
    return (
        f"{UNDER_FLOOR_MARK} the line ({FRACTION:g} of the nominal return) is at or under the floor, the better of "
        f"{floor_text(floor)} on the train split's first {DRAWS} draws: the curve can sink to a trivial "
        "policy's return without crossing its line, so a breaking point there, beyond the range or not, does not "
        'show robustness (docs/fidelity.md, "Agents that did not learn")'
    )


def breaking_text(curve: dict[str, Any], side: str) -> str:
    """One side's breaking point and interval as a table shows it, marked where its line is under the floor."""
    lo, hi = curve["points"][0]["factor"], curve["points"][-1]["factor"]
    b = curve["breaking"][side]
    text = (
        f"{factor_text(b['factor'], lo, hi)} [{factor_text(b['ci_low'], lo, hi)}, {factor_text(b['ci_high'], lo, hi)}]"
    )
    return text + breaking_mark(curve)


def breaking_mark(curve: dict[str, Any]) -> str:
    """A table cell's :data:`UNDER_FLOOR_MARK` suffix for a curve whose line is under the floor, else nothing."""
    return f" {UNDER_FLOOR_MARK}" if "under_floor" in curve else ""


def floor_under(curves: Iterable[dict[str, Any]]) -> dict[str, float] | None:
    """The floor of the first of one domain's 1-D ``curves`` whose line lies under it (every curve of a domain
    shares its floor), or None where none does."""
    return next((c["under_floor"] for c in curves if "under_floor" in c), None)


def breaking_point(
    factors: Sequence[float],
    per_seed: np.ndarray,
    nominal: np.ndarray | None = None,
    fraction: float = FRACTION,
    nominal_point: int | None = None,
) -> dict[str, dict[str, float]]:
    """``{"below": {"factor", "ci_low", "ci_high"}, "above": ...}``: the crossing of the mean curve with the line,
    and its percentile bootstrap interval.

    ``per_seed`` is ``[seeds, points]`` (each seed's mean return at each point) and ``nominal`` ``[seeds]``
    (each seed's nominal return): the interval resamples seeds, curve and nominal together. Or
    ``per_seed`` is ``[seeds, points, episodes]`` (episode ``i`` from the same start at every point and
    seed) and ``nominal`` ``[seeds, draws]`` (the train split's draws, shared by every seed): the interval
    resamples the seeds, the episodes and the nominal draws (each resample the same for every seed and
    point), so it is not conditional on those few starts. The same seed resamples either way.

    ``nominal_point``: instead of ``nominal``, the index of the curve's own nominal point (factor 1.0): the
    line is then drawn from the same seeds and starts as the curve, resample for resample (paired: a start
    that is hard for the policy at every factor moves the line with the curve)."""
    per_seed = np.asarray(per_seed, float)
    two_way = per_seed.ndim == 3
    paired = nominal_point is not None
    if not paired:
        if nominal is None:
            raise ValueError("breaking_point needs the nominal returns or the curve's nominal point")
        nominal = np.asarray(nominal, float)
    n = per_seed.shape[0]
    reps = scoring.BOOTSTRAP_REPS if n > 1 or two_way else 1
    groups = ([per_seed.shape[2]] + ([] if paired else [nominal.shape[1]])) if two_way else []
    idx, shared = scoring.two_way_resamples(n, groups, reps)
    if two_way:
        curves = [per_seed[i][:, :, e].mean(axis=(0, 2)) for i, e in zip(idx, shared[0], strict=True)]
        center = per_seed.mean(axis=(0, 2))
        if not paired:
            bases = [float(nominal[i][:, d].mean()) for i, d in zip(idx, shared[1], strict=True)]
    else:
        curves = [per_seed[i].mean(axis=0) for i in idx]
        center = per_seed.mean(axis=0)
        if not paired:
            bases = [float(nominal[i].mean()) for i in idx]
    if paired:
        bases, base = [float(c[nominal_point]) for c in curves], float(center[nominal_point])
    else:
        base = float(nominal.mean())
    out = {}
    for side in ("below", "above"):
        point = crossing(factors, center, threshold(base, fraction), side)
        lines = np.array([threshold(b, fraction) for b in bases])
        resampled = crossings(factors, np.asarray(curves, float), lines, side)
        alpha = (1.0 - scoring.CONFIDENCE) / 2.0
        # an order statistic, not an interpolation: a resample breaking beyond the grid stays -inf / inf
        low, high = (np.quantile(resampled, q, method="inverted_cdf") for q in (alpha, 1.0 - alpha))
        out[side] = {"factor": point, "ci_low": float(low), "ci_high": float(high)}
    return out


def two_way_mean_ci(returns: np.ndarray) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``returns`` ``[seeds, episodes]`` (episode ``i`` from
    the same start for every seed), resampling seeds and episodes together."""
    n, m = returns.shape
    seeds, (episodes,) = scoring.two_way_resamples(n, [m])
    low, high = scoring.percentile_interval(returns[seeds[:, :, None], episodes[:, None, :]].mean(axis=(1, 2)))
    return float(low), float(high)


def _rectangle(by_seed: Sequence[dict[int, dict[int, float]]], seeds: Sequence[int]) -> np.ndarray | None:
    """``[seeds, items, episodes]`` of each item's ``{seed: {episode: return}}`` on the episodes every seed of
    every item has; None when there are none."""
    if not seeds or not by_seed:
        return None
    shared = set.intersection(*(set(item[s]) for item in by_seed for s in seeds))
    if not shared:
        return None
    order = sorted(shared)
    return np.array([[[item[s][i] for i in order] for item in by_seed] for s in seeds], dtype=float)


#: where a 1-D curve's nominal return (the breaking points' reference) was measured
NOMINAL_FROM_SWEEP = "the sweep's 1.0 point"


NOMINAL_FROM_TRAIN = "the train split"


def _breaking(
    factors: list[float],
    found: list[tuple[dict[str, float], dict[int, dict[int, float]]]],
    common: list[int],
    train: dict[int, dict[int, float]],
    fraction: float,
) -> tuple[float, str, dict[str, dict[str, float]]] | None:
    """A 1-D curve's ``(nominal, where it came from, breaking points)``: against its own 1.0 point where it has
    one (the same seeds and starts as every other point: paired), else against the train split's draws of
    the seeds that have them; None where neither exists."""
    by_seed = [seeds for _, seeds in found]
    if 1.0 in factors:
        at = factors.index(1.0)
        curve = _rectangle(by_seed, common)
        if curve is not None:
            return (
                float(curve[:, at, :].mean()),
                NOMINAL_FROM_SWEEP,
                breaking_point(factors, curve, None, fraction, nominal_point=at),
            )
        means = np.array([[np.mean(list(seeds[s].values())) for seeds in by_seed] for s in common])
        return (
            float(means[:, at].mean()),
            NOMINAL_FROM_SWEEP,
            breaking_point(factors, means, None, fraction, nominal_point=at),
        )
    with_nominal = [s for s in common if train.get(s)]
    if not with_nominal:
        return None
    nominal_means = np.array([np.mean(list(train[s].values())) for s in with_nominal])
    curve, base = _rectangle(by_seed, with_nominal), _rectangle([train], with_nominal)
    if curve is not None and base is not None:
        found_points = breaking_point(factors, curve, base[:, 0, :], fraction)
    else:  # no episode every point and seed has: over seeds, from each seed's means
        means = np.array([[np.mean(list(seeds[s].values())) for seeds in by_seed] for s in with_nominal])
        found_points = breaking_point(factors, means, nominal_means, fraction)
    return float(nominal_means.mean()), NOMINAL_FROM_TRAIN, found_points


def _kept_of(means: np.ndarray, at: int) -> np.ndarray:
    """Each point's mean over the mean at point ``at`` (the nominal), along the last axis; NaN where the
    nominal mean is not positive (a ratio of returns then means nothing)."""
    nominal = means[..., at : at + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(nominal > 0, means / np.where(nominal > 0, nominal, 1.0), np.nan)


def kept(grids: Sequence[np.ndarray], at: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """For each ``[seeds, points, episodes]`` grid (the same seeds and starts in each: one per agent), each
    point's retention, the ratio of its mean return to the mean at point ``at`` (the 1.0 point), with its
    95% interval, as ``(kept, low, high)`` arrays over the points.

    The ratio is of means over seeds and starts (not a mean of per-seed ratios, which a failed seed's small
    nominal would blow up). Every grid is resampled with the same seed and start indices
    (:func:`bench.results.scoring.two_way_resamples`), so a difference of two agents' retentions computed from the
    returned resamples is paired; :func:`kept_difference` does that."""
    return [(est, *scoring.percentile_interval(res)) for est, res in _kept_resamples(grids, at)]


def _kept_resamples(grids: Sequence[np.ndarray], at: int) -> list[tuple[np.ndarray, np.ndarray]]:
    n, _, m = grids[0].shape
    seeds, (episodes,) = scoring.two_way_resamples(n, [m])
    out = []
    for grid in grids:
        # [reps, seeds, episodes, points]: the advanced indices come first, the sliced points axis last
        means = grid[seeds[:, :, None], :, episodes[:, None, :]].mean(axis=(1, 2))
        out.append((_kept_of(grid.mean(axis=(0, 2)), at), _kept_of(means, at)))
    return out


def kept_difference(grid: np.ndarray, reference: np.ndarray, at: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point, ``grid``'s retention minus ``reference``'s (:func:`kept`; the same seeds and starts, paired)
    and the difference's 95% interval, as ``(difference, low, high)`` arrays over the points."""
    (a, a_res), (r, r_res) = _kept_resamples([grid, reference], at)
    return (a - r, *scoring.percentile_interval(a_res - r_res))


def _versus(
    out: dict[str, Any],
    one_d: dict[tuple[str, str, str, str], tuple[list[float], list[dict[int, dict[int, float]]]]],
    reference: str,
) -> None:
    """Each 1-D curve's points get ``versus``: the agent's retention minus ``reference``'s, on the seeds and
    starts both have (common random numbers: seed k and start i are the same for every agent)."""
    for (mode, domain, agent, param), (factors, by_seed) in one_d.items():
        theirs = one_d.get((mode, domain, reference, param))
        if agent == reference or theirs is None or theirs[0] != factors or 1.0 not in factors:
            continue
        seeds = sorted(set.intersection(*(set(s) for s in by_seed + theirs[1])))
        both = _rectangle(by_seed + theirs[1], seeds)
        if both is None:
            continue
        at, n = factors.index(1.0), len(factors)
        difference, low, high = kept_difference(both[:, :n, :], both[:, n:, :], at)
        for k, point in enumerate(out[mode][domain][agent]["1d"][param]["points"]):
            point["versus"] = {
                "agent": reference,
                "difference": float(difference[k]),
                "ci_low": float(low[k]),
                "ci_high": float(high[k]),
                "n_seeds": len(seeds),
                "episodes": both.shape[2],
            }


def curves(
    rows: list[dict[str, Any]],
    nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]],
    fraction: float = FRACTION,
    reference: str | None = None,
    floors: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """``{mode: {domain: {agent: {"1d": {param: {...}}, "2d": {"p,q": {...}}}}}}`` from stored sweep episodes
    (joined with their jobs: domain, agent, seed; ``idx`` the episode's start, the same at every point) and
    ``nominal`` (``{(mode, domain, agent): {seed: {train-split draw: return}}}``). A 1-D curve has its points
    (factor, mean, CI, seeds, episodes per seed) and breaking points; a 2-D grid its points. Intervals
    resample seeds and episodes (and the nominal's draws) together: every seed and point shares the starts.
    A 1-D curve with a 1.0 point also gives each point's ``kept`` (:func:`kept`, with its interval) and, for
    every agent but ``reference`` where that agent has the same curve, ``versus``: the difference of the two
    retentions, paired by seed and start. ``floors`` (``{domain: floor}``, :func:`bench.results.claims.floors`): a
    curve whose line lies at or under its domain's floor gets ``under_floor``, the floor (:func:`under_floor`)."""
    floors = floors or {}
    by: dict[tuple, dict[str, dict[int, dict[int, float]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(dict))
    )
    for r in rows:
        if r["return"] is not None:
            by[(r["mode"], r["domain"], r["agent"])][r["point"]][r["seed"]][r["idx"]] = r["return"]
    out: dict[str, Any] = {}
    one_d: dict[tuple[str, str, str, str], tuple[list[float], list[dict[int, dict[int, float]]]]] = {}
    for (mode, domain, agent), by_point in sorted(by.items()):
        cell = out.setdefault(mode, {}).setdefault(domain, {}).setdefault(agent, {})
        groups: dict[tuple[str, ...], list[tuple[dict[str, float], dict[int, dict[int, float]]]]] = defaultdict(list)
        for key, seeds in by_point.items():
            point = json.loads(key)
            groups[tuple(sorted(point))].append((point, seeds))
        for params, found in sorted(groups.items()):
            common = sorted(set.intersection(*(set(s) for _, s in found)))
            found.sort(key=lambda item: tuple(item[0][p] for p in params))
            summary = []
            for point, seeds in found:
                # the seeds every point has, so the curve compares like with like; where a killed sweep left
                # no seed at every point, each point over its own seeds (and no breaking point)
                members = common or sorted(seeds)
                values = np.array([np.mean(list(seeds[s].values())) for s in members])
                grid = _rectangle([seeds], members)
                low, high = (
                    two_way_mean_ci(grid[:, 0, :])
                    if grid is not None
                    else scoring.bootstrap_ci(values, statistic=np.mean)
                )
                summary.append(
                    {
                        "factors": point,
                        "mean": float(values.mean()),
                        "ci_low": low,
                        "ci_high": high,
                        "n_seeds": len(members),
                        "episodes": min(len(seeds[s]) for s in members),
                    }
                )
            if len(params) == 1:
                (param,) = params
                entry: dict[str, Any] = {"points": [{"factor": p["factors"][param], **p} for p in summary]}
                factors = [pt[param] for pt, _ in found]
                if len(found) > 1 and common:
                    line = _breaking(factors, found, common, nominal.get((mode, domain, agent), {}), fraction)
                    if line is not None:
                        entry["nominal"], entry["nominal_from"], entry["breaking"] = line
                        entry["fraction"] = fraction
                        if under_floor(entry["nominal"], fraction, floors.get(domain)):
                            entry["under_floor"] = floors[domain]
                    grid = _rectangle([seeds for _, seeds in found], common)
                    if 1.0 in factors and grid is not None:
                        ((value, low, high),) = kept([grid], factors.index(1.0))
                        for k, point in enumerate(entry["points"]):
                            point |= {"kept": float(value[k]), "kept_ci_low": float(low[k])}
                            point["kept_ci_high"] = float(high[k])
                        one_d[(mode, domain, agent, param)] = (factors, [seeds for _, seeds in found])
                cell.setdefault("1d", {})[param] = entry
            else:
                cell.setdefault("2d", {})[",".join(params)] = {"params": list(params), "points": summary}
    if reference is not None:
        _versus(out, one_d, reference)
    return out


def factor_text(value: float, lo: float, hi: float) -> str:
    if value == -math.inf:
        return f"< {lo:g}"
    if value == math.inf:
        return f"> {hi:g}"
    return f"{value:.3g}"
