"""Trained policies as files, and re-running an entry's evaluation episodes from them.

Every job writes its final actor to ``policies/<job_id>.npz`` in the run directory before it is
evaluated, and is evaluated *from that file's contents* (:class:`algos.policy.PolicyStack`), on
either trainer. So the returns a run stores are, by construction, the returns of the policies it
keeps, and ``bench submit`` can put those policies into a leaderboard entry (one archive per
entry, ``<name>.policies.npz`` beside ``<name>.json``), where ``bench leaderboard verify`` re-runs
a sample of the episodes (:func:`reevaluate`) and compares.

An agent whose actor is not one capbench can export as data (:func:`algos.policy.export`: the
SAC and TD3 families with dense networks) is evaluated through its own ``predict`` as before; its
run keeps no policies, and its entries are shown as unverified.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import domains
from algos.policy import Policy, PolicyError, PolicyStack, from_bytes, to_bytes
from bench import safefs
from bench.plan.job import Job
from bench.plan.protocol import Protocol
from bench.worker import traces
from bench.worker.evaluation import (
    TraceHooks,
    draw_seeds,
    eval_envs,
    evaluate_batched,
    evaluate_stack,
    lockstep,
    stack_actor,
    worker_torch,
)
from bench.worker.trainers import set_block

FOLDER = "policies"
MAX_ARCHIVE_BYTES = 256 * 1024 * 1024  # an entry's archive: 20 seeds of the paper's 256x256 actor are ~5.5 MB


def path_of(run_dir: Path, job_id: str) -> Path:
    return Path(run_dir) / FOLDER / f"{job_id}.npz"


def cpu_kind(cpuinfo: str = "/proc/cpuinfo") -> str:
    """This machine's CPU kind: the level torch dispatches its kernels by (``AVX512``, ``AVX2``, ``DEFAULT``...)
    and the CPU's vendor (``AVX512/AuthenticAMD``; the level alone where the vendor is unknown). With the
    versions, what decides how the evaluation's fp32 arithmetic rounds: the level alone does not, since the
    matrix libraries pick other kernels on other vendors (an entry made on an AVX512 Xeon re-ran one pendulum
    episode 1.4e-4 off on an AVX512 EPYC)."""
    import torch

    level = str(torch.backends.cpu.get_cpu_capability())
    vendor = cpuinfo_field("vendor_id", cpuinfo)  # GenuineIntel, AuthenticAMD
    return f"{level}/{vendor}" if re.fullmatch(r"[A-Za-z0-9_]{1,32}", vendor) else level


def cpuinfo_field(name: str, cpuinfo: str = "/proc/cpuinfo") -> str:
    """The first CPU's ``name`` field as Linux reports it (``vendor_id``: ``AuthenticAMD``; ``model name``:
    ``AMD EPYC``); ``""`` where unknown."""
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return ""
    return next((line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith(name)), "")


def write(run_dir: Path, job_id: str, policy: Policy, cpu: str | None = None) -> None:
    """``policies/<job_id>.npz``, written atomically and without following links, by the process that then
    evaluates it: its meta records that machine's :func:`cpu_kind` (``cpu``: the kind that evaluated it
    elsewhere, for a run made from a leaderboard entry; :func:`evaluated_on`)."""
    target = path_of(run_dir, job_id)
    target.parent.mkdir(parents=True, exist_ok=True)
    meta = {"activation": policy.activation, "head": policy.head, "cpu": cpu_kind() if cpu is None else cpu}
    safefs.write_bytes(target, to_bytes(policy.to_arrays(), meta))


def evaluated_on(run_dir: Path, job_id: str) -> str | None:
    """The CPU kind that evaluated the job's policy, as its file records it (``""``: not known); ``None`` for
    a file that does not say (a run before 2026-12-18) or no file."""
    found = read_with_kind(run_dir, job_id)
    return None if found is None else found[1]


def read(run_dir: Path, job_id: str) -> Policy | None:
    """The job's policy, or ``None`` if the run has none for it (an older run, or an agent capbench cannot
    export); :class:`algos.policy.PolicyError` if the file is there but is not a policy."""
    found = read_with_kind(run_dir, job_id)
    return None if found is None else found[0]


def read_with_kind(run_dir: Path, job_id: str) -> tuple[Policy, str | None] | None:
    """:func:`read` and :func:`evaluated_on` from one read of the file."""
    path = path_of(run_dir, job_id)
    if not path.exists() and not path.is_symlink():
        return None
    if path.is_symlink() or not path.is_file():
        raise PolicyError(f"{path} is not a regular file")
    with safefs.open_no_follow(path, flags=0, mode="rb") as f:  # type: ignore[call-overload]
        arrays, meta = from_bytes(f.read())
    kind = str(meta["cpu"]) if "cpu" in meta else None
    return Policy.from_arrays(arrays, str(meta.get("activation")), str(meta.get("head"))), kind


# --- an entry's archive ----------------------------------------------------------------------------


def _prefix(domain_index: int, seed: int) -> str:
    return f"d{domain_index}.s{seed}."


def archive(by_domain: dict[str, dict[int, Policy]]) -> bytes:
    """One entry's policies ``{domain: {seed: policy}}`` as one ``.npz``."""
    order = sorted(by_domain)
    arrays: dict[str, np.ndarray] = {}
    forms = {}
    for i, domain in enumerate(order):
        seeds = by_domain[domain]
        first = next(iter(seeds.values()))
        forms[domain] = {"activation": first.activation, "head": first.head, "seeds": sorted(seeds)}
        for seed, policy in seeds.items():
            arrays |= policy.to_arrays(_prefix(i, seed))
    return to_bytes(arrays, {"domains": order, "forms": forms})


