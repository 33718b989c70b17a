"""capbench as a real package: its wheel, installed into a fresh venv, works from an empty directory.

The fresh venv gets the wheel alone (``--no-deps``); its dependencies are this test run's own
(a ``.pth`` line adds their site-packages, whose editable capbench is not activated by it), so the
test costs seconds, not a torch download. ``.ci/run`` installs from the checkout with every
dependency on Python 3.12 and 3.13.
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

REPO = Path(__file__).resolve().parent.parent
SOURCES = (
    "pyproject.toml",
    "setup.py",
    "MANIFEST.in",
    "README.md",
    "domains",
    "algos",
    "bench",
    "examples",
    "leaderboards",
)


def _run(*args, cwd, env=None, timeout=600):
    result = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, f"{' '.join(map(str, args))} failed:\n{result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv's bin folder, its site-packages, an empty working directory, the environment to run in)."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "source"  # a copy, so the build's build/ and egg-info stay out of the checkout
    source.mkdir()
    for name in SOURCES:
        copy = shutil.copytree if (REPO / name).is_dir() else shutil.copy2
        kwargs = {"ignore": shutil.ignore_patterns("__pycache__", "*.egg-info")} if copy is shutil.copytree else {}
        copy(REPO / name, source / name, **kwargs)
    _run(
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--quiet",
        "--no-deps",
        "--no-build-isolation",
        "-w",
        root / "dist",
        ".",
        cwd=source,
    )
    (wheel,) = (root / "dist").glob("capbench-*.whl")

    env_dir = root / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = env_dir / "bin" / "python"
    purelib = Path(
        _run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=root).stdout.strip()
    )
    (purelib / "capbench-test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", wheel, cwd=root)

    empty = root / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{env_dir / 'bin'}{os.pathsep}{env['PATH']}"
    return env_dir / "bin", purelib, empty, env


def test_the_wheel_carries_the_suites_boards_and_example_agent(installed):
    bin_dir, purelib, empty, env = installed
    where = _run(
        bin_dir / "python",
        "-c",
        "import bench, domains, bench.examples.td3_agent as t; print(bench.__file__, t.__file__)",
        cwd=empty,
        env=env,
    )
    assert all(path.startswith(str(purelib)) for path in where.stdout.split()), where.stdout  # not the checkout's
    for suite in ("paper", "quick"):
        for name in ("README.md", "index.html", "clac.json", "sac.json", "mirl.json"):
            assert (purelib / "bench" / "leaderboards" / suite / name).is_file()
    assert (purelib / "domains" / "_vendor" / "pybullet_envs_gymnasium" / "LICENSE").is_file()
    version = _run(bin_dir / "bench", "--version", cwd=empty, env=env)
    assert version.stdout.startswith("capbench 0.1.0 (Python ")
    suites = _run(bin_dir / "bench", "suites", "--json", cwd=empty, env=env)
    assert {"paper", "cross-sim", "dm-control", "quick", "smoke"} <= set(json.loads(suites.stdout))


def test_shipped_entries_and_example_suites_are_named_from_an_empty_directory(installed):
    """``quick/sac`` names a shipped board's entry and ``examples/suites/<name>.toml`` a shipped example suite
    outside a checkout; what is missing is called missing."""
    bin_dir, purelib, empty, env = installed
    examples = json.loads(_run(bin_dir / "bench", "suites", "--examples", "--json", cwd=empty, env=env).stdout)
    wide = examples["examples/suites/wide-training.toml"]
    assert wide["file"].startswith(str(purelib)) and "pybullet/double_pendulum" in wide["domains"]
    splits = _run(bin_dir / "bench", "domains", "--suite", "examples/suites/wide-training.toml", cwd=empty, env=env)
    assert "wide" in splits.stdout and "heavy" in splits.stdout
    same = _run(bin_dir / "bench", "compare", "quick/sac", "quick/sac", "--json", cwd=empty, env=env)
    rows = json.loads(same.stdout)["rows"]
    assert rows and all(r["difference"] == 0 and r["verdict"] == "same" for r in rows)
    for argv, says in (
        (["sweep", "quick/nope", "--param", "force=1"], "has no entry 'nope'; its entries: clac, mirl, sac"),
        (["compare", "quick/sac", "nope/sac"], "no board 'nope'"),
        (["run", "--suite", "examples/suites/nope.toml", "--dry-run"], "'examples/suites/nope.toml' does not exist"),
    ):
        missing = subprocess.run([bin_dir / "bench", *argv], capture_output=True, text=True, cwd=empty, env=env)
        assert missing.returncode == 2 and says in " ".join(missing.stderr.split()), missing.stderr
    assert list(empty.iterdir()) == []


def test_the_shipped_boards_verify_and_show_from_an_empty_directory_without_being_written(installed):
    bin_dir, purelib, empty, env = installed
    shipped = purelib / "bench" / "leaderboards" / "quick"
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in shipped.iterdir()}
    verified = _run(bin_dir / "bench", "leaderboard", "verify", "quick", cwd=empty, env=env)
    assert "quick: 3 entries verified (3 re-run" in verified.stderr  # their policies travel in the wheel too
    shown = _run(bin_dir / "bench", "leaderboard", "show", "quick", cwd=empty, env=env)
    assert "clac" in shown.stdout and "which are not written" in shown.stdout
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in shipped.iterdir()} == before
    assert list(empty.iterdir()) == []


def test_a_smoke_run_with_the_shipped_example_agent_from_an_empty_directory(installed):
    bin_dir, _, empty, env = installed
    agents = "clac,bench.examples.td3_agent:make_agent"
    _run(
        bin_dir / "bench",
        "run",
        "--suite",
        "smoke",
        "--domains",
        "nchain",
        "--seeds",
        "1",
        "--agents",
        agents,
        "--out",
        "runs",
        cwd=empty,
        env=env,
    )
    (run_dir,) = (empty / "runs").iterdir()
    report = _run(bin_dir / "bench", "report", str(run_dir), "--json", cwd=empty, env=env)
    scores = json.loads(report.stdout)["scores"]["deterministic"]
    assert set(scores["nchain"]) == {"clac", agents.split(",")[1]}


def test_a_checkout_reads_its_own_committed_boards_from_any_directory(tmp_path):
    """In a checkout (an editable install) the shipped boards are the repository's leaderboards/, found from
    the package's own place, not the working directory's: `bench leaderboard show` outside the checkout
    shows them (it once looked one folder too low when the board code moved into bench/boards/)."""
    from bench.boards import schema

    assert schema.shipped_boards() == REPO / "leaderboards"
    shown = subprocess.run(
        [sys.executable, "-c", "from bench.cli import main; main()", "leaderboard", "show", "quick"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert shown.returncode == 0, shown.stderr
    assert "quick / nchain" in shown.stdout and list(tmp_path.iterdir()) == []  # shown, nothing written here
