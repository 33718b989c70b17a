"""Sweep throughput: episodes per second with (seed, point) pairs stepped together, against one at a time.

Runs ``bench.results.sweep.run_task`` (one worker process's batch: one environment per pair, one stacked float32
forward per step) on a finished run's pendulum policies over a 1-D gravity grid, with ``B`` pairs per
batch, and with one pair per batch as the unbatched baseline, in the same process, in turn. Reports
episodes/s and environment steps/s (episodes end early when a policy drops the pendulum, so steps/s is
the fairer rate), medians of the repeats, and the ratio to the unbatched run.

    python benchmarks/sweep_speed.py RUN_DIR [--domain pybullet/double_pendulum] [--repeats 3]

RUN_DIR: e.g. a quick-suite run (`bench run --suite quick`), whose pendulum policies are the paper's
256x256 actors.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import torch as th

from bench.results import sweep
from bench.run.store import open_store


def rate(run_dir: Path, protocol: dict, domain: str, pairs: list, batch: int, episodes: int) -> tuple[float, float]:
    """(episodes/s, steps/s) of evaluating ``pairs`` in batches of ``batch``, ``episodes`` each."""
    start, steps, count = time.perf_counter(), 0, 0
    for i in range(0, len(pairs), batch):
        task = {"domain": domain, "agent": "-", "pairs": pairs[i : i + batch], "mode": "deterministic"}
        rows = sweep.run_task({**task, "idxs": tuple(range(episodes))}, str(run_dir), protocol)
        steps += sum(r["length"] for r in rows)
        count += len(rows)
    elapsed = time.perf_counter() - start
    return count / elapsed, steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--domain", default="pybullet/double_pendulum")
    parser.add_argument("--points", type=int, default=11)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    th.set_num_threads(1)
    store = open_store(args.run_dir)
    try:
        protocol = store.run_info()["resolved"]
        jobs = [j for j in store.jobs() if j["domain"] == args.domain and j["status"] == "done"]
    finally:
        store.close()
    axis = sweep.parse_axis(f"gravity=0.5:1.5:{args.points}")
    pairs = [(j["job_id"], int(j["seed"]), sweep.point_key(p)) for j in jobs for p in sweep.points([axis], grid=False)]
    print(
        f"{args.domain}: {len(jobs)} policies x {args.points} gravity points x {args.episodes} episodes "
        f"= {len(pairs) * args.episodes} episodes per measurement; {args.repeats} repeats (medians), 1 torch thread"
    )
    print(f"{'pairs per batch':<18}{'episodes/s':>12}{'env steps/s':>14}{'x unbatched':>13}")
    results = {}
    for batch in (1, 8, 16, 32, len(pairs)):
        measured = [rate(args.run_dir, protocol, args.domain, pairs, batch, args.episodes) for _ in range(args.repeats)]
        results[batch] = (statistics.median(m[0] for m in measured), statistics.median(m[1] for m in measured))
    base = results[1][1]
    for batch, (episodes, steps) in results.items():
        print(f"{batch:<18}{episodes:>12.1f}{steps:>14.0f}{steps / base:>13.2f}")
    print(json.dumps({str(b): {"episodes_per_s": e, "steps_per_s": s} for b, (e, s) in results.items()}))


if __name__ == "__main__":
    main()
