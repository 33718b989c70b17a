"""Agents by name: the built-ins, ``module:callable`` paths and the ``capbench.agents`` entry points."""

from __future__ import annotations

import importlib
import inspect
import os
import sys
import typing
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm

from algos.base import RegularisedSAC
from algos.clac import CLAC
from algos.mirl import MIRL
from algos.sac import SAC

ENTRY_POINT_GROUP = "capbench.agents"

AgentFactory = Callable[..., BaseAlgorithm]

BUILTIN: dict[str, type[BaseAlgorithm]] = {"clac": CLAC, "sac": SAC, "mirl": MIRL}

#: each built-in agent's coefficient parameter (what a suite's per-domain ``coef`` sets)
COEF_PARAM: dict[str, str] = {"sac": "ent_coef", "clac": "mut_inf_coef", "mirl": "mut_inf_coef"}


def _plugins() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in BUILTIN}


def list_agents() -> list[str]:
    """The built-in agents, then those installed through the ``capbench.agents`` entry-point group."""
    return [*BUILTIN, *sorted(_plugins())]


def _load_path(path: str) -> AgentFactory:
    module_name, _, attr = path.partition(":")
    # Modules in the working directory are importable by path, as with `uvicorn module:app`, but only
    # while this import runs: left on the path, a bench.py or torch.py there would shadow capbench's own
    # modules in this process and in the workers, which start with this process's path.
    cwd = os.getcwd()
    added = cwd not in sys.path
    if added:
        sys.path.append(cwd)
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"agent {path!r}: cannot import module {module_name!r} ({err})") from err
    except Exception as err:  # the module's own code failed: name it and its exception, not a traceback
        raise ValueError(
            f"agent {path!r}: importing module {module_name!r} raised {type(err).__name__}: {err}; fix the module"
        ) from err
    finally:
        if added and cwd in sys.path:
            sys.path.remove(cwd)
    try:
        factory = getattr(module, attr)
    except AttributeError:
        raise ValueError(f"agent {path!r}: module {module_name!r} has no attribute {attr!r}") from None
    if not callable(factory):
        raise ValueError(f"agent {path!r} is not callable; it must have the signature of algos.make")
    return factory


def _loaded(name: str) -> Any:
    """What an agent name names: a built-in's class, or a plug-in's callable (a factory, or an SB3 class)."""
    if name in BUILTIN:
        return BUILTIN[name]
    if ":" in name:
        return _load_path(name)
    plugins = _plugins()
    if name in plugins:
        return plugins[name].load()
    raise ValueError(
        f"unknown agent {name!r}; known: {', '.join(list_agents())} "
        "(or a 'package.module:callable' path, or a package declaring the 'capbench.agents' entry point)"
    )


def _is_algorithm_class(value: Any) -> bool:
    return isinstance(value, type) and issubclass(value, BaseAlgorithm)


def resolve(name: str) -> AgentFactory:
    """The factory behind an agent name: ``factory(env, seed=..., **overrides)`` returns an SB3 algorithm.

    A name may point at an SB3 algorithm class instead of a factory (``my_pkg.agents:MySAC``): it is then built
    as the built-ins are, ``cls("MlpPolicy", env, seed=seed, **overrides)``."""
    loaded = _loaded(name)
    if _is_algorithm_class(loaded):
        return lambda env, seed=0, **overrides: loaded("MlpPolicy", env, seed=seed, **overrides)
    return loaded


def agent_class(name: str) -> type[BaseAlgorithm] | None:
    """The SB3 class agent ``name`` builds, where that is known without building one: a built-in's class, a
    plug-in that names its class, or the return annotation of a plug-in's factory; ``None`` otherwise."""
    loaded = _loaded(name)
    if _is_algorithm_class(loaded):
        return loaded
    try:
        returned = typing.get_type_hints(loaded).get("return")
    except Exception:  # an annotation that does not evaluate: the class is not known
        return None
    return returned if _is_algorithm_class(returned) else None


def trains_as_population(name: str) -> bool:
    """Whether the population trainer can train agent ``name``: what it builds is a :class:`RegularisedSAC`
    (the built-ins, or a plug-in subclass with its own :class:`~algos.definition.Definition`), whatever its name.
    Whether its settings are ones the population implements is checked on a built model
    (:func:`algos.bridge.check_supported`)."""
    cls = agent_class(name)
    return cls is not None and issubclass(cls, RegularisedSAC)


#: passed by the harness itself, never by a suite
HARNESS_ARGUMENTS = frozenset({"self", "policy", "env", "seed"})


def parameters(name: str) -> set[str] | None:
    """The keyword overrides agent ``name`` accepts, or ``None`` when it takes any (``**kwargs`` to the end).

    A class's constructors (a built-in's, or a plug-in named by its class) are followed down its classes while
    each passes ``**kwargs`` on (CLAC -> RegularisedSAC -> SB3's SAC), so a misspelt keyword is caught before
    any training.
    """
    loaded = _loaded(name)
    classes = loaded.__mro__ if _is_algorithm_class(loaded) else ()
    calls = [vars(c)["__init__"] for c in classes if "__init__" in vars(c)] or [loaded]
    accepted: set[str] = set()
    for call in calls:
        try:
            signature = inspect.signature(call)
        except (TypeError, ValueError):
            return None
        kinds = {p.kind for p in signature.parameters.values()}
        accepted |= {
            p.name
            for p in signature.parameters.values()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and not p.name.startswith("_")
        }
        if inspect.Parameter.VAR_KEYWORD not in kinds:
            return accepted - HARNESS_ARGUMENTS
    return None


def make(name: str, env: Any, seed: int = 0, **overrides: Any) -> BaseAlgorithm:
    """Build agent ``name`` on ``env`` with ``seed``; ``overrides`` go to its constructor."""
    agent = resolve(name)(env, seed=seed, **overrides)
    if not isinstance(agent, BaseAlgorithm):
        raise ValueError(f"agent {name!r} returned {type(agent).__name__}, not a stable-baselines3 BaseAlgorithm")
    return agent
