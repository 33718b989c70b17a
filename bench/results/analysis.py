"""Claims 2 and 3 under the analysis plan (docs/analysis-plan.md), fixed before the results it judges.

Claim 2, per engine: one **primary** comparison, SAC's extreme gap minus CLAC's in the deterministic mode,
and a **secondary family** of the other seven gap differences (both modes), Holm-corrected. The estimand of
each is the mean over seeds of the per-seed gap difference over paired draws
(``D(b, k, s) = mean_i[(R_b(k, train, i) - R_b(k, s, i)) - (R_clac(k, train, i) - R_clac(k, s, i))]``).
Every estimate has a BCa bootstrap interval over seeds (``scipy.stats.bootstrap``, 20,000 resamples, a fixed
seed), a paired t interval and p-value beside it, and a two-way percentile interval over seeds and paired
draws as a sensitivity; a verdict whose deciding bound lies within 3 Monte-Carlo standard errors of 0 is
reported as inconclusive at the Monte-Carlo margin. Competence (half the achievable return on the train
split, deterministic) is fixed per domain in :data:`COMPETENT_AT`; the estimates are also given on the seeds
at which both compared agents are competent. dm_control's pendulum is not judged (:data:`NOT_JUDGED_DOMAINS`).
Claim 3: the ratio of mean training areas, CLAC / SAC, with its BCa interval, against [0.9, 1.1].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

REFERENCE, OTHERS = "clac", ("sac", "mirl")
PRIMARY = ("sac", "extreme", "deterministic")
MODES, SPLITS = ("deterministic", "stochastic"), ("random", "extreme")
RESAMPLES = 20_000
CONFIDENCE = 0.95
FAMILY_ALPHA = 0.05
MC_REPLICATIONS = 20
MC_MARGIN = 3.0  # a deciding bound within this many Monte-Carlo standard errors of its threshold decides nothing
TWO_WAY_RESAMPLES = 4_000
SIMILAR = (0.9, 1.1)
#: the achievable return of a 1,000-step episode: 9.36 per balanced step on PyBullet and MuJoCo, at most 1 on
#: dm_control (the top of the scale performance profiles normalise by, docs/harness.md "Across domains")
ACHIEVABLE = {"pybullet/double_pendulum": 9360.0, "mujoco/double_pendulum": 9360.0, "dmc/double_pendulum": 1000.0}
#: a seed is competent when its deterministic train-split mean return is at least this: half the achievable return
COMPETENT_AT = {domain: achievable / 2 for domain, achievable in ACHIEVABLE.items()}
NOT_JUDGED_DOMAINS = {
    "dmc/double_pendulum": "not judged: at the paper's budget no agent balances dm_control's pendulum (no episode "
    "above 593 of 1,000 under protocol 1), so there is no performance to keep",
}
SUPPORTED, CONTRADICTED, INCONCLUSIVE, NOT_JUDGED = "supported", "contradicted", "inconclusive", "not judged"
AT_MARGIN = "inconclusive (at the Monte-Carlo margin)"

#: {agent: {mode: {split: {seed: {draw: return}}}}}: one domain's episodes (paired draws)
Episodes = dict[str, dict[str, dict[str, dict[int, dict[int, float]]]]]


# --- intervals -------------------------------------------------------------------------------------


def bca(values: np.ndarray, seed: int = 0, resamples: int = RESAMPLES) -> tuple[float, float]:
    """The BCa bootstrap 95% interval of the mean of ``values`` (one per seed)."""
    if len(values) < 3 or np.ptp(values) == 0:
        return float("nan"), float("nan")
    found = stats.bootstrap(
        (values,), np.mean, n_resamples=resamples, confidence_level=CONFIDENCE, method="BCa",
        random_state=np.random.default_rng(seed), vectorized=True,
    )  # fmt: skip
    return float(found.confidence_interval.low), float(found.confidence_interval.high)


def bca_ratio(a: np.ndarray, b: np.ndarray, seed: int = 0, resamples: int = RESAMPLES) -> tuple[float, float]:
    """The BCa interval of ``mean(a) / mean(b)``, paired by seed."""
    if len(a) < 3:
        return float("nan"), float("nan")

    def ratio(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.mean(x, axis=axis) / np.mean(y, axis=axis)

    found = stats.bootstrap(
        (a, b), ratio, paired=True, n_resamples=resamples, confidence_level=CONFIDENCE, method="BCa",
        random_state=np.random.default_rng(seed), vectorized=True,
    )  # fmt: skip
    return float(found.confidence_interval.low), float(found.confidence_interval.high)


def mc_error(values: np.ndarray, replications: int = MC_REPLICATIONS) -> tuple[float, float]:
    """The Monte-Carlo standard errors of :func:`bca`'s two bounds, from ``replications`` other bootstrap seeds."""
    bounds = np.array([bca(values, seed=1 + r) for r in range(replications)])
    return float(np.std(bounds[:, 0], ddof=1)), float(np.std(bounds[:, 1], ddof=1))


