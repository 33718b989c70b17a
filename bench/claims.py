"""The paper's three claims, computed as the paper states them, each with a verdict (PAPER.md section 5).

1. **N-chain**: after the final resample CLAC *recovers* near-optimal reward faster than SAC and
   MIRL. Per seed, over the final block's training episodes: the steps until the reward per
   time step first comes within 5% of optimal (perfect play, -0.8 on the 5-state chain; a seed
   that never gets there counts the whole block), and the block's mean reward per step (the
   area under the paper's Figure 1 curve, over its length).
2. **Robots** (Ant, pendulum; every engine in the run): on random and extreme draws CLAC *keeps
   its training performance* while SAC and MIRL lose more. Per seed: the gap ``train - split``
   of the seed's mean evaluation returns (SAC's and MIRL's minus CLAC's, paired), and CLAC's own
   retention ``split / train`` (the mean over seeds), judged against ``RETAINED``: CLAC keeps its
   training performance when it loses at most 10% (the same 10% band claim 3 reads as similar).
3. **Training performance** of CLAC is *similar* to SAC's: the area under the training curve
   (mean episode return over the binned training curve), CLAC / SAC.

Every comparison is paired where seeds pair (seed s of every agent met the same chains and the
same frozen draws): a percentile bootstrap over seed indices (2,000 resamples, fixed seed) of the
mean difference, or of the ratio of means, with its 95% interval. A comparison is *supported*
when its interval lies wholly on the claimed side (gaps: above 0; CLAC's retention: above 0.9;
claim 3: inside [0.9, 1.1]), *contradicted* when it lies wholly on the other side (claim 3:
wholly outside), and *inconclusive* when it straddles. A claim is supported when all its
comparisons are, contradicted when any is, inconclusive otherwise; so is a claim with no data
for a comparison. These rules and bands are the project's reading of the paper's words (it
states no test): docs/fidelity.md. Claim 3 also says how many seeds would let its interval fit
inside the band at the spread observed (:func:`seeds_for_band`).

Where a run or board has a task on several engines (``pybullet/double_pendulum``,
``mujoco/double_pendulum``, ``dmc/double_pendulum``), :func:`across_engines` puts each claim's
comparisons per engine side by side, with a line saying where the engines agree.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from bench import scoring
from domains.nchain import N_STATES

REFERENCE, OTHERS, BASELINE = "clac", ("sac", "mirl"), "sac"
NCHAIN_OPTIMAL = -(N_STATES - 1) / N_STATES  # perfect play: N steps, -1 each but the last
WITHIN = 0.05
SIMILAR = (0.9, 1.1)
RETAINED = 0.9  # claim 2: CLAC "keeps its training performance" when split / train stays above this
BINS = 20
STATEMENTS = {
    1: "After the final resample, CLAC recovers near-optimal reward faster than SAC and MIRL.",
    2: "On random and extreme draws CLAC keeps its training performance while SAC and MIRL lose more.",
    3: "CLAC's training performance (area under the training curve) is similar to SAC's.",
}


# --- statistics ------------------------------------------------------------------------------------


def paired_interval(
    x: dict[int, float], y: dict[int, float] | None, statistic: Callable[[np.ndarray, np.ndarray], float]
) -> tuple[float, float, float, int]:
    """``(estimate, low, high, n)`` of ``statistic(x, y)`` with a bootstrap over the seeds both have
    (``y=None``: of ``statistic(x, x)``, one agent alone)."""
    y = x if y is None else y
    common = sorted(set(x) & set(y))
    if not common:
        return float("nan"), float("nan"), float("nan"), 0
    a, b = np.array([x[s] for s in common], dtype=float), np.array([y[s] for s in common], dtype=float)
    estimate = statistic(a, b)
    if len(common) == 1:
        return estimate, estimate, estimate, 1
    idx = np.random.default_rng(0).integers(0, len(common), size=(scoring.BOOTSTRAP_REPS, len(common)))
    values = np.array([statistic(a[i], b[i]) for i in idx])
    alpha = (1.0 - scoring.CONFIDENCE) / 2.0
    return estimate, float(np.nanquantile(values, alpha)), float(np.nanquantile(values, 1.0 - alpha)), len(common)


def mean_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(a - b))


def ratio_of_means(a: np.ndarray, b: np.ndarray) -> float:
    denominator = float(np.mean(b))
    return float(np.mean(a)) / denominator if denominator > 0 else float("nan")


def side(low: float, high: float, lo_bound: float = 0.0, hi_bound: float | None = None) -> str:
    """The verdict of one interval: above 0 supports, below contradicts (or: inside / outside a band)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "inconclusive"
    if hi_bound is None:
        return "supported" if low > lo_bound else "contradicted" if high < lo_bound else "inconclusive"
    if lo_bound <= low and high <= hi_bound:
        return "supported"
    return "contradicted" if high < lo_bound or low > hi_bound else "inconclusive"


