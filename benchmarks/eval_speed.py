"""Evaluation throughput against the raw engine: environment steps per second per core.

One policy group of a leaderboard entry (default: the fp32 paper pendulum's SAC seeds 0-9) evaluates
``--draws`` extreme draws deterministically, in turn:

- **lockstep, width W** (``bench.worker.evaluation.evaluate_batched``, protocol 2's path): every member steps W draws
  at once, one ``[members, W]`` forward per step;
- **one draw at a time** (protocol 1's path, ``bench.worker.evaluation.evaluate_draws``): every member on one draw, one
  ``[members, 1]`` forward per step;
- **raw engine**: the same episodes replayed in a plain loop, ``env.reset`` with the draw's seed and
  physics, then ``env.step`` with the actions the lockstep run recorded (the same trajectories, so the
  same number of steps), with nothing else in the loop.

Each rate is environment steps over wall time, medians of ``--repeats`` (the three interleaved in each
repeat, one torch thread, one process: per core); the ratio column is each against the raw engine in
the same repeat. The policy's share is the time in the stacked forward over the lockstep run's time.
Environment creation is left out of every rate (it is the same for all and paid once per task).

    python benchmarks/eval_speed.py [--entry leaderboards/paper/sac-fp32.json] [--draws 20] [--width 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

import torch as th

import domains
from algos.policy import PolicyStack
from bench.boards import checks, reevaluate, schema
from bench.worker import evaluation, policies


def _jobs(entry: schema.Entry, domain: str, seeds: list[int], draws: int, width: int) -> tuple:
    plan = reevaluate.plan_of(entry)
    return tuple(
        dataclasses.replace(
            j, eval_modes=("deterministic",), splits=("extreme",), eval_episodes=draws, eval_batch=width
        )
        for j in policies.eval_jobs(plan.resolved, domain, seeds)
    )


class Timed:
    """What the lockstep run records: each episode's reset seed, physics and actions (for the replay), and the
    time in the stacked forward."""

    def __init__(self) -> None:
        self.episodes: list[tuple[int, dict, list]] = []
        self.forward_s = 0.0


def lockstep_run(job_set: tuple, train_envs: list, stack: PolicyStack, timed: Timed | None) -> tuple[int, float]:
    grid = evaluation.draw_envs(job_set, train_envs, job_set[0].eval_batch)
    original = evaluation.draw_envs
    evaluation.draw_envs = lambda *_: grid  # the environments made above: creation is not timed
    if timed is not None:
        for row in grid:
            for env in row:
                step, reset = env.step, env.reset
                current: list = []

                def recording_reset(*a, reset=reset, current=current, **kw):
                    actions: list = []
                    current[:] = [actions]
                    timed.episodes.append((kw["seed"], kw["options"]["params"], actions))
                    return reset(*a, **kw)

                def recording_step(action, step=step, current=current):
                    current[0].append(action.copy())
                    return step(action)

                env.reset, env.step = recording_reset, recording_step

    try:
        started = time.perf_counter()
        episodes = evaluation.evaluate_batched(job_set, train_envs, stack, [None] * len(job_set), None)
        elapsed = time.perf_counter() - started
    finally:
        evaluation.draw_envs = original
    return sum(e["length"] for rows in episodes for e in rows), elapsed


def lockstep_run_forward(job_set: tuple, train_envs: list, stack: PolicyStack, timed: Timed) -> tuple[int, float]:
    """:func:`lockstep_run` timing every stacked forward (no recording)."""
    predict = PolicyStack.predict_draws

    def forward(self, *args, **kwargs):
        started = time.perf_counter()
        out = predict(self, *args, **kwargs)
        timed.forward_s += time.perf_counter() - started
        return out

    PolicyStack.predict_draws = forward
    try:
        return lockstep_run(job_set, train_envs, stack, None)
    finally:
        PolicyStack.predict_draws = predict


def one_at_a_time(job_set: tuple, train_envs: list, stack: PolicyStack) -> tuple[int, float]:
    envs = evaluation.eval_envs(job_set, train_envs)
    started = time.perf_counter()
    episodes = evaluation.evaluate_draws(
        job_set, envs, evaluation.stack_actor(stack, envs), stack.seed_noise_all, [None] * len(envs), None
    )
    elapsed = time.perf_counter() - started
    return sum(e["length"] for rows in episodes for e in rows), elapsed


def replay(job_set: tuple, episodes: list[tuple[int, dict, list]]) -> tuple[int, float]:
    """The recorded episodes in a plain loop: reset with the draw's seed and physics, then the recorded actions."""
    env = domains.make(job_set[0].domain, seed=job_set[0].seed)
    steps = 0
    started = time.perf_counter()
    for seed, draw, actions in episodes:
        env.reset(seed=seed, options={"params": draw})
        for action in actions:
            env.step(action)
        steps += len(actions)
    elapsed = time.perf_counter() - started
    env.close()
    return steps, elapsed