def t_check(values: np.ndarray) -> tuple[float, float, float]:
    """``(low, high, p)``: the t 95% interval of the mean and the two-sided p-value against 0."""
    n = len(values)
    if n < 2 or np.ptp(values) == 0:
        return float("nan"), float("nan"), float("nan")
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1) * np.std(values, ddof=1) / math.sqrt(n)
    mean = float(np.mean(values))
    return mean - half, mean + half, float(stats.ttest_1samp(values, 0.0).pvalue)


def two_way(contrast: np.ndarray, seed: int = 0, resamples: int = TWO_WAY_RESAMPLES) -> tuple[float, float]:
    """The percentile 95% interval of the mean of ``contrast[seed, draw]`` resampling seeds and paired draws (each
    resample's mean from the resampled seeds' and draws' counts: ``c^T C w / (seeds * draws)``)."""
    n_seeds, n_draws = contrast.shape
    if n_seeds < 2 or n_draws < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    seed_counts = rng.multinomial(n_seeds, np.full(n_seeds, 1 / n_seeds), size=resamples)  # [resamples, seeds]
    draw_counts = rng.multinomial(n_draws, np.full(n_draws, 1 / n_draws), size=resamples)  # [resamples, draws]
    means = np.einsum("rs,sr->r", seed_counts, contrast @ draw_counts.T) / (n_seeds * n_draws)
    alpha = (1 - CONFIDENCE) / 2
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


def seeds_to_decide(values: np.ndarray) -> int | None:
    """The seed count at which the t interval's half-width equals the estimate's distance to 0."""
    if len(values) < 2 or float(np.mean(values)) == 0:
        return None
    t = stats.t.ppf(0.5 + CONFIDENCE / 2, len(values) - 1)
    return math.ceil((t * float(np.std(values, ddof=1)) / abs(float(np.mean(values)))) ** 2)


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the given order (NaN stays NaN)."""
    order = sorted((p, i) for i, p in enumerate(pvalues) if np.isfinite(p))
    adjusted = [float("nan")] * len(pvalues)
    running, m = 0.0, len(order)
    for rank, (p, i) in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p))
        adjusted[i] = running
    return adjusted


def wilson(failures: int, n: int) -> tuple[float, float]:
    """The Wilson 95% interval of a proportion."""
    if n == 0:
        return float("nan"), float("nan")
    z = stats.norm.ppf(0.5 + CONFIDENCE / 2)
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


# --- the estimates ---------------------------------------------------------------------------------


def _matrix(by_seed: dict[int, dict[int, float]], seeds: list[int], draws: list[int]) -> np.ndarray:
    return np.array([[by_seed[s][i] for i in draws] for s in seeds], dtype=float)


def contrast(episodes: Episodes, other: str, split: str, mode: str, seeds: list[int]) -> np.ndarray:
    """``[seed, draw]`` of ``(R_other(train) - R_other(split)) - (R_clac(train) - R_clac(split))`` on the paired
    draws every one of those seeds of both agents has."""
    cells = [episodes[a][mode][sp] for a in (other, REFERENCE) for sp in ("train", split)]
    draws = sorted(set.intersection(*(set(c[s]) for c in cells for s in seeds)))
    theirs = _matrix(cells[0], seeds, draws) - _matrix(cells[1], seeds, draws)
    mine = _matrix(cells[2], seeds, draws) - _matrix(cells[3], seeds, draws)
    return theirs - mine


def estimate(matrix: np.ndarray, seed: int = 0, full: bool = True) -> dict[str, Any]:
    """Effect, BCa interval (bootstrap seed ``seed``) and, ``full``, its Monte-Carlo error, the t check and the
    two-way sensitivity of a ``[seed, draw]`` contrast."""
    per_seed = matrix.mean(axis=1)
    low, high = bca(per_seed, seed=seed)
    nan = float("nan")
    mc_low, mc_high = mc_error(per_seed) if full and np.isfinite(low) else (nan, nan)
    t_low, t_high, p = t_check(per_seed)
    w_low, w_high = two_way(matrix, seed=seed) if full else (nan, nan)
    return {
        "estimate": float(per_seed.mean()) if len(per_seed) else None,
        "bca": [low, high],
        "mc_se": [mc_low, mc_high],
        "t": [t_low, t_high],
        "p": p,
        "two_way": [w_low, w_high],
        "n_seeds": int(matrix.shape[0]),
        "n_draws": int(matrix.shape[1]) if matrix.ndim == 2 else 0,
        "seeds_to_decide": seeds_to_decide(per_seed),
    }


def verdict(row: dict[str, Any]) -> str:
    """The primary comparison's label: the BCa interval against 0, inconclusive at the Monte-Carlo margin."""
    (low, high), (mc_low, mc_high) = row["bca"], row["mc_se"]
    if not (np.isfinite(low) and np.isfinite(high)):
        return INCONCLUSIVE
    if low > 0:
        return SUPPORTED if low > MC_MARGIN * mc_low else AT_MARGIN
    if high < 0:
        return CONTRADICTED if -high > MC_MARGIN * mc_high else AT_MARGIN
    return INCONCLUSIVE


