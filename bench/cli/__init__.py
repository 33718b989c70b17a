"""The ``bench`` command line."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

import domains
from bench.cli.output import console as _console
from bench.cli.trace import trace_command
from bench.plan.job import DEFAULT_PRECISION
from domains.splits import union_text

if TYPE_CHECKING:  # the stages load when a command needs them (a start-up cost: see docs/architecture.md)
    from bench.plan.job import Plan
    from bench.run.runner import RunSummary

app = typer.Typer(
    name="bench",
    help="capbench: generalisation of continuous-control agents under physical-parameter shift.",
    no_args_is_help=True,
    add_completion=False,
)


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1; got {workers}")


def strict_json(value: object) -> str:
    """``value`` as strict JSON (RFC 8259, what ``JSON.parse``, jq and pandas read): every NaN or infinity is written
    as ``null``. A null breaking point lies beyond the swept range on its side; a null estimate or interval has no
    value (a ratio to a nominal return that is not positive, a score of no episodes)."""

    def finite(v: object) -> object:
        if isinstance(v, dict):
            return {k: finite(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [finite(x) for x in v]
        if isinstance(v, float) and not math.isfinite(v):  # numpy's float64 is a float
            return None
        return v

    return json.dumps(finite(value), indent=2, allow_nan=False)


def _fmt(value: float | list[float]) -> str:
    """A nominal: a number, ``N x v`` for N equal values, else the first ones (a mass first, then its inertia)."""
    if isinstance(value, list) and len(value) == 1:
        value = value[0]
    if isinstance(value, list):
        if len(set(value)) == 1:
            return f"{len(value)} x {value[0]:g}"
        shown = ", ".join(f"{v:g}" for v in value[:2])
        return f"{shown}{', ...' if len(value) > 2 else ''} ({len(value)} values)"
    return f"{value:g}"


def _version(value: bool) -> None:
    if value:
        from importlib import metadata

        typer.echo(f"capbench {metadata.version('capbench')} (Python {sys.version.split()[0]})")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print capbench's version and exit.")
    ] = False,
) -> None:
    """capbench: generalisation of continuous-control agents under physical-parameter shift."""


@app.command("domains")
def domains_command(
    domain_id: Annotated[str | None, typer.Argument(help="Show only this domain.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
    suite: Annotated[
        str | None,
        typer.Option("--suite", help="Show a suite's domains with the splits it evaluates and trains on."),
    ] = None,
) -> None:
    """Every domain, its parameters (nominal read from the engine, the field it scales) and its splits."""
    from bench.plan.suite import suite_splits

    ids = [domain_id] if domain_id is not None else domains.list_domains()
    trains_on: dict[str, str] = {}
    if suite is not None:
        ids, trains_on, splits = suite_splits(suite, domain_id)
    described = {d: domains.describe(d) for d in ids}
    if suite is not None:
        for d in ids:
            described[d]["splits"] = splits[d]
    if as_json:
        out = {
            d: {
                "params": {n: {"nominal": p["nominal"], "field": p["field"]} for n, p in desc["params"].items()},
                "splits": desc["splits"],
                "revision": desc["revision"],
                **({"trains_on": trains_on[d]} if d in trains_on else {}),
                **({"unavailable": desc["unavailable"]} if desc["unavailable"] else {}),
            }
            for d, desc in described.items()
        }
        typer.echo(strict_json(out))
        return
    console = _console()
    for d, desc in described.items():
        trains = f"; trains on {trains_on[d]}" if d in trains_on else ""
        revised = f", revision {desc['revision']}" if desc["revision"] != 1 else ""
        table = Table(title=f"{d}  ({desc['engine']}: {desc['wraps']}{revised}{trains})", title_justify="left")
        table.add_column("parameter")
        table.add_column("nominal")
        table.add_column("engine field")
        for split in desc["splits"]:
            table.add_column(split)
        for name, p in desc["params"].items():
            table.add_row(
                name,
                "n/a" if p["nominal"] is None else _fmt(p["nominal"]),
                p["field"],
                *(union_text(desc["splits"][s][name]) if name in desc["splits"][s] else "-" for s in desc["splits"]),
            )
        console.print(table)
        if desc["unavailable"]:
            console.print(Text("unavailable here:", style="yellow"), desc["unavailable"], soft_wrap=True)
    console.print("Split values are factors of each engine's nominal (1.0 = as shipped).")


def _split_list(value: str | None, option: str) -> list[str] | None:
    """The names of a comma-separated option, or None if it was not given; one given empty is an error."""
    if value is None:
        return None
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise ValueError(f"{option} {value!r} names nothing; give comma-separated names, or leave it out for all")
    return names


@app.command("suites")
def suites_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
    examples: Annotated[
        bool, typer.Option("--examples", help="The example suites instead, with the file each one is.")
    ] = False,
) -> None:
    """The suites shipped with capbench: their domains, agents, budgets and seeds (--examples: the examples)."""
    from bench.plan.suite import example_suites, list_suites, load_suite

    described = {}
    names = {f"examples/suites/{n}.toml": str(p) for n, p in example_suites().items()} if examples else None
    for name in names or list_suites():
        suite = load_suite(name)
        described[name] = {
            **({"file": names[name]} if names else {}),
            "description": suite.description,
            "agents": list(suite.agents),
            "domains": {
                d: {
                    "steps": p.steps,
                    "seeds": p.seeds or suite.seeds,
                    "eval_episodes": p.eval_episodes,
                    "splits": p.splits,
                }
                for d, p in suite.domains.items()
            },
        }
    if as_json:
        typer.echo(strict_json(described))
        return
    title = (
        "example suites (bench run --suite examples/suites/NAME.toml, from any folder; copy one to make your own)"
        if examples
        else "suites (bench run --suite NAME, or a path to your own TOML; bench suites --examples)"
    )
    table = Table(title=title, title_justify="left")
    for column in ("suite", "domains: steps x seeds", "agents", "description"):
        table.add_column(column, overflow="fold")  # a narrow terminal wraps a name, never clips it
    for name, d in described.items():
        plan = "\n".join(f"{dom}: {p['steps']:,} x {p['seeds']}" for dom, p in d["domains"].items())
        table.add_row(name, plan, ", ".join(d["agents"]), d["description"])
    _console().print(table)


EvalEpisodesOption = Annotated[
    int | None,
    typer.Option(
        "--eval-episodes",
        help="Draws per split for every domain instead of the suite's (a shorter try-out; part of the run's "
        "identity, so not the suite's protocol).",
    ),
]
LogOption = Annotated[
    list[str] | None,
    typer.Option(
        "--log",
        help="Also write training to: tensorboard (event files under RUN/tensorboard; "
        "pip install 'capbench[tensorboard]'). Not part of the run's identity.",
    ),
]
RecalibrateOption = Annotated[
    bool,
    typer.Option(
        "--recalibrate", help="With --dry-run: measure this machine's speeds again instead of using its cached ones."
    ),
]


@app.command("run")
def run_command(
    suite: Annotated[
        str, typer.Option("--suite", help="A shipped suite (bench suites) or a path to a TOML file.")
    ] = "quick",
    scale: Annotated[float, typer.Option("--scale", help="Multiply every training budget.")] = 1.0,
    seeds: Annotated[int | None, typer.Option("--seeds", help="Seeds per domain (overrides the suite).")] = None,
    first_seed: Annotated[
        int, typer.Option("--first-seed", help="Number the seeds from N (more seeds of a protocol run before).")
    ] = 0,
    agents: Annotated[str | None, typer.Option("--agents", help="Comma-separated agents, or module:callable.")] = None,
    domain_ids: Annotated[str | None, typer.Option("--domains", help="Comma-separated domains of the suite.")] = None,
    executor: Annotated[str, typer.Option("--executor", help="local (process pool) or ray.")] = "local",
    workers: Annotated[int | None, typer.Option("--workers", help="Parallel jobs (default: the core count).")] = None,
    address: Annotated[str | None, typer.Option("--address", help="Ray cluster address (default: start one).")] = None,
    out: Annotated[Path, typer.Option("--out", help="Parent folder of run directories.")] = Path("runs"),
    trace: Annotated[
        int | None, typer.Option("--trace", help="Record N evaluation episodes per job and split to rerun.")
    ] = None,
    job_timeout: Annotated[
        float | None,
        typer.Option("--job-timeout", help="End a job running longer than this many seconds, as a failure."),
    ] = None,
    trainer: Annotated[
        str | None,
        typer.Option(
            "--trainer",
            help="population (a RegularisedSAC agent's seeds trained together) or sb3 (one process per job). "
            "Default: population for the built-ins and RegularisedSAC plug-ins, sb3 for other agents.",
        ),
    ] = None,
    precision: Annotated[
        str, typer.Option("--precision", help="Population trainer: fp32 (exact) or bf16 (autocast matmuls).")
    ] = DEFAULT_PRECISION,
    device: Annotated[str, typer.Option("--device", help="Population trainer: cpu, cuda or cuda:N.")] = "cpu",
    members_per_job: Annotated[
        int | None,
        typer.Option("--members-per-job", help="Population trainer: at most N seeds per population (default: all)."),
    ] = None,
    eval_episodes: EvalEpisodesOption = None,
    log: LogOption = None,
    dry_run: Annotated[
        bool,
        typer.Option("--dry-run", help="Print the jobs, steps, memory and estimated wall time; train nothing."),
    ] = False,
    recalibrate: RecalibrateOption = False,
) -> None:
    """Train and evaluate every agent on every split of a suite; resume it if it ran before."""
    import bench
    from bench.plan.suite import load_suite, resolve
    from bench.run import runner

    _check_workers(workers)  # before anything else: --dry-run once took --workers 0
    plan = resolve(
        load_suite(suite),
        scale=scale,
        seeds=seeds,
        agents=_split_list(agents, "--agents"),
        domain_ids=_split_list(domain_ids, "--domains"),
        trace=trace,
        trainer=trainer,
        precision=precision,
        device=device,
        members_per_job=members_per_job,
        eval_episodes=eval_episodes,
        first_seed=first_seed,
    )
    if dry_run:
        return _dry_run(plan, workers, out, recalibrate)  # trains nothing
    console = _console(stderr=True)
    if plan.training["precision"] == "bf16" and plan.device == "cpu":
        runner.emulated_bf16_note(console)
    summary = bench.run_plan(
        plan,
        out,
        executor=executor,
        workers=workers,
        address=address,
        job_timeout=job_timeout,
        console=console,
        log=log or (),
    )
    _print_summary(plan.suite, summary, console)
    if summary.failed:
        raise typer.Exit(1)


def _dry_run(plan: Plan, workers: int | None, out: Path, recalibrate: bool = False) -> None:
    """``--dry-run``: the plan checked as a run would check it, then its jobs, memory and estimated time."""
    from bench.plan.suite import check_plan
    from bench.run import estimate

    check_plan(plan)  # the estimate is of a run that would start: the same checks first
    estimate.print_estimate(plan, workers, _console(), out, recalibrate)


def _print_summary(suite: str, summary: RunSummary, console: Console) -> None:
    """What a run did (jobs run, already done, failed, the report) and the last line of each failure."""
    console.print(
        f"{suite}: {len(summary.done)} jobs run, {len(summary.skipped)} already done, "
        f"{len(summary.failed)} failed. Report: {summary.run_dir / 'report.md'}",
        soft_wrap=True,
    )
    if summary.failed:
        for job_id, error in summary.failed.items():
            last = error.strip().splitlines()[-1] if error.strip() else "unknown error"
            console.print(Text("failed", style="red"), f"{job_id}: {last}", soft_wrap=True)
        console.print(
            "The tracebacks are in the store (jobs.error). Rerun the same command to retry the failed jobs.",
            soft_wrap=True,
        )


@app.command("report")
def report_command(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (runs/<suite>-<hash>).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the scores as JSON.")] = False,
    csv: Annotated[
        Path | None, typer.Option("--csv", help="Also export the evaluation episodes to this CSV file.")
    ] = None,
    scores_csv: Annotated[
        Path | None,
        typer.Option("--scores-csv", help="Also export every cell's scores (mean ... worst, CVaR 10%) to this CSV."),
    ] = None,
    sweep_csv: Annotated[
        Path | None, typer.Option("--sweep-csv", help="Also export every sweep point's score to this CSV.")
    ] = None,
) -> None:
    """Write report.md and figures/ for a run; --json prints {"schema": 2, "scores": {mode: {domain: {agent: {split:
    scores}}}}} (and the paper's claims where the suite has them)."""
    from bench.results import report

    scores = report.write_report(run_dir)
    if (warning := report.unfinished(report.job_status(run_dir))) is not None:
        _console(stderr=True).print(Text("note:", style="yellow"), f"{warning}.", soft_wrap=True)
    if csv is not None:
        report.export_csv(run_dir, csv)
    if scores_csv is not None:
        report.export_scores_csv(run_dir, scores_csv)
    if sweep_csv is not None:
        report.export_sweep_csv(run_dir, sweep_csv)
    if as_json:
        typer.echo(strict_json(scores))
    else:
        _console().print(f"wrote {run_dir / 'report.md'} and {run_dir / 'figures'}")


@app.command("sweep")
def sweep_command(
    run_dir: Annotated[
        Path,
        typer.Argument(
            help="A finished run directory (its policies/ are swept), or a leaderboard entry: its .json or BOARD/NAME "
            "(quick/sac: ./leaderboards, then the boards capbench ships)."
        ),
    ],
    param: Annotated[
        list[str],
        typer.Option("--param", help="PARAM=LO:HI:N (N factors from LO to HI) or PARAM=A,B,C; repeat for more."),
    ],
    grid: Annotated[bool, typer.Option("--grid", help="Sweep the two --param together on a 2-D grid.")] = False,
    episodes: Annotated[int, typer.Option("--episodes", help="Episodes per point, seed and mode.")] = 5,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Worker processes (default: the core count).")
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="For an entry: the parent folder of the run directory made from it.")
    ] = Path("runs"),
) -> None:
    """Evaluate a run's final policies over a grid of factors, no training: one parameter at a time (the
    others nominal) or two on a grid (--grid), in the run's evaluation modes; resumable, results in the
    run's store; then rewrite report.md with the curves, heatmaps and breaking points."""
    from bench.boards import schema, submission
    from bench.results import report, sweep

    _check_workers(workers)
    axes = [sweep.parse_axis(p) for p in param]
    if not run_dir.is_dir():  # a board's entry: swept through a run directory made from it
        run_dir = submission.materialise(schema.find_entry(run_dir), out)
        _console(stderr=True).print(f"sweeping the entry as {run_dir}", soft_wrap=True)
    summary = sweep.sweep(run_dir, axes, grid=grid, episodes=episodes, workers=workers)
    report.write_report(run_dir)
    console = _console(stderr=True)
    failed = f", {summary.failed} failed (not scored)" if summary.failed else ""
    console.print(
        f"sweep: {summary.episodes_run} episodes run in {summary.wall_s:.0f} s{failed}; "
        f"{summary.episodes_stored} stored in all. Report: {run_dir / 'report.md'}",
        soft_wrap=True,
    )