def unarchive(data: bytes) -> dict[str, dict[int, Policy]]:
    """:func:`archive`'s input back; :class:`PolicyError` naming what does not fit."""
    arrays, meta = from_bytes(data)
    order, forms = meta.get("domains"), meta.get("forms")
    if not isinstance(order, list) or not isinstance(forms, dict) or set(order) != set(forms):
        raise PolicyError("the archive's index (domains and forms) is malformed")
    out: dict[str, dict[int, Policy]] = {}
    used: set[str] = set()
    for i, domain in enumerate(order):
        form = forms[domain]
        if not isinstance(form, dict) or not isinstance(form.get("seeds"), list):
            raise PolicyError(f"{domain}: the archive's form is malformed")
        out[domain] = {}
        for seed in form["seeds"]:
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                raise PolicyError(f"{domain}: seed {seed!r} is not a non-negative integer")
            prefix = _prefix(i, seed)
            mine = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
            used |= {prefix + k for k in mine}
            try:
                out[domain][seed] = Policy.from_arrays(mine, str(form.get("activation")), str(form.get("head")))
            except PolicyError as err:
                raise PolicyError(f"{domain} / seed {seed}: {err}") from None
    if extra := sorted(set(arrays) - used):
        raise PolicyError(f"the archive holds arrays no policy uses ({', '.join(extra[:3])})")
    return out


# --- re-running evaluation episodes ---------------------------------------------------------------


def eval_jobs(protocol: dict[str, Any], domain: str, seeds: Sequence[int]) -> tuple[Job, ...]:
    """The evaluation side of the jobs of ``seeds`` on ``domain`` under a resolved suite's protocol
    (no agent: only what decides the episodes: draws, episode seeds, modes, and the N-chain's final block)."""
    typed = Protocol(protocol)
    return tuple(typed.job(domain, seed, job_id=f"verify-s{seed}") for seed in seeds)


def reevaluate(
    protocol: dict[str, Any],
    domain: str,
    group: dict[int, Policy],
    chosen: set[tuple[str, str, int]] | None = None,
) -> dict[str, dict[str, dict[int, dict[int, float | None]]]]:
    """Re-run episodes of ``group`` (``{seed: policy}``, evaluated together as the run evaluated them) on
    ``domain``: ``{mode: {split: {seed: {draw: return or None if it failed}}}}``. ``chosen`` limits it to
    those ``(mode, split, draw)``; ``None`` re-runs every one."""
    return _by_mode(sorted(group), group_episodes(protocol, domain, group, chosen))


def group_episodes(
    protocol: dict[str, Any],
    domain: str,
    group: dict[int, Policy],
    chosen: set[tuple[str, str, int]] | None = None,
) -> list[list[dict[str, Any]]]:
    """The episodes (``[member][episode]``, members in seed order) of ``group`` evaluated together on ``domain``
    under ``protocol``, as a run evaluates them (:func:`bench.worker.evaluation.evaluate_stack`); ``chosen`` as in
    :func:`reevaluate`."""
    worker_torch()
    seeds = sorted(group)
    jobs = eval_jobs(protocol, domain, seeds)
    train_envs = []
    try:
        for job in jobs:  # the N-chain is evaluated on the chain of the job's final block
            env = job.make_env("train")
            train_envs.append(env)
            if job.blocks > 1:
                set_block(env, job, job.chunks - 1)
        _check_spaces(domain, train_envs, group[seeds[0]])
        stack = PolicyStack([group[s] for s in seeds])
        return evaluate_stack(jobs, train_envs, stack, [None] * len(jobs), None, chosen)
    finally:
        for env in train_envs:
            env.close()