def competence(episodes: Episodes, domain: str) -> dict[str, dict[str, Any]]:
    """Per agent: which seeds are competent (deterministic train mean at least :data:`COMPETENT_AT`), the failure
    rate with its Wilson interval."""
    threshold = COMPETENT_AT.get(domain)
    out = {}
    for agent, by_mode in episodes.items():
        train = by_mode.get("deterministic", {}).get("train", {})
        means = {s: float(np.mean(list(d.values()))) for s, d in train.items() if d}
        competent = sorted(s for s, m in means.items() if threshold is not None and m >= threshold)
        failures = len(means) - len(competent)
        out[agent] = {
            "threshold": threshold,
            "competent": competent,
            "seeds": len(means),
            "failure_rate": failures / len(means) if means else float("nan"),
            "failure_ci": list(wilson(failures, len(means))),
        }
    return out


def fallen(episodes: Episodes, domain: str, agent: str, mode: str, split: str) -> dict[str, Any]:
    """Episodes of ``agent`` under half the achievable return, with the draws and seeds they sit on."""
    threshold = COMPETENT_AT.get(domain, float("nan"))
    pairs = [(s, i) for s, d in episodes[agent][mode][split].items() for i, r in d.items() if r < threshold]
    return {
        "episodes": len(pairs),
        "of": sum(len(d) for d in episodes[agent][mode][split].values()),
        "draws": sorted({i for _, i in pairs}),
        "seeds": sorted({s for s, _ in pairs}),
    }


def claim2(episodes: Episodes, domain: str, seed: int = 0) -> dict[str, Any]:
    """Claim 2 on one domain under the plan: every gap difference (the primary first), Holm over the secondary
    family, competence, CLAC's retention, the counts of fallen episodes, and the verdict."""
    agents = [a for a in (REFERENCE, *OTHERS) if a in episodes]
    able = competence(episodes, domain)
    rows = []
    for other in OTHERS:
        if other not in episodes or REFERENCE not in episodes:
            continue
        for mode in MODES:
            if mode not in episodes[other] or mode not in episodes[REFERENCE]:
                continue
            for split in SPLITS:
                seeds = sorted(set(episodes[other][mode]["train"]) & set(episodes[REFERENCE][mode]["train"]))
                row = {"versus": other, "split": split, "mode": mode, "primary": (other, split, mode) == PRIMARY}
                row |= estimate(contrast(episodes, other, split, mode, seeds), seed)
                both = sorted(set(able[other]["competent"]) & set(able[REFERENCE]["competent"]) & set(seeds))
                row["competent"] = (
                    estimate(contrast(episodes, other, split, mode, both), seed, full=False)
                    if len(both) >= 3
                    else {"n_seeds": len(both)}
                )
                rows.append(row)
    secondary = [r for r in rows if not r["primary"]]
    for r, adjusted in zip(secondary, holm([r["p"] for r in secondary]), strict=True):
        r["p_holm"] = adjusted
    primary = next((r for r in rows if r["primary"]), None)
    if primary is not None:
        primary["verdict"] = verdict(primary)
    out = {
        "domain": domain,
        "agents": agents,
        "competence": able,
        "comparisons": rows,
        "retention": _retention(episodes),
        "fallen": {
            a: {f"{m}/{sp}": fallen(episodes, domain, a, m, sp) for m in MODES if m in episodes[a] for sp in SPLITS}
            for a in agents
        },
    }
    out["verdict"], out["why"] = _claim_verdict(domain, primary, secondary, able)
    return out


