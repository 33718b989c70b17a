"""Which parameter hurts: each physical parameter's effect on return, from the draws already evaluated.

The random and extreme splits move every parameter at once, so a split's mean cannot say which one did
the damage. Their draws can: per seed, the returns of its random and extreme episodes are regressed on
each parameter's log-factor (least squares, one intercept),

    return = a + sum_p b_p x_p,   x_p = ln(factor_p),

and each parameter's effect is read off as the fitted change of return when it alone rises 10% from
nominal (``b_p ln 1.1``; 10% down is about its negative). The effects are computed per seed, then
averaged across seeds. The interval resamples **seeds and draws** (a two-way percentile bootstrap,
refitting every resampled seed on the resampled draws): every seed is evaluated on the same frozen
draws, so a draw that is hard for its own reasons (its start state) weighs on every seed at once, and an
interval over seeds alone would take that draw's accident for the parameter's effect. On the paper
pendulum's 100 draws, a seed-only interval covered a true zero effect in 28% of simulated trials, the
two-way one in 94% (``benchmarks/interval_coverage.py``).

Why no square term: an earlier version fitted ``b x + c x^2`` to catch a parameter that hurts both ways
(the extreme split is two-sided). With the random and extreme bands (95-105%, 90-95% and 105-110%)
the squares mostly tell a random draw from an extreme one, and on 100 draws the curvature's estimate
was noise of about ±2,000 return at ±10% (a simulated null with the pendulum's bimodal returns),
reported as effects above the return's ceiling. The slope is what those draws can estimate;
``bench sweep`` measures the shape.

Only scalar factor parameters that vary across the draws enter (the N-chain's hidden values are a
vector: not a factor). It is a local, additive description: interactions between parameters are not
modelled (a slope is the parameter's average effect over the others' spread in the splits, not its
effect alone at nominal), and outside the range the splits cover (90-110% for the pendulum) it says
nothing.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bench.results import scoring

#: the splits whose draws are regressed (train is the single nominal point)
SPLITS = ("random", "extreme")
#: the shift an effect is reported at: 10% up from nominal
SHIFTS = (1.1,)


def fit(returns: Sequence[float], factors: Sequence[Sequence[float]]) -> np.ndarray:
    """Least-squares ``[a, b_1, b_2, ...]`` of ``return = a + sum_p b_p x_p``, ``x_p = ln factor_p``;
    ``factors`` is ``[episodes, parameters]``; ``returns`` may be ``[episodes, seeds]`` (one fit per column)."""
    design = _design(np.asarray(factors, dtype=float))
    coef, *_ = np.linalg.lstsq(design, np.asarray(returns, dtype=float), rcond=None)
    return coef


def _design(factors: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones(len(factors)), np.log(factors)])


def shift_effects(coef: np.ndarray, shifts: Sequence[float] = SHIFTS) -> np.ndarray:
    """``[parameters, shifts]`` (``[parameters, shifts, seeds]`` for one fit per seed): the fitted change of
    return when one parameter alone moves to each factor."""
    x = np.log(np.asarray(shifts, dtype=float))
    b = coef[1:]
    return b[:, None] * x[None, :] if b.ndim == 1 else b[:, None, :] * x[None, :, None]


def varying_parameters(episodes: Iterable[dict[str, Any]]) -> list[str]:
    """The scalar factor parameters whose value differs between the given episodes, in first-seen order."""
    seen: dict[str, set[float]] = defaultdict(set)
    for e in episodes:
        for name, value in e["params"].items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                seen[name].add(float(value))
    return [name for name, values in seen.items() if len(values) > 1]


def two_way_ci(
    returns: np.ndarray,
    factors: np.ndarray,
    shifts: Sequence[float] = SHIFTS,
    reps: int = scoring.BOOTSTRAP_REPS,
    confidence: float = scoring.CONFIDENCE,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile intervals ``(low, high)``, each ``[parameters, shifts]``, of the mean effect across seeds,
    resampling seeds and draws together: ``returns`` is ``[draws, seeds]`` on the draws ``factors``
    (``[draws, parameters]``) that every seed shares.

    Least squares is linear in the returns, so the mean of the resampled seeds' fits is the fit of their
    mean return: each resample is one fit of ``[draws]``, all resamples solved at once (minimum-norm, as
    :func:`fit`'s ``lstsq``, where a resample's draws leave a parameter without spread)."""
    n_draws, n_seeds = returns.shape
    seed_idx, (draw_idx,) = scoring.two_way_resamples(n_seeds, [n_draws], reps, seed)
    mean_returns = returns[draw_idx[:, :, None], seed_idx[:, None, :]].mean(axis=2)  # [reps, draws]
    design = _design(np.asarray(factors, dtype=float))[draw_idx]  # [reps, draws, coefficients]
    coef = np.einsum("rkd,rd->kr", np.linalg.pinv(design), mean_returns)  # [coefficients, reps]
    return scoring.percentile_interval(shift_effects(coef, shifts), confidence, axis=-1)


