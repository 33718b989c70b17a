"""Leaderboards: validated entries per suite, ranked, rendered, and checked against their own policies.

An entry (``leaderboards/<suite>/<name>.json``) is data only: JSON checked against
:class:`Entry`; reading one never imports or runs anything. It holds the agent and its
configuration, the suite's identity and protocol, versions, every evaluation episode's return,
every seed's per-split mean return and the harness's summary scores; beside it,
``<name>.policies.npz`` holds each seed's final actor as data (:mod:`bench.policies`).

``verify`` recomputes every summary from the per-seed data and every per-seed mean from the
episodes, then re-runs a sample of the episodes (``full``: all of them) from the stored policies
on the frozen draws and requires the stored returns. It proves that these policies give these
numbers on these draws; it cannot prove they were trained by the stated protocol (a rerun of the
suite does that). An entry without policies (schema 1, or an agent capbench cannot keep as data)
is ranked as *unverified* and takes no part in the paper's claims.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import html
import json
import math
import os
import random
import re
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from bench import analysis, claims, policies, safefs, scoring
from bench.reference import floor_level
from bench.report import PAPER_SUITES, load
from bench.suite import list_suites, load_suite, resolve
from domains import SPLIT_NAMES

#: 3: the evaluation mode a key level of ``per_seed`` and ``scores``; 2: episodes, protocol and policies;
#: 1: per-seed means only (shown as unverified). Entries of 1 and 2 are read (and verified) as ever.
SCHEMA_VERSION = 3
MODES = ("deterministic", "stochastic")
#: relative: a re-run episode's return against the stored one. The same versions on the same CPU give the same
#: bits; on another instruction set (AVX-512 against AVX2) fp32 matrix products round differently, and the
#: returns of the fp32 PyBullet entries moved by up to 1.6e-5 relative re-run on an AMD EPYC (docs/submitting.md)
RETURN_TOLERANCE = 1e-4
#: on another CPU kind than the one an entry records, a chaotic episode can grow a last-bit difference into
#: another episode (a pole that falls a few steps earlier: 12 of 14,800 for the fp32 PyBullet MIRL entry re-run
#: in full on an AMD EPYC). There verify puts the re-run returns in place and the board must print every
#: number, rank and claim as before (:func:`printed`); an entry that records no CPU kind is re-run to the bit.
#: the schema-1 entries taken (sha256 of their files): the shipped bf16 paper entries, made before entries
#: carried episodes and policies (2026-12-15). A schema-1 entry can be written by anyone and re-run by no one,
#: so no other is read: a run's entry is schema 3, with its policies.
LEGACY_ENTRIES = frozenset(
    {
        "bac77c40bb45b17fb3d48db0bd8f835c30e922a440b6e2ab4df3ab1eca633daf",  # paper/clac.json
        "d362c3e9bfeac853cd3784dd662f086ec329d8a115ba1bbd016c26e579e08bf5",  # paper/mirl.json
        "76069d3811ce676c39933e5450cef91f0792e7626925c92b39da314e2df68c01",  # paper/sac.json
    }
)
DEFAULT_BY = "extreme.iqm"  # what a board ranks by unless told otherwise
DEFAULT_SAMPLE = 2  # draws per (domain, mode, split) that `verify` re-runs without --full
SHOW_SAMPLE = 1  # ... and that `show` re-runs before it ranks an entry
NAME = re.compile(r"^[a-z0-9][a-z0-9._-]{0,63}$")
CPU_KIND = re.compile(r"^[A-Za-z0-9_]{0,32}$")  # torch's dispatch levels: DEFAULT, AVX2, AVX512, ZVECTOR, ...
SEED_KEY = re.compile(r"^(0|[1-9][0-9]{0,8})$")
MAX_SEEDS = 10_000  # per split: the paper's suites use 8-20
MAX_ENTRY_BYTES = 8 * 1024 * 1024  # the committed entries are 6-9 KB; 10,000 seeds fit with room to spare
STATS = ("mean", "std", "iqm", "ci_low", "ci_high", "gap", "n_seeds")
TOLERANCE = 1e-9


class Cell(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mean: float
    std: float
    iqm: float
    ci_low: float
    ci_high: float
    gap: float
    n_seeds: int
    # robustness (scoring.TAIL_STATS), from the entry's episodes: absent from schema-1 entries, which carry none;
    # an entry written before they existed has them filled in from its episodes when read (Entry._tails)
    worst: float | None = None
    worst_ci_low: float | None = None
    worst_ci_high: float | None = None
    cvar10: float | None = None
    cvar10_ci_low: float | None = None
    cvar10_ci_high: float | None = None


class AgentInfo(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    source: Literal["builtin", "import-path", "entry-point"]
    config: dict[str, Any]


class PolicyArchive(BaseModel):
    """Where an entry's policies are and how they were evaluated: ``groups`` are the seeds a run evaluated
    together (a population's members, or one seed per job), which verify re-evaluates the same way."""

    model_config = ConfigDict(extra="forbid")
    file: str
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    bytes: int = Field(ge=0, le=policies.MAX_ARCHIVE_BYTES)
    groups: dict[str, list[list[int]]]


class Entry(BaseModel):
    model_config = ConfigDict(extra="forbid")
    schema_version: Literal[1, 2, 3] = SCHEMA_VERSION
    name: str = Field(pattern=NAME.pattern)
    description: str = ""
    suite: str
    suite_hash: str
    run_hash: str
    overrides: dict[str, Any]
    agent: AgentInfo
    versions: dict[str, str]
    machine: str
    trainer: Literal["sb3", "population"] = "sb3"  # how the agent trained (entries before population training: sb3)
    precision: Literal["fp32", "bf16"] = "fp32"
    budget: dict[str, int]
    submitted: str
    # {mode: {domain: {split: {seed: mean return}}}} and {mode: {domain: {split: summary}}}, one mode per
    # evaluation mode of the run ("deterministic": the mean action; "stochastic": a sample from the policy)
    per_seed: dict[str, dict[str, dict[str, dict[str, float]]]]
    scores: dict[str, dict[str, dict[str, Cell]]]
    traces: dict[str, list[str]] = Field(default_factory=dict)  # {domain: [recordings, relative to the run directory]}
    # {domain: {quantity: {seed: value}}}: what the paper's claims need of the training curves (bench.claims)
    training: dict[str, dict[str, dict[str, float]]] = Field(default_factory=dict)
    # schema 2: the resolved protocol (what suite_hash hashes), every episode's return
    # {mode: {domain: {split: {seed: [return of draw 0, 1, ...]}}}}, and the policies' archive
    protocol: dict[str, Any] = Field(default_factory=dict)
    episodes: dict[str, dict[str, dict[str, dict[str, list[float]]]]] = Field(default_factory=dict)
    policies: PolicyArchive | None = None
    unverified_reason: str = ""  # schema 2 without policies: why the run kept none
    # bench sweep's episodes of the run, when it had any: {mode: {domain: {point: {seed: [return by episode, or
    # None for a failed one]}}}}, a point named by its factors' JSON ({"gravity":0.5}); curves and breaking
    # points are computed from them (bench.sweep.curves), a curve's nominal its own 1.0 point where it has one
    # and the entry's train-split episodes otherwise
    sweeps: dict[str, dict[str, dict[str, dict[str, list[float | None]]]]] = Field(default_factory=dict)
    # the CPU kind that evaluated the run (torch's dispatch level: AVX512, AVX2, ...; its policy files record it,
    # and for a run before they did, the submitting machine's): re-runs on that kind must give its returns to
    # the bit ("": not recorded, or several kinds)
    cpu: str = Field(default="", pattern=CPU_KIND.pattern)
    # the run that trained the policies, where it is not ``run_hash`` (a re-evaluation, bench.reevaluate): the
    # claims pair seed k across agents only within one training run (:attr:`trained_in`)
    training_run: str = Field(default="", pattern=r"^[0-9a-f]{0,40}$")

    @property
    def trained_in(self) -> str:
        """The run hash of the run that trained the entry's policies."""
        return self.training_run or self.run_hash

    @model_validator(mode="before")
    @classmethod
    def _modes_as_a_level(cls, data: Any) -> Any:
        """Schema 1 and 2 kept the stochastic evaluation in fields of its own: read them into the mode level."""
        version = data.get("schema_version", SCHEMA_VERSION) if isinstance(data, dict) else None
        if not isinstance(version, int) or version >= 3:
            return data  # every entry written states its schema; one built in code is of the current one
        data = dict(data)
        old = {
            "per_seed": (data.pop("per_seed", None), data.pop("per_seed_stochastic", None)),
            "scores": (data.pop("scores", None), data.pop("scores_stochastic", None)),
        }
        for key, (deterministic, stochastic) in old.items():
            if deterministic is None:
                continue  # required: pydantic names it missing
            data[key] = {m: v for m, v in zip(MODES, (deterministic, stochastic or {}), strict=True) if v}
        return data

    @model_validator(mode="after")
    def _tails(self) -> Entry:
        """The worst case and CVaR of a cell whose entry carries its episodes but not those scores (written
        before they existed): computed from the episodes, which the data checks tie to the per-seed means."""
        for mode, by_domain in self.scores.items():
            for domain, by_split in by_domain.items():
                for split, cell in by_split.items():
                    returns = self.episodes.get(mode, {}).get(domain, {}).get(split)
                    unstated = all(getattr(cell, stat) is None for stat in scoring.TAIL_STATS)
                    if unstated and returns and all(returns.values()):  # some stated: the checks compare them
                        try:
                            tails = scoring.tail_scores({int(s): v for s, v in returns.items()})
                        except (TypeError, ValueError):
                            continue  # not numbers: the data checks name it
                        for stat, value in tails.items():
                            setattr(cell, stat, value)
        return self

    @field_validator("episodes", "per_seed", "scores")
    @classmethod
    def _mode_keys(cls, value: dict[str, Any], info: Any) -> dict:
        for mode, by_domain in value.items():
            if mode not in MODES:
                raise ValueError(f"unknown evaluation mode {mode!r}; known: {', '.join(MODES)}")
            if info.field_name != "scores":
                cls._seed_keys(by_domain)
        return value

    def seeds(self, mode: str) -> dict[str, dict[str, dict[str, float]]]:
        """``{domain: {split: {seed: mean return}}}`` in evaluation mode ``mode`` (empty if the run had none)."""
        return self.per_seed.get(mode, {})

    def cells(self, mode: str) -> dict[str, dict[str, Cell]]:
        """``{domain: {split: summary}}`` in evaluation mode ``mode``."""
        return self.scores.get(mode, {})

    @field_validator("training")
    @classmethod
    def _seed_keys(cls, value: dict[str, dict[str, dict[str, float]]]) -> dict[str, dict[str, dict[str, float]]]:
        """Seeds are keyed by their non-negative integer (as text), at most ``MAX_SEEDS`` of them per split."""
        for domain, by_split in value.items():
            for split, seeds in by_split.items():
                bad = [k for k in seeds if not SEED_KEY.match(k)]
                if bad:
                    raise ValueError(f"{domain} / {split}: seed {bad[0]!r} is not a non-negative integer")
                if len(seeds) > MAX_SEEDS:
                    raise ValueError(f"{domain} / {split}: {len(seeds)} seeds, more than a board takes ({MAX_SEEDS})")
        return value


def suite_hash(resolved: dict[str, Any]) -> str:
    """The identity of a suite's protocol, whatever agents ran it and however they trained: domains, budgets,
    evaluation, scale (an entry records its trainer and precision beside it; tracing changes no score)."""
    return hashlib.sha256(json.dumps(protocol_of(resolved), sort_keys=True).encode()).hexdigest()[:12]


def protocol_of(resolved: dict[str, Any]) -> dict[str, Any]:
    """What :func:`suite_hash` hashes: the resolved suite without its agents, tracing and training."""
    return {k: v for k, v in resolved.items() if k not in ("agents", "trace", "training")}


def ranked(entry: Entry) -> tuple[dict[str, dict[str, dict[str, float]]], dict[str, dict[str, Cell]], str]:
    """``(per_seed, scores, mode)`` a board ranks the entry by: the deterministic evaluation, or the
    stochastic one for a run that evaluated only that way."""
    mode = "deterministic" if entry.seeds("deterministic") or not entry.seeds("stochastic") else "stochastic"
    return entry.seeds(mode), entry.cells(mode), mode


def carries_policies(entry: Entry) -> bool:
    return entry.schema_version >= 2 and entry.policies is not None


def trust_note(entry: Entry) -> str:
    """Empty for an entry whose policies are re-run; otherwise why its numbers are taken on trust."""
    if carries_policies(entry):
        return ""
    why = "a schema-1 entry" if entry.schema_version == 1 else entry.unverified_reason or "the run kept none"
    return f"unverified: per-seed numbers taken on trust (no policies to re-run: {why})"


def official_resolved(suite: str, version: int | None = None) -> dict[str, Any] | None:
    """The official suite as resolved at full budget (its current protocol version, or ``version``), or ``None``
    for a board of a suite capbench does not ship."""
    if suite not in list_suites():
        return None
    return resolve(load_suite(suite if version is None else f"{suite}@{version}")).resolved


@functools.cache
def protocol_versions(suite: str) -> tuple[int, ...]:
    """The protocol versions of a shipped suite, the current one first (``version`` and ``[earlier]``)."""
    if suite not in list_suites():
        return ()
    try:
        current = load_suite(suite)
    except ValueError:  # a board's suite that this capbench cannot read as a shipped one: one version
        return (1,)
    return (current.version, *sorted((int(v) for v in current.earlier), reverse=True))


def version_of(suite_hash_: str, domains: Sequence[str], suite: str) -> int | None:
    """Which of ``suite``'s protocol versions a run or entry of ``domains`` whose suite hash is ``suite_hash_`` ran:
    the one whose official protocol, cut to those domains, hashes the same."""
    for version in protocol_versions(suite):
        official = official_resolved(suite, version)
        if (
            official is not None
            and all(d in official["domains"] for d in domains)
            and suite_hash(restricted(official, domains)) == suite_hash_
        ):
            return version
    return None


def entry_version(entry: Entry) -> int | None:
    """The protocol version of its suite that ``entry`` ran (None: not a shipped suite's, or none of its versions)."""
    if entry.suite not in list_suites():
        return None
    domains = list(entry.protocol.get("domains", {})) or list(ranked(entry)[0])
    return version_of(entry.suite_hash, domains, entry.suite)


def official_for(entry: Entry, suite: str, official: dict[str, Any] | None) -> dict[str, Any] | None:
    """``official`` (the board's suite at its current version), or the earlier version of it that ``entry`` ran: an
    entry of an earlier protocol version stays on the board, judged against the protocol it ran."""
    if official is None:
        return official
    own = entry_version(entry)
    if own is None or own == protocol_versions(entry.suite)[0] or own not in protocol_versions(suite):
        return official
    return official_resolved(suite, own)


#: the suite-wide keys that decide a domain's evaluation (``eval_pairing`` and ``eval_batch``: protocol version 2)
EVALUATION_KEYS = ("eval_seed", "eval_modes", "checkpoints", "scale", "eval_pairing", "eval_batch")


def domain_protocol(resolved: dict[str, Any], domain: str) -> dict[str, Any]:
    """What decides one domain's results in a resolved suite, whichever suite it is: the domain's plan, the
    evaluation seed and modes, checkpoints, scale and the splits of its own it uses (not the suite's name)."""
    plan = resolved["domains"][domain]
    names = set(plan.get("splits", [])) | {plan.get("train", "train")}
    return {
        "plan": plan,
        **{
            k: resolved.get(k)
            for k in ("eval_seed", "eval_modes", "checkpoints", "scale", "eval_pairing", "eval_batch")
        },
        "split_ranges": {n: r for n, r in (resolved.get("split_ranges") or {}).items() if n in names},
    }


def same_domains(own: dict[str, Any], other: dict[str, Any] | None, domains: list[str], board: str) -> str:
    """Empty when each of ``domains`` has in ``other`` (the official suite of ``board``) exactly the protocol it has
    in ``own``; otherwise why not."""
    if other is None:
        return f"{board!r} is not a shipped suite's board"
    for domain in domains:
        if domain not in other["domains"]:
            return f"{domain} is not a domain of the {board!r} suite"
        if domain_protocol(own, domain) != domain_protocol(other, domain):
            return f"{domain} runs another protocol in the {board!r} suite (budget, seeds, draws or evaluation differ)"
    return ""


def restricted(official: dict[str, Any], domains: Any) -> dict[str, Any]:
    """The official suite cut down to ``domains``: the protocol a per-domain entry must match."""
    keep = set(domains)
    return {**official, "domains": {d: p for d, p in official["domains"].items() if d in keep}}


def official_hash(suite: str) -> str | None:
    resolved = official_resolved(suite)
    return None if resolved is None else suite_hash(resolved)


def summarise(
    per_seed: dict[str, dict[str, float]], returns: dict[str, dict[str, list[float]]] | None = None
) -> dict[str, dict[str, float]]:
    """The harness's summary of one domain from ``{split: {seed: score}}`` (exactly what the run reported),
    with the worst case and CVaR from ``returns`` (``{split: {seed: [episode returns]}}``) when given."""
    train = per_seed.get("train")
    train_mean = sum(train.values()) / len(train) if train else None
    out = {
        split: scoring.summarise({int(s): v for s, v in seeds.items()}, train_mean) for split, seeds in per_seed.items()
    }
    for split, by_seed in (returns or {}).items():
        if split in out:
            out[split].update(scoring.tail_scores({int(s): v for s, v in by_seed.items()}))
    return out


def _source(agent: str) -> str:
    from algos.registry import COEF_PARAM

    if agent in COEF_PARAM:
        return "builtin"
    return "import-path" if ":" in agent else "entry-point"


def board_dir(root: Path, suite: str) -> Path:
    """``root/<suite>``; the suite name (from the command line or a run's store) must be a plain name."""
    return Path(root) / safefs.plain_name("the board (suite) name", suite)


def shipped_boards() -> Path | None:
    """The committed leaderboards as this capbench carries them: read-only data, never written.

    An installed wheel has them at ``bench/leaderboards/`` (copied there by setup.py); a checkout
    (an editable install) at ``leaderboards/`` beside the packages. None if neither is there.
    """
    package = Path(__file__).resolve().parent
    for candidate in (package / "leaderboards", package.parent / "leaderboards"):
        if candidate.is_dir() and (candidate.parent == package or (package.parent / "pyproject.toml").is_file()):
            return candidate
    return None


def default_boards() -> tuple[Path, bool]:
    """Where ``show`` and ``verify`` read when no ``--boards`` is given, and whether they may write there.

    ``./leaderboards`` if the working directory has one (a checkout, or your own boards), writable;
    else the boards shipped with capbench, read-only.
    """
    here = Path("leaderboards")
    if here.is_dir():
        return here, True
    shipped = shipped_boards()
    if shipped is None:
        raise ValueError("no ./leaderboards here and this capbench carries none; name a folder with --boards")
    return shipped, False


def submit(
    run_dir: Path,
    name: str,
    *,
    agent: str | None = None,
    description: str = "",
    root: Path = Path("leaderboards"),
    replace: bool = False,
    machine: str | None = None,
    board: str | None = None,
) -> Path:
    """Validate a finished run and write its entry; ``ValueError`` saying why if it cannot be one.

    ``board``: another official suite's board (default: the run's own suite's), which takes the run when each of
    its domains has there exactly the protocol it ran (:func:`same_domains`): the PyBullet pendulum of a
    ``paper`` run on the ``cross-sim`` board beside the other engines. The entry keeps its own suite."""
    if not NAME.match(name):
        raise ValueError(f"entry name {name!r} must be lowercase letters, digits, '.', '_' or '-' (at most 64)")
    data = load(run_dir)
    info, jobs = data["info"], data["jobs"]
    resolved = info["resolved"]
    agents = list(resolved["agents"])
    if agent is None:
        if len(agents) != 1:
            raise ValueError(f"the run has agents {', '.join(agents)}: choose one with --agent")
        agent = agents[0]
    if agent not in agents:
        raise ValueError(f"agent {agent!r} is not in this run; it has: {', '.join(agents)}")
    mine = [j for j in jobs if j["agent"] == agent]
    unfinished = [j["job_id"] for j in mine if j["status"] != "done"]
    if unfinished:
        raise ValueError(
            f"the run is unfinished: {len(unfinished)} of {len(mine)} jobs of {agent!r} are not done "
            f"({', '.join(unfinished[:5])}{'...' if len(unfinished) > 5 else ''}); rerun `bench run` to finish it"
        )
    broken = [e for e in data["failed_episodes"] if e["agent"] == agent]
    if broken:
        first = broken[0]
        raise ValueError(
            f"{len(broken)} evaluation episodes of {agent!r} failed (e.g. {first['job_id']} / {first['split']} "
            f"#{first['idx']}: {first['reason']}); a run with failed episodes cannot be ranked fairly"
        )
    suite = info["suite"]
    official = official_resolved(suite)
    if official is not None:
        if resolved["scale"] != 1.0:
            raise ValueError(
                f"the run is scaled (--scale {resolved['scale']:g}); the official {suite!r} board takes "
                "full-budget runs only"
            )
        foreign = [d for d in resolved["domains"] if d not in official["domains"]]
        if foreign:
            raise ValueError(f"{', '.join(foreign)}: not a domain of the official {suite!r} suite")
        for domain in resolved["domains"]:  # a run of some of the suite's domains is an entry for those
            have, need = resolved["domains"][domain].get("seeds", 0), official["domains"][domain]["seeds"]
            if have < need:
                raise ValueError(f"{domain}: the run has {have} seeds; the {suite!r} suite requires {need}")
        expected = suite_hash(restricted(official, resolved["domains"]))
        if suite_hash(resolved) != expected:
            raise ValueError(
                f"the run is not the official {suite!r} suite (its domains, budgets or evaluation differ: suite hash "
                f"{suite_hash(resolved)} vs {expected}); submit to a board of its own name"
            )
    shown_on = suite if board is None else board
    if shown_on != suite:
        if official is None:
            raise ValueError(f"--board: a run of {suite!r}, not a shipped suite, goes on its own board only")
        why = same_domains(official, official_resolved(shown_on), list(resolved["domains"]), shown_on)
        if why:
            raise ValueError(f"--board {shown_on}: {why}")
    target = board_dir(root, shown_on) / f"{name}.json"
    if target.exists() and not replace:
        raise ValueError(f"an entry named {name!r} is already on the {shown_on!r} board ({target}); pass --replace")

    trainer = resolved.get("training", {}).get("trainer", {}).get(agent, "sb3")

    def agents_seeds(episodes: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, float]]]:
        out: dict[str, dict[str, dict[str, float]]] = {}
        for domain, by_agent in scoring.seed_scores(episodes).items():
            if agent in by_agent:
                out[domain] = {split: {str(s): v for s, v in seeds.items()} for split, seeds in by_agent[agent].items()}
        return out

    per_seed = agents_seeds(data["episodes"])
    per_seed_stochastic = agents_seeds(data.get("stochastic_episodes", []))
    if not per_seed and not per_seed_stochastic:
        raise ValueError(f"the run has no scored evaluation episode of {agent!r}")
    episodes = {
        mode: _episode_returns(data[key], agent)
        for mode, key in (("deterministic", "episodes"), ("stochastic", "stochastic_episodes"))
        if data.get(key)
    }
    archive, archive_info, why_not, cpu = _policies_of(run_dir, mine, resolved, agent)
    target_archive = board_dir(root, shown_on) / f"{name}.policies.npz"
    entry = Entry(
        name=name,
        description=description,
        suite=suite,
        suite_hash=suite_hash(resolved),
        run_hash=info["run_hash"],
        overrides={"scale": resolved["scale"], "domains": list(resolved["domains"]), "agents": agents},
        agent=AgentInfo(name=agent, source=_source(agent), config=resolved["agents"][agent]),
        versions=info["versions"],
        machine=machine or f"{socket.gethostname()}: {os.cpu_count() or 1} cores",
        trainer=trainer,
        precision=resolved["training"]["precision"] if trainer == "population" else "fp32",
        budget={d: p["steps"] for d, p in resolved["domains"].items()},
        submitted=datetime.now(UTC).isoformat(timespec="seconds"),
        per_seed={m: p for m, p in (("deterministic", per_seed), ("stochastic", per_seed_stochastic)) if p},
        scores={
            m: {d: summarise(p, episodes[m].get(d)) for d, p in seeds.items()}
            for m, seeds in (("deterministic", per_seed), ("stochastic", per_seed_stochastic))
            if seeds
        },
        traces=_traces(data["episodes"], agent),
        training=_training_of(run_dir, data["curves"], resolved, agent),
        protocol=protocol_of(resolved),
        episodes=episodes,
        policies=None if archive is None else PolicyArchive(file=target_archive.name, **archive_info),
        unverified_reason=why_not,
        sweeps=_sweep_returns(data.get("sweep_episodes", []), agent),
        cpu=cpu,
        training_run=_training_run(run_dir),
    )
    problems = entry_problems(entry, shown_on, official_resolved(shown_on) if shown_on != suite else official)
    if problems:
        raise ValueError(f"the run cannot be an entry of the {shown_on!r} board: " + "; ".join(problems))
    target.parent.mkdir(parents=True, exist_ok=True)
    if archive is not None:
        safefs.write_bytes(target_archive, archive)
    elif target_archive.exists() or target_archive.is_symlink():
        target_archive.unlink()  # --replace: an older entry's policies must not pass for this one's
    safefs.write_text(target, entry.model_dump_json(indent=2) + "\n")
    return target


