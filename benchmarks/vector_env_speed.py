"""Stepping K members' environments: in-process one after another (the population trainer's way) or in
gymnasium's AsyncVectorEnv (a subprocess per member, same-step autoreset).

Three figures per domain, medians over repeats, in the same run: the sequential step of all K
environments; the asynchronous step (send, wait); and the learner's own time per asynchronous step
when the environments run while the learner works (``step_async``, then ``--work-ms`` of sleep
standing in for the update, then ``step_wait``): what overlapping could at best cost the learner
when a core is free for the subprocesses. The ratio is to the sequential step.

    python benchmarks/vector_env_speed.py [--members 8] [--steps 300] [--repeats 3] [--work-ms 20]
        [--domains pybullet/double_pendulum,pybullet/ant]
"""

from __future__ import annotations

import argparse
import statistics
import time
from functools import partial

import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode

import domains


def sequential(domain: str, members: int, actions: np.ndarray) -> float:
    envs = [domains.make(domain, split="train", seed=k) for k in range(members)]
    for k, env in enumerate(envs):
        env.reset(seed=k)
    start = time.perf_counter()
    for step in actions:
        for env, action in zip(envs, step, strict=True):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
    return (time.perf_counter() - start) / len(actions)


def asynchronous(domain: str, members: int, actions: np.ndarray, work_s: float) -> tuple[float, float]:
    fns = [partial(domains.make, domain, split="train", seed=k) for k in range(members)]
    vec = AsyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP, context="spawn")
    try:
        vec.reset(seed=list(range(members)))
        start = time.perf_counter()
        for step in actions:
            vec.step_async(step)
            vec.step_wait()
        alone = (time.perf_counter() - start) / len(actions)
        start, working = time.perf_counter(), 0.0
        for step in actions:
            vec.step_async(step)
            t = time.perf_counter()
            time.sleep(work_s)
            working += time.perf_counter() - t
            vec.step_wait()
        overlapped = (time.perf_counter() - start - working) / len(actions)
    finally:
        vec.close()
    return alone, overlapped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--work-ms", type=float, default=20.0)
    parser.add_argument("--domains", default="pybullet/double_pendulum,pybullet/ant")
    args = parser.parse_args()
    print(f"K={args.members} members, {args.steps} steps, repeats: {args.repeats}, learner work {args.work_ms:g} ms")
    print(f"{'domain':<26}{'collection':<34}{'ms per step':>12}{'ratio':>8}")
    for domain in args.domains.split(","):
        shape = domains.make(domain, seed=0).action_space.shape
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (args.steps, args.members, *shape)).astype(np.float32)
        seq, alone, over = [], [], []
        for _ in range(args.repeats):
            seq.append(sequential(domain, args.members, actions))
            a, o = asynchronous(domain, args.members, actions, args.work_ms / 1000)
            alone.append(a)
            over.append(o)
        rows = [("sequential, in-process", seq), ("async, waited for", alone), ("async, overlapped (learner's)", over)]
        for i, (name, values) in enumerate(rows):
            ratio = statistics.median(v / s for v, s in zip(values, seq, strict=True))
            print(f"{domain if i == 0 else '':<26}{name:<34}{statistics.median(values) * 1e3:>12.2f}{ratio:>8.2f}")


if __name__ == "__main__":
    main()
