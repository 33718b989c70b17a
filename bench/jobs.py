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
import copy
import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from algos.base import NonFiniteError, silent_logger
from bench import checkpoints, traces
from bench.suite import Job, PopulationJob
from domains.splits import stream_seed

MAX_EVAL_STEPS = 1000  # PAPER.md 4: one episode of at most 1000 steps per draw


def chunk_seed(seed: int, chunk: int) -> int:
    return int(stream_seed(seed, chunk, "capbench/chunk").generate_state(1)[0] % (2**31 - 1))


def _checkpoint_dir(run_dir: Path, job: Job) -> Path:
    return run_dir / "checkpoints" / job.job_id


def _train_env(job: Job) -> tuple[Any, Any]:
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    import domains

    env = domains.make(job.domain, split="train", seed=job.seed)
    return env, DummyVecEnv([lambda: Monitor(env)])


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


def _set_block(env: Any, job: Job, chunk: int) -> None:
    """N-chain: the hidden values of the block this chunk belongs to (block 0: those of make(seed))."""
    if job.blocks <= 1:
        return
    block = chunk * job.blocks // job.chunks
    if block > 0:
        env.unwrapped.resample(np.random.default_rng(stream_seed(job.seed, block, "capbench/block")))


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


def _log_checkpoint(unit_id: str, chunk: int, chunks: int, timesteps: int, started: float) -> None:
    _log(unit_id, f"checkpoint {chunk + 1}/{chunks} at step {timesteps}, {time.perf_counter() - started:.0f} s")


def train(job: Job, run_dir: Path, notes: list[str] | None = None) -> tuple[Any, list, float]:
    """Train (or resume) a job's agent; returns the agent, its training curve and the wall time spent.

    What happened to damaged checkpoints (set aside, and where training resumed) is appended to
    ``notes``. With tracing on (``job.trace > 0``) it also writes ``traces/<job>-train.rrd``: the
    curve and the agent's logged quantities, sampled at most about MAX_TRAINING_POINTS times.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    import algos

    notes = [] if notes is None else notes
    worker_torch()
    env, venv = _train_env(job)
    root = _checkpoint_dir(run_dir, job)
    curve: list[list[float]] = []
    samples: list = []
    every = max(1, job.steps // traces.MAX_TRAINING_POINTS)

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    curve.append([self.num_timesteps, float(info["episode"]["r"]), int(info["episode"]["l"])])
            if job.trace:
                traces.sample_logger(self.model, samples, every)
            return True

    start = time.perf_counter()

    def build() -> Any:  # from the run's suite, never from anything a checkpoint names
        return algos.make(job.agent, venv, seed=job.seed, **copy.deepcopy(job.agent_kwargs))

    agent, loaded = checkpoints.load_latest(root, build)
    first, progress, rebuild = _resume_point(loaded, job.job_id, job.chunks, notes)
    if rebuild:
        agent = build()
    if (logger := silent_logger(agent)) is not None:  # a plug-in's SB3 logger would litter /tmp
        agent.set_logger(logger)
    if progress is not None:
        curve.extend(progress["curve"])
        samples.extend(progress.get("samples", []))
    per_chunk = job.steps // job.chunks
    for chunk in range(first, job.chunks):
        steps = per_chunk if chunk < job.chunks - 1 else job.steps - per_chunk * (job.chunks - 1)
        agent.set_random_seed(chunk_seed(job.seed, chunk))
        agent._last_obs = None  # a new episode at every chunk start, resumed or not
        _set_block(env, job, chunk)
        with _block_warmup(agent, job, chunk):
            agent.learn(steps, callback=Curve(), reset_num_timesteps=chunk == 0)
        _check_curve(curve, job)
        checkpoints.save(root, chunk, agent, {"timesteps": agent.num_timesteps, "curve": curve, "samples": samples})
        _log_checkpoint(job.job_id, chunk, job.chunks, agent.num_timesteps, start)
    if job.trace:
        traces.write_training(run_dir / "traces" / f"{job.job_id}-training.rrd", job.job_id, curve, samples)
    if job.blocks > 1:  # evaluate "train" on the final block's chain
        _set_block(env, job, job.chunks - 1)
    return agent, curve, time.perf_counter() - start


def noise_seed(eval_seed: int, split: str, idx: int) -> int:
    """The seed of a stochastic evaluation episode's action noise: from the draw, so the same for every agent."""
    return int(stream_seed(eval_seed, split, idx, "capbench/eval-noise").generate_state(1)[0])


