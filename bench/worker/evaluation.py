"""Evaluation episodes: the draws' seeds, the lockstep loop every evaluation steps, and a policy stack
evaluated over a protocol's splits and modes (one draw at a time, or chunks of draws together).

The worker's evaluation of a trained unit (:func:`bench.worker.jobs.evaluate`), ``bench leaderboard verify``'s
re-runs, ``bench reevaluate``, ``bench sweep`` and the floor (what doing nothing scores) all step episodes here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

import domains
from bench.plan.job import Job
from bench.worker import progress, traces
from domains.splits import stream_seed

MAX_EVAL_STEPS = 1000  # docs/paper.md 4: one episode of at most 1000 steps per draw


def worker_torch() -> None:
    """Torch as a training worker runs it: one thread (parallelism comes from processes), and denormal
    floats flushed to zero. Adam's first moment of a unit whose gradient stays zero decays by 0.9 a
    step into the denormal range, where x86 arithmetic is many times slower: 30K steps into the paper
    pendulum's population a third of those moments were denormal, and flushing them made its steps
    1.5x faster with the network weights bit-identical (docs/agents.md)."""

    th.set_num_threads(1)
    th.set_flush_denormal(True)


def episode_seed(eval_seed: int, split: str, idx: int) -> int:
    """The reset seed of a split's evaluation episode ``idx``: from the draw, so the same for every agent."""
    return int(stream_seed(eval_seed, split, idx).generate_state(1)[0])


def noise_seed(eval_seed: int, split: str, idx: int) -> int:
    """The seed of a stochastic evaluation episode's action noise: from the draw, so the same for every agent."""
    return int(stream_seed(eval_seed, split, idx, "capbench/eval-noise").generate_state(1)[0])


#: members of a stack stepped together in the lockstep evaluation (benchmarks/eval_speed.py): enough environments
#: to spread the forward's per-step cost, few enough that their states and the members' weights stay in cache;
#: a member's returns are the same to the bit for any value (its rows of a forward do not depend on the others)
TOGETHER = 2


PAIRED_ANCHOR = "train"  # eval_pairing "start": the split whose draw i gives every split's draw i its start


def draw_seeds(job: Job, split: str, idx: int) -> tuple[int, int]:
    """``(reset seed, noise seed)`` of draw ``idx`` of ``split`` for ``job``'s protocol: the split's own
    (``eval_pairing = "split"``, protocol 1), or train draw ``idx``'s on every split (``"start"``: paired draws,
    so a per-draw contrast between splits is the physics alone)."""
    anchor = PAIRED_ANCHOR if job.eval_pairing == "start" else split
    return episode_seed(job.eval_seed, anchor, idx), noise_seed(job.eval_seed, anchor, idx)


def chunks(n: int, width: int) -> list[range]:
    """The lockstep chunks of a split's ``n`` draws at ``eval_batch = width``: consecutive draws, the last one
    shorter; re-runs of a sample of draws re-run whole chunks, so every episode meets the forward it met."""
    return [range(start, min(start + width, n)) for start in range(0, n, width)]


def evaluate_stack(
    jobs: tuple[Job, ...],
    train_envs: list,
    stack: Any,
    models: list,
    run_dir: Path | None,
    chosen: set[tuple[str, str, int]] | None = None,
) -> list[list[dict[str, Any]]]:
    """A :class:`algos.policy.PolicyStack` (one member per job) evaluated as the jobs' protocol says: in lockstep
    chunks of draws (``eval_batch > 1``, :func:`evaluate_batched`) or one draw at a time (:func:`evaluate_draws`). The
    run, ``verify``'s re-runs and ``bench reevaluate`` all evaluate a stack here."""
    if jobs[0].eval_batch > 1:
        return evaluate_batched(jobs, train_envs, stack, models, run_dir, chosen)
    envs = eval_envs(jobs, train_envs)
    return evaluate_draws(jobs, envs, stack_actor(stack, envs), stack.seed_noise_all, models, run_dir, chosen)


def stack_actor(stack: Any, envs: list) -> Callable[[list, bool], list[np.ndarray]]:
    """The ``act`` of :func:`evaluate_draws` for a :class:`algos.policy.PolicyStack` of one member per environment."""

    def act(obs: list, deterministic: bool) -> list[np.ndarray]:
        stacked = np.stack([np.asarray(o, np.float32).reshape(-1) for o in obs])
        actions = stack.predict(stacked, deterministic=deterministic)
        return [a.reshape(env.action_space.shape) for a, env in zip(actions, envs, strict=True)]

    return act


def eval_envs(jobs: tuple[Job, ...], train_envs: list) -> list:
    """One evaluation environment per job; on the N-chain, with the chain it was trained on in the final block."""

    envs = [j.make_env() for j in jobs]
    if jobs[0].domain == "nchain":
        for env, train_env in zip(envs, train_envs, strict=True):
            env.unwrapped.base_hidden_values = train_env.unwrapped.base_hidden_values.copy()
    return envs


