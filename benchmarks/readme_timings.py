"""The README's timed example commands, run as a newcomer runs them: from an empty folder, with this checkout's
``bench``, one after the other, each timed from start to exit. Prints a table of the time the README states
beside the time measured and their ratio, so a stale figure shows (a ratio far from 1).

The commands run in the README's order, since later ones read what earlier ones wrote (the smoke run's
directory stands for ``runs/smoke-<hash>``). ``bench trace ... --open`` runs without ``--open`` (no viewer on a
server: it lists the recordings instead). The quick suite, the README's main job, takes minutes: ``--skip-quick``
leaves it out. Each command runs once (``--repeats`` runs the short ones again and quotes their median).

    python benchmarks/readme_timings.py [--skip-quick] [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
SMOKE = "runs/smoke-<hash>"

# (command as the README writes it, the time it states in seconds or None where it states none, long)
COMMANDS: list[tuple[str, float | None, bool]] = [
    ("bench run --suite smoke --trace 1", 60.0, False),  # "A one-minute path": the three commands together
    (f"bench report {SMOKE} --json", None, False),
    (f"bench trace {SMOKE} --job nchain-clac-s0 --split extreme --open", None, False),
    ("bench run --suite smoke --agents clac,bench.examples.td3_agent:make_agent --trace 1", 60.0, False),
    ("bench run --suite paper --dry-run", 120.0, False),  # issue 42: the paper suite's estimate within 2 minutes
    ("bench run --suite dm-control --scale 0.001 --seeds 1 --agents clac --eval-episodes 5", None, False),
    ("bench leaderboard verify quick", None, False),
    ("bench sweep quick/sac --param force=0.5:1.5:5 --param gravity=0.5:1.5:5 --grid", None, False),
    ("bench trace cross-sim/sac-mujoco-fp32 --compare train,extreme --out traces-compare", None, False),
    ("bench run --suite quick", 7 * 60.0, True),  # "about 7 minutes on 2 fast cores"
]


def argv(command: str, smoke: str | None) -> list[str]:
    words = command.split()[1:]  # "bench" is this checkout's
    if smoke is not None:
        words = [smoke if w == SMOKE else w for w in words]
    return [*BENCH, *(w for w in words if w != "--open")]


def run(command: str, folder: Path, smoke: str | None) -> float:
    start = time.perf_counter()
    done = subprocess.run(argv(command, smoke), cwd=folder, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"`{command}` exited {done.returncode}:\n{done.stderr[-3000:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-quick", action="store_true", help="leave out the quick suite (minutes)")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each short command (median quoted)")
    args = parser.parse_args()

    folder = Path(tempfile.mkdtemp(prefix="capbench-readme-"))
    env_note = f"{os.cpu_count()} cores, Python {sys.version.split()[0]}, in {folder}"
    print(f"README commands from an empty folder ({env_note})\n")
    rows = []
    smoke: str | None = None
    try:
        for command, stated, long in COMMANDS:
            if long and args.skip_quick:
                continue
            times = []
            for attempt in range(1 if long else args.repeats):
                if attempt and command.startswith("bench run"):
                    shutil.rmtree(folder / "runs", ignore_errors=True)  # a run again from nothing, not a resume
                    smoke = None
                times.append(run(command, folder, smoke))
                if command == "bench run --suite smoke --trace 1":
                    smoke = str(next((folder / "runs").glob("smoke-*")).relative_to(folder))
            rows.append((command, stated, statistics.median(times)))
            print(f"  {statistics.median(times):7.1f} s  {command}", flush=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    print(f"\n| command | README says | measured (median of {args.repeats}) | measured / stated |")
    print("|---|---|---|---|")
    for command, stated, seconds in rows:
        said = "-" if stated is None else f"{stated:.0f} s"
        ratio = "-" if stated is None else f"{seconds / stated:.2f}"
        print(f"| `{command}` | {said} | {seconds:.1f} s | {ratio} |")


if __name__ == "__main__":
    main()
