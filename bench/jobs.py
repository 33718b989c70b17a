"""One job in a worker: train on the train split in checkpointed chunks, then evaluate every split.

Training runs in ``job.chunks`` equal chunks. Every chunk starts the same way whether the
process is the one that ran the previous chunk or a fresh one resuming from its checkpoint:
the random generators (Python, numpy, torch, the env's) are re-seeded from (seed, chunk), the
environment starts a new episode, and (N-chain) the chunk's hidden values are set. The model
and its replay buffer are checkpointed after every chunk. So a job killed at any moment and
resumed gives exactly the results of one that never stopped.

The model's tensors, its counters and the filled part of its replay buffer are checkpointed as data
(:mod:`bench.checkpoints`); the agent itself is always rebuilt from the job, never from the files.

Evaluation runs on the frozen manifest of each split: one episode per draw, the same draws for every
agent and seed, with the policy's mean action (and, where the suite asks, a sample from it). The actor
is exported as data to ``policies/<job>.npz`` and evaluated from that (:mod:`bench.policies`), so
the stored returns are those of the policy the run keeps. An episode whose action or return is not
finite is kept as a failed episode with its reason, not scored.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from algos.base import NonFiniteError
from bench import checkpoints, traces, trainers
from bench.plan import Job, PopulationJob
from bench.trainers import Trainer, chunk_seed, set_block
from domains.splits import stream_seed

__all__ = ["chunk_seed", "evaluate", "evaluate_agent", "run_job", "run_population", "set_block", "train"]

MAX_EVAL_STEPS = 1000  # PAPER.md 4: one episode of at most 1000 steps per draw


def _check_curve(curve: list, job: Job) -> None:
    """A non-finite training return would poison the store and every score: stop the job here."""
    for timestep, episode_return, _ in curve:
        if not math.isfinite(episode_return):
            raise NonFiniteError(
                f"{job.job_id}: a training episode ending at timestep {timestep} returned {episode_return}; "
                "check the environment's rewards"
            )


@contextlib.contextmanager
def _block_warmup(agent: Any, job: Job, chunk: int) -> Iterator[None]:
    """With ``block_warmup``, a new N-chain block starts as a fresh ``learn()`` of the authors' scripts did:
    ``learning_starts`` uniform-random steps without updates (and, for CLAC and MIRL, without marginal
    updates or beta decay, which also wait for ``learning_starts``). The replay buffer and the weights carry
    over. Block 0 has the ordinary warm-up already; an agent without ``learning_starts`` is left as it is."""
    starts = getattr(agent, "learning_starts", None)
    if not job.block_warmup or chunk == 0 or starts is None:
        yield
        return
    agent.learning_starts = agent.num_timesteps + starts  # SB3 compares num_timesteps with it
    try:
        yield
    finally:
        agent.learning_starts = starts


def _resume_point(
    loaded: checkpoints.Loaded | None, unit_id: str, chunks: int, notes: list[str]
) -> tuple[int, dict[str, Any] | None, bool]:
    """``(first chunk to train, progress to continue, rebuild)`` from :func:`checkpoints.load_latest`'s result.

    What happened to damaged checkpoints goes into ``notes``, a resume into the log. A checkpoint
    without its replay buffer (a finished job's, before its final chunk) cannot be continued: the
    job starts over on a fresh agent (``rebuild``).
    """
    if loaded is None:
        return 0, None, False
    notes.extend(f"{unit_id}: {note}" for note in loaded.notes)
    if loaded.chunk >= 0 and not loaded.progress["has_replay"] and loaded.chunk < chunks - 1:
        notes.append(f"{unit_id}: checkpoint chunk-{loaded.chunk} has no replay buffer; the job starts over")
        return 0, None, True
    if loaded.chunk >= 0:
        _log(unit_id, f"resumed after checkpoint {loaded.chunk + 1}/{chunks}")
        return loaded.chunk + 1, loaded.progress, False
    return 0, None, False


def worker_torch() -> None:
    """Torch as a training worker runs it: one thread (parallelism comes from processes), and denormal
    floats flushed to zero. Adam's first moment of a unit whose gradient stays zero decays by 0.9 a
    step into the denormal range, where x86 arithmetic is many times slower: 30K steps into the paper
    pendulum's population a third of those moments were denormal, and flushing them made its steps
    1.5x faster with the network weights bit-identical (docs/agents.md)."""
    import torch as th

    th.set_num_threads(1)
    th.set_flush_denormal(True)


def _log(unit_id: str, message: str) -> None:
    """A line on the worker's stderr when it is a log file, not a terminal (there the driver draws a
    progress bar): a background run's sign of life between units, which can take hours each."""
    if not sys.stderr.isatty():
        print(f"{time.strftime('%H:%M:%S')} {unit_id}: {message}", file=sys.stderr, flush=True)


