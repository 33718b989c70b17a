"""The cost of tracing: evaluation steps per second with and without a rerun recording.

A trained-size agent (the paper's 256x256 CLAC, untrained weights: the cost does not depend on
them) acts deterministically on each domain; the same episodes run untraced and traced, in turn,
in the same process. The difference per step is the cost of tracing one step (policy statistics,
scalars, and the scene's poses). Medians of the repeats.

    python benchmarks/trace_cost.py [--steps 500] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch as th

import algos
import domains
from bench.worker import traces


def run(env, agent, steps: int, path: Path | None) -> float:
    recording = traces.EpisodeTrace(path, "bench", "random") if path else None
    obs, info = env.reset(seed=0)
    if recording:
        recording.start(0, env, info)
    start = time.perf_counter()
    for t in range(1, steps + 1):
        stats = traces.policy_stats(agent, obs) if recording else None
        action, _ = agent.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        if recording:
            recording.step(t, env, action, float(reward), stats)
        if terminated or truncated:
            obs, _ = env.reset()
    elapsed = time.perf_counter() - start
    if recording:
        recording.end()
        recording.close()
    return elapsed / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    th.set_num_threads(1)
    print(f"{args.steps} evaluation steps per run, {args.repeats} repeats (medians), CLAC 256x256, 1 torch thread")
    print(f"{'domain':<26}{'untraced us/step':>18}{'traced us/step':>16}{'cost us/step':>14}{'ratio':>8}")
    for domain_id in domains.list_domains():
        env = domains.make(domain_id, split="random", seed=0)
        agent = algos.CLAC("MlpPolicy", env, seed=0)
        agent.marginal.update(th.zeros(agent.action_space.shape), th.ones(agent.action_space.shape))
        plain, traced = [], []
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.repeats):
                plain.append(run(env, agent, args.steps, None))
                traced.append(run(env, agent, args.steps, Path(tmp) / f"{k}.rrd"))
        p, t = statistics.median(plain) * 1e6, statistics.median(traced) * 1e6
        print(f"{domain_id:<26}{p:>18.0f}{t:>16.0f}{t - p:>14.0f}{p / t:>8.2f}")
        env.close()


if __name__ == "__main__":
    main()
