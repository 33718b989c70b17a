"""Submitting a run: its entry built from the run's store and policies, checked, and written to the board;
and an entry materialised back into a run directory (what ``bench sweep ENTRY`` and ``bench reevaluate`` use).
"""

from __future__ import annotations

import json
import os
import socket
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pydantic import ValidationError

import domains
from bench import safefs
from bench.boards import extensions, schema
from bench.boards.checks import entry_problems, episode_returns, policies_of, read_policies, sweep_returns, traces_of
from bench.boards.schema import (
    NAME,
    SOURCE_ENTRY,
    AgentInfo,
    Entry,
    PolicyArchive,
    as_run_of,
    board_dir,
    carries_policies,
    protocol_of,
    same_domains,
    seed_problem,
    seeds_of,
    source_of,
    suite_hash,
    summarise,
    trust_note,
)
from bench.plan.job import DEFAULT_PRECISION, Job
from bench.plan.protocol import Protocol
from bench.plan.suite import job_id_of
from bench.results import claims, scoring
from bench.results.report import load
from bench.run.store import Store
from bench.worker import policies as policy_files


def submit(
    run_dir: Path,
    name: str,
    *,
    agent: str | None = None,
    description: str = "",
    root: Path = Path("leaderboards"),
    replace: bool = False,
    machine: str | None = None,
    board: str | None = None,
    extends: str = "",
) -> Path:
    """Validate a finished run and write its entry; ``ValueError`` saying why if it cannot be one.

    ``board``: another official suite's board (default: the run's own suite's), which takes the run when each of
    its domains has there exactly the protocol it ran (:func:`same_domains`): the PyBullet pendulum of a
    ``paper`` run on the ``cross-sim`` board beside the other engines. The entry keeps its own suite.

    ``extends``: the board's entry that a run of more seeds (``bench run --first-seed``) adds to; the two must
    agree in all but their seeds (:func:`bench.boards.extensions.problems`)."""
    if not NAME.match(name):
        raise ValueError(f"entry name {name!r} must be lowercase letters, digits, '.', '_' or '-' (at most 64)")
    data = load(run_dir)
    info, jobs = data["info"], data["jobs"]
    resolved = info["resolved"]
    agents = list(resolved["agents"])
    agent = _chosen_agent(agents, agent)
    mine = [j for j in jobs if j["agent"] == agent]
    _check_finished(data, mine, agent)
    suite = info["suite"]
    official = schema.official_resolved(suite)
    if official is not None:
        _check_official(suite, official, resolved, extends)
    shown_on = suite if board is None else board
    target = _target(root, name, replace, suite, shown_on, official, resolved)

    trainer = resolved.get("training", {}).get("trainer", {}).get(agent, "sb3")

    per_seed, episodes = _scored(data, agent)
    archive, archive_info, why_not, cpu = policies_of(run_dir, mine, resolved, agent)
    target_archive = board_dir(root, shown_on) / f"{name}.policies.npz"
    entry = Entry(
        name=name,
        description=description,
        suite=suite,
        suite_hash=suite_hash(resolved),
        run_hash=info["run_hash"],
        overrides={"scale": resolved["scale"], "domains": list(resolved["domains"]), "agents": agents},
        agent=AgentInfo(name=agent, source=source_of(agent), config=resolved["agents"][agent]),
        versions=info["versions"],
        machine=machine or f"{socket.gethostname()}: {os.cpu_count() or 1} cores",
        trainer=trainer,
        precision=resolved["training"]["precision"] if trainer == "population" else DEFAULT_PRECISION,
        budget={d: p["steps"] for d, p in resolved["domains"].items()},
        submitted=datetime.now(UTC).isoformat(timespec="seconds"),
        per_seed=per_seed,
        scores={m: {d: summarise(p, episodes[m].get(d)) for d, p in seeds.items()} for m, seeds in per_seed.items()},
        traces=traces_of(data["episodes"]["deterministic"], agent),
        training=_training_of(run_dir, data["curves"], resolved, agent),
        protocol=protocol_of(resolved),
        episodes=episodes,
        policies=None if archive is None else PolicyArchive(file=target_archive.name, **archive_info),
        unverified_reason=why_not,
        sweeps=sweep_returns(data.get("sweep_episodes", []), agent),
        cpu=cpu,
        training_run=_training_run(run_dir),
        extends=extends,
    )
    problems = entry_problems(entry, shown_on, schema.official_resolved(shown_on) if shown_on != suite else official)
    if extends:
        problems += extensions.base_problems(name, entry, board_dir(root, shown_on))
    if problems:
        raise ValueError(f"the run cannot be an entry of the {shown_on!r} board: " + "; ".join(problems))
    target.parent.mkdir(parents=True, exist_ok=True)
    if archive is not None:
        safefs.write_bytes(target_archive, archive)
    elif target_archive.exists() or target_archive.is_symlink():
        target_archive.unlink()  # --replace: an older entry's policies must not pass for this one's
    safefs.write_text(target, entry.model_dump_json(indent=2) + "\n")
    return target


