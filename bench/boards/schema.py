"""Leaderboards: validated entries per suite, ranked, rendered, and checked against their own policies.

An entry (``leaderboards/<suite>/<name>.json``) is data only: JSON checked against
:class:`Entry`; reading one never imports or runs anything. It holds the agent and its
configuration, the suite's identity and protocol, versions, every evaluation episode's return,
every seed's per-split mean return and the harness's summary scores; beside it,
``<name>.policies.npz`` holds each seed's final actor as data (:mod:`bench.worker.policies`).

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
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from bench import safefs
from bench.plan.job import DEFAULT_PRECISION, MODES, Precision
from bench.plan.protocol import Protocol
from bench.plan.suite import list_suites, load_suite, resolve
from bench.results import scoring
from bench.worker import policies

#: 3: the evaluation mode a key level of ``per_seed`` and ``scores``; 2: episodes, protocol and policies;
#: 1: per-seed means only (shown as unverified). Entries of 1 and 2 are read (and verified) as ever.
SCHEMA_VERSION = 3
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
#: torch's dispatch level (DEFAULT, AVX2, AVX512, ZVECTOR, ...) and, since 2026-12-24, the CPU's vendor after a slash
#: (``AVX512/AuthenticAMD``): :func:`bench.worker.policies.cpu_kind`
CPU_KIND = re.compile(r"^[A-Za-z0-9_]{0,32}(/[A-Za-z0-9_]{1,32})?$")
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
    precision: Precision = DEFAULT_PRECISION
    budget: dict[str, int]
    submitted: str
    # {mode: {domain: {split: {seed: mean return}}}} and {mode: {domain: {split: summary}}}, one mode per
    # evaluation mode of the run ("deterministic": the mean action; "stochastic": a sample from the policy)
    per_seed: dict[str, dict[str, dict[str, dict[str, float]]]]
    scores: dict[str, dict[str, dict[str, Cell]]]
    traces: dict[str, list[str]] = Field(default_factory=dict)  # {domain: [recordings, relative to the run directory]}
    # {domain: {quantity: {seed: value}}}: what the paper's claims need of the training curves (bench.results.claims)
    training: dict[str, dict[str, dict[str, float]]] = Field(default_factory=dict)
    # schema 2: the resolved protocol (what suite_hash hashes), every episode's return
    # {mode: {domain: {split: {seed: [return of draw 0, 1, ...]}}}}, and the policies' archive
    protocol: dict[str, Any] = Field(default_factory=dict)
    episodes: dict[str, dict[str, dict[str, dict[str, list[float]]]]] = Field(default_factory=dict)
    policies: PolicyArchive | None = None
    unverified_reason: str = ""  # schema 2 without policies: why the run kept none
    # bench sweep's episodes of the run, when it had any: {mode: {domain: {point: {seed: [return by episode, or
    # None for a failed one]}}}}, a point named by its factors' JSON ({"gravity":0.5}); curves and breaking
    # points are computed from them (bench.results.breaking.curves), a curve's nominal its own 1.0 point where it has
    # one and the entry's train-split episodes otherwise
    sweeps: dict[str, dict[str, dict[str, dict[str, list[float | None]]]]] = Field(default_factory=dict)
    # the CPU kind that evaluated the run (torch's dispatch level: AVX512, AVX2, ...; its policy files record it,
    # and for a run before they did, the submitting machine's): re-runs on that kind must give its returns to
    # the bit ("": not recorded, or several kinds)
    cpu: str = Field(default="", pattern=CPU_KIND.pattern)
    # the run that trained the policies, where it is not ``run_hash`` (a re-evaluation, bench.boards.reevaluate): the
    # claims pair seed k across agents only within one training run (:attr:`trained_in`)
    training_run: str = Field(default="", pattern=r"^[0-9a-f]{0,40}$")
    # the entry of the same board this one adds seeds to (``bench submit --extends``): the same agent, trainer,
    # precision and protocol, at seeds numbered past the suite's (``bench run --first-seed``); a board ranks and
    # judges the two as one (bench.boards.extensions)
    extends: str = Field(default="", pattern=r"^([a-z0-9][a-z0-9._-]{0,63})?$")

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
    return copy.deepcopy(_resolved_shipped(suite, version))  # the caller's to change


@functools.cache
def _resolved_shipped(suite: str, version: int | None) -> dict[str, Any]:
    """A shipped suite resolved, once per process: a board's page asks for it about a hundred times, and each
    resolve builds every job of the suite."""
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


def version_of(
    suite_hash_: str, domains: Sequence[str], suite: str, protocol: dict[str, Any] | None = None
) -> int | None:
    """Which of ``suite``'s protocol versions a run or entry of ``domains`` whose suite hash is ``suite_hash_`` ran:
    the one whose official protocol, as a run of ``protocol`` must match it (:func:`as_run_of`), hashes the same."""
    for version in protocol_versions(suite):
        official = official_resolved(suite, version)
        if (
            official is not None
            and all(d in official["domains"] for d in domains)
            and suite_hash(as_run_of(official, protocol, domains)) == suite_hash_
        ):
            return version
    return None


def as_run_of(official: dict[str, Any], protocol: dict[str, Any] | None, domains: Any) -> dict[str, Any]:
    """The official suite as a run of ``protocol`` (a resolved suite: a run's, or an entry's) must match it on
    ``domains``: cut to them, with the context visible where the run's agents observed the factors
    (:func:`with_context`) and the run's own seeds (:func:`with_seeds`); whether those are enough seeds is
    :func:`seed_problem`'s to say."""
    return restricted(with_seeds(with_context(official, context_visible(protocol)), seeds_of(protocol)), domains)