def evaluate(
    agent: Any, job: Job, train_env: Any, run_dir: Path | None = None, notes: list[str] | None = None
) -> list[dict[str, Any]]:
    """One episode per manifest draw of every split, in each of the job's evaluation modes.

    The agent's actor is exported as data (:func:`algos.policy.export`), written to
    ``policies/<job>.npz`` and evaluated from there (:class:`algos.policy.PolicyStack`, the arithmetic
    the population trainer and ``bench leaderboard verify`` use): ``deterministic`` is the policy's mean
    action, ``stochastic`` a sample ``mean + std * eps`` with ``eps`` from a torch generator seeded from
    the draw (:func:`noise_seed`), so the episode is reproducible and every agent meets the same draw
    with the same noise stream. An agent capbench cannot export is evaluated through its own
    ``predict(obs, deterministic)`` (torch's global generator seeded the same way), and a note says its
    run keeps no policies. The first ``job.trace`` episodes of each split are traced (deterministic mode).
    """
    import torch as th

    from algos import policy as policies_data
    from bench import policies

    envs = _eval_envs((job,), [train_env])
    try:
        exported = policies_data.export(agent)
    except policies_data.PolicyError as err:
        if notes is not None:
            notes.append(
                f"{job.job_id}: evaluated through the agent's own predict(); capbench cannot keep its policy as "
                f"data ({err}), so leaderboard entries of this run are unverified"
            )

        def act(obs: list, deterministic: bool) -> list[np.ndarray]:
            return [agent.predict(obs[0], deterministic=deterministic)[0]]

        return _evaluate((job,), envs, act, th.manual_seed, [agent], run_dir)[0]
    if run_dir is not None:
        policies.write(run_dir, job.job_id, exported)
    stack = policies_data.PolicyStack([exported])
    return _evaluate((job,), envs, stack_actor(stack, envs), stack.seed_noise_all, [agent], run_dir)[0]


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
        manifest = domains.eval_manifest(first.domain, split, first.eval_episodes, seed=first.eval_seed)
        recordings = [f"traces/{j.job_id}-{split}.rrd" for j in jobs]
        tracers = [
            traces.EpisodeTrace(run_dir / r, j.job_id, split) if j.trace and run_dir and deterministic else None
            for j, r in zip(jobs, recordings, strict=True)
        ]
        for idx, draw in enumerate(manifest):
            if chosen is not None and (mode, split, idx) not in chosen:
                continue
            seed = int(stream_seed(first.eval_seed, split, idx).generate_state(1)[0])
            started = [env.reset(seed=seed, options={"params": draw}) for env in envs]
            obs = [o for o, _ in started]
            if not deterministic:  # the noise stream starts from the draw: reproducible, and paired across agents
                seed_noise(noise_seed(first.eval_seed, split, idx))
            traced = [t is not None and idx < j.trace for t, j in zip(tracers, jobs, strict=True)]
            for k, (env, (_, info)) in enumerate(zip(envs, started, strict=True)):
                if traced[k]:
                    tracers[k].start(idx, env, info)
            totals, lengths = [0.0] * len(jobs), [0] * len(jobs)
            errors: list[str | None] = [None] * len(jobs)
            running = [True] * len(jobs)
            while any(running):
                stats = [
                    traces.policy_stats(m, o) if t and r else None
                    for m, o, t, r in zip(models, obs, traced, running, strict=True)
                ]
                actions = act(obs, deterministic)
                for k, env in enumerate(envs):
                    if not running[k]:
                        continue
                    action = actions[k]
                    if not np.all(np.isfinite(action)):
                        errors[k] = f"the agent's action at step {lengths[k] + 1} is {np.asarray(action).tolist()}"
                        running[k] = False
                        if traced[k]:
                            tracers[k].fail(lengths[k] + 1, action, errors[k], stats[k])
                        continue
                    obs[k], reward, terminated, truncated, _ = env.step(action)
                    totals[k] += float(reward)
                    lengths[k] += 1
                    if traced[k]:
                        tracers[k].step(lengths[k], env, action, float(reward), stats[k])
                    if not math.isfinite(totals[k]):
                        errors[k] = f"the return became {totals[k]} at step {lengths[k]} (reward {float(reward)})"
                        if traced[k]:
                            tracers[k].fail(lengths[k], None, errors[k], None)
                    if errors[k] or terminated or truncated or lengths[k] >= MAX_EVAL_STEPS:
                        running[k] = False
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


