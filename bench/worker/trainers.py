"""The two trainers behind one interface: what :mod:`bench.worker.jobs` and :mod:`bench.worker.checkpoints` drive.

A *unit* of work is one job (:class:`~bench.plan.suite.Job`: one seed of one agent, trained by SB3 in its
own process; every plug-in agent) or a population job (:class:`~bench.plan.suite.PopulationJob`: several
seeds of one built-in agent trained together by :class:`algos.population.Population`). Both give a
:class:`Trainer`: its members' jobs, environments and SB3 models, its state as data for a checkpoint,
``start_chunk`` (the chunk's seeds, its N-chain block, a new episode), ``learn``, the members' logged
quantities and their policies as data. Nothing above this module asks which trainer it has.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import algos
from algos import policy
from algos.base import silent_logger
from algos.population import Population
from bench.plan.job import Job, PopulationJob
from bench.worker import checkpoints
from domains.splits import stream_seed

EpisodeCallback = Callable[[int, int, float, int], None]  # (member, timestep, return, length)
Data = dict[str, Any]  # tensors, or JSON-able values
Arrays = dict[str, np.ndarray]  # replay rows

#: in every checkpoint's progress record from the version on which the sb3 trainer draws its random
#: numbers as a population member does (docs/agents.md); a per-job checkpoint without it predates that
DRAWS = "member-streams"


def chunk_seed(seed: int, chunk: int) -> int:
    return int(stream_seed(seed, chunk, "capbench/chunk").generate_state(1)[0] % (2**31 - 1))


def set_block(env: Any, job: Job, chunk: int) -> None:
    """N-chain: the hidden values of the block this chunk belongs to (block 0: those of make(seed))."""
    if job.blocks <= 1:
        return
    block = chunk * job.blocks // job.chunks
    if block > 0:
        env.unwrapped.resample(np.random.default_rng(stream_seed(job.seed, block, "capbench/block")))


class Trainer(Protocol):
    """What the harness needs of a trainer; :class:`SB3Trainer` and :class:`PopulationTrainer` give it."""

    jobs: tuple[Job, ...]
    envs: list[Any]  # each member's train-split environment
    models: list[Any]  # each member's SB3 model (filled by finish() for a population)

    @property
    def num_timesteps(self) -> int: ...

    @property
    def learning_starts(self) -> int | None: ...

    @learning_starts.setter
    def learning_starts(self, value: int) -> None: ...

    @property
    def buffer_size(self) -> int: ...

    def state(self) -> tuple[Data, Data, Arrays, Data]:
        """``(tensors, attributes, replay arrays, replay position)``: a checkpoint's contents."""
        ...

    def restore(self, tensors: Data, attributes: Data, arrays: Arrays | None, position: Data | None) -> None: ...

    def counted_timesteps(self, attributes: dict[str, Any]) -> Any:
        """The step counter a checkpoint's attributes hold (checked against its progress record)."""
        ...

    def resume_note(self, progress: dict[str, Any]) -> str | None:
        """What a user should know about continuing from this checkpoint's progress record, if anything."""
        ...

    def start_chunk(self, chunk: int) -> None: ...

    def learn(self, steps: int, on_episode: EpisodeCallback, on_step: Callable[[int], None]) -> None: ...

    def logs(self) -> list[dict[str, float]]:
        """Each member's ``train/`` quantities of the last update (empty before the first)."""
        ...

    def finish(self) -> None:
        """After training: the members' SB3 models hold their final state; N-chain: the final block's chain."""
        ...

    def policies(self) -> list[Any]:
        """Each member's actor as :class:`algos.policy.Policy`; ``PolicyError`` when it cannot be kept as data."""
        ...


