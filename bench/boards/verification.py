"""``bench leaderboard verify``: an entry's episodes re-run from its own policies, and what differs judged by
what the board would print.
"""

from __future__ import annotations

import copy
import hashlib
import json
import random
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import domains
from bench.boards import extensions, schema
from bench.boards.checks import all_finite, entry_problems, read_board, read_policies
from bench.boards.schema import (
    DEFAULT_BY,
    DEFAULT_SAMPLE,
    RETURN_TOLERANCE,
    Entry,
    board_dir,
    carries_policies,
    entry_version,
    ranked,
    summary_cells,
    trust_note,
)
from bench.boards.tables import RANKABLE, board, board_extra, domains_of, markdown, ranking
from bench.results import sweep
from bench.worker import policies

# {(archive digest, protocol digest, domain, seeds): {(mode, split, draw): {seed: return}}}: episodes re-run
# in this process, which the same policies on the same protocol and draw give again (``show`` after ``verify``)
_EPISODES: dict[tuple, dict[tuple[str, str, int], dict[int, float | None]]] = {}


def differed_text(where: str, episodes: list[str]) -> str:
    """What ``verify`` and ``show`` say of an entry that holds with ``episodes`` that came out differently on
    this CPU kind (``where``: :attr:`Rerun.where`), after their count."""
    return (
        f"came out differently on this CPU kind ({where}); with their re-run returns in place the board prints "
        f"every number, rank and claim as before: {'; '.join(episodes[:3])}{'; ...' if len(episodes) > 3 else ''}"
    )


@dataclass(frozen=True)
class Changed:
    """One re-run episode whose return is not the stored one: ``kind`` "episodes" (``at``: its split) or
    "sweeps" (``at``: its sweep point), by mode, domain, seed and draw."""

    kind: str
    mode: str
    domain: str
    at: str
    seed: int
    idx: int
    value: float | None
    stored: float | None

    def __str__(self) -> str:
        draw = "draw" if self.kind == "episodes" else "episode"
        return (
            f"{self.domain}: {self.mode} {self.at} seed {self.seed} {draw} {self.idx}: re-run {self.value}, "
            f"stored {self.stored}"
        )


@dataclass
class Rerun:
    """What re-running an entry's episodes found: the problems (empty: every return matched) and what was run.

    ``strict``: every re-run return must be the stored one (this CPU kind is the one the entry records, or the
    entry records none). Otherwise the episodes that came out differently are kept in ``changes``, and
    :func:`verify` puts their re-run returns in place and requires the board to print the same (:func:`printed`).
    """

    problems: list[str] = field(default_factory=list)
    episodes: int = 0
    worst: float = 0.0  # the largest relative difference of a re-run return that held
    skipped: list[str] = field(default_factory=list)  # domains whose engine this installation lacks
    strict: bool = True
    changes: list[Changed] = field(default_factory=list)  # off the entry's CPU kind: the episodes that differ
    where: str = ""  # off the entry's CPU kind: this CPU kind against the entry's

    @property
    def differed(self) -> list[str]:
        return [str(c) for c in self.changes]

    def mismatched(self, domain: str, what: str, mismatches: list[Changed]) -> None:
        """Record ``mismatches`` (of ``what``: "re-run episodes", "re-run sweep episodes")."""
        if not mismatches:
            return
        if self.strict:
            texts = [str(m).split(": ", 1)[1] for m in mismatches]
            self.problems.append(
                f"{domain}: {len(mismatches)} {what} do not give the stored returns "
                f"({'; '.join(texts[:3])}{'; ...' if len(texts) > 3 else ''})"
            )
        else:
            self.changes += mismatches

    def agrees(self, value: float | None, want: float | None) -> bool:
        """Count one re-run episode; whether its return is the stored one (a failed one must fail again)."""
        self.episodes += 1
        if value is None or want is None:
            return value is None and want is None
        apart = abs(value - want) / max(1.0, abs(want))
        if apart <= RETURN_TOLERANCE:
            self.worst = max(self.worst, apart)
            return True
        return False


