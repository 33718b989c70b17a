"""One job in a worker: train on the train split in checkpointed chunks, then evaluate every split.

Training runs in ``job.chunks`` equal chunks. Every chunk starts the same way whether the
process is the one that ran the previous chunk or a fresh one resuming from its checkpoint:
the random generators (Python, numpy, torch, the env's) are re-seeded from (seed, chunk), the
environment starts a new episode, and (N-chain) the chunk's hidden values are set. The model
and its replay buffer are checkpointed after every chunk. So a job killed at any moment and
resumed gives exactly the results of one that never stopped.

The model's tensors, its counters and the filled part of its replay buffer are checkpointed as data
(:mod:`bench.worker.checkpoints`); the agent itself is always rebuilt from the job, never from the files.

Evaluation runs on the frozen manifest of each split: one episode per draw, the same draws for every
agent and seed, with the policy's mean action (and, where the suite asks, a sample from it). The actor
is exported as data to ``policies/<job>.npz`` and evaluated from that (:mod:`bench.worker.policies`), so
the stored returns are those of the policy the run keeps. An episode whose action or return is not
finite is kept as a failed episode with its reason, not scored.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from algos import policy
from algos import policy as policies_data
from algos.base import NonFiniteError
from bench.plan.job import Job, PopulationJob
from bench.worker import checkpoints, policies, traces, trainers
from bench.worker import progress as live
from bench.worker.evaluation import eval_envs, evaluate_draws, evaluate_stack, worker_torch
from bench.worker.logs import TrainingLog
from bench.worker.trainers import Trainer, chunk_seed, set_block

__all__ = ["chunk_seed", "evaluate", "evaluate_agent", "run_job", "run_population", "set_block", "train"]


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


_log = live.log  # a background run's sign of life between units, which can take hours each


def _log_checkpoint(unit_id: str, chunk: int, chunks: int, timesteps: int, started: float, before: float) -> None:
    sitting = time.perf_counter() - started
    total = f" ({before + sitting:.0f} s with the earlier sittings')" if before > 0 else ""
    _log(unit_id, f"checkpoint {chunk + 1}/{chunks} at step {timesteps}, {sitting:.0f} s{total}")


def train(
    unit: Job | PopulationJob, run_dir: Path, notes: list[str] | None = None, logs: Sequence[str] = ()
) -> tuple[Trainer, list[list[list[float]]], float]:
    """Train (or resume) a unit, one job or a population job, chunk by chunk; returns its trainer
    (:mod:`bench.worker.trainers`), each member's training curve and the wall time spent training it, over every
    sitting (each checkpoint records the training seconds so far, ``train_s``, which a resumed job adds to).

    Every chunk starts the same way whether or not the process resumed from a checkpoint: the chunk's
    seeds (:func:`chunk_seed`), its N-chain block, a new episode. After every chunk the trainer's state
    is checkpointed. What happened to damaged checkpoints (set aside, and where training resumed) is
    appended to ``notes``. With tracing on (``job.trace > 0``) it writes ``traces/<job>-training.rrd`` per
    member (the curve and the agent's logged quantities, at most about MAX_TRAINING_POINTS samples); ``logs``
    names loggers to write to as well (:mod:`bench.worker.logs`)."""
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

    at = trainer.num_timesteps if progress is not None else 0
    log = TrainingLog(logs, run_dir, [job.job_id for job in jobs], first_job.steps, at, curves)

    def on_episode(k: int, timestep: int, episode_return: float, length: int) -> None:
        curves[k].append([timestep, episode_return, length])
        log.episode(k, timestep, episode_return, length)

    def on_step(timestep: int) -> None:
        live.at(timestep)
        traced = first_job.trace and (not samples[0] or timestep - samples[0][-1][0] >= every)
        logged = log.wants_train(timestep)
        if not (traced or logged):
            return
        quantities = trainer.logs()
        if traced and quantities[0]:
            for k, values in enumerate(quantities):
                samples[k].append([timestep, values])
        if logged:
            log.train(timestep, quantities)

    before = float(progress.get("train_s", 0.0)) if progress is not None else 0.0  # the earlier sittings'
    start = time.perf_counter()
    for chunk in range(first, first_job.chunks):
        steps = _chunk_steps(first_job, chunk)
        trainer.start_chunk(chunk)
        with (
            _block_warmup(trainer, first_job, chunk),
            live.stage(run_dir, unit.job_id, "training", first_job.steps, "steps", trainer.num_timesteps),
        ):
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
        log.flush()  # on disk before the checkpoint: a resumed job purges only what came after it
        checkpoints.save(root, chunk, trainer, progress)
        _log_checkpoint(unit.job_id, chunk, first_job.chunks, trainer.num_timesteps, start, before)
    log.close()
    trainer.finish()
    for job, curve, sampled in zip(jobs, curves, samples, strict=True):
        if job.trace:
            traces.write_training(run_dir / "traces" / f"{job.job_id}-training.rrd", job.job_id, curve, sampled)
    return trainer, curves, before + time.perf_counter() - start


def _chunk_steps(job: Job, chunk: int) -> int:
    """The environment steps of one chunk: an equal share, the last chunk taking the remainder."""
    per_chunk = job.steps // job.chunks
    return per_chunk if chunk < job.chunks - 1 else job.steps - per_chunk * (job.chunks - 1)


def _progress_curves(progress: dict[str, Any], members: int) -> tuple[list, list]:
    """The members' curves and samples from a progress record; a per-job checkpoint written before the
    trainers shared one format holds ``curve`` and a flat ``samples`` list."""
    if "curve" in progress:
        return [progress["curve"]], [progress.get("samples", [])]
    return progress["curves"], progress.get("samples", [[] for _ in range(members)])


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
        return evaluate_draws(jobs, eval_envs(jobs, trainer.envs), act, th.manual_seed, models, run_dir)
    if run_dir is not None:
        for job, member in zip(jobs, members, strict=True):
            policies.write(run_dir, job.job_id, member)
    return evaluate_stack(jobs, trainer.envs, policies_data.PolicyStack(members), models, run_dir)


class _Trained:
    """A trained SB3 agent seen as a one-member trainer, for :func:`evaluate`."""

    def __init__(self, agent: Any, job: Job, train_env: Any) -> None:
        self.jobs, self.models, self.envs = (job,), [agent], [train_env]

    def policies(self) -> list[Any]:

        return [policy.export(self.models[0])]


def evaluate_agent(
    agent: Any, job: Job, train_env: Any, run_dir: Path | None = None, notes: list[str] | None = None
) -> list[dict[str, Any]]:
    """:func:`evaluate` of one trained SB3 agent (its episodes)."""
    return evaluate(_Trained(agent, job, train_env), run_dir, notes)[0]


def _run(unit: Job | PopulationJob, run_dir: str, logs: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Train and evaluate a unit; one result per member (its steps, wall time, curve, episodes, notes)."""
    notes: list[str] = []
    trainer, curves, train_wall = train(unit, Path(run_dir), notes, logs)
    _log(unit.job_id, "trained; evaluating")
    start = time.perf_counter()
    with live.stage(Path(run_dir), unit.job_id, "evaluating", _episodes(trainer.jobs), "episodes"):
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


def _episodes(jobs: tuple[Job, ...]) -> int:
    """How many episodes evaluating ``jobs`` runs: one per member, mode, split and draw."""
    return sum(len(j.eval_modes) * len(j.splits) * j.eval_episodes for j in jobs)


def run_job(job_data: dict[str, Any], run_dir: str, logs: Sequence[str] = ()) -> dict[str, Any]:
    """The worker's entry point for one job (local pool or Ray): plain data in, plain data out. ``logs``: the
    loggers the run writes training to as well (``--log``; not part of the job's identity)."""
    return _run(Job.from_dict(job_data), run_dir, logs)[0]


def run_population(data: dict[str, Any], run_dir: str, logs: Sequence[str] = ()) -> dict[str, Any]:
    """A population job's entry point in a worker: one result per member, each as :func:`run_job` gives it."""
    pjob = PopulationJob.from_dict(data)
    results = _run(pjob, run_dir, logs)
    return {"job_id": pjob.job_id, "members": results, "steps": sum(r["steps"] for r in results)}