def _chosen_agent(agents: list[str], agent: str | None) -> str:
    """The run's agent an entry is of: the one named, or the run's only one."""
    if agent is None:
        if len(agents) != 1:
            raise ValueError(f"the run has agents {', '.join(agents)}: choose one with --agent")
        agent = agents[0]
    if agent not in agents:
        raise ValueError(f"agent {agent!r} is not in this run; it has: {', '.join(agents)}")
    return agent


def _check_finished(data: dict[str, Any], mine: list[dict[str, Any]], agent: str) -> None:
    """Every job of the agent done, and none of its evaluation episodes failed."""
    unfinished = [j["job_id"] for j in mine if j["status"] != "done"]
    if unfinished:
        raise ValueError(
            f"the run is unfinished: {len(unfinished)} of {len(mine)} jobs of {agent!r} are not done "
            f"({', '.join(unfinished[:5])}{'...' if len(unfinished) > 5 else ''}); rerun `bench run` to finish it"
        )
    broken = [e for e in data["failed_episodes"] if e["agent"] == agent]
    if broken:
        first = broken[0]
        raise ValueError(
            f"{len(broken)} evaluation episodes of {agent!r} failed (e.g. {first['job_id']} / {first['split']} "
            f"#{first['idx']}: {first['reason']}); a run with failed episodes cannot be ranked fairly"
        )


def _check_official(suite: str, official: dict[str, Any], resolved: dict[str, Any], extends: str = "") -> None:
    """A run on a shipped suite's board: full budget, the suite's domains and seeds, its protocol (suite hash)."""
    if resolved["scale"] != 1.0:
        raise ValueError(
            f"the run is scaled (--scale {resolved['scale']:g}); the official {suite!r} board takes "
            "full-budget runs only"
        )
    foreign = [d for d in resolved["domains"] if d not in official["domains"]]
    if foreign:
        raise ValueError(f"{', '.join(foreign)}: not a domain of the official {suite!r} suite")
    if why := seed_problem(seeds_of(resolved), official, extends):
        raise ValueError(why)
    expected = suite_hash(as_run_of(official, resolved, resolved["domains"]))
    if suite_hash(resolved) != expected:
        raise ValueError(
            f"the run is not the official {suite!r} suite (its domains, budgets or evaluation differ: suite hash "
            f"{suite_hash(resolved)} vs {expected}); submit to a board of its own name"
        )


def _target(
    root: Path,
    name: str,
    replace: bool,
    suite: str,
    shown_on: str,
    official: dict[str, Any] | None,
    resolved: dict[str, Any],
) -> Path:
    """The entry's file on the board it goes on: its own suite's, or another shipped suite's that runs its
    domains alike; an entry of that name there only with ``replace``."""
    if shown_on != suite:
        if official is None:
            raise ValueError(f"--board: a run of {suite!r}, not a shipped suite, goes on its own board only")
        why = same_domains(official, schema.official_resolved(shown_on), list(resolved["domains"]), shown_on)
        if why:
            raise ValueError(f"--board {shown_on}: {why}")
    target = board_dir(root, shown_on) / f"{name}.json"
    if target.exists() and not replace:
        raise ValueError(f"an entry named {name!r} is already on the {shown_on!r} board ({target}); pass --replace")
    return target


