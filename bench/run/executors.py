"""Executors: run jobs somewhere, yield ``(job_id, outcome)`` as each finishes.

``local``: a process pool on this machine, one torch thread per worker. ``ray``: Ray tasks of
one CPU each on a local or existing cluster (``capbench[ray]``; for a multi-node cluster the
run directory must be on a filesystem every node sees, as workers write checkpoints there).
Either way a job's outcome is plain data: ``{"ok": True, "result": ...}`` or
``{"ok": False, "error": traceback}``; a failing job never stops the others.

Local workers watch their driver: when it is gone (killed, even with ``kill -9``) they exit
within about a second instead of training on for nobody. ``job_timeout`` ends a job that runs
longer than that many seconds as a failure naming the limit: an alarm raises in the job
(:class:`JobTimeout`), and if the job is stuck where Python cannot interrupt it, a local
worker ends its own process after a grace period (the pool then reports its jobs as failed;
rerunning continues them from their checkpoints). Ray tasks get the alarm only; a Ray cluster
started by the driver is shut down by Ray's own reaper when the driver dies.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from bench.plan.job import Job, PopulationJob

EXECUTORS = ("local", "ray")
Outcome = dict[str, Any]


HARD_GRACE_S = 60.0  # after the alarm, how long a stuck job may take to stop before its process ends
WATCH_INTERVAL_S = 0.5


class JobTimeout(BaseException):
    """A job ran past ``--job-timeout`` (a BaseException: an agent's ``except Exception`` cannot swallow it)."""


def _raise_timeout(signum: int, frame: Any) -> None:
    raise JobTimeout


def run_job_safely(
    job_data: dict[str, Any], run_dir: str, job_timeout: float | None = None, logs: Sequence[str] = ()
) -> Outcome:
    """Run one job; any exception comes back as its traceback instead of killing the pool."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:  # the worker's imports (torch, SB3, the engines) are not the job's time
        from bench.worker.jobs import run_job, run_population
    except Exception:
        return {"ok": False, "error": traceback.format_exc()}

    deadline = None
    if job_timeout is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGALRM, _raise_timeout)
        signal.setitimer(signal.ITIMER_REAL, job_timeout)
        deadline = time.monotonic() + job_timeout + HARD_GRACE_S
        _hard_deadline[0] = deadline
    try:
        entry = run_population if "members" in job_data else run_job
        return {"ok": True, "result": entry(job_data, run_dir, logs)}
    except JobTimeout:
        return {
            "ok": False,
            "error": f"the job ran longer than --job-timeout {job_timeout:g} s and was stopped; its checkpoints "
            "are kept, so a rerun with a longer limit (or none) continues it",
        }
    except Exception:
        return {"ok": False, "error": traceback.format_exc()}
    finally:
        if deadline is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
        _hard_deadline[0] = None


_hard_deadline: list[float | None] = [None]


def _watch(driver: int) -> None:
    """In a local worker: exit when the driver is gone, or when a timed-out job would not stop."""
    while True:
        time.sleep(WATCH_INTERVAL_S)
        deadline = _hard_deadline[0]
        if os.getppid() != driver or (deadline is not None and time.monotonic() > deadline):
            os._exit(1)


def _start_watch(driver: int) -> None:
    threading.Thread(target=_watch, args=(driver,), daemon=True, name="capbench-watch-driver").start()


#: seconds between the ``(None, None)`` an executor yields while no job finishes, for the driver's live lines
TICK_S = 2.0


def local(
    jobs: Sequence[Job | PopulationJob],
    run_dir: str,
    workers: int,
    job_timeout: float | None = None,
    logs: Sequence[str] = (),
) -> Iterator[tuple[str, Outcome] | tuple[None, None]]:
    """Each job's ``(job_id, outcome)`` as it finishes, on a pool of ``workers`` processes; ``(None, None)`` every
    :data:`TICK_S` seconds in which none does."""
    # spawn, not fork: PyBullet clients and torch threads do not survive a fork cleanly
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_start_watch, initargs=(os.getpid(),)
    ) as pool:
        pending = {pool.submit(run_job_safely, job.to_dict(), run_dir, job_timeout, logs): job.job_id for job in jobs}
        while pending:
            done, _ = wait(pending, timeout=TICK_S, return_when=FIRST_COMPLETED)
            if not done:
                yield None, None
            for future in done:
                job_id = pending.pop(future)
                try:
                    yield job_id, future.result()
                except BrokenProcessPool:
                    yield (
                        job_id,
                        {
                            "ok": False,
                            "error": (
                                "the worker process died (out of memory, killed, or stuck past --job-timeout); "
                                "rerun to continue the job from its last checkpoint"
                            ),
                        },
                    )


RAY_CONNECT_TIMEOUT_S = 10.0
RAY_RETRIES = 3  # times a job lost with its node or worker is started again elsewhere


def check_ray_address(address: str | None, timeout: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Refuse a ``host:port`` (or ``ray://host:port``) Ray address nothing answers on within ``timeout`` seconds.

    Ray's own connection attempts retry for minutes; this fails in seconds with a message saying what
    to do. ``auto`` (and no address: a local cluster) is left to Ray.
    """
    if not address or address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"--address {address!r}: give host:port (e.g. 10.0.0.5:6379), ray://host:port or auto")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ValueError(
            f"--address {address!r}: no Ray cluster answers there ({err.strerror or err}; waited up to {timeout:g} s); "
            "start one (`ray start --head` on that machine) or check the address, then rerun"
        ) from None


def ray(
    jobs: Sequence[Job | PopulationJob],
    run_dir: str,
    workers: int,
    address: str | None = None,
    job_timeout: float | None = None,
    logs: Sequence[str] = (),
) -> Iterator[tuple[str, Outcome] | tuple[None, None]]:
    """As :func:`local`, on a Ray cluster (one started here unless ``address`` names one)."""
    try:
        import ray as ray_lib
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'capbench[ray]'") from None
    started_here = not ray_lib.is_initialized()
    if started_here:
        check_ray_address(address)
        try:
            if address:
                ray_lib.init(address=address, log_to_driver=False)
            else:
                ray_lib.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        except ConnectionError as err:  # e.g. `auto` with no cluster running
            raise ValueError(f"--executor ray: cannot start or join a Ray cluster: {err}") from None
    try:
        # a node or worker lost mid-job (not an error of the job's own: run_job_safely returns those) is retried
        # on another node, where the job resumes from its last checkpoint in the run directory
        task = ray_lib.remote(num_cpus=1, max_retries=RAY_RETRIES)(run_job_safely)
        pending = {task.remote(job.to_dict(), run_dir, job_timeout, logs): job.job_id for job in jobs}
        while pending:
            done, _ = ray_lib.wait(list(pending), num_returns=1, timeout=TICK_S)
            if not done:
                yield None, None
            for ref in done:
                job_id = pending.pop(ref)
                try:
                    yield job_id, ray_lib.get(ref)
                except Exception as err:  # the worker or its node died more often than retried: Ray says so on get
                    yield (
                        job_id,
                        {
                            "ok": False,
                            "error": (
                                f"the Ray worker or node running it was lost {RAY_RETRIES + 1} times "
                                f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}); rerun to "
                                "continue the job from its last checkpoint"
                            ),
                        },
                    )
    finally:
        if started_here:
            ray_lib.shutdown()