def _retention(episodes: Episodes) -> dict[str, Any]:
    out = {}
    mine = episodes.get(REFERENCE, {}).get("deterministic", {})
    for split in SPLITS:
        if "train" not in mine or split not in mine:
            continue
        seeds = sorted(s for s in mine["train"] if np.mean(list(mine["train"][s].values())) > 0)
        ratios = np.array(
            [np.mean(list(mine[split][s].values())) / np.mean(list(mine["train"][s].values())) for s in seeds]
        )
        out[split] = {"estimate": float(ratios.mean()) if len(ratios) else None, "bca": list(bca(ratios))}
    return out


def _claim_verdict(
    domain: str, primary: dict[str, Any] | None, secondary: list[dict[str, Any]], able: dict[str, dict[str, Any]]
) -> tuple[str, str]:
    if domain in NOT_JUDGED_DOMAINS:
        return NOT_JUDGED, NOT_JUDGED_DOMAINS[domain]
    if primary is None:
        return INCONCLUSIVE, "no primary comparison (SAC's and CLAC's deterministic episodes) on this domain"
    unable = _unable(able)
    if unable:
        return NOT_JUDGED, f"fewer than half of {' and '.join(unable)}'s seeds are competent"
    against = [r for r in secondary if r.get("p_holm", 1.0) < FAMILY_ALPHA and (r["estimate"] or 0) < 0]
    if primary["verdict"] == CONTRADICTED or against:
        # the reason names each ground that holds: the primary below 0, and the secondary ones against
        reasons = ["the primary comparison lies below 0"] if primary["verdict"] == CONTRADICTED else []
        if against:
            reasons.append(
                "Holm-significant against: " + ", ".join(f"{r['versus']} {r['split']} {r['mode']}" for r in against)
            )
        return CONTRADICTED, "; ".join(reasons)
    if primary["verdict"] == SUPPORTED:
        return SUPPORTED, "the primary comparison lies above 0 and no secondary one is Holm-significant against"
    return INCONCLUSIVE, f"the primary comparison is {primary['verdict']}"


def _unable(able: dict[str, dict[str, Any]], agents: tuple[str, ...] | None = None) -> list[str]:
    """The compared agents fewer than half of whose seeds are competent (the plan's section 6)."""
    return [a for a, v in able.items() if (agents is None or a in agents) and len(v["competent"]) < v["seeds"] / 2]


def claim3(
    area: dict[str, dict[int, float]], domain: str, seed: int = 0, able: dict[str, dict[str, Any]] | None = None
) -> dict[str, Any]:
    """Claim 3 under the plan: CLAC / SAC of the mean training area, its BCa interval, against [0.9, 1.1]; not judged
    where fewer than half of CLAC's or SAC's seeds are competent (``able``: :func:`competence`)."""
    mine, theirs = area.get(REFERENCE, {}), area.get("sac", {})
    seeds = sorted(set(mine) & set(theirs))
    a, b = np.array([mine[s] for s in seeds]), np.array([theirs[s] for s in seeds])
    value = float(a.mean() / b.mean()) if len(seeds) and b.mean() > 0 else float("nan")
    low, high = bca_ratio(a, b, seed) if len(seeds) >= 3 and b.mean() > 0 else (float("nan"), float("nan"))
    unable = _unable(able, (REFERENCE, "sac")) if able else []
    if domain in NOT_JUDGED_DOMAINS or unable:
        label = NOT_JUDGED
    elif not (np.isfinite(low) and np.isfinite(high)):
        label = INCONCLUSIVE
    elif SIMILAR[0] <= low and high <= SIMILAR[1]:
        label = SUPPORTED
    elif high < SIMILAR[0] or low > SIMILAR[1]:
        label = CONTRADICTED
    else:
        label = INCONCLUSIVE
    return {"domain": domain, "estimate": value, "bca": [low, high], "n_seeds": len(seeds), "verdict": label}