def _check_spaces(domain: str, envs: list, policy: Policy) -> None:
    for env in envs:
        space = env.observation_space.shape, env.action_space.shape
        if space != ((policy.obs_dim,), (policy.action_dim,)):
            raise PolicyError(
                f"{domain}: the policies take {policy.obs_dim} observations and give "
                f"{policy.action_dim} actions; the domain's spaces are {space[0]} and {space[1]}"
            )


def _by_mode(seeds: list[int], episodes: list[list[dict[str, Any]]]) -> dict[str, dict[str, dict[int, dict]]]:
    """``{mode: {split: {seed: {draw: return or None}}}}`` of the members' episodes."""
    out: dict[str, dict[str, dict[int, dict[int, float | None]]]] = {}
    for seed, rows in zip(seeds, episodes, strict=True):
        for e in rows:
            out.setdefault(e["mode"], {}).setdefault(e["split"], {}).setdefault(seed, {})[e["idx"]] = e["return"]
    return out


def trace_one(
    run_dir: Path,
    protocol: dict[str, Any],
    job_id: str,
    seed: int,
    domain: str,
    episode: dict[str, Any],
    into: tuple[Any, int] | None = None,
) -> Any:
    """Re-run one stored evaluation episode (``{"mode", "split", "idx"}``) of a job from its kept policy and its
    draw, traced to ``traces/<job>-<split>-<mode>-<idx>.rrd``, or with ``into = (tracer, k)`` as episode ``k``
    of that open recording (a comparison's; the caller closes it); returns ``(path, return or None, length)``."""
    worker_torch()
    policy = read(run_dir, job_id)
    if policy is None:
        raise ValueError(f"{job_id} keeps no policy (policies/{job_id}.npz), so its episodes cannot be traced again")
    (job,) = eval_jobs(protocol, domain, [seed])
    mode, split, idx = episode["mode"], episode["split"], int(episode["idx"])
    train_env = job.make_env(job.train, seed=seed)
    if job.blocks > 1:
        set_block(train_env, job, job.chunks - 1)
    own = into is None  # a recording of this episode alone, or a place in the caller's
    path = Path(run_dir) / "traces" / f"{job_id}-{split}-{mode}-{idx}.rrd" if own else into[0].path
    tracer, k = (traces.EpisodeTrace(path, job_id, f"{split}-{mode}-{idx}"), 0) if into is None else into
    if job.eval_batch > 1:  # protocol 2: the episode's chunk again, the recording on it alone (the stored episode)
        try:
            (rows,) = evaluate_batched(
                (job,),
                [train_env],
                PolicyStack([policy]),
                [None],
                None,
                tracers_at={(mode, split, idx): [_As(tracer, k)]},
            )
        finally:
            if own:
                tracer.close()
            train_env.close()
        (found,) = rows
        return path, found["return"], found["length"]
    (env,) = eval_envs((job,), [train_env])
    train_env.close()
    try:
        draw = domains.eval_manifest(domain, job.split_of(split), job.eval_episodes, seed=job.eval_seed)[idx]
        reset_seed, noise = draw_seeds(job, split, idx)
        obs, info = env.reset(seed=reset_seed, options={"params": draw})
        stack = PolicyStack([policy])
        deterministic = mode == "deterministic"
        if not deterministic:
            stack.seed_noise_all(noise)
        tracer.start(k, env, info)  # alone: episode 0, the one the default layout shows
        hooks = TraceHooks([tracer], [True], [None], [env])
        totals, lengths, errors = lockstep([env], [obs], stack_actor(stack, [env]), deterministic, hooks)
        tracer.end()
    finally:
        if own:
            tracer.close()
        env.close()
    return path, (None if errors[0] else totals[0]), lengths[0]


class _As:
    """A recording's episode ``k`` whatever draw it is (alone: 0, the one the viewer's layout shows)."""

    def __init__(self, tracer: Any, k: int) -> None:
        self.tracer, self.k = tracer, k

    def start(self, _k: int, env: Any, info: dict[str, Any]) -> None:
        self.tracer.start(self.k, env, info)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.tracer, name)