def evaluate_draws(
    jobs: tuple[Job, ...],
    envs: list,
    act: Callable[[list, bool], list[np.ndarray]],
    seed_noise: Callable[[int], Any],
    models: list,
    run_dir: Path | None,
    chosen: set[tuple[str, str, int]] | None = None,
) -> list[list[dict[str, Any]]]:
    """The evaluation loop of both trainers: the jobs (one agent's, or a population's members) meet each
    draw together, one environment each; ``act(observations, deterministic)`` gives the members' actions
    at each step and ``seed_noise(seed)`` starts a stochastic episode's noise. The same draws, episode
    seeds, step limit, failure rules and traces for every job; the environments are closed at the end.
    ``chosen`` (``bench leaderboard verify``'s sample) limits it to those ``(mode, split, draw)``.
    """

    first = jobs[0]
    episodes: list[list[dict[str, Any]]] = [[] for _ in jobs]
    recordings, job_tracers = job_recordings(jobs, run_dir)
    for mode, split in [(m, sp) for m in first.eval_modes for sp in first.splits]:
        deterministic = mode == "deterministic"
        manifest = domains.eval_manifest(first.domain, first.split_of(split), first.eval_episodes, seed=first.eval_seed)
        tracers = [t if deterministic else None for t in job_tracers]  # the deterministic episodes are traced
        for tracer in tracers:
            if tracer is not None:
                tracer.on(split)
        for idx, draw in enumerate(manifest):
            if chosen is not None and (mode, split, idx) not in chosen:
                continue
            seed, noise = draw_seeds(first, split, idx)
            started = [env.reset(seed=seed, options={"params": draw}) for env in envs]
            obs = [o for o, _ in started]
            if not deterministic:  # the noise stream starts from the draw: reproducible, and paired across agents
                seed_noise(noise)
            traced = [t is not None and idx < j.trace for t, j in zip(tracers, jobs, strict=True)]
            for k, (env, (_, info)) in enumerate(zip(envs, started, strict=True)):
                if traced[k]:
                    tracers[k].start(idx, env, info)
            hooks = TraceHooks(tracers, traced, models, envs) if any(traced) else None
            totals, lengths, errors = lockstep(envs, obs, act, deterministic, hooks)
            progress.advance(len(jobs))
            for k, (_, info) in enumerate(started):
                if traced[k]:
                    tracers[k].end()
                episodes[k].append(
                    {
                        "mode": mode,
                        "split": split,
                        "idx": idx,
                        "return": totals[k] if errors[k] is None else None,
                        "length": lengths[k],
                        "params": info["params"],
                        "physics": info["physics"],
                        "trace": recordings[k] if traced[k] else None,
                        "error": errors[k],
                    }
                )
    for tracer in job_tracers:
        if tracer is not None:
            tracer.close()
    for env in envs:
        env.close()
    return episodes


def job_recordings(jobs: tuple[Job, ...], run_dir: Path | None) -> tuple[list[str], list[Any]]:
    """Each job's evaluation recording, ``traces/<job>.rrd`` (relative to the run), and its open
    :class:`~bench.worker.traces.JobTrace` (``None`` for a job that traces nothing, or with no run directory)."""
    recordings = [f"traces/{j.job_id}.rrd" for j in jobs]
    tracers = [
        traces.JobTrace(run_dir / r, j.job_id, j.domain) if j.trace and run_dir else None
        for j, r in zip(jobs, recordings, strict=True)
    ]
    return recordings, tracers


def draw_envs(jobs: tuple[Job, ...], train_envs: list, width: int) -> list[list[Any]]:
    """``width`` evaluation environments per job (``[job][draw slot]``), each made as :func:`eval_envs` makes one."""
    columns = [eval_envs(jobs, train_envs) for _ in range(width)]
    return [[column[k] for column in columns] for k in range(len(jobs))]


