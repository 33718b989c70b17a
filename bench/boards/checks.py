"""Reading a board: every entry checked as data (schema, protocol, the numbers against their own episodes)
before anything uses it, and its policies read within bounds.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

import domains
from bench.boards import schema
from bench.boards.schema import (
    CPU_KIND,
    LEGACY_ENTRIES,
    MAX_ENTRY_BYTES,
    MODES,
    STATS,
    TOLERANCE,
    Cell,
    Entry,
    as_run_of,
    board_dir,
    entry_version,
    official_for,
    ranked,
    same_domains,
    seed_problem,
    seeds_of,
    source_of,
    suite_hash,
    summarise,
)
from bench.plan.protocol import Protocol
from bench.results import breaking, claims, scoring
from bench.worker import policies


def episode_returns(rows: list[dict[str, Any]], agent: str) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``{domain: {split: {seed: [return by draw]}}}`` of the agent's scored episodes (the store's order)."""
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for e in sorted(
        (e for e in rows if e["agent"] == agent), key=lambda e: (e["domain"], e["split"], e["seed"], e["idx"])
    ):
        out.setdefault(e["domain"], {}).setdefault(e["split"], {}).setdefault(str(e["seed"]), []).append(e["return"])
    return out


def sweep_returns(rows: list[dict[str, Any]], agent: str) -> dict[str, dict[str, dict[str, dict[str, list]]]]:
    """``{mode: {domain: {point: {seed: [return by episode index]}}}}`` of the agent's sweep episodes."""
    out: dict[str, dict[str, dict[str, dict[str, list]]]] = {}
    mine = sorted(
        (r for r in rows if r["agent"] == agent),
        key=lambda r: (r["mode"], r["domain"], r["point"], r["seed"], r["idx"]),
    )
    for r in mine:
        out.setdefault(r["mode"], {}).setdefault(r["domain"], {}).setdefault(r["point"], {}).setdefault(
            str(r["seed"]), []
        ).append(r["return"])
    return out


def sweep_curves(name: str, entry: Entry) -> dict[str, Any]:
    """:func:`bench.results.breaking.curves` of an entry's sweeps (``{mode: {domain: {name: ...}}}``): a curve's
    nominal is its own 1.0 point where it has one, else the entry's train-split episodes (each seed's mean where it
    carries none); a curve whose line is under its domain's floor (:func:`bench.results.breaking.under_floor`) is
    marked, the floor from the entry's protocol (else its suite's official one)."""

    floors = floors_of(entry, sorted({d for by_domain in entry.sweeps.values() for d in by_domain}))
    return breaking.curves(*sweep_inputs(name, entry), floors=floors)


def floors_of(entry: Entry, domains: list[str]) -> dict[str, dict[str, float]]:
    """:func:`bench.results.claims.floors` of ``domains`` under the entry's protocol, else its suite's official one."""
    return claims.floors(entry.protocol or schema.official_resolved(entry.suite), domains)


def sweep_inputs(
    label: str, entry: Entry, only: str | None = None
) -> tuple[list[dict[str, Any]], dict[tuple[str, str, str], dict[int, dict[int, float]]]]:
    """The rows and nominal returns :func:`bench.results.breaking.curves` takes, of an entry's sweeps (on domain
    ``only``, or all), its agent called ``label``."""
    rows = [
        {"mode": mode, "domain": domain, "agent": label, "seed": int(seed), "point": point, "idx": i, "return": value}
        for mode, by_domain in entry.sweeps.items()
        for domain, by_point in by_domain.items()
        if only in (None, domain)
        for point, by_seed in by_point.items()
        for seed, values in by_seed.items()
        for i, value in enumerate(values)
    ]
    nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
    for mode in entry.sweeps:
        for domain, splits in entry.seeds(mode).items():
            if "train" not in splits or only not in (None, domain):
                continue
            episodes = entry.episodes.get(mode, {}).get(domain, {}).get("train", {})
            nominal[(mode, domain, label)] = {
                int(s): (
                    {i: r for i, r in enumerate(episodes[s]) if r is not None} if s in episodes else {0: mean}
                )  # an entry without its episodes: the seed's mean stands alone
                for s, mean in splits["train"].items()
            }
    return rows, nominal