class SB3Trainer:
    """One job's agent, trained by its own ``learn()`` (the ``sb3`` trainer, and every plug-in agent)."""

    def __init__(self, job: Job, env: Any, venv: Any) -> None:

        self.jobs = (job,)
        self.envs = [env]
        self.venv = venv

        self.model = algos.make(job.agent, venv, seed=job.seed, **copy.deepcopy(job.agent_kwargs))
        if (logger := silent_logger(self.model)) is not None:  # a plug-in's SB3 logger would litter /tmp
            self.model.set_logger(logger)
        self.models = [self.model]
        self._reset = True

    @property
    def num_timesteps(self) -> int:
        return int(self.model.num_timesteps)

    @property
    def learning_starts(self) -> int | None:
        return getattr(self.model, "learning_starts", None)

    @learning_starts.setter
    def learning_starts(self, value: int) -> None:
        self.model.learning_starts = value

    @property
    def buffer_size(self) -> int:
        return int(self.model.replay_buffer.buffer_size)

    def state(self) -> tuple[Data, Data, Arrays, Data]:
        tensors, attributes = checkpoints.agent_state(self.model)
        arrays, position = checkpoints.buffer_arrays(self.model.replay_buffer)
        return tensors, attributes, arrays, position

    def restore(self, tensors: Data, attributes: Data, arrays: Arrays | None, position: Data | None) -> None:
        checkpoints.restore_agent(self.model, tensors, attributes)
        if arrays is not None and position is not None:
            checkpoints.restore_buffer(self.model.replay_buffer, arrays, position)

    def counted_timesteps(self, attributes: dict[str, Any]) -> Any:
        plain = attributes.get("plain")
        return plain.get("num_timesteps") if isinstance(plain, dict) else None

    def resume_note(self, progress: dict[str, Any]) -> str | None:
        if progress.get("draws") == DRAWS:
            return None
        return (
            "its checkpoint was written before the sb3 trainer drew its random numbers as a population member "
            "does; the rest of the job draws the new way, so its results are those of neither version's "
            "uninterrupted run (rerun it in a new run directory for either)"
        )

    def start_chunk(self, chunk: int) -> None:
        job = self.jobs[0]
        self.model.set_random_seed(chunk_seed(job.seed, chunk))
        self.model._last_obs = None  # a new episode at every chunk start, resumed or not
        set_block(self.envs[0], job, chunk)
        self._reset = chunk == 0

    def learn(self, steps: int, on_episode: EpisodeCallback, on_step: Callable[[int], None]) -> None:

        class Callback(BaseCallback):
            def _on_step(self) -> bool:
                for info in self.locals["infos"]:
                    if "episode" in info:
                        on_episode(0, int(self.num_timesteps), float(info["episode"]["r"]), int(info["episode"]["l"]))
                on_step(int(self.num_timesteps))
                return True

        self.model.learn(steps, callback=Callback(), reset_num_timesteps=self._reset)

    def logs(self) -> list[dict[str, float]]:
        return [{k: float(v) for k, v in self.model.logger.name_to_value.items() if k.startswith("train/")}]

    def finish(self) -> None:
        job = self.jobs[0]
        if job.blocks > 1:  # evaluate "train" on the final block's chain
            set_block(self.envs[0], job, job.chunks - 1)

    def policies(self) -> list[Any]:

        return [policy.export(self.model)]


class PopulationTrainer:
    """A population job: its members' seeds trained together by :class:`algos.population.Population`.

    Each member keeps what its per-job run would have: its own train-split environment seeded by its
    seed, its chunk seeds, its N-chain blocks and block warm-up.
    """

    def __init__(self, unit: PopulationJob, envs: list[Any]) -> None:

        self.unit = unit
        self.jobs = unit.jobs
        self.envs = envs
        self.models = [
            algos.make(j.agent, env, seed=j.seed, **copy.deepcopy(j.agent_kwargs))
            for j, env in zip(self.jobs, envs, strict=True)
        ]
        self.population = Population(self.models, precision=unit.precision, device=unit.device)
        for m in self.models:
            m.replay_buffer = None  # the population holds the members' buffers

    @property
    def num_timesteps(self) -> int:
        return int(self.population.num_timesteps)

    @property
    def learning_starts(self) -> int | None:
        return self.population.learning_starts

    @learning_starts.setter
    def learning_starts(self, value: int) -> None:
        self.population.learning_starts = value

    @property
    def buffer_size(self) -> int:
        return int(self.population.buffer_size)

    def state(self) -> tuple[Data, Data, Arrays, Data]:
        return self.population.state()

    def restore(self, tensors: Data, attributes: Data, arrays: Arrays | None, position: Data | None) -> None:
        self.population.restore(tensors, attributes, arrays, position)

    def counted_timesteps(self, attributes: dict[str, Any]) -> Any:
        return attributes.get("num_timesteps")

    def resume_note(self, progress: dict[str, Any]) -> str | None:
        return None  # a population has always drawn this way

    def start_chunk(self, chunk: int) -> None:
        seeds = [chunk_seed(j.seed, chunk) for j in self.jobs]
        self.population.seed(seeds)
        for env, job in zip(self.envs, self.jobs, strict=True):
            set_block(env, job, chunk)
        self.population.start_episodes(self.envs, seeds)  # a new episode at every chunk start, resumed or not

    def learn(self, steps: int, on_episode: EpisodeCallback, on_step: Callable[[int], None]) -> None:
        self.population.learn(self.envs, steps, on_episode=on_episode, on_step=on_step)

    def logs(self) -> list[dict[str, float]]:
        return self.population.logs()

    def finish(self) -> None:
        for k, job in enumerate(self.jobs):
            self.population.export(k, self.models[k])
            if job.blocks > 1:  # evaluate "train" on the final block's chain
                set_block(self.envs[k], job, job.chunks - 1)

    def policies(self) -> list[Any]:
        return self.population.policies()


def builder(unit: Job | PopulationJob) -> Callable[[], Trainer]:
    """A function that builds the unit's trainer afresh (from the run's suite, never from a checkpoint);
    the environments are made once and shared by every build."""

    if isinstance(unit, PopulationJob):
        envs = [j.make_env(j.train) for j in unit.jobs]
        return lambda: PopulationTrainer(unit, envs)

    env = unit.make_env(unit.train)
    venv = DummyVecEnv([lambda: Monitor(env)])
    return lambda: SB3Trainer(unit, env, venv)