def seeds_of(protocol: dict[str, Any] | None) -> dict[str, tuple[int, int]]:
    """``{domain: (seeds, first seed)}`` of a resolved suite (``{}`` for an entry without a protocol)."""
    return {
        d: (int(p["seeds"]), int(p.get("first_seed", 0)))
        for d, p in (protocol or {}).get("domains", {}).items()
        if "seeds" in p
    }


#: the domain keys that two runs of more seeds of one protocol differ in
SEED_KEYS = ("seeds", "first_seed")


def with_seeds(official: dict[str, Any], seeds: dict[str, tuple[int, int]]) -> dict[str, Any]:
    """``official`` with the domains of ``seeds`` (:func:`seeds_of`) trained at those seeds: the protocol a run of
    other seeds of the suite matches (more seeds from 0, or ``--first-seed``: more seeds of an entry)."""
    if not seeds:
        return official
    plans = {}
    for d, p in official["domains"].items():
        if d in seeds:
            n, first = seeds[d]
            p = {k: v for k, v in p.items() if k not in SEED_KEYS} | {"seeds": n}
            p |= {"first_seed": first} if first else {}
        plans[d] = p
    return {**official, "domains": plans}


def seed_problem(seeds: dict[str, tuple[int, int]], official: dict[str, Any], extends: str) -> str:
    """Why a run or entry with ``seeds`` (:func:`seeds_of`) is not enough seeds of ``official`` (``""``: it is):
    at least the suite's seeds from 0, or, for an entry that ``extends`` another (more seeds of it), seeds
    numbered from past the suite's (docs/submitting.md, "More seeds of an entry")."""
    for domain, (n, first) in sorted(seeds.items()):
        need = official["domains"].get(domain, {}).get("seeds")
        if need is None:
            continue
        if first == 0 and extends:
            return f"{domain}: an entry that extends another adds seeds past the suite's {need} (--first-seed)"
        if first == 0 and n < need:
            return f"{domain}: the run has {n} seeds; the {official.get('suite', 'official')!r} suite requires {need}"
        if 0 < first < need:
            return f"{domain}: its seeds start at {first}, inside the suite's 0-{need - 1} (--first-seed {need} or up)"
        if first and not extends:
            return (
                f"{domain}: seeds {first}-{first + n - 1} are more seeds of an entry of seeds 0-{need - 1}: "
                "submit them with --extends naming it"
            )
    return ""


def context_visible(protocol: dict[str, Any] | None) -> list[str]:
    """The domains a resolved suite (an entry's ``protocol``) trains and evaluates with the context visible: the
    agents observe the factors in force (``observe_params``, docs/domains.md)."""
    return Protocol(protocol or {}).context_visible


