"""A domain whose engine is not installed is named with the reason and what to do, never a traceback."""

import json
import sys

import pytest

import domains
from domains.registry import _REQUIRES, Requirement
from tests.bench.inprocess import cli


@pytest.fixture
def nchain_missing(monkeypatch):
    """Pretend the N-chain's engine is a module that is not installed."""
    monkeypatch.setitem(_REQUIRES, "nchain", Requirement("capbench_no_such_engine", lambda: "try Python 3.11"))


def test_a_missing_engine_is_named_with_what_to_do(nchain_missing):
    why = domains.unavailable("nchain")
    assert why == (
        "domain 'nchain' needs the module 'capbench_no_such_engine', which is not installed: try Python 3.11"
    )
    assert "nchain" not in domains.available_domains()
    with pytest.raises(domains.DomainUnavailable, match="capbench_no_such_engine"):
        domains.make("nchain", split="train", seed=0)
    # the declaration is still there: its parameters and splits, without engine nominals
    described = domains.describe("nchain")
    assert described["unavailable"] == why
    assert {p["nominal"] for p in described["params"].values()} == {None}
    assert set(described["splits"]) == {"train", "random", "extreme"}


def test_bench_domains_lists_an_unavailable_domain_with_its_reason(nchain_missing):
    result = cli("domains", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["nchain"]["unavailable"].endswith("try Python 3.11")
    assert "unavailable" not in data["pybullet/double_pendulum"]
    table = cli("domains", "nchain")
    assert table.returncode == 0 and "unavailable here:" in table.stdout


def test_a_run_that_needs_it_is_refused_before_anything_starts(nchain_missing, tmp_path):
    result = cli("run", "--suite", "smoke", "--out", str(tmp_path))
    assert result.returncode == 2
    assert "'nchain' needs the module 'capbench_no_such_engine'" in result.stderr
    assert "--domains" in result.stderr
    assert list(tmp_path.iterdir()) == []  # no run directory


@pytest.mark.skipif(sys.version_info < (3, 13), reason="dm_control installs on Python 3.11 and 3.12")
def test_on_python_3_13_the_dmc_domains_say_which_pythons_have_them():
    for domain_id in ("dmc/ant", "dmc/double_pendulum"):
        assert "run the dmc/* domains under Python 3.11 or 3.12" in domains.unavailable(domain_id)


@pytest.mark.skipif(sys.version_info >= (3, 13), reason="dm_control does not install on Python 3.13")
def test_below_python_3_13_every_domain_is_available():
    assert domains.available_domains() == domains.list_domains()
