"""More seeds of an entry: an extension entry, and the one entry a board ranks and judges them as.

The plan's extra seeds (docs/analysis-plan.md, section 9) are trained after the entry they add to, in a run of
their own: ``bench run --first-seed 20 --seeds 40`` trains seeds 20-59 exactly as a run numbered from 0 would
(seed k's initial weights and random streams come from k alone). That run's entry names the entry it adds to
(``bench submit --extends``), and each file stays what it was: one run's entry, verified on its own from its own
policies on the CPU kind that made it. A board pools an entry with its extensions (:func:`pooled`): one row, one
set of claims over all the seeds, named ``base + extension``. Seed k of every agent is paired within each
training run, so the claims pair the pooled entries of agents whose bases share a training run and whose
extensions share one (:attr:`bench.boards.schema.Entry.trained_in` joins the runs).

What an extension must share with its base (:func:`problems`): the agent (name, source, configuration), the
trainer and precision, the suite and the protocol in all but the seeds; its seeds come after the base's.
Members per population and the CPU may differ: they move results at the level of floating point, not the
distribution a seed is drawn from (docs/submitting.md, "More seeds of an entry").
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from bench.boards.schema import SEED_KEYS, Entry, seeds_of, summary_cells


def _without_seeds(protocol: dict[str, Any]) -> dict[str, Any]:
    plans = {d: {k: v for k, v in p.items() if k not in SEED_KEYS} for d, p in protocol.get("domains", {}).items()}
    return {**protocol, "domains": plans}


def problems(name: str, entry: Entry, base: Entry | None) -> list[str]:
    """Why ``entry`` (named ``name``) cannot add its seeds to ``base``, the entry its ``extends`` names (``None``:
    not on the board); empty when it can."""
    if base is None:
        return [f"it extends {entry.extends!r}, which is not on the board (or is left off it)"]
    found = []
    if base.extends:
        found.append(f"it extends {entry.extends!r}, itself an extension (of {base.extends!r}): extend the first entry")
    for what, mine, theirs in (
        ("agent", entry.agent, base.agent),
        ("suite", entry.suite, base.suite),
        ("trainer", entry.trainer, base.trainer),
        ("precision", entry.precision, base.precision),
    ):
        if mine != theirs:
            found.append(f"its {what} is {mine!r}, {entry.extends!r}'s {theirs!r}")
    if _without_seeds(entry.protocol) != _without_seeds(base.protocol):
        found.append(f"its protocol differs from {entry.extends!r}'s in more than its seeds")
    mine_seeds, base_seeds = seeds_of(entry.protocol), seeds_of(base.protocol)
    for domain, (n, first) in sorted(mine_seeds.items()):
        if domain in base_seeds and first < sum(base_seeds[domain]):
            b_n, b_first = base_seeds[domain]
            found.append(
                f"{domain}: its seeds {first}-{first + n - 1} do not come after {entry.extends!r}'s "
                f"{b_first}-{b_first + b_n - 1}"
            )
    if name == entry.extends:
        found.append("it extends itself")
    return found


def base_problems(name: str, entry: Entry, folder: Path) -> list[str]:
    """:func:`problems` of an entry about to be submitted with ``extends``, its base read from the board's folder."""
    path = folder / f"{entry.extends}.json"
    try:
        base = Entry.model_validate_json(path.read_text()) if path.is_file() and not path.is_symlink() else None
    except (OSError, ValidationError) as err:
        return [f"its base {path} does not read as an entry ({type(err).__name__})"]
    return problems(name, entry, base)


def left_off(entries: dict[str, Entry]) -> dict[str, list[str]]:
    """``{extension: [problems]}`` of the board's ``entries`` that cannot add their seeds to their bases."""
    return {
        n: found for n, e in sorted(entries.items()) if e.extends and (found := problems(n, e, entries.get(e.extends)))
    }


def pooled(entries: dict[str, Entry]) -> dict[str, Entry]:
    """The board's entries with each entry and its extensions (those :func:`left_off` does not take) as one,
    named ``base + extension``: every mode's per-seed scores, episodes, training summaries and sweeps of them all,
    its summaries recomputed over all the seeds, ``training_run`` the runs joined by ``+``."""
    bad = left_off(entries)
    out = {n: e for n, e in entries.items() if not e.extends}
    for base_name in sorted(out):
        added = sorted((n, e) for n, e in entries.items() if e.extends == base_name and n not in bad)
        if added:
            name = " + ".join([base_name, *(n for n, _ in added)])
            out[name] = _pool(out.pop(base_name), [e for _, e in added])
    return out


def _merge(into: Any, more: Any) -> None:
    """``more``'s seeds added to ``into``: nested dicts down to the seed level, whose values are not dicts."""
    for key, value in more.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = copy.deepcopy(value)


def _pool(base: Entry, extensions: list[Entry]) -> Entry:
    per_seed, episodes = copy.deepcopy(base.per_seed), copy.deepcopy(base.episodes)
    training, sweeps = copy.deepcopy(base.training), copy.deepcopy(base.sweeps)
    for e in extensions:
        _merge(per_seed, e.per_seed)
        _merge(episodes, e.episodes)
        _merge(training, e.training)
        _merge(sweeps, e.sweeps)
    scores = {
        mode: {d: summary_cells(by_split, episodes.get(mode, {}).get(d)) for d, by_split in by_domain.items()}
        for mode, by_domain in per_seed.items()
    }
    runs = "+".join(dict.fromkeys([base.trained_in, *(e.trained_in for e in extensions)]))
    kinds = {base.cpu, *(e.cpu for e in extensions)}
    machines = "; then ".join(dict.fromkeys([base.machine, *(e.machine for e in extensions)]))
    update = {"per_seed": per_seed, "episodes": episodes, "training": training, "sweeps": sweeps, "scores": scores}
    update |= {"training_run": runs, "cpu": kinds.pop() if len(kinds) == 1 else "", "machine": machines}
    return base.model_copy(update=update)