def with_context(official: dict[str, Any], visible: Sequence[str]) -> dict[str, Any]:
    """``official`` with the context visible on the ``visible`` domains: the protocol a context-visible run of a
    shipped suite matches. A board takes such entries beside the hidden-context ones, marked, and judges the
    paper's claims of each kind apart (docs/submitting.md)."""
    if not visible:
        return official
    plans = {d: {**p, "observe_params": True} if d in visible else p for d, p in official["domains"].items()}
    return {**official, "domains": plans}


def entry_version(entry: Entry) -> int | None:
    """The protocol version of its suite that ``entry`` ran (None: not a shipped suite's, or none of its versions)."""
    if entry.suite not in list_suites():
        return None
    domains = list(entry.protocol.get("domains", {})) or list(ranked(entry)[0])
    return version_of(entry.suite_hash, domains, entry.suite, entry.protocol)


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
    protocol = Protocol(resolved)
    plan = resolved["domains"][domain]
    return {
        "plan": plan,
        **{k: resolved.get(k) for k in EVALUATION_KEYS},  # as written: two protocols compare as their JSON does
        "split_ranges": protocol.ranges_for(domain),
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


def summary_cells(
    per_seed: dict[str, dict[str, float]], returns: dict[str, dict[str, list[float]]] | None = None
) -> dict[str, Cell]:
    """:func:`summarise` as an entry's ``scores`` keep it: one :class:`Cell` per split."""
    return {split: Cell(**cell) for split, cell in summarise(per_seed, returns).items()}


def source_of(agent: str) -> str:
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
    package = Path(__file__).resolve().parents[1]  # the bench package (this module is bench/boards/schema.py)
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


def board_roots() -> list[Path]:
    """Where a board named by its name is looked for: ``./leaderboards`` (a checkout, or your own), then the
    boards capbench ships."""
    return [p for p in (Path("leaderboards"), shipped_boards()) if p is not None and p.is_dir()]


def find_board(name: str) -> Path | None:
    """The folder of the board ``name`` (``paper``) in :func:`board_roots`' order, or ``None``."""
    if not safefs.PLAIN.match(name) or set(name) == {"."}:
        return None
    return next((root / name for root in board_roots() if (root / name).is_dir()), None)


def find_entry(spec: str | Path) -> Path:
    """An entry file, from its path or from ``BOARD/NAME`` (``quick/sac``: ``./leaderboards/quick/sac.json`` if
    there, else the board capbench ships). ``ValueError`` saying what is missing otherwise."""
    path = Path(spec)
    if path.is_file() and not path.is_symlink():
        return path
    if path.suffix == ".json" or path.exists():
        kind = "is not a file" if path.exists() else "does not exist"
        raise ValueError(f"{str(path)!r} {kind}: name a leaderboard entry by its path or as BOARD/NAME (quick/sac)")
    board, _, name = str(spec).partition("/")
    if not all(safefs.PLAIN.match(x) and set(x) != {"."} for x in (board, name)):
        raise ValueError(f"{str(spec)!r} is neither an entry file (.json) nor an entry named as BOARD/NAME (quick/sac)")
    folder = find_board(board)
    if folder is not None and (folder / f"{name}.json").is_file():
        return folder / f"{name}.json"
    looked = ", ".join(str(r) for r in board_roots()) or "nowhere: no ./leaderboards here and none shipped"
    if folder is None:
        known = sorted({b.name for r in board_roots() for b in r.iterdir() if b.is_dir()})
        raise ValueError(
            f"{str(spec)!r}: there is no run directory or file by that path, and no board {board!r} "
            f"(looked in {looked}; boards: {', '.join(known) or 'none'})"
        )
    names = sorted(p.stem for p in folder.glob("*.json"))
    raise ValueError(
        f"{str(spec)!r}: board {board!r} ({folder}) has no entry {name!r}; its entries: {', '.join(names)}"
    )


#: in a run directory made by ``bench reevaluate``: the entry whose policies it evaluated (its training summary)
SOURCE_ENTRY = "source-entry.json"
