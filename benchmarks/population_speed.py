"""Whole-training speed of the population trainer against plain SB3 SAC, measured in the same run.

Member env-steps per second of training (collection, buffer, one update per step) after the
warm-up, for K members of SAC with the paper's settings (256x256, batch 256, Adam 3e-4, twin
critics with target critics, as SB3's SAC), fp32 and bf16, on each domain; plain
``stable_baselines3.SAC`` (one process, one model) on the same domain is the baseline. Within
each repeat the configurations run in turn, so machine noise hits them alike; every ratio is
taken within a repeat; the table shows medians. One torch thread (the harness's setting).
"env share" is the fraction of the population's time spent stepping its members' environments:
the most that overlapping them with the learner (an asynchronous vector env) could save.

    python benchmarks/population_speed.py [--members 1,8,48] [--steps 60] [--repeats 3]
        [--domains nchain,pybullet/double_pendulum,pybullet/ant] [--precisions fp32,bf16] [--device cpu]
"""

from __future__ import annotations

import argparse
import statistics
import time

import stable_baselines3 as sb3
import torch as th

import algos
import domains
from algos.population import Population

SETTINGS = {"ent_coef": 0.2, "learning_starts": 100, "buffer_size": 20_000}


def sb3_speed(domain: str, steps: int, device: str) -> float:
    agent = sb3.SAC("MlpPolicy", domains.make(domain, split="train", seed=0), seed=0, device=device, **SETTINGS)
    agent.learn(SETTINGS["learning_starts"] + 2)
    start = time.perf_counter()
    agent.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def population_speed(domain: str, members: int, precision: str, steps: int, device: str) -> tuple[float, float]:
    envs = [domains.make(domain, split="train", seed=k) for k in range(members)]
    models = [algos.SAC("MlpPolicy", env, seed=k, **SETTINGS) for k, env in enumerate(envs)]
    population = Population(models, precision=precision, device=device)
    population.learn(envs, SETTINGS["learning_starts"] + 2)
    if device.startswith("cuda"):
        th.cuda.synchronize()
    population.env_seconds = 0.0
    start = time.perf_counter()
    population.learn(envs, steps)
    if device.startswith("cuda"):
        th.cuda.synchronize()
    elapsed = time.perf_counter() - start
    return members * steps / elapsed, population.env_seconds / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", default="1,8,48")
    parser.add_argument("--steps", type=int, default=60, help="measured steps per member, after the warm-up")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--domains", default="nchain,pybullet/double_pendulum,pybullet/ant")
    parser.add_argument("--precisions", default="fp32,bf16")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    th.set_num_threads(1)
    members = [int(k) for k in args.members.split(",")]
    precisions = args.precisions.split(",")

    print(
        f"{args.steps} steps per member after 100 warm-up steps, repeats: {args.repeats}, 1 torch thread, {args.device}"
    )
    print(f"{'domain':<26}{'trainer':<22}{'member steps/s':>16}{'ratio to SB3':>14}{'env share':>11}")
    for domain in args.domains.split(","):
        base: list[float] = []
        speeds: dict[tuple[int, str], list[float]] = {(k, p): [] for k in members for p in precisions}
        shares: dict[tuple[int, str], list[float]] = {(k, p): [] for k in members for p in precisions}
        for _ in range(args.repeats):
            base.append(sb3_speed(domain, args.steps, "cpu"))
            for k, p in speeds:
                speed, share = population_speed(domain, k, p, args.steps, args.device)
                speeds[(k, p)].append(speed)
                shares[(k, p)].append(share)
        print(f"{domain:<26}{'sb3.SAC':<22}{statistics.median(base):>16.1f}{1.0:>14.2f}")
        for (k, p), values in speeds.items():
            ratio = statistics.median(v / b for v, b in zip(values, base, strict=True))
            share = statistics.median(shares[(k, p)])
            print(
                f"{'':<26}{f'population K={k} {p}':<22}{statistics.median(values):>16.1f}{ratio:>14.2f}{share:>11.1%}"
            )


if __name__ == "__main__":
    main()
