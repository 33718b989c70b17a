"""Episodes to watch: a run's lowest-return episodes, and one job's worst on two splits side by side, each
re-run from the job's kept policy and stored draw into rerun recordings (``bench trace --worst``,
``--compare``). The command line prints what these return."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench import safefs
from bench.plan.job import MODES
from bench.results import report
from bench.worker import policies, traces


def _factors(e: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v:.3g}" for k, v in e["params"].items() if isinstance(v, int | float))


def _same(again: float | None, stored: float) -> bool:
    """A re-run gave the stored return (to a millionth of it)."""
    return again is not None and abs(again - stored) <= 1e-6 * max(1.0, abs(stored))


def _episodes(run_dir: Path, mode: str) -> dict[str, Any]:
    if mode not in MODES:
        raise ValueError(f"--mode must be deterministic or stochastic; got {mode!r}")
    safefs.check_tree(Path(run_dir), "run directory")  # recordings go under its traces/: never through a link
    return report.load(run_dir)


def worst(
    run_dir: Path, n: int, split: str | None, mode: str, agent: str | None, domain: str | None, job: str | None
) -> list[dict[str, Any]]:
    """The ``n`` lowest scored evaluation episodes that match, lowest first, each with a recording (the run's
    own, or made now): ``{"job", "split", "draw", "return", "factors", "path", "note"}``."""
    data = _episodes(run_dir, mode)
    rows = data["episodes"][mode]
    chosen = [
        e
        for e in rows
        if (split is None or e["split"] == split)
        and (agent is None or e["agent"] == agent)
        and (domain is None or e["domain"] == domain)
        and (job is None or e["job_id"] == job)
    ]
    if not chosen:
        have = sorted({e["split"] for e in rows})
        raise ValueError(
            f"no {mode} evaluation episode matches (split {split!r}, agent {agent!r}, domain {domain!r}, job {job!r}); "
            f"the run's splits: {', '.join(have) or 'none'}"
        )
    chosen.sort(key=lambda e: (e["return"], e["job_id"], e["split"], e["idx"]))
    out = []
    for e in chosen[:n]:
        if e["trace"] and mode == "deterministic" and (Path(run_dir) / e["trace"]).is_file():
            path, note = Path(run_dir) / e["trace"], "(the run's)"  # the run traced this draw already
        else:
            path, again, _ = policies.trace_one(
                Path(run_dir), data["info"]["resolved"], e["job_id"], e["seed"], e["domain"], {**e, "mode": mode}
            )
            note = "(traced now)" if _same(again, e["return"]) else (
                f"(traced now: return {again}, not the stored {e['return']:.2f})"
            )  # fmt: skip
        out.append({"job": e["job_id"], "split": e["split"], "draw": e["idx"], "return": e["return"],
                    "factors": _factors(e), "path": path, "note": note})  # fmt: skip
    return out


def parse_splits(compare: str) -> tuple[str, str]:
    splits = [s.strip() for s in compare.split(",")]
    if len(splits) != 2 or not all(splits) or splits[0] == splits[1]:
        raise ValueError(f"--compare takes two different splits, e.g. train,extreme; got {compare!r}")
    return splits[0], splits[1]


def _compare_job(rows: list[dict[str, Any]], splits: tuple[str, str], mode: str, job: str | None) -> str:
    """``job``, checked, or the job whose episode on the second split is the lowest of all."""
    have = sorted({e["split"] for e in rows})
    if missing := [s for s in splits if s not in have]:
        raise ValueError(f"--compare: the run has no {mode} episode on {', '.join(missing)}; its splits: "
                         f"{', '.join(have) or 'none'}")  # fmt: skip
    if job is None:
        return min((e for e in rows if e["split"] == splits[1]), key=lambda e: (e["return"], e["job_id"]))["job_id"]
    if not any(e["job_id"] == job for e in rows):
        jobs = sorted({e["job_id"] for e in rows})
        raise ValueError(f"--compare: no {mode} episode of job {job!r}; its jobs: {', '.join(jobs)}")
    return job


def compare(
    run_dir: Path, compare: str, n: int, mode: str, agent: str | None, domain: str | None, job: str | None
) -> tuple[Path, str, list[dict[str, Any]]]:
    """One recording, ``traces/<job>-compare-<A>-<B>-<mode>.rrd``, of one job's ``n`` lowest scored episodes on
    each of two splits, re-run from its kept policy and stored draws, laid out side by side
    (:func:`bench.worker.traces.compare_blueprint`); returns ``(path, job, rows)``, a row per episode."""
    splits = parse_splits(compare)
    data = _episodes(run_dir, mode)
    rows = [e for e in data["episodes"][mode] if agent in (None, e["agent"]) and domain in (None, e["domain"])]
    job = _compare_job(rows, splits, mode, job)
    mine = [e for e in rows if e["job_id"] == job]
    path = Path(run_dir) / "traces" / f"{job}-compare-{splits[0]}-{splits[1]}-{mode}.rrd"
    tracer = traces.EpisodeTrace(path, job, f"compare-{splits[0]}-{splits[1]}-{mode}", layout=False)
    out, titles = [], {}
    try:
        for split in splits:
            tracer.root = f"{split}/"
            chosen = sorted((e for e in mine if e["split"] == split), key=lambda e: (e["return"], e["idx"]))[:n]
            for k, e in enumerate(chosen):
                _, again, _ = policies.trace_one(
                    Path(run_dir), data["info"]["resolved"], job, e["seed"], e["domain"], {**e, "mode": mode},
                    into=(tracer, k),
                )  # fmt: skip
                tracer.summary(k, {"return": e["return"], "draw": e["idx"]})
                out.append({"split": split, "k": k, "draw": e["idx"], "return": e["return"], "factors": _factors(e),
                            "again": again, "same": _same(again, e["return"])})  # fmt: skip
                titles.setdefault(split, []).append((k, f"{split}: draw {e['idx']}, return {e['return']:.1f}"))
            tracer.returns([e["return"] for e in chosen])
        tracer.rec.send_blueprint(traces.compare_blueprint(titles, mine[0]["domain"]))
    finally:
        tracer.close()
    return path, job, out
