"""Runs that several test modules read, built once per test run (``shared_run`` in tests/conftest.py)."""

import subprocess
import sys
from pathlib import Path

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]


def smoke(out: Path) -> Path:
    """``bench run --suite smoke --log tensorboard``: every built-in agent on every smoke domain and split, its
    training written as TensorBoard event files as well (which changes no number: tests/bench/test_logs.py)."""
    args = ["run", "--suite", "smoke", "--out", str(out), "--workers", "2", "--log", "tensorboard"]
    result = subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    (run_dir,) = out.iterdir()
    return run_dir