def _log_checkpoint(unit_id: str, chunk: int, chunks: int, timesteps: int, started: float, before: float) -> None:
    sitting = time.perf_counter() - started
    total = f" ({before + sitting:.0f} s with the earlier sittings')" if before > 0 else ""
    _log(unit_id, f"checkpoint {chunk + 1}/{chunks} at step {timesteps}, {sitting:.0f} s{total}")


def train(
    unit: Job | PopulationJob, run_dir: Path, notes: list[str] | None = None
) -> tuple[Trainer, list[list[list[float]]], float]:
    """Train (or resume) a unit, one job or a population job, chunk by chunk; returns its trainer
    (:mod:`bench.trainers`), each member's training curve and the wall time spent training it, over every
    sitting (each checkpoint records the training seconds so far, ``train_s``, which a resumed job adds to).

    Every chunk starts the same way whether or not the process resumed from a checkpoint: the chunk's
    seeds (:func:`chunk_seed`), its N-chain block, a new episode. After every chunk the trainer's state
    is checkpointed. What happened to damaged checkpoints (set aside, and where training resumed) is
    appended to ``notes``. With tracing on (``job.trace > 0``) it also writes
    ``traces/<job>-training.rrd`` per member: the curve and the agent's logged quantities, sampled at
    most about MAX_TRAINING_POINTS times.
    """
    notes = [] if notes is None else notes
    worker_torch()
    jobs = unit.jobs if isinstance(unit, PopulationJob) else (unit,)
    first_job = jobs[0]
    build = trainers.builder(unit)
    root = run_dir / "checkpoints" / unit.job_id
    curves: list[list[list[float]]] = [[] for _ in jobs]
    samples: list[list] = [[] for _ in jobs]  # the agents' logged quantities, with tracing on
    every = max(1, first_job.steps // traces.MAX_TRAINING_POINTS)

    trainer, loaded = checkpoints.load_latest(root, build)
    first, progress, rebuild = _resume_point(loaded, unit.job_id, first_job.chunks, notes)
    if rebuild:
        trainer = build()
    if progress is not None:
        curves, samples = _progress_curves(progress, len(jobs))
        if (note := trainer.resume_note(progress)) is not None:
            notes.append(f"{unit.job_id}: {note}")

    def on_episode(k: int, timestep: int, episode_return: float, length: int) -> None:
        curves[k].append([timestep, episode_return, length])

    def on_step(timestep: int) -> None:
        if first_job.trace and (not samples[0] or timestep - samples[0][-1][0] >= every):
            logs = trainer.logs()
            if logs[0]:
                for k, values in enumerate(logs):
                    samples[k].append([timestep, values])

    before = float(progress.get("train_s", 0.0)) if progress is not None else 0.0  # the earlier sittings'
    start = time.perf_counter()
    per_chunk = first_job.steps // first_job.chunks
    for chunk in range(first, first_job.chunks):
        steps = per_chunk if chunk < first_job.chunks - 1 else first_job.steps - per_chunk * (first_job.chunks - 1)
        trainer.start_chunk(chunk)
        with _block_warmup(trainer, first_job, chunk):
            trainer.learn(steps, on_episode, on_step)
        for job, curve in zip(jobs, curves, strict=True):
            _check_curve(curve, job)
        progress = {
            "timesteps": trainer.num_timesteps,
            "curves": curves,
            "samples": samples,
            "draws": trainers.DRAWS,
            "train_s": before + time.perf_counter() - start,
        }
        checkpoints.save(root, chunk, trainer, progress)
        _log_checkpoint(unit.job_id, chunk, first_job.chunks, trainer.num_timesteps, start, before)
    trainer.finish()
    for job, curve, sampled in zip(jobs, curves, samples, strict=True):
        if job.trace:
            traces.write_training(run_dir / "traces" / f"{job.job_id}-training.rrd", job.job_id, curve, sampled)
    return trainer, curves, before + time.perf_counter() - start


def _progress_curves(progress: dict[str, Any], members: int) -> tuple[list, list]:
    """The members' curves and samples from a progress record; a per-job checkpoint written before the
    trainers shared one format holds ``curve`` and a flat ``samples`` list."""
    if "curve" in progress:
        return [progress["curve"]], [progress.get("samples", [])]
    return progress["curves"], progress.get("samples", [[] for _ in range(members)])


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


def evaluate(trainer: Any, run_dir: Path | None = None, notes: list[str] | None = None) -> list[list[dict[str, Any]]]:
    """One episode per manifest draw of every split, in each of the jobs' evaluation modes, for every
    member of a trained unit at once (each member's list of episodes).

    The members' actors are taken as data (``trainer.policies()``: :func:`algos.policy.export` for an
    SB3 model, :meth:`Population.policies <algos.population.Population.policies>` for a population),
    written to ``policies/<job>.npz`` and evaluated from there together (:class:`algos.policy.PolicyStack`,
    one stacked float32 forward per step, the arithmetic ``bench leaderboard verify`` uses):
    ``deterministic`` is the policy's mean action, ``stochastic`` a sample ``mean + std * eps`` with
    ``eps`` from a torch generator seeded from the draw (:func:`noise_seed`), so the episode is
    reproducible and every agent meets the same draw with the same noise stream. An agent capbench
    cannot export is evaluated through its own ``predict(obs, deterministic)`` (torch's global generator
    seeded the same way), and a note says its run keeps no policies. The first ``job.trace`` episodes of
    each split are traced (deterministic mode), their policy statistics from the member's SB3 model.
    """
    import torch as th

    from algos import policy as policies_data
    from bench import policies

    jobs, models = trainer.jobs, trainer.models
    try:
        members = trainer.policies()
    except policies_data.PolicyError as err:
        if notes is not None:
            notes.extend(
                f"{job.job_id}: evaluated through the agent's own predict(); capbench cannot keep its policy as "
                f"data ({err}), so leaderboard entries of this run are unverified"
                for job in jobs
            )

        def act(obs: list, deterministic: bool) -> list[np.ndarray]:
            return [m.predict(o, deterministic=deterministic)[0] for m, o in zip(models, obs, strict=True)]

        if jobs[0].eval_batch > 1:  # one global torch generator: draws one after another, each seeded alone
            jobs = tuple(dataclasses.replace(j, eval_batch=1) for j in jobs)
            if notes is not None:
                notes.append("evaluated draw by draw (eval_batch 1): the agent acts through its own predict()")
        return _evaluate(jobs, _eval_envs(jobs, trainer.envs), act, th.manual_seed, models, run_dir)
    if run_dir is not None:
        for job, member in zip(jobs, members, strict=True):
            policies.write(run_dir, job.job_id, member)
    return evaluate_stack(jobs, trainer.envs, policies_data.PolicyStack(members), models, run_dir)


def evaluate_stack(
    jobs: tuple[Job, ...],
    train_envs: list,
    stack: Any,
    models: list,
    run_dir: Path | None,
    chosen: set[tuple[str, str, int]] | None = None,
) -> list[list[dict[str, Any]]]:
    """A :class:`algos.policy.PolicyStack` (one member per job) evaluated as the jobs' protocol says: in lockstep
    chunks of draws (``eval_batch > 1``, :func:`evaluate_batched`) or one draw at a time (:func:`_evaluate`). The
    run, ``verify``'s re-runs and ``bench reevaluate`` all evaluate a stack here."""
    if jobs[0].eval_batch > 1:
        return evaluate_batched(jobs, train_envs, stack, models, run_dir, chosen)
    envs = _eval_envs(jobs, train_envs)
    return _evaluate(jobs, envs, stack_actor(stack, envs), stack.seed_noise_all, models, run_dir, chosen)


class _Trained:
    """A trained SB3 agent seen as a one-member trainer, for :func:`evaluate`."""

    def __init__(self, agent: Any, job: Job, train_env: Any) -> None:
        self.jobs, self.models, self.envs = (job,), [agent], [train_env]

    def policies(self) -> list[Any]:
        from algos import policy

        return [policy.export(self.models[0])]


def evaluate_agent(
    agent: Any, job: Job, train_env: Any, run_dir: Path | None = None, notes: list[str] | None = None
) -> list[dict[str, Any]]:
    """:func:`evaluate` of one trained SB3 agent (its episodes)."""
    return evaluate(_Trained(agent, job, train_env), run_dir, notes)[0]


def stack_actor(stack: Any, envs: list) -> Callable[[list, bool], list[np.ndarray]]:
    """The ``act`` of :func:`_evaluate` for a :class:`algos.policy.PolicyStack` of one member per environment."""

    def act(obs: list, deterministic: bool) -> list[np.ndarray]:
        stacked = np.stack([np.asarray(o, np.float32).reshape(-1) for o in obs])
        actions = stack.predict(stacked, deterministic=deterministic)
        return [a.reshape(env.action_space.shape) for a, env in zip(actions, envs, strict=True)]

    return act


def _eval_envs(jobs: tuple[Job, ...], train_envs: list) -> list:
    """One evaluation environment per job; on the N-chain, with the chain it was trained on in the final block."""
    import domains

    envs = [domains.make(j.domain, seed=j.seed) for j in jobs]
    if jobs[0].domain == "nchain":
        for env, train_env in zip(envs, train_envs, strict=True):
            env.unwrapped.base_hidden_values = train_env.unwrapped.base_hidden_values.copy()
    return envs


def _evaluate(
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
    import domains

    first = jobs[0]
    episodes: list[list[dict[str, Any]]] = [[] for _ in jobs]
    for mode, split in [(m, sp) for m in first.eval_modes for sp in first.splits]:
        deterministic = mode == "deterministic"
        manifest = domains.eval_manifest(first.domain, first.split_of(split), first.eval_episodes, seed=first.eval_seed)
        recordings = [f"traces/{j.job_id}-{split}.rrd" for j in jobs]
        tracers = [
            traces.EpisodeTrace(run_dir / r, j.job_id, split) if j.trace and run_dir and deterministic else None
            for j, r in zip(jobs, recordings, strict=True)
        ]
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
            hooks = _TraceHooks(tracers, traced, models, envs) if any(traced) else None
            totals, lengths, errors = lockstep(envs, obs, act, deterministic, hooks)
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
        for tracer in tracers:
            if tracer is not None:
                tracer.close()
    for env in envs:
        env.close()
    return episodes


def _draw_envs(jobs: tuple[Job, ...], train_envs: list, width: int) -> list[list[Any]]:
    """``width`` evaluation environments per job (``[job][draw slot]``), each made as :func:`_eval_envs` makes one."""
    columns = [_eval_envs(jobs, train_envs) for _ in range(width)]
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
    import torch as th

    import domains

    first, members = jobs[0], len(jobs)
    width = first.eval_batch
    grid = _draw_envs(jobs, train_envs, width)
    episodes: list[list[dict[str, Any]]] = [[] for _ in jobs]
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
            if run_dir is not None and deterministic and any(j.trace for j in jobs):
                _trace_chunks(jobs, grid, stack, manifest, layout, split, models, run_dir, episodes, th)
    finally:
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
    hooks = _TraceHooks(recorders, traced, flat_models, envs) if any(traced) else None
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
    run_dir: Path,
    episodes: list[list[dict[str, Any]]],
    th: Any,
) -> None:
    """Trace each job's first ``job.trace`` deterministic episodes of ``split`` (``traces/<job>-<split>.rrd``) by
    re-running their chunks with the recordings on; the stored episodes are marked with their recording."""
    recordings = [f"traces/{j.job_id}-{split}.rrd" for j in jobs]
    tracers = [
        traces.EpisodeTrace(run_dir / r, j.job_id, split) if j.trace else None
        for j, r in zip(jobs, recordings, strict=True)
    ]
    try:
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
    finally:
        for tracer in tracers:
            if tracer is not None:
                tracer.close()


class _TraceHooks:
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


def trace_one(
    run_dir: Path, protocol: dict[str, Any], job_id: str, seed: int, domain: str, episode: dict[str, Any]
) -> Any:
    """Re-run one stored evaluation episode (``{"mode", "split", "idx"}``) of a job from its kept policy and its
    draw, traced to ``traces/<job>-<split>-<mode>-<idx>.rrd``; returns ``(path, return or None, length)``."""
    import domains
    from algos.policy import PolicyStack
    from bench import policies

    worker_torch()
    policy = policies.read(run_dir, job_id)
    if policy is None:
        raise ValueError(f"{job_id} keeps no policy (policies/{job_id}.npz), so its episodes cannot be traced again")
    (job,) = policies.eval_jobs(protocol, domain, [seed])
    mode, split, idx = episode["mode"], episode["split"], int(episode["idx"])
    train_env = domains.make(domain, split=job.split_of(job.train), seed=seed)
    if job.blocks > 1:
        set_block(train_env, job, job.chunks - 1)
    path = Path(run_dir) / "traces" / f"{job_id}-{split}-{mode}-{idx}.rrd"
    if job.eval_batch > 1:  # protocol 2: the episode's chunk again, the recording on it alone (the stored episode)
        tracer = traces.EpisodeTrace(path, job_id, f"{split}-{mode}-{idx}")
        try:
            (rows,) = evaluate_batched(
                (job,),
                [train_env],
                PolicyStack([policy]),
                [None],
                None,
                tracers_at={(mode, split, idx): [_First(tracer)]},
            )
        finally:
            tracer.close()
            train_env.close()
        (found,) = rows
        return path, found["return"], found["length"]
    (env,) = _eval_envs((job,), [train_env])
    train_env.close()
    try:
        draw = domains.eval_manifest(domain, job.split_of(split), job.eval_episodes, seed=job.eval_seed)[idx]
        reset_seed, noise = draw_seeds(job, split, idx)
        obs, info = env.reset(seed=reset_seed, options={"params": draw})
        stack = PolicyStack([policy])
        deterministic = mode == "deterministic"
        if not deterministic:
            stack.seed_noise_all(noise)
        tracer = traces.EpisodeTrace(path, job_id, f"{split}-{mode}-{idx}")
        tracer.start(0, env, info)  # one episode per recording: the viewer's layout shows episode 0
        hooks = _TraceHooks([tracer], [True], [None], [env])
        totals, lengths, errors = lockstep([env], [obs], stack_actor(stack, [env]), deterministic, hooks)
        tracer.end()
        tracer.close()
    finally:
        env.close()
    return path, (None if errors[0] else totals[0]), lengths[0]


class _First:
    """A recording whose one episode is episode 0 (the viewer's layout shows episode 0), whatever draw it is."""

    def __init__(self, tracer: Any) -> None:
        self.tracer = tracer

    def start(self, _k: int, env: Any, info: dict[str, Any]) -> None:
        self.tracer.start(0, env, info)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.tracer, name)