#: in a run directory made by ``bench reevaluate``: the entry whose policies it evaluated (its training summary)
SOURCE_ENTRY = "source-entry.json"


def _training_of(run_dir: Path, curves: list[dict[str, Any]], resolved: dict[str, Any], agent: str) -> dict:
    """What the claims need of the agent's training: from the run's curves, or for a re-evaluation (no training,
    :mod:`bench.reevaluate`) the training summary of the entry whose policies it evaluated."""
    source = _source_entry(run_dir)
    if not curves and source is not None:
        return source["training"]
    return claims.training_summary(curves, resolved, agent)


def _source_entry(run_dir: Path) -> dict[str, Any] | None:
    """A re-evaluation's :data:`SOURCE_ENTRY` (the entry whose policies it evaluated), or ``None``."""
    source = Path(run_dir) / SOURCE_ENTRY
    return json.loads(source.read_text()) if source.is_file() and not source.is_symlink() else None


def _training_run(run_dir: Path) -> str:
    """The run that trained the policies of a run directory: a re-evaluation's source's, else ``""`` (its own)."""
    source = _source_entry(run_dir)
    if source is None:
        return ""
    return str(source.get("training_run") or source["run_hash"])


def _episode_returns(rows: list[dict[str, Any]], agent: str) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``{domain: {split: {seed: [return by draw]}}}`` of the agent's scored episodes (the store's order)."""
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for e in sorted(
        (e for e in rows if e["agent"] == agent), key=lambda e: (e["domain"], e["split"], e["seed"], e["idx"])
    ):
        out.setdefault(e["domain"], {}).setdefault(e["split"], {}).setdefault(str(e["seed"]), []).append(e["return"])
    return out


def _sweep_returns(rows: list[dict[str, Any]], agent: str) -> dict[str, dict[str, dict[str, dict[str, list]]]]:
    """``{mode: {domain: {point: {seed: [return by episode index]}}}}`` of the agent's sweep episodes."""
    out: dict[str, dict[str, dict[str, dict[str, list]]]] = {}
    mine = sorted(
        (r for r in rows if r["agent"] == agent),
        key=lambda r: (r["mode"], r["domain"], r["point"], r["seed"], r["idx"]),
    )
    for r in mine:
        out.setdefault(r["mode"], {}).setdefault(r["domain"], {}).setdefault(r["point"], {}).setdefault(
            str(r["seed"]), []
        ).append(r["return"])
    return out


def sweep_curves(name: str, entry: Entry) -> dict[str, Any]:
    """:func:`bench.sweep.curves` of an entry's sweeps (``{mode: {domain: {name: ...}}}``): a curve's nominal is
    its own 1.0 point where it has one, else the entry's train-split episodes (each seed's mean where it carries
    none); a curve whose line is under its domain's floor (:func:`bench.sweep.under_floor`) is marked, the
    floor from the entry's protocol (else its suite's official one)."""
    from bench import sweep

    floors = _floors_of(entry, sorted({d for by_domain in entry.sweeps.values() for d in by_domain}))
    return sweep.curves(*_sweep_inputs(name, entry), floors=floors)


