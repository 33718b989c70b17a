"""Steps per second of each capbench domain against the raw environment it wraps.

Random actions (pre-drawn, the same for all), episodes reset as they end, the variants
measured alternately in the same process so that machine noise hits them alike.
Every capbench reset restores, writes and reads back every parameter, which is the
whole cost of the wrapper (steps pass straight through). ``train`` (all factors 1.0)
follows the raw env's trajectory exactly, so its ratio is the wrapper's cost alone;
``random`` also changes the physics, hence episode lengths and contact work.
Medians of the repeats; each ratio is taken within one repeat. For the dm_control domains "raw"
is the dm_control task stepped directly (``dm_env`` time steps, no gymnasium at all) and
"adapter" is the gymnasium env capbench wraps (``domains.dmc_tasks.DmControlEnv``, as
``gymnasium.make`` builds it), beside "shimmy": shimmy's ``DmControlCompatibilityV0`` with
gymnasium's ``FlattenObservation``, the off-the-shelf alternative it replaced.

    python benchmarks/env_speed.py [--steps 3000] [--repeats 5] [--domains pybullet/ant,...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import domains


class DmControlLoop:
    """A dm_control task stepped directly, with the reset/step shape the timing loop expects."""

    def __init__(self, dm_env: object) -> None:
        self.dm_env = dm_env

    def reset(self, seed: int | None = None) -> None:
        self.dm_env.reset()

    def step(self, action: np.ndarray) -> tuple[None, float, bool, bool, dict]:
        timestep = self.dm_env.step(action)
        return None, timestep.reward, False, timestep.last(), {}

    def close(self) -> None:
        self.dm_env.close()


def raw_env(domain_id: str) -> gym.Env:
    domain = domains.get(domain_id)
    if domain.engine == "python":
        return domain.build()
    env = gym.make(domain.raw_id)
    env.reset(seed=0)  # PyBullet connects on the first reset; keep that out of the timing
    return env


def variants_of(domain_id: str) -> dict[str, object]:
    raw = raw_env(domain_id)
    splits = {s: domains.make(domain_id, split=s, seed=0) for s in ("train", "random")}
    if domains.get(domain_id).engine == "dm_control":
        from shimmy import DmControlCompatibilityV0

        from domains.dmc_tasks import _import_suite

        suite = _import_suite()
        shimmy = gym.wrappers.FlattenObservation(DmControlCompatibilityV0(suite.load(*raw.unwrapped.suite_task)))
        raw_loop = DmControlLoop(suite.load(*raw.unwrapped.suite_task))
        return {"raw": raw_loop, "shimmy": shimmy, "adapter": raw, **splits}
    return {"raw": raw, **splits}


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
        variants = variants_of(domain_id)
        shape = domains.make(domain_id).action_space.shape
        actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, *shape)).astype(np.float32)
        sps: dict[str, list[float]] = {name: [] for name in variants}
        for _ in range(args.repeats):
            for name, env in variants.items():
                sps[name].append(steps_per_second(env, actions))

        def ratio(name: str, sps: dict[str, list[float]] = sps) -> float:
            return statistics.median(o / r for o, r in zip(sps[name], sps["raw"], strict=True))

        adapter = (ratio("shimmy"), ratio("adapter")) if "adapter" in sps else (None, None)
        rows.append(
            (
                domain_id,
                *(statistics.median(sps[n]) for n in ("raw", "train", "random")),
                ratio("train"),
                ratio("random"),
                *adapter,
            )
        )
        for env in variants.values():
            env.close()

    print(f"steps per run: {args.steps}, repeats: {args.repeats}; medians; ratio = capbench / raw within a repeat")
    head = ("domain", "raw steps/s", "train steps/s", "random steps/s", "ratio train", "ratio random")
    head += ("shimmy/raw", "adapter/raw")
    print(f"{head[0]:<26}" + "".join(f"{h:>15}" for h in head[1:]))
    for domain_id, raw_m, train_m, random_m, r_train, r_random, r_shimmy, r_adapter in rows:
        extra = "".join("-".rjust(15) if r is None else f"{r:>15.3f}" for r in (r_shimmy, r_adapter))
        print(f"{domain_id:<26}{raw_m:>15.0f}{train_m:>15.0f}{random_m:>15.0f}{r_train:>15.3f}{r_random:>15.3f}{extra}")


if __name__ == "__main__":
    main()
