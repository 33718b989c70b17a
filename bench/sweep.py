"""``bench sweep``: a finished run's final policies over a grid of factors, with no training.

A sweep moves one parameter (1-D: the others at nominal) or two (a 2-D grid) over given factors and
evaluates every agent's and seed's final policy (``policies/<job>.npz``, what the run evaluated) at
each point, in each of the run's evaluation modes. Episode ``i`` of every point, agent and seed starts
from the same reset seed, and in the stochastic mode the same noise stream (common random numbers):
comparisons across agents, seeds and factors are paired. A point is named by its factors alone
(``{"force": 0.5}``), so a point two sweeps share is one set of episodes, and a second sweep over other
values adds to the first.

Results go into the run's store (``sweep_episodes``, keyed by job, mode, point and episode; a table of
their own, never mixed with the protocol's episodes), written as each batch finishes: a sweep killed
and rerun skips what is stored. Members and grid points are stepped together, one batched float32
forward per step for a batch of (seed, point) pairs (:class:`algos.policy.PolicyStack`), batches run
on worker processes.

Scores (:func:`curves`): at each point a seed's score is its mean return there; across seeds the mean
with a 95% percentile bootstrap interval over seeds and the episodes' starts together (every seed and
point shares them, so an interval over seeds alone would hold those few starts fixed). The **breaking
point** on each side of nominal is the factor at which the mean curve first falls below a fraction
(default 0.5) of the agent's nominal return (for a negative nominal, ``nominal - (1 - fraction)
|nominal|``), found by linear interpolation between grid points going outward from 1.0. The nominal is
the curve's own point at 1.0 where the sweep has one (the same seeds and starts as every other point,
so the start states' luck moves the line with the curve: paired), else the agent's train-split mean in
that mode. Its interval is the same search on bootstrap resamples of seeds and starts (and of the train
draws, where the nominal is the train split); a resample whose curve never falls below the line within
the grid counts as breaking beyond it, so an interval may be open: ``< 0.5`` or ``> 1.5``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench import safefs, scoring
from bench.reference import DRAWS, floor_level, floor_text
from domains.parameters import check_factor
from domains.splits import stream_seed

#: episodes per point and seed unless ``--episodes`` says otherwise (docs/harness.md, "Sweeps": with the
#: reset seeds shared across points and agents, 5 episodes give smooth curves at a fifth of the cost of 25)
EPISODES = 5
#: (seed, point) pairs stepped together in one process: one environment each (PyBullet: a physics client)
BATCH = 32  # benchmarks/sweep_speed.py: 16-32 pairs per batch step fastest (1.4-1.8x one at a time)
FRACTION = 0.5
MAX_POINTS = 401


@dataclass(frozen=True)
class Axis:
    """One swept parameter and its factors, in increasing order."""

    param: str
    factors: tuple[float, ...]


def parse_axis(text: str) -> Axis:
    """``param=lo:hi:n`` (``n`` evenly spaced factors from ``lo`` to ``hi``) or ``param=a,b,c``; ``ValueError``
    naming what is wrong (a factor of 0 or below, one outside what an engine takes, a malformed range)."""
    param, sep, spec = text.partition("=")
    param = param.strip()
    if not sep or not param or not spec.strip():
        raise ValueError(f"--param {text!r}: write PARAM=LO:HI:N (e.g. friction=0.5:1.5:11) or PARAM=A,B,C")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError("LO:HI:N has three parts")
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 2 or n > MAX_POINTS:
                raise ValueError(f"N must be between 2 and {MAX_POINTS}")
            if not lo < hi:
                raise ValueError(f"LO ({lo:g}) must be below HI ({hi:g})")
            values = [float(v) for v in np.linspace(lo, hi, n)]
        else:
            values = [float(v) for v in spec.split(",")]
    except ValueError as err:
        raise ValueError(f"--param {text!r}: {err}") from None
    factors = []
    for v in values:
        try:
            factors.append(round(check_factor(param, v), 12))  # 0.1 * 3 is 0.30000000000000004: name points cleanly
        except ValueError as err:
            raise ValueError(f"--param {text!r}: {err}") from None
    if len(set(factors)) != len(factors):
        raise ValueError(f"--param {text!r}: a factor is listed twice")
    return Axis(param, tuple(sorted(factors)))


def points(axes: Sequence[Axis], grid: bool) -> list[dict[str, float]]:
    """The points a sweep evaluates: each axis alone (the others nominal), or with ``grid`` the 2-D grid of two."""
    if grid:
        if len(axes) != 2:
            raise ValueError(f"--grid sweeps two parameters together; got {len(axes)} --param")
        a, b = axes
        return [{a.param: x, b.param: y} for x in a.factors for y in b.factors]
    return [{axis.param: x} for axis in axes for x in axis.factors]


def point_key(point: dict[str, float]) -> str:
    return json.dumps(dict(sorted(point.items())), separators=(",", ":"))


def episode_seed(eval_seed: int, idx: int) -> int:
    """Episode ``idx``'s reset seed at every point, for every agent and seed (common random numbers)."""
    return int(stream_seed(eval_seed, idx, "capbench/sweep").generate_state(1)[0])


def noise_seed(eval_seed: int, idx: int) -> int:
    return int(stream_seed(eval_seed, idx, "capbench/sweep-noise").generate_state(1)[0])


# --- planning and running --------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """One batch: (job, point) pairs of one domain and agent, evaluated together for episodes ``idxs``."""

    domain: str
    agent: str
    pairs: tuple[tuple[str, int, str], ...]  # (job_id, seed, point key)
    mode: str
    idxs: tuple[int, ...]
    #: (job_id, point key evaluated, point key stored with the same episodes): points whose physics are the same
    shared: tuple[tuple[str, str, str], ...] = ()