def _floors_of(entry: Entry, domains: list[str]) -> dict[str, dict[str, float]]:
    """:func:`bench.claims.floors` of ``domains`` under the entry's protocol, else its suite's official one."""
    return claims.floors(entry.protocol or official_resolved(entry.suite), domains)


def _sweep_inputs(
    label: str, entry: Entry, only: str | None = None
) -> tuple[list[dict[str, Any]], dict[tuple[str, str, str], dict[int, dict[int, float]]]]:
    """The rows and nominal returns :func:`bench.sweep.curves` takes, of an entry's sweeps (on domain ``only``,
    or all), its agent called ``label``."""
    rows = [
        {"mode": mode, "domain": domain, "agent": label, "seed": int(seed), "point": point, "idx": i, "return": value}
        for mode, by_domain in entry.sweeps.items()
        for domain, by_point in by_domain.items()
        if only in (None, domain)
        for point, by_seed in by_point.items()
        for seed, values in by_seed.items()
        for i, value in enumerate(values)
    ]
    nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
    for mode in entry.sweeps:
        for domain, splits in entry.seeds(mode).items():
            if "train" not in splits or only not in (None, domain):
                continue
            episodes = entry.episodes.get(mode, {}).get(domain, {}).get("train", {})
            nominal[(mode, domain, label)] = {
                int(s): (
                    {i: r for i, r in enumerate(episodes[s]) if r is not None} if s in episodes else {0: mean}
                )  # an entry without its episodes: the seed's mean stands alone
                for s, mean in splits["train"].items()
            }
    return rows, nominal


def _sweep_problems(entry: Entry) -> list[str]:
    """An entry's sweeps: known modes and domains, points of the domain's factors, its seeds, numbers or null."""
    import domains

    found = []
    for mode, by_domain in entry.sweeps.items():
        if mode not in MODES:
            found.append(f"sweeps: unknown evaluation mode {mode!r}")
            continue
        for domain, by_point in by_domain.items():
            seeds = set(next(iter(entry.seeds(mode).get(domain, {}).values()), {}))
            if not seeds:
                found.append(f"sweeps: {mode} {domain} has no results of the entry's to sweep")
                continue
            try:
                factors = {p.name for p in domains.get(domain).parameters if p.kind == "factor"}
            except ValueError as err:
                found.append(f"sweeps: {err}")
                continue
            for point, by_seed in by_point.items():
                try:
                    parsed = json.loads(point)
                    ok = isinstance(parsed, dict) and parsed and set(parsed) <= factors
                    ok = ok and all(_finite(v) and 0.01 <= v <= 10 for v in parsed.values())
                except ValueError:
                    ok = False
                if not ok:
                    found.append(f"sweeps: {mode} {domain}: {point!r} is not a point of {domain}'s factors")
                    continue
                if not set(by_seed) <= seeds:
                    extra = sorted(set(by_seed) - seeds)
                    found.append(f"sweeps: {mode} {domain} {point}: seeds {extra} have no results")
                bad = [v for values in by_seed.values() for v in values if v is not None and not _finite(v)]
                if bad or not all(by_seed.values()):
                    found.append(f"sweeps: {mode} {domain} {point}: returns must be finite numbers (null: failed)")
    return found


def policy_groups(resolved: dict[str, Any], agent: str, seeds: Sequence[int]) -> list[list[int]]:
    """The seeds a run of ``resolved`` evaluated together: a population's members (``members_per_job`` at
    a time, in seed order), or each seed on its own on the per-job path (:meth:`bench.suite.Plan.units`)."""
    training = resolved.get("training") or {}
    ordered = sorted(seeds)
    if training.get("trainer", {}).get(agent, "sb3") != "population":
        return [[s] for s in ordered]
    size = training.get("members_per_job") or len(ordered)
    return [ordered[i : i + size] for i in range(0, len(ordered), size)]


def _policies_of(
    run_dir: Path, jobs: list[dict[str, Any]], resolved: dict[str, Any], agent: str
) -> tuple[bytes | None, dict[str, Any], str, str]:
    """``(archive, its PolicyArchive fields, "", cpu)`` of the agent's policies in the run, or ``(None, {}, why,
    cpu)`` when the run does not hold every one of them (an older run, or an agent capbench cannot export);
    ``cpu``: the kind that evaluated them (:func:`_evaluated_on`)."""
    from algos.policy import PolicyError

    by_domain: dict[str, dict[int, Any]] = {}
    kinds: set[str | None] = set()
    for job in jobs:
        try:
            found = policies.read_with_kind(run_dir, job["job_id"])
        except (PolicyError, OSError) as err:
            raise ValueError(f"{policies.path_of(run_dir, job['job_id'])}: {err}") from None
        if found is None:
            return None, {}, f"the run has no {policies.FOLDER}/{job['job_id']}.npz", _evaluated_on(kinds)
        by_domain.setdefault(job["domain"], {})[int(job["seed"])] = found[0]
        kinds.add(found[1])
    data = policies.archive(by_domain)
    groups = {d: policy_groups(resolved, agent, list(seeds)) for d, seeds in by_domain.items()}
    info = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data), "groups": groups}
    return data, info, "", _evaluated_on(kinds)


def _evaluated_on(kinds: set[str | None]) -> str:
    """The CPU kind that evaluated an agent's jobs, from what their policy files record; for a run before they
    did (2026-12-18), this machine's (``bench submit`` is meant to run where the run was evaluated); ``""``
    when the jobs were evaluated on several kinds."""
    if kinds <= {None}:
        return policies.cpu_kind()
    kind = str(kinds.pop()) if len(kinds) == 1 else ""
    return kind if CPU_KIND.match(kind) else ""  # a file that says something else says nothing


