"""Executors: run jobs somewhere, yield ``(job_id, outcome)`` as each finishes.

``local``: a process pool on this machine, one torch thread per worker. ``ray``: Ray tasks of
one CPU each on a local or existing cluster (``capbench[ray]``; for a multi-node cluster the
run directory must be on a filesystem every node sees, as workers write checkpoints there).
Either way a job's outcome is plain data: ``{"ok": True, "result": ...}`` or
``{"ok": False, "error": traceback}``; a failing job never stops the others.
"""

from __future__ import annotations

import multiprocessing
import os
import traceback
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from bench.suite import Job

EXECUTORS = ("local", "ray")
Outcome = dict[str, Any]


def run_job_safely(job_data: dict[str, Any], run_dir: str) -> Outcome:
    """Run one job; any exception comes back as its traceback instead of killing the pool."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        from bench.jobs import run_job

        return {"ok": True, "result": run_job(job_data, run_dir)}
    except Exception:
        return {"ok": False, "error": traceback.format_exc()}


def local(jobs: Sequence[Job], run_dir: str, workers: int) -> Iterator[tuple[str, Outcome]]:
    # spawn, not fork: PyBullet clients and torch threads do not survive a fork cleanly
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(run_job_safely, job.to_dict(), run_dir): job.job_id for job in jobs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                job_id = pending.pop(future)
                try:
                    yield job_id, future.result()
                except BrokenProcessPool:
                    yield job_id, {"ok": False, "error": "the worker process died (out of memory or killed)"}


def ray(jobs: Sequence[Job], run_dir: str, workers: int, address: str | None = None) -> Iterator[tuple[str, Outcome]]:
    try:
        import ray as ray_lib
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'capbench[ray]'") from None
    started_here = not ray_lib.is_initialized()
    if started_here:
        if address:
            ray_lib.init(address=address, log_to_driver=False)
        else:
            ray_lib.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        task = ray_lib.remote(num_cpus=1)(run_job_safely)
        pending = {task.remote(job.to_dict(), run_dir): job.job_id for job in jobs}
        while pending:
            done, _ = ray_lib.wait(list(pending), num_returns=1)
            for ref in done:
                job_id = pending.pop(ref)
                try:
                    yield job_id, ray_lib.get(ref)
                except Exception:  # the worker died: Ray reports it on get
                    yield job_id, {"ok": False, "error": traceback.format_exc()}
    finally:
        if started_here:
            ray_lib.shutdown()
