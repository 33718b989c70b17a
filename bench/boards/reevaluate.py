"""``bench reevaluate``: an entry's kept policies evaluated anew under its suite's current protocol version.

No training: the policies of a leaderboard entry (an earlier protocol version's, e.g. protocol 1's 50 draws
per split, each split's own start states) are evaluated under the suite's current version (protocol 2:
500 paired draws per split, docs/analysis-plan.md) and the outcome is an ordinary finished run directory,
``OUT/<suite>-<hash>-reeval-<entry>/``, that ``bench submit`` turns into a new entry (``verify`` re-runs it
like any other). Its identity is the current protocol cut to the entry's domains, with the entry's agent
and training settings, so its suite hash is the official one of the current version.

The work is cut into tasks, one per (policy group, mode, split, stretch of :data:`TASK_DRAWS` draws); the
groups are those the entry's run evaluated together (:func:`bench.boards.checks.policy_groups`), and a
stretch is whole lockstep chunks (:func:`bench.worker.evaluation.chunks`), so each episode meets the forward it would
meet in a run. Each finished task is written to ``reeval/`` at once: a run stopped at any moment and
started again redoes only the unfinished tasks and gives the same numbers. When every task is done, the
jobs are stored as finished with their episodes. The run has no training curves; the entry's training
summary (claims 1 and 3) is kept beside it (``source-entry.json``) and ``submit`` takes it from there.
"""

from __future__ import annotations

import json
import multiprocessing
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import safefs
from bench.boards import checks, schema
from bench.plan.job import Plan, versions
from bench.plan.protocol import Protocol
from bench.plan.suite import job_id_of
from bench.run.store import Store
from bench.worker import evaluation, policies
from bench.worker import policies as policy_files
from bench.worker.policies import eval_jobs

TASK_DRAWS = 100  # draws of one split per task: about 4 minutes of a 20-seed pendulum group on one core


@dataclass(frozen=True)
class Task:
    domain: str
    seeds: tuple[int, ...]
    mode: str
    split: str
    draws: tuple[int, ...]

    @property
    def name(self) -> str:
        first, last = self.seeds[0], self.seeds[-1]
        return f"{self.domain.replace('/', '-')}-s{first}-{last}-{self.mode}-{self.split}-{self.draws[0]}"


def plan_of(entry: Any) -> Plan:
    """The run a re-evaluation of ``entry`` is: its suite's current protocol on the entry's domains, with the
    entry's agent, trainer and precision (what names the run directory; only the protocol decides episodes)."""

    official = schema.official_resolved(entry.suite)
    if official is None:
        raise ValueError(f"{entry.name}: suite {entry.suite!r} is not shipped, so it has no current protocol to re-run")
    mine = [d for d in entry.protocol.get("domains", {}) if d in official["domains"]]
    if not mine:
        raise ValueError(f"{entry.name}: none of its domains is in the current {entry.suite!r} suite")
    protocol = schema.protocol_of(schema.restricted(official, mine))
    agent = entry.agent.name
    training = {"trainer": {agent: entry.trainer}, "precision": entry.precision, "device": "cpu"}
    if entry.trainer == "population":  # evaluated in the groups the entry's run evaluated together
        groups = [g for by_domain in entry.policies.groups.values() for g in by_domain]
        sizes = {len(g) for g in groups}
        training["members_per_job"] = max(sizes) if len(groups) > len(entry.policies.groups) else None
    resolved = {**protocol, "agents": {agent: entry.agent.config}, "training": training}
    return Plan(entry.suite, entry.description, 1.0, resolved, ())