def _traces(episodes: list[dict[str, Any]], agent: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for e in episodes:
        if e["agent"] == agent and e["trace"] and e["trace"] not in out.get(e["domain"], []):
            out.setdefault(e["domain"], []).append(e["trace"])
    return out


def read_board(root: Path, suite: str) -> tuple[dict[str, Entry], dict[str, str]]:
    """Every entry of a board that parses, and for each file that does not, why (one bad file breaks nothing else).

    An entry is a regular file (not a link, a folder or a device) of at most ``MAX_ENTRY_BYTES``.
    """
    entries, problems = {}, {}
    folder = board_dir(root, suite)
    if not folder.is_dir():
        raise ValueError(f"no leaderboard for suite {suite!r} under {str(root)!r}")
    for path in sorted(folder.glob("*.json")):
        if path.is_symlink() or not path.is_file():
            problems[path.stem] = "not a regular file (a link, a folder or a device); an entry is a plain JSON file"
            continue
        size = path.stat().st_size
        if size > MAX_ENTRY_BYTES:
            problems[path.stem] = f"too large ({size} bytes; an entry is at most {MAX_ENTRY_BYTES})"
            continue
        try:
            raw = path.read_bytes()
            entry = Entry.model_validate_json(raw)
        except ValidationError as err:
            first = err.errors()[0]
            problems[path.stem] = f"schema: {'.'.join(map(str, first['loc']))}: {first['msg']}"
            continue
        except (OSError, ValueError) as err:
            problems[path.stem] = f"unreadable: {err}"
            continue
        if entry.name != path.stem:
            problems[path.stem] = f"the file is named {path.name} but the entry calls itself {entry.name!r}"
            continue
        if entry.schema_version == 1 and hashlib.sha256(raw).hexdigest() not in LEGACY_ENTRIES:
            problems[path.stem] = (
                "a schema-1 entry (no episodes, no policies: nothing to re-run) is taken only as one of the shipped "
                "ones made before entries carried them (leaderboard.LEGACY_ENTRIES); submit the run again with "
                "`bench submit` for an entry verify can re-run"
            )
            continue
        entries[path.stem] = entry
    return entries, problems


def _finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def entry_problems(entry: Entry, suite: str, official: dict[str, Any] | None) -> list[str]:
    """Why ``entry`` cannot stand on ``suite``'s board: empty when it holds. ``official`` is
    :func:`official_resolved` of the suite, resolved once by the caller for all its entries.

    The protocol (the checks ``submit`` makes on a run) on an official suite: its suite hash, scale,
    domains, budgets, splits and seeds; on every board: finite numbers, seed counts that agree with
    the per-seed data, and every summary recomputed from the per-seed data.
    """
    found = []
    results, _, _ = ranked(entry)
    official = official_for(entry, suite, official)
    own = official
    if entry.suite != suite:  # another shipped suite's run, on this board for domains it runs alike
        shipped = official is not None and entry.suite in list_suites()
        own = official_resolved(entry.suite, entry_version(entry)) if shipped else None
        why = same_domains(own, official, list(results), suite) if own is not None else "not a shipped suite"
        if why:
            found.append(f"it is an entry of suite {entry.suite!r}, not {suite!r} ({why})")
            own = None
    if official is not None and own is not None:
        mine = [d for d in own["domains"] if d in results]
        expected = suite_hash(restricted(own, mine))
        if entry.suite_hash != expected:
            which = "" if len(mine) == len(own["domains"]) else f" for its domains ({', '.join(mine) or 'none'})"
            found.append(
                f"suite hash {entry.suite_hash} is not the official {entry.suite!r} suite's{which}: {expected}"
            )
        if not mine:
            found.append(f"it has results for none of the official {suite!r} suite's domains")
        if entry.overrides.get("scale") != 1.0:
            found.append(f"it was run at --scale {entry.overrides.get('scale')}; the board takes full budgets only")
        for domain, plan in official["domains"].items():
            if domain not in results:  # a per-domain entry: that domain shows as "not run"
                continue
            if entry.budget.get(domain) != plan["steps"]:
                found.append(f"{domain}: budget {entry.budget.get(domain)} steps, the suite's is {plan['steps']}")
            splits = results[domain]
            if set(splits) != set(plan["splits"]):
                found.append(f"{domain}: splits {sorted(splits)}, the suite's are {sorted(plan['splits'])}")
            seeds = {str(s) for s in range(plan["seeds"])}
            for split, per_seed in splits.items():
                if set(per_seed) != seeds:
                    found.append(
                        f"{domain}/{split}: {len(per_seed)} seeds ({', '.join(sorted(per_seed)) or 'none'}); "
                        f"the suite requires seeds 0-{plan['seeds'] - 1}"
                    )
        for domain in set(results) - set(official["domains"]):
            found.append(f"{domain}: not a domain of the official {suite!r} suite")
        if entry.agent.source == "builtin" and entry.agent.name in official["agents"]:
            expected_config = official["agents"][entry.agent.name]
            if entry.agent.config != expected_config:
                found.append(
                    f"the built-in agent {entry.agent.name!r} ran with {json.dumps(entry.agent.config, sort_keys=True)}"
                    f"; the official {suite!r} suite's is {json.dumps(expected_config, sort_keys=True)} (a changed "
                    "built-in belongs on a board of its own suite, or under a plug-in name)"
                )
    deterministic, stochastic = entry.seeds("deterministic"), entry.seeds("stochastic")
    if deterministic or entry.cells("deterministic"):
        found += _data_problems(deterministic, entry.cells("deterministic"), "")
    if stochastic or entry.cells("stochastic"):
        if deterministic and set(stochastic) != set(deterministic):
            found.append("its stochastic evaluation covers other domains than its deterministic one")
        for domain, splits in stochastic.items():
            for split, seeds in splits.items():
                if deterministic and set(seeds) != set(deterministic.get(domain, {}).get(split, {})):
                    found.append(f"stochastic {domain}/{split}: other seeds than its deterministic evaluation")
        found += _data_problems(stochastic, entry.cells("stochastic"), "stochastic ")
    bad_training = [
        f"{domain}/{quantity}/seed {seed} = {value}"
        for domain, by_quantity in entry.training.items()
        for quantity, by_seed in by_quantity.items()
        for seed, value in by_seed.items()
        if not _finite(value)
    ]
    if bad_training:
        found.append(f"its training summary holds non-finite numbers ({', '.join(bad_training[:3])})")
    if (entry.agent.source == "builtin") != ((source := _source(entry.agent.name)) == "builtin"):
        found.append(f"its agent {entry.agent.name!r} is {source!r}, not {entry.agent.source!r} as the entry says")
    if not results:
        found.append("it has no results")
    if entry.schema_version >= 2:
        found += _schema2_problems(entry)
    elif entry.protocol or entry.episodes or entry.policies is not None or entry.unverified_reason:
        found.append("a schema-1 entry cannot carry a protocol, episodes or policies (those are schema 2)")
    return found + _sweep_problems(entry)


def _schema2_problems(entry: Entry) -> list[str]:
    """Schema 2: the protocol is the one the suite hash names, and every per-seed mean is its episodes' mean."""
    found = []
    protocol = entry.protocol
    try:
        own_hash = suite_hash(protocol)
        plans = protocol["domains"]
        modes = list(protocol.get("eval_modes", ["deterministic"]))
        for d, plan in plans.items():
            if not isinstance(plan["eval_episodes"], int) or not isinstance(plan["splits"], list):
                raise TypeError(f"{d}: eval_episodes and splits")
            if not all(isinstance(plan.get(k, 1), int) for k in ("steps", "blocks")):
                raise TypeError(f"{d}: steps and blocks")
        if not all(isinstance(protocol[k], int) for k in ("checkpoints", "eval_seed")):
            raise TypeError("checkpoints and eval_seed")
    except (KeyError, TypeError, AttributeError) as err:
        return [f"its protocol is malformed ({type(err).__name__}: {err})"]
    if own_hash != entry.suite_hash:
        found.append(f"its protocol hashes to {own_hash}, not its suite hash {entry.suite_hash}")
    for mode, (per_seeds, label) in {
        "deterministic": (entry.seeds("deterministic"), ""),
        "stochastic": (entry.seeds("stochastic"), "stochastic "),
    }.items():
        stored = entry.episodes.get(mode, {})
        if (mode in modes) != bool(per_seeds) or (mode in modes) != bool(stored):
            found.append(f"its protocol's evaluation modes are {modes}, but its {mode} episodes and scores disagree")
            continue
        if mode not in modes:
            continue
        if set(per_seeds) != set(plans) or set(stored) != set(plans):
            found.append(
                f"{label}results cover {sorted(per_seeds)}, episodes {sorted(stored)}; the protocol {sorted(plans)}"
            )
            continue
        for domain, by_split in per_seeds.items():
            n = plans[domain]["eval_episodes"]
            for split, seeds in by_split.items():
                returns = stored.get(domain, {}).get(split, {})
                if set(returns) != set(seeds):
                    found.append(
                        f"{label}{domain}/{split}: episodes for seeds {sorted(returns)}, scores for {sorted(seeds)}"
                    )
                    continue
                for seed, value in seeds.items():
                    values = returns[seed]
                    if len(values) != n or not all(_finite(v) for v in values):
                        found.append(
                            f"{label}{domain}/{split}/seed {seed}: {len(values)} episodes, not {n} finite returns"
                        )
                    elif not abs(float(np.mean(values)) - value) <= TOLERANCE * max(1.0, abs(value)):
                        found.append(
                            f"{label}{domain}/{split}/seed {seed}: stored mean {value} but its episodes give "
                            f"{float(np.mean(values))}"
                        )
                cell = entry.cells(mode).get(domain, {}).get(split)
                found += _tail_problems(cell, returns, f"{label}{domain}/{split}")
    if entry.policies is not None:
        archive = entry.policies
        if archive.file != f"{entry.name}.policies.npz":
            found.append(f"its policies file is {archive.file!r}, not {entry.name}.policies.npz beside it")
        results, _, _ = ranked(entry)
        for domain in set(results) | set(archive.groups):
            seeds = sorted(int(s) for s in next(iter(results.get(domain, {}).values()), {}))
            grouped = sorted(s for group in archive.groups.get(domain, []) for s in group)
            if grouped != seeds:
                found.append(f"{domain}: policies grouped for seeds {grouped}, results for {seeds}")
    elif _source(entry.agent.name) == "builtin":
        found.append(
            f"it is an entry of the built-in agent {entry.agent.name!r} without its policies "
            f"({entry.unverified_reason or 'no reason given'}); capbench exports every built-in agent's policies, "
            "so its entry always carries them: submit a run directory that holds its policies/"
        )
    elif not entry.unverified_reason:
        found.append("a schema-2 entry without policies must say why (unverified_reason)")
    return found


def _tail_problems(cell: Cell | None, returns: dict[str, list[float]], where: str) -> list[str]:
    """The cell's worst case and CVaR recomputed from its episodes."""
    if cell is None or not returns or not all(returns.values()):
        return []
    try:
        recomputed = scoring.tail_scores({int(s): v for s, v in returns.items()})
    except (TypeError, ValueError) as err:
        return [f"{where}: its episodes give no worst case ({err})"]
    found = []
    for stat, b in recomputed.items():
        a = getattr(cell, stat)
        if a is None or not _finite(a) or not abs(a - b) <= TOLERANCE * max(1.0, abs(b)):
            found.append(f"{where}/{stat}: stored {a} but its episodes give {b}")
    return found


def _data_problems(
    per_seeds: dict[str, dict[str, dict[str, float]]], scores: dict[str, dict[str, Cell]], label: str
) -> list[str]:
    """Finite per-seed numbers, and every stored summary recomputed from them."""
    found = []
    if set(scores) != set(per_seeds):
        found.append(f"its {label}scores and per-seed data cover different domains")
    for domain, per_seed in per_seeds.items():
        bad = [
            f"{split}/seed {s} = {v}" for split, seeds in per_seed.items() for s, v in seeds.items() if not _finite(v)
        ]
        if bad:
            found.append(f"{label}{domain}: non-finite per-seed scores ({', '.join(bad[:4])})")
            continue
        if any(not seeds for seeds in per_seed.values()):
            found.append(f"{label}{domain}: a split without any seed")
            continue
        recomputed = summarise(per_seed)
        stored = scores.get(domain, {})
        for split, cell in recomputed.items():
            if split not in stored:
                found.append(f"{label}{domain}/{split}: no stored score")
                continue
            for stat in STATS:
                a, b = getattr(stored[split], stat), cell[stat]
                if not _finite(b) and not _finite(a) and stat == "gap":
                    continue  # no train split to measure a gap from: NaN on both sides
                if not _finite(a):
                    found.append(f"{label}{domain}/{split}/{stat}: stored {a}, not a finite number")
                elif not abs(a - b) <= TOLERANCE * max(1.0, abs(b)):
                    found.append(f"{label}{domain}/{split}/{stat}: stored {a} but the per-seed data give {b}")
        for split in set(stored) - set(recomputed):
            found.append(f"{label}{domain}/{split}: a score without per-seed data")
    return found


def read_policies(folder: Path, entry: Entry) -> dict[str, dict[int, Any]]:
    """The entry's policies from ``folder/<name>.policies.npz``, checked against the entry's digest;
    ``ValueError`` saying what is wrong (missing, a link, too large, edited, not an archive)."""
    from algos.policy import PolicyError

    assert entry.policies is not None
    path = folder / entry.policies.file
    if path.is_symlink() or not path.is_file():
        raise ValueError(f"its policies file {path.name} is missing or not a regular file")
    size = path.stat().st_size
    if size != entry.policies.bytes or size > policies.MAX_ARCHIVE_BYTES:
        raise ValueError(f"its policies file {path.name} has {size} bytes; the entry says {entry.policies.bytes}")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != entry.policies.sha256:
        raise ValueError(f"its policies file {path.name} does not match the entry's digest (edited or replaced)")
    try:
        return policies.unarchive(data)
    except PolicyError as err:
        raise ValueError(f"its policies file {path.name}: {err}") from None


# {(archive digest, protocol digest, domain, seeds): {(mode, split, draw): {seed: return}}}: episodes re-run
# in this process, which the same policies on the same protocol and draw give again (``show`` after ``verify``)
_EPISODES: dict[tuple, dict[tuple[str, str, int], dict[int, float | None]]] = {}


def differed_text(where: str, episodes: list[str]) -> str:
    """What ``verify`` and ``show`` say of an entry that holds with ``episodes`` that came out differently on
    this CPU kind (``where``: :attr:`Rerun.where`), after their count."""
    return (
        f"came out differently on this CPU kind ({where}); with their re-run returns in place the board prints "
        f"every number, rank and claim as before: {'; '.join(episodes[:3])}{'; ...' if len(episodes) > 3 else ''}"
    )


@dataclass(frozen=True)
class Changed:
    """One re-run episode whose return is not the stored one: ``kind`` "episodes" (``at``: its split) or
    "sweeps" (``at``: its sweep point), by mode, domain, seed and draw."""

    kind: str
    mode: str
    domain: str
    at: str
    seed: int
    idx: int
    value: float | None
    stored: float | None

    def __str__(self) -> str:
        draw = "draw" if self.kind == "episodes" else "episode"
        return (
            f"{self.domain}: {self.mode} {self.at} seed {self.seed} {draw} {self.idx}: re-run {self.value}, "
            f"stored {self.stored}"
        )


@dataclass
class Rerun:
    """What re-running an entry's episodes found: the problems (empty: every return matched) and what was run.

    ``strict``: every re-run return must be the stored one (this CPU kind is the one the entry records, or the
    entry records none). Otherwise the episodes that came out differently are kept in ``changes``, and
    :func:`verify` puts their re-run returns in place and requires the board to print the same (:func:`printed`).
    """

    problems: list[str] = field(default_factory=list)
    episodes: int = 0
    worst: float = 0.0  # the largest relative difference of a re-run return that held
    skipped: list[str] = field(default_factory=list)  # domains whose engine this installation lacks
    strict: bool = True
    changes: list[Changed] = field(default_factory=list)  # off the entry's CPU kind: the episodes that differ
    where: str = ""  # off the entry's CPU kind: this CPU kind against the entry's

    @property
    def differed(self) -> list[str]:
        return [str(c) for c in self.changes]

    def mismatched(self, domain: str, what: str, mismatches: list[Changed]) -> None:
        """Record ``mismatches`` (of ``what``: "re-run episodes", "re-run sweep episodes")."""
        if not mismatches:
            return
        if self.strict:
            texts = [str(m).split(": ", 1)[1] for m in mismatches]
            self.problems.append(
                f"{domain}: {len(mismatches)} {what} do not give the stored returns "
                f"({'; '.join(texts[:3])}{'; ...' if len(texts) > 3 else ''})"
            )
        else:
            self.changes += mismatches

    def agrees(self, value: float | None, want: float | None) -> bool:
        """Count one re-run episode; whether its return is the stored one (a failed one must fail again)."""
        self.episodes += 1
        if value is None or want is None:
            return value is None and want is None
        apart = abs(value - want) / max(1.0, abs(want))
        if apart <= RETURN_TOLERANCE:
            self.worst = max(self.worst, apart)
            return True
        return False


def rerun(folder: Path, entry: Entry, sample: int | None, rng: random.Random, strict: bool = False) -> Rerun:
    """Re-run ``sample`` random draws of every (domain, mode, split) of each seed (``None``: every draw) from
    the entry's policies, grouped as the run evaluated them, and compare the returns with the stored ones:
    to the bit (within :data:`RETURN_TOLERANCE`) on the entry's CPU kind or with ``strict``; elsewhere a few
    episodes may differ (:class:`Rerun`)."""
    from algos.policy import PolicyError

    here = policies.cpu_kind()
    out = Rerun(strict=strict or entry.cpu in ("", here))  # an entry that records no CPU kind: to the bit
    if not out.strict:
        out.where = f"{here}; the entry was made on {entry.cpu}"
    try:
        stored_policies = read_policies(folder, entry)
    except ValueError as err:
        out.problems.append(str(err))
        return out
    protocol = entry.protocol
    assert entry.policies is not None
    import domains

    for domain, groups in sorted(entry.policies.groups.items()):
        try:
            missing_engine = domains.unavailable(domain)
        except ValueError as err:
            out.problems.append(f"{domain}: {err}")
            continue
        if missing_engine is not None:
            out.skipped.append(f"{domain} not re-run here: {missing_engine}")
            continue
        plan = protocol["domains"][domain]
        n = plan["eval_episodes"]
        draws = {
            split: range(n) if sample is None else sorted(rng.sample(range(n), min(sample, n)))
            for split in plan["splits"]
        }
        chosen = {(mode, split, idx) for mode in entry.episodes for split, idxs in draws.items() for idx in idxs}
        have = stored_policies.get(domain, {})
        protocol_key = hashlib.sha256(json.dumps(protocol, sort_keys=True).encode()).hexdigest()
        for group in groups:
            missing = [s for s in group if s not in have]
            if missing:
                out.problems.append(f"{domain}: no policy for seeds {missing} in the archive")
                continue
            # the same policies, protocol and draw give the same episode: re-run each one once per process
            known = _EPISODES.setdefault((entry.policies.sha256, protocol_key, domain, tuple(group)), {})
            todo = chosen - set(known)
            try:
                again = policies.reevaluate(protocol, domain, {s: have[s] for s in group}, todo) if todo else {}
            except (PolicyError, ValueError, RuntimeError, KeyError, TypeError) as err:
                out.problems.append(f"{domain}: its policies do not run ({type(err).__name__}: {err})")
                continue
            for mode, by_split in again.items():
                for split, by_seed in by_split.items():
                    for seed, by_idx in by_seed.items():
                        for idx, value in by_idx.items():
                            known.setdefault((mode, split, idx), {})[seed] = value
            mismatches = []
            for mode, split, idx in sorted(chosen):
                for seed in group:
                    value = known[(mode, split, idx)][seed]
                    want = entry.episodes[mode][domain][split][str(seed)][idx]
                    if not out.agrees(value, want):
                        mismatches.append(Changed("episodes", mode, domain, split, seed, idx, value, want))
            out.mismatched(domain, "re-run episodes", mismatches)
            _rerun_sweeps(entry, domain, group, have, sample, rng, out)
    return out


def _rerun_sweeps(
    entry: Entry,
    domain: str,
    group: list[int],
    have: dict[int, Any],
    sample: int | None,
    rng: random.Random,
    out: Rerun,
) -> None:
    """Re-run ``sample`` of the entry's sweep episodes per mode on ``domain`` (``None``: all) for the seeds of
    ``group`` from its policies, and compare with the stored returns (a failed one must fail again)."""
    from algos.policy import PolicyError
    from bench import sweep

    for mode, by_domain in sorted(entry.sweeps.items()):
        stored = by_domain.get(domain, {})
        keys = sorted(
            (point, idx) for point, by_seed in stored.items() for idx in range(min(map(len, by_seed.values())))
        )
        chosen = keys if sample is None else sorted(rng.sample(keys, min(sample, len(keys))))
        seeds = [s for s in group if any(str(s) in by_seed for by_seed in stored.values())]
        mismatches = []
        for point, idx in chosen:
            pairs = tuple((f"s{s}", s, point) for s in seeds if str(s) in stored[point])
            task = {"domain": domain, "agent": "-", "pairs": pairs, "mode": mode, "idxs": (idx,)}
            try:
                rows = sweep.run_task(task, None, entry.protocol, {f"s{s}": have[s] for s in seeds})
            except (PolicyError, ValueError, RuntimeError, KeyError, TypeError) as err:
                out.problems.append(f"{domain}: its sweep episodes do not run ({type(err).__name__}: {err})")
                return
            for (_, seed, _), row in zip(pairs, rows, strict=True):
                value, want = row["return"], stored[point][str(seed)][idx]
                if not out.agrees(value, want):
                    mismatches.append(Changed("sweeps", mode, domain, point, seed, idx, value, want))
        out.mismatched(domain, "re-run sweep episodes", mismatches)


def with_reruns(entry: Entry, changes: Sequence[Changed]) -> Entry | str:
    """The entry with each changed episode's re-run return in place of the stored one, and every per-seed mean
    and summary recomputed from them; a text saying why not where a re-run episode failed (no return)."""
    if failed := [c for c in changes if c.value is None]:
        return f"{len(failed)} re-run episodes failed where the stored ones have returns ({failed[0]})"
    episodes, sweeps = copy.deepcopy(entry.episodes), copy.deepcopy(entry.sweeps)
    per_seed, scores = copy.deepcopy(entry.per_seed), dict(entry.scores)
    touched: set[tuple[str, str]] = set()
    for c in changes:
        if c.kind == "sweeps":
            sweeps[c.mode][c.domain][c.at][str(c.seed)][c.idx] = c.value
            continue
        returns = episodes[c.mode][c.domain][c.at][str(c.seed)]
        returns[c.idx] = float(c.value)  # type: ignore[arg-type]  # not None: checked above
        per_seed[c.mode][c.domain][c.at][str(c.seed)] = float(np.mean(returns))
        touched.add((c.mode, c.domain))
    for mode, domain in touched:
        found = summarise(per_seed[mode][domain], episodes[mode][domain])
        scores[mode] = {**scores[mode], domain: {split: Cell(**cell) for split, cell in found.items()}}
    return entry.model_copy(update={"episodes": episodes, "sweeps": sweeps, "per_seed": per_seed, "scores": scores})


def printed(suite: str, entries: dict[str, Entry]) -> list[str]:
    """Everything a board of ``entries`` prints that comes from their numbers, as it prints it: its page (every
    table, interval, sweep, claim and verdict, at the board's own rounding), and each domain's order under
    every ranking metric ``--by`` can ask for."""
    view = board(suite, entries, DEFAULT_BY, None, not_run=(), **_board_extra(suite, entries))
    lines = markdown(view).splitlines()
    for domain in domains_of(entries):
        splits = sorted({s for e in entries.values() for s in ranked(e)[1].get(domain, {})})
        for split in splits:
            for stat in RANKABLE:
                try:
                    order = [n for n, _ in ranking(entries, domain, f"{split}.{stat}")]
                except (KeyError, ValueError):
                    continue
                lines.append(f"ranked by {split}.{stat} on {domain}: {', '.join(order)}")
    return lines


#: a number as a board prints it: 9,360.2, -17.2, 0.939, 1.6e-05
_NUMBER = re.compile(r"-?\d{1,3}(?:,\d{3})+(?:\.\d+)?|-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")


def print_tolerance(entries: dict[str, Entry]) -> float:
    """How far a printed number may move off an entry's CPU kind: :data:`RETURN_TOLERANCE` of the largest
    return on the board (one re-run return's own tolerance there; 0.94 on the pendulum boards)."""
    largest = max(
        (
            abs(r)
            for e in entries.values()
            for d in e.episodes.values()
            for s in d.values()
            for b in s.values()
            for rs in b.values()
            for r in rs
            if _finite(r)
        ),
        default=1.0,
    )
    return RETURN_TOLERANCE * max(1.0, largest)


def _same_line(a: str, b: str, tolerance: float) -> bool:
    """The same words (verdicts, names, ranks' order) and every number within ``tolerance``."""
    if _NUMBER.split(a) != _NUMBER.split(b):
        return False
    return all(
        abs(float(x.replace(",", "")) - float(y.replace(",", ""))) <= tolerance
        for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b), strict=True)
    )


