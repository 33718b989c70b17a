"""Shared by every test.

- Nothing a test runs writes outside the test's own temporary directory: ``tempfile`` (in the
  test's process) and ``TMPDIR`` (for its subprocesses: bench runs, Ray) point into it, so the
  folders libraries make there (SB3's ``SB3-<time>`` logger folder, torch's compile cache) go
  away with it.
- A test of a domain whose engine is not installed on this Python is skipped, saying why. On
  Python 3.13 dm_control does not install (docs/install.md), so every test parametrised by a
  ``domain_id`` of a dmc/* domain is skipped with the domain's own message; the domain's
  declaration (parameters, splits) is still tested there.
"""

import tempfile

import pytest

import domains


@pytest.fixture(autouse=True)
def _own_temporary_directory(tmp_path_factory, monkeypatch):
    scratch = tmp_path_factory.mktemp("tmpdir")
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    return scratch


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        callspec = getattr(item, "callspec", None)
        domain_id = callspec.params.get("domain_id") if callspec is not None else None
        if isinstance(domain_id, str) and domain_id in domains.list_domains():
            why = domains.unavailable(domain_id)
            if why is not None and "declaration" not in item.keywords:
                item.add_marker(pytest.mark.skip(reason=why))