@app.command("reevaluate")
def reevaluate_command(
    entries: Annotated[
        list[Path],
        typer.Argument(help="Leaderboard entries that carry their policies: .json files, or BOARD/NAME (paper/sac)."),
    ],
    out: Annotated[Path, typer.Option("--out", help="The parent folder of the run directories made.")] = Path("runs"),
    workers: Annotated[int, typer.Option("--workers", help="Worker processes.")] = 1,
) -> None:
    """Evaluate entries' kept policies anew under their suite's current protocol version (no training): one
    resumable run directory per entry, which `bench submit` turns into a new entry."""
    from bench.boards import reevaluate, schema

    console = _console(stderr=True)
    entries = [schema.find_entry(e) for e in entries]  # every name checked before any work starts

    def progress(done: int, total: int, episodes: int, elapsed: float, ran: int) -> None:
        left = (total - done) * elapsed / ran if ran else 0.0
        console.print(
            f"  {done}/{total} tasks, {episodes} episodes in {elapsed:.0f} s ({episodes / max(elapsed, 1e-9):.1f}/s); "
            f"about {left / 60:.0f} min left",
            soft_wrap=True,
        )

    for entry in entries:
        summary = reevaluate.reevaluate(entry, out, workers=workers, progress=progress)
        state = "finished" if summary.finished else "unfinished: rerun the same command"
        console.print(
            f"{entry}: {summary.ran} of {summary.tasks} tasks run ({summary.episodes} episodes, "
            f"{summary.wall_s:.0f} s); {state}; run directory {summary.run_dir}",
            soft_wrap=True,
        )


