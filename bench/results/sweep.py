"""``bench sweep``: a finished run's final policies over a grid of factors, with no training.

A sweep moves one parameter (1-D: the others at nominal) or two (a 2-D grid) over given factors and
evaluates every agent's and seed's final policy (``policies/<job>.npz``, what the run evaluated) at
each point, in each of the run's evaluation modes. Episode ``i`` of every point, agent and seed starts
from the same reset seed, and in the stochastic mode the same noise stream (common random numbers):
comparisons across agents, seeds and factors are paired. A point is named by its factors alone
(``{"force": 0.5}``), so a point two sweeps share is one set of episodes, and a second sweep over other
values adds to the first.

Results go into the run's store (``sweep_episodes``, keyed by job, mode, point and episode; a table of
their own, never mixed with the protocol's episodes), written as each batch finishes: a sweep killed
and rerun skips what is stored. Members and grid points are stepped together, one batched float32
forward per step for a batch of (seed, point) pairs (:class:`algos.policy.PolicyStack`), batches run
on worker processes.

Scores (:func:`curves`): at each point a seed's score is its mean return there; across seeds the mean
with a 95% percentile bootstrap interval over seeds and the episodes' starts together (every seed and
point shares them, so an interval over seeds alone would hold those few starts fixed). The **breaking
point** on each side of nominal is the factor at which the mean curve first falls below a fraction
(default 0.5) of the agent's nominal return (for a negative nominal, ``nominal - (1 - fraction)
|nominal|``), found by linear interpolation between grid points going outward from 1.0. The nominal is
the curve's own point at 1.0 where the sweep has one (the same seeds and starts as every other point,
so the start states' luck moves the line with the curve: paired), else the agent's train-split mean in
that mode. Its interval is the same search on bootstrap resamples of seeds and starts (and of the train
draws, where the nominal is the train split); a resample whose curve never falls below the line within
the grid counts as breaking beyond it, so an interval may be open: ``< 0.5`` or ``> 1.5``.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import domains
from bench import safefs
from bench.plan.protocol import Protocol
from bench.run import carry
from bench.run.store import open_store
from bench.worker import evaluation, jobs, policies
from domains.parameters import check_factor
from domains.splits import stream_seed

#: episodes per point and seed unless ``--episodes`` says otherwise (docs/harness.md, "Sweeps": with the
#: reset seeds shared across points and agents, 5 episodes give smooth curves at a fifth of the cost of 25)
EPISODES = 5
#: (seed, point) pairs stepped together in one process: one environment each (PyBullet: a physics client)
BATCH = 32  # benchmarks/sweep_speed.py: 16-32 pairs per batch step fastest (1.4-1.8x one at a time)
MAX_POINTS = 401


@dataclass(frozen=True)
class Axis:
    """One swept parameter and its factors, in increasing order."""

    param: str
    factors: tuple[float, ...]


def parse_axis(text: str) -> Axis:
    """``param=lo:hi:n`` (``n`` evenly spaced factors from ``lo`` to ``hi``) or ``param=a,b,c``; ``ValueError``
    naming what is wrong (a factor of 0 or below, one outside what an engine takes, a malformed range)."""
    param, sep, spec = text.partition("=")
    param = param.strip()
    if not sep or not param or not spec.strip():
        raise ValueError(f"--param {text!r}: write PARAM=LO:HI:N (e.g. friction=0.5:1.5:11) or PARAM=A,B,C")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError("LO:HI:N has three parts")
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 2 or n > MAX_POINTS:
                raise ValueError(f"N must be between 2 and {MAX_POINTS}")
            if not lo < hi:
                raise ValueError(f"LO ({lo:g}) must be below HI ({hi:g})")
            values = [float(v) for v in np.linspace(lo, hi, n)]
        else:
            values = [float(v) for v in spec.split(",")]
    except ValueError as err:
        raise ValueError(f"--param {text!r}: {err}") from None
    factors = []
    for v in values:
        try:
            factors.append(round(check_factor(param, v), 12))  # 0.1 * 3 is 0.30000000000000004: name points cleanly
        except ValueError as err:
            raise ValueError(f"--param {text!r}: {err}") from None
    if len(set(factors)) != len(factors):
        raise ValueError(f"--param {text!r}: a factor is listed twice")
    return Axis(param, tuple(sorted(factors)))


def points(axes: Sequence[Axis], grid: bool) -> list[dict[str, float]]:
    """The points a sweep evaluates: each axis alone (the others nominal), or with ``grid`` the 2-D grid of two."""
    if grid:
        if len(axes) != 2:
            raise ValueError(f"--grid sweeps two parameters together; got {len(axes)} --param")
        a, b = axes
        return [{a.param: x, b.param: y} for x in a.factors for y in b.factors]
    return [{axis.param: x} for axis in axes for x in axis.factors]


def point_key(point: dict[str, float]) -> str:
    return json.dumps(dict(sorted(point.items())), separators=(",", ":"))


def episode_seed(eval_seed: int, idx: int) -> int:
    """Episode ``idx``'s reset seed at every point, for every agent and seed (common random numbers)."""
    return int(stream_seed(eval_seed, idx, "capbench/sweep").generate_state(1)[0])


