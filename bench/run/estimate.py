"""``bench run --dry-run``: what a run would do and how long it would take here, from a short measurement.

For every domain of the plan it measures, on this machine and now, the training speed of one
built-in agent with the suite's settings (after its warm-up): one SB3 process, and a population of
``min(seeds, 8)`` members in each precision. The three agents cost about the same per step (the
same networks; CLAC and MIRL add a marginal), so one agent's speed stands for all. With several
workers, as many processes measure at once (each timed stretch starts together), set up as the
workers are (one torch thread, denormals flushed), since that is how the run trains (on this
2-core machine the paper pendulum's population calibrated at 207 member-steps/s alone, 190 with
two at once, and ran at about 208 per worker). The wall time of each trainer is then
the longest worker's share when the units that trainer would run (:func:`_units_for`: the built-in
agents in populations, plug-ins per job) are dealt to ``workers`` processes, longest first.
The workers' start-up is not included; evaluation is estimated apart (:func:`evaluation`: an upper bound,
every episode at the step limit, at the raw engine's measured rate times evaluation's measured share of it).

A run that already ran (the same run hash under ``--out``) is estimated for what is left: its finished
jobs (from the store) and each unfinished unit's newest checkpoint are read, read-only, and the time
left is the makespan of the steps not yet trained, with the chosen trainer's rate. A run that spans
several sittings (the paper's budget on a small machine) can so be planned sitting by sitting.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import multiprocessing
import os
import sqlite3
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

import domains
from bench import safefs
from bench.plan.job import DEFAULT_PRECISION, PRECISIONS, Job, Plan, PopulationJob, versions
from bench.run import runner
from bench.worker import checkpoints, policies
from bench.worker.evaluation import MAX_EVAL_STEPS, worker_torch

CALIBRATION_STEPS = 60  # measured steps after the warm-up, at most
CALIBRATION_S = 3.0  # and at most about this many seconds of them (an emulated bf16 population steps slowly)
CALIBRATION_MEMBERS = 8
STEPS_PER_CALL = 5  # the measured stretch is learned this many steps at a time, to stop near CALIBRATION_S


def _small_buffer(job: Job) -> dict[str, Any]:
    """The job's agent settings with a buffer no larger than a calibration fills (a fresh copy each call)."""
    kwargs = copy.deepcopy(job.agent_kwargs)
    kwargs["buffer_size"] = min(int(kwargs.get("buffer_size", 1_000_000)), 10_000)
    return kwargs


def _timed(learn: Any, per_step: int) -> float:
    """Steps per second of ``learn(n)`` over at most :data:`CALIBRATION_STEPS` steps or :data:`CALIBRATION_S`
    seconds, whichever comes first (``per_step``: member steps per step)."""
    steps, start = 0, time.perf_counter()
    while steps < CALIBRATION_STEPS and time.perf_counter() - start < CALIBRATION_S:
        learn(STEPS_PER_CALL)
        steps += STEPS_PER_CALL
    return per_step * steps / (time.perf_counter() - start)


def _measure_sb3(job: Job, barrier: Any = None) -> float:
    import algos

    env = domains.make(job.domain, split="train", seed=0)
    agent = algos.make(job.agent, env, seed=0, **_small_buffer(job))
    agent.learn(int(getattr(agent, "learning_starts", 100)) + 2)
    _together(barrier)
    return _timed(lambda n: agent.learn(n, reset_num_timesteps=False), 1)


def _measure_population(job: Job, members: int, precision: str, device: str, barrier: Any = None) -> float:
    import algos
    from algos.population import Population

    envs = [domains.make(job.domain, split="train", seed=k) for k in range(members)]
    models = [algos.make(job.agent, env, seed=k, **_small_buffer(job)) for k, env in enumerate(envs)]
    population = Population(models, precision=precision, device=device)
    population.learn(envs, population.learning_starts + 2)
    _together(barrier)
    return _timed(lambda n: population.learn(envs, n), members)


def _together(barrier: Any) -> None:
    """Start a timed stretch with every other calibrating process (none: measuring alone)."""
    if barrier is not None:
        barrier.wait()


