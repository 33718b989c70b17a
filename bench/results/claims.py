"""The paper's three claims, computed as the paper states them, each with a verdict (docs/paper.md section 5).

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
same frozen draws): a percentile bootstrap (2,000 resamples, fixed seed) of the mean difference, or
of the ratio of means, with its 95% interval. Claims 1 and 3 (training) resample seed indices.
Claim 2 resamples seed indices **and each split's draws** (:func:`two_way_interval`), the same
draws for every agent and seed: every seed was evaluated on one frozen manifest per split, so an
interval over seeds alone holds those draws fixed and reads their luck (a start state that fails
every seed) as certain; the claim is about random and extreme draws in general, not these 50.
From entries that carry no episodes (schema 1) claim 2 falls back to seeds alone, and each
comparison says which (``"interval"``). A comparison is *supported*
when its interval lies wholly on the claimed side (gaps: above 0; CLAC's retention: above 0.9;
claim 3: inside [0.9, 1.1]), *contradicted* when it lies wholly on the other side (claim 3:
wholly outside), and *inconclusive* when it straddles. A claim is supported when all its
comparisons are, contradicted when any is, inconclusive otherwise; so is a claim with no data
for a comparison. These rules and bands are the project's reading of the paper's words (it
states no test): docs/fidelity.md. Claim 3 also says how many seeds would let its interval fit
inside the band at the spread observed (:func:`seeds_for_band`).

Before judging a robot domain, the claims ask whether the agents learned it: each compared agent's train
mean over seeds must beat, with 95% confidence, the better of doing nothing and uniform random actions on
the train split (:mod:`bench.results.reference`). A comparison that leans on an agent that did not is
:data:`NOT_JUDGED`, with the reason (:func:`judge_learning`): a policy that learned nothing loses nothing
when the physics changes, and would otherwise read as robust.

Where a run or board has a task on several engines (``pybullet/double_pendulum``,
``mujoco/double_pendulum``, ``dmc/double_pendulum``), :func:`across_engines` puts each claim's
comparisons per engine side by side, with each engine's verdict (labels side by side: no difference between
engines is claimed from them, docs/analysis-plan.md).

A domain the analysis plan does not judge (:data:`bench.results.analysis.NOT_JUDGED_DOMAINS`: dm_control's pendulum,
where no agent balances) reads "not judged" in every claim under these rules too.
"""

from __future__ import annotations

import itertools
import warnings
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from bench.plan.job import MODES
from bench.plan.protocol import DomainProtocol
from bench.results import scoring
from bench.results.analysis import NOT_JUDGED_DOMAINS
from bench.results.reference import DRAWS, floor_level, floor_text, trivial_returns
from domains.nchain import N_STATES

REFERENCE, OTHERS, BASELINE = "clac", ("sac", "mirl"), "sac"
NCHAIN_OPTIMAL = -(N_STATES - 1) / N_STATES  # perfect play: N steps, -1 each but the last
WITHIN = 0.05
SIMILAR = (0.9, 1.1)
RETAINED = 0.9  # claim 2: CLAC "keeps its training performance" when split / train stays above this
BINS = 20
NOT_JUDGED = "not judged"  # a comparison that leans on an agent that did not learn the task (bench.results.reference)
SEEDS_ONLY, SEEDS_AND_DRAWS = "seeds", "seeds and draws"
#: what a comparison's interval resampled: seeds (training quantities; evaluations whose episodes are not at
#: hand), or seeds and the evaluation draws every seed shares (claim 2 from the episodes)
INTERVALS = (SEEDS_ONLY, SEEDS_AND_DRAWS)
STATEMENTS = {
    1: "After the final resample, CLAC recovers near-optimal reward faster than SAC and MIRL.",
    2: "On random and extreme draws CLAC keeps its training performance while SAC and MIRL lose more.",
    3: "CLAC's training performance (area under the training curve) is similar to SAC's.",
}


# --- statistics ------------------------------------------------------------------------------------


