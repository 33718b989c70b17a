"""capbench harness: suites, jobs, results, scores, reports, leaderboards, traces.

The Python API is two functions, what ``bench run`` and ``bench report --json`` do (and :func:`run_plan`,
the step after resolving a suite that both ``bench run`` and :func:`run_suite` take) (docs/harness.md,
"From Python"); everything they need is imported when they are called, so ``import bench`` stays light::

    import bench

    summary = bench.run_suite("smoke", domains=["nchain"], agents=["clac", "sac"], seeds=1, out="runs")
    scores = bench.report(summary.run_dir)["scores"]["deterministic"]["nchain"]["clac"]["extreme"]
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import Console

    from bench.plan.job import Plan
    from bench.run.runner import RunSummary

__all__ = ["report", "run_plan", "run_suite"]


def run_suite(
    suite: str = "quick",
    *,
    out: str | Path = "runs",
    scale: float = 1.0,
    seeds: int | None = None,
    first_seed: int = 0,
    agents: Sequence[str] | None = None,
    domains: Sequence[str] | None = None,
    eval_episodes: int | None = None,
    trace: int | None = None,
    trainer: str | None = None,
    precision: str | None = None,
    device: str = "cpu",
    members_per_job: int | None = None,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    job_timeout: float | None = None,
    log: Sequence[str] = (),
) -> RunSummary:
    """Train and evaluate every agent of ``suite`` (a shipped name or a TOML path) on every split, as ``bench run``
    does with the same options, resuming a run that started before; then write its ``report.md`` and figures.
    Returns its summary: ``run_dir``, the job ids ``done`` now, ``skipped`` (done before) and ``failed`` (with
    their errors). ``precision`` ``None``: the population trainer's default (fp32). A bad option raises ``ValueError``
    naming it, before any work."""
    from bench.plan.job import DEFAULT_PRECISION
    from bench.plan.suite import load_suite, resolve

    plan = resolve(
        load_suite(str(suite)),
        scale=scale,
        seeds=seeds,
        agents=None if agents is None else list(agents),
        domain_ids=None if domains is None else list(domains),
        trace=trace,
        trainer=trainer,
        precision=DEFAULT_PRECISION if precision is None else precision,
        device=device,
        members_per_job=members_per_job,
        eval_episodes=eval_episodes,
        first_seed=first_seed,
    )
    return run_plan(plan, out, executor=executor, workers=workers, address=address, job_timeout=job_timeout, log=log)


def run_plan(
    plan: Plan,
    out: str | Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    job_timeout: float | None = None,
    console: Console | None = None,
    log: Sequence[str] = (),
) -> RunSummary:
    """Run (or resume) a resolved plan under ``out`` and write its report: what :func:`run_suite` and ``bench run``
    do once the suite is resolved. A file that cannot be written (a full disk, a vanished folder) is a
    ``ValueError`` saying that every finished job is kept and the same call continues."""
    import sqlite3

    from bench.results import report as reports
    from bench.run import runner

    try:
        summary = runner.run(
            plan,
            Path(out),
            executor=executor,
            workers=workers,
            address=address,
            console=console,
            job_timeout=job_timeout,
            logs=log,
        )
        reports.write_report(summary.run_dir)
    except (OSError, sqlite3.OperationalError) as err:
        raise ValueError(
            f"could not write the run's files under {str(out)!r}: {err}. Every job already stored is kept; "
            "free space (or fix the folder) and rerun the same command to continue."
        ) from None
    return summary


def report(run_dir: str | Path) -> dict[str, Any]:
    """Write a run's ``report.md`` and figures and return its scores, as ``bench report RUN --json`` prints them:
    ``{"schema": 2, "scores": {mode: {domain: {agent: {split: {"mean", "std", "iqm", ...}}}}}, ...}``."""
    from bench.results import report as reports

    return reports.write_report(Path(run_dir))
