"""Shared by every test.

- Nothing a test runs writes outside the test's own temporary directory: ``tempfile`` (in the
  test's process) and ``TMPDIR`` (for its subprocesses: bench runs, Ray) point into it, so the
  folders libraries make there (SB3's ``SB3-<time>`` logger folder, torch's compile cache) go
  away with it. What libraries keep under the home directory (matplotlib's font cache, rerun's
  analytics settings) goes to one folder per test process, removed when it ends.
- A test of a domain whose engine is not installed on this Python is skipped, saying why. On
  Python 3.13 dm_control does not install (docs/install.md), so every test parametrised by a
  ``domain_id`` of a dmc/* domain is skipped with the domain's own message; the domain's
  declaration (parameters, splits) is still tested there.
- A finished run that several tests read (the smoke suite, or a variant of it) is built once for the whole
  test run, across pytest-xdist's workers, and each module gets its own copy (:func:`shared_run`).
"""

import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest

import domains

# the user-level folders that matplotlib (MPLCONFIGDIR) and rerun (the XDG base directories) write to
HOME_FOLDERS = ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME")
_HOME = pytest.StashKey[str]()


def pytest_configure(config: pytest.Config) -> None:
    home = tempfile.mkdtemp(prefix="capbench-tests-home-")
    config.stash[_HOME] = home
    for variable in HOME_FOLDERS:
        os.environ[variable] = os.path.join(home, variable.lower())


def pytest_unconfigure(config: pytest.Config) -> None:
    if _HOME in config.stash:
        shutil.rmtree(config.stash[_HOME], ignore_errors=True)


def _temporary_files_into(patch: pytest.MonkeyPatch, scratch) -> None:
    """Python's ``tempfile`` (this process) and ``TMPDIR`` (its subprocesses) into ``scratch``."""
    patch.setenv("TMPDIR", str(scratch))
    patch.setattr(tempfile, "tempdir", str(scratch))


@pytest.fixture(scope="session", autouse=True)
def _session_temporary_directory(tmp_path_factory):
    """For what module- and session-scoped fixtures run (they start before any test's own fixture)."""
    scratch = tmp_path_factory.mktemp("session-tmpdir")
    with pytest.MonkeyPatch.context() as patch:
        _temporary_files_into(patch, scratch)
        yield scratch


@pytest.fixture(autouse=True)
def _own_temporary_directory(tmp_path_factory, monkeypatch):
    scratch = tmp_path_factory.mktemp("tmpdir")
    _temporary_files_into(monkeypatch, scratch)
    return scratch


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        callspec = getattr(item, "callspec", None)
        domain_id = callspec.params.get("domain_id") if callspec is not None else None
        if isinstance(domain_id, str) and domain_id in domains.list_domains():
            why = domains.unavailable(domain_id)
            if why is not None and "declaration" not in item.keywords:
                item.add_marker(pytest.mark.skip(reason=why))


def _shared_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder every process of this test run sees: pytest-xdist gives each worker ``<base>/popen-gwN``."""
    base = tmp_path_factory.getbasetemp()
    return (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared-runs"


@pytest.fixture(scope="session")
def shared_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, Callable[[Path], Path]], Path]:
    """``shared_run(name, build)``: the run folder ``build(out)`` made under ``out``, built once for the whole test
    run (every xdist worker, every module that asks; a lock file makes the others wait for the first), then
    copied into a folder of the caller's own, which it may change. A module-scoped fixture of a module whose tests
    xdist spreads over two workers is otherwise set up once per worker, and again whenever a worker comes back to
    the module; a run of the smoke suite takes 10-25 s. A failed build leaves nothing: the next caller tries again."""
    root = _shared_root(tmp_path_factory)
    root.mkdir(parents=True, exist_ok=True)

    def get(name: str, build: Callable[[Path], Path]) -> Path:
        folder = root / name
        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            if not (folder / "built.json").exists():
                shutil.rmtree(folder, ignore_errors=True)
                made = build(folder / "out")
                (folder / "built.json").write_text(json.dumps({"run": made.relative_to(folder / "out").as_posix()}))
        run = folder / "out" / json.loads((folder / "built.json").read_text())["run"]
        own = tmp_path_factory.mktemp(name) / run.name
        shutil.copytree(run, own, symlinks=True)
        return own

    return get