def _listed(names: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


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


def claim_verdict(comparisons: list[dict[str, Any]]) -> str:
    """A claim's verdict from its comparisons: :func:`overall` of those judged; ``not judged`` when every
    comparison that has a number leans on an agent that did not learn (:func:`judge_learning`)."""
    judged = [c["verdict"] for c in comparisons if c["verdict"] not in (None, NOT_JUDGED)]
    if not judged and any(c["verdict"] == NOT_JUDGED for c in comparisons):
        return NOT_JUDGED
    return overall(judged)


def learning(seed_scores: dict[str, dict[str, dict[int, float]]], floor: dict[str, float]) -> dict[str, dict[str, Any]]:
    """Whether each compared agent learned the task: its train-split mean over seeds, with a 95% bootstrap
    interval, against the better of the trivial policies' returns on that split (``floor``,
    :func:`bench.results.reference.trivial_returns`). An agent learned when the interval lies wholly above it."""

    best = floor_level(floor)
    out = {}
    for agent in (REFERENCE, *OTHERS):
        train = seed_scores.get(agent, {}).get("train", {})
        if train:
            value, low, high, n = paired_interval(train, None, lambda a, _: float(np.mean(a)))
            out[agent] = {"mean": value, "ci_low": low, "ci_high": high, "n_seeds": n, "learned": bool(low > best)}
    return out


def judge_learning(claim: dict[str, Any], learned: dict[str, dict[str, Any]], floor: dict[str, float]) -> None:
    """Mark ``claim``'s comparisons that lean on an agent that did not learn (a gap: either agent; CLAC's own
    retention: CLAC; claim 3's similarity: both, since one agent learning and the other not is a real
    difference) as :data:`NOT_JUDGED`, with the reason, and note every agent's train mean against the floor."""

    untrained = {a for a, v in learned.items() if not v["learned"]}
    marked = 0
    for c in claim["comparisons"]:
        if c["estimate"] is None or c["verdict"] is None:
            continue
        involved = {REFERENCE} if c["versus"] == REFERENCE else {REFERENCE, c["versus"]}
        lacking = involved & untrained if claim["claim"] == 2 else (involved if involved <= untrained else set())
        if lacking:
            c["verdict"] = NOT_JUDGED
            c["reason"] = f"{_listed(sorted(lacking))} did not learn the task (train mean not above the floor)"
            marked += 1
    agents = "; ".join(
        f"{a} {v['mean']:.4g} [{v['ci_low']:.4g}, {v['ci_high']:.4g}]{'' if v['learned'] else ' (did not learn)'}"
        for a, v in learned.items()
    )
    note = (
        f"Did the agents learn? Each one's train-split mean return over seeds [95% CI] against the floor, the "
        f"better of {floor_text(floor)} on the split's first {DRAWS} draws: {agents}."
    )
    if marked:
        why = (
            "a policy that learned nothing has little to lose when the physics changes"
            if claim["claim"] == 2
            else "two agents that both learned nothing are similar for no reason the claim is about"
        )
        note += f" {marked} comparison{'s' if marked > 1 else ''} leaning on {_listed(sorted(untrained))} "
        note += f"{'are' if marked > 1 else 'is'} not judged: {why}."
    claim["learning"] = {"floor": floor, "agents": learned}
    claim.setdefault("notes", []).insert(0, note)


def _comparison(
    quantity: str,
    other: str,
    estimate: tuple[float, float, float, int],
    verdict: str | None,
    interval: str = SEEDS_ONLY,
) -> dict:
    """One row of a claim; ``verdict`` None for a number reported beside the comparisons, not judged;
    ``interval``: what its bootstrap resampled (:data:`INTERVALS`)."""
    value, low, high, n = (None if isinstance(v, float) and not np.isfinite(v) else v for v in estimate)
    return {
        "quantity": quantity,
        "versus": other,
        "estimate": value,
        "ci_low": low,
        "ci_high": high,
        "n_seeds": n,
        "verdict": verdict,
        "interval": interval,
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
    steps, blocks = plan["steps"], DomainProtocol("nchain", plan).blocks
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


#: ``{agent: {split: {seed: {draw index: return}}}}``: one domain's evaluation episodes in one mode
Draws = dict[str, dict[str, dict[int, dict[int, float | None]]]]


def robot_claim(
    seed_scores: dict[str, dict[str, dict[int, float]]],
    domain: str,
    draws: Draws | None = None,
    floor: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Claim 2 on one domain from each agent's per-seed scores; with ``draws`` (the episodes behind them) each
    interval resamples the draws as well as the seeds (:func:`two_way_interval`); with ``floor`` (what trivial
    policies score on the train split, :mod:`bench.results.reference`) the comparisons leaning on an agent that did
    not beat it are not judged (:func:`judge_learning`)."""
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
            est, over = _with_draws(est, draws, [other, REFERENCE], split, gap_difference(other, split))
            comparisons.append(_comparison(f"{split} gap (other - CLAC)", other, est, side(est[1], est[2]), over))
        kept = paired_interval(ratios.get(REFERENCE, {}), None, lambda a, _: float(np.mean(a)))
        kept, over = _with_draws(kept, draws, [REFERENCE], split, _retention(split))
        verdict = side(kept[1], kept[2], RETAINED)
        comparisons.append(
            _comparison(f"{split} / train of CLAC itself (kept: > {RETAINED})", REFERENCE, kept, verdict, over)
        )
    claim = {"claim": 2, "domain": domain, "statement": STATEMENTS[2], "comparisons": comparisons}
    if floor:
        judge_learning(claim, learning(seed_scores, floor), floor)
    return claim


def gap_difference(other: str, split: str) -> Callable[[dict[tuple[str, str], np.ndarray]], np.ndarray]:
    """``other``'s gap ``train - split`` minus CLAC's, the mean over seeds, from ``[resamples, seeds]`` means."""

    def statistic(m: dict[tuple[str, str], np.ndarray]) -> np.ndarray:
        theirs = m[(other, "train")] - m[(other, split)]
        mine = m[(REFERENCE, "train")] - m[(REFERENCE, split)]
        return (theirs - mine).mean(axis=1)

    return statistic


def _retention(split: str) -> Callable[[dict[tuple[str, str], np.ndarray]], np.ndarray]:
    """CLAC's ``split / train``, the mean over the seeds whose train mean is positive."""

    def statistic(m: dict[tuple[str, str], np.ndarray]) -> np.ndarray:
        train = m[(REFERENCE, "train")]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(train > 0, m[(REFERENCE, split)] / train, np.nan)
        with warnings.catch_warnings():  # a resample of seeds none of which is positive: no value (NaN)
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmean(ratio, axis=1)

    return statistic


def _with_draws(
    estimate: tuple[float, float, float, int],
    draws: Draws | None,
    agents: list[str],
    split: str,
    statistic: Callable[[dict[tuple[str, str], np.ndarray]], np.ndarray],
) -> tuple[tuple[float, float, float, int], str]:
    """``estimate`` with its interval over seeds replaced by one over seeds and draws where the episodes allow,
    and which it is (:data:`INTERVALS`)."""
    if draws is None or estimate[3] < 2:
        return estimate, SEEDS_ONLY
    cells = {(a, sp): draws.get(a, {}).get(sp, {}) for a in agents for sp in ("train", split)}
    interval = two_way_interval(cells, statistic)
    return (estimate, SEEDS_ONLY) if interval is None else ((estimate[0], *interval, estimate[3]), SEEDS_AND_DRAWS)


def two_way_interval(
    cells: dict[tuple[str, str], dict[int, dict[int, float | None]]],
    statistic: Callable[[dict[tuple[str, str], np.ndarray]], np.ndarray],
    reps: int = scoring.BOOTSTRAP_REPS,
    confidence: float = scoring.CONFIDENCE,
) -> tuple[float, float] | None:
    """A percentile bootstrap interval of ``statistic`` resampling seeds and draws together.

    ``cells``: ``{(agent, split): {seed: {draw index: return}}}``. Each resample draws seed indices once
    (the same for every cell: seed s of every agent stays paired) and, for each split, draw indices once
    (the same for every agent and seed: they were all evaluated on that split's one frozen manifest), and
    hands ``statistic`` each cell's ``[resamples, seeds]`` means over the resampled draws. Only the seeds
    every cell has and, per split, the draws every seed of every cell has, enter. None when that leaves
    fewer than two seeds, a split without draws, or a failed episode (no return) among them.
    """
    seeds = sorted(set.intersection(*(set(by_seed) for by_seed in cells.values()))) if cells else []
    if len(seeds) < 2:
        return None
    shared: dict[str, list[int]] = {}
    for (_, split), by_seed in cells.items():
        have = set.intersection(*(set(by_seed[s]) for s in seeds))
        shared[split] = sorted(have if split not in shared else have & set(shared[split]))
    if not all(shared.values()):
        return None
    matrices = {
        key: np.array([[by_seed[s][i] for i in shared[key[1]]] for s in seeds], dtype=float)
        for key, by_seed in cells.items()
        if all(by_seed[s][i] is not None for s in seeds for i in shared[key[1]])
    }
    if len(matrices) < len(cells):
        return None
    splits = sorted(shared)
    seed_idx, by_split = scoring.two_way_resamples(len(seeds), [len(shared[sp]) for sp in splits], reps)
    draw_idx = dict(zip(splits, by_split, strict=True))
    means = {
        key: m[seed_idx[:, :, None], draw_idx[key[1]][:, None, :]].mean(axis=2) for key, m in matrices.items()
    }  # [resamples, seeds]
    low, high = scoring.percentile_interval(statistic(means), confidence)
    return float(low), float(high)


def draws_by_agent(episodes: list[dict[str, Any]], domain: str) -> Draws:
    """A run's evaluation episodes of one domain and mode as :data:`Draws`."""
    out: Draws = defaultdict(lambda: defaultdict(dict))
    for e in episodes:
        if e["domain"] == domain and e["return"] is not None:  # a failed episode: its draw is not shared
            out[e["agent"]][e["split"]].setdefault(e["seed"], {})[e["idx"]] = e["return"]
    return out


def training_areas(curves: list[dict], domain: str, steps: int) -> dict[str, dict[int, float]]:
    """``{agent: {seed: area}}`` of claim 3 from a domain's training curves."""
    by = _by(curves, domain)
    return {agent: {s: training_area(rows, steps) for s, rows in seeds.items()} for agent, seeds in by.items()}


def training_claim(
    curves: list[dict], domain: str, steps: int, learned: tuple[dict, dict] | None = None
) -> dict[str, Any]:
    return training_verdict(training_areas(curves, domain, steps), domain, learned)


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


def training_verdict(
    area: dict[str, dict[int, float]], domain: str, learned: tuple[dict, dict] | None = None
) -> dict[str, Any]:
    """Claim 3 on one domain; ``learned``: ``(learning, floor)`` of the deterministic evaluation
    (:func:`learning`), to leave the similarity of two agents that both did not learn unjudged."""
    est = paired_interval(area.get(REFERENCE, {}), area.get(BASELINE, {}), ratio_of_means)
    verdict = side(est[1], est[2], *SIMILAR)
    comparisons = [_comparison("training area, CLAC / SAC", BASELINE, est, verdict)]
    notes = [f"Seeds for a decision: {seeds_for_band(*est)}."]
    claim = {"claim": 3, "domain": domain, "statement": STATEMENTS[3], "comparisons": comparisons, "notes": notes}
    if learned is not None:
        judge_learning(claim, *learned)
    return claim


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
        judged = [e for e in engines if verdicts[e] != NOT_JUDGED]
        # labels side by side, never read as a difference between engines: that takes a test of the difference
        summary = "each engine's verdict: " + ", ".join(f"{e} {verdicts[e]}" for e in judged)
        if len(judged) < len(engines):
            summary += ("; " if judged else "") + ", ".join(f"{e} not judged" for e in engines if e not in judged)
        summary += " (labels side by side, not a test of a difference between engines)"
        if lacking := _lacking(rows, engines):
            summary += f" ({lacking})"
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


def _judged(cell: dict[str, Any] | None) -> bool:
    return cell is not None and cell["estimate"] is not None


def _lacking(rows: dict[tuple[str, str], dict[str, dict[str, Any]]], engines: list[str]) -> str:
    """The comparisons some engines judge and others lack (an agent with no entry on an engine yet), for the
    summary of verdicts reached over different comparisons: "judged without mirl on mujoco"."""
    judged = [key for key, cells in rows.items() if any(_judged(c) for c in cells.values())]
    out = []
    for engine in engines:
        absent = {key for key in judged if not _judged(rows[key].get(engine))}
        agents = [v for v in dict.fromkeys(v for _, v in judged) if all(k in absent for k in judged if k[1] == v)]
        what = agents + [f"{q} versus {v}" for q, v in judged if (q, v) in absent and v not in agents]
        if what:
            out.append(f"judged without {' or '.join(what)} on {engine}")
    return "; ".join(out)


def cell_text(c: dict[str, Any] | None, claim: int = 0) -> str:
    """One engine's cell of claim ``claim``'s side-by-side table: estimate, interval (†: claim 2's over seeds
    only) and verdict."""
    if c is None:
        return "not run"
    if c["estimate"] is None:  # no seed both agents have (an agent with no entry here): say that, not "inconclusive"
        return f"n/a ({'no seeds' if not c.get('n_seeds') else c['verdict'] or 'no estimate'})"
    return f"{estimate_text({'claim': claim}, c)} {c['verdict'] or '-'}"


def verdict_text(c: dict[str, Any]) -> str:
    """A comparison's verdict cell: the verdict, ``-`` for a number reported beside them, and why one is not
    judged (``not judged (sac did not learn the task ...)``)."""
    return f"{c['verdict']} ({c['reason']})" if c.get("reason") else c["verdict"] or "-"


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
            cells = " | ".join(cell_text(row["by_engine"].get(e), group["claim"]) for e in engines)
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
        if domain == "nchain" and DomainProtocol(domain, plan).blocks > 1:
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
    episodes: dict[str, dict[str, dict[str, dict[str, dict[str, list[float | None]]]]]] | None = None,
    protocol: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The claims from leaderboard entries: ``per_seed[mode][agent][domain][split][seed]`` (evaluation, per
    evaluation mode) and ``training[agent][domain][quantity][seed]`` (:func:`training_summary`), for the
    domains given; ``episodes[mode][agent][domain][split][seed]`` (each draw's return, in manifest order: the
    entries that carry them) lets claim 2's intervals resample the draws too; ``protocol`` (the entries'
    resolved suite) gives the floor each agent must clear to count as having learned (:func:`floors`)."""
    episodes = episodes or {}
    floor_of = floors(protocol, domains)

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
            modes = {mode: per_seed.get(mode, {}) for mode in MODES}
            for mode, by_agent in modes.items():
                scores = {
                    a: {split: ints(seeds) for split, seeds in p[domain].items()}
                    for a, p in by_agent.items()
                    if domain in p
                }
                draws = {
                    a: {sp: {int(s): _returned(r) for s, r in seeds.items()} for sp, seeds in p[domain].items()}
                    for a, p in episodes.get(mode, {}).items()
                    if domain in p
                }
                if scores or mode == "deterministic":
                    out.append({**robot_claim(scores, domain, draws, floor_of.get(domain)), "mode": mode})
            areas = {a: ints(t.get(domain, {}).get("training_area", {})) for a, t in training.items()}
            out.append(training_verdict(areas, domain, _learned_of(out, domain)))
    for claim in out:
        claim.setdefault("mode", "training")
        _unjudged_domain(claim)
        claim["verdict"] = claim_verdict(claim["comparisons"])
    return sorted(out, key=lambda c: (c["claim"], c["domain"], c["mode"]))


def _unjudged_domain(claim: dict[str, Any]) -> None:
    """Every comparison of a claim on a domain that is not judged (:data:`bench.results.analysis.NOT_JUDGED_DOMAINS`)
    reads :data:`NOT_JUDGED`, with the reason."""
    why = NOT_JUDGED_DOMAINS.get(claim["domain"])
    if why is None:
        return
    for c in claim["comparisons"]:
        if c["verdict"] is not None:
            c["verdict"], c["reason"] = NOT_JUDGED, why.removeprefix("not judged: ")


def floors(protocol: dict[str, Any] | None, domains: list[str]) -> dict[str, dict[str, float]]:
    """``{domain: floor}`` of the robot domains among ``domains``: what trivial policies score on each one's
    train split under ``protocol`` (:func:`bench.results.reference.trivial_returns`); none without a protocol that
    says how the episodes are drawn (a run's or an entry's resolved suite)."""
    if not protocol or "eval_seed" not in protocol:
        return {}

    plans = protocol.get("domains", {})
    found = {d: trivial_returns(protocol, d) for d in domains if is_robot(d) and "splits" in plans.get(d, {})}
    # a trivial policy whose every episode failed sets no floor
    return {d: kept for d, floor in found.items() if (kept := {k: v for k, v in floor.items() if np.isfinite(v)})}


def _learned_of(found: list[dict[str, Any]], domain: str) -> tuple[dict, dict] | None:
    """The deterministic evaluation's ``(learning, floor)`` of ``domain`` among the claims ``found`` so far."""
    for claim in found:
        if claim["domain"] == domain and claim.get("mode") == "deterministic" and "learning" in claim:
            return claim["learning"]["agents"], claim["learning"]["floor"]
    return None


def _returned(returns: list[float | None]) -> dict[int, float | None]:
    """An entry's returns in draw order as ``{draw: return}``, without the failed episodes."""
    return {i: r for i, r in enumerate(returns) if r is not None}


def claims(data: dict[str, Any], draws: bool = True) -> list[dict[str, Any]]:
    """Every claim this run can speak to, each ``{"claim", "domain", "statement", "comparisons", "verdict"}``;
    ``draws=False``: claim 2's intervals over seeds only (to set beside results that have no episodes)."""
    resolved = data["info"]["resolved"]
    episodes_of = {m: e for m, e in data["episodes"].items() if e or m == "deterministic"}
    by_mode = {mode: scoring.seed_scores(episodes) for mode, episodes in episodes_of.items()}
    floor_of = floors(resolved, list(resolved["domains"]))
    out = []
    for domain, plan in resolved["domains"].items():
        if domain == "nchain":
            if DomainProtocol(domain, plan).blocks > 1:
                out.append(nchain_claim(data["curves"], plan))
            continue
        if not is_robot(domain):
            continue
        for mode, seed_scores in by_mode.items():  # claim 2 in each evaluation mode the run has
            by_draw = draws_by_agent(episodes_of[mode], domain) if draws else None
            claim = robot_claim(seed_scores.get(domain, {}), domain, by_draw, floor_of.get(domain))
            out.append({**claim, "mode": mode})
        out.append(training_claim(data["curves"], domain, plan["steps"], _learned_of(out, domain)))
    for claim in out:
        claim.setdefault("mode", "training")  # claims 1 and 3 read the training curves, not an evaluation
        _unjudged_domain(claim)
        claim["verdict"] = claim_verdict(claim["comparisons"])
    return sorted(out, key=lambda c: (c["claim"], c["domain"], c["mode"]))


def estimate_text(claim: dict[str, Any], c: dict[str, Any]) -> str:
    """A comparison's ``estimate [low, high]``, marked ``†`` where claim 2's interval is over seeds only."""
    mark = " †" if claim["claim"] == 2 and c.get("interval") == SEEDS_ONLY else ""
    return f"{c['estimate']:.3g} [{c['ci_low']:.3g}, {c['ci_high']:.3g}]{mark}"


#: what the claims' intervals resample, for the pages that show them
INTERVAL_NOTE = (
    "Paired bootstrap, 95% intervals, over seeds and (claim 2) the evaluation draws every seed shares, "
    "or over seeds only where marked †"
)


def markdown(found: list[dict[str, Any]]) -> list[str]:
    lines = ["", "## The paper's claims, computed as the paper states them", ""]
    lines.append(
        f"{INTERVAL_NOTE}; a comparison supports the claim when its interval lies "
        f"wholly on the claimed side (gaps: above 0; CLAC's own split / train: above {RETAINED}; claim 3: inside "
        f"[{SIMILAR[0]}, {SIMILAR[1]}]) and contradicts it when wholly on the other; a claim is supported when every "
        "comparison is, contradicted when any is; a comparison leaning on an agent whose train-split mean does not "
        "beat the better of doing nothing and uniform random actions is not judged. The bands are the project's "
        "reading of the paper (docs/fidelity.md)."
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
            interval = "n/a (no seeds to compare)" if c["estimate"] is None else estimate_text(claim, c)
            lines.append(f"| {c['quantity']} | {c['versus']} | {interval} | {c['n_seeds']} | {verdict_text(c)} |")
        for note in claim.get("notes", []):
            lines += ["", note]
    side_by_side = across_engines(found)
    if side_by_side:
        lines += ["", "### The claims across engines"]
        lines += engines_markdown(side_by_side)
    return lines