def to_the_bit(recorded: str, here: str) -> bool:
    """Whether an entry whose policies were evaluated on CPU kind ``recorded`` must re-run to the bit on ``here``
    (:func:`bench.worker.policies.cpu_kind`): on the same kind, vendor included, or where it records none. An
    entry from before 2026-12-24 records the dispatch level alone (``AVX512``), which does not say how the
    matrix libraries round (they pick other kernels on another vendor's CPU of that level), so it is compared
    as made elsewhere on every machine."""
    return recorded in ("", here)


def rerun(folder: Path, entry: Entry, sample: int | None, rng: random.Random, strict: bool = False) -> Rerun:
    """Re-run ``sample`` random draws of every (domain, mode, split) of each seed (``None``: every draw) from
    the entry's policies, grouped as the run evaluated them, and compare the returns with the stored ones:
    to the bit (within :data:`RETURN_TOLERANCE`) on the entry's CPU kind or with ``strict``; elsewhere a few
    episodes may differ (:class:`Rerun`)."""
    from algos.policy import PolicyError

    here = policies.cpu_kind()
    out = Rerun(strict=strict or to_the_bit(entry.cpu, here))
    if not out.strict:
        out.where = f"{here}; the entry was made on {entry.cpu}"
    try:
        stored_policies = read_policies(folder, entry)
    except ValueError as err:
        out.problems.append(str(err))
        return out
    protocol = entry.protocol
    assert entry.policies is not None

    for domain, groups in sorted(entry.policies.groups.items()):
        try:
            missing_engine = domains.unavailable(domain)
        except ValueError as err:
            out.problems.append(f"{domain}: {err}")
            continue
        if missing_engine is not None:
            out.skipped.append(f"{domain} not re-run here: {missing_engine}")
            continue
        plan = protocol["domains"][domain]
        n = plan["eval_episodes"]
        draws = {
            split: range(n) if sample is None else sorted(rng.sample(range(n), min(sample, n)))
            for split in plan["splits"]
        }
        chosen = {(mode, split, idx) for mode in entry.episodes for split, idxs in draws.items() for idx in idxs}
        have = stored_policies.get(domain, {})
        protocol_key = hashlib.sha256(json.dumps(protocol, sort_keys=True).encode()).hexdigest()
        for group in groups:
            missing = [s for s in group if s not in have]
            if missing:
                out.problems.append(f"{domain}: no policy for seeds {missing} in the archive")
                continue
            # the same policies, protocol and draw give the same episode: re-run each one once per process
            known = _EPISODES.setdefault((entry.policies.sha256, protocol_key, domain, tuple(group)), {})
            todo = chosen - set(known)
            try:
                again = policies.reevaluate(protocol, domain, {s: have[s] for s in group}, todo) if todo else {}
            except (PolicyError, ValueError, RuntimeError, KeyError, TypeError) as err:
                out.problems.append(f"{domain}: its policies do not run ({type(err).__name__}: {err})")
                continue
            for mode, by_split in again.items():
                for split, by_seed in by_split.items():
                    for seed, by_idx in by_seed.items():
                        for idx, value in by_idx.items():
                            known.setdefault((mode, split, idx), {})[seed] = value
            mismatches = []
            for mode, split, idx in sorted(chosen):
                for seed in group:
                    value = known[(mode, split, idx)][seed]
                    want = entry.episodes[mode][domain][split][str(seed)][idx]
                    if not out.agrees(value, want):
                        mismatches.append(Changed("episodes", mode, domain, split, seed, idx, value, want))
            out.mismatched(domain, "re-run episodes", mismatches)
            _rerun_sweeps(entry, domain, group, have, sample, rng, out)
    return out