def _run(unit: Job | PopulationJob, run_dir: str) -> list[dict[str, Any]]:
    """Train and evaluate a unit; one result per member (its steps, wall time, curve, episodes, notes)."""
    notes: list[str] = []
    trainer, curves, train_wall = train(unit, Path(run_dir), notes)
    _log(unit.job_id, "trained; evaluating")
    start = time.perf_counter()
    evaluated = evaluate(trainer, Path(run_dir), notes)
    wall = (train_wall + time.perf_counter() - start) / len(trainer.jobs)
    return [
        {
            "job_id": job.job_id,
            "steps": trainer.num_timesteps,
            "wall_s": wall,
            "curve": curve,
            "episodes": episodes,
            "notes": notes if k == 0 else [],
        }
        for k, (job, curve, episodes) in enumerate(zip(trainer.jobs, curves, evaluated, strict=True))
    ]


def run_job(job_data: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """The worker's entry point for one job (local pool or Ray): plain data in, plain data out."""
    return _run(Job.from_dict(job_data), run_dir)[0]


def run_population(data: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """A population job's entry point in a worker: one result per member, each as :func:`run_job` gives it."""
    pjob = PopulationJob.from_dict(data)
    results = _run(pjob, run_dir)
    return {"job_id": pjob.job_id, "members": results, "steps": sum(r["steps"] for r in results)}