def noise_seed(eval_seed: int, idx: int) -> int:
    return int(stream_seed(eval_seed, idx, "capbench/sweep-noise").generate_state(1)[0])


@dataclass(frozen=True)
class Task:
    """One batch: (job, point) pairs of one domain and agent, evaluated together for episodes ``idxs``."""

    domain: str
    agent: str
    pairs: tuple[tuple[str, int, str], ...]  # (job_id, seed, point key)
    mode: str
    idxs: tuple[int, ...]
    #: (job_id, point key evaluated, point key stored with the same episodes): points whose physics are the same
    shared: tuple[tuple[str, str, str], ...] = ()


def applicable(domain: str, axes: Sequence[Axis]) -> tuple[list[Axis], str | None]:
    """The axes ``domain`` can take (the parameters it has), and a note naming those it cannot, or ``None``."""

    factors = [p.name for p in domains.get(domain).parameters if p.kind == "factor"]
    missing = [a.param for a in axes if a.param not in factors]
    note = None
    if missing:
        note = f"{domain} has no {', '.join(missing)} (its parameters: {', '.join(factors)}): not swept over it"
    return [a for a in axes if a.param in factors], note


def check_engine(domain: str, axes: Sequence[Axis]) -> None:
    """Each axis's extreme factors are applied once on the domain's engine: one it cannot apply is an error now,
    not in a worker later."""

    if domains.unavailable(domain) is not None:
        return
    env = domains.make(domain, seed=0)
    try:
        for axis in axes:
            for factor in (axis.factors[0], axis.factors[-1]):
                try:
                    env.reset(seed=0, options={"params": {axis.param: factor}})
                except (ValueError, RuntimeError) as err:
                    raise ValueError(f"{domain}: {axis.param} = {factor:g} cannot be applied: {err}") from None
    finally:
        env.close()


def physics_key(domain: str, point: dict[str, float]) -> str | None:
    """The key of the physics a point sets: points that differ only in which parameters they name at 1.0 (each
    1-D curve's own nominal point) set the same physics, and with the same episode seeds return the same
    episodes. ``None`` for a domain that redraws per point (the N-chain's values), whose points never share."""

    if domains.get(domain).complete is not None:
        return None
    return point_key({param: factor for param, factor in point.items() if factor != 1.0})


def plan_tasks(
    jobs: list[dict[str, Any]],
    resolved: dict[str, Any],
    wanted: list[dict[str, float]],
    episodes: int,
    done: set[tuple[str, str, str, int]],
    batch: int = BATCH,
) -> list[Task]:
    """The batches still to run: every (job, point, mode, episode) not in ``done``, grouped by domain, agent,
    mode and episode set, at most ``batch`` (job, point) pairs each. Points of one job that set the same physics
    and still need the same episodes (:func:`physics_key`) are evaluated once and stored under each key."""
    modes = list(Protocol(resolved).eval_modes)
    tasks = []
    by_cell: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for job in jobs:
        by_cell[(job["domain"], job["agent"])].append(job)
    for (domain, agent), members in by_cell.items():
        physics = {point_key(p): physics_key(domain, p) for p in wanted}
        for mode in modes:
            todo: dict[tuple[int, ...], list[tuple[str, int, str]]] = defaultdict(list)
            shared: dict[tuple[str, str], list[str]] = defaultdict(list)  # (job_id, evaluated key): other keys
            for job in sorted(members, key=lambda j: j["seed"]):
                first: dict[tuple[str, tuple[int, ...]], str] = {}
                for point in wanted:
                    key = point_key(point)
                    idxs = tuple(i for i in range(episodes) if (job["job_id"], mode, key, i) not in done)
                    if not idxs:
                        continue
                    same = physics[key]
                    if same is not None and (same, idxs) in first:
                        shared[(job["job_id"], first[(same, idxs)])].append(key)
                        continue
                    if same is not None:
                        first[(same, idxs)] = key
                    todo[idxs].append((job["job_id"], int(job["seed"]), key))
            for idxs, pairs in todo.items():
                for i in range(0, len(pairs), batch):
                    chunk = tuple(pairs[i : i + batch])
                    also = tuple((j, key, other) for j, _, key in chunk for other in shared.get((j, key), ()))
                    tasks.append(Task(domain, agent, chunk, mode, idxs, also))
    return tasks