def _rerun_sweeps(
    entry: Entry,
    domain: str,
    group: list[int],
    have: dict[int, Any],
    sample: int | None,
    rng: random.Random,
    out: Rerun,
) -> None:
    """Re-run ``sample`` of the entry's sweep episodes per mode on ``domain`` (``None``: all) for the seeds of
    ``group`` from its policies, and compare with the stored returns (a failed one must fail again)."""
    from algos.policy import PolicyError

    for mode, by_domain in sorted(entry.sweeps.items()):
        stored = by_domain.get(domain, {})
        keys = sorted(
            (point, idx) for point, by_seed in stored.items() for idx in range(min(map(len, by_seed.values())))
        )
        chosen = keys if sample is None else sorted(rng.sample(keys, min(sample, len(keys))))
        seeds = [s for s in group if any(str(s) in by_seed for by_seed in stored.values())]
        mismatches = []
        for point, idx in chosen:
            pairs = tuple((f"s{s}", s, point) for s in seeds if str(s) in stored[point])
            task = {"domain": domain, "agent": "-", "pairs": pairs, "mode": mode, "idxs": (idx,)}
            try:
                rows = sweep.run_task(task, None, entry.protocol, {f"s{s}": have[s] for s in seeds})
            except (PolicyError, ValueError, RuntimeError, KeyError, TypeError) as err:
                out.problems.append(f"{domain}: its sweep episodes do not run ({type(err).__name__}: {err})")
                return
            for (_, seed, _), row in zip(pairs, rows, strict=True):
                value, want = row["return"], stored[point][str(seed)][idx]
                if not out.agrees(value, want):
                    mismatches.append(Changed("sweeps", mode, domain, point, seed, idx, value, want))
        out.mismatched(domain, "re-run sweep episodes", mismatches)


def with_reruns(entry: Entry, changes: Sequence[Changed]) -> Entry | str:
    """The entry with each changed episode's re-run return in place of the stored one, and every per-seed mean
    and summary recomputed from them; a text saying why not where a re-run episode failed (no return)."""
    if failed := [c for c in changes if c.value is None]:
        return f"{len(failed)} re-run episodes failed where the stored ones have returns ({failed[0]})"
    episodes, sweeps = copy.deepcopy(entry.episodes), copy.deepcopy(entry.sweeps)
    per_seed, scores = copy.deepcopy(entry.per_seed), dict(entry.scores)
    touched: set[tuple[str, str]] = set()
    for c in changes:
        if c.kind == "sweeps":
            sweeps[c.mode][c.domain][c.at][str(c.seed)][c.idx] = c.value
            continue
        returns = episodes[c.mode][c.domain][c.at][str(c.seed)]
        returns[c.idx] = float(c.value)  # type: ignore[arg-type]  # not None: checked above
        per_seed[c.mode][c.domain][c.at][str(c.seed)] = float(np.mean(returns))
        touched.add((c.mode, c.domain))
    for mode, domain in touched:
        scores[mode] = {**scores[mode], domain: summary_cells(per_seed[mode][domain], episodes[mode][domain])}
    return entry.model_copy(update={"episodes": episodes, "sweeps": sweeps, "per_seed": per_seed, "scores": scores})


def printed(suite: str, entries: dict[str, Entry], ties: float = 0.0) -> list[str]:
    """Everything a board of ``entries`` prints that comes from their numbers, as it prints it: its page (every
    table, interval, sweep, claim and verdict, at the board's own rounding), and each domain's order under
    every ranking metric ``--by`` can ask for, within each protocol version as the board ranks them. ``ties``:
    entries whose ranking values lie within it are one tie, in name order (:func:`tables.ranking`)."""
    stored, entries = entries, extensions.pooled(entries)  # as the board shows them: an entry and its extensions
    view = board(suite, entries, DEFAULT_BY, None, not_run=(), ties=ties, **board_extra(suite, entries, stored))
    lines = markdown(view).splitlines()
    version = {n: entry_version(e) or 0 for n, e in entries.items()}
    by_version = {
        v: {n: e for n, e in entries.items() if version[n] == v} for v in sorted(set(version.values()), reverse=True)
    }
    for domain in domains_of(entries):
        splits = sorted({s for e in entries.values() for s in ranked(e)[1].get(domain, {})})
        for v, same in by_version.items():
            for split in splits:
                for stat in RANKABLE:
                    try:
                        order = [n for n, _ in ranking(same, domain, f"{split}.{stat}", ties)]
                    except (KeyError, ValueError):
                        continue
                    lines.append(f"ranked by {split}.{stat} on {domain} (protocol {v}): {', '.join(order)}")
    return lines