def measured_precisions(plan: Plan) -> tuple[str, ...]:
    """The population precisions a dry run measures: the run's own, and the other one unless it is bf16 on a CPU
    that emulates it (slow to measure, and never the faster choice there: the table says "emulated")."""
    from algos.population import native_bf16

    emulated = plan.device == "cpu" and native_bf16() is False
    chosen = plan.training.get("precision", DEFAULT_PRECISION)
    return tuple(p for p in PRECISIONS if p == chosen or not (p == "bf16" and emulated))


def calibrate(
    plan: Plan, workers: int = 1, cache: Path | None = None, refresh: bool = False
) -> dict[str, dict[str, float]]:
    """``{domain: {"sb3": steps/s, "population fp32": member-steps/s, "population bf16": ...}}`` per process, with
    ``workers`` processes measuring at once (the median of theirs): from ``cache`` where this machine measured the
    same settings on the same versions before (:func:`calibration_key`), else measured now (and cached there);
    ``refresh``: measured now even so, replacing the cached speeds."""
    key = calibration_key(plan, workers)
    saved = _read_cache(cache)
    if key in saved and not refresh:
        return saved[key]["rates"]
    if workers <= 1:
        rates = _calibrate(plan)
    else:
        ctx = multiprocessing.get_context("spawn")  # as the local executor starts its workers
        # a barrier reaches a process only as it starts (initargs), never through the task queue
        with ctx.Pool(workers, initializer=_share_barrier, initargs=(ctx.Barrier(workers),)) as pool:
            measured = pool.map(_calibrate_shared, [plan] * workers, chunksize=1)
        rates = {
            domain: {k: statistics.median(m[domain][k] for m in measured) for k in domain_rates}
            for domain, domain_rates in measured[0].items()
        }
    if cache is not None:
        saved[key] = {"measured": time.strftime("%Y-%m-%d %H:%M"), "rates": rates}
        _write_cache(cache, saved)
    return rates


def calibration_key(plan: Plan, workers: int) -> str:
    """What a calibration's speeds depend on: this machine (its CPU kind and cores), the versions of what trains,
    and per domain the measured agent's settings, members, precisions and device, and the workers measuring."""
    from algos.registry import trains_as_population

    parts: dict[str, Any] = {
        "cpu": [policies.cpuinfo_field("model name"), policies.cpu_kind()],
        "cores": os.cpu_count(),
        "versions": versions(),
        "workers": workers,
        "device": plan.device,
        "precisions": measured_precisions(plan),
        "seconds": CALIBRATION_S,
    }
    for job in plan.jobs:
        if job.domain not in parts:
            same = [j for j in plan.jobs if j.domain == job.domain]
            reference = next((j for j in same if trains_as_population(j.agent)), job)
            members = min(CALIBRATION_MEMBERS, sum(1 for j in same if j.agent == reference.agent))
            parts[job.domain] = [reference.agent, _small_buffer(reference), members]
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def cached(plan: Plan, workers: int, cache: Path | None) -> str | None:
    """When this machine measured ``plan``'s speeds with ``workers`` (the cache's date), or ``None``."""
    entry = _read_cache(cache).get(calibration_key(plan, workers))
    return None if entry is None else str(entry.get("measured", "earlier"))