def _printed_change(suite: str, held: dict[str, Entry], name: str, changes: Sequence[Changed]) -> str:
    """``""`` where the board prints the same with the entry's changed episodes at their re-run returns (every
    word, verdict and rank, every number within :func:`print_tolerance`); otherwise what would change."""
    again = with_reruns(held[name], changes)
    if isinstance(again, str):
        return again
    tolerance = print_tolerance(held)
    before, after = printed(suite, held), printed(suite, {**held, name: again})
    moved = [(a, b) for a, b in zip(before, after, strict=False) if not _same_line(a, b, tolerance)]
    if len(before) != len(after) and not moved:
        moved = [(f"a page of {len(before)} lines", f"{len(after)} lines")]
    if not moved:
        return ""
    line, other = moved[0]
    return (
        f"with the re-run returns of its {len(changes)} differing episodes in place, the board would print "
        f"{len(moved)} lines differently beyond the {tolerance:.2g} a printed number may move (first: "
        f"{' '.join(line.split())[:160]!r} would read {' '.join(other.split())[:160]!r})"
    )


@dataclass
class Verification:
    """:func:`verify`'s findings: ``problems`` per entry that does not hold, and for the others that
    hold, ``unverified`` (why their numbers are taken on trust) or ``rerun`` (how many episodes matched)."""

    problems: dict[str, list[str]]
    unverified: dict[str, str]
    rerun: dict[str, int]
    sample: int | None
    sample_seed: int
    skipped: dict[str, list[str]] = field(default_factory=dict)
    entries: dict[str, Entry] = field(default_factory=dict)  # the entries that hold, read once
    worst: dict[str, float] = field(default_factory=dict)  # per rerun entry: its largest relative difference
    # per entry that holds off its CPU kind with a few episodes that came out differently: (where, [episodes])
    differed: dict[str, tuple[str, list[str]]] = field(default_factory=dict)


def verify(
    root: Path,
    suite: str,
    sample: int | None = DEFAULT_SAMPLE,
    sample_seed: int | None = None,
    strict: bool = False,
) -> Verification:
    """Check every entry of a board: the data checks, then ``sample`` re-run draws per (domain, mode, split)
    of each seed from the entry's policies (``None``: all of them). The draws are chosen at random from
    ``sample_seed`` (a fresh one when ``None``; the result says which, to repeat a check). ``strict``: every
    re-run return must be the stored one even on another CPU kind than the entry's (:class:`Rerun`)."""
    if sample is not None and sample < 1:
        raise ValueError(f"--sample must be at least 1 draw per split; got {sample}")
    seed = random.SystemRandom().randrange(2**32) if sample_seed is None else sample_seed
    official = official_resolved(suite)
    entries, problems = _checked(suite, official, *read_board(root, suite))
    folder = board_dir(root, suite)
    unverified, reran, skipped, worst, differed = {}, {}, {}, {}, {}
    changed: dict[str, Rerun] = {}
    for name, entry in sorted(entries.items()):
        if not carries_policies(entry):
            unverified[name] = trust_note(entry)
            continue
        result = rerun(folder, entry, sample, random.Random(f"{seed}/{name}"), strict)
        if result.problems:
            problems[name] = result.problems
        else:
            reran[name], worst[name] = result.episodes, result.worst
            if result.changes:
                changed[name] = result
        if result.skipped:
            skipped[name] = result.skipped
    held = {n: e for n, e in entries.items() if n not in problems}
    for name, result in sorted(changed.items()):  # off their CPU kind: the numbers must print the same
        if why := _printed_change(suite, held, name, result.changes):
            problems[name] = [
                f"{why}; {len(result.changes)} of {result.episodes} re-run episodes came out differently on this "
                f"machine ({result.where}): {'; '.join(result.differed[:3])}"
                f"{'; ...' if len(result.changes) > 3 else ''}. Verify on the CPU kind that made it to check every "
                "episode to the bit"
            ]
            del held[name], reran[name], worst[name]
        else:
            differed[name] = (result.where, result.differed)
    return Verification(problems, unverified, reran, sample, seed, skipped, held, worst, differed)


def _checked(
    suite: str, official: dict[str, Any] | None, entries: dict[str, Entry], unreadable: dict[str, str]
) -> tuple[dict[str, Entry], dict[str, list[str]]]:
    """The entries that pass the data checks, and ``{entry: [problems]}`` for the others (those that did
    not parse too)."""
    problems: dict[str, list[str]] = {name: [why] for name, why in unreadable.items()}
    for name, entry in entries.items():
        if found := entry_problems(entry, suite, official):
            problems[name] = found
    return {n: e for n, e in entries.items() if n not in problems}, problems


# --- ranking and rendering ----------------------------------------------------------------------


#: what a board ranks by (``--by <split>.<stat>``): the scores, and the worst case and CVaR 10% (robustness)
RANKABLE = ("mean", "iqm", "gap", "std", "worst", "cvar10")


def parse_metric(by: str) -> tuple[str, str]:
    """``(split, statistic)`` of ``--by``; ``ValueError`` (before anything is written) for an unknown one."""
    split, _, stat = by.partition(".")
    if stat not in RANKABLE or not split:
        raise ValueError(f"--by must be <split>.<{'|'.join(RANKABLE)}>, e.g. extreme.iqm or extreme.cvar10; got {by!r}")
    if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_-]*$", split):
        raise ValueError(f"--by {by!r}: {split!r} is not a split name")
    return split, stat


def check_metric(by: str, entries: dict[str, Entry]) -> None:
    """``--by`` names a split some entry has (the built-in ones, or a split of the suite's own); else
    ``ValueError`` naming the splits the board has."""
    split, _ = parse_metric(by)
    have = list(dict.fromkeys(s for e in entries.values() for cells in ranked(e)[1].values() for s in cells))
    if split not in have and (entries or split not in SPLIT_NAMES):
        known = ", ".join(have or SPLIT_NAMES)
        raise ValueError(f"--by {by!r}: unknown split {split!r}; this board's entries have {known}")


def ranking(entries: dict[str, Entry], domain: str, by: str = DEFAULT_BY) -> list[tuple[str, Entry]]:
    """Entries with scores on ``domain``, best first (highest return; smallest gap or std)."""
    split, stat = parse_metric(by)
    scored = [(n, e) for n, e in entries.items() if split in ranked(e)[1].get(domain, {})]
    lower_is_better = stat in ("gap", "std")

    def key(item: tuple[str, Entry]) -> tuple[bool, float, str]:
        value = getattr(ranked(item[1])[1][domain][split], stat)
        if not _finite(value):  # never reorders the others: a NaN sorts after every number
            return True, 0.0, item[0]
        return False, value if lower_is_better else -value, item[0]

    return sorted(scored, key=key)


def domains_of(entries: dict[str, Entry]) -> list[str]:
    seen: list[str] = []
    for e in entries.values():
        seen += [d for d in ranked(e)[1] if d not in seen]
    return seen


def columns(entries: dict[str, Entry], domain: str) -> tuple[tuple[str, str], ...]:
    """A domain's table columns, ``(split, statistic)``: each split's IQM, each non-train split's gap, and the
    worst case and CVaR 10% of the extreme split (of the last split on a board without one). On the
    shipped boards: train / random / extreme IQM, random / extreme gap, extreme worst and CVaR."""
    known = list(SPLIT_NAMES)  # in the suite's order where an entry states it, else the built-ins first
    for e in entries.values():
        stated = e.protocol.get("domains", {}).get(domain, {}).get("splits") if isinstance(e.protocol, dict) else None
        if isinstance(stated, list) and all(isinstance(x, str) for x in stated):
            known = stated
            break
    found = list(dict.fromkeys(s for e in entries.values() for s in ranked(e)[1].get(domain, {})))
    splits = sorted(found, key=lambda s: (known.index(s) if s in known else len(known), found.index(s)))
    if not splits:
        return ()
    tail = "extreme" if "extreme" in splits else splits[-1]
    return (
        *((s, "iqm") for s in splits),
        *((s, "gap") for s in splits if s != "train"),
        (tail, "worst"),
        (tail, "cvar10"),
    )


#: the columns shown with their 95% bootstrap interval
WITH_CI = {
    "iqm": ("ci_low", "ci_high"),
    "worst": ("worst_ci_low", "worst_ci_high"),
    "cvar10": ("cvar10_ci_low", "cvar10_ci_high"),
}


def _cell(entry: Entry, domain: str, split: str, stat: str) -> float | None:
    cell = ranked(entry)[1].get(domain, {}).get(split)
    return None if cell is None else getattr(cell, stat)


def _ci(entry: Entry, domain: str, split: str, stat: str) -> str:
    """`` [low, high]``, the 95% interval of a :data:`WITH_CI` column; empty for the others or a missing value."""
    cell = ranked(entry)[1].get(domain, {}).get(split)
    if cell is None or stat not in WITH_CI:
        return ""
    low, high = (getattr(cell, k) for k in WITH_CI[stat])
    return "" if low is None or high is None else f" [{low:.1f}, {high:.1f}]"


def checked_label(entry: Entry) -> str:
    """The board's ``checked`` column: ``re-run`` (its policies give its numbers) or ``on trust``; and the
    evaluation mode when a board ranks it by its stochastic evaluation."""
    label = "re-run" if carries_policies(entry) else "on trust"
    return label if ranked(entry)[2] == "deterministic" else f"{label}, stochastic"


@dataclass(frozen=True)
class BoardRow:
    """One entry's row in a domain's table: what both the Markdown and the HTML page show of it."""

    rank: int
    name: str
    agent: str
    seeds: int
    values: tuple[float | None, ...]  # one per column of its table (Board.columns)
    intervals: tuple[str, ...]  # the 95% CI beside a WITH_CI column, "" elsewhere
    checked: str
    budget: int
    trainer: str
    precision: str
    machine: str  # where it ran: a footnote (Markdown) or a tooltip (HTML), never a table cell


@dataclass(frozen=True)
class Board:
    """What a board page shows, in the order it shows it: one model that :func:`markdown` and :func:`page`
    each write in their own format (a section a page has, the other has too)."""

    suite: str
    by: str
    entries: dict[str, Entry]
    tables: dict[str, tuple[BoardRow, ...]]  # {domain: rows, ranked}
    columns: dict[str, tuple[tuple[str, str], ...]]  # {domain: (split, statistic) of each value column}
    sweeps: dict[str, dict[str, dict[str, Any]]]  # {domain: {parameter: {entry: its 1-D curve}}}, ranked mode
    not_run: tuple[str, ...]
    unverified: tuple[tuple[str, str], ...]  # (entry, why it is taken on trust)
    found_claims: tuple[tuple[str, list[dict[str, Any]]], ...]
    left_out: tuple[tuple[str, str], ...]  # (entry, its problems)
    retention: tuple[tuple[str, str, list[str], list[list[str]]], ...] = ()  # board_retention's tables
    plan: tuple[tuple[str, dict[str, list[dict[str, Any]]]], ...] = ()  # board_plan's: (group, claims 2 and 3)


def board(
    suite: str,
    entries: dict[str, Entry],
    by: str,
    left_out: dict[str, list[str]] | None = None,
    not_run: Sequence[str] = (),
    found_claims: Sequence[tuple[str, list[dict[str, Any]]]] = (),
    retention: Sequence[tuple[str, str, list[str], list[list[str]]]] = (),
    plan: Sequence[tuple[str, dict[str, list[dict[str, Any]]]]] = (),
) -> Board:
    tables, table_columns = {}, {}
    version = {n: entry_version(e) or 0 for n, e in entries.items()}
    several = len(set(version.values())) > 1  # entries of several protocol versions: each version ranked apart
    for domain in domains_of(entries):
        rows = []
        shown = columns(entries, domain)
        order = sorted(ranking(entries, domain, by), key=lambda item: -version[item[0]])  # stable: by metric within
        ranks: dict[int, int] = {}
        for name, e in order:
            rank = ranks[version[name]] = ranks.get(version[name], 0) + 1
            scores = ranked(e)[1][domain]
            rows.append(
                BoardRow(
                    rank=rank,
                    name=name,
                    agent=e.agent.name,
                    seeds=scores[next(iter(scores))].n_seeds,
                    values=tuple(_cell(e, domain, split, stat) for split, stat in shown),
                    intervals=tuple(_ci(e, domain, split, stat) for split, stat in shown),
                    checked=checked_label(e) + (f"; {protocol_label(version[name])}" if several else ""),
                    budget=e.budget.get(domain, 0),
                    trainer=e.trainer,
                    precision=e.precision,
                    machine=e.machine,
                )
            )
        tables[domain] = tuple(rows)
        table_columns[domain] = shown
    swept: dict[str, dict[str, dict[str, Any]]] = {}
    for name, e in sorted(entries.items()):
        if not e.sweeps:
            continue
        mode = ranked(e)[2]
        for domain, agents in sweep_curves(name, e).get(mode, {}).items():
            for param, curve in agents.get(name, {}).get("1d", {}).items():
                swept.setdefault(domain, {}).setdefault(param, {})[name] = curve
    return Board(
        suite=suite,
        by=by,
        entries=entries,
        tables=tables,
        columns=table_columns,
        sweeps=swept,
        not_run=tuple(not_run),
        unverified=tuple(sorted((n, trust_note(e)) for n, e in entries.items() if not carries_policies(e))),
        found_claims=tuple(found_claims),
        left_out=tuple((n, "; ".join(p)) for n, p in sorted((left_out or {}).items())),
        retention=tuple(retention),
        plan=tuple(plan),
    )


