"""The PyBullet domains are the same physics on every Python: pybullet 3.2.7 (3.11) and pybullet-arm64 3.2.8 (3.12+).

The reference episodes were recorded on pybullet 3.2.7 under Python 3.11 with upstream
``pybullet_envs_gymnasium`` 0.6.0 (before it was vendored); ``tests.domains.bullet_reference``
says how. Observed when the fork was adopted: observations, draws and physics read-back
bit-identical on both engines, rewards within 1.2e-16 (numpy's last bit: 3.12 gets a newer numpy).
The tolerance below is seven orders of magnitude under what one differing contact or integration
step does to 150 steps of an Ant or a falling double pendulum.
"""

import difflib
from importlib import metadata

import numpy as np
import pytest

from domains._vendor import pybullet_envs_gymnasium as vendored
from tests.domains import bullet_reference

REFERENCE = np.load(bullet_reference.PATH)


def test_the_reference_was_recorded_on_the_reference_engine():
    assert str(REFERENCE["recorded_on"]).startswith("pybullet 3.2.7, Python 3.11")


@pytest.mark.parametrize("split", bullet_reference.SPLITS)
@pytest.mark.parametrize("domain_id", bullet_reference.DOMAINS)
def test_the_installed_engine_replays_the_reference_episode(domain_id, split):
    replay = bullet_reference.episode(domain_id, split)
    where = f"{domain_id} {split} on {bullet_reference.engine()}"
    for key, value in replay.items():
        expected = REFERENCE[f"{domain_id}|{split}|{key}"]
        assert value.shape == expected.shape, f"{where}: {key} has shape {value.shape}, reference {expected.shape}"
        np.testing.assert_allclose(value, expected, rtol=1e-9, atol=1e-9, err_msg=f"{where}: {key}")


def test_the_vendored_modules_are_upstreams_but_for_relative_imports():
    try:
        dist = metadata.distribution("pybullet_envs_gymnasium")
    except metadata.PackageNotFoundError:
        pytest.skip("upstream pybullet_envs_gymnasium is not installed (the test extra installs it on Python 3.11)")
    assert dist.version == vendored.UPSTREAM_VERSION
    files = {f.name[: -len(".py")]: f for f in dist.files or [] if f.parent.name == "pybullet_envs_gymnasium"}
    here = bullet_reference.Path(vendored.__file__).parent
    for module in vendored.MODULES:
        upstream = files[module].read_text().replace("from pybullet_envs_gymnasium.", "from .")
        ours = (here / f"{module}.py").read_text()
        assert ours == upstream, "".join(difflib.unified_diff(upstream.splitlines(True), ours.splitlines(True)))
