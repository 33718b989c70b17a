"""Seeded PyBullet episodes, one per domain and split: recorded once on the reference engine, compared everywhere.

The reference is pybullet 3.2.7 on Python 3.11 with ``pybullet_envs_gymnasium`` 0.6.0, the
engine of every committed PyBullet result. ``tests/domains/test_bullet_engines.py`` replays
the same episodes on whatever engine is installed (the fork ``pybullet-arm64`` on 3.12+) and
requires the same draws, physics read-back, observations and rewards.

    python -m tests.domains.bullet_reference    # rewrite tests/domains/data/bullet_reference.npz
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

import domains

PATH = Path(__file__).parent / "data" / "bullet_reference.npz"
DOMAINS = ("pybullet/ant", "pybullet/double_pendulum")
SPLITS = ("train", "random", "extreme")
STEPS = 150  # far past where two engines that differ in any contact or integration step have visibly diverged


def engine() -> str:
    """The installed Bullet distribution and version, e.g. ``pybullet 3.2.7``."""
    for dist in ("pybullet", "pybullet-arm64"):
        try:
            return f"{dist} {metadata.version(dist)}"
        except metadata.PackageNotFoundError:
            continue
    return "no bullet"


def episode(domain_id: str, split: str) -> dict[str, np.ndarray]:
    """``STEPS`` steps of seeded uniform actions, reset (a new draw of the split) whenever an episode ends."""
    env = domains.make(domain_id, split=split, seed=11)
    try:
        obs, info = env.reset(seed=5)
        rng = np.random.default_rng(7)
        observations, rewards, params, physics = [obs], [], [], []

        def read(info: dict) -> None:
            params.append([info["params"][k] for k in sorted(info["params"])])
            physics.append(np.concatenate([np.ravel(info["physics"][k]) for k in sorted(info["physics"])]))

        read(info)
        for _ in range(STEPS):
            action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(env.action_space.dtype)
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            if terminated or truncated:
                obs, info = env.reset()
                read(info)
            observations.append(obs)
        return {
            "params": np.asarray(params, dtype=np.float64),
            "physics": np.asarray(physics, dtype=np.float64),
            "obs": np.asarray(observations, dtype=np.float64),
            "rewards": np.asarray(rewards, dtype=np.float64),
        }
    finally:
        env.close()


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for domain_id in DOMAINS:
        for split in SPLITS:
            for key, value in episode(domain_id, split).items():
                out[f"{domain_id}|{split}|{key}"] = value
    return out


if __name__ == "__main__":
    here = f"{engine()}, Python {platform.python_version()}"
    if not engine().startswith("pybullet 3.2.7") or sys.version_info[:2] != (3, 11):
        sys.exit(f"the reference is recorded on pybullet 3.2.7 under Python 3.11, not {here}")
    PATH.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATH, recorded_on=np.array(here), **record())
    print(f"wrote {PATH} ({here})")
