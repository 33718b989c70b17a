"""An example outside agent for capbench: stable-baselines3's TD3 with small networks.

Run a suite with it, then submit it to the suite's leaderboard:

    bench run --suite smoke --agents bench.examples.td3_agent:make_agent
    bench submit runs/smoke-<hash> --name td3-example --agent bench.examples.td3_agent:make_agent

capbench's wheel ships this file as ``bench.examples.td3_agent`` (from a checkout,
``examples.td3_agent`` names it too, as a module under the working directory).

Any callable with the signature of ``algos.make`` for one name works: it receives the
environment, the seed and the suite's overrides for this agent (its table in the suite).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import TD3
from stable_baselines3.common.base_class import BaseAlgorithm


def make_agent(env: Any, seed: int = 0, **overrides: Any) -> BaseAlgorithm:
    settings = {"learning_starts": 50, "batch_size": 64, "policy_kwargs": {"net_arch": [64, 64]}, **overrides}
    return TD3("MlpPolicy", env, seed=seed, **settings)