#: a number as a board prints it: 9,360.2, -17.2, 0.939, 1.6e-05
_NUMBER = re.compile(r"-?\d{1,3}(?:,\d{3})+(?:\.\d+)?|-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")


def print_tolerance(entries: dict[str, Entry]) -> float:
    """How far a printed number may move off an entry's CPU kind: :data:`RETURN_TOLERANCE` of the largest
    return on the board (one re-run return's own tolerance there; 0.94 on the pendulum boards)."""
    largest = max(
        (
            abs(r)
            for e in entries.values()
            for d in e.episodes.values()
            for s in d.values()
            for b in s.values()
            for rs in b.values()
            for r in rs
            if all_finite(r)
        ),
        default=1.0,
    )
    return RETURN_TOLERANCE * max(1.0, largest)


def _same_line(a: str, b: str, tolerance: float) -> bool:
    """The same words (verdicts, names, ranks' order) and every number within ``tolerance`` of its value, as
    far as the print can tell: two values ``tolerance`` apart print up to one step of their last printed digit
    further apart (-135.46 and -135.54 print -135 and -136), so that step is allowed on top."""
    if _NUMBER.split(a) != _NUMBER.split(b):
        return False
    return all(
        # (1 + 1e-9): 0.525 - 0.524 is 0.0010000000000000009 in binary
        abs(float(x.replace(",", "")) - float(y.replace(",", ""))) <= (tolerance + max(_step(x), _step(y))) * (1 + 1e-9)
        for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b), strict=True)
    )


def _step(printed: str) -> float:
    """The rounding step of a printed number: one unit of its last digit (``-135``: 1; ``0.524``: 0.001;
    ``1.6e-05``: 1e-06; ``9,360.2``: 0.1)."""
    mantissa, _, exponent = printed.replace(",", "").lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def _printed_change(
    suite: str,
    held: dict[str, Entry],
    name: str,
    changes: Sequence[Changed],
    pages: dict[frozenset[str], list[str]] | None = None,
) -> str:
    """``""`` where the board prints the same with the entry's changed episodes at their re-run returns (every
    word, verdict and rank, every number within :func:`print_tolerance`); otherwise what would change.
    ``pages``: the boards already printed from the stored entries, by the names of the entries on them (a
    board's page takes seconds to minutes; every entry that re-ran differently is compared with the same one)."""
    again = with_reruns(held[name], changes)
    if isinstance(again, str):
        return again
    tolerance = print_tolerance(held)
    pages = {} if pages is None else pages
    if (key := frozenset(held)) not in pages:
        # near-ties ranked as ties: a number that moves by less than the tolerance cannot reorder entries
        pages[key] = printed(suite, held, tolerance)
    before, after = pages[key], printed(suite, {**held, name: again}, tolerance)
    moved = [(a, b) for a, b in zip(before, after, strict=False) if not _same_line(a, b, tolerance)]
    if len(before) != len(after) and not moved:
        moved = [(f"a page of {len(before)} lines", f"{len(after)} lines")]
    if not moved:
        return ""
    line, other = moved[0]
    return (
        f"with the re-run returns of its {len(changes)} differing episodes in place, the board would print "
        f"{len(moved)} lines differently beyond the {tolerance:.2g} a printed number may move (first: "
        f"{' '.join(line.split())[:160]!r} would read {' '.join(other.split())[:160]!r})"
    )


@dataclass
class Verification:
    """:func:`verify`'s findings: ``problems`` per entry that does not hold, and for the others that
    hold, ``unverified`` (why their numbers are taken on trust) or ``rerun`` (how many episodes matched)."""

    problems: dict[str, list[str]]
    unverified: dict[str, str]
    rerun: dict[str, int]
    sample: int | None
    sample_seed: int
    skipped: dict[str, list[str]] = field(default_factory=dict)
    entries: dict[str, Entry] = field(default_factory=dict)  # the entries that hold, read once
    worst: dict[str, float] = field(default_factory=dict)  # per rerun entry: its largest relative difference
    # per entry that holds off its CPU kind with a few episodes that came out differently: (where, [episodes])
    differed: dict[str, tuple[str, list[str]]] = field(default_factory=dict)