@app.command("compare")
def compare_command(
    a: Annotated[
        str,
        typer.Argument(
            help="A run directory, a board (its folder or name, optionally #trainer,precision), or one entry "
            "(BOARD/NAME or its .json)."
        ),
    ],
    b: Annotated[str, typer.Argument(help="The other side, of the same protocol.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the comparison as JSON.")] = False,
) -> None:
    """Two results of one protocol seed by seed: paired differences with CIs, failed seeds, claim verdicts."""
    from bench.boards import compare

    result = compare.compare(compare.load_side(a), compare.load_side(b))
    if not result["rows"]:
        only = "; ".join(f"only in {u['only_in']}: {compare.unpaired_text(u)}" for u in result["unpaired"][:6])
        raise ValueError(f"{a!r} (A) and {b!r} (B) have no domain, agent and split in common to compare ({only})")
    typer.echo(strict_json(result) if as_json else compare.markdown(result))


@app.command("carry")
def carry_command(
    run_dir: Annotated[Path, typer.Argument(help="A run directory, finished or not (or a carried copy of one).")],
    dest: Annotated[Path, typer.Argument(help="Where to put the copy: DEST/<suite>-<hash>/.")],
) -> None:
    """Copy a run's finished jobs (store, suite, policies; no checkpoints) to DEST, to resume on another machine.

    Safe while the run trains: the store is copied as of one moment. `bench run ... --out DEST` there
    skips the carried jobs and trains the rest from their start.
    """
    from bench.run import carry

    target, manifest = carry.carry(run_dir, dest)
    size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file())
    _console().print(
        f"carried {manifest['jobs_done']} of {manifest['jobs']} jobs of {manifest['run']} to {target} "
        f"({size / 2**20:.1f} MB); resume with `bench run` and the run's own options, `--out {dest}`",
        soft_wrap=True,
    )