def _sweep_problems(entry: Entry) -> list[str]:
    """An entry's sweeps: known modes and domains, points of the domain's factors, its seeds, numbers or null."""

    found = []
    for mode, by_domain in entry.sweeps.items():
        if mode not in MODES:
            found.append(f"sweeps: unknown evaluation mode {mode!r}")
            continue
        for domain, by_point in by_domain.items():
            seeds = set(next(iter(entry.seeds(mode).get(domain, {}).values()), {}))
            if not seeds:
                found.append(f"sweeps: {mode} {domain} has no results of the entry's to sweep")
                continue
            try:
                factors = {p.name for p in domains.get(domain).parameters if p.kind == "factor"}
            except ValueError as err:
                found.append(f"sweeps: {err}")
                continue
            for point, by_seed in by_point.items():
                try:
                    parsed = json.loads(point)
                    ok = isinstance(parsed, dict) and parsed and set(parsed) <= factors
                    ok = ok and all(all_finite(v) and 0.01 <= v <= 10 for v in parsed.values())
                except ValueError:
                    ok = False
                if not ok:
                    found.append(f"sweeps: {mode} {domain}: {point!r} is not a point of {domain}'s factors")
                    continue
                if not set(by_seed) <= seeds:
                    extra = sorted(set(by_seed) - seeds)
                    found.append(f"sweeps: {mode} {domain} {point}: seeds {extra} have no results")
                bad = [v for values in by_seed.values() for v in values if v is not None and not all_finite(v)]
                if bad or not all(by_seed.values()):
                    found.append(f"sweeps: {mode} {domain} {point}: returns must be finite numbers (null: failed)")
    return found


def policy_groups(resolved: dict[str, Any], agent: str, seeds: Sequence[int]) -> list[list[int]]:
    """The seeds a run of ``resolved`` evaluated together: a population's members (``members_per_job`` at
    a time, in seed order), or each seed on its own on the per-job path (:meth:`bench.plan.suite.Plan.units`)."""
    training = resolved.get("training") or {}
    ordered = sorted(seeds)
    if training.get("trainer", {}).get(agent, "sb3") != "population":
        return [[s] for s in ordered]
    size = training.get("members_per_job") or len(ordered)
    return [ordered[i : i + size] for i in range(0, len(ordered), size)]


def policies_of(
    run_dir: Path, jobs: list[dict[str, Any]], resolved: dict[str, Any], agent: str
) -> tuple[bytes | None, dict[str, Any], str, str]:
    """``(archive, its PolicyArchive fields, "", cpu)`` of the agent's policies in the run, or ``(None, {}, why,
    cpu)`` when the run does not hold every one of them (an older run, or an agent capbench cannot export);
    ``cpu``: the kind that evaluated them (:func:`_evaluated_on`)."""
    from algos.policy import PolicyError

    by_domain: dict[str, dict[int, Any]] = {}
    kinds: set[str | None] = set()
    for job in jobs:
        try:
            found = policies.read_with_kind(run_dir, job["job_id"])
        except (PolicyError, OSError) as err:
            raise ValueError(f"{policies.path_of(run_dir, job['job_id'])}: {err}") from None
        if found is None:
            return None, {}, f"the run has no {policies.FOLDER}/{job['job_id']}.npz", _evaluated_on(kinds)
        by_domain.setdefault(job["domain"], {})[int(job["seed"])] = found[0]
        kinds.add(found[1])
    data = policies.archive(by_domain)
    groups = {d: policy_groups(resolved, agent, list(seeds)) for d, seeds in by_domain.items()}
    info = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data), "groups": groups}
    return data, info, "", _evaluated_on(kinds)