def run_job(job_data: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """The worker's entry point (local pool or Ray): plain data in, plain data out."""
    job = Job.from_dict(job_data)
    notes: list[str] = []
    agent, curve, wall = train(job, Path(run_dir), notes)
    start = time.perf_counter()
    _log(job.job_id, "trained; evaluating")
    episodes = evaluate(agent, job, agent.env.envs[0].env, Path(run_dir), notes)
    return {
        "job_id": job.job_id,
        "steps": int(agent.num_timesteps),
        "wall_s": wall + time.perf_counter() - start,
        "curve": curve,
        "episodes": episodes,
        "notes": notes,
    }


# --- population jobs ------------------------------------------------------------------------------


def train_population(pjob: PopulationJob, run_dir: Path, notes: list[str] | None = None) -> tuple[Any, list, list]:
    """Train (or resume) a population job: its members' seeds together, chunk by chunk as :func:`train` does.

    Each member keeps what its per-job run would have: its own train-split environment seeded by its
    seed, its chunk seeds (``chunk_seed(seed, chunk)`` re-seeds its generators and starts a new
    episode), its N-chain blocks and block warm-up. The whole population is checkpointed after
    every chunk, in the same data-only format. Returns the population, its members' SB3 models (built
    from the job, filled by ``export`` after training) and their environments.
    """

    import algos
    import domains
    from algos.population import Population

    notes = [] if notes is None else notes
    worker_torch()
    jobs = pjob.jobs
    first_job = jobs[0]
    envs = [domains.make(j.domain, split="train", seed=j.seed) for j in jobs]
    root = run_dir / "checkpoints" / pjob.job_id
    curves: list[list[list[float]]] = [[] for _ in jobs]
    samples: list[list] = [[] for _ in jobs]  # the agents' logged quantities, with tracing on
    every = max(1, first_job.steps // traces.MAX_TRAINING_POINTS)

    built: dict[str, list] = {}

    def build() -> Any:  # from the run's suite, never from anything a checkpoint names
        models = [
            algos.make(j.agent, env, seed=j.seed, **copy.deepcopy(j.agent_kwargs))
            for j, env in zip(jobs, envs, strict=True)
        ]
        population = Population(models, precision=pjob.precision, device=pjob.device)
        for m in models:
            m.replay_buffer = None  # the population holds the members' buffers
        built["models"] = models  # the members of the population returned last, the one that trains
        return population

    population, loaded = checkpoints.load_latest(root, build)
    first, progress, rebuild = _resume_point(loaded, pjob.job_id, first_job.chunks, notes)
    if rebuild:
        population = build()
    if progress is not None:
        curves = progress["curves"]
        samples = progress.get("samples", samples)

    def on_episode(k: int, timestep: int, episode_return: float, length: int) -> None:
        curves[k].append([timestep, episode_return, length])

    def on_step(timestep: int) -> None:
        if first_job.trace and (not samples[0] or timestep - samples[0][-1][0] >= every):
            logs = population.logs()
            if logs[0]:
                for k, values in enumerate(logs):
                    samples[k].append([timestep, values])

    start = time.perf_counter()
    per_chunk = first_job.steps // first_job.chunks
    for chunk in range(first, first_job.chunks):
        steps = per_chunk if chunk < first_job.chunks - 1 else first_job.steps - per_chunk * (first_job.chunks - 1)
        seeds = [chunk_seed(j.seed, chunk) for j in jobs]
        population.seed(seeds)
        for env, job in zip(envs, jobs, strict=True):
            _set_block(env, job, chunk)
        population.start_episodes(envs, seeds)  # a new episode at every chunk start, resumed or not
        with _block_warmup(population, first_job, chunk):
            population.learn(envs, steps, on_episode=on_episode, on_step=on_step)
        for job, curve in zip(jobs, curves, strict=True):
            _check_curve(curve, job)
        progress = {"timesteps": population.num_timesteps, "curves": curves, "samples": samples}
        checkpoints.save(root, chunk, population, progress)
        _log_checkpoint(pjob.job_id, chunk, first_job.chunks, population.num_timesteps, start)
    models = built["models"]
    for k, job in enumerate(jobs):
        population.export(k, models[k])
        if job.blocks > 1:  # evaluate "train" on the final block's chain
            _set_block(envs[k], job, job.chunks - 1)
        if job.trace:
            traces.write_training(run_dir / "traces" / f"{job.job_id}-training.rrd", job.job_id, curves[k], samples[k])
    return population, models, list(zip(envs, curves, strict=True))


def run_population(data: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """A population job's entry point in a worker: one result per member, each as :func:`run_job` gives it."""
    pjob = PopulationJob.from_dict(data)
    notes: list[str] = []
    start = time.perf_counter()
    population, models, members = train_population(pjob, Path(run_dir), notes)
    train_wall = time.perf_counter() - start
    _log(pjob.job_id, "trained; evaluating")
    t0 = time.perf_counter()
    evaluated = evaluate_population(population, models, pjob.jobs, [env for env, _ in members], Path(run_dir))
    eval_wall = time.perf_counter() - t0
    results = []
    for job, episodes, (_, curve) in zip(pjob.jobs, evaluated, members, strict=True):
        results.append(
            {
                "job_id": job.job_id,
                "steps": int(population.num_timesteps),
                "wall_s": (train_wall + eval_wall) / len(pjob.jobs),
                "curve": curve,
                "episodes": episodes,
                "notes": notes if not results else [],
            }
        )
    return {"job_id": pjob.job_id, "members": results, "steps": sum(r["steps"] for r in results)}


def evaluate_population(
    population: Any, models: list, jobs: tuple[Job, ...], train_envs: list, run_dir: Path | None = None
) -> list[list[dict[str, Any]]]:
    """:func:`evaluate` for every member at once: the members' actors, exported as data and written to
    ``policies/<job>.npz``, evaluated together (one stacked float32 forward per step, the arithmetic of
    :meth:`Population.predict <algos.population.Population.predict>`); a traced episode's policy
    statistics come from the member's exported model. Each member's noise stream starts from the draw.
    """
    from algos.policy import PolicyStack
    from bench import policies

    members = population.policies()
    if run_dir is not None:
        for job, member in zip(jobs, members, strict=True):
            policies.write(run_dir, job.job_id, member)
    envs = _eval_envs(jobs, train_envs)
    stack = PolicyStack(members)
    return _evaluate(jobs, envs, stack_actor(stack, envs), stack.seed_noise_all, models, run_dir)
