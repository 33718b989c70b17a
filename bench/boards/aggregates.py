"""Aggregates across a board's domains, in rliable's manner: the probability that one agent's run beats
another's, averaged over the domains (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice").

An agent's entries are grouped as the claims group them (protocol version, trainer, precision, context seen
or hidden: a group never mixes them), and on each domain the group uses one entry per agent
(:func:`entry_choice`). A pair of agents is compared on each split across the domains both have, leaving out a
domain where neither has a competent seed (deterministic train mean at least
:data:`bench.results.analysis.COMPETENT_AT`: no one learned there, so who "wins" is noise). The estimate is
a summary across domains, not one of the paper's claims: those are judged domain by domain
(docs/analysis-plan.md).

Performance profiles (rliable's run-score distributions) put every domain on one scale: a seed's mean return
as a fraction of the domain's achievable return (:data:`bench.results.analysis.ACHIEVABLE`, the scale the
competence rule uses), so they cover the domains that have one (not the N-chain or Ant), by the same
leaving-out rule.
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

from bench.boards import schema
from bench.boards.schema import Entry, carries_policies, entry_version, ranked
from bench.results import analysis, claims, scoring

#: the splits an aggregate is given on, in this order (those every chosen entry has)
SPLITS = ("train", "random", "extreme")


def seed_count(entry: Entry, domain: str) -> int:
    return sum(len(seeds) for seeds in ranked(entry)[0].get(domain, {}).values())


def entry_choice(items: list[tuple[str, Entry]], domain: str) -> tuple[str, Entry] | None:
    """Of one agent's entries in one group, the one used on ``domain`` (``None`` where none has it).

    The rule (docs/submitting.md), never the file order: of the entries with results on the domain, the most
    seeds there, then the newest submission, then the first name in alphabetical order.
    """
    having = sorted((item for item in items if domain in ranked(item[1])[0]), key=lambda item: item[0])
    having.sort(key=lambda item: item[1].submitted, reverse=True)  # stable: newest first among equal seeds
    having.sort(key=lambda item: seed_count(item[1], domain), reverse=True)
    return having[0] if having else None


def groups(entries: dict[str, Entry]) -> list[tuple[str, dict[str, dict[str, tuple[str, Entry]]]]]:
    """``[(kind, {domain: {agent: (name, entry)}})]``: the verified entries' groups that span at least two
    domains with at least two agents each."""
    by_key: dict[tuple[int, str, str, bool], dict[str, list[tuple[str, Entry]]]] = {}
    for name, e in sorted(entries.items()):
        if carries_policies(e):
            key = (entry_version(e) or 0, e.trainer, e.precision, bool(schema.context_visible(e.protocol)))
            by_key.setdefault(key, {}).setdefault(e.agent.name, []).append((name, e))
    versions = {k[0] for k in by_key}
    out = []
    for (version, trainer, precision, visible), by_agent in sorted(by_key.items(), key=lambda g: (-g[0][0], g[0][1:])):
        chosen: dict[str, dict[str, tuple[str, Entry]]] = {}
        for domain in sorted({d for items in by_agent.values() for _, e in items for d in ranked(e)[1]}):
            found = {a: c for a, items in by_agent.items() if (c := entry_choice(items, domain)) is not None}
            if len(found) >= 2:
                chosen[domain] = found
        if len(chosen) >= 2:
            kind = f"{trainer}, {precision}"
            kind += f", protocol {version}" if len(versions) > 1 else ""
            kind += ", context visible" if visible else ""
            out.append((kind, chosen))
    return out


def _order(agents: set[str]) -> list[str]:
    """CLAC first (the paper's question is about it), then by name."""
    return sorted(agents, key=lambda a: (a != claims.REFERENCE, a))


def _competent(entry: Entry, domain: str) -> bool:
    threshold = analysis.COMPETENT_AT.get(domain)
    train = ranked(entry)[0].get(domain, {}).get("train", {})
    return threshold is None or any(v >= threshold for v in train.values())


def improvement_rows(chosen: dict[str, dict[str, tuple[str, Entry]]]) -> list[dict[str, Any]]:
    """One row per pair of agents: ``{"x", "y", "domains", "left_out", "splits": {split: (p, low, high)}}``."""
    agents = _order({a for found in chosen.values() for a in found})
    rows = []
    for x, y in combinations(agents, 2):
        both = [d for d, found in chosen.items() if x in found and y in found]
        used = [d for d in both if _competent(chosen[d][x][1], d) or _competent(chosen[d][y][1], d)]
        splits = {}
        for split in SPLITS:
            tasks = []
            for d in used:
                xs, ys = (ranked(chosen[d][a][1])[0][d].get(split, {}) for a in (x, y))
                if xs and ys:
                    tasks.append(([xs[s] for s in sorted(xs, key=int)], [ys[s] for s in sorted(ys, key=int)]))
            if len(tasks) == len(used) and len(used) >= 2:
                splits[split] = scoring.aggregate_probability_of_improvement(tasks)
        if splits:
            rows.append({"x": x, "y": y, "domains": used, "left_out": [d for d in both if d not in used],
                         "splits": splits})  # fmt: skip
    return rows


#: the thresholds (fractions of the achievable return) a profile is computed at, and those its table prints
TAUS = tuple(round(0.01 * k, 2) for k in range(101))
TABLE_TAUS = (0.5, 0.75, 0.9, 0.95, 0.99)


def profiles(chosen: dict[str, dict[str, tuple[str, Entry]]]) -> dict[str, Any] | None:
    """Each agent's performance profile per split over the domains with an achievable return where some agent
    of the group has a competent seed: ``{"domains", "left_out", "agents": {agent: {split: (profile, low,
    high)}}}`` at :data:`TAUS`; ``None`` with fewer than two such domains. An agent takes part only where it
    has entries on all of them."""
    scaled = [d for d in sorted(chosen) if d in analysis.ACHIEVABLE]
    used = [d for d in scaled if any(_competent(e, d) for _, e in chosen[d].values())]
    if len(used) < 2:
        return None
    out: dict[str, dict[str, Any]] = {}
    for agent in _order({a for d in used for a in chosen[d]}):
        if not all(agent in chosen[d] for d in used):
            continue
        splits = {}
        for split in SPLITS:
            per_domain = [ranked(chosen[d][agent][1])[0][d].get(split, {}) for d in used]
            if all(per_domain):
                pairs = zip(used, per_domain, strict=True)
                tasks = [[v / analysis.ACHIEVABLE[d] for v in seeds.values()] for d, seeds in pairs]
                splits[split] = scoring.performance_profile(tasks, TAUS)
        if splits:
            out[agent] = splits
    return {"domains": used, "left_out": [d for d in scaled if d not in used], "agents": out} if out else None


NOTE = (
    "P(X > Y): the chance that a seed of X scores above a seed of Y on the same domain (a tie counts half), "
    "over all pairs of their seeds, averaged over the domains with equal weight (rliable's probability of "
    "improvement); 0.5 is no difference. 95% stratified bootstrap interval (each agent's seeds resampled within "
    "each domain, 2,000 resamples). A domain where neither agent has a competent seed (deterministic train "
    "mean at least half the achievable return) is left out: no one learned there. A summary across domains, "
    "not one of the paper's claims (those are judged per domain, docs/analysis-plan.md)."
)
PROFILE_NOTE = (
    "Performance profiles: the fraction of an agent's seeds whose mean return exceeds a fraction tau of the "
    "domain's achievable return (9,360 for the PyBullet and MuJoCo pendulums, 1,000 for dm_control's), "
    "averaged over the domains with equal weight (rliable's run-score distribution), with a 95% stratified "
    "bootstrap interval (each domain's seeds resampled within it, 2,000 resamples); the same domains are left "
    "out as above."
)


def _cell(value: tuple[float, float, float] | None) -> str:
    return "n/a" if value is None else f"{value[0]:.2f} [{value[1]:.2f}, {value[2]:.2f}]"


def section(kind: str, chosen: dict[str, dict[str, tuple[str, Entry]]]) -> dict[str, Any] | None:
    """A group's "across domains" section, computed once for both writers: ``{"kind", "entries", "rows"}``;
    ``None`` where no pair of agents shares two domains someone learned on."""
    rows = improvement_rows(chosen)
    used = sorted({f"{n} ({a})" for found in chosen.values() for a, (n, _) in found.items()})
    return {"kind": kind, "entries": used, "rows": rows, "profiles": profiles(chosen)} if rows else None


def profile_markdown(found: dict[str, Any], md: Any = str) -> list[str]:
    """A section's performance-profile table (empty where it has none): a row per agent and split, a column
    per threshold of :data:`TABLE_TAUS`."""
    profile = found.get("profiles")
    if profile is None:
        return []
    left = ", ".join(f"{d} (no one learned)" for d in profile["left_out"])
    lines = [
        f"{PROFILE_NOTE} Domains: {', '.join(profile['domains'])}" + (f"; left out: {left}." if left else "."),
        "",
        "| agent | split | " + " | ".join(f"above {tau:g}" for tau in TABLE_TAUS) + " |",
        "|---" * (len(TABLE_TAUS) + 2) + "|",
    ]
    for agent, splits in profile["agents"].items():
        for split, values in splits.items():
            cells = " | ".join(_cell(tuple(v[TAUS.index(tau)] for v in values)) for tau in TABLE_TAUS)
            lines.append(f"| {md(agent)} | {split} | {cells} |")
    return [*lines, ""]


def markdown(found: dict[str, Any], md: Any = str) -> list[str]:
    """A :func:`section` in Markdown (``md`` escapes user text: the README's; the page escapes its own)."""
    rows = found["rows"]
    shown = [s for s in SPLITS if any(s in r["splits"] for r in rows)]
    lines = [
        f"## Across domains: probability of improvement ({md(found['kind'])})",
        "",
        f"Entries: {md(', '.join(found['entries']))}. {NOTE}",
        "",
        "| X vs Y | " + " | ".join(f"{s} P(X > Y)" for s in shown) + " | domains | left out |",
        "|---" * (len(shown) + 3) + "|",
    ]
    for r in rows:
        cells = [_cell(r["splits"].get(s)) for s in shown]
        left = ", ".join(f"{d} (no one learned)" for d in r["left_out"]) or "-"
        lines.append(
            f"| {md(r['x'])} vs {md(r['y'])} | " + " | ".join(cells) + f" | {', '.join(r['domains'])} | {left} |"
        )
    return [*lines, "", *profile_markdown(found, md)]