def run_task(
    task: dict[str, Any], run_dir: str | None, protocol: dict[str, Any], given: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """A worker's batch: one environment per (job, point), one stacked forward per step; plain data out. The
    policies are the run directory's (``policies/<job>.npz``), or ``given`` (``{job_id: Policy}``: an entry's)."""
    from algos.policy import PolicyStack

    evaluation.worker_torch()
    pairs = [tuple(p) for p in task["pairs"]]
    domain, mode = task["domain"], task["mode"]
    deterministic = mode == "deterministic"
    members = dict(given or {})
    for job_id, _, _ in pairs:
        if job_id not in members:
            assert run_dir is not None, f"no policy given for {job_id}"
            found = policies.read(Path(run_dir), job_id)
            if found is None:
                raise ValueError(f"{job_id}: the run keeps no policy for it (policies/{job_id}.npz)")
            members[job_id] = found
    stack = PolicyStack([members[job_id] for job_id, _, _ in pairs])
    seeds = sorted({seed for _, seed, _ in pairs})
    eval_jobs = {j.seed: j for j in policies.eval_jobs(protocol, domain, seeds)}
    envs, chains = [], {}
    for _, seed, _ in pairs:
        env = eval_jobs[seed].make_env()
        if domain == "nchain":  # evaluated on the chain of the job's final block, as the run evaluated it
            if seed not in chains:
                job = eval_jobs[seed]
                trained = job.make_env()
                jobs.set_block(trained, job, job.chunks - 1)
                chains[seed] = trained.unwrapped.base_hidden_values.copy()
                trained.close()
            env.unwrapped.base_hidden_values = chains[seed].copy()
        envs.append(env)
    eval_seed = int(protocol["eval_seed"])
    act = evaluation.stack_actor(stack, envs)
    out = []
    try:
        for idx in task["idxs"]:
            started = []
            for env, (_, _, key) in zip(envs, pairs, strict=True):
                rng = np.random.default_rng(stream_seed(eval_seed, idx, key, "capbench/sweep-draw"))
                draw = domains.get(domain).complete_draw(json.loads(key), rng)  # the N-chain redraws its values
                started.append(env.reset(seed=episode_seed(eval_seed, idx), options={"params": draw}))
            if not deterministic:
                stack.seed_noise_all(noise_seed(eval_seed, idx))
            totals, lengths, errors = evaluation.lockstep(envs, [o for o, _ in started], act, deterministic)
            for (job_id, _, key), (_, info), total, length, error in zip(
                pairs, started, totals, lengths, errors, strict=True
            ):
                out.append(
                    {
                        "job_id": job_id,
                        "mode": mode,
                        "point": key,
                        "idx": idx,
                        "return": None if error else total,
                        "length": length,
                        "error": error,
                        "params": info["params"],
                        "physics": info["physics"],
                    }
                )
    finally:
        for env in envs:
            env.close()
    also: dict[tuple[str, str], list[str]] = defaultdict(list)
    for job_id, key, other in task.get("shared", ()):
        also[(job_id, key)].append(other)
    return out + [{**row, "point": other} for row in out for other in also.get((row["job_id"], row["point"]), ())]


def _task_data(task: Task) -> dict[str, Any]:
    return {
        "domain": task.domain,
        "agent": task.agent,
        "pairs": task.pairs,
        "mode": task.mode,
        "idxs": task.idxs,
        "shared": task.shared,
    }


@dataclass
class SweepSummary:
    episodes_run: int
    episodes_stored: int
    skipped: list[str]
    wall_s: float
    failed: int


def sweep(
    run_dir: Path,
    axes: Sequence[Axis],
    *,
    grid: bool = False,
    episodes: int = EPISODES,
    workers: int | None = None,
    batch: int = BATCH,
    log: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True),
) -> SweepSummary:
    """Run (or finish) a sweep of a run directory's final policies; ``ValueError`` for a bad request."""

    _check_request(axes, grid, episodes, batch)

    safefs.check_tree(Path(run_dir), "run directory")  # a linked results.sqlite: a store outside the run
    carry.adopt(run_dir)  # a sweep adds to the store: a carried copy is checked first, then becomes a run directory
    store = open_store(run_dir)
    try:
        info = store.run_info()
        if info is None:
            raise ValueError(f"{str(run_dir)!r} has an empty store; run `bench run` first")
        resolved = info["resolved"]
        jobs = [j for j in store.jobs() if j["status"] == "done"]
        done = store.sweep_done()
    finally:
        store.close()
    if not jobs:
        raise ValueError(f"{str(run_dir)!r} has no finished job to sweep; finish the run with `bench run` first")
    skipped, chosen, wanted = _chosen(resolved, jobs, axes, grid)
    for note in skipped:
        log(f"note: {note}")
    if not chosen:
        raise ValueError(f"no domain of the run has {', '.join(a.param for a in axes)}: " + "; ".join(skipped))

    missing = [j["job_id"] for j in chosen if not policies.path_of(run_dir, j["job_id"]).is_file()]
    if missing:
        raise ValueError(
            f"{len(missing)} jobs keep no policy to sweep (e.g. policies/{missing[0]}.npz): a run from before "
            "policies were kept, or an agent capbench cannot export; rerun it in a new run directory"
        )
    tasks = [
        task
        for domain, here in wanted.items()
        for task in plan_tasks([j for j in chosen if j["domain"] == domain], resolved, here, episodes, done, batch)
    ]
    total = sum((len(t.pairs) + len(t.shared)) * len(t.idxs) for t in tasks)
    start = time.perf_counter()
    store = open_store(run_dir)
    store.add_sweep(axes, grid, episodes)
    ran = failed = 0
    try:
        if not tasks:
            log(f"sweep: every one of its episodes is already stored ({run_dir})")
        else:
            copies = sum(len(t.shared) * len(t.idxs) for t in tasks)
            also = f" ({copies} of them stored from the same physics at another curve's 1.0)" if copies else ""
            log(
                f"sweep: {total} episodes{also} in {len(tasks)} batches to run, "
                f"on {workers or os.cpu_count() or 1} workers"
            )
        for rows in _execute(tasks, str(run_dir), resolved, workers):
            store.record_sweep(rows)
            ran += len(rows)
            failed += sum(r["error"] is not None for r in rows)
            elapsed = time.perf_counter() - start
            rate = ran / elapsed if elapsed > 0 else float("nan")
            eta = (total - ran) / rate if rate > 0 else float("nan")
            log(f"sweep: {ran}/{total} episodes, {rate:.1f} episodes/s, about {_duration(eta)} left")
        stored = store.sweep_count()
    finally:
        store.close()
    return SweepSummary(ran, stored, skipped, time.perf_counter() - start, failed)