def applicable(domain: str, axes: Sequence[Axis]) -> tuple[list[Axis], str | None]:
    """The axes ``domain`` can take (the parameters it has), and a note naming those it cannot, or ``None``."""
    import domains

    factors = [p.name for p in domains.get(domain).parameters if p.kind == "factor"]
    missing = [a.param for a in axes if a.param not in factors]
    note = None
    if missing:
        note = f"{domain} has no {', '.join(missing)} (its parameters: {', '.join(factors)}): not swept over it"
    return [a for a in axes if a.param in factors], note


def check_engine(domain: str, axes: Sequence[Axis]) -> None:
    """Each axis's extreme factors are applied once on the domain's engine: one it cannot apply is an error now,
    not in a worker later."""
    import domains

    if domains.unavailable(domain) is not None:
        return
    env = domains.make(domain, seed=0)
    try:
        for axis in axes:
            for factor in (axis.factors[0], axis.factors[-1]):
                try:
                    env.reset(seed=0, options={"params": {axis.param: factor}})
                except (ValueError, RuntimeError) as err:
                    raise ValueError(f"{domain}: {axis.param} = {factor:g} cannot be applied: {err}") from None
    finally:
        env.close()


def physics_key(domain: str, point: dict[str, float]) -> str | None:
    """The key of the physics a point sets: points that differ only in which parameters they name at 1.0 (each
    1-D curve's own nominal point) set the same physics, and with the same episode seeds return the same
    episodes. ``None`` for a domain that redraws per point (the N-chain's values), whose points never share."""
    import domains

    if domains.get(domain).complete is not None:
        return None
    return point_key({param: factor for param, factor in point.items() if factor != 1.0})


def plan_tasks(
    jobs: list[dict[str, Any]],
    resolved: dict[str, Any],
    wanted: list[dict[str, float]],
    episodes: int,
    done: set[tuple[str, str, str, int]],
    batch: int = BATCH,
) -> list[Task]:
    """The batches still to run: every (job, point, mode, episode) not in ``done``, grouped by domain, agent,
    mode and episode set, at most ``batch`` (job, point) pairs each. Points of one job that set the same physics
    and still need the same episodes (:func:`physics_key`) are evaluated once and stored under each key."""
    modes = list(resolved.get("eval_modes", ["deterministic"]))
    tasks = []
    by_cell: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for job in jobs:
        by_cell[(job["domain"], job["agent"])].append(job)
    for (domain, agent), members in by_cell.items():
        physics = {point_key(p): physics_key(domain, p) for p in wanted}
        for mode in modes:
            todo: dict[tuple[int, ...], list[tuple[str, int, str]]] = defaultdict(list)
            shared: dict[tuple[str, str], list[str]] = defaultdict(list)  # (job_id, evaluated key): other keys
            for job in sorted(members, key=lambda j: j["seed"]):
                first: dict[tuple[str, tuple[int, ...]], str] = {}
                for point in wanted:
                    key = point_key(point)
                    idxs = tuple(i for i in range(episodes) if (job["job_id"], mode, key, i) not in done)
                    if not idxs:
                        continue
                    same = physics[key]
                    if same is not None and (same, idxs) in first:
                        shared[(job["job_id"], first[(same, idxs)])].append(key)
                        continue
                    if same is not None:
                        first[(same, idxs)] = key
                    todo[idxs].append((job["job_id"], int(job["seed"]), key))
            for idxs, pairs in todo.items():
                for i in range(0, len(pairs), batch):
                    chunk = tuple(pairs[i : i + batch])
                    also = tuple((j, key, other) for j, _, key in chunk for other in shared.get((j, key), ()))
                    tasks.append(Task(domain, agent, chunk, mode, idxs, also))
    return tasks