def effects(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``{domain: {agent: {"parameters": {param: {"1.1": {"mean", "ci_low", "ci_high"}}}, "seeds": n,
    "draws": m}}}`` over the draws every seed of the cell has; a cell with too few to fit (fewer than twice
    the coefficients) gets ``{"skipped": why}`` instead."""
    by_cell: dict[tuple[str, str], dict[int, dict[tuple[str, int], dict[str, Any]]]] = defaultdict(
        lambda: defaultdict(dict)
    )
    for e in episodes:
        if e["split"] in SPLITS and e["return"] is not None:  # a failed episode has no return to regress
            by_cell[(e["domain"], e["agent"])][e["seed"]][(e["split"], e["idx"])] = e
    out: dict[str, dict[str, Any]] = {}
    for (domain, agent), by_seed in sorted(by_cell.items()):
        seeds = sorted(by_seed)
        shared = sorted(set.intersection(*(set(by_seed[s]) for s in seeds)))  # the draws every seed has
        rows = [by_seed[s][key] for s in seeds for key in shared]
        params = varying_parameters(rows)
        needed = 2 * (1 + len(params))
        if not params:
            out.setdefault(domain, {})[agent] = {"skipped": "no scalar factor varies across its draws"}
            continue
        if len(shared) < needed:
            out.setdefault(domain, {})[agent] = {
                "skipped": f"{len(shared)} random and extreme draws shared by its seeds; fitting {len(params)} "
                f"parameters' effects needs at least {needed}"
            }
            continue
        per_seed = {s: [[by_seed[s][key]["params"][p] for p in params] for key in shared] for s in seeds}
        factors = np.array(per_seed[seeds[0]], dtype=float)
        if any(not np.array_equal(factors, np.array(per_seed[s], dtype=float)) for s in seeds):
            out.setdefault(domain, {})[agent] = {"skipped": "its seeds were evaluated on different draws"}
            continue
        returns = np.array([[by_seed[s][key]["return"] for s in seeds] for key in shared], dtype=float)
        mean = shift_effects(fit(returns, factors)).mean(axis=-1)  # [parameters, shifts]
        low, high = two_way_ci(returns, factors)
        table = {
            param: {
                f"{shift:g}": {"mean": float(mean[i, j]), "ci_low": float(low[i, j]), "ci_high": float(high[i, j])}
                for j, shift in enumerate(SHIFTS)
            }
            for i, param in enumerate(params)
        }
        out.setdefault(domain, {})[agent] = {"parameters": table, "seeds": len(seeds), "draws": len(shared)}
    return out


def _fmt(cell: dict[str, float]) -> str:
    return f"{cell['mean']:+.1f} [{cell['ci_low']:+.1f}, {cell['ci_high']:+.1f}]"


def markdown(found: dict[str, dict[str, Any]], mode: str = "deterministic") -> list[str]:
    """report.md's "Which parameter hurts" section: one table per domain and agent."""
    if not found:
        return []
    labels = [f"{100 * (s - 1):+.0f}%" for s in SHIFTS]
    lines = [
        "",
        "## Which parameter hurts" + ("" if mode == "deterministic" else f" ({mode} evaluation)"),
        "",
        "From the random and extreme draws: per seed, return regressed on each parameter's log-factor; each cell "
        "is the fitted change of return when that parameter rises "
        + " or ".join(label.lstrip("+") for label in labels)
        + " from nominal (a fall of as much changes it about as much the other way), mean across seeds [95% "
        "bootstrap CI over seeds and draws, which every seed shares]. A linear, additive fit inside the splits' "
        'range (docs/harness.md, "Which parameter hurts"); `bench sweep` measures the shape and wider ranges.',
    ]
    for domain, agents in found.items():
        for agent, result in agents.items():
            lines += ["", f"### {domain} / {agent}", ""]
            if "skipped" in result:
                lines.append(f"Not fitted: {result['skipped']}.")
                continue
            lines += [
                f"{result['seeds']} seeds on the same {result['draws']} draws.",
                "",
                "| parameter | " + " | ".join(labels) + " |",
                "|---|" + "---|" * len(labels),
            ]
            for param, cells in result["parameters"].items():
                lines.append(f"| {param} | " + " | ".join(_fmt(cells[f"{s:g}"]) for s in SHIFTS) + " |")
    return lines
