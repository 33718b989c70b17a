"""Steps per second of each capbench domain against the raw environment it wraps.

Random actions (pre-drawn, the same for all), episodes reset as they end, the variants
measured alternately in the same process so that machine noise hits them alike.
Every capbench reset restores, writes and reads back every parameter, which is the
whole cost of the wrapper (steps pass straight through). ``train`` (all factors 1.0)
follows the raw env's trajectory exactly, so its ratio is the wrapper's cost alone;
``random`` also changes the physics, hence episode lengths and contact work.
Medians of the repeats; each ratio is taken within one repeat.

    python benchmarks/env_speed.py [--steps 3000] [--repeats 5] [--domains pybullet/ant,...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import domains


def raw_env(domain_id: str) -> gym.Env:
    domain = domains.get(domain_id)
    if domain.engine == "python":
        return domain.build()
    env = gym.make(domain.raw_id)
    env.reset(seed=0)  # PyBullet connects on the first reset; keep that out of the timing
    return env


def steps_per_second(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--domains", default=",".join(domains.list_domains()))
    args = parser.parse_args()

    rows = []
    for domain_id in args.domains.split(","):
        raw = raw_env(domain_id)
        variants = {"raw": raw, **{s: domains.make(domain_id, split=s, seed=0) for s in ("train", "random")}}
        actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, *raw.action_space.shape)).astype(np.float32)
        sps: dict[str, list[float]] = {name: [] for name in variants}
        for _ in range(args.repeats):
            for name, env in variants.items():
                sps[name].append(steps_per_second(env, actions))
        ratio = {
            s: statistics.median(o / r for o, r in zip(sps[s], sps["raw"], strict=True)) for s in ("train", "random")
        }
        rows.append((domain_id, *(statistics.median(sps[n]) for n in variants), ratio["train"], ratio["random"]))
        for env in variants.values():
            env.close()

    print(f"steps per run: {args.steps}, repeats: {args.repeats}; medians; ratio = capbench / raw within a repeat")
    head = ("domain", "raw steps/s", "train steps/s", "random steps/s", "ratio train", "ratio random")
    print(f"{head[0]:<26}" + "".join(f"{h:>15}" for h in head[1:]))
    for domain_id, raw_m, train_m, random_m, r_train, r_random in rows:
        print(f"{domain_id:<26}{raw_m:>15.0f}{train_m:>15.0f}{random_m:>15.0f}{r_train:>15.3f}{r_random:>15.3f}")


if __name__ == "__main__":
    main()