def run_task(
    task: dict[str, Any], run_dir: str | None, protocol: dict[str, Any], given: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """A worker's batch: one environment per (job, point), one stacked forward per step; plain data out. The
    policies are the run directory's (``policies/<job>.npz``), or ``given`` (``{job_id: Policy}``: an entry's)."""
    import domains
    from algos.policy import PolicyStack
    from bench import jobs as job_code
    from bench import policies

    job_code.worker_torch()
    pairs = [tuple(p) for p in task["pairs"]]
    domain, mode = task["domain"], task["mode"]
    deterministic = mode == "deterministic"
    members = dict(given or {})
    for job_id, _, _ in pairs:
        if job_id not in members:
            assert run_dir is not None, f"no policy given for {job_id}"
            found = policies.read(Path(run_dir), job_id)
            if found is None:
                raise ValueError(f"{job_id}: the run keeps no policy for it (policies/{job_id}.npz)")
            members[job_id] = found
    stack = PolicyStack([members[job_id] for job_id, _, _ in pairs])
    seeds = sorted({seed for _, seed, _ in pairs})
    eval_jobs = {j.seed: j for j in policies.eval_jobs(protocol, domain, seeds)}
    envs, chains = [], {}
    for _, seed, _ in pairs:
        env = domains.make(domain, seed=seed)
        if domain == "nchain":  # evaluated on the chain of the job's final block, as the run evaluated it
            if seed not in chains:
                job = eval_jobs[seed]
                trained = domains.make(domain, seed=seed)
                job_code.set_block(trained, job, job.chunks - 1)
                chains[seed] = trained.unwrapped.base_hidden_values.copy()
                trained.close()
            env.unwrapped.base_hidden_values = chains[seed].copy()
        envs.append(env)
    eval_seed = int(protocol["eval_seed"])
    act = job_code.stack_actor(stack, envs)
    out = []
    try:
        for idx in task["idxs"]:
            started = []
            for env, (_, _, key) in zip(envs, pairs, strict=True):
                rng = np.random.default_rng(stream_seed(eval_seed, idx, key, "capbench/sweep-draw"))
                draw = domains.get(domain).complete_draw(json.loads(key), rng)  # the N-chain redraws its values
                started.append(env.reset(seed=episode_seed(eval_seed, idx), options={"params": draw}))
            if not deterministic:
                stack.seed_noise_all(noise_seed(eval_seed, idx))
            totals, lengths, errors = job_code.lockstep(envs, [o for o, _ in started], act, deterministic)
            for (job_id, _, key), (_, info), total, length, error in zip(
                pairs, started, totals, lengths, errors, strict=True
            ):
                out.append(
                    {
                        "job_id": job_id,
                        "mode": mode,
                        "point": key,
                        "idx": idx,
                        "return": None if error else total,
                        "length": length,
                        "error": error,
                        "params": info["params"],
                        "physics": info["physics"],
                    }
                )
    finally:
        for env in envs:
            env.close()
    also: dict[tuple[str, str], list[str]] = defaultdict(list)
    for job_id, key, other in task.get("shared", ()):
        also[(job_id, key)].append(other)
    return out + [{**row, "point": other} for row in out for other in also.get((row["job_id"], row["point"]), ())]


def _task_data(task: Task) -> dict[str, Any]:
    return {
        "domain": task.domain,
        "agent": task.agent,
        "pairs": task.pairs,
        "mode": task.mode,
        "idxs": task.idxs,
        "shared": task.shared,
    }


@dataclass
class SweepSummary:
    episodes_run: int
    episodes_stored: int
    skipped: list[str]
    wall_s: float
    failed: int


def sweep(
    run_dir: Path,
    axes: Sequence[Axis],
    *,
    grid: bool = False,
    episodes: int = EPISODES,
    workers: int | None = None,
    batch: int = BATCH,
    log: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True),
) -> SweepSummary:
    """Run (or finish) a sweep of a run directory's final policies; ``ValueError`` for a bad request."""
    from bench.report import open_store

    if not axes:
        raise ValueError("give at least one --param PARAM=LO:HI:N")
    if len({a.param for a in axes}) != len(axes):
        raise ValueError("each --param names its parameter once")
    if not 1 <= episodes <= 1000:
        raise ValueError(f"--episodes must be between 1 and 1000; got {episodes}")
    if batch < 1:
        raise ValueError(f"--batch must be at least 1; got {batch}")
    if grid:
        points(axes, grid)  # two axes, or the error now
    from bench import carry

    safefs.check_tree(Path(run_dir), "run directory")  # a linked results.sqlite: a store outside the run
    carry.adopt(run_dir)  # a sweep adds to the store: a carried copy is checked first, then becomes a run directory
    store = open_store(run_dir)
    try:
        info = store.run_info()
        if info is None:
            raise ValueError(f"{str(run_dir)!r} has an empty store; run `bench run` first")
        resolved = info["resolved"]
        jobs = [j for j in store.jobs() if j["status"] == "done"]
        done = store.sweep_done()
    finally:
        store.close()
    if not jobs:
        raise ValueError(f"{str(run_dir)!r} has no finished job to sweep; finish the run with `bench run` first")
    skipped, chosen, wanted = [], [], {}
    for domain in resolved["domains"]:
        here, note = applicable(domain, axes)
        if note is not None:
            skipped.append(note)
        if not here or (grid and len(here) < 2):
            continue
        check_engine(domain, here)
        chosen += [j for j in jobs if j["domain"] == domain]
        wanted[domain] = points(here, grid)
    for note in skipped:
        log(f"note: {note}")
    if not chosen:
        raise ValueError(f"no domain of the run has {', '.join(a.param for a in axes)}: " + "; ".join(skipped))
    from bench import policies

    missing = [j["job_id"] for j in chosen if not policies.path_of(run_dir, j["job_id"]).is_file()]
    if missing:
        raise ValueError(
            f"{len(missing)} jobs keep no policy to sweep (e.g. policies/{missing[0]}.npz): a run from before "
            "policies were kept, or an agent capbench cannot export; rerun it in a new run directory"
        )
    tasks = [
        task
        for domain, here in wanted.items()
        for task in plan_tasks([j for j in chosen if j["domain"] == domain], resolved, here, episodes, done, batch)
    ]
    total = sum((len(t.pairs) + len(t.shared)) * len(t.idxs) for t in tasks)
    start = time.perf_counter()
    store = open_store(run_dir)
    store.add_sweep(axes, grid, episodes)
    ran = failed = 0
    try:
        if not tasks:
            log(f"sweep: every one of its episodes is already stored ({run_dir})")
        else:
            copies = sum(len(t.shared) * len(t.idxs) for t in tasks)
            also = f" ({copies} of them stored from the same physics at another curve's 1.0)" if copies else ""
            log(
                f"sweep: {total} episodes{also} in {len(tasks)} batches to run, "
                f"on {workers or os.cpu_count() or 1} workers"
            )
        for rows in _execute(tasks, str(run_dir), resolved, workers):
            store.record_sweep(rows)
            ran += len(rows)
            failed += sum(r["error"] is not None for r in rows)
            elapsed = time.perf_counter() - start
            rate = ran / elapsed if elapsed > 0 else float("nan")
            eta = (total - ran) / rate if rate > 0 else float("nan")
            log(f"sweep: {ran}/{total} episodes, {rate:.1f} episodes/s, about {_duration(eta)} left")
        stored = store.sweep_count()
    finally:
        store.close()
    return SweepSummary(ran, stored, skipped, time.perf_counter() - start, failed)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _execute(tasks: list[Task], run_dir: str, protocol: dict[str, Any], workers: int | None):
    """Each task's rows as it finishes: in this process with one worker, else on a spawned process pool."""
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks) or 1))
    if workers == 1:
        for task in tasks:
            yield run_task(_task_data(task), run_dir, protocol)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        pending = {pool.submit(run_task, _task_data(t), run_dir, protocol) for t in tasks[: 2 * workers]}
        queued = list(tasks[2 * workers :])
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                if queued:
                    pending.add(pool.submit(run_task, _task_data(queued.pop(0)), run_dir, protocol))


