"""capbench agents: CLAC, SAC and MIRL as stable-baselines3 algorithms, and a plug-in point for new ones.

import algos
algos.list_agents()                                   # ['clac', 'sac', 'mirl', ...]
agent = algos.make("clac", env, seed=0, mut_inf_coef=0.5)
agent.learn(10_000); agent.predict(obs, deterministic=True); agent.save(path)
algos.CLAC("MlpPolicy", env)                          # usable like any SB3 algorithm
"""

from algos.base import NonFiniteError, RegularisedSAC
from algos.clac import CLAC
from algos.coefficient import Coefficient
from algos.information import Marginal
from algos.mirl import MIRL
from algos.registry import (
    ENTRY_POINT_GROUP,
    agent_class,
    list_agents,
    make,
    parameters,
    resolve,
    trains_as_population,
)
from algos.sac import SAC

__all__ = [
    "CLAC",
    "ENTRY_POINT_GROUP",
    "MIRL",
    "SAC",
    "Coefficient",
    "Marginal",
    "NonFiniteError",
    "RegularisedSAC",
    "agent_class",
    "list_agents",
    "make",
    "parameters",
    "resolve",
    "trains_as_population",
]