# --- from leaderboard entries, and as text -----------------------------------------------------------


def episodes_of(by_agent: dict[str, Any], domain: str) -> Episodes:
    """:data:`Episodes` of one domain from entries (``{agent: Entry}``) that carry every episode's return."""
    out: Episodes = {}
    for agent, entry in by_agent.items():
        for mode, by_domain in entry.episodes.items():
            for split, by_seed in by_domain.get(domain, {}).items():
                cell = out.setdefault(agent, {}).setdefault(mode, {}).setdefault(split, {})
                for seed, returns in by_seed.items():
                    cell[int(seed)] = {i: r for i, r in enumerate(returns) if r is not None}
    return out


def from_entries(by_domain: dict[str, dict[str, Any]], seed: int = 0) -> dict[str, list[dict[str, Any]]]:
    """Claims 2 and 3 under the plan from the entries chosen per domain (``{domain: {agent: Entry}}``); ``seed``: the
    bootstrap's (the plan fixes 0; others show that no verdict rests on it)."""
    found: dict[str, list[dict[str, Any]]] = {"claim2": [], "claim3": []}
    for domain, chosen in by_domain.items():
        if not domain.endswith(("double_pendulum", "/ant")):
            continue
        episodes = episodes_of(chosen, domain)
        able = competence(episodes, domain) if domain in COMPETENT_AT else None
        if REFERENCE in episodes and any(a in episodes for a in OTHERS):
            found["claim2"].append(claim2(episodes, domain, seed))
        area = {
            a: {int(s): v for s, v in e.training.get(domain, {}).get("training_area", {}).items()}
            for a, e in chosen.items()
        }
        if area.get(REFERENCE) and area.get("sac"):
            found["claim3"].append(claim3(area, domain, seed, able))
    return found


def number(value: float | None, error: float | None = None) -> str:
    """``value`` rounded to what its Monte-Carlo error supports (one significant digit of it), else 3 digits."""
    if value is None or not np.isfinite(value):
        return "n/a"
    if error is not None and np.isfinite(error) and error > 0:
        decimals = max(0, -math.floor(math.log10(error)))
        return f"{value:,.{decimals}f}"
    return f"{value:.3g}"


def _interval(pair: list[float], errors: list[float] | None = None) -> str:
    low, high = pair
    e_low, e_high = errors if errors else (None, None)
    return f"[{number(low, e_low)}, {number(high, e_high)}]"


def _threshold(value: float | None) -> str:
    return "a threshold not fixed yet" if value is None else f"{value:,.0f}"


def _draw_list(draws: list[int]) -> str:
    return ", ".join(map(str, draws[:8])) + (f" and {len(draws) - 8} more" if len(draws) > 8 else "")


def markdown(found: dict[str, list[dict[str, Any]]], old: dict[tuple[int, str, str], str] | None = None) -> list[str]:
    """The plan's claims as Markdown: effects and intervals first, labels second; ``old``: the protocol-1 rule's
    verdict per (claim, domain, mode) of the same entries, printed beside the plan's."""
    lines = [
        "",
        "#### Under the analysis plan (docs/analysis-plan.md)",
        "",
        "Per-seed gap difference over draws i (other's train - split minus CLAC's; claim 2 says > 0; draw i of "
        "every split shares its start state under protocol 2 only), "
        f"mean over seeds; BCa 95% bootstrap over seeds ({RESAMPLES:,} resamples) with the Monte-Carlo standard error "
        "of each bound, the paired t interval and p-value, Holm's p over the secondary family, and the two-way "
        "interval over seeds and draws as a sensitivity. Numbers are rounded to their bounds' Monte-Carlo error.",
    ]
    for c in found["claim2"]:
        lines += _claim2_lines(c)
    for c in found["claim3"]:
        lines += [
            "",
            f"**Claim 3, {c['domain']}: {c['verdict']}.** Training area CLAC / SAC {number(c['estimate'])} "
            f"{_interval(c['bca'])} (BCa 95%, {c['n_seeds']} seeds; similar: inside [{SIMILAR[0]}, {SIMILAR[1]}]).",
        ]
    if old:
        lines += ["", "| claim | domain | mode | the protocol-1 rule | the analysis plan |", "|---|---|---|---|---|"]
        plan = {(2, c["domain"]): c["verdict"] for c in found["claim2"]}
        plan |= {(3, c["domain"]): c["verdict"] for c in found["claim3"]}
        for (number_, domain, mode), label in sorted(old.items()):
            if number_ in (2, 3):
                now = plan.get((number_, domain), "-") if number_ == 3 or mode == "deterministic" else "(in the family)"
                lines.append(f"| {number_} | {domain} | {mode} | {label} | {now} |")
    engines = [c for c in found["claim2"] if "/" in c["domain"]]
    if len(engines) > 1:
        effects = "; ".join(
            f"{c['domain']} {number(r['estimate'])} {_interval(r['bca'])} ({c['verdict']})"
            for c in engines
            for r in c["comparisons"]
            if r["primary"]
        )
        lines += [
            "",
            f"Across engines, the primary effect: {effects}. A difference between engines is not tested here, so "
            "none is claimed; dm_control is not judged.",
        ]
    return lines