def md(text: object) -> str:
    """User text in a Markdown table cell: HTML escaped, ``|`` and backticks escaped, one line."""
    escaped = html.escape(str(text), quote=False).replace("\\", "\\\\").replace("|", "\\|").replace("`", "\\`")
    escaped = escaped.replace("[", "\\[").replace("]", "\\]").replace("!", "\\!")  # no links or images
    return " ".join(escaped.split())


def markdown(view: Board) -> str:
    """The board as the README.md of its folder."""
    from bench import sweep

    lines = [
        f"# Leaderboard: {md(view.suite)}",
        "",
        f"Ranked by {view.by} (IQM over seeds with its 95% bootstrap CI; gap = train mean minus split mean; worst "
        "and CVaR 10% per seed (its lowest return, the mean of its lowest 10%), then their mean across seeds with a "
        "95% bootstrap CI; n/a: an entry without episodes). Generated by `bench leaderboard show`; verify with "
        "`bench leaderboard verify`.",
        "",
    ]
    if not view.entries:
        lines.append("No entries yet: this board starts empty until a run of the suite's domains is submitted.")
    for domain, rows in view.tables.items():
        lines += [
            f"## {md(domain)}",
            "",
            "| rank | entry | agent | seeds | "
            + " | ".join(f"{s} {m}" for s, m in view.columns[domain])
            + " | budget | trainer | checked | ran on |",
            "|---" * (len(view.columns[domain]) + 8) + "|",
        ]
        machines = list(dict.fromkeys(row.machine for row in rows))
        for row in rows:
            values = ["n/a" if v is None else f"{v:.2f}{ci}" for v, ci in zip(row.values, row.intervals, strict=True)]
            lines.append(
                f"| {row.rank} | {md(row.name)} | {md(row.agent)} | {row.seeds} | "
                + " | ".join(values)
                + f" | {_steps(row.budget)} | {row.trainer}, {row.precision} | {row.checked} | "
                f"[{machines.index(row.machine) + 1}] |"
            )
        lines += ["", "Ran on:", ""]
        lines += [f"{k}. {md(m)}" for k, m in enumerate(machines, 1)]
        lines += _sweep_table(view.sweeps.get(domain, {}))
        for label, _, header, kept in (r for r in view.retention if r[1] == domain):
            lines += sweep.kept_lines(md(domain), header, kept, f" (entries {md(label)})")
        traced = [(n, e) for n, e in view.entries.items() if e.traces.get(domain)]
        if traced:
            lines += ["", "Traces (rerun recordings in each entry's run directory, `runs/<suite>-<run_hash>/`):", ""]
            lines += [
                f"- {md(n)} (run {md(e.run_hash)}): " + ", ".join(md(t) for t in e.traces[domain]) for n, e in traced
            ]
        lines.append("")
    for domain in view.not_run:
        lines += [f"## {md(domain)}", "", "Not run: no entry has results for this domain of the suite yet.", ""]
    if view.unverified:
        lines += [
            "## Unverified entries",
            "",
            "These entries carry no policies, so `bench leaderboard verify` cannot re-run their episodes: their "
            "per-seed numbers are taken on trust. They are ranked, marked `on trust`, and take no part in the "
            "paper's claims; a rerun of the suite and a new submission makes them verifiable.",
            "",
        ]
        lines += [f"- {md(n)}: {md(why)}" for n, why in view.unverified]
        lines.append("")
    plans = dict(view.plan)
    for group, found in view.found_claims:
        block = claims.markdown(found)
        block[1] += f" (entries {md(group)})"
        lines += [*block, ""]
        if group in plans:
            lines += [*analysis.markdown(plans[group], old_verdicts(found)), ""]
    if view.left_out:
        lines += [
            "## Entries left out",
            "",
            "These entries do not verify (`bench leaderboard verify`) and are not ranked:",
            "",
        ]
        lines += [f"- {md(n)}: {md(problems)}" for n, problems in view.left_out]
        lines.append("")
    return "\n".join(lines) + "\n"


def _sweep_rows(by_param: dict[str, dict[str, Any]]) -> list[tuple[str, str, str, str, str]]:
    """``(entry, parameter, swept range, breaks below 1, breaks above 1)`` of the entries' 1-D sweeps on one domain."""
    from bench import sweep

    rows = []
    for param, by_entry in sorted(by_param.items()):
        for name, curve in by_entry.items():
            if "breaking" not in curve:
                continue
            lo, hi = curve["points"][0]["factor"], curve["points"][-1]["factor"]
            below, above = (sweep.breaking_text(curve, side) for side in ("below", "above"))
            rows.append((name, param, f"{lo:g} to {hi:g}", below, above))
    return rows


SWEEP_NOTE = (
    "Sweeps (`bench sweep`): the factor at which the mean return falls below half of the entry's nominal return "
    "(the sweep's own 1.0 point, else its train split), below and above 1.0, with a 95% bootstrap CI over seeds "
    "and the sweep's starts"
)


def _sweep_table(by_param: dict[str, dict[str, Any]]) -> list[str]:
    from bench import sweep

    rows = _sweep_rows(by_param)
    if not rows:
        return []
    return [
        "",
        f"{SWEEP_NOTE}:",
        "",
        "| entry | parameter | swept | breaks below 1 | breaks above 1 |",
        "|---|---|---|---|---|",
        *(f"| {md(n)} | {md(p)} | {r} | {b} | {a} |" for n, p, r, b, a in rows),
        *sweep.under_floor_lines(_curves_of(by_param)),
    ]