def _evaluated_on(kinds: set[str | None]) -> str:
    """The CPU kind that evaluated an agent's jobs, from what their policy files record; for a run before they
    did (2026-12-18), this machine's (``bench submit`` is meant to run where the run was evaluated); ``""``
    when the jobs were evaluated on several kinds."""
    if kinds <= {None}:
        return policies.cpu_kind()
    kind = str(kinds.pop()) if len(kinds) == 1 else ""
    return kind if CPU_KIND.match(kind) else ""  # a file that says something else says nothing


def traces_of(episodes: list[dict[str, Any]], agent: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for e in episodes:
        if e["agent"] == agent and e["trace"] and e["trace"] not in out.get(e["domain"], []):
            out.setdefault(e["domain"], []).append(e["trace"])
    return out


def read_board(root: Path, suite: str) -> tuple[dict[str, Entry], dict[str, str]]:
    """Every entry of a board that parses, and for each file that does not, why (one bad file breaks nothing else).

    An entry is a regular file (not a link, a folder or a device) of at most ``MAX_ENTRY_BYTES``.
    """
    entries, problems = {}, {}
    folder = board_dir(root, suite)
    if not folder.is_dir():
        raise ValueError(f"no leaderboard for suite {suite!r} under {str(root)!r}")
    for path in sorted(folder.glob("*.json")):
        if path.is_symlink() or not path.is_file():
            problems[path.stem] = "not a regular file (a link, a folder or a device); an entry is a plain JSON file"
            continue
        size = path.stat().st_size
        if size > MAX_ENTRY_BYTES:
            problems[path.stem] = f"too large ({size} bytes; an entry is at most {MAX_ENTRY_BYTES})"
            continue
        try:
            raw = path.read_bytes()
            entry = Entry.model_validate_json(raw)
        except ValidationError as err:
            first = err.errors()[0]
            problems[path.stem] = f"schema: {'.'.join(map(str, first['loc']))}: {first['msg']}"
            continue
        except (OSError, ValueError) as err:
            problems[path.stem] = f"unreadable: {err}"
            continue
        if entry.name != path.stem:
            problems[path.stem] = f"the file is named {path.name} but the entry calls itself {entry.name!r}"
            continue
        if entry.schema_version == 1 and hashlib.sha256(raw).hexdigest() not in LEGACY_ENTRIES:
            problems[path.stem] = (
                "a schema-1 entry (no episodes, no policies: nothing to re-run) is taken only as one of the shipped "
                "ones made before entries carried them (leaderboard.LEGACY_ENTRIES); submit the run again with "
                "`bench submit` for an entry verify can re-run"
            )
            continue
        entries[path.stem] = entry
    return entries, problems


def all_finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def entry_problems(entry: Entry, suite: str, official: dict[str, Any] | None) -> list[str]:
    """Why ``entry`` cannot stand on ``suite``'s board: empty when it holds. ``official`` is
    :func:`official_resolved` of the suite, resolved once by the caller for all its entries.

    The protocol (the checks ``submit`` makes on a run) on an official suite: its suite hash, scale,
    domains, budgets, splits and seeds; on every board: finite numbers, seed counts that agree with
    the per-seed data, and every summary recomputed from the per-seed data.
    """
    found = []
    results, _, _ = ranked(entry)
    official = official_for(entry, suite, official)
    own = official
    if entry.suite != suite:  # another shipped suite's run, on this board for domains it runs alike
        shipped = official is not None and entry.suite in schema.list_suites()
        own = schema.official_resolved(entry.suite, entry_version(entry)) if shipped else None
        why = same_domains(own, official, list(results), suite) if own is not None else "not a shipped suite"
        if why:
            found.append(f"it is an entry of suite {entry.suite!r}, not {suite!r} ({why})")
            own = None
    if official is not None and own is not None:
        found += _official_problems(entry, suite, official, own, results)
    found += _mode_problems(entry)
    bad_training = [
        f"{domain}/{quantity}/seed {seed} = {value}"
        for domain, by_quantity in entry.training.items()
        for quantity, by_seed in by_quantity.items()
        for seed, value in by_seed.items()
        if not all_finite(value)
    ]
    if bad_training:
        found.append(f"its training summary holds non-finite numbers ({', '.join(bad_training[:3])})")
    if (entry.agent.source == "builtin") != ((source := source_of(entry.agent.name)) == "builtin"):
        found.append(f"its agent {entry.agent.name!r} is {source!r}, not {entry.agent.source!r} as the entry says")
    if not results:
        found.append("it has no results")
    if entry.schema_version >= 2:
        found += _schema2_problems(entry)
    elif entry.protocol or entry.episodes or entry.policies is not None or entry.unverified_reason:
        found.append("a schema-1 entry cannot carry a protocol, episodes or policies (those are schema 2)")
    return found + _sweep_problems(entry)


def _official_problems(
    entry: Entry, suite: str, official: dict[str, Any], own: dict[str, Any], results: dict[str, Any]
) -> list[str]:
    """Why an entry is not a run of the official suite (``own``: its own suite's protocol) for the domains it has
    on ``suite``'s board (``official``): suite hash, scale, budgets, splits, seeds, domains, a built-in's config."""
    found: list[str] = []
    mine = [d for d in own["domains"] if d in results]
    expected = suite_hash(as_run_of(own, entry.protocol, mine))
    if entry.suite_hash != expected:
        which = "" if len(mine) == len(own["domains"]) else f" for its domains ({', '.join(mine) or 'none'})"
        found.append(f"suite hash {entry.suite_hash} is not the official {entry.suite!r} suite's{which}: {expected}")
    if not mine:
        found.append(f"it has results for none of the official {suite!r} suite's domains")
    if entry.overrides.get("scale") != 1.0:
        found.append(f"it was run at --scale {entry.overrides.get('scale')}; the board takes full budgets only")
    mine_plans = entry.protocol.get("domains", {})
    if why := seed_problem(seeds_of(entry.protocol), official, entry.extends):
        found.append(why)
    for domain, plan in official["domains"].items():
        if domain not in results:  # a per-domain entry: that domain shows as "not run"
            continue
        if entry.budget.get(domain) != plan["steps"]:
            found.append(f"{domain}: budget {entry.budget.get(domain)} steps, the suite's is {plan['steps']}")
        splits = results[domain]
        if set(splits) != set(plan["splits"]):
            found.append(f"{domain}: splits {sorted(splits)}, the suite's are {sorted(plan['splits'])}")
        # the entry's own seeds (more of them, or past the suite's: seed_problem judged those), else the suite's
        numbers = Protocol(entry.protocol).domain(domain).seed_numbers if domain in mine_plans else range(plan["seeds"])
        seeds = {str(s) for s in numbers}
        for split, per_seed in splits.items():
            if set(per_seed) != seeds:
                found.append(
                    f"{domain}/{split}: {len(per_seed)} seeds ({', '.join(sorted(per_seed)) or 'none'}); "
                    + (
                        f"the suite requires seeds 0-{plan['seeds'] - 1}"
                        if numbers == range(plan["seeds"])
                        else f"its protocol's are {numbers[0]}-{numbers[-1]}"
                    )
                )
    for domain in set(results) - set(official["domains"]):
        found.append(f"{domain}: not a domain of the official {suite!r} suite")
    if entry.agent.source == "builtin" and entry.agent.name in official["agents"]:
        expected_config = official["agents"][entry.agent.name]
        if entry.agent.config != expected_config:
            found.append(
                f"the built-in agent {entry.agent.name!r} ran with {json.dumps(entry.agent.config, sort_keys=True)}"
                f"; the official {suite!r} suite's is {json.dumps(expected_config, sort_keys=True)} (a changed "
                "built-in belongs on a board of its own suite, or under a plug-in name)"
            )
    return found


def _mode_problems(entry: Entry) -> list[str]:
    """Each mode's numbers recomputed from its per-seed data; the stochastic mode on the deterministic's seeds."""
    found: list[str] = []
    deterministic, stochastic = entry.seeds("deterministic"), entry.seeds("stochastic")
    if deterministic or entry.cells("deterministic"):
        found += _data_problems(deterministic, entry.cells("deterministic"), "")
    if stochastic or entry.cells("stochastic"):
        if deterministic and set(stochastic) != set(deterministic):
            found.append("its stochastic evaluation covers other domains than its deterministic one")
        for domain, splits in stochastic.items():
            for split, seeds in splits.items():
                if deterministic and set(seeds) != set(deterministic.get(domain, {}).get(split, {})):
                    found.append(f"stochastic {domain}/{split}: other seeds than its deterministic evaluation")
        found += _data_problems(stochastic, entry.cells("stochastic"), "stochastic ")
    return found


def _schema2_problems(entry: Entry) -> list[str]:
    """Schema 2: the protocol is the one the suite hash names, and every per-seed mean is its episodes' mean."""
    found = []
    protocol = entry.protocol
    try:
        own_hash = suite_hash(protocol)
        plans = protocol["domains"]
        modes = list(Protocol(protocol).eval_modes)
        for d, plan in plans.items():
            if not isinstance(plan["eval_episodes"], int) or not isinstance(plan["splits"], list):
                raise TypeError(f"{d}: eval_episodes and splits")
            if not all(isinstance(plan.get(k, 1), int) for k in ("steps", "blocks")):
                raise TypeError(f"{d}: steps and blocks")
        if not all(isinstance(protocol[k], int) for k in ("checkpoints", "eval_seed")):
            raise TypeError("checkpoints and eval_seed")
    except (KeyError, TypeError, AttributeError) as err:
        return [f"its protocol is malformed ({type(err).__name__}: {err})"]
    if own_hash != entry.suite_hash:
        found.append(f"its protocol hashes to {own_hash}, not its suite hash {entry.suite_hash}")
    for mode, (per_seeds, label) in {
        "deterministic": (entry.seeds("deterministic"), ""),
        "stochastic": (entry.seeds("stochastic"), "stochastic "),
    }.items():
        stored = entry.episodes.get(mode, {})
        if (mode in modes) != bool(per_seeds) or (mode in modes) != bool(stored):
            found.append(f"its protocol's evaluation modes are {modes}, but its {mode} episodes and scores disagree")
            continue
        if mode not in modes:
            continue
        if set(per_seeds) != set(plans) or set(stored) != set(plans):
            found.append(
                f"{label}results cover {sorted(per_seeds)}, episodes {sorted(stored)}; the protocol {sorted(plans)}"
            )
            continue
        for domain, by_split in per_seeds.items():
            n = plans[domain]["eval_episodes"]
            for split, seeds in by_split.items():
                returns = stored.get(domain, {}).get(split, {})
                if set(returns) != set(seeds):
                    found.append(
                        f"{label}{domain}/{split}: episodes for seeds {sorted(returns)}, scores for {sorted(seeds)}"
                    )
                    continue
                for seed, value in seeds.items():
                    values = returns[seed]
                    if len(values) != n or not all(all_finite(v) for v in values):
                        found.append(
                            f"{label}{domain}/{split}/seed {seed}: {len(values)} episodes, not {n} finite returns"
                        )
                    elif not abs(float(np.mean(values)) - value) <= TOLERANCE * max(1.0, abs(value)):
                        found.append(
                            f"{label}{domain}/{split}/seed {seed}: stored mean {value} but its episodes give "
                            f"{float(np.mean(values))}"
                        )
                cell = entry.cells(mode).get(domain, {}).get(split)
                found += _tail_problems(cell, returns, f"{label}{domain}/{split}")
    if entry.policies is not None:
        archive = entry.policies
        if archive.file != f"{entry.name}.policies.npz":
            found.append(f"its policies file is {archive.file!r}, not {entry.name}.policies.npz beside it")
        results, _, _ = ranked(entry)
        for domain in set(results) | set(archive.groups):
            seeds = sorted(int(s) for s in next(iter(results.get(domain, {}).values()), {}))
            grouped = sorted(s for group in archive.groups.get(domain, []) for s in group)
            if grouped != seeds:
                found.append(f"{domain}: policies grouped for seeds {grouped}, results for {seeds}")
    elif source_of(entry.agent.name) == "builtin":
        found.append(
            f"it is an entry of the built-in agent {entry.agent.name!r} without its policies "
            f"({entry.unverified_reason or 'no reason given'}); capbench exports every built-in agent's policies, "
            "so its entry always carries them: submit a run directory that holds its policies/"
        )
    elif not entry.unverified_reason:
        found.append("a schema-2 entry without policies must say why (unverified_reason)")
    return found


def _tail_problems(cell: Cell | None, returns: dict[str, list[float]], where: str) -> list[str]:
    """The cell's worst case and CVaR recomputed from its episodes."""
    if cell is None or not returns or not all(returns.values()):
        return []
    try:
        recomputed = scoring.tail_scores({int(s): v for s, v in returns.items()})
    except (TypeError, ValueError) as err:
        return [f"{where}: its episodes give no worst case ({err})"]
    found = []
    for stat, b in recomputed.items():
        a = getattr(cell, stat)
        if a is None or not all_finite(a) or not abs(a - b) <= TOLERANCE * max(1.0, abs(b)):
            found.append(f"{where}/{stat}: stored {a} but its episodes give {b}")
    return found


def _data_problems(
    per_seeds: dict[str, dict[str, dict[str, float]]], scores: dict[str, dict[str, Cell]], label: str
) -> list[str]:
    """Finite per-seed numbers, and every stored summary recomputed from them."""
    found = []
    if set(scores) != set(per_seeds):
        found.append(f"its {label}scores and per-seed data cover different domains")
    for domain, per_seed in per_seeds.items():
        bad = [
            f"{split}/seed {s} = {v}"
            for split, seeds in per_seed.items()
            for s, v in seeds.items()
            if not all_finite(v)
        ]
        if bad:
            found.append(f"{label}{domain}: non-finite per-seed scores ({', '.join(bad[:4])})")
            continue
        if any(not seeds for seeds in per_seed.values()):
            found.append(f"{label}{domain}: a split without any seed")
            continue
        recomputed = summarise(per_seed)
        stored = scores.get(domain, {})
        for split, cell in recomputed.items():
            if split not in stored:
                found.append(f"{label}{domain}/{split}: no stored score")
                continue
            for stat in STATS:
                a, b = getattr(stored[split], stat), cell[stat]
                if not all_finite(b) and not all_finite(a) and stat == "gap":
                    continue  # no train split to measure a gap from: NaN on both sides
                if not all_finite(a):
                    found.append(f"{label}{domain}/{split}/{stat}: stored {a}, not a finite number")
                elif not abs(a - b) <= TOLERANCE * max(1.0, abs(b)):
                    found.append(f"{label}{domain}/{split}/{stat}: stored {a} but the per-seed data give {b}")
        for split in set(stored) - set(recomputed):
            found.append(f"{label}{domain}/{split}: a score without per-seed data")
    return found


def read_policies(folder: Path, entry: Entry) -> dict[str, dict[int, Any]]:
    """The entry's policies from ``folder/<name>.policies.npz``, checked against the entry's digest;
    ``ValueError`` saying what is wrong (missing, a link, too large, edited, not an archive)."""
    from algos.policy import PolicyError

    assert entry.policies is not None
    path = folder / entry.policies.file
    if path.is_symlink() or not path.is_file():
        raise ValueError(f"its policies file {path.name} is missing or not a regular file")
    size = path.stat().st_size
    if size != entry.policies.bytes or size > policies.MAX_ARCHIVE_BYTES:
        raise ValueError(f"its policies file {path.name} has {size} bytes; the entry says {entry.policies.bytes}")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != entry.policies.sha256:
        raise ValueError(f"its policies file {path.name} does not match the entry's digest (edited or replaced)")
    try:
        return policies.unarchive(data)
    except PolicyError as err:
        raise ValueError(f"its policies file {path.name}: {err}") from None