def evaluate_batched(
    jobs: tuple[Job, ...],
    train_envs: list,
    stack: Any,
    models: list,
    run_dir: Path | None,
    chosen: set[tuple[str, str, int]] | None = None,
    tracers_at: dict[tuple[str, str, int], list[Any]] | None = None,
) -> list[list[dict[str, Any]]]:
    """The evaluation of ``eval_batch > 1`` (protocol version 2): each member of ``stack`` (one per job) steps
    ``eval_batch`` consecutive draws of a split together, one ``[1, draws]`` forward per step
    (:meth:`algos.policy.PolicyStack.predict_draws`), the chunks of :func:`chunks`; member after member, which
    keeps one policy's weights and a few environments in the core's caches (a member's rows of a forward are
    the same to the bit whether it runs alone or stacked with the others). Each (member, draw)
    episode has its own environment and, in the stochastic mode, its own noise stream seeded from the draw
    (:func:`draw_seeds`), so its return depends on its chunk's layout only (the forward's width), never on the
    other episodes' states. ``chosen`` (a sample of ``(mode, split, draw)``) re-runs the chunks holding those
    draws and keeps those draws' episodes. The first ``job.trace`` deterministic episodes of each split are
    traced by re-running their chunk with a recording on them (the same episode, since the chunk is the same);
    ``tracers_at`` (``{(mode, split, draw): [a recording per member]}``) re-runs only the chunks of those draws
    with those recordings on, and keeps their episodes (:func:`trace_one`).
    """

    first, members = jobs[0], len(jobs)
    width = first.eval_batch
    grid = draw_envs(jobs, train_envs, width)
    episodes: list[list[dict[str, Any]]] = [[] for _ in jobs]
    recordings = job_recordings(jobs, run_dir) if run_dir is not None and tracers_at is None else ([], [])
    try:
        for mode, split in [(m, sp) for m in first.eval_modes for sp in first.splits]:
            deterministic = mode == "deterministic"
            manifest = domains.eval_manifest(first.domain, first.split_of(split), first.eval_episodes, first.eval_seed)
            layout = chunks(len(manifest), width)
            for chunk in layout:
                keep = [i for i in chunk if chosen is None or (mode, split, i) in chosen]
                if tracers_at is not None:
                    keep = [i for i in chunk if (mode, split, i) in tracers_at]
                if not keep:
                    continue
                tracers = {i: tracers_at[(mode, split, i)] for i in keep} if tracers_at is not None else {}
                for lo in range(0, members, TOGETHER):  # a few members at a time: their weights and environments
                    hi = min(lo + TOGETHER, members)  # stay in the core's caches
                    part = stack.members(lo, hi)
                    own = {i: t[lo:hi] for i, t in tracers.items()}
                    found = _run_chunk(
                        first, grid[lo:hi], part, manifest, chunk, split, deterministic, models[lo:hi], own, th
                    )
                    for k, rows in zip(range(lo, hi), found, strict=True):
                        episodes[k] += [{"mode": mode, **rows[i]} for i in keep]
                    progress.advance((hi - lo) * len(keep))
            if run_dir is not None and deterministic and any(j.trace for j in jobs):
                _trace_chunks(jobs, grid, stack, manifest, layout, split, models, recordings, episodes, th)
    finally:
        for tracer in recordings[1]:
            if tracer is not None:
                tracer.close()
        for row in grid:
            for env in row:
                env.close()
    return episodes


def _run_chunk(
    first: Job,
    grid: list[list[Any]],
    stack: Any,
    manifest: list,
    chunk: range,
    split: str,
    deterministic: bool,
    models: list,
    tracers: dict[int, list[Any]],
    th: Any,
) -> list[dict[int, dict[str, Any]]]:
    """One chunk's episodes, every member at once: ``[member]{draw: episode}``; ``tracers``: ``{draw: [a recording
    per member, or None]}`` to trace those episodes."""
    members, width = len(grid), len(chunk)
    envs, started, generators, traced, recorders = [], [], [], [], []
    for k in range(members):
        for j, idx in enumerate(chunk):
            seed, noise = draw_seeds(first, split, idx)
            env = grid[k][j]
            envs.append(env)
            started.append(env.reset(seed=seed, options={"params": manifest[idx]}))
            generators.append(th.Generator().manual_seed(noise))
            tracer = tracers.get(idx, [None] * members)[k]
            traced.append(tracer is not None)
            recorders.append(tracer)
            if tracer is not None:
                tracer.start(idx, env, started[-1][1])
    shape = envs[0].action_space.shape

    def act(obs: list, det: bool) -> np.ndarray:
        stacked = np.stack([np.asarray(o, np.float32).reshape(-1) for o in obs]).reshape(members, width, -1)
        out = stack.predict_draws(stacked, det, None if det else generators)
        return out.reshape(members * width, *shape)  # an array: lockstep checks every row at once

    flat_models = [models[k] for k in range(members) for _ in range(width)]
    hooks = TraceHooks(recorders, traced, flat_models, envs) if any(traced) else None
    totals, lengths, errors = lockstep(envs, [o for o, _ in started], act, deterministic, hooks)
    rows: list[dict[int, dict[str, Any]]] = [{} for _ in range(members)]
    for n, ((_, info), total, length, error) in enumerate(zip(started, totals, lengths, errors, strict=True)):
        k, idx = n // width, chunk[n % width]
        if recorders[n] is not None:
            recorders[n].end()
        rows[k][idx] = {
            "split": split,
            "idx": idx,
            "return": total if error is None else None,
            "length": length,
            "params": info["params"],
            "physics": info["physics"],
            "trace": None,
            "error": error,
        }
    return rows