def verify(
    root: Path,
    suite: str,
    sample: int | None = DEFAULT_SAMPLE,
    sample_seed: int | None = None,
    strict: bool = False,
    on_entry: Callable[[str, int, int], None] | None = None,
) -> Verification:
    """Check every entry of a board: the data checks, then ``sample`` re-run draws per (domain, mode, split)
    of each seed from the entry's policies (``None``: all of them). The draws are chosen at random from
    ``sample_seed`` (a fresh one when ``None``; the result says which, to repeat a check). ``strict``: every
    re-run return must be the stored one even on another CPU kind than the entry's (:class:`Rerun`).
    ``on_entry(name, i, n)`` is called before the i-th of the n entries with policies is re-run (progress)."""
    if sample is not None and sample < 1:
        raise ValueError(f"--sample must be at least 1 draw per split; got {sample}")
    seed = random.SystemRandom().randrange(2**32) if sample_seed is None else sample_seed
    official = schema.official_resolved(suite)
    entries, problems = checked_entries(suite, official, *read_board(root, suite))
    _leave_off(entries, problems, extensions.left_off(entries))  # extensions that cannot add to their bases
    folder = board_dir(root, suite)
    unverified, reran, skipped, worst, differed = {}, {}, {}, {}, {}
    changed: dict[str, Rerun] = {}
    with_policies = [n for n, e in sorted(entries.items()) if carries_policies(e)]
    for name, entry in sorted(entries.items()):
        if not carries_policies(entry):
            unverified[name] = trust_note(entry)
            continue
        if on_entry is not None:
            on_entry(name, with_policies.index(name) + 1, len(with_policies))
        result = rerun(folder, entry, sample, random.Random(f"{seed}/{name}"), strict)
        if result.problems:
            problems[name] = result.problems
        else:
            reran[name], worst[name] = result.episodes, result.worst
            if result.changes:
                changed[name] = result
        if result.skipped:
            skipped[name] = result.skipped
    held = {n: e for n, e in entries.items() if n not in problems}
    pages: dict[frozenset[str], list[str]] = {}
    for name, result in sorted(changed.items()):  # off their CPU kind: the numbers must print the same
        if why := _printed_change(suite, held, name, result.changes, pages):
            problems[name] = [
                f"{why}; {len(result.changes)} of {result.episodes} re-run episodes came out differently on this "
                f"machine ({result.where}): {'; '.join(result.differed[:3])}"
                f"{'; ...' if len(result.changes) > 3 else ''}. Verify on the CPU kind that made it to check every "
                "episode to the bit"
            ]
            del held[name], reran[name], worst[name]
        else:
            differed[name] = (result.where, result.differed)
    for name in (orphans := extensions.left_off(held)):  # a base left off takes its extensions with it
        for found in (reran, worst, differed):
            found.pop(name, None)
    _leave_off(held, problems, orphans)
    return Verification(problems, unverified, reran, sample, seed, skipped, held, worst, differed)


def _leave_off(entries: dict[str, Entry], problems: dict[str, list[str]], found: dict[str, list[str]]) -> None:
    for name, why in found.items():
        problems[name] = why
        entries.pop(name, None)


def checked_entries(
    suite: str, official: dict[str, Any] | None, entries: dict[str, Entry], unreadable: dict[str, str]
) -> tuple[dict[str, Entry], dict[str, list[str]]]:
    """The entries that pass the data checks, and ``{entry: [problems]}`` for the others (those that did
    not parse too)."""
    problems: dict[str, list[str]] = {name: [why] for name, why in unreadable.items()}
    for name, entry in entries.items():
        if found := entry_problems(entry, suite, official):
            problems[name] = found
    return {n: e for n, e in entries.items() if n not in problems}, problems
