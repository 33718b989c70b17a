"""A board as tables: entries ranked per domain under a metric, the sweep tables, and the paper's claims
from the entries of one training run, in Markdown.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.boards import aggregates, schema
from bench.boards.aggregates import entry_choice
from bench.boards.checks import all_finite, floors_of, sweep_curves, sweep_inputs
from bench.boards.schema import (
    DEFAULT_BY,
    MODES,
    RETURN_TOLERANCE,
    Entry,
    carries_policies,
    entry_version,
    ranked,
    trust_note,
)
from bench.results import analysis, breaking, claims, scoring, sweep_report
from bench.results.reference import DRAWS, floor_text
from bench.results.report import PAPER_SUITES
from domains import SPLIT_NAMES

#: what a board ranks by (``--by <split>.<stat>``): the scores, and the worst case and CVaR 10% (robustness)
RANKABLE = ("mean", "iqm", "gap", "std", "worst", "cvar10")


def parse_metric(by: str) -> tuple[str, str]:
    """``(split, statistic)`` of ``--by``; ``ValueError`` (before anything is written) for an unknown one."""
    split, _, stat = by.partition(".")
    if stat not in RANKABLE or not split:
        raise ValueError(f"--by must be <split>.<{'|'.join(RANKABLE)}>, e.g. extreme.iqm or extreme.cvar10; got {by!r}")
    if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_-]*$", split):
        raise ValueError(f"--by {by!r}: {split!r} is not a split name")
    return split, stat


def check_metric(by: str, entries: dict[str, Entry]) -> None:
    """``--by`` names a split some entry has (the built-in ones, or a split of the suite's own); else
    ``ValueError`` naming the splits the board has."""
    split, _ = parse_metric(by)
    have = list(dict.fromkeys(s for e in entries.values() for cells in ranked(e)[1].values() for s in cells))
    if split not in have and (entries or split not in SPLIT_NAMES):
        known = ", ".join(have or SPLIT_NAMES)
        raise ValueError(f"--by {by!r}: unknown split {split!r}; this board's entries have {known}")


def ranking(entries: dict[str, Entry], domain: str, by: str = DEFAULT_BY, ties: float = 0.0) -> list[tuple[str, Entry]]:
    """Entries with scores on ``domain``, best first (highest return; smallest gap or std).

    ``ties`` (``verify``'s comparison of two renders): entries whose values lie within ``ties`` of the first of
    their run are a tie, listed by name, so that a re-run that moves a number by less than the board's print
    tolerance cannot reorder two entries it cannot tell apart. The board itself ranks with ``ties = 0``."""
    split, stat = parse_metric(by)
    scored = [(n, e) for n, e in entries.items() if split in ranked(e)[1].get(domain, {})]
    lower_is_better = stat in ("gap", "std")

    def key(item: tuple[str, Entry]) -> tuple[bool, float, str]:
        value = getattr(ranked(item[1])[1][domain][split], stat)
        if not all_finite(value):  # never reorders the others: a NaN sorts after every number
            return True, 0.0, item[0]
        return False, value if lower_is_better else -value, item[0]

    keyed = sorted(((key(item), item) for item in scored), key=lambda pair: pair[0])
    if ties <= 0:
        return [item for _, item in keyed]
    out: list[tuple[str, Entry]] = []
    group: list[tuple[str, Entry]] = []
    first: tuple[bool, float, str] | None = None
    for k, item in keyed:
        if group and first is not None and not k[0] and not first[0] and abs(k[1] - first[1]) <= ties:
            group.append(item)
            continue
        out += sorted(group, key=lambda it: it[0])
        group, first = [item], k
    return out + sorted(group, key=lambda it: it[0])


def domains_of(entries: dict[str, Entry]) -> list[str]:
    seen: list[str] = []
    for e in entries.values():
        seen += [d for d in ranked(e)[1] if d not in seen]
    return seen


def columns(entries: dict[str, Entry], domain: str) -> tuple[tuple[str, str], ...]:
    """A domain's table columns, ``(split, statistic)``: each split's IQM, each non-train split's gap, and the
    worst case and CVaR 10% of the extreme split (of the last split on a board without one). On the
    shipped boards: train / random / extreme IQM, random / extreme gap, extreme worst and CVaR."""
    known = list(SPLIT_NAMES)  # in the suite's order where an entry states it, else the built-ins first
    for e in entries.values():
        stated = e.protocol.get("domains", {}).get(domain, {}).get("splits") if isinstance(e.protocol, dict) else None
        if isinstance(stated, list) and all(isinstance(x, str) for x in stated):
            known = stated
            break
    found = list(dict.fromkeys(s for e in entries.values() for s in ranked(e)[1].get(domain, {})))
    splits = sorted(found, key=lambda s: (known.index(s) if s in known else len(known), found.index(s)))
    if not splits:
        return ()
    tail = "extreme" if "extreme" in splits else splits[-1]
    return (
        *((s, "iqm") for s in splits),
        *((s, "gap") for s in splits if s != "train"),
        (tail, "worst"),
        (tail, "cvar10"),
    )


#: the columns shown with their 95% bootstrap interval
WITH_CI = {
    "iqm": ("ci_low", "ci_high"),
    "worst": ("worst_ci_low", "worst_ci_high"),
    "cvar10": ("cvar10_ci_low", "cvar10_ci_high"),
}


def cell_value(entry: Entry, domain: str, split: str, stat: str) -> float | None:
    cell = ranked(entry)[1].get(domain, {}).get(split)
    return None if cell is None else getattr(cell, stat)


def _ci(entry: Entry, domain: str, split: str, stat: str) -> str:
    """`` [low, high]``, the 95% interval of a :data:`WITH_CI` column, rounded to what its Monte-Carlo error
    supports (:func:`interval_decimals`); empty for the others or a missing value."""
    cell = ranked(entry)[1].get(domain, {}).get(split)
    if cell is None or stat not in WITH_CI:
        return ""
    low, high = (getattr(cell, k) for k in WITH_CI[stat])
    if low is None or high is None:
        return ""
    decimals = interval_decimals(entry, domain, split, stat)
    return f" [{scoring.rounded(low, decimals)}, {scoring.rounded(high, decimals)}]"


def _seed_order(item: tuple[str, Any]) -> int:
    return int(item[0])


def interval_decimals(entry: Entry, domain: str, split: str, stat: str) -> int:
    """The decimals a board prints a cell's interval at: those of its endpoints' Monte-Carlo standard error
    (:func:`bench.results.scoring.interval_mc_error`, the bootstrap repeated over the entry's per-seed values:
    its seeds' scores for the IQM, their worst returns or CVaR for those), at most one decimal as before."""
    per_seed, _, mode = ranked(entry)
    if stat == "iqm":
        values = [float(v) for _, v in sorted(per_seed.get(domain, {}).get(split, {}).items(), key=_seed_order)]
        statistic = scoring.iqm
    else:
        returns = entry.episodes.get(mode, {}).get(domain, {}).get(split, {})
        tail = np.min if stat == "worst" else scoring.cvar
        values = [float(tail(r)) for _, r in sorted(returns.items(), key=_seed_order) if r]
        statistic = np.mean
    return scoring.error_decimals(scoring.interval_mc_error(values, statistic), finest=1)


def checked_label(entry: Entry) -> str:
    """The board's ``checked`` column: ``re-run`` (its policies give its numbers) or ``on trust``; and the
    evaluation mode when a board ranks it by its stochastic evaluation."""
    label = "re-run" if carries_policies(entry) else "on trust"
    return label if ranked(entry)[2] == "deterministic" else f"{label}, stochastic"


@dataclass(frozen=True)
class BoardRow:
    """One entry's row in a domain's table: what both the Markdown and the HTML page show of it."""

    rank: int
    name: str
    agent: str
    seeds: int
    values: tuple[float | None, ...]  # one per column of its table (Board.columns)
    intervals: tuple[str, ...]  # the 95% CI beside a WITH_CI column, "" elsewhere
    checked: str
    budget: int
    trainer: str
    precision: str
    machine: str  # where it ran: a footnote (Markdown) or a tooltip (HTML), never a table cell


@dataclass(frozen=True)
class Board:
    """What a board page shows, in the order it shows it: one model that :func:`markdown` and :func:`page`
    each write in their own format (a section a page has, the other has too)."""

    suite: str
    by: str
    entries: dict[str, Entry]
    tables: dict[str, tuple[BoardRow, ...]]  # {domain: the verified entries' rows, ranked}
    columns: dict[str, tuple[tuple[str, str], ...]]  # {domain: (split, statistic) of each value column}
    sweeps: dict[str, dict[str, dict[str, Any]]]  # {domain: {parameter: {entry: its 1-D curve}}}, ranked mode
    not_run: tuple[str, ...]
    unverified: tuple[tuple[str, str], ...]  # (entry, why it is taken on trust)
    found_claims: tuple[tuple[str, list[dict[str, Any]]], ...]
    left_out: tuple[tuple[str, str], ...]  # (entry, its problems)
    retention: tuple[tuple[str, str, list[str], list[list[str]]], ...] = ()  # board_retention's tables
    plan: tuple[tuple[str, dict[str, list[dict[str, Any]]]], ...] = ()  # board_plan's: (group, claims 2 and 3)
    floors: dict[str, dict[str, float]] = field(default_factory=dict)  # {robot domain: floor}, beside its ranking
    grids: dict[str, tuple[tuple[str, dict[str, Any]], ...]] = field(default_factory=dict)  # {domain: (entry, 2-D)}
    #: {domain: the rows of entries taken on trust (no policies to re-run)}, ranked apart, under the verified ones
    trusted: dict[str, tuple[BoardRow, ...]] = field(default_factory=dict)
    #: each group's "across domains" section (:func:`bench.boards.aggregates.section`)
    aggregates: tuple[dict[str, Any], ...] = ()

    def rows(self, domain: str) -> tuple[BoardRow, ...]:
        """Every row of ``domain``: the verified table's, then those taken on trust."""
        return self.tables.get(domain, ()) + self.trusted.get(domain, ())


def floor_line(floor: dict[str, float]) -> str:
    """The line under a robot domain's ranking: what a trivial policy scores there (doing nothing scores 310 on
    dm_control's quadruped, so a rank 1 at 394 is read against it)."""
    return (
        f"Floor: {floor_text(floor)} on the train split's first {DRAWS} draws; a train score at or under "
        "the better of them is no sign of learning."
    )


def board(
    suite: str,
    entries: dict[str, Entry],
    by: str,
    left_out: dict[str, list[str]] | None = None,
    not_run: Sequence[str] = (),
    found_claims: Sequence[tuple[str, list[dict[str, Any]]]] = (),
    retention: Sequence[tuple[str, str, list[str], list[list[str]]]] = (),
    plan: Sequence[tuple[str, dict[str, list[dict[str, Any]]]]] = (),
    ties: float = 0.0,
    aggregates: Sequence[dict[str, Any]] = (),
) -> Board:
    tables, trusted, table_columns = {}, {}, {}
    version = {n: entry_version(e) or 0 for n, e in entries.items()}
    several = len(set(version.values())) > 1  # entries of several protocol versions: each version ranked apart
    for domain in domains_of(entries):
        shown = columns(entries, domain)
        # verified entries and those taken on trust in tables of their own, each ranked by itself
        for table, kept in ((tables, True), (trusted, False)):
            subset = {n: e for n, e in entries.items() if carries_policies(e) == kept}
            rows = _rows(subset, domain, by, ties, shown, version if several else None)
            if rows or kept:
                table[domain] = rows
        table_columns[domain] = shown
    swept: dict[str, dict[str, dict[str, Any]]] = {}
    grids: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for name, e in sorted(entries.items()):
        if not e.sweeps:
            continue
        mode = ranked(e)[2]
        for domain, agents in sweep_curves(name, e).get(mode, {}).items():
            for param, curve in agents.get(name, {}).get("1d", {}).items():
                swept.setdefault(domain, {}).setdefault(param, {})[name] = curve
            two_d = sorted(agents.get(name, {}).get("2d", {}).items())
            grids.setdefault(domain, []).extend((name, g) for _, g in two_d)
    floors: dict[str, dict[str, float]] = {}  # under the protocol of the domain's first entry (the board's)
    for domain, rows in tables.items():
        if first := (rows or trusted.get(domain, ())):
            floors |= floors_of(entries[first[0].name], [domain])  # none for the N-chain
    return Board(
        trusted=trusted,
        aggregates=tuple(aggregates),
        floors=floors,
        grids={d: tuple(found) for d, found in grids.items() if found},
        suite=suite,
        by=by,
        entries=entries,
        tables=tables,
        columns=table_columns,
        sweeps=swept,
        not_run=tuple(not_run),
        unverified=tuple(sorted((n, trust_note(e)) for n, e in entries.items() if not carries_policies(e))),
        found_claims=tuple(found_claims),
        left_out=tuple((n, "; ".join(p)) for n, p in sorted((left_out or {}).items())),
        retention=tuple(retention),
        plan=tuple(plan),
    )


def _rows(
    entries: dict[str, Entry],
    domain: str,
    by: str,
    ties: float,
    shown: tuple[tuple[str, str], ...],
    version: dict[str, int] | None,
) -> tuple[BoardRow, ...]:
    """``entries``' rows in ``domain``'s table, ranked by ``by``; with ``version`` (a board of several protocol
    versions) each version ranked apart, the newest first."""
    order = ranking(entries, domain, by, ties)
    if version is not None:  # stable: by metric within each protocol version
        order = sorted(order, key=lambda item: -version[item[0]])
    rows, ranks = [], {}
    for name, e in order:
        key = version[name] if version is not None else 0
        rank = ranks[key] = ranks.get(key, 0) + 1
        scores = ranked(e)[1][domain]
        rows.append(
            BoardRow(
                rank=rank,
                name=name,
                agent=e.agent.name,
                seeds=scores[next(iter(scores))].n_seeds,
                values=tuple(cell_value(e, domain, split, stat) for split, stat in shown),
                intervals=tuple(_ci(e, domain, split, stat) for split, stat in shown),
                checked=checked_label(e)
                + (f"; {protocol_label(key)}" if version is not None else "")
                + (f"; {CONTEXT_VISIBLE}" if domain in schema.context_visible(e.protocol) else ""),
                budget=e.budget.get(domain, 0),
                trainer=e.trainer,
                precision=e.precision,
                machine=e.machine,
            )
        )
    return tuple(rows)


def md(text: object) -> str:
    """User text in a Markdown table cell: HTML escaped, ``|`` and backticks escaped, one line."""
    escaped = html.escape(str(text), quote=False).replace("\\", "\\\\").replace("|", "\\|").replace("`", "\\`")
    escaped = escaped.replace("[", "\\[").replace("]", "\\]").replace("!", "\\!")  # no links or images
    return " ".join(escaped.split())


#: the line a domain shows where every entry is taken on trust
NO_VERIFIED = "No entry here carries policies to re-run: every one is taken on trust (below)."
#: the line over a domain's second table
TRUSTED_NOTE = (
    "Taken on trust (no policies to re-run, so `bench leaderboard verify` cannot check their episodes; ranked "
    "apart from the verified entries above, and no part of the paper's claims):"
)


def _table_lines(shown: tuple[tuple[str, str], ...], rows: tuple[BoardRow, ...], machines: list[str]) -> list[str]:
    """A domain's ranked table in Markdown; ``machines`` numbers the footnotes of the ``ran on`` column."""
    lines = [
        "| rank | entry | agent | seeds | "
        + " | ".join(f"{s} {m}" for s, m in shown)
        + " | budget | trainer | checked | ran on |",
        "|---" * (len(shown) + 8) + "|",
    ]
    for row in rows:
        values = ["n/a" if v is None else f"{v:.2f}{ci}" for v, ci in zip(row.values, row.intervals, strict=True)]
        lines.append(
            f"| {row.rank} | {md(row.name)} | {md(row.agent)} | {row.seeds} | "
            + " | ".join(values)
            + f" | {steps_text(row.budget)} | {row.trainer}, {row.precision} | {row.checked} | "
            f"[{machines.index(row.machine) + 1}] |"
        )
    return lines


def markdown(view: Board) -> str:
    """The board as the README.md of its folder."""

    lines = [
        f"# Leaderboard: {md(view.suite)}",
        "",
        f"Ranked by {view.by} (IQM over seeds with its 95% bootstrap CI; gap = train mean minus split mean; worst "
        "and CVaR 10% per seed (its lowest return, the mean of its lowest 10%), then their mean across seeds with a "
        "95% bootstrap CI; an interval is printed to the leading digit of its Monte-Carlo error, at most one decimal; "
        "n/a: an entry without episodes). Generated by `bench leaderboard show`; verify with "
        "`bench leaderboard verify`.",
        "",
    ]
    if not view.entries:
        lines.append("No entries yet: this board starts empty until a run of the suite's domains is submitted.")
    for domain, rows in view.tables.items():
        trusted = view.trusted.get(domain, ())
        machines = list(dict.fromkeys(row.machine for row in rows + trusted))
        lines += [f"## {md(domain)}", ""]
        lines += _table_lines(view.columns[domain], rows, machines) if rows else [NO_VERIFIED]
        if trusted:
            lines += ["", TRUSTED_NOTE, "", *_table_lines(view.columns[domain], trusted, machines)]
        if domain in view.floors:
            lines += ["", floor_line(view.floors[domain])]
        lines += ["", "Ran on:", ""]
        lines += [f"{k}. {md(m)}" for k, m in enumerate(machines, 1)]
        lines += _sweep_table(view.sweeps.get(domain, {}))
        for name, grid in view.grids.get(domain, ()):  # each entry's 2-D sweeps, as report.md has them
            lines += sweep_report.grid_table(md(domain), md(name), grid)
        for label, _, header, kept in (r for r in view.retention if r[1] == domain):
            lines += sweep_report.kept_lines(md(domain), header, kept, f" (entries {md(label)})")
        traced = [(n, e) for n, e in view.entries.items() if e.traces.get(domain)]
        if traced:
            lines += ["", "Traces (rerun recordings in each entry's run directory, `runs/<suite>-<run_hash>/`):", ""]
            lines += [
                f"- {md(n)} (run {md(e.run_hash)}): " + ", ".join(md(t) for t in e.traces[domain]) for n, e in traced
            ]
        lines.append("")
    for domain in view.not_run:
        lines += [f"## {md(domain)}", "", "Not run: no entry has results for this domain of the suite yet.", ""]
    for found in view.aggregates:
        lines += aggregates.markdown(found, md)
    if view.unverified:
        lines += [
            "## Unverified entries",
            "",
            "These entries carry no policies, so `bench leaderboard verify` cannot re-run their episodes: their "
            "per-seed numbers are taken on trust. They are ranked in a table of their own under each domain's verified "
            "entries, marked `on trust`, and take no part in the paper's claims; a rerun of the suite and a new "
            "submission makes them verifiable.",
            "",
        ]
        lines += [f"- {md(n)}: {md(why)}" for n, why in view.unverified]
        lines.append("")
    plans = dict(view.plan)
    for group, found in view.found_claims:
        block = claims.markdown(found)
        block[1] += f" (entries {md(group)})"
        lines += [*block, ""]
        if group in plans:
            lines += [*analysis.markdown(plans[group], old_verdicts(found)), ""]
    if view.left_out:
        lines += [
            "## Entries left out",
            "",
            "These entries do not verify (`bench leaderboard verify`) and are not ranked:",
            "",
        ]
        lines += [f"- {md(n)}: {md(problems)}" for n, problems in view.left_out]
        lines.append("")
    return "\n".join(lines) + "\n"


def sweep_rows(by_param: dict[str, dict[str, Any]]) -> list[tuple[str, str, str, str, str]]:
    """``(entry, parameter, swept range, breaks below 1, breaks above 1)`` of the entries' 1-D sweeps on one domain."""

    rows = []
    for param, by_entry in sorted(by_param.items()):
        for name, curve in by_entry.items():
            if "breaking" not in curve:
                continue
            lo, hi = curve["points"][0]["factor"], curve["points"][-1]["factor"]
            below, above = (breaking.breaking_text(curve, side) for side in ("below", "above"))
            rows.append((name, param, f"{lo:g} to {hi:g}", below, above))
    return rows


SWEEP_NOTE = (
    "Sweeps (`bench sweep`): the factor at which the mean return falls below half of the entry's nominal return "
    "(the sweep's own 1.0 point, else its train split), below and above 1.0, with a 95% bootstrap CI over seeds "
    "and the sweep's starts"
)


def _sweep_table(by_param: dict[str, dict[str, Any]]) -> list[str]:

    rows = sweep_rows(by_param)
    if not rows:
        return []
    return [
        "",
        f"{SWEEP_NOTE}:",
        "",
        "| entry | parameter | swept | breaks below 1 | breaks above 1 |",
        "|---|---|---|---|---|",
        *(f"| {md(n)} | {md(p)} | {r} | {b} | {a} |" for n, p, r, b, a in rows),
        *sweep_report.under_floor_lines(curves_of(by_param)),
    ]


def curves_of(by_param: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    return [curve for by_entry in by_param.values() for curve in by_entry.values()]


def domains_not_run(official: dict[str, Any] | None, entries: dict[str, Entry]) -> list[str]:
    """The official suite's domains that no entry has results for (a board of per-domain entries)."""
    shown = domains_of(entries)
    return [d for d in (official or {}).get("domains", {}) if d not in shown]


def _one_run_choice(
    by_agent: dict[str, list[tuple[str, Entry]]], domain: str
) -> tuple[dict[str, tuple[str, Entry]], list[str]]:
    """The entries the claims compare on ``domain``: CLAC's (:func:`entry_choice`), and of each other agent the
    choice among its entries from the run that trained CLAC's (seed k of every agent shares its initial weights
    and random streams only within one run: the comparison is paired by seed); with a note per agent that has
    entries on the domain but none from that run."""
    reference = entry_choice(by_agent.get(claims.REFERENCE, []), domain)
    if reference is None:
        return {a: c for a, items in by_agent.items() if (c := entry_choice(items, domain)) is not None}, []
    run = reference[1].trained_in
    chosen, notes = {claims.REFERENCE: reference}, []
    for agent, items in sorted(by_agent.items()):
        if agent == claims.REFERENCE:
            continue
        if (c := entry_choice([(n, e) for n, e in items if e.trained_in == run], domain)) is not None:
            chosen[agent] = c
        elif entry_choice(items, domain) is not None:
            notes.append(
                f"{agent} not compared on {domain}: none of its entries is from run {run}, which trained "
                f"{reference[0]} (the claims pair seed k across agents, so within one training run)"
            )
    return chosen, notes


def same_policies(a: Entry, b: Entry, domain: str) -> bool:
    """Whether two entries' policies on ``domain`` are one: the same archive, or every episode of the domain
    (each mode, split, seed and draw) the same return within :data:`RETURN_TOLERANCE`."""
    if a.policies is not None and b.policies is not None and a.policies.sha256 == b.policies.sha256:
        return True
    pairs = [
        (x, y)
        for mode in MODES
        for split, by_seed in a.episodes.get(mode, {}).get(domain, {}).items()
        for seed, x in by_seed.items()
        if (y := b.episodes.get(mode, {}).get(domain, {}).get(split, {}).get(seed)) is not None
    ]
    return bool(pairs) and all(
        len(x) == len(y) and all(abs(u - v) <= RETURN_TOLERANCE * max(1.0, abs(v)) for u, v in zip(x, y, strict=True))
        for x, y in pairs
    )


def identical_across_agents(by_agent: dict[str, list[tuple[str, Entry]]], domain: str) -> str:
    """``""``, or which entries of different agents carry the same policies on ``domain`` (:func:`same_policies`:
    one agent's results relabelled as another's)."""
    having = [(a, n, e) for a, items in sorted(by_agent.items()) for n, e in items if domain in ranked(e)[1]]
    found = [
        f"{n1} ({a1}) and {n2} ({a2}) carry the same policies"
        for i, (a1, n1, e1) in enumerate(having)
        for a2, n2, e2 in having[i + 1 :]
        if a1 != a2 and same_policies(e1, e2, domain)
    ]
    return "; ".join(found)


def entry_claims(by_agent: dict[str, Entry], domains: list[str], draws: bool = True) -> list[dict[str, Any]]:
    """The paper's claims (:func:`bench.results.claims.from_entries`) from one entry per agent, in every evaluation
    mode the entries have, on ``domains``: what a board page and ``bench compare`` of a board show
    (``draws=False``: claim 2 over seeds only, as :func:`bench.results.claims.claims` has it)."""
    per_seed = {mode: {a: e.seeds(mode) for a, e in by_agent.items() if e.seeds(mode)} for mode in MODES}
    episodes = {
        mode: {a: e.episodes[mode] for a, e in by_agent.items() if draws and mode in e.episodes} for mode in MODES
    }
    training = {a: e.training for a, e in by_agent.items()}
    return claims.from_entries(per_seed, training, domains, episodes, _claims_protocol(by_agent, domains))


def _claims_protocol(by_agent: dict[str, Entry], domains: list[str]) -> dict[str, Any] | None:
    """The resolved suite whose train split sets the claims' floor (:func:`bench.results.claims.floors`): CLAC's entry's
    own protocol where it carries one (schema 2 on), else its suite's official protocol."""
    entry = by_agent.get(claims.REFERENCE) or next(iter(by_agent.values()), None)
    if entry is None:
        return None
    protocol = entry.protocol or schema.official_resolved(entry.suite)
    if protocol is None or not all(d in protocol.get("domains", {}) for d in domains if claims.is_robot(d)):
        return None
    return protocol


def domain_claims(by_domain: dict[str, dict[str, Entry]], draws: bool = True) -> list[dict[str, Any]]:
    """:func:`entry_claims` of each domain from the entries chosen for it (``{domain: {agent: entry}}``; a board
    of per-engine entries chooses per domain), in the order :func:`bench.results.claims.from_entries` gives."""
    found = [c for domain, chosen in by_domain.items() for c in entry_claims(chosen, [domain], draws)]
    return sorted(found, key=lambda c: (c["claim"], c["domain"], c["mode"]))


@dataclass(frozen=True)
class PaperGroup:
    """One (trainer, precision) group of a paper board's built-in agents' entries that carry policies, with the
    entries its claims use on each domain (:func:`entry_choice`)."""

    label: str  # the entries used per agent, the trainer and precision, and the entries not used
    chosen: dict[str, dict[str, tuple[str, Entry]]]  # {domain: {agent: (entry name, entry)}}
    kind: str  # "trainer, precision" (and the protocol version where a board has several)
    version: int = 0  # the suite's protocol version its entries ran (0: not a shipped suite's)

    @property
    def by_domain(self) -> dict[str, dict[str, Entry]]:
        """``{domain: {agent: entry}}``, what :func:`domain_claims` takes."""
        return {d: {a: e for a, (_, e) in by_agent.items()} for d, by_agent in self.chosen.items()}

    def domain_label(self, domain: str) -> str:
        """The entries used on one domain: ``name (agent), ...; trainer, precision``."""
        return ", ".join(f"{n} ({a})" for a, (n, _) in sorted(self.chosen[domain].items())) + f"; {self.kind}"


def paper_groups(suite: str, entries: dict[str, Entry]) -> list[PaperGroup]:
    """On a paper suite's board, one :class:`PaperGroup` per (trainer, precision) that has an entry of CLAC and
    of at least one of SAC and MIRL on some domain (an unverified entry takes no part).

    The entries are chosen domain by domain (:func:`entry_choice`), so a board of per-engine entries (the
    ``cross-sim`` board: one run per engine) is judged on every engine. The label names the entries used, and
    those not used on any domain.
    """
    if suite not in PAPER_SUITES:
        return []
    groups: dict[tuple[int, str, str], dict[str, list[tuple[str, Entry]]]] = {}
    for name, e in sorted(entries.items()):
        if e.agent.name in (claims.REFERENCE, *claims.OTHERS) and carries_policies(e):
            # claims never mix protocol versions, nor agents that saw the factors with agents that did not
            visible = bool(schema.context_visible(e.protocol))
            key = (entry_version(e) or 0, e.trainer, e.precision, visible)
            groups.setdefault(key, {}).setdefault(e.agent.name, []).append((name, e))
    versions = {v for v, _, _, _ in groups}
    out = []
    for (version, trainer, precision, visible), by_agent in sorted(
        groups.items(), key=lambda g: (-g[0][0], g[0][3], g[0][1:3])
    ):
        per_domain: dict[str, dict[str, tuple[str, Entry]]] = {}
        used: dict[str, list[str]] = {a: [] for a in by_agent}
        lacking: dict[str, str] = {}  # a domain with entries but no claims: what it lacks
        withheld: list[str] = []
        for domain in domains_of({n: e for items in by_agent.values() for n, e in items}):
            if copies := identical_across_agents(by_agent, domain):
                withheld.append(
                    f"no claims on {domain}: {copies} (an agent's label is its submitter's word; remove the copy)"
                )
                continue
            chosen, apart = _one_run_choice(by_agent, domain)
            withheld += apart
            if claims.REFERENCE not in chosen or not set(claims.OTHERS) & set(chosen):
                missing = claims.REFERENCE if claims.REFERENCE not in chosen else " or ".join(claims.OTHERS)
                lacking[domain] = f"no {missing} entry on {domain} yet, so no claims there"
                continue
            for a, (n, _) in chosen.items():
                if n not in used[a]:
                    used[a].append(n)
            per_domain[domain] = chosen
        if not per_domain and not withheld:
            continue
        label = ", ".join(f"{' + '.join(names)} ({a})" for a, names in sorted(used.items()) if names)
        kind = f"{trainer}, {precision}" + (f", {protocol_label(version)}" if len(versions) > 1 else "")
        kind += f", {CONTEXT_VISIBLE}" if visible else ""
        label += f"; {kind}"
        # an entry pooled with its extensions trained in several runs (bench.boards.extensions): "run+run"
        runs = sorted(
            {r for chosen in per_domain.values() for _, e in chosen.values() for r in e.trained_in.split("+")}
        )
        if runs:  # the claims pair seed k of every agent within one training run (_one_run_choice)
            label += f"; paired by seed within {'run' if len(runs) == 1 else 'runs'} {', '.join(runs)}"
        notes = []
        for a, items in sorted(by_agent.items()):
            unused = [(n, e) for n, e in items if n not in used[a]]
            alone = [n for n, e in unused if all(d in lacking for d in ranked(e)[1])]
            if alone:  # its domains have no claims: say what they lack
                why = "; ".join(dict.fromkeys(lacking[d] for n, e in unused if n in alone for d in ranked(e)[1]))
                notes.append(f"{', '.join(alone)} also {a}, not used: {why}")
            if chosen_over := [n for n, _ in unused if n not in alone]:
                notes.append(
                    f"{', '.join(chosen_over)} also {a}, not used (the claims take, per domain, the entry with the "
                    "most seeds, then the newest)"
                )
        notes += withheld
        out.append(PaperGroup(label + "".join(f"; {n}" for n in notes), per_domain, kind, version))
    return out


def old_verdicts(found: list[dict[str, Any]]) -> dict[tuple[int, str, str], str]:
    """``{(claim, domain, mode): verdict}`` of the protocol-1 rules (:mod:`bench.results.claims`), beside the plan's."""
    return {(c["claim"], c["domain"], c.get("mode", "training")): c["verdict"] for c in found}


#: how a board marks an entry (and a group of claims) whose agents observed the factors in force (observe_params)
CONTEXT_VISIBLE = "context visible"


def protocol_label(version: int) -> str:
    """How a board names a protocol version of the paper suites."""
    names = {1: "protocol 1 (each split's own draws)", 2: "protocol 2 (paired draws)"}
    return names.get(version, f"protocol {version}")


def board_plan(suite: str, entries: dict[str, Entry]) -> list[tuple[str, dict[str, list[dict[str, Any]]]]]:
    """Claims 2 and 3 under the analysis plan (:mod:`bench.results.analysis`) for each :func:`paper_groups` group."""
    return [(g.label, analysis.from_entries(g.by_domain)) for g in paper_groups(suite, entries)]


def board_claims(suite: str, entries: dict[str, Entry]) -> list[tuple[str, list[dict[str, Any]]]]:
    """The paper's claims of each :func:`paper_groups` group: ``[(label, claims)]``."""
    return [(g.label, domain_claims(g.by_domain)) for g in paper_groups(suite, entries)]


def board_retention(suite: str, entries: dict[str, Entry]) -> list[tuple[str, str, list[str], list[list[str]]]]:
    """For each :func:`paper_groups` group and domain whose chosen entries carry 1-D sweeps of the same factors,
    every agent's retention (:func:`bench.results.breaking.kept`) and its difference with CLAC's, paired by seed and
    start (the entries of one protocol share their seeds' starts), in the mode CLAC's entry is ranked by:
    ``[(entries used there, domain, header, rows)]``, the table of :func:`bench.results.sweep_report.kept_rows`."""

    out = []
    for group in paper_groups(suite, entries):
        for domain, chosen in group.by_domain.items():
            rows: list[dict[str, Any]] = []
            nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
            for agent, e in chosen.items():
                agent_rows, agent_nominal = sweep_inputs(agent, e, domain)
                rows += agent_rows
                nominal |= agent_nominal
            reference = chosen[claims.REFERENCE]
            floors = floors_of(reference, [domain])
            found = breaking.curves(rows, nominal, reference=claims.REFERENCE, floors=floors)
            agents = found.get(ranked(reference)[2], {}).get(domain, {})
            params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
            if len(agents) > 1 and (found := sweep_report.kept_rows(agents, params)) is not None:
                out.append((group.domain_label(domain), domain, *found))
    return out


def steps_text(n: int) -> str:
    """A budget, short: ``50K``, ``1M``, ``4,500``."""
    for unit, size in (("M", 1_000_000), ("K", 1_000)):
        if n >= size and n % size == 0:
            return f"{n // size}{unit}"
    return f"{n:,}"


#: how a board labels the claims of entries that have extensions, judged on those entries' own seeds alone
BEFORE_EXTRA_SEEDS = (
    "; their own seeds, before the extra seeds (kept beside the verdict on the enlarged set: docs/analysis-plan.md, "
    "section 9)"
)


def board_extra(suite: str, entries: dict[str, Entry], stored: dict[str, Entry] | None = None) -> dict[str, Any]:
    """What a board page shows beside its tables, computed once: the claims, retention and the plan's verdicts.

    ``stored``: the board's entries before :func:`bench.boards.extensions.pooled` made ``entries`` of them. Each
    group of claims whose entries have extensions (more seeds) is judged on those entries' own seeds as well,
    labelled :data:`BEFORE_EXTRA_SEEDS`: the plan keeps that verdict beside the one on all the seeds."""
    found_claims, plan = board_claims(suite, entries), board_plan(suite, entries)
    if stored is not None and (extended := {e.extends for e in stored.values() if e.extends}):
        firsts = {n: e for n, e in stored.items() if not e.extends}
        for g in paper_groups(suite, firsts):
            if any(n in extended for by_agent in g.chosen.values() for n, _ in by_agent.values()):
                label = g.label + BEFORE_EXTRA_SEEDS
                found_claims.append((label, domain_claims(g.by_domain)))
                plan.append((label, analysis.from_entries(g.by_domain)))
    return {
        "found_claims": found_claims,
        "retention": board_retention(suite, entries),
        "plan": plan,
        "aggregates": tuple(
            found for kind, chosen in aggregates.groups(entries) if (found := aggregates.section(kind, chosen))
        ),
    }
