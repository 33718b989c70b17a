"""What denormal floats cost a long training run, and what flushing them to zero saves.

A population of SAC with the paper's pendulum settings (256x256, batch 256, the value-network form,
K members, bf16 by default) trains ``--age`` steps, long enough for Adam's first moments of units
whose gradient stays zero to decay (by 0.9 a step) into the denormal range. From that same state
(restored afresh each time) ``--steps`` more steps are timed with denormals kept (torch's default)
and flushed to zero (``torch.set_flush_denormal(True)``, what capbench's workers do), in turn,
``--repeats`` times. Prints the denormal share of the optimizer state, member env-steps/s of both,
the median of the within-repeat ratios, and whether the two runs' network weights came out
bit-identical. One torch thread (the harness's setting).

    python benchmarks/denormal_cost.py [--members 8] [--age 3000] [--steps 200] [--repeats 3]
        [--precision bf16] [--domain pybullet/double_pendulum]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch as th

import algos
import domains
from algos.population import Population


def build(domain: str, members: int, precision: str) -> tuple[Population, list]:
    envs = [domains.make(domain, split="train", seed=k) for k in range(members)]
    models = [algos.SAC("MlpPolicy", env, seed=k, ent_coef=0.2, value_network=True) for k, env in enumerate(envs)]
    return Population(models, precision=precision), envs


def denormal_share(tensors: dict) -> float:
    tiny = th.finfo(th.float32).tiny
    total = denormal = 0
    for state in tensors["optimizers"].values():
        for per_param in state["state"].values():
            for name in ("exp_avg", "exp_avg_sq"):
                t = per_param[name]
                total += t.numel()
                denormal += int(((t != 0) & (t.abs() < tiny)).sum())
    return denormal / max(total, 1)


def timed(state: tuple, domain: str, members: int, precision: str, steps: int, flush: bool) -> tuple[float, dict]:
    population, envs = build(domain, members, precision)
    population.restore(*copy.deepcopy(state))
    population.seed(list(range(members)))
    population.start_episodes(envs, list(range(members)))
    th.set_flush_denormal(flush)
    try:
        start = time.perf_counter()
        population.learn(envs, steps)
        elapsed = time.perf_counter() - start
    finally:
        th.set_flush_denormal(False)
    return members * steps / elapsed, population.state()[0]["nets"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--age", type=int, default=3000, help="steps trained before the measurement")
    parser.add_argument("--steps", type=int, default=200, help="measured steps per member")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--precision", default="bf16")
    parser.add_argument("--domain", default="pybullet/double_pendulum")
    args = parser.parse_args()
    th.set_num_threads(1)

    population, envs = build(args.domain, args.members, args.precision)
    start = time.perf_counter()
    population.learn(envs, args.age)
    aged = population.state()
    print(
        f"{args.domain}, {args.members} members of SAC (value-network form, 256x256), {args.precision}, "
        f"aged {args.age} steps in {time.perf_counter() - start:.0f} s; 1 torch thread"
    )
    print(f"denormal share of Adam's moments after {args.age} steps: {100 * denormal_share(aged[0]):.1f}%")
    kept, flushed, ratios, identical = [], [], [], True
    for _ in range(args.repeats):
        a, nets_a = timed(aged, args.domain, args.members, args.precision, args.steps, flush=False)
        b, nets_b = timed(aged, args.domain, args.members, args.precision, args.steps, flush=True)
        kept.append(a)
        flushed.append(b)
        ratios.append(b / a)
        identical &= all(
            th.equal(x, y) for name in nets_a for x, y in zip(nets_a[name].values(), nets_b[name].values(), strict=True)
        )
    print(f"{'denormals':<12}{'member steps/s':>16}{'ratio':>8}")
    print(f"{'kept':<12}{statistics.median(kept):>16.1f}{1.0:>8.2f}")
    print(f"{'flushed':<12}{statistics.median(flushed):>16.1f}{statistics.median(ratios):>8.2f}")
    print(f"network weights after {args.steps} steps bit-identical in every repeat: {identical}")


if __name__ == "__main__":
    main()