def _claim2_lines(c: dict[str, Any]) -> list[str]:
    """One domain's claim 2 under the plan: its comparisons' table, the seeds a decision needs, competence,
    CLAC's retention and the extreme episodes that fell (with their draws and seeds)."""
    lines: list[str] = []
    lines += ["", f"**Claim 2, {c['domain']}: {c['verdict']}** ({c['why']}).", ""]
    lines += [
        "| comparison | mode | estimate | BCa 95% | MC s.e. | t 95% (p) | Holm p | seeds x draws: two-way 95% "
        "| competent seeds: estimate [BCa] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in c["comparisons"]:
        error = max(r["mc_se"]) if all(np.isfinite(r["mc_se"])) else None
        name = f"{'**primary** ' if r['primary'] else ''}{r['versus']} - clac, {r['split']} gap"
        holm_p = "primary" if r["primary"] else number(r.get("p_holm"))
        comp = r["competent"]
        competent = (
            f"{number(comp['estimate'], error)} {_interval(comp['bca'])} ({comp['n_seeds']} seeds)"
            if "estimate" in comp
            else f"too few ({comp['n_seeds']} seeds)"
        )
        lines.append(
            f"| {name} | {r['mode']} | {number(r['estimate'], error)} | {_interval(r['bca'], r['mc_se'])} | "
            f"{number(error)} | {_interval(r['t'], [error, error])} ({number(r['p'])}) | {holm_p} | "
            f"{r['n_seeds']} x {r['n_draws']}: {_interval(r['two_way'], [error, error])} | {competent} |"
        )
    primary = next((r for r in c["comparisons"] if r["primary"]), None)
    undecided = (
        c["verdict"] == INCONCLUSIVE and primary is not None and primary.get("verdict") in (INCONCLUSIVE, AT_MARGIN)
    )
    if undecided and primary["seeds_to_decide"]:
        lines += [
            "",
            f"Seeds for a decision: the primary's t interval would clear 0 at about {primary['seeds_to_decide']} "
            f"seeds at this spread and effect (now {primary['n_seeds']}).",
        ]
    able = c["competence"]
    lines += [
        "",
        "Competent seeds (deterministic train mean at least "
        f"{_threshold(next(iter(able.values()))['threshold'])}): "
        + "; ".join(
            f"{a} {len(v['competent'])} of {v['seeds']} (failure rate {v['failure_rate']:.0%}, Wilson 95% "
            f"[{v['failure_ci'][0]:.0%}, {v['failure_ci'][1]:.0%}])"
            for a, v in able.items()
        )
        + ".",
    ]
    if c["retention"]:
        kept = "; ".join(
            f"{sp} / train {number(v['estimate'])} {_interval(v['bca'])}" for sp, v in c["retention"].items()
        )
        lines += ["", f"CLAC's own retention (deterministic, BCa 95%; reported, not judged): {kept}."]
    falls = []
    for agent, by in c["fallen"].items():
        for where, f in by.items():
            if f["episodes"] and where.endswith("extreme"):
                falls.append(
                    f"{agent} {where}: {f['episodes']} of {f['of']} episodes, on {len(f['draws'])} distinct draws "
                    f"({_draw_list(f['draws'])}) and {len(f['seeds'])} seeds"
                )
    if falls:
        lines += ["", "Extreme episodes under half the achievable return: " + "; ".join(falls) + "."]
    return lines
