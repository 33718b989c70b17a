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
"""

import os
import shutil
import tempfile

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
