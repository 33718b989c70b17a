"""Aggregate training throughput of the executors on the same jobs, and the paper suite's wall time.

The same jobs (N-chain, the paper's network: 256x256, batch 256, one update per step) run
with the local executor at 1 and 2 workers and with Ray at 2 workers, each into a fresh
run directory. Aggregate steps/s = all training steps / wall time of the whole run (worker
start-up, evaluation and storing included). The paper suite's wall time on this machine is
estimated from the best aggregate rate: the suite's total training steps divided by it.

    python benchmarks/executor_scaling.py [--steps 1500] [--jobs 4]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rich.console import Console

from bench.plan.suite import SuiteModel, load_suite, resolve
from bench.run import runner


def plan(steps: int, n_jobs: int):
    suite = SuiteModel.model_validate(
        {
            "name": "scaling",
            "seeds": n_jobs // 2,
            "agents": {"sac": {}, "clac": {}},
            "domains": {"nchain": {"steps": steps, "coef": 0.5, "eval_episodes": 1, "splits": ["train"]}},
        }
    )
    return resolve(suite)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--jobs", type=int, default=4)
    args = parser.parse_args()
    jobs = plan(args.steps, args.jobs)
    total = sum(j.steps for j in jobs.jobs)
    quiet = Console(stderr=True, quiet=True)

    rows = []
    for executor, workers in (("local", 1), ("local", 2), ("ray", 2)):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            summary = runner.run(jobs, Path(out), executor=executor, workers=workers, console=quiet)
            wall = time.perf_counter() - start
            assert not summary.failed, summary.failed
        rows.append((f"{executor} x{workers}", wall, total / wall))

    base = rows[0][2]
    print(
        f"{len(jobs.jobs)} N-chain jobs x {args.steps} steps ({total} steps), paper network, 1 torch thread per worker"
    )
    print(f"{'executor':<12}{'wall s':>10}{'steps/s':>10}{'vs local x1':>13}")
    for name, wall, rate in rows:
        print(f"{name:<12}{wall:>10.1f}{rate:>10.1f}{rate / base:>13.2f}")

    paper = resolve(load_suite("paper"))
    paper_steps = sum(j.steps for j in paper.jobs)
    best = max(rate for _, _, rate in rows)
    days = paper_steps / best / 86400
    print(
        f"\npaper suite: {len(paper.jobs)} jobs, {paper_steps:,} training steps; at {best:.0f} steps/s "
        f"(this machine, best executor) that is about {days:.0f} days of wall time, before evaluation"
    )


if __name__ == "__main__":
    main()
