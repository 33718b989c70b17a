"""``bench trace``: a run's rerun recordings listed or opened, its worst episodes traced, two splits side by side."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from bench.cli.output import console as _console


def trace_command(
    run_dir: Annotated[
        Path,
        typer.Argument(
            help="A run directory, or (with --worst or --compare) a leaderboard entry: its .json or BOARD/NAME, "
            "whose policies are re-run through a run directory made from it under --out."
        ),
    ],
    job: Annotated[str | None, typer.Option("--job", help="A job id (see the list).")] = None,
    split: Annotated[
        str | None,
        typer.Option("--split", help="train, random, extreme (a job's recording holding it), or training."),
    ] = None,
    open_viewer: Annotated[bool, typer.Option("--open", help="Open the recording in the rerun viewer.")] = False,
    worst: Annotated[
        int | None,
        typer.Option("--worst", help="The N lowest-return evaluation episodes (traced now if they were not).", min=1),
    ] = None,
    mode: Annotated[str, typer.Option("--mode", help="With --worst: deterministic or stochastic.")] = "deterministic",
    agent: Annotated[str | None, typer.Option("--agent", help="With --worst: only this agent's episodes.")] = None,
    domain: Annotated[str | None, typer.Option("--domain", help="With --worst: only this domain's episodes.")] = None,
    compare: Annotated[
        str | None,
        typer.Option(
            "--compare",
            help="Two splits, e.g. train,extreme: one recording of one job's worst episodes on each, side by side "
            "(--worst N of each, default 3; the job with the lowest episode on the second split unless --job).",
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="For an entry: the parent folder of the run directory made from it.")
    ] = Path("runs"),
) -> None:
    """List a run's rerun recordings, or open one (--job J --split S --open); --worst N finds the N lowest
    evaluation episodes (of --split, --agent, --domain, --mode) and traces those not traced yet; --compare A,B
    puts one job's worst episodes on two splits side by side in one recording."""
    from bench.results import report

    if not run_dir.is_dir() and (compare is not None or worst is not None):  # an entry's policies, re-run
        from bench.boards import schema, submission

        run_dir = submission.materialise(schema.find_entry(run_dir), out)
        _console(stderr=True).print(f"tracing the entry's episodes in {run_dir}", soft_wrap=True)
    if compare is not None:
        files = [_trace_compare(run_dir, compare, worst or 3, mode, agent, domain, job)]
        if open_viewer:
            _open(files)
        return
    if worst is not None:
        files = _trace_worst(run_dir, worst, split, mode, agent, domain, job)
        if open_viewer:
            _open(files)
        return
    listing = report.trace_listing(run_dir)
    if not listing:
        raise ValueError(f"{str(run_dir)!r} has no traces; run it with `bench run ... --trace 1`")
    chosen = [t for t in listing if (job is None or t["job_id"] == job) and (split is None or split in t["splits"])]
    if open_viewer and split is None:  # a job's evaluation recording, not its training one
        chosen = [t for t in chosen if t["split"] != "training"]
    if (job or split) and not chosen:
        jobs = sorted({t["job_id"] for t in listing})
        raise ValueError(f"no trace for job {job!r} split {split!r}; jobs with traces: {', '.join(jobs)}")
    if not open_viewer:
        table = Table(title=f"traces of {run_dir}", title_justify="left")
        for column in ("job", "split", "episode returns", "size", "file"):
            table.add_column(column)
        for t in chosen:
            returns = ", ".join(f"{r:.1f}" for r in t["returns"]) or "-"
            table.add_row(t["job_id"], t["split"], returns, f"{t['bytes'] / 1024:.0f} KiB", t["file"])
        _console().print(table)
        return
    if len(chosen) != 1:
        raise ValueError("--open needs one recording: give --job (and --split training for its training curve)")
    _open([Path(run_dir) / chosen[0]["file"]])


def _open(paths: list[Path]) -> None:
    """Open recordings in the rerun viewer, or say how to where there is no display."""
    import os
    import subprocess

    shown = " ".join(str(p) for p in paths)
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        subprocess.Popen([sys.executable, "-m", "rerun", *map(str, paths)])
        _console().print(f"opening {shown} in the rerun viewer", soft_wrap=True)
    else:
        _console().print(f"no display here; open them on a machine with one:\n  rerun {shown}", soft_wrap=True)


def _trace_worst(
    run_dir: Path, n: int, split: str | None, mode: str, agent: str | None, domain: str | None, job: str | None
) -> list[Path]:
    """The ``n`` lowest scored evaluation episodes that match, each with a recording (made now if missing)."""
    from bench.results import review

    found = review.worst(run_dir, n, split, mode, agent, domain, job)
    table = Table(title=f"the {len(found)} lowest {mode} episodes of {run_dir}", title_justify="left")
    for column in ("job", "split", "draw", "return", "factors", "recording"):
        table.add_column(column)
    for r in found:
        recording = f"{r['path']} {r['note']}"
        table.add_row(r["job"], r["split"], str(r["draw"]), f"{r['return']:.2f}", r["factors"], recording)
    _console().print(table)
    return [r["path"] for r in found]


def _trace_compare(
    run_dir: Path, compare: str, n: int, mode: str, agent: str | None, domain: str | None, job: str | None
) -> Path:
    """One job's worst episodes on two splits in one recording (:func:`bench.results.review.compare`)."""
    from bench.results import review

    path, job, found = review.compare(run_dir, compare, n, mode, agent, domain, job)
    splits = " and ".join(dict.fromkeys(r["split"] for r in found))
    table = Table(title=f"{job}: its {n} lowest {mode} episodes on {splits}", title_justify="left")
    for column in ("split", "#", "draw", "return", "factors", "traced now"):
        table.add_column(column)
    for r in found:
        again = "the stored return" if r["same"] else f"return {r['again']}, not the stored one"
        table.add_row(r["split"], str(r["k"]), str(r["draw"]), f"{r['return']:.2f}", r["factors"], again)
    _console().print(table)
    _console().print(f"wrote {path}", soft_wrap=True)
    return path