def overall(verdicts: list[str]) -> str:
    if verdicts and all(v == "supported" for v in verdicts):
        return "supported"
    return "contradicted" if "contradicted" in verdicts else "inconclusive"


def _comparison(quantity: str, other: str, estimate: tuple[float, float, float, int], verdict: str | None) -> dict:
    """One row of a claim; ``verdict`` None for a number reported beside the comparisons, not judged."""
    value, low, high, n = (None if isinstance(v, float) and not np.isfinite(v) else v for v in estimate)
    return {
        "quantity": quantity,
        "versus": other,
        "estimate": value,
        "ci_low": low,
        "ci_high": high,
        "n_seeds": n,
        "verdict": verdict,
    }  # fmt: skip  (None where there is no number: JSON null)


# --- the per-seed quantities -----------------------------------------------------------------------


def _by(curves: list[dict], domain: str) -> dict[str, dict[int, list[dict]]]:
    out: dict[str, dict[int, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for c in curves:
        if c["domain"] == domain:
            out[c["agent"]][c["seed"]].append(c)
    return out


def recovery(rows: list[dict], start: int, end: int) -> tuple[float, float]:
    """``(steps to within 5% of optimal, mean reward per step)`` of one seed's final block."""
    rows = sorted((r for r in rows if start < r["timestep"] <= end), key=lambda r: r["timestep"])
    if not rows:
        return float(end - start), float("nan")
    t = np.array([r["timestep"] for r in rows]) - start
    ret, length = np.array([r["return"] for r in rows], float), np.array([r["length"] for r in rows], float)
    for lo, hi in itertools.pairwise(np.linspace(0, end - start, BINS + 1)):
        inside = (t > lo) & (t <= hi)
        if inside.any() and ret[inside].sum() / length[inside].sum() >= NCHAIN_OPTIMAL * (1 + WITHIN):
            return float(hi), float(ret.sum() / length.sum())
    return float(end - start), float(ret.sum() / length.sum())


def training_area(rows: list[dict], steps: int) -> float:
    """The mean over BINS windows of training of the episode returns ending in each (area / length)."""
    t = np.array([r["timestep"] for r in rows])
    ret = np.array([r["return"] for r in rows], float)
    edges = np.linspace(0, steps, BINS + 1)
    windows = [(t > lo) & (t <= hi) for lo, hi in itertools.pairwise(edges)]
    means = [ret[w].mean() for w in windows if w.any()]
    return float(np.mean(means)) if means else float("nan")


# --- the claims ------------------------------------------------------------------------------------


def nchain_quantities(curves: list[dict], plan: dict[str, Any]) -> dict[str, dict[str, dict[int, float]]]:
    """``{quantity: {agent: {seed: value}}}`` of claim 1 from the N-chain's training curves."""
    steps, blocks = plan["steps"], plan.get("blocks", 1)
    start = steps - steps // blocks
    per: dict[str, dict[str, dict[int, float]]] = {"steps_to_within_5pct": {}, "final_block_reward_per_step": {}}
    for agent, seeds in _by(curves, "nchain").items():
        measured = {s: recovery(rows, start, steps) for s, rows in seeds.items()}
        per["steps_to_within_5pct"][agent] = {s: m[0] for s, m in measured.items()}
        per["final_block_reward_per_step"][agent] = {s: m[1] for s, m in measured.items()}
    return per


def nchain_claim(curves: list[dict], plan: dict[str, Any]) -> dict[str, Any]:
    return nchain_verdicts(nchain_quantities(curves, plan))


def nchain_verdicts(per: dict[str, dict[str, dict[int, float]]]) -> dict[str, Any]:
    comparisons = []
    for other in OTHERS:
        for quantity, sign in (("steps_to_within_5pct", -1.0), ("final_block_reward_per_step", 1.0)):
            mine, theirs = per[quantity].get(REFERENCE, {}), per[quantity].get(other, {})
            est = paired_interval(mine, theirs, lambda a, b, sign=sign: sign * mean_difference(a, b))
            label = f"{quantity} ({'other - CLAC' if sign < 0 else 'CLAC - other'})"
            comparisons.append(_comparison(label, other, est, side(est[1], est[2])))
    return {"claim": 1, "domain": "nchain", "statement": STATEMENTS[1], "comparisons": comparisons}


def robot_claim(seed_scores: dict[str, dict[str, dict[int, float]]], domain: str) -> dict[str, Any]:
    comparisons = []
    for split in ("random", "extreme"):
        gaps, ratios = {}, {}
        for agent, splits in seed_scores.items():
            if "train" in splits and split in splits:
                common = set(splits["train"]) & set(splits[split])
                gaps[agent] = {s: splits["train"][s] - splits[split][s] for s in common}
                ratios[agent] = {s: splits[split][s] / splits["train"][s] for s in common if splits["train"][s] > 0}
        for other in OTHERS:
            est = paired_interval(gaps.get(other, {}), gaps.get(REFERENCE, {}), mean_difference)
            comparisons.append(_comparison(f"{split} gap (other - CLAC)", other, est, side(est[1], est[2])))
        kept = paired_interval(ratios.get(REFERENCE, {}), None, lambda a, _: float(np.mean(a)))
        verdict = side(kept[1], kept[2], RETAINED)
        comparisons.append(
            _comparison(f"{split} / train of CLAC itself (kept: > {RETAINED})", REFERENCE, kept, verdict)
        )
    return {"claim": 2, "domain": domain, "statement": STATEMENTS[2], "comparisons": comparisons}


def training_areas(curves: list[dict], domain: str, steps: int) -> dict[str, dict[int, float]]:
    """``{agent: {seed: area}}`` of claim 3 from a domain's training curves."""
    by = _by(curves, domain)
    return {agent: {s: training_area(rows, steps) for s, rows in seeds.items()} for agent, seeds in by.items()}


def training_claim(curves: list[dict], domain: str, steps: int) -> dict[str, Any]:
    return training_verdict(training_areas(curves, domain, steps), domain)


def seeds_for_band(estimate: float, low: float, high: float, n: int, band: tuple[float, float] = SIMILAR) -> str:
    """How many seeds would make "supported" reachable: the interval's half-width shrinks as 1/sqrt(seeds),
    so at the observed spread it fits inside ``band`` around the same estimate from about
    ``n * (half-width / room)**2`` seeds, ``room`` being the estimate's distance to the nearer bound."""
    if not (n > 1 and np.isfinite(estimate) and np.isfinite(low) and np.isfinite(high)):
        return "too few seeds to measure the spread"
    room = min(estimate - band[0], band[1] - estimate)
    if room <= 0:
        return f"not reachable by more seeds: the estimate {estimate:.3g} lies outside [{band[0]}, {band[1]}]"
    need = int(np.ceil(n * ((high - low) / 2 / room) ** 2))
    if need <= n:
        return f"{n} seeds suffice (the interval already fits the band)"
    return (
        f"about {need} seeds would fit the interval inside [{band[0]}, {band[1]}] at this spread and estimate "
        f"(now {n}; half-width {(high - low) / 2:.3g}, room {room:.3g})"
    )


def training_verdict(area: dict[str, dict[int, float]], domain: str) -> dict[str, Any]:
    est = paired_interval(area.get(REFERENCE, {}), area.get(BASELINE, {}), ratio_of_means)
    verdict = side(est[1], est[2], *SIMILAR)
    comparisons = [_comparison("training area, CLAC / SAC", BASELINE, est, verdict)]
    notes = [f"Seeds for a decision: {seeds_for_band(*est)}."]
    return {"claim": 3, "domain": domain, "statement": STATEMENTS[3], "comparisons": comparisons, "notes": notes}


def across_engines(found: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The claims of tasks run on several engines, side by side: per (claim, task, mode), each comparison's
    estimate, interval and verdict per engine, each engine's verdict, and a summary of where they agree."""
    groups: dict[tuple, dict[str, dict[str, Any]]] = defaultdict(dict)
    for claim in found:
        engine, _, task = claim["domain"].partition("/")
        if task:
            groups[(claim["claim"], task, claim.get("mode", "training"))][engine] = claim
    out = []
    for (number, task, mode), by_engine in sorted(groups.items()):
        if len(by_engine) < 2:
            continue
        engines = sorted(by_engine)
        rows: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
        for engine in engines:
            for c in by_engine[engine]["comparisons"]:
                rows.setdefault((c["quantity"], c["versus"]), {})[engine] = c
        verdicts = {e: by_engine[e]["verdict"] for e in engines}
        distinct = set(verdicts.values())
        if len(distinct) == 1:
            summary = f"the engines agree: {distinct.pop()} on {', '.join(engines)}"
        else:
            summary = "the engines disagree: " + ", ".join(f"{e} {v}" for e, v in verdicts.items())
        out.append(
            {
                "claim": number,
                "task": task,
                "mode": mode,
                "engines": engines,
                "verdicts": verdicts,
                "summary": summary,
                "rows": [{"quantity": q, "versus": v, "by_engine": cells} for (q, v), cells in rows.items()],
            }
        )
    return out


def cell_text(c: dict[str, Any] | None) -> str:
    if c is None:
        return "not run"
    if c["estimate"] is None:
        return f"n/a ({c['verdict'] or 'no seeds'})"
    return f"{c['estimate']:.3g} [{c['ci_low']:.3g}, {c['ci_high']:.3g}] {c['verdict'] or '-'}"


def engines_markdown(side_by_side: list[dict[str, Any]]) -> list[str]:
    """:func:`across_engines` as Markdown tables, one per claim, task and mode."""
    lines: list[str] = []
    for group in side_by_side:
        how = "training curves" if group["mode"] == "training" else f"{group['mode']} evaluation"
        engines = group["engines"]
        lines += [
            "",
            f"**Claim {group['claim']}, {group['task']} ({how}) across engines:** {group['summary']}.",
            "",
            "| quantity | versus | " + " | ".join(engines) + " |",
            "|---|---|" + "---|" * len(engines),
        ]
        for row in group["rows"]:
            cells = " | ".join(cell_text(row["by_engine"].get(e)) for e in engines)
            lines.append(f"| {row['quantity']} | {row['versus']} | {cells} |")
    return lines


def is_robot(domain: str) -> bool:
    return domain.partition("/")[2] in ("ant", "double_pendulum")


def training_summary(
    curves: list[dict], resolved: dict[str, Any], agent: str
) -> dict[str, dict[str, dict[str, float]]]:
    """What a leaderboard entry keeps of one agent's training curves for the claims, per domain and seed:
    ``training_area`` (claim 3) on the robots, the final block's recovery (claim 1) on the N-chain."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for domain, plan in resolved["domains"].items():
        if domain == "nchain" and plan.get("blocks", 1) > 1:
            per = nchain_quantities(curves, plan)
            out[domain] = {q: {str(s): v for s, v in by.get(agent, {}).items()} for q, by in per.items()}
        elif is_robot(domain):
            areas = training_areas(curves, domain, plan["steps"]).get(agent, {})
            out[domain] = {"training_area": {str(s): v for s, v in areas.items()}}
    return out


def from_entries(
    per_seed: dict[str, dict[str, dict[str, dict[str, dict[str, float]]]]],
    training: dict[str, dict[str, dict[str, dict[str, float]]]],
    domains: list[str],
) -> list[dict[str, Any]]:
    """The claims from leaderboard entries: ``per_seed[mode][agent][domain][split][seed]`` (evaluation, per
    evaluation mode) and ``training[agent][domain][quantity][seed]`` (:func:`training_summary`), for the
    domains given."""

    def ints(values: dict[str, float]) -> dict[int, float]:
        return {int(s): v for s, v in values.items()}

    out = []
    for domain in domains:
        if domain == "nchain":
            quantities = ("steps_to_within_5pct", "final_block_reward_per_step")
            per = {q: {a: ints(t.get(domain, {}).get(q, {})) for a, t in training.items()} for q in quantities}
            if any(per[q] for q in quantities):
                out.append(nchain_verdicts(per))
        elif is_robot(domain):
            modes = {"deterministic": per_seed.get("deterministic", {}), "stochastic": per_seed.get("stochastic", {})}
            for mode, by_agent in modes.items():
                scores = {
                    a: {split: ints(seeds) for split, seeds in p[domain].items()}
                    for a, p in by_agent.items()
                    if domain in p
                }
                if scores or mode == "deterministic":
                    out.append({**robot_claim(scores, domain), "mode": mode})
            areas = {a: ints(t.get(domain, {}).get("training_area", {})) for a, t in training.items()}
            out.append(training_verdict(areas, domain))
    for claim in out:
        claim.setdefault("mode", "training")
        claim["verdict"] = overall([c["verdict"] for c in claim["comparisons"] if c["verdict"] is not None])
    return sorted(out, key=lambda c: (c["claim"], c["domain"], c["mode"]))


def claims(data: dict[str, Any]) -> list[dict[str, Any]]:
    """Every claim this run can speak to, each ``{"claim", "domain", "statement", "comparisons", "verdict"}``."""
    resolved = data["info"]["resolved"]
    by_mode = {"deterministic": scoring.seed_scores(data["episodes"])}
    if data.get("stochastic_episodes"):
        by_mode["stochastic"] = scoring.seed_scores(data["stochastic_episodes"])
    out = []
    for domain, plan in resolved["domains"].items():
        if domain == "nchain":
            if plan.get("blocks", 1) > 1:
                out.append(nchain_claim(data["curves"], plan))
            continue
        if not is_robot(domain):
            continue
        for mode, seed_scores in by_mode.items():  # claim 2 in each evaluation mode the run has
            out.append({**robot_claim(seed_scores.get(domain, {}), domain), "mode": mode})
        out.append(training_claim(data["curves"], domain, plan["steps"]))
    for claim in out:
        claim.setdefault("mode", "training")  # claims 1 and 3 read the training curves, not an evaluation
        claim["verdict"] = overall([c["verdict"] for c in claim["comparisons"] if c["verdict"] is not None])
    return sorted(out, key=lambda c: (c["claim"], c["domain"], c["mode"]))


def markdown(found: list[dict[str, Any]]) -> list[str]:
    lines = ["", "## The paper's claims, computed as the paper states them", ""]
    lines.append(
        "Paired bootstrap over seed indices, 95% intervals; a comparison supports the claim when its interval lies "
        f"wholly on the claimed side (gaps: above 0; CLAC's own split / train: above {RETAINED}; claim 3: inside "
        f"[{SIMILAR[0]}, {SIMILAR[1]}]) and contradicts it when wholly on the other; a claim is supported when every "
        "comparison is, contradicted when any is. The bands are the project's reading of the paper "
        "(docs/fidelity.md)."
    )
    for claim in found:
        mode = claim.get("mode", "training")
        how = "training curves" if mode == "training" else f"{mode} evaluation"
        lines += [
            "",
            f"**Claim {claim['claim']}, {claim['domain']} ({how}): {claim['verdict']}.** {claim['statement']}",
            "",
        ]
        lines += ["| quantity | versus | estimate [95% CI] | seeds | verdict |", "|---|---|---|---|---|"]
        for c in claim["comparisons"]:
            interval = (
                "n/a (no seeds to compare)"
                if c["estimate"] is None
                else f"{c['estimate']:.3g} [{c['ci_low']:.3g}, {c['ci_high']:.3g}]"
            )
            lines.append(f"| {c['quantity']} | {c['versus']} | {interval} | {c['n_seeds']} | {c['verdict'] or '-'} |")
        for note in claim.get("notes", []):
            lines += ["", note]
    side_by_side = across_engines(found)
    if side_by_side:
        lines += ["", "### The claims across engines"]
        lines += engines_markdown(side_by_side)
    return lines