def _scored(data: dict[str, Any], agent: str) -> tuple[dict, dict, dict[str, Any]]:
    """The agent's per-seed means by mode (the modes it has) and its episodes' returns by mode."""
    per_seed = {m: p for m, rows in data["episodes"].items() if (p := _agents_seeds(rows, agent))}
    if not per_seed:
        raise ValueError(f"the run has no scored evaluation episode of {agent!r}")
    episodes = {mode: episode_returns(rows, agent) for mode, rows in data["episodes"].items() if rows}
    return per_seed, episodes


def _agents_seeds(episodes: list[dict[str, Any]], agent: str) -> dict[str, dict[str, dict[str, float]]]:
    """``{domain: {split: {seed: mean return}}}`` of the agent's episodes (seeds as strings, as entries keep them)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for domain, by_agent in scoring.seed_scores(episodes).items():
        if agent in by_agent:
            out[domain] = {split: {str(s): v for s, v in seeds.items()} for split, seeds in by_agent[agent].items()}
    return out


def _training_of(run_dir: Path, curves: list[dict[str, Any]], resolved: dict[str, Any], agent: str) -> dict:
    """What the claims need of the agent's training: from the run's curves, or for a re-evaluation (no training,
    :mod:`bench.boards.reevaluate`) the training summary of the entry whose policies it evaluated."""
    source = _source_entry(run_dir)
    if not curves and source is not None:
        return source["training"]
    return claims.training_summary(curves, resolved, agent)


def _source_entry(run_dir: Path) -> dict[str, Any] | None:
    """A re-evaluation's :data:`SOURCE_ENTRY` (the entry whose policies it evaluated), or ``None``."""
    source = Path(run_dir) / SOURCE_ENTRY
    return json.loads(source.read_text()) if source.is_file() and not source.is_symlink() else None


def _training_run(run_dir: Path) -> str:
    """The run that trained the policies of a run directory: a re-evaluation's source's, else ``""`` (its own)."""
    source = _source_entry(run_dir)
    if source is None:
        return ""
    return str(source.get("training_run") or source["run_hash"])


def materialise(entry_file: Path, out: Path) -> Path:
    """A run directory made from a leaderboard entry that carries its policies, so that ``bench sweep``,
    ``bench report`` and ``bench trace --worst`` work on a board's results without the run that made them:
    ``out/<suite>-<run_hash>-entry-<name>/`` with a store (the entry's protocol, one finished job per domain
    and seed, every stored episode's return with its draw's factors) and ``policies/<job>.npz`` from the
    archive. The entry is checked first (its data and its policies' digest); an existing directory of the
    same entry is reused, so a sweep of it resumes. Training curves, episode lengths and the physics read
    back are not in entries: curves are empty, lengths 0, physics ``{}`` (a note in the store says so). The
    entry's own sweep episodes, if it has any, are in the store too."""
    entry_file = Path(entry_file)
    entry, archive = _checked_entry(entry_file)
    agent = entry.agent.name
    resolved = {
        **entry.protocol,
        "agents": {agent: entry.agent.config},
        "training": {"trainer": {agent: entry.trainer}, "precision": entry.precision, "device": "cpu"},
    }
    run_dir = Path(out) / f"{entry.suite}-{entry.run_hash}-entry-{entry.name}"
    run_dir.mkdir(parents=True, exist_ok=True)
    safefs.check_tree(run_dir, "run directory")
    store = Store(run_dir / "results.sqlite")
    try:
        if store.run_info() is not None:
            return run_dir  # made before: its sweeps resume
        jobs, results = [], []
        for domain, by_seed in archive.items():
            for seed, policy in sorted(by_seed.items()):
                job = _entry_job(entry, domain, seed)
                jobs.append(job)
                policy_files.write(run_dir, job.job_id, policy, cpu=entry.cpu)  # evaluated where the entry was
                results.append(
                    {
                        "job_id": job.job_id,
                        "curve": [],
                        "episodes": _entry_episodes(entry, job),
                        "steps": job.steps,
                        "wall_s": 0.0,
                        "notes": [
                            f"made from leaderboard entry {entry_file} (run {entry.run_hash}): no training curves; "
                            "episode lengths and the physics read back are not kept in entries"
                        ],
                    }
                )
        store.add_jobs(jobs)
        for result in results:
            store.record_result(result)
        # the entry's own sweeps: a sweep of the entry adds to them, never reruns them
        store.record_sweep(_entry_sweeps(entry, {(j.domain, j.seed): j.job_id for j in jobs}))
        store.init_run(
            entry.run_hash, entry.suite, entry.description, entry.overrides.get("scale", 1.0), resolved, entry.versions
        )
    finally:
        store.close()
    return run_dir