# --- scores -----------------------------------------------------------------------------------------


def threshold(nominal: float, fraction: float) -> float:
    """The return below which an agent counts as broken: ``fraction`` of its nominal return, measured down
    from it (so a negative nominal of -10 with fraction 0.5 gives -15)."""
    return nominal - (1.0 - fraction) * abs(nominal)


def crossing(factors: Sequence[float], means: Sequence[float], line: float, side: str) -> float:
    """Going outward from nominal on ``side`` (``"below"``: factors under 1, ``"above"``: over 1), the factor at
    which ``means`` first falls below ``line``, interpolated linearly between grid points; ``-inf``/``inf``
    when it never does within the grid. The walk starts at the grid point nearest 1.0 on that side, from
    the nominal return when that point is already below the line."""
    f = np.asarray(factors, float)
    m = np.asarray(means, float)
    order = np.argsort(f)
    f, m = f[order], m[order]
    if side == "below":
        keep = f <= 1.0
        f, m = f[keep][::-1], m[keep][::-1]
        beyond = -math.inf
    else:
        keep = f >= 1.0
        f, m = f[keep], m[keep]
        beyond = math.inf
    prev_f, prev_m = None, None
    for x, y in zip(f, m, strict=True):
        if y < line:
            if prev_f is None:
                return float(x)
            return float(prev_f + (prev_m - line) / (prev_m - y) * (x - prev_f))
        prev_f, prev_m = x, y
    return beyond


def under_floor(nominal: float, fraction: float, floor: dict[str, float] | None) -> bool:
    """Whether the breaking line (``fraction`` of ``nominal``, :func:`threshold`) lies at or under ``floor``, the
    better of the trivial policies' returns on the domain's train split (:func:`bench.claims.floors`). Such a
    curve can fall all the way to what doing nothing scores without crossing its line, so a breaking point
    beyond the range says the agent never fell to that fraction, not that it is robust."""
    level = floor_level(floor or {})
    return math.isfinite(level) and threshold(nominal, fraction) <= level


#: marks a breaking point whose line lies at or under the floor (:func:`under_floor`), in every table
UNDER_FLOOR_MARK = "‡"


def under_floor_note(floor: dict[str, float]) -> str:
    """The footnote under a table with :data:`UNDER_FLOOR_MARK`."""
    return (
        f"{UNDER_FLOOR_MARK} the line ({FRACTION:g} of the nominal return) is at or under the floor, the better of "
        f"{floor_text(floor)} on the train split's first {DRAWS} draws: the curve can sink to a trivial "
        "policy's return without crossing its line, so a breaking point there, beyond the range or not, does not "
        'show robustness (docs/fidelity.md, "Agents that did not learn")'
    )


def breaking_text(curve: dict[str, Any], side: str) -> str:
    """One side's breaking point and interval as a table shows it, marked where its line is under the floor."""
    lo, hi = curve["points"][0]["factor"], curve["points"][-1]["factor"]
    b = curve["breaking"][side]
    text = (
        f"{factor_text(b['factor'], lo, hi)} [{factor_text(b['ci_low'], lo, hi)}, {factor_text(b['ci_high'], lo, hi)}]"
    )
    return text + _mark(curve)


def _mark(curve: dict[str, Any]) -> str:
    """A table cell's :data:`UNDER_FLOOR_MARK` suffix for a curve whose line is under the floor, else nothing."""
    return f" {UNDER_FLOOR_MARK}" if "under_floor" in curve else ""


def floor_under(curves: Iterable[dict[str, Any]]) -> dict[str, float] | None:
    """The floor of the first of one domain's 1-D ``curves`` whose line lies under it (every curve of a domain
    shares its floor), or None where none does."""
    return next((c["under_floor"] for c in curves if "under_floor" in c), None)