def cache_file() -> Path:
    """Where this machine's calibrations are kept: ``$XDG_CACHE_HOME/capbench/calibration.json`` (``~/.cache``)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "capbench" / "calibration.json"


def _read_cache(cache: Path | None) -> dict[str, Any]:
    if cache is None:
        return {}
    try:
        saved = json.loads(cache.read_text())
    except (OSError, ValueError):  # none yet, or damaged: measure again
        return {}
    return saved if isinstance(saved, dict) else {}


def _write_cache(cache: Path, saved: dict[str, Any]) -> None:
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        safefs.write_text(cache, json.dumps(saved, indent=1, sort_keys=True))
    except (OSError, safefs.UnsafePath):  # a read-only home: the dry run still prints its figures
        pass


_BARRIER: list[Any] = [None]


def _share_barrier(barrier: Any) -> None:
    _BARRIER[0] = barrier


def _calibrate_shared(plan: Plan) -> dict[str, dict[str, float]]:
    return _calibrate(plan, _BARRIER[0])


def _calibrate(plan: Plan, barrier: Any = None) -> dict[str, dict[str, float]]:
    from algos.population import UnsupportedModel
    from algos.registry import trains_as_population

    worker_torch()  # as the run's workers: one thread, denormals flushed
    rates: dict[str, dict[str, float]] = {}
    for job in plan.jobs:
        if job.domain in rates:
            continue
        same = [j for j in plan.jobs if j.domain == job.domain]
        builtin = next((j for j in same if trains_as_population(j.agent)), None)
        reference = builtin or job
        rates[job.domain] = {"sb3": _measure_sb3(reference, barrier)}
        if builtin is not None:
            members = min(CALIBRATION_MEMBERS, max(sum(1 for j in same if j.agent == builtin.agent), 1))
            for precision in measured_precisions(plan):
                try:
                    rates[job.domain][f"population {precision}"] = _measure_population(
                        builtin, members, precision, plan.device, barrier
                    )
                except UnsupportedModel:  # settings only the per-job trainer has: no population figure ("-")
                    break
    return rates


@dataclass
class Progress:
    """How far an earlier ``bench run`` of this plan got: read from its directory, nothing written."""

    run_dir: Path
    trained: dict[str, int] = field(default_factory=dict)  # unit id -> member steps trained (checkpointed or done)
    jobs_done: int = 0
    running: str | None = None  # the PID of a ``bench run`` holding the directory now, if one does


def progress(plan: Plan, out: Path) -> Progress | None:
    """The progress of ``plan``'s run under ``out`` (or ``out`` itself), or None if it never ran there.

    ``ValueError`` if that directory holds another run (as ``bench run`` would refuse it). Read-only: the
    store is opened read-only and the lock is only tested, so a dry run beside a running ``bench run`` is safe.
    """
    run_dir = runner.run_dir_of(plan, out)
    store = run_dir / "results.sqlite"
    if not store.is_file():
        return None
    try:
        db = sqlite3.connect(f"{store.resolve().as_uri()}?mode=ro", uri=True, timeout=30)
        try:
            row = db.execute("SELECT suite, run_hash FROM runs").fetchone()
            status = dict(db.execute("SELECT job_id, status FROM jobs"))
        finally:
            db.close()
    except sqlite3.Error as err:
        raise ValueError(f"cannot read the run's store {str(store)!r}: {err}") from None
    if row is not None and row[1] != plan.hash:
        raise ValueError(runner.other_run(run_dir, row[0], row[1], plan))
    found = Progress(run_dir, jobs_done=sum(status.get(j.job_id) == "done" for j in plan.jobs))
    for unit in plan.units():
        members = runner.members_of(unit)
        if all(status.get(j.job_id) == "done" for j in members):
            found.trained[unit.job_id] = sum(j.steps for j in members)
        else:
            steps = checkpoints.trained_steps(run_dir / "checkpoints" / unit.job_id)
            found.trained[unit.job_id] = sum(min(steps, j.steps) for j in members)
    found.running = runner.RunDirectoryLock.holder(run_dir)
    return found


def makespan(durations: list[float], workers: int) -> float:
    """The wall time of ``durations`` dealt to ``workers`` processes, longest first, each to the least loaded."""
    loads = [0.0] * max(1, workers)
    for d in sorted(durations, reverse=True):
        loads[loads.index(min(loads))] += d
    return max(loads)


def _hours(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.0f} min"
    if seconds < 72 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


TRAINER_ROWS = ("sb3", "population fp32", "population bf16")


def _chosen(plan: Plan) -> str:
    """The row of the trainer this run uses."""
    if any(isinstance(u, PopulationJob) for u in plan.units()):
        return f"population {plan.training['precision']}"
    return "sb3"


def _units_for(plan: Plan, trainer: str) -> list[Job | PopulationJob]:
    """The units ``trainer`` would train: the plan's own for its own trainer; for another, the plan as
    ``--trainer`` would split it (the RegularisedSAC agents' seeds in populations of the run's ``members_per_job``,
    or all of them; other agents always per job)."""
    from algos.registry import trains_as_population

    if trainer == _chosen(plan):
        return plan.units()
    if trainer == "sb3":
        return list(plan.jobs)
    agents = plan.resolved["agents"]
    training = {
        **plan.training,
        "trainer": {a: "population" if trains_as_population(a) else "sb3" for a in agents},
        "precision": trainer.split()[1],
    }
    return dataclasses.replace(plan, resolved={**plan.resolved, "training": training}).units()


def _durations(
    units: list[Job | PopulationJob],
    trainer: str,
    rates: dict[str, dict[str, float]],
    trained: dict[str, int] | None = None,
) -> list[float]:
    """The seconds each process's share of ``units`` takes with ``trainer`` at ``rates``, less what is ``trained``
    already (member steps per unit id): a population is one share at its member-step rate; a per-job unit, or a
    population the trainer could not measure (settings only SB3 has), trains its jobs at the SB3 rate."""
    trained = trained or {}
    shares: list[float] = []
    for unit in units:
        jobs = runner.members_of(unit)
        domain_rates = rates[jobs[0].domain]
        left = unit.steps - trained.get(unit.job_id, 0)
        if left <= 0:
            continue
        if isinstance(unit, PopulationJob) and trainer in domain_rates:
            shares.append(left / domain_rates[trainer])
        else:
            shares += [left * j.steps / unit.steps / domain_rates["sb3"] for j in jobs]
    return shares


def estimate(
    plan: Plan,
    workers: int | None = None,
    rates: dict[str, dict[str, float]] | None = None,
    done: Progress | None = None,
    cache: Path | None = None,
    refresh: bool = False,
) -> dict[str, Any]:
    """The dry run's figures: per domain its jobs, steps and buffer memory, and each trainer's wall time;
    with ``done`` (:func:`progress`), also ``"left"``: what the chosen trainer has still to train, and how long.
    The speeds are ``rates``, or :func:`calibrate`'s (from ``cache`` when it holds them and not ``refresh``)."""
    workers = workers or os.cpu_count() or 1
    rates = calibrate(plan, workers, cache, refresh) if rates is None else rates
    units = plan.units()
    by_domain: dict[str, Any] = {}
    for job in plan.jobs:
        row = by_domain.setdefault(job.domain, {"jobs": 0, "steps": 0, "rates": rates[job.domain]})
        row["jobs"] += 1
        row["steps"] += job.steps
    for domain, row in by_domain.items():
        row["memory"] = sum(runner.unit_memory(u) for u in units if runner.members_of(u)[0].domain == domain)
    chosen = _chosen(plan)
    measured = {t for row in rates.values() for t in row}  # a precision not measured here has no wall time
    trainers = {t: makespan(_durations(_units_for(plan, t), t, rates), workers) for t in TRAINER_ROWS if t in measured}
    figures = {"workers": workers, "domains": by_domain, "wall_s": trainers, "chosen": chosen, "units": len(units)}
    if done is not None:
        left = _durations(units, chosen, rates, done.trained)
        figures["left"] = {
            "run_dir": str(done.run_dir),
            "jobs_done": done.jobs_done,
            "units_left": sum(1 for u in units if done.trained.get(u.job_id, 0) < u.steps),
            "steps_trained": sum(done.trained.values()),
            "steps_left": sum(max(u.steps - done.trained.get(u.job_id, 0), 0) for u in units),
            "wall_s": makespan(left, workers) if left else 0.0,
            "running": done.running,
        }
    return figures