def _curves_of(by_param: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    return [curve for by_entry in by_param.values() for curve in by_entry.values()]


_PALETTE = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")  # the board's SVG colours


def _svg_open(width: int, height: int, label: str, y: Callable[[float], float], lo: float, hi: float) -> list[str]:
    """An inline SVG's opening tag (``label`` as its accessible name) and its y axis's two end labels."""
    return [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" role="img" '
        f'aria-label="{html.escape(label)}">',
        f'<text x="4" y="{y(hi) + 4:.1f}" font-size="10">{hi:.0f}</text>',
        f'<text x="4" y="{y(lo):.1f}" font-size="10">{lo:.0f}</text>',
    ]


def _sweep_svg(domain: str, param: str, by_entry: dict[str, Any]) -> str:
    """One 1-D sweep: mean return against the factor per entry, with its 95% CI band, inline SVG; the domain's
    floor too where an entry's breaking line is under it (:func:`bench.sweep.under_floor`)."""
    from bench import sweep

    points = [p for curve in by_entry.values() for p in curve["points"]]
    if not points:
        return ""
    x_lo, x_hi = min(p["factor"] for p in points), max(p["factor"] for p in points)
    y_lo, y_hi = min(p["ci_low"] for p in points), max(p["ci_high"] for p in points)
    floor = sweep.floor_under(by_entry.values())  # drawn where a line is under it, as the report's figure does
    level = None if floor is None else floor_level(floor)
    if level is not None:
        y_lo, y_hi = min(y_lo, level), max(y_hi, level)
    if x_hi == x_lo or y_hi == y_lo:
        return ""
    width, height, left, bottom = 420, 240, 56, 34

    def x(v: float) -> float:
        return left + (v - x_lo) / (x_hi - x_lo) * (width - left - 90)

    def y(v: float) -> float:
        return 10 + (y_hi - v) / (y_hi - y_lo) * (height - bottom - 10)

    parts = [
        *_svg_open(width, height, f"{domain}: sweep over {param}", y, y_lo, y_hi),
        f'<text x="{x(x_lo):.1f}" y="{height - 18}" font-size="10">{x_lo:g}</text>',
        f'<text x="{x(x_hi) - 10:.1f}" y="{height - 18}" font-size="10">{x_hi:g}</text>',
        f'<text x="{left}" y="{height - 4}" font-size="11">{html.escape(param)} (factor of nominal)</text>',
    ]
    if x_lo < 1.0 < x_hi:
        parts.append(f'<line x1="{x(1.0):.1f}" x2="{x(1.0):.1f}" y1="10" y2="{height - bottom}" stroke="#bbb"/>')
    if level is not None:
        parts.append(
            f'<line x1="{left}" x2="{width - 90}" y1="{y(level):.1f}" y2="{y(level):.1f}" stroke="#444" '
            f'stroke-dasharray="6 3 1 3"><title>floor: a trivial policy ({level:.0f}) {sweep.UNDER_FLOOR_MARK}'
            "</title></line>"
            f'<text x="{width - 84}" y="{y(level) + 4:.1f}" font-size="10" fill="#444">floor '
            f"{sweep.UNDER_FLOOR_MARK}</text>"
        )
    for k, (name, curve) in enumerate(by_entry.items()):
        colour = _PALETTE[k % len(_PALETTE)]
        pts = curve["points"]
        band = [(x(p["factor"]), y(p["ci_high"])) for p in pts] + [(x(p["factor"]), y(p["ci_low"])) for p in pts[::-1]]
        parts.append(
            f'<polygon points="{" ".join(f"{a:.1f},{b:.1f}" for a, b in band)}" fill="{colour}" fill-opacity="0.15"/>'
        )
        line = " ".join(f"{x(p['factor']):.1f},{y(p['mean']):.1f}" for p in pts)
        parts.append(
            f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="1.5"><title>{html.escape(name)}'
            "</title></polyline>"
        )
        parts.append(
            f'<text x="{width - 84}" y="{21 + 14 * k}" font-size="11" fill="{colour}">{html.escape(name)}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


def _steps(n: int) -> str:
    """A budget, short: ``50K``, ``1M``, ``4,500``."""
    for unit, size in (("M", 1_000_000), ("K", 1_000)):
        if n >= size and n % size == 0:
            return f"{n // size}{unit}"
    return f"{n:,}"


def domains_not_run(official: dict[str, Any] | None, entries: dict[str, Entry]) -> list[str]:
    """The official suite's domains that no entry has results for (a board of per-domain entries)."""
    shown = domains_of(entries)
    return [d for d in (official or {}).get("domains", {}) if d not in shown]


def _seed_count(entry: Entry, domain: str) -> int:
    return sum(len(seeds) for seeds in ranked(entry)[0].get(domain, {}).values())


def _claims_choice(items: list[tuple[str, Entry]], domain: str) -> tuple[str, Entry] | None:
    """Of one agent's entries in one (trainer, precision) group, the one the claims use on ``domain`` (``None``
    where none has it).

    The rule (docs/submitting.md), never the file order: of the entries with results on the domain, the most
    seeds there, then the newest submission, then the first name in alphabetical order.
    """
    having = sorted((item for item in items if domain in ranked(item[1])[0]), key=lambda item: item[0])
    having.sort(key=lambda item: item[1].submitted, reverse=True)  # stable: newest first among equal seeds
    having.sort(key=lambda item: _seed_count(item[1], domain), reverse=True)
    return having[0] if having else None


def _one_run_choice(
    by_agent: dict[str, list[tuple[str, Entry]]], domain: str
) -> tuple[dict[str, tuple[str, Entry]], list[str]]:
    """The entries the claims compare on ``domain``: CLAC's (:func:`_claims_choice`), and of each other agent the
    choice among its entries from the run that trained CLAC's (seed k of every agent shares its initial weights
    and random streams only within one run: the comparison is paired by seed); with a note per agent that has
    entries on the domain but none from that run."""
    reference = _claims_choice(by_agent.get(claims.REFERENCE, []), domain)
    if reference is None:
        return {a: c for a, items in by_agent.items() if (c := _claims_choice(items, domain)) is not None}, []
    run = reference[1].trained_in
    chosen, notes = {claims.REFERENCE: reference}, []
    for agent, items in sorted(by_agent.items()):
        if agent == claims.REFERENCE:
            continue
        if (c := _claims_choice([(n, e) for n, e in items if e.trained_in == run], domain)) is not None:
            chosen[agent] = c
        elif _claims_choice(items, domain) is not None:
            notes.append(
                f"{agent} not compared on {domain}: none of its entries is from run {run}, which trained "
                f"{reference[0]} (the claims pair seed k across agents, so within one training run)"
            )
    return chosen, notes


def same_policies(a: Entry, b: Entry, domain: str) -> bool:
    """Whether two entries' policies on ``domain`` are one: the same archive, or every episode of the domain
    (each mode, split, seed and draw) the same return within :data:`RETURN_TOLERANCE`."""
    if a.policies is not None and b.policies is not None and a.policies.sha256 == b.policies.sha256:
        return True
    pairs = [
        (x, y)
        for mode in MODES
        for split, by_seed in a.episodes.get(mode, {}).get(domain, {}).items()
        for seed, x in by_seed.items()
        if (y := b.episodes.get(mode, {}).get(domain, {}).get(split, {}).get(seed)) is not None
    ]
    return bool(pairs) and all(
        len(x) == len(y) and all(abs(u - v) <= RETURN_TOLERANCE * max(1.0, abs(v)) for u, v in zip(x, y, strict=True))
        for x, y in pairs
    )


def identical_across_agents(by_agent: dict[str, list[tuple[str, Entry]]], domain: str) -> str:
    """``""``, or which entries of different agents carry the same policies on ``domain`` (:func:`same_policies`:
    one agent's results relabelled as another's)."""
    having = [(a, n, e) for a, items in sorted(by_agent.items()) for n, e in items if domain in ranked(e)[1]]
    found = [
        f"{n1} ({a1}) and {n2} ({a2}) carry the same policies"
        for i, (a1, n1, e1) in enumerate(having)
        for a2, n2, e2 in having[i + 1 :]
        if a1 != a2 and same_policies(e1, e2, domain)
    ]
    return "; ".join(found)


def entry_claims(by_agent: dict[str, Entry], domains: list[str], draws: bool = True) -> list[dict[str, Any]]:
    """The paper's claims (:func:`bench.claims.from_entries`) from one entry per agent, in every evaluation
    mode the entries have, on ``domains``: what a board page and ``bench compare`` of a board show
    (``draws=False``: claim 2 over seeds only, as :func:`bench.claims.claims` has it)."""
    per_seed = {mode: {a: e.seeds(mode) for a, e in by_agent.items() if e.seeds(mode)} for mode in MODES}
    episodes = {
        mode: {a: e.episodes[mode] for a, e in by_agent.items() if draws and mode in e.episodes} for mode in MODES
    }
    training = {a: e.training for a, e in by_agent.items()}
    return claims.from_entries(per_seed, training, domains, episodes, _claims_protocol(by_agent, domains))


def _claims_protocol(by_agent: dict[str, Entry], domains: list[str]) -> dict[str, Any] | None:
    """The resolved suite whose train split sets the claims' floor (:func:`bench.claims.floors`): CLAC's entry's
    own protocol where it carries one (schema 2 on), else its suite's official protocol."""
    entry = by_agent.get(claims.REFERENCE) or next(iter(by_agent.values()), None)
    if entry is None:
        return None
    protocol = entry.protocol or official_resolved(entry.suite)
    if protocol is None or not all(d in protocol.get("domains", {}) for d in domains if claims.is_robot(d)):
        return None
    return protocol


def domain_claims(by_domain: dict[str, dict[str, Entry]], draws: bool = True) -> list[dict[str, Any]]:
    """:func:`entry_claims` of each domain from the entries chosen for it (``{domain: {agent: entry}}``; a board
    of per-engine entries chooses per domain), in the order :func:`bench.claims.from_entries` gives."""
    found = [c for domain, chosen in by_domain.items() for c in entry_claims(chosen, [domain], draws)]
    return sorted(found, key=lambda c: (c["claim"], c["domain"], c["mode"]))


@dataclass(frozen=True)
class PaperGroup:
    """One (trainer, precision) group of a paper board's built-in agents' entries that carry policies, with the
    entries its claims use on each domain (:func:`_claims_choice`)."""

    label: str  # the entries used per agent, the trainer and precision, and the entries not used
    chosen: dict[str, dict[str, tuple[str, Entry]]]  # {domain: {agent: (entry name, entry)}}
    kind: str  # "trainer, precision" (and the protocol version where a board has several)
    version: int = 0  # the suite's protocol version its entries ran (0: not a shipped suite's)

    @property
    def by_domain(self) -> dict[str, dict[str, Entry]]:
        """``{domain: {agent: entry}}``, what :func:`domain_claims` takes."""
        return {d: {a: e for a, (_, e) in by_agent.items()} for d, by_agent in self.chosen.items()}

    def domain_label(self, domain: str) -> str:
        """The entries used on one domain: ``name (agent), ...; trainer, precision``."""
        return ", ".join(f"{n} ({a})" for a, (n, _) in sorted(self.chosen[domain].items())) + f"; {self.kind}"


def paper_groups(suite: str, entries: dict[str, Entry]) -> list[PaperGroup]:
    """On a paper suite's board, one :class:`PaperGroup` per (trainer, precision) that has an entry of CLAC and
    of at least one of SAC and MIRL on some domain (an unverified entry takes no part).

    The entries are chosen domain by domain (:func:`_claims_choice`), so a board of per-engine entries (the
    ``cross-sim`` board: one run per engine) is judged on every engine. The label names the entries used, and
    those not used on any domain.
    """
    if suite not in PAPER_SUITES:
        return []
    groups: dict[tuple[int, str, str], dict[str, list[tuple[str, Entry]]]] = {}
    for name, e in sorted(entries.items()):
        if e.agent.name in (claims.REFERENCE, *claims.OTHERS) and carries_policies(e):
            key = (entry_version(e) or 0, e.trainer, e.precision)  # claims never mix protocol versions
            groups.setdefault(key, {}).setdefault(e.agent.name, []).append((name, e))
    versions = {v for v, _, _ in groups}
    out = []
    for (version, trainer, precision), by_agent in sorted(groups.items(), key=lambda g: (-g[0][0], g[0][1:])):
        per_domain: dict[str, dict[str, tuple[str, Entry]]] = {}
        used: dict[str, list[str]] = {a: [] for a in by_agent}
        lacking: dict[str, str] = {}  # a domain with entries but no claims: what it lacks
        withheld: list[str] = []
        for domain in domains_of({n: e for items in by_agent.values() for n, e in items}):
            if copies := identical_across_agents(by_agent, domain):
                withheld.append(
                    f"no claims on {domain}: {copies} (an agent's label is its submitter's word; remove the copy)"
                )
                continue
            chosen, apart = _one_run_choice(by_agent, domain)
            withheld += apart
            if claims.REFERENCE not in chosen or not set(claims.OTHERS) & set(chosen):
                missing = claims.REFERENCE if claims.REFERENCE not in chosen else " or ".join(claims.OTHERS)
                lacking[domain] = f"no {missing} entry on {domain} yet, so no claims there"
                continue
            for a, (n, _) in chosen.items():
                if n not in used[a]:
                    used[a].append(n)
            per_domain[domain] = chosen
        if not per_domain and not withheld:
            continue
        label = ", ".join(f"{' + '.join(names)} ({a})" for a, names in sorted(used.items()) if names)
        kind = f"{trainer}, {precision}" + (f", {protocol_label(version)}" if len(versions) > 1 else "")
        label += f"; {kind}"
        runs = sorted({e.trained_in for chosen in per_domain.values() for _, e in chosen.values()})
        if runs:  # the claims pair seed k of every agent within one training run (_one_run_choice)
            label += f"; paired by seed within {'run' if len(runs) == 1 else 'runs'} {', '.join(runs)}"
        notes = []
        for a, items in sorted(by_agent.items()):
            unused = [(n, e) for n, e in items if n not in used[a]]
            alone = [n for n, e in unused if all(d in lacking for d in ranked(e)[1])]
            if alone:  # its domains have no claims: say what they lack
                why = "; ".join(dict.fromkeys(lacking[d] for n, e in unused if n in alone for d in ranked(e)[1]))
                notes.append(f"{', '.join(alone)} also {a}, not used: {why}")
            if chosen_over := [n for n, _ in unused if n not in alone]:
                notes.append(
                    f"{', '.join(chosen_over)} also {a}, not used (the claims take, per domain, the entry with the "
                    "most seeds, then the newest)"
                )
        notes += withheld
        out.append(PaperGroup(label + "".join(f"; {n}" for n in notes), per_domain, kind, version))
    return out


def old_verdicts(found: list[dict[str, Any]]) -> dict[tuple[int, str, str], str]:
    """``{(claim, domain, mode): verdict}`` of the protocol-1 rules (:mod:`bench.claims`), beside the plan's."""
    return {(c["claim"], c["domain"], c.get("mode", "training")): c["verdict"] for c in found}


def markdown_html(lines: list[str]) -> str:
    """The plain Markdown the analysis writes (headings, paragraphs with ``**bold**``, pipe tables) as HTML, every
    text escaped: the page shows what the README shows."""
    out, table = [], []

    def inline(text: str) -> str:
        parts = html.escape(text).split("**")
        return "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))

    def flush() -> None:
        if table:
            rows = [row for row in table if not row.startswith("|---")]
            head, *body = [[c.strip() for c in row.strip("|").split("|")] for row in rows]
            out.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in head) + "</tr>")
            out.extend("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>" for row in body)
            out.append("</table>")
            table.clear()

    for line in lines:
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#### "):
            out.append(f"<h3>{inline(line[5:])}</h3>")
        elif line:
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return "".join(out)


def protocol_label(version: int) -> str:
    """How a board names a protocol version of the paper suites."""
    names = {1: "protocol 1 (each split's own draws)", 2: "protocol 2 (paired draws)"}
    return names.get(version, f"protocol {version}")


def board_plan(suite: str, entries: dict[str, Entry]) -> list[tuple[str, dict[str, list[dict[str, Any]]]]]:
    """Claims 2 and 3 under the analysis plan (:mod:`bench.analysis`) for each :func:`paper_groups` group."""
    return [(g.label, analysis.from_entries(g.by_domain)) for g in paper_groups(suite, entries)]


def board_claims(suite: str, entries: dict[str, Entry]) -> list[tuple[str, list[dict[str, Any]]]]:
    """The paper's claims of each :func:`paper_groups` group: ``[(label, claims)]``."""
    return [(g.label, domain_claims(g.by_domain)) for g in paper_groups(suite, entries)]


def board_retention(suite: str, entries: dict[str, Entry]) -> list[tuple[str, str, list[str], list[list[str]]]]:
    """For each :func:`paper_groups` group and domain whose chosen entries carry 1-D sweeps of the same factors,
    every agent's retention (:func:`bench.sweep.kept`) and its difference with CLAC's, paired by seed and start
    (the entries of one protocol share their seeds' starts), in the mode CLAC's entry is ranked by:
    ``[(entries used there, domain, header, rows)]``, the table of :func:`bench.sweep.kept_rows`."""
    from bench import sweep

    out = []
    for group in paper_groups(suite, entries):
        for domain, chosen in group.by_domain.items():
            rows: list[dict[str, Any]] = []
            nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]] = {}
            for agent, e in chosen.items():
                agent_rows, agent_nominal = _sweep_inputs(agent, e, domain)
                rows += agent_rows
                nominal |= agent_nominal
            reference = chosen[claims.REFERENCE]
            floors = _floors_of(reference, [domain])
            found = sweep.curves(rows, nominal, reference=claims.REFERENCE, floors=floors)
            agents = found.get(ranked(reference)[2], {}).get(domain, {})
            params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
            if len(agents) > 1 and (found := sweep.kept_rows(agents, params)) is not None:
                out.append((group.domain_label(domain), domain, *found))
    return out