def breaking_point(
    factors: Sequence[float],
    per_seed: np.ndarray,
    nominal: np.ndarray | None = None,
    fraction: float = FRACTION,
    nominal_point: int | None = None,
) -> dict[str, dict[str, float]]:
    """``{"below": {"factor", "ci_low", "ci_high"}, "above": ...}``: the crossing of the mean curve with the line,
    and its percentile bootstrap interval.

    ``per_seed`` is ``[seeds, points]`` (each seed's mean return at each point) and ``nominal`` ``[seeds]``
    (each seed's nominal return): the interval resamples seeds, curve and nominal together. Or
    ``per_seed`` is ``[seeds, points, episodes]`` (episode ``i`` from the same start at every point and
    seed) and ``nominal`` ``[seeds, draws]`` (the train split's draws, shared by every seed): the interval
    resamples the seeds, the episodes and the nominal draws (each resample the same for every seed and
    point), so it is not conditional on those few starts. The same seed resamples either way.

    ``nominal_point``: instead of ``nominal``, the index of the curve's own nominal point (factor 1.0): the
    line is then drawn from the same seeds and starts as the curve, resample for resample (paired: a start
    that is hard for the policy at every factor moves the line with the curve)."""
    per_seed = np.asarray(per_seed, float)
    two_way = per_seed.ndim == 3
    paired = nominal_point is not None
    if not paired:
        if nominal is None:
            raise ValueError("breaking_point needs the nominal returns or the curve's nominal point")
        nominal = np.asarray(nominal, float)
    n = per_seed.shape[0]
    reps = scoring.BOOTSTRAP_REPS if n > 1 or two_way else 1
    groups = ([per_seed.shape[2]] + ([] if paired else [nominal.shape[1]])) if two_way else []
    idx, shared = scoring.two_way_resamples(n, groups, reps)
    if two_way:
        curves = [per_seed[i][:, :, e].mean(axis=(0, 2)) for i, e in zip(idx, shared[0], strict=True)]
        center = per_seed.mean(axis=(0, 2))
        if not paired:
            bases = [float(nominal[i][:, d].mean()) for i, d in zip(idx, shared[1], strict=True)]
    else:
        curves = [per_seed[i].mean(axis=0) for i in idx]
        center = per_seed.mean(axis=0)
        if not paired:
            bases = [float(nominal[i].mean()) for i in idx]
    if paired:
        bases, base = [float(c[nominal_point]) for c in curves], float(center[nominal_point])
    else:
        base = float(nominal.mean())
    out = {}
    for side in ("below", "above"):
        point = crossing(factors, center, threshold(base, fraction), side)
        resampled = np.array(
            [crossing(factors, c, threshold(b, fraction), side) for c, b in zip(curves, bases, strict=True)]
        )
        alpha = (1.0 - scoring.CONFIDENCE) / 2.0
        # an order statistic, not an interpolation: a resample breaking beyond the grid stays -inf / inf
        low, high = (np.quantile(resampled, q, method="inverted_cdf") for q in (alpha, 1.0 - alpha))
        out[side] = {"factor": point, "ci_low": float(low), "ci_high": float(high)}
    return out


def two_way_mean_ci(returns: np.ndarray) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``returns`` ``[seeds, episodes]`` (episode ``i`` from
    the same start for every seed), resampling seeds and episodes together."""
    n, m = returns.shape
    seeds, (episodes,) = scoring.two_way_resamples(n, [m])
    low, high = scoring.percentile_interval(returns[seeds[:, :, None], episodes[:, None, :]].mean(axis=(1, 2)))
    return float(low), float(high)


def _rectangle(by_seed: Sequence[dict[int, dict[int, float]]], seeds: Sequence[int]) -> np.ndarray | None:
    """``[seeds, items, episodes]`` of each item's ``{seed: {episode: return}}`` on the episodes every seed of
    every item has; None when there are none."""
    if not seeds or not by_seed:
        return None
    shared = set.intersection(*(set(item[s]) for item in by_seed for s in seeds))
    if not shared:
        return None
    order = sorted(shared)
    return np.array([[[item[s][i] for i in order] for item in by_seed] for s in seeds], dtype=float)


#: where a 1-D curve's nominal return (the breaking points' reference) was measured
NOMINAL_FROM_SWEEP = "the sweep's 1.0 point"
NOMINAL_FROM_TRAIN = "the train split"


def _breaking(
    factors: list[float],
    found: list[tuple[dict[str, float], dict[int, dict[int, float]]]],
    common: list[int],
    train: dict[int, dict[int, float]],
    fraction: float,
) -> tuple[float, str, dict[str, dict[str, float]]] | None:
    """A 1-D curve's ``(nominal, where it came from, breaking points)``: against its own 1.0 point where it has
    one (the same seeds and starts as every other point: paired), else against the train split's draws of
    the seeds that have them; None where neither exists."""
    by_seed = [seeds for _, seeds in found]
    if 1.0 in factors:
        at = factors.index(1.0)
        curve = _rectangle(by_seed, common)
        if curve is not None:
            return (
                float(curve[:, at, :].mean()),
                NOMINAL_FROM_SWEEP,
                breaking_point(factors, curve, None, fraction, nominal_point=at),
            )
        means = np.array([[np.mean(list(seeds[s].values())) for seeds in by_seed] for s in common])
        return (
            float(means[:, at].mean()),
            NOMINAL_FROM_SWEEP,
            breaking_point(factors, means, None, fraction, nominal_point=at),
        )
    with_nominal = [s for s in common if train.get(s)]
    if not with_nominal:
        return None
    nominal_means = np.array([np.mean(list(train[s].values())) for s in with_nominal])
    curve, base = _rectangle(by_seed, with_nominal), _rectangle([train], with_nominal)
    if curve is not None and base is not None:
        found_points = breaking_point(factors, curve, base[:, 0, :], fraction)
    else:  # no episode every point and seed has: over seeds, from each seed's means
        means = np.array([[np.mean(list(seeds[s].values())) for seeds in by_seed] for s in with_nominal])
        found_points = breaking_point(factors, means, nominal_means, fraction)
    return float(nominal_means.mean()), NOMINAL_FROM_TRAIN, found_points


def _kept_of(means: np.ndarray, at: int) -> np.ndarray:
    """Each point's mean over the mean at point ``at`` (the nominal), along the last axis; NaN where the
    nominal mean is not positive (a ratio of returns then means nothing)."""
    nominal = means[..., at : at + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(nominal > 0, means / np.where(nominal > 0, nominal, 1.0), np.nan)


def kept(grids: Sequence[np.ndarray], at: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """For each ``[seeds, points, episodes]`` grid (the same seeds and starts in each: one per agent), each
    point's retention, the ratio of its mean return to the mean at point ``at`` (the 1.0 point), with its
    95% interval, as ``(kept, low, high)`` arrays over the points.

    The ratio is of means over seeds and starts (not a mean of per-seed ratios, which a failed seed's small
    nominal would blow up). Every grid is resampled with the same seed and start indices
    (:func:`bench.scoring.two_way_resamples`), so a difference of two agents' retentions computed from the
    returned resamples is paired; :func:`kept_difference` does that."""
    return [(est, *scoring.percentile_interval(res)) for est, res in _kept_resamples(grids, at)]


def _kept_resamples(grids: Sequence[np.ndarray], at: int) -> list[tuple[np.ndarray, np.ndarray]]:
    n, _, m = grids[0].shape
    seeds, (episodes,) = scoring.two_way_resamples(n, [m])
    out = []
    for grid in grids:
        # [reps, seeds, episodes, points]: the advanced indices come first, the sliced points axis last
        means = grid[seeds[:, :, None], :, episodes[:, None, :]].mean(axis=(1, 2))
        out.append((_kept_of(grid.mean(axis=(0, 2)), at), _kept_of(means, at)))
    return out


def kept_difference(grid: np.ndarray, reference: np.ndarray, at: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point, ``grid``'s retention minus ``reference``'s (:func:`kept`; the same seeds and starts, paired)
    and the difference's 95% interval, as ``(difference, low, high)`` arrays over the points."""
    (a, a_res), (r, r_res) = _kept_resamples([grid, reference], at)
    return (a - r, *scoring.percentile_interval(a_res - r_res))