#: evaluation's share of the raw engine's step rate (benchmarks/eval_speed.py, 2026-12-18: 0.60-0.66 in lockstep,
#: 0.48-0.58 one draw at a time, on the PyBullet pendulum with the paper's actor)
EVAL_SHARE = {True: 0.6, False: 0.5}
EVAL_CALIBRATION_S = 1.0


def engine_rate(domain: str, seconds: float = EVAL_CALIBRATION_S) -> float:
    """The raw engine's steps per second here: one environment stepped with the action box's midpoint for about
    ``seconds``, its resets included (episodes that end early make it an underestimate of a balancing policy's)."""

    env = domains.make(domain, split="train", seed=0)
    try:
        env.reset(seed=0)
        action = ((env.action_space.low + env.action_space.high) / 2).astype(np.float32)
        steps, started = 0, time.perf_counter()
        while time.perf_counter() - started < seconds:
            _, _, terminated, truncated, _ = env.step(action)
            steps += 1
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - started)
    finally:
        env.close()


def evaluation(plan: Plan, workers: int) -> dict[str, Any]:
    """The evaluation's size and an upper bound on its wall time: every episode of every job at the step limit
    (1,000), at the raw engine's measured rate times evaluation's share of it (:data:`EVAL_SHARE`)."""

    by_domain: dict[str, Any] = {}
    for job in plan.jobs:
        row = by_domain.setdefault(job.domain, {"episodes": 0, "lockstep": job.eval_batch > 1})
        row["episodes"] += job.eval_episodes * len(job.splits) * len(job.eval_modes)
    seconds = 0.0
    for domain, row in by_domain.items():
        row["max_steps"] = row["episodes"] * MAX_EVAL_STEPS
        row["engine_rate"] = engine_rate(domain)
        seconds += row["max_steps"] / (row["engine_rate"] * EVAL_SHARE[row["lockstep"]])
    return {"domains": by_domain, "wall_s": seconds / max(workers, 1)}


