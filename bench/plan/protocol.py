"""The protocol of a resolved suite, typed: what decides a job's training budget and its evaluation episodes.

A run's resolved suite (``Plan.resolved``), an entry's ``protocol`` and a board's official suite are the same
canonical JSON: its hash names run directories and suites, so it is kept as it is (:attr:`Protocol.data`,
never rewritten) and :class:`Protocol` reads it through typed properties, with each key's default in one
place. Keys added after the first landing (``eval_modes``, ``eval_pairing``, ``eval_batch``,
``split_ranges``, a domain's ``train``, ``block_warmup``, ``blocks`` and ``first_seed``) are absent from the JSON
when they have their default, so older runs and entries keep their hashes; this is where those defaults live.

:meth:`Protocol.job` is the one way to make a :class:`~bench.plan.job.Job`: the run's own jobs
(:func:`bench.plan.suite.resolve`), the evaluation jobs of ``verify`` and ``bench reevaluate``
(:func:`bench.worker.policies.eval_jobs`) and an entry materialised as a run
(:func:`bench.boards.submission.materialise`) are all made here.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from bench.plan.job import Job, Mode, Pairing

Ranges = dict[str, dict[str, list[list[float]]]]  # {split: {parameter: [[lo, hi], ...]}}


@dataclass(frozen=True)
class DomainProtocol:
    """One domain's part of a protocol: its budget, seeds, splits and evaluation draws."""

    domain: str
    data: Mapping[str, Any]

    @property
    def steps(self) -> int:
        return int(self.data["steps"])

    @property
    def splits(self) -> tuple[str, ...]:
        return tuple(self.data["splits"])

    @property
    def eval_episodes(self) -> int:
        return int(self.data["eval_episodes"])

    @property
    def first_seed(self) -> int:
        """The first seed number (a run of more seeds of a protocol starts past 0: ``--first-seed``)."""
        return int(self.data.get("first_seed", 0))

    @property
    def seed_numbers(self) -> range:
        """The seeds the domain trains: ``seeds`` of them from :attr:`first_seed`."""
        return range(self.first_seed, self.first_seed + int(self.data["seeds"]))

    @property
    def blocks(self) -> int:
        return int(self.data.get("blocks", 1))

    @property
    def train(self) -> str:
        """The split the agent trains on (domain-randomised training when not ``"train"``)."""
        return str(self.data.get("train", "train"))

    @property
    def block_warmup(self) -> bool:
        return bool(self.data.get("block_warmup", False))

    @property
    def observe_params(self) -> bool:
        """Whether the agents see the factors in force at the end of the observation (context visible)."""
        return bool(self.data.get("observe_params", False))


@dataclass(frozen=True)
class Protocol:
    """A resolved suite's protocol, read through typed properties (:attr:`data` is the canonical JSON)."""

    data: Mapping[str, Any]

    @property
    def checkpoints(self) -> int:
        return int(self.data["checkpoints"])

    @property
    def eval_seed(self) -> int:
        return int(self.data["eval_seed"])

    @property
    def eval_modes(self) -> tuple[Mode, ...]:
        return tuple(self.data.get("eval_modes", ["deterministic"]))

    @property
    def eval_pairing(self) -> Pairing:
        """``"start"`` (protocol 2): draw i of every split starts from train draw i's start state; ``"split"``
        (protocol 1): each split's draws their own."""
        return self.data.get("eval_pairing", "split")

    @property
    def eval_batch(self) -> int:
        return int(self.data.get("eval_batch", 1))

    @property
    def split_ranges(self) -> Ranges:
        """The splits the suite defines itself (``{}`` when it uses the domains' own)."""
        return self.data.get("split_ranges") or {}

    def domain(self, domain: str) -> DomainProtocol:
        return DomainProtocol(domain, self.data["domains"][domain])

    @property
    def context_visible(self) -> list[str]:
        """The domains trained and evaluated with the context visible: the agents observe the factors in force
        (``observe_params``, docs/domains.md). None for a protocol without domains (a schema-1 entry's ``{}``)."""
        return [d for d in self.data.get("domains", {}) if self.domain(d).observe_params]

    def ranges_for(self, domain: str) -> Ranges:
        """The suite's own splits that ``domain`` uses (its evaluation splits and the split it trains on)."""
        plan = self.domain(domain)
        return {n: self.split_ranges[n] for n in dict.fromkeys([*plan.splits, plan.train]) if n in self.split_ranges}

    def job(
        self,
        domain: str,
        seed: int,
        *,
        job_id: str,
        agent: str = "-",
        agent_kwargs: Mapping[str, Any] | None = None,
        trace: int = 0,
        chunks: int | None = None,
        eval_modes: tuple[str, ...] | None = None,
    ) -> Job:
        """The job of (``domain``, ``agent``, ``seed``) under this protocol. Its training chunks are the
        N-chain's blocks, else the suite's checkpoints (at most one per step), unless ``chunks`` says;
        ``eval_modes`` (default: the protocol's) narrows the evaluation to the modes an entry kept."""
        plan = self.domain(domain)
        if chunks is None:
            chunks = plan.blocks if plan.blocks > 1 else min(self.checkpoints, plan.steps)
        return Job(
            job_id=job_id,
            domain=domain,
            agent=agent,
            seed=int(seed),
            steps=plan.steps,
            chunks=chunks,
            blocks=plan.blocks,
            agent_kwargs=copy.deepcopy(dict(agent_kwargs or {})),  # nothing shared with the protocol's identity
            splits=plan.splits,
            eval_episodes=plan.eval_episodes,
            eval_seed=self.eval_seed,
            trace=trace,
            block_warmup=plan.block_warmup,
            eval_modes=tuple(eval_modes) if eval_modes is not None else self.eval_modes,
            train=plan.train,
            split_ranges=copy.deepcopy(self.ranges_for(domain)),
            eval_pairing=self.eval_pairing,
            eval_batch=self.eval_batch,
            observe_params=plan.observe_params,
        )