def _versus(
    out: dict[str, Any],
    one_d: dict[tuple[str, str, str, str], tuple[list[float], list[dict[int, dict[int, float]]]]],
    reference: str,
) -> None:
    """Each 1-D curve's points get ``versus``: the agent's retention minus ``reference``'s, on the seeds and
    starts both have (common random numbers: seed k and start i are the same for every agent)."""
    for (mode, domain, agent, param), (factors, by_seed) in one_d.items():
        theirs = one_d.get((mode, domain, reference, param))
        if agent == reference or theirs is None or theirs[0] != factors or 1.0 not in factors:
            continue
        seeds = sorted(set.intersection(*(set(s) for s in by_seed + theirs[1])))
        both = _rectangle(by_seed + theirs[1], seeds)
        if both is None:
            continue
        at, n = factors.index(1.0), len(factors)
        difference, low, high = kept_difference(both[:, :n, :], both[:, n:, :], at)
        for k, point in enumerate(out[mode][domain][agent]["1d"][param]["points"]):
            point["versus"] = {
                "agent": reference,
                "difference": float(difference[k]),
                "ci_low": float(low[k]),
                "ci_high": float(high[k]),
                "n_seeds": len(seeds),
                "episodes": both.shape[2],
            }


def curves(
    rows: list[dict[str, Any]],
    nominal: dict[tuple[str, str, str], dict[int, dict[int, float]]],
    fraction: float = FRACTION,
    reference: str | None = None,
    floors: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """``{mode: {domain: {agent: {"1d": {param: {...}}, "2d": {"p,q": {...}}}}}}`` from stored sweep episodes
    (joined with their jobs: domain, agent, seed; ``idx`` the episode's start, the same at every point) and
    ``nominal`` (``{(mode, domain, agent): {seed: {train-split draw: return}}}``). A 1-D curve has its points
    (factor, mean, CI, seeds, episodes per seed) and breaking points; a 2-D grid its points. Intervals
    resample seeds and episodes (and the nominal's draws) together: every seed and point shares the starts.
    A 1-D curve with a 1.0 point also gives each point's ``kept`` (:func:`kept`, with its interval) and, for
    every agent but ``reference`` where that agent has the same curve, ``versus``: the difference of the two
    retentions, paired by seed and start. ``floors`` (``{domain: floor}``, :func:`bench.claims.floors`): a
    curve whose line lies at or under its domain's floor gets ``under_floor``, the floor (:func:`under_floor`)."""
    floors = floors or {}
    by: dict[tuple, dict[str, dict[int, dict[int, float]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(dict))
    )
    for r in rows:
        if r["return"] is not None:
            by[(r["mode"], r["domain"], r["agent"])][r["point"]][r["seed"]][r["idx"]] = r["return"]
    out: dict[str, Any] = {}
    one_d: dict[tuple[str, str, str, str], tuple[list[float], list[dict[int, dict[int, float]]]]] = {}
    for (mode, domain, agent), by_point in sorted(by.items()):
        cell = out.setdefault(mode, {}).setdefault(domain, {}).setdefault(agent, {})
        groups: dict[tuple[str, ...], list[tuple[dict[str, float], dict[int, dict[int, float]]]]] = defaultdict(list)
        for key, seeds in by_point.items():
            point = json.loads(key)
            groups[tuple(sorted(point))].append((point, seeds))
        for params, found in sorted(groups.items()):
            common = sorted(set.intersection(*(set(s) for _, s in found)))
            found.sort(key=lambda item: tuple(item[0][p] for p in params))
            summary = []
            for point, seeds in found:
                # the seeds every point has, so the curve compares like with like; where a killed sweep left
                # no seed at every point, each point over its own seeds (and no breaking point)
                members = common or sorted(seeds)
                values = np.array([np.mean(list(seeds[s].values())) for s in members])
                grid = _rectangle([seeds], members)
                low, high = (
                    two_way_mean_ci(grid[:, 0, :])
                    if grid is not None
                    else scoring.bootstrap_ci(values, statistic=np.mean)
                )
                summary.append(
                    {
                        "factors": point,
                        "mean": float(values.mean()),
                        "ci_low": low,
                        "ci_high": high,
                        "n_seeds": len(members),
                        "episodes": min(len(seeds[s]) for s in members),
                    }
                )
            if len(params) == 1:
                (param,) = params
                entry: dict[str, Any] = {"points": [{"factor": p["factors"][param], **p} for p in summary]}
                factors = [pt[param] for pt, _ in found]
                if len(found) > 1 and common:
                    line = _breaking(factors, found, common, nominal.get((mode, domain, agent), {}), fraction)
                    if line is not None:
                        entry["nominal"], entry["nominal_from"], entry["breaking"] = line
                        entry["fraction"] = fraction
                        if under_floor(entry["nominal"], fraction, floors.get(domain)):
                            entry["under_floor"] = floors[domain]
                    grid = _rectangle([seeds for _, seeds in found], common)
                    if 1.0 in factors and grid is not None:
                        ((value, low, high),) = kept([grid], factors.index(1.0))
                        for k, point in enumerate(entry["points"]):
                            point |= {"kept": float(value[k]), "kept_ci_low": float(low[k])}
                            point["kept_ci_high"] = float(high[k])
                        one_d[(mode, domain, agent, param)] = (factors, [seeds for _, seeds in found])
                cell.setdefault("1d", {})[param] = entry
            else:
                cell.setdefault("2d", {})[",".join(params)] = {"params": list(params), "points": summary}
    if reference is not None:
        _versus(out, one_d, reference)
    return out


def factor_text(value: float, lo: float, hi: float) -> str:
    if value == -math.inf:
        return f"< {lo:g}"
    if value == math.inf:
        return f"> {hi:g}"
    return f"{value:.3g}"


def markdown(found: dict[str, Any], mode: str = "deterministic") -> list[str]:
    """report.md's "Sweeps" section: each 1-D curve's breaking points per agent, and the 2-D grids listed."""
    if mode not in found:
        return []
    lines = [
        "",
        "## Sweeps" + ("" if mode == "deterministic" else f" ({mode} evaluation)"),
        "",
        "`bench sweep` results: each seed's final policy at each factor (the others nominal), the same episode "
        "seeds at every point. Breaking point: where the mean return across seeds first falls below "
        f"{FRACTION:g} of the agent's nominal return (the sweep's own 1.0 point, the same starts; else its "
        "train-split mean), going down and up from 1.0, with a 95% bootstrap CI over seeds and the episodes' "
        "starts together (and the train draws, where they are the nominal; bands likewise); "
        "`< lo` / `> hi`: not within the swept range. Figures: "
        "`figures/<domain>-sweep-<param>.png` (mean and 95% CI band), `figures/<domain>-sweep-<p>-<q>-<agent>.png`.",
    ]
    for domain, agents in found[mode].items():
        params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
        if params:
            lines += ["", f"### {domain}: breaking points", "", "| agent | parameter | nominal | below 1 | above 1 |"]
            lines.append("|---|---|---|---|---|")
            for agent, cell in agents.items():
                for param in params:
                    curve = cell.get("1d", {}).get(param)
                    if curve is None or "breaking" not in curve:
                        continue
                    shown = [breaking_text(curve, side) for side in ("below", "above")]
                    lines.append(f"| {agent} | {param} | {curve['nominal']:.1f} | {shown[0]} | {shown[1]} |")
            lines += under_floor_lines(c for cell in agents.values() for c in cell.get("1d", {}).values())
        lines += kept_table(domain, agents, params)
        grids = sorted({g for cell in agents.values() for g in cell.get("2d", {})})
        if grids:
            lines += ["", f"2-D grids of {domain}: " + "; ".join(g.replace(",", " x ") for g in grids) + "."]
    return lines


def under_floor_lines(curves: Iterable[dict[str, Any]]) -> list[str]:
    """The footnote (:func:`under_floor_note`) under a table of one domain's 1-D ``curves``, where any is marked;
    every curve of a domain shares its floor."""
    floor = floor_under(curves)
    return [] if floor is None else ["", f"{under_floor_note(floor)}."]


def kept_rows(agents: dict[str, Any], params: list[str]) -> tuple[list[str], list[list[str]]] | None:
    """At each end of every 1-D range, each agent's retention and, where it has one, its paired difference with
    the reference agent (the ``versus`` of :func:`curves`): ``(header, rows)`` of text cells, None where no curve
    is paired with exactly one reference. The header's third cell is the reference."""
    paired = {
        p["versus"]["agent"]
        for cell in agents.values()
        for curve in cell.get("1d", {}).values()
        for p in curve["points"]
        if "versus" in p
    }
    if len(paired) != 1:
        return None
    (reference,) = paired
    others = [a for a in agents if a != reference]
    header = ["parameter", "factor", reference]
    for a in others:
        header += [a, f"{a} - {reference}"]

    def ratio(v: float, lo: float, hi: float, sign: str = "") -> str:
        return f"{v:{sign}.2f} [{lo:{sign}.2f}, {hi:{sign}.2f}]" if math.isfinite(v) else "n/a"

    rows = []
    for param in params:
        curve = agents.get(reference, {}).get("1d", {}).get(param)
        if curve is None or "kept" not in curve["points"][0]:
            continue
        for end in (0, -1):
            point = curve["points"][end]
            row = [param, f"{point['factor']:g}"]
            row.append(ratio(point["kept"], point["kept_ci_low"], point["kept_ci_high"]) + _mark(curve))
            for a in others:
                their_curve = agents[a].get("1d", {}).get(param, {})
                theirs = their_curve.get("points", [])
                mine = theirs[end] if theirs and theirs[end]["factor"] == point["factor"] else {}
                kept_text = ratio(mine["kept"], mine["kept_ci_low"], mine["kept_ci_high"]) + _mark(their_curve)
                row.append(kept_text if "kept" in mine else "n/a")
                v = mine.get("versus")
                row.append(ratio(v["difference"], v["ci_low"], v["ci_high"], "+") if v else "n/a")
            rows.append(row)
    return header, rows


def kept_note(reference: str) -> str:
    return (
        "Each agent's mean return at the factor over its mean at 1.0 (the same seeds and starts) [95% CI over "
        f"seeds and starts]; `a - {reference}`: the difference of the two agents' ratios, paired by seed and start "
        "(every agent's seed k and start i are the same)."
    )


def kept_title(domain: str, reference: str, whose: str = "") -> str:
    return f"{domain}: kept at the ends of each range, paired against {reference}{whose}"


def kept_lines(domain: str, header: list[str], rows: list[list[str]], whose: str = "") -> list[str]:
    """The markdown table of :func:`kept_rows`' ``(header, rows)``, report.md's and a board's; ``whose`` follows
    the title."""
    return [
        "",
        f"### {kept_title(domain, header[2], whose)}",
        "",
        kept_note(header[2]),
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(row) + " |" for row in rows),
        *kept_under_floor_lines(rows),
    ]


def kept_under_floor_lines(rows: list[list[str]]) -> list[str]:
    """The footnote under a :func:`kept_rows` table where a ratio is marked :data:`UNDER_FLOOR_MARK`."""
    if not any(cell.endswith(UNDER_FLOOR_MARK) for row in rows for cell in row):
        return []
    return [
        "",
        f"{UNDER_FLOOR_MARK} that agent's breaking line is under the floor (the note under the breaking points): "
        "keeping its return may only mean it stayed near a trivial policy's.",
    ]


def kept_table(domain: str, agents: dict[str, Any], params: list[str]) -> list[str]:
    """report.md's table of :func:`kept_rows` (nothing where no curve is paired)."""
    found = kept_rows(agents, params)
    return [] if found is None else kept_lines(domain, *found)


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges around sorted grid values: midway between neighbours, and as far out at both ends."""
    v = np.asarray(values, float)
    if v.size == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mids = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mids[0] - v[0])], mids, [v[-1] + (v[-1] - mids[-1])]])


def figures(found: dict[str, Any], out_dir: Path, save: Callable[[Any, Any, Path], Path]) -> list[Path]:
    """1-D: return against factor per agent with its 95% CI band, one figure per (domain, parameter);
    2-D: a heatmap of the mean return per agent. Deterministic evaluation (the report's main mode)."""
    import matplotlib.pyplot as plt

    written = []
    for domain, agents in found.get("deterministic", {}).items():
        slug = domain.replace("/", "-")
        params = sorted({p for cell in agents.values() for p in cell.get("1d", {})})
        for param in params:
            fig, ax = plt.subplots(figsize=(6, 4))
            for agent, cell in agents.items():
                curve = cell.get("1d", {}).get(param)
                if curve is None:
                    continue
                x = [p["factor"] for p in curve["points"]]
                (line,) = ax.plot(x, [p["mean"] for p in curve["points"]], marker="o", markersize=3, label=agent)
                ax.fill_between(
                    x,
                    [p["ci_low"] for p in curve["points"]],
                    [p["ci_high"] for p in curve["points"]],
                    alpha=0.2,
                    color=line.get_color(),
                )
                if "breaking" in curve:  # the line a breaking point crosses, and where it does within the grid
                    ax.axhline(
                        threshold(curve["nominal"], curve["fraction"]),
                        color=line.get_color(),
                        linestyle="--",
                        linewidth=0.8,
                    )
                    for side in ("below", "above"):
                        at = curve["breaking"][side]["factor"]
                        if math.isfinite(at):
                            ax.axvline(at, color=line.get_color(), linestyle=":", linewidth=1.0)
            floor = floor_under(c["1d"][param] for c in agents.values() if param in c.get("1d", {}))
            if floor is not None:  # a line under it (under_floor): show what a trivial policy scores
                ax.axhline(
                    floor_level(floor),
                    color="#444",
                    linestyle="-.",
                    linewidth=0.8,
                    label="floor: a trivial policy (‡)",
                )
            ax.axvline(1.0, color="#888", linewidth=0.8)
            ax.set_xlabel(f"{param} (factor of nominal)")
            ax.set_ylabel("mean return across seeds (95% CI)")
            ax.set_title(
                f"{domain}: sweep over {param}, deterministic evaluation\n"
                "(dashed: the line each agent breaks below; dotted: where it does)",
                fontsize=10,
            )
            written.append(save(fig, ax, out_dir / f"{slug}-sweep-{param}.png"))
        for agent, cell in agents.items():
            for name, g in cell.get("2d", {}).items():
                p, q = g["params"]
                xs = sorted({pt["factors"][p] for pt in g["points"]})
                ys = sorted({pt["factors"][q] for pt in g["points"]})
                z = np.full((len(ys), len(xs)), np.nan)
                for pt in g["points"]:
                    z[ys.index(pt["factors"][q]), xs.index(pt["factors"][p])] = pt["mean"]
                fig, ax = plt.subplots(figsize=(5, 4))
                image = ax.pcolormesh(_edges(xs), _edges(ys), z)  # each cell centred on its grid point
                fig.colorbar(image, ax=ax, label="mean return across seeds")
                ax.set_xlabel(f"{p} (factor)")
                ax.set_ylabel(f"{q} (factor)")
                ax.set_title(f"{domain} / {agent}: {p} x {q}")
                written.append(save(fig, ax, out_dir / f"{slug}-sweep-{name.replace(',', '-')}-{agent}.png"))
    return written