def precision_note(figures: dict[str, Any], native: bool | None) -> str | None:
    """A line for the dry run when the run's population precision was measured slower than the other here.

    ``native``: whether this CPU multiplies bf16 natively (:func:`algos.population.native_bf16`), which says why.
    """
    chosen = figures["chosen"]
    if not chosen.startswith("population "):
        return None
    other = "population fp32" if chosen == "population bf16" else "population bf16"
    slower = [
        (domain, row["rates"][chosen], row["rates"][other])
        for domain, row in figures["domains"].items()
        if chosen in row["rates"] and other in row["rates"] and row["rates"][chosen] < row["rates"][other]
    ]
    if not slower:
        return None
    rates = ", ".join(f"{domain} {mine:.0f} against {theirs:.0f}" for domain, mine, theirs in slower)
    why = ""
    if chosen == "population bf16" and native is False:
        why = (
            " This CPU has no native bf16 units (neither AMX-BF16 nor AVX512-BF16 among its flags), so bf16 "
            "matrix products are emulated."
        )
    return (
        f"note: {chosen.split()[1]} trains slower here than {other.split()[1]} ({rates} member-steps/s per worker)."
        f"{why} --precision {other.split()[1]} would be faster on this machine (it is another run, with its own hash)."
    )


#: the load average per core above which a dry run says its speeds were measured on a busy machine
BUSY = 0.5


def load_note(load: float, cores: int, measured_with: int) -> str | None:
    """A note when other processes were using the machine as the dry run measured its speeds (the 1-minute
    ``load``, before the measurement, against ``cores``): those speeds are lower, and the wall times longer,
    than the run would see on an idle machine. None when the machine was about idle."""
    if cores < 1 or load <= BUSY * cores:
        return None
    return (
        f"note: the machine was busy when these speeds were measured (load average {load:.1f} on {cores} cores, "
        f"before the dry run's own {measured_with} processes): other work took CPU time, so the speeds above are "
        "lower and the wall times longer than on an idle machine. Rerun the dry run when it is idle for the figure "
        "to plan by."
    )


def _announcement(plan: Plan, workers: int, when: str | None, cache: Path) -> str:
    """The dry run's first line: the cached speeds it uses (``when`` they were measured), or what it measures."""
    if when is not None:
        return (
            f"this machine's training speeds for {plan.suite}'s settings, measured {when} with {workers} processes "
            f"(cached in {cache}; --recalibrate measures again)"
        )
    timed = len({j.domain for j in plan.jobs}) * (1 + len(measured_precisions(plan))) * CALIBRATION_S
    return (
        f"measuring this machine's training speed for {plan.suite}: per domain one agent per job and as a "
        f"population ({', '.join(measured_precisions(plan))}), each after its warm-up for at most "
        f"{CALIBRATION_S:g} s ({timed:.0f} s of timed steps in all), {workers} processes at once as the run's "
        "workers would"
    )