def _checked_entry(entry_file: Path) -> tuple[Entry, dict[str, dict[int, Any]]]:
    """An entry file read and checked (its data, its policies' digest), with its policies by domain and seed."""
    if entry_file.is_symlink() or not entry_file.is_file():
        raise ValueError(f"{str(entry_file)!r} is not a leaderboard entry file (leaderboards/<suite>/<name>.json)")
    try:
        entry = Entry.model_validate_json(entry_file.read_text())
    except ValidationError as err:
        first = err.errors()[0]
        raise ValueError(f"{entry_file}: not an entry ({'.'.join(map(str, first['loc']))}: {first['msg']})") from None
    if not carries_policies(entry):
        raise ValueError(f"{entry_file}: {trust_note(entry)}; only an entry with its policies can be swept")
    problems = entry_problems(entry, entry.suite, schema.official_resolved(entry.suite))
    if problems:
        raise ValueError(f"{entry_file} does not hold: " + "; ".join(problems))
    return entry, read_policies(entry_file.parent, entry)


def _entry_job(entry: Entry, domain: str, seed: int) -> Job:
    """The finished job of a materialised entry's seed on ``domain``: its protocol, no training left, evaluated
    in the modes the entry kept."""
    agent = entry.agent.name
    return Protocol(entry.protocol).job(
        domain, seed, agent=agent, job_id=job_id_of(domain, agent, seed), chunks=1, eval_modes=tuple(entry.episodes)
    )


def _entry_episodes(entry: Entry, job: Job) -> list[dict[str, Any]]:
    """The entry's stored episodes of a job's seed, each with its draw's factors (lengths and physics not kept)."""
    episodes = []
    for mode, by_domain in entry.episodes.items():
        for split, by_seed_returns in by_domain.get(job.domain, {}).items():
            draws = domains.eval_manifest(job.domain, job.split_of(split), job.eval_episodes, job.eval_seed)
            for idx, value in enumerate(by_seed_returns.get(str(job.seed), [])):
                factors = {k: v for k, v in draws[idx].items() if isinstance(v, int | float)}
                episodes.append(
                    {"mode": mode, "split": split, "idx": idx, "return": value, "length": 0}
                    | {"params": factors, "physics": {}}
                )
    return episodes


def _entry_sweeps(entry: Entry, ids: dict[tuple[str, int], str]) -> list[dict[str, Any]]:
    """The entry's own sweep episodes as store rows, for the jobs ``ids`` (``{(domain, seed): job_id}``)."""
    return [
        {
            "job_id": ids[(domain, int(seed))],
            "mode": mode,
            "point": point,
            "idx": idx,
            "return": value,
            "length": 0,
            "error": None if value is not None else "failed (as the entry records it)",
            "params": json.loads(point),
            "physics": {},
        }
        for mode, by_domain in entry.sweeps.items()
        for domain, by_point in by_domain.items()
        for point, by_seed in by_point.items()
        for seed, values in by_seed.items()
        if (domain, int(seed)) in ids
        for idx, value in enumerate(values)
    ]
