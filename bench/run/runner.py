"""The driver of ``bench run``: one run directory, resumable, written by this process only.

``runs/<suite>-<hash>/`` holds ``results.sqlite``, ``suite.toml`` (the suite as resolved),
``checkpoints/`` (written by the workers), then ``report.md`` and ``figures/``. Running the
same resolved suite again finds the same directory: finished jobs are skipped, failed ones
are retried, interrupted ones continue from their last checkpoint.
"""

from __future__ import annotations

import fcntl
import math
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.text import Text

import domains
from bench import safefs
from bench.plan.job import Job, Plan, PopulationJob, versions
from bench.plan.suite import check_plan
from bench.run import carry, executors
from bench.run.store import Store, StoreError
from bench.worker import checkpoints
from bench.worker import logs as training_logs
from bench.worker import progress as live

LOCK = ".lock"


@dataclass
class RunSummary:
    run_dir: Path
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)


def _without_none(value: Any) -> Any:
    """TOML has no null: drop unset keys."""
    if isinstance(value, dict):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    return value


class RunDirectoryLock:
    """One driver per run directory: an exclusive ``flock`` on ``<run>/.lock`` holding the driver's PID.

    The operating system drops the lock when the process ends, however it ends, so a killed run
    never leaves a stale lock behind.
    """

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / LOCK
        self.file = safefs.open_no_follow(self.path)  # never truncates a file a planted link points to
        try:
            fcntl.flock(self.file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.file.seek(0)
            holder = self.file.read().strip() or "unknown"
            self.file.close()
            raise ValueError(
                f"the run directory {str(run_dir)!r} is in use by another `bench run` (PID {holder}); "
                f"wait for it to finish or stop it (kill {holder}), then rerun this command to continue"
            ) from None
        self.file.seek(0)
        self.file.truncate()
        self.file.write(str(os.getpid()))
        self.file.flush()

    @staticmethod
    def holder(run_dir: Path) -> str | None:
        """The PID in ``run_dir``'s lock while a ``bench run`` holds it; None when none does. Only tests the lock."""
        try:
            fd = os.open(Path(run_dir) / LOCK, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return os.read(fd, 64).decode(errors="replace").strip() or "unknown"
        else:
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def release(self) -> None:
        if not self.file.closed:
            fcntl.flock(self.file, fcntl.LOCK_UN)
            self.file.close()


def prepare(plan: Plan, out: Path) -> tuple[Path, Store, RunDirectoryLock]:
    """The run directory of ``plan`` under ``out`` (or ``out`` itself if it is that run), locked, with its store."""
    run_dir = run_dir_of(plan, out)
    safefs.check_tree(run_dir, "run directory")  # one someone sent you may hold links (report.md -> ~/.bashrc)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".write-test"
        safefs.write_text(probe, "ok")
        probe.unlink()
    except OSError as err:
        raise ValueError(
            f"cannot write the run directory {str(run_dir)!r}: {err.strerror or err}; choose another --out"
        ) from None
    lock = RunDirectoryLock(run_dir)
    store = None
    try:
        store = Store(run_dir / "results.sqlite")
        existing = store.run_info()
        if existing is not None:
            if existing["run_hash"] != plan.hash:
                raise ValueError(other_run(run_dir, existing["suite"], existing["run_hash"], plan))
            carry.adopt(run_dir)  # a carried copy is checked against its carry.json, then trains as a run
        else:
            store.init_run(plan.hash, plan.suite, plan.description, plan.scale, plan.resolved, versions())
            safefs.write_text(
                run_dir / "suite.toml",
                f"# {plan.suite} as resolved for run {plan.hash} (scale {plan.scale}; unset keys omitted)\n"
                + tomli_w.dumps(_without_none(plan.resolved)),
            )
        store.add_jobs(plan.jobs)
    except BaseException:
        if store is not None:
            store.close()
        lock.release()
        raise
    return run_dir, store, lock


def other_run(run_dir: Path, suite: str, run_hash: str, plan: Plan) -> str:
    """The refusal when ``--out`` is the directory of another run than ``plan``'s."""
    return (
        f"{str(run_dir)!r} holds run {suite}-{run_hash}, not {plan.dirname} "
        "(a different suite, overrides or package versions); point --out at its parent folder or elsewhere"
    )


def run_dir_of(plan: Plan, out: Path) -> Path:
    out = Path(out)
    return out if (out / "results.sqlite").exists() else out / plan.dirname


def _outcomes(
    todo: list,
    run_dir: Path,
    executor: str,
    workers: int,
    address: str | None,
    job_timeout: float | None,
    logs: tuple[str, ...],
) -> Iterator:
    if executor == "local":
        return executors.local(todo, str(run_dir), workers, job_timeout, logs)
    if executor == "ray":
        return executors.ray(todo, str(run_dir), workers, address, job_timeout, logs)
    raise ValueError(f"unknown executor {executor!r}; known: {', '.join(executors.EXECUTORS)}")


def run(
    plan: Plan,
    out: Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    console: Console | None = None,
    job_timeout: float | None = None,
    logs: Sequence[str] = (),
) -> RunSummary:
    """Run (or resume) every job of ``plan`` not yet done; store each result as it arrives.

    ``job_timeout`` (seconds, default none) ends a job that runs longer as a failure saying so;
    its checkpoints are kept, so the next run continues it. ``logs`` (``["tensorboard"]``): the workers write
    their training to those loggers as well (:mod:`bench.worker.logs`); not part of the run's identity.
    """
    _check_options(executor, workers, job_timeout)
    logs = training_logs.check(logs)
    workers = workers or os.cpu_count() or 1
    if executor == "ray":
        executors.check_ray_address(address)  # before the run directory exists; Ray itself retries for minutes
    check_plan(plan)  # a configuration error is one message now, not a failure of every job later
    units = plan.units()
    resuming = (run_dir_of(plan, out) / "results.sqlite").exists()
    if not resuming:  # every unit is to do: refuse before the run directory exists
        check_memory(units, min(workers, len(units)))
    run_dir, store, lock = prepare(plan, out)
    summary = RunSummary(run_dir)
    try:
        status = store.status()
        todo = [u for u in units if any(status.get(j.job_id) != "done" for j in members_of(u))]
        summary.skipped = [j.job_id for j in plan.jobs if status.get(j.job_id) == "done"]
        n_workers = min(workers, max(1, len(todo)))
        if resuming:  # what is left of an earlier run
            check_memory(todo, n_workers)
        total_steps = sum(j.steps for u in todo for j in members_of(u) if status.get(j.job_id) != "done")
        console = console or Console(stderr=True)
        show = console.is_terminal
        progress = _progress(console, show)
        start, steps_done = time.perf_counter(), 0
        if not show:  # a log file: say what this run will do (its workers add a line per checkpoint)
            console.print(
                f"{time.strftime('%H:%M:%S')} {run_dir}: {_to_run(todo, units, plan, status)}, "
                f"on {n_workers} worker{'s' if n_workers != 1 else ''}",
                markup=False,
                highlight=False,
                soft_wrap=True,
            )
        live.clear(run_dir)  # what a killed earlier driver's workers left
        with progress:
            task = progress.add_task(f"{escape(plan.suite)} jobs", total=len(todo), rate="", eta="?")
            units_shown: dict[str, TaskID] = {}
            by_id = {u.job_id: u for u in todo}
            for unit_id, unit_outcome in _outcomes(todo, run_dir, executor, n_workers, address, job_timeout, logs):
                if show:
                    _show_units(progress, units_shown, run_dir)
                if unit_id is None:  # a tick: no unit finished
                    continue
                unit = by_id[unit_id]
                steps_done += _record(store, summary, status, unit, unit_outcome, console)
                if all(j.job_id in summary.done or status.get(j.job_id) == "done" for j in members_of(unit)):
                    checkpoints.drop_replay(run_dir / "checkpoints" / unit_id)
                elapsed = time.perf_counter() - start
                rate = steps_done / elapsed if elapsed > 0 else 0.0
                remaining = max(total_steps - steps_done, 0)
                eta = f"{remaining / rate / 60:.0f} min" if rate > 0 else "?"
                progress.update(task, advance=1, rate=f"{rate:.0f} steps/s", eta=eta)
                if not show:
                    _log_settled(console, unit, unit_outcome, summary, todo)
    finally:
        store.close()
        lock.release()
    return summary


def _check_options(executor: str, workers: int | None, job_timeout: float | None) -> None:
    """``--executor``, ``--workers`` and ``--job-timeout`` within what they can be."""
    if executor not in executors.EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; known: {', '.join(executors.EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1; got {workers}")
    if job_timeout is not None and not (math.isfinite(job_timeout) and job_timeout > 0):
        raise ValueError(f"--job-timeout must be a positive number of seconds; got {job_timeout}")


def _log_settled(console: Console, unit: Any, outcome: dict[str, Any], summary: RunSummary, todo: list) -> None:
    """A log's line as a unit finishes: ``HH:MM:SS [i/n] <unit> done`` (or ``FAILED``)."""
    ok = outcome["ok"] and not any(j.job_id in summary.failed for j in members_of(unit))
    finished = sum(1 for u in todo if _settled(u, summary))
    console.print(
        f"{time.strftime('%H:%M:%S')} [{finished}/{len(todo)}] {unit.job_id} {'done' if ok else 'FAILED'}",
        markup=False,
        highlight=False,
    )


def _show_units(progress: Progress, shown: dict[str, TaskID], run_dir: Path) -> None:
    """One line per running unit under the run's bar: what its worker last reported (:mod:`bench.worker.progress`)."""
    snapshots = live.read(run_dir)
    for unit_id, snap in snapshots.items():
        fields = {
            "description": f"  {escape(unit_id)} {escape(str(snap['phase']))}",
            "total": int(snap["total"]),
            "completed": int(snap["done"]),
            "rate": f"{float(snap['rate']):.1f} {escape(str(snap['what']))}/s",
            "eta": escape(live.time_left(snap) or "?"),
        }
        if unit_id in shown:
            progress.update(shown[unit_id], **fields)
        else:
            shown[unit_id] = progress.add_task(**fields)
    for unit_id in [u for u in shown if u not in snapshots]:
        progress.remove_task(shown.pop(unit_id))


def _progress(console: Console, show: bool) -> Progress:
    """The run's live progress bar (jobs, steps per second, ETA), shown on a terminal only."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TextColumn("ETA {task.fields[eta]}"),
        console=console,
        disable=not show,
    )


def _record(
    store: Store,
    summary: RunSummary,
    status: dict[str, str],
    unit: Job | PopulationJob,
    unit_outcome: dict[str, Any],
    console: Console,
) -> int:
    """Store what a unit's members gave (a result, or the failure), as the run summary counts them; the
    environment steps the newly stored results trained."""
    steps = 0
    for job_id, outcome in _member_outcomes(unit, unit_outcome):
        if status.get(job_id) == "done":
            continue  # stored by an earlier run (a population rerun for its other members)
        if outcome["ok"]:
            outcome = _store_result(store, outcome)
        if outcome["ok"]:
            summary.done.append(job_id)
            steps += outcome["result"]["steps"]
            for note in outcome["result"].get("notes", []):
                console.print(f"note: {note}", markup=False, highlight=False, soft_wrap=True)
        else:
            store.record_failure(job_id, outcome["error"])
            summary.failed[job_id] = outcome["error"]
    return steps


def _to_run(todo: list, units: list, plan: Plan, status: dict[str, str]) -> str:
    """``"3 of 6 jobs to run"``, or with populations ``"2 of 6 units to run (20 of 60 jobs)"``."""
    if all(isinstance(u, Job) for u in units):
        return f"{len(todo)} of {len(units)} jobs to run"
    left = sum(status.get(j.job_id) != "done" for u in todo for j in members_of(u))
    return f"{len(todo)} of {len(units)} units to run ({left} of {len(plan.jobs)} jobs)"


def members_of(unit: Job | PopulationJob) -> tuple[Job, ...]:
    return unit.jobs if isinstance(unit, PopulationJob) else (unit,)


def _settled(unit: Job | PopulationJob, summary: RunSummary) -> bool:
    return all(j.job_id in summary.done or j.job_id in summary.failed for j in members_of(unit))


def _member_outcomes(unit: Job | PopulationJob, outcome: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """A unit's outcome as one outcome per job: a population's members each get their own result, or its error."""
    if not isinstance(unit, PopulationJob):
        return [(unit.job_id, outcome)]
    if not outcome["ok"]:
        return [(j.job_id, outcome) for j in unit.jobs]
    results = {r["job_id"]: r for r in outcome["result"]["members"]}
    missing = {"ok": False, "error": f"population job {unit.job_id} returned no result for this member"}
    return [
        (j.job_id, {"ok": True, "result": results[j.job_id]} if j.job_id in results else missing) for j in unit.jobs
    ]


def check_memory(units: list[Job | PopulationJob], workers: int, available: int | None = None) -> None:
    """Refuse, before anything trains, a run whose replay buffers cannot fit in memory at once.

    The need is the ``workers`` largest units' buffers together (a buffer never holds more rows than
    its job's steps), against the memory the system reports available now.
    """
    needs = sorted((unit_memory(u), u.job_id) for u in units)[-workers:] if units else []
    need = sum(n for n, _ in needs)
    available = _available_memory() if available is None else available
    if available is None or need <= available:
        return
    largest, name = needs[-1]
    raise ValueError(
        f"the replay buffers need {need / 2**30:.1f} GiB at once ({len(needs)} worker(s); the largest, {name}, "
        f"{largest / 2**30:.1f} GiB) but {available / 2**30:.1f} GiB is available. Fix: fewer seeds per population "
        "(--members-per-job N), fewer --workers, or a smaller buffer_size in the suite's [agent_defaults]"
    )


def unit_memory(unit: Job | PopulationJob) -> int:
    """Bytes of a unit's replay buffers (float32), from its domain's spaces and its agent's buffer size."""
    from algos.population import buffer_bytes

    jobs = members_of(unit)
    obs_dim, act_dim = _space_dims(jobs[0].domain)
    if jobs[0].observe_params:  # the factors in force, appended
        obs_dim += len(domains.observed_names(jobs[0].domain))
    size = int(jobs[0].agent_kwargs.get("buffer_size", 1_000_000))
    return buffer_bytes(len(jobs), size, obs_dim, act_dim, steps=jobs[0].steps)


_DIMS: dict[str, tuple[int, int]] = {}


def _space_dims(domain: str) -> tuple[int, int]:
    if domain not in _DIMS:
        env = domains.make(domain, split="train", seed=0)
        _DIMS[domain] = (int(np.prod(env.observation_space.shape)), int(np.prod(env.action_space.shape)))
        env.close()
    return _DIMS[domain]


def _available_memory() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _store_result(store: Store, outcome: dict[str, Any]) -> dict[str, Any]:
    """Store a finished job; a result the store cannot take becomes that job's failure, not the driver's."""
    result = outcome["result"]
    try:
        store.record_result(result)
    except StoreError:
        raise  # the store itself is broken: nothing more can be recorded
    except Exception as err:  # malformed data from a worker (a duplicate row, a NaN) fails its job only
        return {"ok": False, "error": f"the job's result could not be stored: {type(err).__name__}: {err}"}
    return outcome


def emulated_bf16_note(console: Console) -> None:
    """A note before a bf16 run on a CPU that emulates bf16 (it trains slower than fp32 there)."""
    from algos.population import native_bf16  # torch: not at this module's head (docs/architecture.md)

    if native_bf16() is False:
        console.print(
            Text("note:", style="yellow"),
            "this CPU has no native bf16 units (neither AMX-BF16 nor AVX512-BF16 among its flags): bf16 matrix "
            "products are emulated and usually train slower than --precision fp32 (`bench run --dry-run` "
            "measures both here).",
            soft_wrap=True,
        )