@app.command("submit")
def submit_command(
    run_dir: Annotated[Path, typer.Argument(help="A finished run directory.")],
    name: Annotated[str, typer.Option("--name", help="The entry's name (its file name on the board).")],
    agent: Annotated[str | None, typer.Option("--agent", help="Which agent of the run (if it has several).")] = None,
    description: Annotated[str, typer.Option("--description", help="One line about the agent.")] = "",
    machine: Annotated[str | None, typer.Option("--machine", help="Where it ran (default: host and cores).")] = None,
    replace: Annotated[bool, typer.Option("--replace", help="Overwrite an entry of the same name.")] = False,
    boards: Annotated[Path, typer.Option("--boards", help="The leaderboards folder.")] = Path("leaderboards"),
    board: Annotated[
        str | None,
        typer.Option("--board", help="Another shipped suite's board that runs the run's domains alike (cross-sim)."),
    ] = None,
    extends: Annotated[
        str, typer.Option("--extends", help="The entry this run adds seeds to (a run of bench run --first-seed).")
    ] = "",
) -> None:
    """Validate a finished run and write its entry into leaderboards/<suite>/<name>.json."""
    from bench.boards import submission

    path = submission.submit(
        run_dir,
        name,
        agent=agent,
        description=description,
        machine=machine,
        extends=extends,
        root=boards,
        replace=replace,
        board=board,
    )
    _console().print(f"wrote {path}; render the board with `bench leaderboard show {path.parent.name}`", soft_wrap=True)