def print_estimate(
    plan: Plan, workers: int | None, console: Console, out: Path | None = None, recalibrate: bool = False
) -> dict[str, Any]:
    """Measure (or read this machine's cached speeds), estimate and print the dry run; with ``out``, also what is
    left of the run already there. ``recalibrate``: measure again even where the cache holds the speeds."""
    done = progress(plan, out) if out is not None else None
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0  # before our own processes add to it
    n = workers or os.cpu_count() or 1
    cache = cache_file()
    when = None if recalibrate else cached(plan, n, cache)
    console.print(_announcement(plan, n, when, cache), soft_wrap=True)
    figures = estimate(plan, workers, done=done, cache=cache, refresh=recalibrate)
    figures["cached"] = when
    table = Table(title=f"{plan.suite} (dry run: nothing trained, no run directory written)", title_justify="left")
    for column in ("domain", "jobs", "steps", "replay memory", "sb3 steps/s", "population fp32", "population bf16"):
        table.add_column(column, justify="left" if column == "domain" else "right")
    emulated = "bf16" not in measured_precisions(plan)
    for domain, row in figures["domains"].items():
        r = row["rates"]
        table.add_row(
            domain,
            str(row["jobs"]),
            f"{row['steps']:,}",
            f"{row['memory'] / 2**30:.2f} GiB",
            f"{r['sb3']:.0f}",
            f"{r['population fp32']:.0f}" if "population fp32" in r else "-",
            f"{r['population bf16']:.0f}" if "population bf16" in r else ("emulated" if emulated else "-"),
        )
    console.print(table)
    console.print(
        f"steps/s: member env steps per second of whole training per worker, measured "
        f"{'now' if when is None else when} with {figures['workers']} at once"
        + (
            "; population bf16 not measured: this CPU emulates bf16 (no AMX-BF16 or AVX512-BF16), where it trains "
            "slower than fp32 (--precision bf16 measures it)"
            if emulated
            else ""
        ),
        soft_wrap=True,
    )
    total = sum(row["steps"] for row in figures["domains"].values())
    console.print(
        f"{len(plan.jobs)} jobs in {figures['units']} units, {total:,} training steps, {figures['workers']} workers"
    )
    for trainer in TRAINER_ROWS:
        mark = "  <- this run" if trainer == figures["chosen"] else ""
        seconds = figures["wall_s"].get(trainer)
        wall = "not measured (bf16 is emulated on this CPU)" if seconds is None else _hours(seconds)
        console.print(f"estimated wall time, {trainer}: {wall}{mark}", soft_wrap=True)
    figures["evaluation"] = evaluation(plan, figures["workers"])
    rows = figures["evaluation"]["domains"]
    console.print(
        f"evaluation: {sum(r['episodes'] for r in rows.values()):,} episodes, at most "
        f"{sum(r['max_steps'] for r in rows.values()):,} environment steps; at most "
        f"{_hours(figures['evaluation']['wall_s'])} on {figures['workers']} workers (every episode at 1,000 steps, at "
        "the raw engine's rate measured now ("
        + ", ".join(f"{d} {r['engine_rate']:,.0f} steps/s" for d, r in rows.items())
        + f") times {EVAL_SHARE[True]} in lockstep, {EVAL_SHARE[False]} one draw at a time: benchmarks/eval_speed.py)",
        soft_wrap=True,
    )
    from algos.population import native_bf16

    if (note := precision_note(figures, native_bf16() if plan.device == "cpu" else None)) is not None:
        console.print(note, soft_wrap=True)
    left = figures.get("left")
    if left is not None:
        console.print(left_text(plan, left), soft_wrap=True)
    if (when is None and (left is None or left["running"] is None)) and (
        busy := load_note(load, os.cpu_count() or 1, figures["workers"])
    ) is not None:  # a run training in this directory is said above, with its PID
        console.print(busy, soft_wrap=True)
    return figures


def left_text(plan: Plan, left: dict[str, Any]) -> str:
    """The dry run's lines on a run already under way: what is trained, what is left and how long it takes."""
    total = sum(j.steps for j in plan.jobs)
    lines = [
        f"this run so far ({left['run_dir']}): {left['jobs_done']} of {len(plan.jobs)} jobs done; "
        f"{left['steps_trained']:,} of {total:,} training steps trained (finished jobs and checkpoints)",
    ]
    if left["steps_left"] == 0:
        lines.append("nothing left to train: rerunning the command evaluates and stores what is not stored yet")
    else:
        lines.append(
            f"estimated wall time left: {_hours(left['wall_s'])} ({left['steps_left']:,} steps in "
            f"{left['units_left']} unit{'s' if left['units_left'] != 1 else ''}, from their last checkpoints; "
            "evaluation not included)"
        )
    if left["running"] is not None:
        lines.append(
            f"note: a `bench run` (PID {left['running']}) is training in this directory now, so the speeds above "
            "were measured beside it: slower than its workers train alone, and the time left overestimated"
        )
    return "\n".join(lines)
