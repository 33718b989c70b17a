"""What a policy that learned nothing scores: the floor a trained agent must clear before its claims mean anything.

Two trivial policies play the first :data:`DRAWS` draws of a robot domain's train split, on the frozen
manifest and with the episode seeds every agent met (:func:`bench.worker.evaluation.episode_seed`):

- ``zero``: the midpoint of the action box at every step (no torque: doing nothing);
- ``random``: actions uniform over the box, from a generator seeded by the draw
(:func:`bench.worker.evaluation.noise_seed`).

The claims (:mod:`bench.results.claims`) set each agent's train-split mean beside the better of the two: an agent whose
mean over seeds does not beat it with 95% confidence did not learn the task at that budget, and a comparison
that leans on it is reported as *not judged* with that reason, rather than read as robustness (a policy
that does nothing loses nothing when the physics changes). docs/fidelity.md, "Agents that did not learn".
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

import domains
from bench.plan.protocol import Protocol
from bench.worker import evaluation, policies

DRAWS = 10  # the first draws of the train split: the nominal physics, different starts
POLICIES = ("zero", "random")
LABELS = {"zero": "doing nothing", "random": "uniform random actions"}


def trivial_returns(protocol: dict[str, Any], domain: str, draws: int = DRAWS) -> dict[str, float]:
    """``{"zero": mean return, "random": mean return}`` over the first ``draws`` draws of ``domain``'s train
    split under a resolved suite's ``protocol``, memoised on what decides those episodes (a page asks for
    each domain several times)."""
    key = json.dumps(
        [protocol["domains"][domain], protocol["eval_seed"], Protocol(protocol).split_ranges, domain, draws],
        sort_keys=True,
    )
    if key not in _FLOORS:
        _FLOORS[key] = _trivial(protocol, domain, draws)
    return dict(_FLOORS[key])


_FLOORS: dict[str, dict[str, float]] = {}


def _trivial(protocol: dict[str, Any], domain: str, draws: int) -> dict[str, float]:

    (job,) = policies.eval_jobs(protocol, domain, [0])
    manifest = domains.eval_manifest(domain, job.split_of(job.train), job.eval_episodes, seed=job.eval_seed)
    env = domains.make(domain, seed=0)
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    middle = ((low + high) / 2.0).astype(np.float32)
    out = {}
    try:
        for name in POLICIES:
            totals = []
            for idx, draw in enumerate(manifest[:draws]):
                rng = np.random.default_rng(evaluation.noise_seed(job.eval_seed, job.train, idx))

                def act(obs: list, deterministic: bool, rng: np.random.Generator = rng, name: str = name) -> list:
                    return [middle if name == "zero" else rng.uniform(low, high).astype(np.float32)]

                obs, _ = env.reset(
                    seed=evaluation.episode_seed(job.eval_seed, job.train, idx), options={"params": draw}
                )
                total, _, errors = evaluation.lockstep([env], [obs], act, True)
                if errors[0] is None:
                    totals.append(total[0])
            out[name] = float(np.mean(totals)) if totals else float("nan")
    finally:
        env.close()
    return out


def floor_level(floor: dict[str, float]) -> float:
    """The floor's level: the better of the trivial policies' returns (its finite ones), NaN where it has none."""
    return max((v for v in floor.values() if np.isfinite(v)), default=float("nan"))


def floor_text(floor: dict[str, float]) -> str:
    """``doing nothing (321) and uniform random actions (245)``."""
    return " and ".join(f"{LABELS[name]} ({floor[name]:.4g})" for name in POLICIES if name in floor)