board_app = typer.Typer(help="Show or verify a suite's leaderboard.", no_args_is_help=True)
app.add_typer(board_app, name="leaderboard")


_READ_BOARDS_HELP = (
    "The leaderboards folder (default: ./leaderboards if there is one, else the boards shipped with capbench)."
)


def _read_boards(boards: Path | None) -> tuple[Path, bool]:
    from bench.boards import schema

    return (boards, True) if boards is not None else schema.default_boards()


_SAMPLE_HELP = "Draws per domain, mode and split whose episodes are re-run from each entry's policies."


@board_app.command("show")
def leaderboard_show(
    suite: Annotated[str, typer.Argument(help="The suite whose board to show.")],
    by: Annotated[
        str, typer.Option("--by", help="<split>.<mean|iqm|gap|std|worst|cvar10> to rank by.")
    ] = "extreme.iqm",
    boards: Annotated[Path | None, typer.Option("--boards", help=_READ_BOARDS_HELP)] = None,
    sample: Annotated[int, typer.Option("--sample", help=_SAMPLE_HELP, min=1)] = 1,
) -> None:
    """Print the ranking and write the board's README.md and index.html (not into the shipped boards)."""
    from bench.boards import pages, tables, verification

    boards, writable = _read_boards(boards)
    entries, readme, index, left_out, differed = pages.render(boards, suite, by, write=writable, sample=sample)
    console = _console()
    for domain in tables.domains_of(entries):
        table = Table(title=f"{suite} / {domain}, ranked by {by}", title_justify="left")
        shown = tables.columns(entries, domain)
        for column in ("rank", "entry", "agent", *(f"{s} {m}" for s, m in shown), "checked"):
            table.add_column(column)
        for rank, (name, e) in enumerate(tables.ranking(entries, domain, by), 1):
            values = [tables.cell_value(e, domain, s, m) for s, m in shown]
            cells = ("n/a" if v is None else f"{v:.2f}" for v in values)
            table.add_row(str(rank), name, e.agent.name, *cells, tables.checked_label(e))
        console.print(table)
    if not entries:
        console.print(f"the {suite!r} board has no verified entries yet")
    for name, problems in left_out.items():
        _console(stderr=True).print(Text("left out", style="yellow"), f"{name}: {'; '.join(problems)}", soft_wrap=True)
    for name, (where, episodes) in differed.items():
        said = f"{name}: {len(episodes)} re-run episodes {verification.differed_text(where, episodes)}"
        _console(stderr=True).print(Text("kept", style="yellow"), said, soft_wrap=True)
    if writable:
        console.print(f"wrote {readme} and {index}", soft_wrap=True)
    else:
        console.print(
            f"read the boards shipped with capbench ({boards}), which are not written; copy {boards / suite} "
            "into a folder of yours and pass --boards to render its pages there",
            soft_wrap=True,
        )