def _points_svg(entries: list[tuple[str, Entry]], domain: str, splits: Sequence[str]) -> str:
    """Per entry and split, every seed's score as a dot and the IQM with its 95% CI as a bar, inline SVG."""
    colours = [_PALETTE[k % len(_PALETTE)] for k in range(len(splits))]
    shown = []
    for name, e in entries:
        per_seed, cells, _ = ranked(e)
        shown.append((name, [(per_seed.get(domain, {}).get(s, {}), cells.get(domain, {}).get(s)) for s in splits]))
    values = [v for _, cs in shown for seeds, _ in cs for v in seeds.values()]
    values += [x for _, cs in shown for _, c in cs if c is not None for x in (c.ci_low, c.ci_high)]
    if not values:
        return ""
    lo, hi = min(values), max(values)
    pad = 0.05 * ((hi - lo) or 1.0)
    lo, hi = lo - pad, hi + pad
    step = 30 * len(splits) + 20
    width, height, left, bottom = max(320, step * len(shown) + 140), 240, 56, 30

    def y(v: float) -> float:
        return 10 + (hi - v) / (hi - lo) * (height - bottom - 10)

    parts = _svg_open(width, height, f"{domain}: per-seed scores", y, lo, hi)
    if lo < 0 < hi:
        parts.append(f'<line x1="{left}" x2="{width}" y1="{y(0):.1f}" y2="{y(0):.1f}" stroke="#bbb"/>')
    for k, (name, cs) in enumerate(shown):
        x0 = left + 10 + k * step
        for j, (seeds, c) in enumerate(cs):
            x = x0 + j * 30
            for n, (seed, v) in enumerate(sorted(seeds.items(), key=lambda item: int(item[0]))):
                jitter = ((n * 7) % 11 - 5) * 1.2  # a fixed spread, so equal scores stay visible
                parts.append(
                    f'<circle cx="{x + 10 + jitter:.1f}" cy="{y(v):.1f}" r="2.5" fill="{colours[j]}" '
                    f'fill-opacity="0.6"><title>{html.escape(name)} {splits[j]} seed {seed}: {v:.2f}</title></circle>'
                )
            if c is not None:
                parts.append(
                    f'<line x1="{x + 22}" x2="{x + 22}" y1="{y(c.ci_high):.1f}" y2="{y(c.ci_low):.1f}" '
                    f'stroke="#000"><title>{html.escape(name)} {splits[j]}: IQM {c.iqm:.2f} '
                    f"[{c.ci_low:.2f}, {c.ci_high:.2f}]</title></line>"
                    f'<line x1="{x + 18}" x2="{x + 26}" y1="{y(c.iqm):.1f}" y2="{y(c.iqm):.1f}" stroke="#000" '
                    'stroke-width="2"/>'
                )
        parts.append(f'<text x="{x0}" y="{height - 10}" font-size="11">{html.escape(name)}</text>')
    for j, split in enumerate(splits):  # the legend
        parts.append(
            f'<circle cx="{width - 75}" cy="{17 + 14 * j}" r="4" fill="{colours[j]}"/>'
            f'<text x="{width - 66}" y="{21 + 14 * j}" font-size="11">{split}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


SORT_SCRIPT = """
for (const table of document.querySelectorAll("table.board")) {
  table.querySelectorAll("th").forEach((th, col) => th.addEventListener("click", () => {
    const body = table.tBodies[0];
    const asc = th.dataset.order !== "asc";
    table.querySelectorAll("th").forEach(h => delete h.dataset.order);
    th.dataset.order = asc ? "asc" : "desc";
    const rows = Array.from(body.rows);
    const value = r => { const v = r.cells[col].dataset.value; return v === undefined ? r.cells[col].textContent : v; };
    rows.sort((a, b) => {
      const x = value(a), y = value(b), nx = parseFloat(x), ny = parseFloat(y);
      const c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : String(x).localeCompare(String(y));
      return asc ? c : -c;
    });
    rows.forEach(r => body.appendChild(r));
  }));
}
"""


CLAIM_RULES = (
    "How a verdict is reached (the project's reading of the paper, docs/fidelity.md): paired bootstrap over "
    "seed indices, 95% intervals; a gap comparison supports the claim when its interval lies above 0, CLAC's own "
    f"split / train when it lies above {claims.RETAINED}, claim 3's ratio when it lies inside "
    f"[{claims.SIMILAR[0]}, {claims.SIMILAR[1]}]; wholly on the other side contradicts, straddling is "
    "inconclusive; a claim is supported when every comparison is, contradicted when any is. A comparison "
    "leaning on an agent whose train-split mean does not beat, with 95% confidence, the better of doing nothing "
    "and uniform random actions on that split is not judged (the agent did not learn the task)."
)


def page(view: Board) -> str:
    """The board as a self-contained HTML page: sortable tables (click a header) and bar charts, no network."""
    from bench import sweep

    suite, by = view.suite, view.by
    out = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>capbench leaderboard: {html.escape(suite)}</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:1em 0}"
        "th,td{border:1px solid #ccc;padding:4px 8px;text-align:right}th{cursor:pointer;background:#f3f3f3}"
        "td:nth-child(2),td:nth-child(3){text-align:left}th[data-order=asc]::after{content:' \\25B2'}"
        "th[data-order=desc]::after{content:' \\25BC'}</style></head><body>",
        f"<h1>capbench leaderboard: {html.escape(suite)}</h1>",
        f"<p>Ranked by {html.escape(by)}; click a column header to sort. Intervals are 95% bootstrap CIs over "
        "seeds. Charts: each seed's score as a dot, per split, with the IQM and its 95% CI as a bar (a bimodal "
        "result shows as two clusters).</p>",
    ]
    if not view.entries:
        out.append("<p>No entries yet.</p>")
    for domain, rows in view.tables.items():
        out.append(
            f"<h2>{html.escape(domain)}</h2><table class='board' id='board-{html.escape(domain)}'><thead><tr>"
            "<th>rank</th><th>entry</th><th>agent</th><th>seeds</th>"
            + "".join(f"<th>{s} {m}</th>" for s, m in view.columns[domain])
            + "<th>budget</th><th>trainer</th><th>checked</th></tr></thead><tbody>"
        )
        for row in rows:
            cells = [
                f"<td>{row.rank}</td>",
                f"<td title='{html.escape(row.machine)}'>{html.escape(row.name)}</td>",
                f"<td>{html.escape(row.agent)}</td>",
                f"<td>{row.seeds}</td>",
            ]
            for v, ci in zip(row.values, row.intervals, strict=True):
                shown = "n/a" if v is None else f"{v:.2f}<small>{html.escape(ci)}</small>"
                cells.append(f"<td data-value='{'' if v is None else repr(v)}'>{shown}</td>")
            cells += [
                f"<td data-value='{row.budget}'>{_steps(row.budget)}</td>",
                f"<td>{row.trainer}, {row.precision}</td>",
                f"<td>{html.escape(row.checked)}</td>",
            ]
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table><p><small>Hover an entry's name for where it ran.</small></p>")
        splits = [split for split, stat in view.columns[domain] if stat == "iqm"]
        out.append(_points_svg([(row.name, view.entries[row.name]) for row in rows], domain, splits))
        for param, by_entry in sorted(view.sweeps.get(domain, {}).items()):
            out.append(f"<h3>{html.escape(domain)}: sweep over {html.escape(param)}</h3>")
            out.append(_sweep_svg(domain, param, by_entry))
        if rows_swept := _sweep_rows(swept := view.sweeps.get(domain, {})):
            out.append(
                f"<p>{html.escape(SWEEP_NOTE)}.</p><table><tr><th>entry</th><th>parameter</th><th>swept</th>"
                "<th>breaks below 1</th><th>breaks above 1</th></tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows_swept)
                + "</table>"
                + "".join(f"<p>{html.escape(t)}</p>" for t in sweep.under_floor_lines(_curves_of(swept)) if t)
            )
        for label, _, header, kept in (r for r in view.retention if r[1] == domain):
            title = sweep.kept_title(html.escape(domain), html.escape(header[2]), f" (entries {html.escape(label)})")
            out.append(
                f"<h3>{title}</h3><p>{html.escape(sweep.kept_note(header[2]))}</p><table><tr>"
                + "".join(f"<th>{html.escape(h)}</th>" for h in header)
                + "</tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in kept)
                + "</table>"
                + "".join(f"<p>{html.escape(t)}</p>" for t in sweep.kept_under_floor_lines(kept) if t)
            )
    for domain in view.not_run:
        out.append(
            f"<h2>{html.escape(domain)}</h2><p>Not run: no entry has results for this domain of the suite yet.</p>"
        )
    plans = dict(view.plan)
    for group, found in view.found_claims:
        out.append(f"<h2>The paper's claims, computed as the paper states them (entries {html.escape(group)})</h2>")
        out.append(f"<p>{html.escape(claims.INTERVAL_NOTE)} (docs/fidelity.md).</p>")
        for claim in found:
            out.append(
                f"<h3>Claim {claim['claim']}, {html.escape(claim['domain'])} ({claim['mode']}): {claim['verdict']}</h3>"
                f"<p>{html.escape(claim['statement'])}</p><table><tr><th>quantity</th><th>versus</th>"
                "<th>estimate [95% CI]</th><th>seeds</th><th>verdict</th></tr>"
            )
            for c in claim["comparisons"]:
                value = "n/a" if c["estimate"] is None else html.escape(claims.estimate_text(claim, c))
                out.append(
                    f"<tr><td>{html.escape(c['quantity'])}</td><td>{html.escape(c['versus'])}</td><td>{value}</td>"
                    f"<td>{c['n_seeds']}</td><td>{html.escape(claims.verdict_text(c))}</td></tr>"
                )
            out.append("</table>")
            out += [f"<p>{html.escape(note)}</p>" for note in claim.get("notes", [])]
        for side_by_side in claims.across_engines(found):
            engines = side_by_side["engines"]
            out.append(
                f"<h3>Claim {side_by_side['claim']}, {html.escape(side_by_side['task'])} ({side_by_side['mode']}) "
                f"across engines</h3><p>{html.escape(side_by_side['summary'])}.</p><table class='engines'><tr>"
                "<th>quantity</th><th>versus</th>" + "".join(f"<th>{html.escape(e)}</th>" for e in engines) + "</tr>"
            )
            for row in side_by_side["rows"]:
                texts = [claims.cell_text(row["by_engine"].get(e), side_by_side["claim"]) for e in engines]
                cells = "".join(f"<td>{html.escape(text)}</td>" for text in texts)
                out.append(
                    f"<tr><td>{html.escape(row['quantity'])}</td><td>{html.escape(row['versus'])}</td>{cells}</tr>"
                )
            out.append("</table>")
        out.append(f"<p>{html.escape(CLAIM_RULES)}</p>")
        if group in plans:
            out.append(markdown_html(analysis.markdown(plans[group], old_verdicts(found))))
    if view.unverified:
        out.append(
            "<h2>Unverified entries</h2><p>No policies to re-run: their per-seed numbers are taken on trust; "
            "they take no part in the paper's claims.</p><ul>"
        )
        out += [f"<li>{html.escape(n)}: {html.escape(why)}</li>" for n, why in view.unverified]
        out.append("</ul>")
    if view.left_out:
        out.append("<h2>Entries left out</h2><p>These entries do not verify and are not ranked:</p><ul>")
        out += [f"<li>{html.escape(n)}: {html.escape(problems)}</li>" for n, problems in view.left_out]
        out.append("</ul>")
    out.append(f"<script>{SORT_SCRIPT}</script></body></html>")
    return "\n".join(out)


def _board_extra(suite: str, entries: dict[str, Entry]) -> dict[str, Any]:
    """What a board page shows beside its tables, computed once: the claims, retention and the plan's verdicts."""
    return {
        "found_claims": board_claims(suite, entries),
        "retention": board_retention(suite, entries),
        "plan": board_plan(suite, entries),
    }


def render(
    root: Path, suite: str, by: str = DEFAULT_BY, write: bool = True, sample: int | None = SHOW_SAMPLE
) -> tuple[dict[str, Entry], Path, Path, dict[str, list[str]], dict[str, tuple[str, list[str]]]]:
    """Write the board's README.md and index.html from the entries that verify (unless ``write`` is False).

    Returns those entries, the two paths, ``{entry: [problems]}`` for each entry left out (an entry
    that fails the data checks, or whose policies do not give its numbers on ``sample`` re-run draws per
    (domain, mode, split), is never ranked, so it cannot push the others around), and the entries kept
    with a few episodes that came out differently on this CPU kind (:attr:`Verification.differed`).
    """
    parse_metric(by)
    checked = verify(root, suite, sample)
    entries, left_out = checked.entries, checked.problems
    check_metric(by, entries)
    official = official_resolved(suite)
    folder = board_dir(root, suite)
    readme, index = folder / "README.md", folder / "index.html"
    if write:
        extra = _board_extra(suite, entries)
        view = board(suite, entries, by, left_out, not_run=domains_not_run(official, entries), **extra)
        safefs.write_text(readme, markdown(view))
        safefs.write_text(index, page(view))
    return entries, readme, index, left_out, checked.differed


# --- an entry as a run directory -------------------------------------------------------------------


def materialise(entry_file: Path, out: Path) -> Path:
    """A run directory made from a leaderboard entry that carries its policies, so that ``bench sweep``,
    ``bench report`` and ``bench trace --worst`` work on a board's results without the run that made them:
    ``out/<suite>-<run_hash>-entry-<name>/`` with a store (the entry's protocol, one finished job per domain
    and seed, every stored episode's return with its draw's factors) and ``policies/<job>.npz`` from the
    archive. The entry is checked first (its data and its policies' digest); an existing directory of the
    same entry is reused, so a sweep of it resumes. Training curves, episode lengths and the physics read
    back are not in entries: curves are empty, lengths 0, physics ``{}`` (a note in the store says so). The
    entry's own sweep episodes, if it has any, are in the store too."""
    import domains
    from bench import policies as policy_files
    from bench.plan import Job
    from bench.store import Store
    from bench.suite import _job_id

    entry_file = Path(entry_file)
    if entry_file.is_symlink() or not entry_file.is_file():
        raise ValueError(f"{str(entry_file)!r} is not a leaderboard entry file (leaderboards/<suite>/<name>.json)")
    try:
        entry = Entry.model_validate_json(entry_file.read_text())
    except ValidationError as err:
        first = err.errors()[0]
        raise ValueError(f"{entry_file}: not an entry ({'.'.join(map(str, first['loc']))}: {first['msg']})") from None
    if not carries_policies(entry):
        raise ValueError(f"{entry_file}: {trust_note(entry)}; only an entry with its policies can be swept")
    problems = entry_problems(entry, entry.suite, official_resolved(entry.suite))
    if problems:
        raise ValueError(f"{entry_file} does not hold: " + "; ".join(problems))
    archive = read_policies(entry_file.parent, entry)
    agent = entry.agent.name
    resolved = {
        **entry.protocol,
        "agents": {agent: entry.agent.config},
        "training": {"trainer": {agent: entry.trainer}, "precision": entry.precision, "device": "cpu"},
    }
    run_dir = Path(out) / f"{entry.suite}-{entry.run_hash}-entry-{entry.name}"
    run_dir.mkdir(parents=True, exist_ok=True)
    safefs.check_tree(run_dir, "run directory")
    store = Store(run_dir / "results.sqlite")
    try:
        if store.run_info() is not None:
            return run_dir  # made before: its sweeps resume
        jobs, results = [], []
        for domain, by_seed in archive.items():
            protocol = entry.protocol["domains"][domain]
            for seed, policy in sorted(by_seed.items()):
                job = Job(
                    job_id=_job_id(domain, agent, seed),
                    domain=domain,
                    agent=agent,
                    seed=seed,
                    steps=int(protocol["steps"]),
                    chunks=1,
                    blocks=int(protocol.get("blocks", 1)),
                    agent_kwargs={},
                    splits=tuple(protocol["splits"]),
                    eval_episodes=int(protocol["eval_episodes"]),
                    eval_seed=int(entry.protocol["eval_seed"]),
                    trace=0,
                    eval_modes=tuple(entry.episodes),
                    train=str(protocol.get("train", "train")),
                    split_ranges={
                        n: r for n, r in (entry.protocol.get("split_ranges") or {}).items() if n in protocol["splits"]
                    },
                    eval_pairing=str(entry.protocol.get("eval_pairing", "split")),
                    eval_batch=int(entry.protocol.get("eval_batch", 1)),
                )
                jobs.append(job)
                policy_files.write(run_dir, job.job_id, policy, cpu=entry.cpu)  # evaluated where the entry was
                episodes = []
                for mode, by_domain in entry.episodes.items():
                    for split, by_seed_returns in by_domain.get(domain, {}).items():
                        draws = domains.eval_manifest(domain, job.split_of(split), job.eval_episodes, job.eval_seed)
                        for idx, value in enumerate(by_seed_returns.get(str(seed), [])):
                            factors = {k: v for k, v in draws[idx].items() if isinstance(v, int | float)}
                            episodes.append(
                                {"mode": mode, "split": split, "idx": idx, "return": value, "length": 0}
                                | {"params": factors, "physics": {}}
                            )
                results.append(
                    {
                        "job_id": job.job_id,
                        "curve": [],
                        "episodes": episodes,
                        "steps": job.steps,
                        "wall_s": 0.0,
                        "notes": [
                            f"made from leaderboard entry {entry_file} (run {entry.run_hash}): no training curves; "
                            "episode lengths and the physics read back are not kept in entries"
                        ],
                    }
                )
        store.add_jobs(jobs)
        for result in results:
            store.record_result(result)
        ids = {(j.domain, j.seed): j.job_id for j in jobs}
        store.record_sweep(
            [
                {
                    "job_id": ids[(domain, int(seed))],
                    "mode": mode,
                    "point": point,
                    "idx": idx,
                    "return": value,
                    "length": 0,
                    "error": None if value is not None else "failed (as the entry records it)",
                    "params": json.loads(point),
                    "physics": {},
                }
                for mode, by_domain in entry.sweeps.items()
                for domain, by_point in by_domain.items()
                for point, by_seed in by_point.items()
                for seed, values in by_seed.items()
                if (domain, int(seed)) in ids
                for idx, value in enumerate(values)
            ]
        )  # the entry's own sweeps: a sweep of the entry adds to them, never reruns them
        store.init_run(
            entry.run_hash, entry.suite, entry.description, entry.overrides.get("scale", 1.0), resolved, entry.versions
        )
    finally:
        store.close()
    return run_dir
