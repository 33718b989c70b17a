"""Suites: TOML files naming domains, agents, seeds, budgets and evaluation; resolved into jobs.

A suite is validated with pydantic (unknown keys are errors, reported with their line), then
resolved with the command line's overrides into a :class:`~bench.plan.job.Plan` (:mod:`bench.plan.job`): the
exact list of jobs and everything that decides their results. The plan's hash names the run directory, so the same
resolved suite always lands in the same place and a second ``bench run`` resumes it.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, ValidationError, field_validator

import domains
import domains as domains_layer
from bench.plan.job import DEFAULT_PRECISION, TRAINERS, Job, Plan, PopulationJob, versions
from bench.plan.protocol import Protocol

__all__ = ["TRAINERS", "Job", "Plan", "PopulationJob", "check_plan", "list_suites", "load_suite", "resolve", "versions"]

SUITE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")  # letters, digits, '_' and '-': never a path


# Ceilings that keep a typo from becoming a run that never ends (the paper's largest budget is 1M
# steps and 20 seeds); strict types keep `seeds = true` or `steps = "10"` from passing as numbers.
MAX_STEPS = 1_000_000_000
MAX_SEEDS = 10_000


class DomainPlanModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    steps: PositiveInt = Field(le=MAX_STEPS, description="training steps per job")
    coef: float | None = Field(
        default=None, gt=0, allow_inf_nan=False, description="alpha / beta for every built-in agent"
    )
    seeds: PositiveInt | None = Field(
        default=None, le=MAX_SEEDS, description="seeds for this domain (else the suite's)"
    )
    eval_episodes: PositiveInt = Field(default=10, description="parameter draws per split, one episode each")
    splits: list[str] = Field(default_factory=lambda: ["train", "random", "extreme"])
    blocks: PositiveInt = Field(default=1, description="N-chain: resample the hidden values between blocks")
    train: str = Field(
        default="train",
        description="the split the agents train on: train (the nominal point, the paper's protocol), random, "
        "extreme or a split of [split_ranges] (domain-randomised training)",
    )
    block_warmup: bool = Field(
        default=False,
        description="N-chain: start every block with learning_starts uniform-random steps and no updates, "
        "as the authors' scripts do by calling learn() anew for each block",
    )
    observe_params: bool | None = Field(
        default=None,
        description="append each factor parameter's factor in force to the observation, in training and "
        "evaluation (context visible); unset: the suite's observe_params",
    )

    @field_validator("splits")
    @classmethod
    def _distinct_splits(cls, value: list[str]) -> list[str]:
        if not value:
            raise ValueError("must name at least one split (train, random, extreme)")
        repeated = sorted({s for s in value if value.count(s) > 1})
        if repeated:
            raise ValueError(f"names {', '.join(map(repr, repeated))} more than once; list each split once")
        return value


MAX_SPLIT_RANGES = 64  # a suite's own [split_ranges] tables; each is checked against every domain using it


class SuiteModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    name: str = Field(pattern=SUITE_NAME.pattern, description="a plain name: it names the run directory")
    description: str = ""
    seeds: PositiveInt = Field(default=1, le=MAX_SEEDS)
    checkpoints: PositiveInt = 1
    eval_seed: int = Field(default=0, ge=0)
    eval_modes: list[Literal["deterministic", "stochastic"]] = Field(
        default_factory=lambda: ["deterministic"],
        description="how each draw is evaluated: the policy's mean action, and/or a sample from the policy "
        "seeded from the draw (the authors' CLAC always sampled)",
    )
    eval_pairing: Literal["split", "start"] = Field(
        default="split",
        description='"start": draw i of every split starts from train draw i\'s reset seed and noise stream, so a '
        'gap is the physics alone (protocol version 2); "split": each split\'s draws start from their own',
    )
    eval_batch: PositiveInt = Field(
        default=1,
        le=64,
        description="draws of a split each policy steps through together in one process (one stacked forward "
        "per step); part of the protocol, since a wider forward rounds differently",
    )
    version: PositiveInt = Field(default=1, description="the suite's protocol version (earlier ones: [earlier])")
    earlier: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="the suite's earlier protocol versions, each as the keys it had otherwise "
        '([earlier.1] eval_episodes = ..., [earlier.1.domains."x"] ...); load one as NAME@VERSION',
    )
    value_network: bool = False
    observe_params: bool = Field(
        default=False,
        description="every domain's agents see the factors in force appended to the observation (a domain's own "
        "observe_params wins); part of the run's identity",
    )
    trace: int = Field(default=0, ge=0)
    agent_defaults: dict[str, Any] = Field(default_factory=dict)
    agents: dict[str, dict[str, Any]]
    domains: dict[str, DomainPlanModel]
    # splits the suite defines: {name: {parameter: factor | [lo, hi] | [[lo, hi], ...]}}, checked by
    # domains.parse_ranges against each domain that uses them
    split_ranges: dict[str, dict[str, Any]] = Field(default_factory=dict)

    @field_validator("split_ranges")
    @classmethod
    def _split_names(cls, value: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        if len(value) > MAX_SPLIT_RANGES:
            raise ValueError(f"{len(value)} split ranges; a suite defines at most {MAX_SPLIT_RANGES}")
        for name in value:
            if name in domains.SPLIT_NAMES:
                raise ValueError(f"{name!r} is a built-in split; give yours another name")
            if not SUITE_NAME.match(name):
                raise ValueError(f"split name {name!r} must be a plain name (letters, digits, '_' or '-')")
        return value

    @field_validator("eval_modes")
    @classmethod
    def _modes(cls, value: list[str]) -> list[str]:
        if not value or len(set(value)) != len(value):
            raise ValueError("must name deterministic and/or stochastic, each once")
        return sorted(value)  # deterministic first

    @field_validator("agents", "domains")
    @classmethod
    def _not_empty(cls, value: dict) -> dict:
        if not value:
            raise ValueError("must name at least one entry")
        return value


# --- finding and reading suites ------------------------------------------------------------------


def list_suites() -> list[str]:
    """The suites shipped with capbench (a ``_<name>.toml`` beside them is a shared part, see :func:`extended`)."""
    return sorted(
        p.name[: -len(".toml")]
        for p in resources.files("bench.suites").iterdir()
        if p.name.endswith(".toml") and not p.name.startswith("_")
    )


#: top-level tables a suite takes key by key from the part it extends (its own keys win)
EXTENDED_TABLES = ("agent_defaults",)


def extended(data: dict[str, Any], source: str, suite_path: Path | None) -> dict[str, Any]:
    """A suite's data with the part named by its ``extends`` merged in: ``extends = "paper-agents"`` is the
    shipped ``bench/suites/_paper-agents.toml``, anything else a TOML file relative to the suite's folder.
    The part may hold only the settings every suite may (no name, domains or agents); the suite's own
    values win, tables listed in :data:`EXTENDED_TABLES` key by key. The result is what the suite would be
    with the part written out in it, so it resolves to the same jobs and the same run hash."""
    name = data.pop("extends", None)
    if name is None:
        return data
    if not isinstance(name, str) or not name:
        raise ValueError(f'{source}: extends must name a shared part (e.g. "paper-agents"); got {name!r}')
    shipped = resources.files("bench.suites") / f"_{name}.toml"
    if shipped.is_file():
        where, text = f"shared part {name!r}", shipped.read_text()
    else:
        path = (suite_path.parent if suite_path is not None else Path.cwd()) / name
        if not path.is_file():
            parts = sorted(
                p.name[1 : -len(".toml")]
                for p in resources.files("bench.suites").iterdir()
                if p.name.startswith("_") and p.name.endswith(".toml")
            )
            raise ValueError(
                f"{source}: extends {name!r} is neither a shipped part ({', '.join(parts)}) nor a file {str(path)!r}"
            )
        where, text = str(path), path.read_text()
    try:
        base = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{where} (extended by {source}) is not valid TOML: {err}") from None
    forbidden = sorted(set(base) & {"name", "description", "domains", "agents", "extends"})
    if forbidden:
        raise ValueError(f"{where} (extended by {source}) may not set {', '.join(forbidden)}; a suite says those")
    merged = {**base, **data}
    for table in EXTENDED_TABLES:
        if isinstance(base.get(table), dict) and isinstance(data.get(table), dict):
            merged[table] = {**base[table], **data[table]}
    return merged


#: where a checkout keeps the example suites, and the path the README and docs name them by
EXAMPLES_FOLDER = ("examples", "suites")


def example_suites() -> dict[str, Path]:
    """The example suites capbench ships (``examples/suites/*.toml``; in a wheel inside ``bench.examples``), by name."""
    folder = resources.files("bench.examples") / "suites"
    if not folder.is_dir():
        return {}
    files = sorted((p for p in folder.iterdir() if p.name.endswith(".toml")), key=str)
    return {p.name[: -len(".toml")]: Path(str(p)) for p in files}


def suite_file(name_or_path: str) -> Path:
    """The TOML file a suite path names: the path itself, or, for ``examples/suites/<name>.toml`` where no such
    file is (outside a checkout), the copy capbench ships. ``ValueError`` saying it is missing otherwise."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = example_suites()
    if tuple(path.parts[-3:-1]) == EXAMPLES_FOLDER and path.stem in shipped and not path.exists():
        return shipped[path.stem]
    where = "" if path.is_absolute() else f" (in {Path.cwd()})"
    kind = "is not a file" if path.exists() else "does not exist"
    examples = ", ".join(f"examples/suites/{n}.toml" for n in shipped)
    raise ValueError(
        f"suite file {str(path)!r} {kind}{where}; name a shipped suite ({', '.join(list_suites())}), an example "
        f"({examples}; `bench suites --examples`) or a TOML file that is there"
    )


def suite_text(name_or_path: str) -> tuple[str, str]:
    """``(source, text)`` of a shipped suite name or a path to a TOML file (the source: the file read)."""
    if name_or_path in list_suites():
        return f"suite {name_or_path!r}", (resources.files("bench.suites") / f"{name_or_path}.toml").read_text()
    if Path(name_or_path).suffix == ".toml" or Path(name_or_path).exists():
        path = suite_file(name_or_path)
        return str(path), path.read_text()
    raise ValueError(f"unknown suite {name_or_path!r}; known: {', '.join(list_suites())} (or a path to a .toml file)")


def _line_of(text: str, loc: tuple[Any, ...]) -> int | None:
    """The line where the key at ``loc`` (pydantic's error location) is written, best effort."""
    keys = [str(k) for k in loc if isinstance(k, str)]
    if not keys:
        return None
    lines = text.splitlines()
    start = 0
    for depth, key in enumerate(keys):
        pattern = re.compile(rf'^\s*(\[+\s*)?([\w."/-]*\.)?"?{re.escape(key)}"?\s*(=|\]|\.)')
        for i in range(start, len(lines)):
            if pattern.search(lines[i]):
                start = i
                break
        else:
            return start + 1 if depth else None
    return start + 1


VERSIONED_NAME = re.compile(r"^(?P<name>.+)@(?P<version>[0-9]+)$")


def split_version(name_or_path: str) -> tuple[str, int | None]:
    """``("paper", 1)`` for ``"paper@1"``; ``(name, None)`` for a name without a version."""
    found = VERSIONED_NAME.match(name_or_path)
    return (found["name"], int(found["version"])) if found else (name_or_path, None)


def at_version(data: dict[str, Any], version: int, source: str) -> dict[str, Any]:
    """A suite's data as its protocol version ``version`` was: the current one, or an ``[earlier.N]`` table's keys
    laid over it (a ``domains`` table domain by domain, key by key)."""
    current = data.get("version", 1)
    if version == current:
        return data
    earlier = data.get("earlier", {})
    if not isinstance(earlier, dict) or str(version) not in earlier:
        known = sorted({current, *(int(k) for k in earlier if str(k).isdigit())}) if isinstance(earlier, dict) else []
        raise ValueError(f"{source} has no protocol version {version}; it has {', '.join(map(str, known)) or current}")
    changes = earlier[str(version)]
    out = {k: v for k, v in data.items() if k != "earlier"}
    for key, value in changes.items():
        if key == "domains" and isinstance(value, dict):
            out["domains"] = {d: {**p, **value.get(d, {})} for d, p in out.get("domains", {}).items()}
        else:
            out[key] = value
    out["version"] = version
    return out


def load_suite(name_or_path: str) -> SuiteModel:
    """Read and validate a suite (``NAME@N``: its protocol version N); ``ValueError`` naming the file, the line and
    what was wrong."""
    name_or_path, version = split_version(name_or_path)
    source, text = suite_text(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{source} is not valid TOML: {err}") from None
    shipped = name_or_path in list_suites()
    data = extended(data, source, None if shipped else Path(source))
    if version is not None:
        data = at_version(data, version, source)
    try:
        suite = SuiteModel.model_validate(data)
    except ValidationError as err:
        problems = []
        for e in err.errors():
            where = ".".join(str(k) for k in e["loc"])
            line = _line_of(text, e["loc"])
            at = f" (line {line})" if line else ""
            what = "unknown key" if e["type"] == "extra_forbidden" else e["msg"]
            if e["type"] == "string_pattern_mismatch" and tuple(e["loc"]) == ("name",):
                what = "must be a plain name (letters, digits, '_' or '-'; it names the run directory)"
            problems.append(f"{where}{at}: {what}")
        raise ValueError(f"{source} is malformed:\n  " + "\n  ".join(problems)) from None
    known = domains.list_domains()
    for domain_id, plan in suite.domains.items():
        if domain_id not in known:
            line = _line_of(text, ("domains", domain_id))
            raise ValueError(
                f"{source}{f' (line {line})' if line else ''}: unknown domain {domain_id!r}; known: {', '.join(known)}"
            )
        _check_splits(source, text, suite, domain_id, plan)
        if plan.blocks > 1 and domain_id != "nchain":
            raise ValueError(
                f"{source}: 'blocks' (hidden-value resampling) applies to the N-chain only, not {domain_id!r}"
            )
        if plan.block_warmup and plan.blocks <= 1:
            raise ValueError(f"{source}: {domain_id}: 'block_warmup' needs 'blocks' > 1 (it restarts each block)")
        if plan.steps % plan.blocks:
            raise ValueError(
                f"{source}: {domain_id}: steps ({plan.steps}) must be a multiple of blocks ({plan.blocks})"
            )
    used = {split for plan in suite.domains.values() for split in (*plan.splits, plan.train)}
    if unused := [name for name in suite.split_ranges if name not in used]:
        line = _line_of(text, ("split_ranges", unused[0]))
        raise ValueError(
            f"{source}{f' (line {line})' if line else ''}: [split_ranges] defines {', '.join(map(repr, unused))}, "
            "which no domain evaluates or trains on (its parameters cannot be checked against a domain's); add it "
            "to a domain's splits or remove it"
        )
    return suite


def _check_splits(source: str, text: str, suite: SuiteModel, domain_id: str, plan: DomainPlanModel) -> None:
    """Every split a domain evaluates on or trains on exists for it, and the suite's own ranges fit its parameters."""
    domain = domains.get(domain_id)
    factors = [p.name for p in domain.parameters if p.kind == "factor"]
    for split in [*plan.splits, plan.train]:
        if split in suite.split_ranges:
            line = _line_of(text, ("split_ranges", split))
            try:
                domains.parse_ranges(split, suite.split_ranges[split], factors)
            except ValueError as err:
                raise ValueError(f"{source}{f' (line {line})' if line else ''}: {domain_id}: {err}") from None
        elif split not in domain.splits:
            own = f"; the suite defines {', '.join(suite.split_ranges)}" if suite.split_ranges else ""
            what = "train" if split == plan.train and split not in plan.splits else "splits"
            raise ValueError(
                f"{source}: {domain_id}: {what} names split {split!r}, which is neither built in "
                f"({', '.join(domain.splits)}) nor defined in [split_ranges]{own}"
            )
    if plan.train != "train" and domain_id == "nchain":
        raise ValueError(
            f"{source}: nchain: train = {plan.train!r}: the N-chain's training distribution is its block "
            "resampling ('blocks'); domain-randomised training applies to the physics domains"
        )


def used_ranges(suite: SuiteModel, plan: DomainPlanModel) -> dict[str, dict[str, list[list[float]]]]:
    """The suite's own splits that a domain uses, as intervals: ``{name: {parameter: [[lo, hi], ...]}}``."""
    out = {}
    for name in dict.fromkeys([*plan.splits, plan.train]):
        if name in suite.split_ranges:
            split = domains.parse_ranges(name, suite.split_ranges[name])
            out[name] = {p: [[lo, hi] for lo, hi in union] for p, union in split.intervals.items()}
    return out


# --- resolving into jobs -------------------------------------------------------------------------


def suite_splits(
    suite: str, domain_id: str | None
) -> tuple[list[str], dict[str, str], dict[str, dict[str, dict[str, list[list[float]]]]]]:
    """A suite's domains (or ``domain_id`` of them), the split each trains on, and the splits each evaluates on
    and trains on as ``{domain: {split: {parameter: [[lo, hi], ...]}}}``, the suite's own splits among them
    (``bench domains --suite``)."""
    model = load_suite(suite)
    if domain_id is not None and domain_id not in model.domains:
        raise ValueError(f"{domain_id!r} is not a domain of suite {suite!r}; it has: {', '.join(model.domains)}")
    ids = [domain_id] if domain_id is not None else list(model.domains)
    trains_on, splits = {}, {}
    for d in ids:
        plan = model.domains[d]
        ranges = used_ranges(model, plan)
        trains_on[d] = plan.train
        names = dict.fromkeys([*plan.splits, plan.train])
        factors = [p.name for p in domains.get(d).parameters if p.kind == "factor"]
        nominal = {p: [[1.0, 1.0]] for p in factors}  # a parameter a split does not name stays nominal
        splits[d] = {n: {**nominal, **domains.split_of(d, n, ranges).to_json()} for n in names}
    return ids, trains_on, splits


def job_id_of(domain_id: str, agent: str, seed: int) -> str:
    slug = re.sub(r"[^A-Za-z0-9]+", "-", f"{domain_id}-{agent}").strip("-").lower()
    return f"{slug}-s{seed}"


def resolve(
    suite: SuiteModel,
    *,
    scale: float = 1.0,
    seeds: int | None = None,
    agents: list[str] | None = None,
    domain_ids: list[str] | None = None,
    trace: int | None = None,
    trainer: str | None = None,
    precision: str = DEFAULT_PRECISION,
    device: str = "cpu",
    members_per_job: int | None = None,
    eval_episodes: int | None = None,
    first_seed: int = 0,
) -> Plan:
    """Apply the command line's overrides and expand the suite into its jobs.

    ``first_seed``: the seeds of every domain are ``first_seed`` to ``first_seed + seeds - 1`` (more seeds of a
    protocol that an earlier run trained from 0: seed k's initial weights and random streams are the same in
    every run, so the new seeds pair with the old ones by seed). It enters the identity only when not 0.

    ``eval_episodes``: the draws per split of every domain instead of the suite's (a try-out's shorter
    evaluation); like ``scale`` it is part of the run's identity, so such a run is not the suite's protocol.

    ``trainer``: ``"population"`` (a RegularisedSAC agent's seeds trained together, :mod:`algos.population`),
    ``"sb3"`` (one SB3 process per job), or ``None``: population for the agents that build a RegularisedSAC
    (:func:`algos.trains_as_population`), sb3 for the others. ``precision`` and ``device`` apply to the
    population trainer. Where any agent trains as a population, the trainer, precision, device type and
    ``members_per_job`` enter the run's identity (its results differ from the per-job path's at the level of
    floating point).
    """
    _check_overrides(scale, trace, seeds, eval_episodes, first_seed)
    traced = suite.trace if trace is None else trace
    chosen_domains, chosen_agents = _chosen(suite, domain_ids, agents)

    resolved_domains: dict[str, Any] = {}
    all_ranges: dict[str, dict[str, list[list[float]]]] = {}
    for domain_id, plan in chosen_domains.items():
        resolved_domains[domain_id] = _resolved_domain(suite, domain_id, plan, scale, seeds, eval_episodes, first_seed)
        all_ranges.update(used_ranges(suite, plan))
    resolved = {
        "suite": suite.name,
        "scale": scale,
        "checkpoints": suite.checkpoints,
        "eval_seed": suite.eval_seed,
        "trace": traced,
        "domains": resolved_domains,
        "agents": copy.deepcopy({a: agent_kwargs(suite, a, t, None) for a, t in chosen_agents.items()}),
    }
    if suite.eval_modes != ["deterministic"]:  # a key added later: in the identity only when it changes anything
        resolved["eval_modes"] = list(suite.eval_modes)
    if suite.eval_pairing != "split":  # protocol version 2's keys: absent from earlier runs' identities
        resolved["eval_pairing"] = suite.eval_pairing
    if suite.eval_batch != 1:
        resolved["eval_batch"] = suite.eval_batch
    if all_ranges:  # likewise: the suite's own splits, only those its chosen domains use
        resolved["split_ranges"] = all_ranges
    protocol = Protocol(resolved)
    jobs = [
        protocol.job(
            domain_id,
            seed,
            agent=agent,
            job_id=job_id_of(domain_id, agent, seed),
            agent_kwargs=agent_kwargs(suite, agent, table, plan.coef),
            trace=traced,
        )
        for domain_id, plan in chosen_domains.items()
        for agent, table in chosen_agents.items()
        for seed in protocol.domain(domain_id).seed_numbers
    ]
    _check_job_ids(jobs)
    training = _training(list(chosen_agents), trainer, precision, device, members_per_job)
    if training is not None:  # absent on the per-job path, so its runs keep the hashes they always had
        resolved["training"] = training
    return Plan(suite.name, suite.description, scale, resolved, tuple(jobs), device=device)


def _resolved_domain(
    suite: SuiteModel,
    domain_id: str,
    plan: DomainPlanModel,
    scale: float,
    seeds: int | None,
    eval_episodes: int | None,
    first_seed: int = 0,
) -> dict[str, Any]:
    """One domain's part of the resolved suite: its table with the command line's overrides applied."""
    blocks = plan.blocks
    steps = max(blocks, round(plan.steps * scale / blocks) * blocks)
    n_seeds = seeds if seeds is not None else (plan.seeds or suite.seeds)
    # a key added after the first landing enters the identity only when set, so the runs and
    # leaderboard entries of suites that do not use it keep their hashes
    later = {"block_warmup"} if not plan.block_warmup else set()
    later |= {"train"} if plan.train == "train" else set()
    later.add("observe_params")  # entered below only when on
    dumped = plan.model_dump(exclude=later)
    if plan.observe_params if plan.observe_params is not None else suite.observe_params:
        dumped["observe_params"] = True
    revision = domains.get(domain_id).revision
    if revision != 1:  # likewise: a revised task (domains.Domain.revision) makes new runs and entries
        dumped["revision"] = revision
    if eval_episodes is not None:
        dumped["eval_episodes"] = eval_episodes
    if first_seed:  # likewise: a run of more seeds of a protocol (--first-seed)
        dumped["first_seed"] = first_seed
    return {**dumped, "steps": steps, "seeds": n_seeds}


#: the most draws per split ``--eval-episodes`` takes (the paper-protocol boards use 500)
MAX_EVAL_EPISODES = 100_000


def _check_overrides(
    scale: float, trace: int | None, seeds: int | None, eval_episodes: int | None = None, first_seed: int = 0
) -> None:
    """The command line's ``--scale``, ``--trace``, ``--seeds``, ``--eval-episodes`` and ``--first-seed`` within
    their ranges."""
    if eval_episodes is not None and not 1 <= eval_episodes <= MAX_EVAL_EPISODES:
        raise ValueError(
            f"--eval-episodes must be between 1 and {MAX_EVAL_EPISODES:,} draws per split; got {eval_episodes}"
        )
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"--scale must be a finite positive number; got {scale}")
    if trace is not None and trace < 0:
        raise ValueError(f"--trace must be 0 or more episodes per job and split; got {trace}")
    if seeds is not None and not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be between 1 and {MAX_SEEDS}; got {seeds}")
    if not 0 <= first_seed <= MAX_SEEDS:
        raise ValueError(f"--first-seed must be between 0 and {MAX_SEEDS}; got {first_seed}")


def _chosen(
    suite: SuiteModel, domain_ids: list[str] | None, agents: list[str] | None
) -> tuple[dict[str, DomainPlanModel], dict[str, dict[str, Any]]]:
    """The suite's domains and agents that ``--domains`` and ``--agents`` keep (all where they are not given);
    an unknown domain, agent name or import path fails here, before any work."""
    import algos  # the harness layer may import agents; agent plug-ins load here

    chosen_domains = dict(suite.domains)
    if domain_ids:
        unknown = [d for d in domain_ids if d not in chosen_domains]
        if unknown:
            names = ", ".join(map(repr, unknown))
            raise ValueError(f"--domains: {names} not in suite {suite.name!r}; it has: {', '.join(chosen_domains)}")
        chosen_domains = {d: chosen_domains[d] for d in domain_ids}
    chosen_agents = dict(suite.agents)
    if agents:
        chosen_agents = {a: suite.agents.get(a, {}) for a in agents}
    for name in chosen_agents:
        algos.resolve(name)
    return chosen_domains, chosen_agents


def _check_job_ids(jobs: list[Job]) -> None:
    """No two agents whose names differ only in punctuation, which would share job ids."""
    owners: dict[str, str] = {}
    for job in jobs:
        other = owners.setdefault(job.job_id, job.agent)
        if other != job.agent:
            raise ValueError(
                f"agents {other!r} and {job.agent!r} would share the job id {job.job_id!r} (their names differ only "
                "in punctuation); give one of them another name (e.g. another module alias)"
            )


def _training(
    agents: list[str], trainer: str | None, precision: str, device: str, members_per_job: int | None
) -> dict[str, Any] | None:
    """The resolved training settings, or ``None`` when every agent takes the per-job SB3 path."""
    from algos.population import PRECISIONS
    from algos.registry import trains_as_population

    if trainer is not None and trainer not in TRAINERS:
        raise ValueError(f"unknown --trainer {trainer!r}; known: {', '.join(TRAINERS)}")
    if precision not in PRECISIONS:
        raise ValueError(f"unknown --precision {precision!r}; known: {', '.join(PRECISIONS)}")
    if members_per_job is not None and members_per_job < 1:
        raise ValueError(f"--members-per-job must be at least 1; got {members_per_job}")
    capable = {a: trains_as_population(a) for a in agents}  # by what each builds, not by its name
    others = [a for a in agents if not capable[a]]
    if trainer == "population" and others:
        raise ValueError(
            f"--trainer population trains RegularisedSAC agents (the built-ins, or a plug-in subclass); "
            f"{', '.join(map(repr, others))} builds another kind of agent: leave --trainer out (such agents then "
            "take the per-job path) or pass --trainer sb3"
        )
    chosen = {a: ("population" if capable[a] and trainer != "sb3" else "sb3") for a in agents}
    device_type = _device_type(device)
    if "population" not in chosen.values():
        if precision != DEFAULT_PRECISION or device_type != "cpu" or members_per_job is not None:
            raise ValueError(
                "--precision, --device and --members-per-job apply to the population trainer; "
                "this run trains every agent per job with SB3 (--trainer sb3 or plug-in agents only)"
            )
        return None
    return {"trainer": chosen, "precision": precision, "device": device_type, "members_per_job": members_per_job}


def _device_type(device: str) -> str:
    import torch as th

    try:
        parsed = th.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"unknown --device {device!r}; use cpu, cuda or cuda:N") from None
    if parsed.type not in ("cpu", "cuda"):
        raise ValueError(f"--device {device!r}: capbench trains on cpu or cuda; use cpu, cuda or cuda:N")
    if parsed.type == "cpu" and parsed.index not in (None, 0):  # torch takes cpu:7 and runs on the one CPU device
        raise ValueError(f"--device {device!r}: torch has one CPU device; use --device cpu")
    if parsed.type == "cuda":
        if not th.cuda.is_available():
            raise ValueError(
                f"--device {device!r}: CUDA is not available on this machine (torch.cuda.is_available() is False; "
                f"torch {th.__version__}); use --device cpu, or a machine with a GPU and a CUDA build of torch"
            )
        if parsed.index is not None and parsed.index >= th.cuda.device_count():
            raise ValueError(f"--device {device!r}: this machine has {th.cuda.device_count()} CUDA device(s)")
    return parsed.type


def _non_finite(value: Any, where: str) -> str | None:
    """The first non-finite number inside ``value`` (a constructor override), as ``where``."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where} = {value}"
    if isinstance(value, dict):
        return next((f for k, v in value.items() if (f := _non_finite(v, f"{where}.{k}"))), None)
    if isinstance(value, list | tuple):
        return next((f for i, v in enumerate(value) if (f := _non_finite(v, f"{where}[{i}]"))), None)
    return None


def check_plan(plan: Plan) -> None:
    """Everything that would make a job fail for its configuration alone, before the first job starts.

    Every agent's overrides are checked against its constructor's keywords and for non-finite
    numbers; each built-in agent is then built once on each of its domains (a plug-in's
    factory is user code and runs in the workers only). ``ValueError`` names the agent, the
    domain and the key.
    """
    import algos

    for domain_id in dict.fromkeys(job.domain for job in plan.jobs):
        if (why := domains_layer.unavailable(domain_id)) is not None:
            raise ValueError(f"{why}; leave it out with --domains (the suite's other domains run as usual)")
    checked: set[tuple[str, str]] = set()
    for job in plan.jobs:
        if (job.domain, job.agent) in checked:
            continue
        checked.add((job.domain, job.agent))
        accepted = algos.parameters(job.agent)
        unknown = sorted(set(job.agent_kwargs) - accepted) if accepted is not None else []
        if unknown:
            close = {k: difflib.get_close_matches(k, sorted(accepted), n=1) for k in unknown}
            hints = [f"{k!r}" + (f" (did you mean {c[0]!r}?)" if c else "") for k, c in close.items()]
            raise ValueError(
                f"agent {job.agent!r} does not take {', '.join(hints)}; fix the suite's [agents] or "
                "[agent_defaults] table (`python -c 'import algos; print(sorted(algos.parameters(NAME)))'` lists them)"
            )
        for key, value in job.agent_kwargs.items():
            if found := _non_finite(value, key):
                raise ValueError(f"agent {job.agent!r} on {job.domain}: {found} is not a finite number")
        if job.agent in algos.registry.BUILTIN or plan.trainer(job.agent) == "population":
            env = domains_layer.make(job.domain, split="train", seed=0)
            try:
                model = algos.make(job.agent, env, seed=0, **copy.deepcopy(job.agent_kwargs))  # SB3 edits policy_kwargs
            except Exception as err:  # any constructor error here is the suite's configuration
                raise ValueError(
                    f"agent {job.agent!r} cannot be built for {job.domain} with the suite's settings "
                    f"{job.agent_kwargs}: {err}"
                ) from None
            finally:
                env.close()
            from algos.bridge import out_of_range

            if bad := out_of_range(model):
                raise ValueError(f"agent {job.agent!r} on {job.domain}: {'; '.join(bad)}; fix the suite's agent table")
            if plan.trainer(job.agent) == "population":  # once every job failed in the workers, "rerun to retry"
                from algos.population import UnsupportedModel, check_supported

                try:
                    check_supported(model)
                except UnsupportedModel as err:
                    raise ValueError(f"agent {job.agent!r} on {job.domain}: {err}") from None


def agent_kwargs(suite: SuiteModel, agent: str, table: dict[str, Any], coef: float | None) -> dict[str, Any]:
    """An agent's constructor overrides: the suite's defaults (built-ins), its own table, the domain's coef."""
    from algos.registry import COEF_PARAM

    if agent not in COEF_PARAM:  # an outside agent gets exactly its own table
        kwargs = {k: v for k, v in table.items() if k != "coef_param"}
        param = table.get("coef_param")
    else:
        kwargs = {**suite.agent_defaults, "value_network": suite.value_network, **table}
        param = COEF_PARAM[agent]
    if coef is not None and param is not None and param not in table:
        kwargs[param] = coef
    return kwargs