@board_app.command("verify")
def leaderboard_verify(
    suite: Annotated[str, typer.Argument(help="The suite whose board to verify.")],
    boards: Annotated[Path | None, typer.Option("--boards", help=_READ_BOARDS_HELP)] = None,
    sample: Annotated[int, typer.Option("--sample", help=_SAMPLE_HELP, min=1)] = 2,
    full: Annotated[bool, typer.Option("--full", help="Re-run every evaluation episode of every entry.")] = False,
    sample_seed: Annotated[
        int | None, typer.Option("--sample-seed", help="Choose the sampled draws from this seed (to repeat a check).")
    ] = None,
    strict: Annotated[
        bool,
        typer.Option(
            "--strict",
            help="Require every re-run return to be the stored one even on another CPU kind than the entry's "
            "(there a chaotic episode can round into another one; by default its re-run return is put in place "
            "and the board must print the same).",
        ),
    ] = False,
) -> None:
    """Check every entry: its scores against its per-seed data and episodes, then its policies re-run on a
    sample of the frozen draws (--full: all); exit 1 naming each entry that does not hold."""
    from bench.boards import schema, verification

    boards, _ = _read_boards(boards)
    console = _console(stderr=True)
    started = time.monotonic()

    def on_entry(name: str, i: int, n: int) -> None:
        console.print(
            f"{time.strftime('%H:%M:%S')} re-running {name} from its policies ({i} of {n}; "
            f"{time.monotonic() - started:.0f} s so far)",
            soft_wrap=True,
            markup=False,
            highlight=False,
        )

    result = verification.verify(boards, suite, None if full else sample, sample_seed, strict, on_entry)
    for name, count in result.rerun.items():
        worst = result.worst.get(name, 0.0)
        bits = (
            f" (to {worst:.1e} relative at worst: floating-point rounding, as on another CPU; within the "
            f"{schema.RETURN_TOLERANCE:g} tolerance)"
            if worst > 1e-12
            else ""
        )
        if name in result.differed:
            where, episodes = result.differed[name]
            said = (
                f"{name}: {count - len(episodes)} of {count} episodes re-run from its policies gave the stored "
                f"returns{bits}; {len(episodes)} {verification.differed_text(where, episodes)}"
            )
            console.print(Text(said, style="yellow"), soft_wrap=True)
            continue
        said = f"{name}: {count} episodes re-run from its policies gave the stored returns{bits}"
        console.print(said, soft_wrap=True)
    for name, notes in result.skipped.items():
        for note in notes:
            console.print(Text(f"{name}:", style="yellow"), note, soft_wrap=True)
    for name, why in result.unverified.items():
        console.print(Text(f"{name}:", style="yellow"), why, soft_wrap=True)
    if result.problems:
        for name, found in result.problems.items():
            console.print(Text(f"entry {name!r} does not hold:", style="red"))
            for problem in found:
                console.print(f"  {problem}", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    how = (
        "every draw"
        if full
        else f"{sample} random draws per domain, mode and split (--sample-seed {result.sample_seed})"
    )
    console.print(
        f"{suite}: {len(result.rerun) + len(result.unverified)} entries verified "
        f"({len(result.rerun)} re-run on {how}, {len(result.unverified)} unverified)",
        soft_wrap=True,
    )


app.command("trace")(trace_command)


def main() -> None:
    """Entry point of the ``bench`` script: bad input exits 2 with a one-line message naming it.

    Typer itself answers usage errors (unknown option, missing argument) with exit status 2. An
    ``OSError`` on a path the user named (``--csv`` into a missing folder, ``--boards`` naming a file,
    a read-only board) is exit 2 naming the path.
    """
    try:
        app()
    except ValueError as err:
        _console(stderr=True).print(Text("error:", style="bold red"), str(err), soft_wrap=True)
        sys.exit(2)
    except OSError as err:  # a path the user named: missing folder, a file where a folder should be, no permission
        where = f" {str(err.filename)!r}" if err.filename else ""
        if err.filename2:
            where += f" -> {str(err.filename2)!r}"
        _console(stderr=True).print(
            Text("error:", style="bold red"),
            f"{err.strerror or err}:{where}; check the path (and that you may write there), then rerun",
            soft_wrap=True,
        )
        sys.exit(2)


if __name__ == "__main__":
    main()
