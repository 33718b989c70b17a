"""Which parameter hurts: each physical parameter's effect on return, from the draws already evaluated.

The random and extreme splits move every parameter at once, so a split's mean cannot say which one did
the damage. Their draws can: per seed, the returns of its random and extreme episodes are regressed on
each parameter's log-factor and its square (least squares, one intercept),

    return = a + sum_p (b_p x_p + c_p x_p^2),   x_p = ln(factor_p),

and each parameter's effect is read off as the predicted change of return when that parameter alone moves
10% down or up from nominal (``b x + c x^2`` at ``x = ln 0.9`` and ``ln 1.1``). The square is there because
the extreme split is two-sided: a parameter that hurts in both directions has a slope near zero and a
clear curvature. The effects are computed per seed, then pooled: their mean across seeds with a 95%
percentile bootstrap interval over seeds (seeds are the independent units; episodes within a seed share
its policy). Only scalar factor parameters that vary across the draws enter (the N-chain's hidden values
are a vector: not a factor).

It is a local, additive description: interactions between parameters are not modelled, and outside the
range the splits cover (90-110% for the pendulum) it says nothing. ``bench sweep`` measures the response
directly.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bench import scoring

#: the splits whose draws are regressed (train is the single nominal point)
SPLITS = ("random", "extreme")
#: the shifts an effect is reported at: 10% down and up from nominal
SHIFTS = (0.9, 1.1)


def fit(returns: Sequence[float], factors: Sequence[Sequence[float]]) -> np.ndarray:
    """Least-squares ``[a, b_1, c_1, b_2, c_2, ...]`` of ``return = a + sum_p b_p x_p + c_p x_p^2``,
    ``x_p = ln factor_p``; ``factors`` is ``[episodes, parameters]``."""
    x = np.log(np.asarray(factors, dtype=float))
    design = np.column_stack([np.ones(len(x)), *[col for p in range(x.shape[1]) for col in (x[:, p], x[:, p] ** 2)]])
    coef, *_ = np.linalg.lstsq(design, np.asarray(returns, dtype=float), rcond=None)
    return coef


def shift_effects(coef: np.ndarray, shifts: Sequence[float] = SHIFTS) -> np.ndarray:
    """``[parameters, shifts]``: the fitted change of return when one parameter alone moves to each factor."""
    b, c = coef[1::2], coef[2::2]
    x = np.log(np.asarray(shifts, dtype=float))
    return b[:, None] * x[None, :] + c[:, None] * x[None, :] ** 2


def varying_parameters(episodes: Iterable[dict[str, Any]]) -> list[str]:
    """The scalar factor parameters whose value differs between the given episodes, in first-seen order."""
    seen: dict[str, set[float]] = defaultdict(set)
    for e in episodes:
        for name, value in e["params"].items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                seen[name].add(float(value))
    return [name for name, values in seen.items() if len(values) > 1]


def effects(episodes: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``{domain: {agent: {"parameters": {param: {"0.9": {"mean", "ci_low", "ci_high"}, "1.1": ...}},
    "seeds": n, "episodes_per_seed": m}}}``; a domain or agent with too few draws per seed to fit
    (fewer than twice the coefficients) gets ``{"skipped": why}`` instead."""
    by_cell: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for e in episodes:
        if e["split"] in SPLITS:
            by_cell[(e["domain"], e["agent"])][e["seed"]].append(e)
    out: dict[str, dict[str, Any]] = {}
    for (domain, agent), by_seed in sorted(by_cell.items()):
        rows = [e for seed_rows in by_seed.values() for e in seed_rows]
        params = varying_parameters(rows)
        needed = 2 * (1 + 2 * len(params))
        fewest = min(len(r) for r in by_seed.values())
        if not params:
            out.setdefault(domain, {})[agent] = {"skipped": "no scalar factor varies across its draws"}
            continue
        if fewest < needed:
            out.setdefault(domain, {})[agent] = {
                "skipped": f"{fewest} random and extreme draws per seed; fitting {len(params)} parameters' effects "
                f"needs at least {needed}"
            }
            continue
        per_seed = np.array(
            [
                shift_effects(fit([e["return"] for e in r], [[e["params"][p] for p in params] for e in r]))
                for _, r in sorted(by_seed.items())
            ]
        )  # [seeds, parameters, shifts]
        table: dict[str, dict[str, dict[str, float]]] = {}
        for i, param in enumerate(params):
            table[param] = {}
            for j, shift in enumerate(SHIFTS):
                values = per_seed[:, i, j]
                low, high = scoring.bootstrap_ci(values, statistic=np.mean)
                table[param][f"{shift:g}"] = {"mean": float(values.mean()), "ci_low": low, "ci_high": high}
        out.setdefault(domain, {})[agent] = {
            "parameters": table,
            "seeds": len(by_seed),
            "episodes_per_seed": fewest,
        }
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
        "From the random and extreme draws: per seed, return regressed on each parameter's log-factor and its "
        "square; each cell is the fitted change of return when that parameter alone moves "
        + " or ".join(labels)
        + " from nominal, mean across seeds [95% bootstrap CI over seeds]. A local, additive fit inside the "
        'splits\' range (docs/harness.md, "Which parameter hurts"); `bench sweep` measures wider ranges.',
    ]
    for domain, agents in found.items():
        for agent, result in agents.items():
            lines += ["", f"### {domain} / {agent}", ""]
            if "skipped" in result:
                lines.append(f"Not fitted: {result['skipped']}.")
                continue
            lines += [
                f"{result['seeds']} seeds, {result['episodes_per_seed']} draws each.",
                "",
                "| parameter | " + " | ".join(labels) + " |",
                "|---|" + "---|" * len(labels),
            ]
            for param, cells in result["parameters"].items():
                lines.append(f"| {param} | " + " | ".join(_fmt(cells[f"{s:g}"]) for s in SHIFTS) + " |")
    return lines
