"""The driver of ``bench run``: one run directory, resumable, written by this process only.

``runs/<suite>-<hash>/`` holds ``results.sqlite``, ``suite.toml`` (the suite as resolved),
``checkpoints/`` (written by the workers), then ``report.md`` and ``figures/``. Running the
same resolved suite again finds the same directory: finished jobs are skipped, failed ones
are retried, interrupted ones continue from their last checkpoint.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from bench import executors
from bench.store import Store
from bench.suite import Plan, versions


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


def prepare(plan: Plan, out: Path) -> tuple[Path, Store]:
    """The run directory of ``plan`` under ``out`` (or ``out`` itself if it is that run), with its store."""
    out = Path(out)
    run_dir = out if (out / "results.sqlite").exists() else out / plan.dirname
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        raise ValueError(
            f"cannot write the run directory {str(run_dir)!r}: {err.strerror or err}; choose another --out"
        ) from None
    store = Store(run_dir / "results.sqlite")
    existing = store.run_info()
    if existing is not None and existing["run_hash"] != plan.hash:
        store.close()
        raise ValueError(
            f"{str(run_dir)!r} holds run {existing['suite']}-{existing['run_hash']}, not {plan.dirname} "
            "(a different suite, overrides or package versions); point --out at its parent folder or elsewhere"
        )
    if existing is None:
        store.init_run(plan.hash, plan.suite, plan.description, plan.scale, plan.resolved, versions())
        (run_dir / "suite.toml").write_text(
            f"# {plan.suite} as resolved for run {plan.hash} (scale {plan.scale}; unset keys omitted)\n"
            + tomli_w.dumps(_without_none(plan.resolved))
        )
    store.add_jobs(plan.jobs)
    return run_dir, store


def _outcomes(plan: Plan, todo: list, run_dir: Path, executor: str, workers: int, address: str | None) -> Iterator:
    if executor == "local":
        return executors.local(todo, str(run_dir), workers)
    if executor == "ray":
        return executors.ray(todo, str(run_dir), workers, address)
    raise ValueError(f"unknown executor {executor!r}; known: {', '.join(executors.EXECUTORS)}")


def run(
    plan: Plan,
    out: Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    console: Console | None = None,
) -> RunSummary:
    """Run (or resume) every job of ``plan`` not yet done; store each result as it arrives."""
    if executor not in executors.EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; known: {', '.join(executors.EXECUTORS)}")
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"--workers must be at least 1; got {workers}")
    run_dir, store = prepare(plan, out)
    summary = RunSummary(run_dir)
    try:
        status = store.status()
        todo = [j for j in plan.jobs if status.get(j.job_id) != "done"]
        summary.skipped = [j.job_id for j in plan.jobs if status.get(j.job_id) == "done"]
        total_steps = sum(j.steps for j in todo)
        console = console or Console(stderr=True)
        show = console.is_terminal
        progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA {task.fields[eta]}"),
            console=console,
            disable=not show,
        )
        start, steps_done = time.perf_counter(), 0
        with progress:
            task = progress.add_task(f"{plan.suite} jobs", total=len(todo), rate="", eta="?")
            for job_id, outcome in _outcomes(plan, todo, run_dir, executor, min(workers, max(1, len(todo))), address):
                if outcome["ok"]:
                    store.record_result(outcome["result"])
                    summary.done.append(job_id)
                    steps_done += outcome["result"]["steps"]
                else:
                    store.record_failure(job_id, outcome["error"])
                    summary.failed[job_id] = outcome["error"]
                elapsed = time.perf_counter() - start
                rate = steps_done / elapsed if elapsed > 0 else 0.0
                remaining = max(total_steps - steps_done, 0)
                eta = f"{remaining / rate / 60:.0f} min" if rate > 0 else "?"
                progress.update(task, advance=1, rate=f"{rate:.0f} steps/s", eta=eta)
                if not show:
                    mark = "done" if outcome["ok"] else "FAILED"
                    console.print(
                        f"[{len(summary.done) + len(summary.failed)}/{len(todo)}] {job_id} {mark}", highlight=False
                    )
    finally:
        store.close()
    return summary
