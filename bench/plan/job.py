"""What a run is made of: its jobs, the populations they train in, and the plan that names the run.

A :class:`Job` is one (domain, agent, seed) with everything that decides its result; a
:class:`PopulationJob` the seeds of one (domain, agent) trained together; a :class:`Plan` a suite
resolved with the command line's overrides (:func:`bench.plan.suite.resolve`): its jobs, how they train,
and the hash of all that (with the :func:`versions` of the libraries that decide results), which
names the run directory.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from dataclasses import asdict, dataclass, field
from importlib import metadata
from typing import Any, Literal

import domains

Mode = Literal["deterministic", "stochastic"]
#: the evaluation modes, in the order every table and store lists them
MODES: tuple[Mode, ...] = ("deterministic", "stochastic")
Precision = Literal["fp32", "bf16"]
PRECISIONS: tuple[Precision, ...] = ("fp32", "bf16")
#: the population trainer's precision unless ``--precision`` says otherwise, and every per-job run's
DEFAULT_PRECISION: Precision = "fp32"
Pairing = Literal["split", "start"]

VERSIONED = ("capbench", "stable-baselines3", "torch", "gymnasium", "pybullet", "mujoco", "dm-control", "numpy")


@dataclass(frozen=True)
class Job:
    """One training run and its evaluation: (domain, agent, seed) with everything that decides it."""

    job_id: str
    domain: str
    agent: str
    seed: int
    steps: int
    chunks: int
    blocks: int
    agent_kwargs: dict[str, Any]
    splits: tuple[str, ...]
    eval_episodes: int
    eval_seed: int
    trace: int
    block_warmup: bool = False
    eval_modes: tuple[str, ...] = ("deterministic",)
    train: str = "train"  # the split the agent trains on: domain-randomised training when not "train"
    # the splits the suite defines that this job uses: {name: {parameter: [[lo, hi], ...]}}
    split_ranges: dict[str, dict[str, list[list[float]]]] = field(default_factory=dict)
    # protocol version 2 (docs/analysis-plan.md): "start" gives draw i of every split train draw i's reset seed
    # and noise stream ("split": each split's draws their own, the protocol-1 design)
    eval_pairing: str = "split"
    eval_batch: int = 1  # draws of a split each policy steps through together (one [members, draws] forward)
    observe_params: bool = False  # the factors in force appended to the observation (domains.ObservedParams)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        if not self.observe_params:  # added later: a job without it stores (and hashes) as before
            del data["observe_params"]
        return data

    def make_env(self, split: str | None = None, seed: int | None = None) -> Any:
        """This job's environment (seeded with the job's seed unless ``seed`` says), drawing from ``split``
        (a name of :meth:`split_of`; none: nominal), observing the factors in force where the job does."""
        chosen = None if split is None else self.split_of(split)
        return domains.make(
            self.domain, split=chosen, seed=self.seed if seed is None else seed, observe_params=self.observe_params
        )

    def split_of(self, name: str) -> Any:
        """The :class:`domains.Split` named ``name`` for this job: one its suite defines, or the domain's."""

        return domains.split_of(self.domain, name, self.split_ranges)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Job:
        tuples = {k: tuple(data[k]) for k in ("splits", "eval_modes") if k in data}  # JSON gives lists
        return cls(**{**data, **tuples})


@dataclass(frozen=True)
class PopulationJob:
    """The seeds of one (domain, agent) trained together as a population (:mod:`algos.population`).

    Its members are ordinary jobs: each gets its own result, stored under its own job id, exactly as
    the per-job path stores it. Only the checkpoints are the population's (``checkpoints/<job_id>/``).
    """

    job_id: str
    jobs: tuple[Job, ...]
    precision: Precision = DEFAULT_PRECISION
    device: str = "cpu"

    @property
    def steps(self) -> int:
        return sum(j.steps for j in self.jobs)

    def to_dict(self) -> dict[str, Any]:
        return {
            "job_id": self.job_id,
            "members": [j.to_dict() for j in self.jobs],
            "precision": self.precision,
            "device": self.device,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PopulationJob:
        jobs = tuple(Job.from_dict(j) for j in data["members"])
        return cls(data["job_id"], jobs, data["precision"], data["device"])


TRAINERS = ("population", "sb3")


@dataclass(frozen=True)
class Plan:
    """A suite resolved with its overrides: the jobs of one run directory."""

    suite: str
    description: str
    scale: float
    resolved: dict[str, Any]
    jobs: tuple[Job, ...] = field(repr=False)
    device: str = "cpu"  # where population jobs train; only its type ("cpu", "cuda") is in the identity

    @property
    def training(self) -> dict[str, Any]:
        """How the agents train: ``{"trainer": {agent: "population"|"sb3"}, "precision", "device", ...}``."""
        default = {
            "trainer": {a: "sb3" for a in self.resolved["agents"]},
            "precision": DEFAULT_PRECISION,
            "device": "cpu",
        }
        return self.resolved.get("training", default)

    def trainer(self, agent: str) -> str:
        return self.training["trainer"].get(agent, "sb3")

    def units(self) -> list[Job | PopulationJob]:
        """What the executor runs: each job of an agent on the per-job path, and for each (domain, agent)
        on the population path its seeds in populations of at most ``members_per_job``."""
        units: list[Job | PopulationJob] = []
        groups: dict[tuple[str, str], list[Job]] = {}
        for job in self.jobs:
            if self.trainer(job.agent) == "population":
                groups.setdefault((job.domain, job.agent), []).append(job)
            else:
                units.append(job)
        size = self.training.get("members_per_job")
        for members in groups.values():
            members.sort(key=lambda j: j.seed)
            step = size or len(members)
            for i in range(0, len(members), step):
                part = members[i : i + step]
                stem = part[0].job_id[: -len(f"-s{part[0].seed}")]
                job_id = f"{stem}-pop-s{part[0].seed}-{part[-1].seed}"
                units.append(PopulationJob(job_id, tuple(part), self.training["precision"], self.device))
        return units

    @property
    def identity(self) -> dict[str, Any]:
        return {"resolved": self.resolved, "versions": versions()}

    @property
    def hash(self) -> str:
        canonical = json.dumps(self.identity, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:10]

    @property
    def dirname(self) -> str:
        return f"{self.suite}-{self.hash}"


# A distribution that may be had under another name: what the run identity records for it then.
# (On Python 3.12+ the PyBullet engine is the fork pybullet-arm64, docs/install.md.)
ALTERNATIVES = {"pybullet": ("pybullet-arm64",)}


def versions() -> dict[str, str]:
    """The versions that make a run's identity: a run made on other versions never resumes into it.

    A distribution had under another name is recorded as ``"<name> <version>"``, e.g. ``pybullet``:
    ``"pybullet-arm64 3.2.8"``; one that is missing altogether as ``"absent"``.
    """
    out = {}
    for dist in VERSIONED:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "absent"
            for other in ALTERNATIVES.get(dist, ()):
                with contextlib.suppress(metadata.PackageNotFoundError):
                    out[dist] = f"{other} {metadata.version(other)}"
                    break
    return out