def _check_request(axes: Sequence[Axis], grid: bool, episodes: int, batch: int) -> None:
    """The sweep's ``--param``, ``--grid``, ``--episodes`` and ``--batch`` as they can be."""
    if not axes:
        raise ValueError("give at least one --param PARAM=LO:HI:N")
    if len({a.param for a in axes}) != len(axes):
        raise ValueError("each --param names its parameter once")
    if not 1 <= episodes <= 1000:
        raise ValueError(f"--episodes must be between 1 and 1000; got {episodes}")
    if batch < 1:
        raise ValueError(f"--batch must be at least 1; got {batch}")
    if grid:
        points(axes, grid)  # two axes, or the error now


def _chosen(
    resolved: dict[str, Any], jobs: list[dict[str, Any]], axes: Sequence[Axis], grid: bool
) -> tuple[list[str], list[dict[str, Any]], dict[str, list[dict[str, float]]]]:
    """What the sweep covers: notes on the domains it skips, the finished jobs it sweeps, and each swept domain's
    points."""
    skipped: list[str] = []
    chosen: list[dict[str, Any]] = []
    wanted: dict[str, list[dict[str, float]]] = {}
    for domain in resolved["domains"]:
        here, note = applicable(domain, axes)
        if note is not None:
            skipped.append(note)
        if not here or (grid and len(here) < 2):
            continue
        check_engine(domain, here)
        chosen += [j for j in jobs if j["domain"] == domain]
        wanted[domain] = points(here, grid)
    return skipped, chosen, wanted


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _execute(tasks: list[Task], run_dir: str, protocol: dict[str, Any], workers: int | None):
    """Each task's rows as it finishes: in this process with one worker, else on a spawned process pool."""
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
    if workers == 1:
        for task in tasks:
            yield run_task(_task_data(task), run_dir, protocol)
        return

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        pending = {pool.submit(run_task, _task_data(t), run_dir, protocol) for t in tasks[: 2 * workers]}
        queued = list(tasks[2 * workers :])
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                if queued:
                    pending.add(pool.submit(run_task, _task_data(queued.pop(0)), run_dir, protocol))
