"""capbench domains: tasks, their physical parameters and the paper's train / random / extreme splits.

    import domains
    domains.list_domains()
    env = domains.make("pybullet/ant", split="random", seed=0)
    env = domains.make("mujoco/ant", params={"friction": 1.08})
    obs, info = env.reset(seed=0); info["params"], info["physics"]
    domains.splits("pybullet/ant"); domains.eval_manifest("pybullet/ant", "extreme", n=100, seed=0)

Every domain is also a gymnasium id: ``gymnasium.make("capbench/pybullet-ant-v0", split="random")``.
"""

from domains.domain import Domain
from domains.env import ObservedParams, ParametrisedEnv, describe, make, observed_names
from domains.parameters import FACTOR_RANGE, Parameter
from domains.registry import (
    DomainUnavailable,
    Requirement,
    available_domains,
    eval_manifest,
    get,
    gym_id,
    list_domains,
    register,
    split_of,
    splits,
    unavailable,
)
from domains.splits import SPLIT_NAMES, Split, parse_ranges

# Each module registers its domains on import; this order is the order of list_domains().
# isort: off
from domains import nchain, pybullet_tasks, mujoco_tasks, dmc_tasks  # noqa: F401
# isort: on

__all__ = [
    "FACTOR_RANGE",
    "SPLIT_NAMES",
    "Domain",
    "DomainUnavailable",
    "ObservedParams",
    "Parameter",
    "ParametrisedEnv",
    "Requirement",
    "Split",
    "available_domains",
    "describe",
    "eval_manifest",
    "get",
    "gym_id",
    "list_domains",
    "make",
    "observed_names",
    "parse_ranges",
    "register",
    "split_of",
    "splits",
    "unavailable",
]