def tasks_of(plan: Plan, groups: dict[str, list[list[int]]]) -> list[Task]:

    resolved = plan.resolved
    width = Protocol(resolved).eval_batch
    out = []
    for domain, domain_groups in groups.items():
        spec = resolved["domains"][domain]
        layout = evaluation.chunks(int(spec["eval_episodes"]), width)
        per_task = max(1, TASK_DRAWS // width)
        stretches = [tuple(i for c in layout[n : n + per_task] for i in c) for n in range(0, len(layout), per_task)]
        for seeds in domain_groups:
            for mode in Protocol(resolved).eval_modes:
                for split in spec["splits"]:
                    out += [Task(domain, tuple(seeds), mode, split, draws) for draws in stretches]
    return out


def run_task(task: dict[str, Any], protocol: dict[str, Any], archive: dict[str, dict[int, Any]]) -> list[list[dict]]:
    """One task in a worker: the group's episodes of the task's draws, ``[member][episode]``."""

    domain, seeds = task["domain"], [int(s) for s in task["seeds"]]
    chosen = {(task["mode"], task["split"], int(i)) for i in task["draws"]}
    return policies.group_episodes(protocol, domain, {s: archive[domain][s] for s in seeds}, chosen)


@dataclass
class Summary:
    run_dir: Path
    tasks: int
    ran: int
    episodes: int
    wall_s: float
    finished: bool


def reevaluate(entry_file: Path, out: Path, workers: int = 1, progress: Any = None) -> Summary:
    """Re-evaluate one entry's policies under its suite's current protocol into ``out`` (resumable); ``progress(done,
    total, episodes, seconds, ran)`` is called as each task is written (``ran``: tasks finished by this call)."""

    if workers < 1:
        raise ValueError(f"--workers must be at least 1; got {workers}")
    entry_file = Path(entry_file)
    if entry_file.is_symlink() or not entry_file.is_file():
        raise ValueError(f"{str(entry_file)!r} is not a leaderboard entry file (leaderboards/<suite>/<name>.json)")
    entry = schema.Entry.model_validate_json(entry_file.read_text())
    if not schema.carries_policies(entry):
        raise ValueError(f"{entry_file}: {schema.trust_note(entry)}; only an entry with its policies is re-run")
    problems = checks.entry_problems(entry, entry.suite, schema.official_resolved(entry.suite))
    if problems:
        raise ValueError(f"{entry_file} does not hold: " + "; ".join(problems))
    archive = checks.read_policies(entry_file.parent, entry)
    plan = plan_of(entry)
    resolved = plan.resolved
    if resolved["domains"].keys() != archive.keys():
        raise ValueError(
            f"{entry_file}: its policies cover {sorted(archive)}, its protocol {sorted(resolved['domains'])}"
        )
    agent = entry.agent.name
    seeds = {d: sorted(by_seed) for d, by_seed in archive.items()}
    groups = {d: checks.policy_groups(resolved, agent, s) for d, s in seeds.items()}
    if groups != {d: entry.policies.groups.get(d) for d in groups}:
        raise ValueError(f"{entry_file}: its policy groups {entry.policies.groups} cannot be laid out as a run's")
    run_dir = Path(out) / f"{plan.suite}-{plan.hash}-reeval-{entry.name}"
    (run_dir / "reeval").mkdir(parents=True, exist_ok=True)
    safefs.check_tree(run_dir, "run directory")
    source = {"entry": entry.name, "suite_hash": entry.suite_hash, "run_hash": entry.run_hash}
    source["training_run"] = entry.trained_in
    source |= {"training": entry.training, "versions": entry.versions, "cpu": entry.cpu}
    safefs.write_text(run_dir / schema.SOURCE_ENTRY, json.dumps(source, indent=2, sort_keys=True) + "\n")
    tasks = tasks_of(plan, groups)
    done = {t.name for t in tasks if (run_dir / "reeval" / f"{t.name}.json").is_file()}
    todo = [t for t in tasks if t.name not in done]
    started, episodes, finished_before = time.perf_counter(), 0, len(done)

    def keep(task: Task, rows: list[list[dict]]) -> None:
        nonlocal episodes
        by_seed = {str(s): r for s, r in zip(task.seeds, rows, strict=True)}
        safefs.write_text(run_dir / "reeval" / f"{task.name}.json", json.dumps(by_seed) + "\n")
        episodes += sum(len(r) for r in rows)
        done.add(task.name)
        if progress is not None:
            progress(len(done), len(tasks), episodes, time.perf_counter() - started, len(done) - finished_before)

    if workers == 1 or len(todo) <= 1:
        for task in todo:
            keep(task, run_task(task.__dict__, resolved, archive))
    else:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            queued = list(todo)
            pending = {}
            while queued or pending:
                while queued and len(pending) < 2 * workers:
                    task = queued.pop(0)
                    pending[pool.submit(run_task, task.__dict__, resolved, archive)] = task
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    keep(pending.pop(future), future.result())
    complete = len(done) == len(tasks)
    if complete:
        _store(run_dir, plan, entry, archive, tasks)
    return Summary(run_dir, len(tasks), len(todo), episodes, time.perf_counter() - started, complete)


def _store(run_dir: Path, plan: Plan, entry: Any, archive: dict, tasks: list[Task]) -> None:
    """Every task done: the jobs as finished, with their episodes in manifest order, and their policies."""

    store = Store(run_dir / "results.sqlite")
    try:
        if store.run_info() is not None and all(s == "done" for s in store.status().values()):
            return
        rows: dict[tuple[str, int], list[dict]] = {}
        for task in tasks:
            found = json.loads((run_dir / "reeval" / f"{task.name}.json").read_text())
            for seed, episodes in found.items():
                rows.setdefault((task.domain, int(seed)), []).extend(episodes)
        order = {m: n for n, m in enumerate(Protocol(plan.resolved).eval_modes)}
        jobs, results = [], []
        agent = entry.agent.name
        for domain, by_seed in archive.items():
            for job in eval_jobs(plan.resolved, domain, sorted(by_seed)):
                named = job.__class__(**{**job.to_dict(), "job_id": job_id_of(domain, agent, job.seed), "agent": agent})
                jobs.append(named)
                policy_files.write(run_dir, named.job_id, by_seed[job.seed], cpu=policy_files.cpu_kind())
                split_order = {s: n for n, s in enumerate(job.splits)}
                episodes = sorted(
                    rows[(domain, job.seed)], key=lambda e: (order[e["mode"]], split_order[e["split"]], e["idx"])
                )
                results.append(
                    {
                        "job_id": named.job_id,
                        "curve": [],
                        "episodes": episodes,
                        "steps": job.steps,
                        "wall_s": 0.0,
                        "notes": [
                            f"re-evaluated from leaderboard entry {entry.name} (run {entry.run_hash}, suite hash "
                            f"{entry.suite_hash}) under the current protocol; no training here: its training summary "
                            "is the entry's (source-entry.json)"
                        ],
                    }
                )
        store.add_jobs(jobs)
        for result in results:
            store.record_result(result)
        store.init_run(plan.hash, plan.suite, plan.description, 1.0, plan.resolved, versions())
    finally:
        store.close()
