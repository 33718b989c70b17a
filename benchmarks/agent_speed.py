"""Training speed (environment steps per second) of plain SB3 SAC against algos.SAC, CLAC and MIRL.

Same environment, budget, network (the paper's 256x256, batch 256, one update per step)
and one torch thread; the agents are run in turn within each repeat so that machine noise
hits them alike; each ratio to plain SB3 SAC is taken within a repeat; medians.

    python benchmarks/agent_speed.py [--steps 1500] [--repeats 3] [--domain pybullet/double_pendulum]
"""

from __future__ import annotations

import argparse
import statistics
import time

import stable_baselines3 as sb3
import torch as th

import algos
import domains

AGENTS = {
    "sb3.SAC": lambda env: sb3.SAC("MlpPolicy", env, seed=0, ent_coef=0.2),
    "algos.SAC": lambda env: algos.SAC("MlpPolicy", env, seed=0, ent_coef=0.2),
    "algos.CLAC": lambda env: algos.CLAC("MlpPolicy", env, seed=0, mut_inf_coef=0.2),
    "algos.MIRL": lambda env: algos.MIRL("MlpPolicy", env, seed=0, mut_inf_coef=0.2),
    "algos.CLAC v1": lambda env: algos.CLAC("MlpPolicy", env, seed=0, mut_inf_coef=0.2, value_network=True),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--domain", default="pybullet/double_pendulum")
    args = parser.parse_args()
    th.set_num_threads(1)

    sps: dict[str, list[float]] = {name: [] for name in AGENTS}
    for _ in range(args.repeats):
        for name, build in AGENTS.items():
            agent = build(domains.make(args.domain, seed=0))
            start = time.perf_counter()
            agent.learn(args.steps)
            sps[name].append(args.steps / (time.perf_counter() - start))

    print(f"domain: {args.domain}, {args.steps} steps (learning_starts 100), repeats: {args.repeats}, 1 torch thread")
    print(f"{'agent':<16}{'steps/s (median)':>18}{'ratio to sb3.SAC':>18}")
    for name, values in sps.items():
        ratio = statistics.median(v / b for v, b in zip(values, sps["sb3.SAC"], strict=True))
        print(f"{name:<16}{statistics.median(values):>18.1f}{ratio:>18.3f}")


if __name__ == "__main__":
    main()