def replay_interleaved(job_set: tuple, episodes: list[tuple[int, dict, list]], width: int) -> tuple[int, float]:
    """The recorded episodes replayed as the lockstep run steps them: ``width`` environments at once,
    one step of each in turn (no policy): the engine's rate when that many environments share the core."""
    group = width * min(evaluation.TOGETHER, len(job_set))
    envs = [domains.make(job_set[0].domain, seed=job_set[0].seed) for _ in range(group)]
    steps = 0
    started = time.perf_counter()
    for start in range(0, len(episodes), group):
        batch = episodes[start : start + group]
        for env, (seed, draw, _) in zip(envs, batch, strict=False):
            env.reset(seed=seed, options={"params": draw})
        for t in range(max(len(a) for _, _, a in batch)):
            for env, (_, _, actions) in zip(envs, batch, strict=False):
                if t < len(actions):
                    env.step(actions[t])
                    steps += 1
    elapsed = time.perf_counter() - started
    for env in envs:
        env.close()
    return steps, elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--entry", type=Path, default=Path("leaderboards/paper/sac-fp32.json"))
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--width", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--together", type=int, default=evaluation.TOGETHER, help="members stepped together")
    args = parser.parse_args()
    evaluation.worker_torch()
    th.set_num_threads(1)
    evaluation.TOGETHER = args.together
    entry = schema.Entry.model_validate_json(args.entry.read_text())
    archive = checks.read_policies(args.entry.parent, entry)
    domain = next(iter(archive))
    seeds = entry.policies.groups[domain][0]
    stack = PolicyStack([archive[domain][s] for s in seeds])
    batched = _jobs(entry, domain, seeds, args.draws, args.width)
    single = tuple(dataclasses.replace(j, eval_batch=1) for j in batched)
    train_envs = [domains.make(domain, split="train", seed=s) for s in seeds]
    print(
        f"{domain}: {args.entry.name}, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} policies) x {args.draws} extreme "
        f"draws, deterministic; {args.repeats} repeats (medians), 1 torch thread, one process"
    )
    rows: dict[str, list[float]] = {"lockstep": [], "single": [], "raw": [], "ratio_lockstep": [], "ratio_single": []}
    shares = []
    for _ in range(args.repeats):
        timed = Timed()
        steps, elapsed = lockstep_run(batched, train_envs, stack, None)  # timed without the recording
        lockstep_run(batched, train_envs, stack, timed)  # again, recording the episodes for the replay
        forward_only = Timed()
        forward_only.episodes = []
        _, elapsed_timed = lockstep_run_forward(batched, train_envs, stack, forward_only)
        raw_steps, raw_s = replay(batched, timed.episodes)
        assert raw_steps == steps, (raw_steps, steps)
        mixed_steps, mixed_s = replay_interleaved(batched, timed.episodes, args.width)
        rows.setdefault("interleaved", []).append(mixed_steps / mixed_s)
        rows.setdefault("ratio_interleaved", []).append(mixed_steps / mixed_s / (raw_steps / raw_s))
        single_steps, single_s = one_at_a_time(single, train_envs, stack)
        raw = raw_steps / raw_s
        rows["lockstep"].append(steps / elapsed)
        rows["single"].append(single_steps / single_s)
        rows["raw"].append(raw)
        rows["ratio_lockstep"].append(steps / elapsed / raw)
        rows["ratio_single"].append(single_steps / single_s / raw)
        shares.append(forward_only.forward_s / elapsed_timed)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"{'path':<34}{'env steps/s':>14}{'x raw engine':>14}")
    print(f"{'raw engine (replayed actions)':<34}{med['raw']:>14.0f}{1.0:>14.2f}")
    interleaved = f"raw engine, {args.width * min(args.together, len(seeds))} envs in turn"
    print(f"{interleaved:<34}{med['interleaved']:>14.0f}{med['ratio_interleaved']:>14.2f}")
    print(
        f"{f'lockstep, {args.together} x {args.width} draws':<34}{med['lockstep']:>14.0f}{med['ratio_lockstep']:>14.2f}"
    )
    print(f"{'one draw at a time (protocol 1)':<34}{med['single']:>14.0f}{med['ratio_single']:>14.2f}")
    print(f"policy forward: {statistics.median(shares):.1%} of the lockstep run's time")
    print(json.dumps({**med, "policy_share": statistics.median(shares)}))


if __name__ == "__main__":
    main()