def _trace_chunks(
    jobs: tuple[Job, ...],
    grid: list[list[Any]],
    stack: Any,
    manifest: list,
    layout: list[range],
    split: str,
    models: list,
    opened: tuple[list[str], list[Any]],
    episodes: list[list[dict[str, Any]]],
    th: Any,
) -> None:
    """Trace each job's first ``job.trace`` deterministic episodes of ``split`` into its recording (``opened``:
    :func:`job_recordings`) by re-running their chunks with the recordings on; the stored episodes are marked
    with their recording."""
    recordings, tracers = opened
    for tracer in tracers:
        if tracer is not None:
            tracer.on(split)
    for idx in range(max(j.trace for j in jobs)):
        chunk = next((c for c in layout if idx in c), None)
        if chunk is None:
            break
        on = [t if j.trace > idx else None for t, j in zip(tracers, jobs, strict=True)]
        for k, tracer in enumerate(on):
            if tracer is not None:
                _run_chunk(
                    jobs[0],
                    [grid[k]],
                    stack.members(k, k + 1),
                    manifest,
                    chunk,
                    split,
                    True,
                    [models[k]],
                    {idx: [tracer]},
                    th,
                )
        for k, tracer in enumerate(on):
            if tracer is not None:
                for e in episodes[k]:
                    if e["mode"] == "deterministic" and e["split"] == split and e["idx"] == idx:
                        e["trace"] = recordings[k]


class TraceHooks:
    """What :func:`lockstep` tells the traced members' recordings: each step, and where an episode failed."""

    def __init__(self, tracers: list, traced: list[bool], models: list, envs: list) -> None:
        self.tracers, self.traced, self.models, self.envs = tracers, traced, models, envs

    def stats(self, obs: list, running: list[bool]) -> list:
        return [
            traces.policy_stats(m, o) if t and r else None
            for m, o, t, r in zip(self.models, obs, self.traced, running, strict=True)
        ]

    def step(self, k: int, length: int, action: np.ndarray, reward: float, stats: list) -> None:
        if self.traced[k]:
            self.tracers[k].step(length, self.envs[k], action, reward, stats[k])

    def fail(self, k: int, length: int, action: np.ndarray | None, error: str, stats: list) -> None:
        if self.traced[k]:
            self.tracers[k].fail(length, action, error, None if action is None else stats[k])


def _finite_rows(actions: Any, n: int) -> list[bool]:
    """Whether each member's action is finite: one check over an ``[n, ...]`` array, or one per action."""
    if isinstance(actions, np.ndarray) and len(actions) == n:
        return np.isfinite(actions.reshape(n, -1)).all(axis=1).tolist()
    return [bool(np.all(np.isfinite(a))) for a in actions]


def lockstep(
    envs: list, obs: list, act: Callable[[list, bool], Any], deterministic: bool, hooks: Any = None
) -> tuple[list[float], list[int], list[str | None]]:
    """One episode in each of ``envs`` (already reset, their first observations ``obs``), stepped together:
    ``act(observations, deterministic)`` gives every member's action at once. Returns each episode's total
    reward, length and error (``None``, or why it cannot be scored: a non-finite action or return); an
    episode ends at termination, truncation, an error or :data:`MAX_EVAL_STEPS`. The evaluation of both
    trainers, ``verify``'s re-runs and ``bench sweep`` all step episodes here."""
    obs = list(obs)
    totals, lengths = [0.0] * len(envs), [0] * len(envs)
    errors: list[str | None] = [None] * len(envs)
    running = [True] * len(envs)
    while any(running):
        stats = hooks.stats(obs, running) if hooks is not None else None
        actions = act(obs, deterministic)
        finite = _finite_rows(actions, len(envs))
        for k, env in enumerate(envs):
            if not running[k]:
                continue
            action = actions[k]
            if not finite[k]:
                errors[k] = f"the agent's action at step {lengths[k] + 1} is {np.asarray(action).tolist()}"
                running[k] = False
                if hooks is not None:
                    hooks.fail(k, lengths[k] + 1, action, errors[k], stats)
                continue
            obs[k], reward, terminated, truncated, _ = env.step(action)
            totals[k] += float(reward)
            lengths[k] += 1
            if hooks is not None:
                hooks.step(k, lengths[k], action, float(reward), stats)
            if not math.isfinite(totals[k]):
                errors[k] = f"the return became {totals[k]} at step {lengths[k]} (reward {float(reward)})"
                if hooks is not None:
                    hooks.fail(k, lengths[k], None, errors[k], stats)
            if errors[k] or terminated or truncated or lengths[k] >= MAX_EVAL_STEPS:
                running[k] = False
    return totals, lengths, errors
