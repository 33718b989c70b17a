"""Split sampling: draws lie in their split, extreme avoids random, sides follow their widths."""

import numpy as np
import pytest

import domains
from domains import Split
from domains.splits import band_splits

pytestmark = pytest.mark.declaration  # splits need no engine: run for every domain on every Python

ROBOTS = [d for d in domains.list_domains() if d != "nchain"]


@pytest.mark.parametrize("domain_id", domains.list_domains())
@pytest.mark.parametrize("split", ["train", "random", "extreme"])
def test_every_draw_lies_in_its_split(domain_id, split):
    s = domains.splits(domain_id)[split]
    rng = np.random.default_rng(0)
    draws = [s.sample(rng) for _ in range(2000)]
    assert all(s.contains(d) for d in draws)
    assert set(draws[0]) == set(s.intervals)


@pytest.mark.parametrize("domain_id", ROBOTS)
def test_extreme_draws_are_never_inside_the_random_band(domain_id):
    sp = domains.splits(domain_id)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        draw = sp["extreme"].sample(rng)
        for name, value in draw.items():
            ((lo, hi),) = sp["random"].intervals[name]
            assert not lo < value < hi, (name, value)


def test_train_is_the_nominal_point():
    for domain_id in domains.list_domains():
        train = domains.splits(domain_id)["train"]
        assert train.sample(np.random.default_rng(0)) == {n: 1.0 for n in train.intervals}


def test_side_frequencies_follow_the_widths():
    s = Split("uneven", {"x": ((0.5, 0.6), (1.0, 1.3))})  # widths 0.1 and 0.3
    rng = np.random.default_rng(2)
    xs = np.array([s.sample(rng)["x"] for _ in range(20000)])
    low = xs <= 0.6
    se = np.sqrt(0.25 * 0.75 / xs.size)
    assert abs(low.mean() - 0.25) < 4 * se
    # uniform within each side: the mean is the midpoint (uniform std / sqrt(n) tolerance)
    assert abs(xs[low].mean() - 0.55) < 4 * 0.1 / np.sqrt(12 * low.sum())
    assert abs(xs[~low].mean() - 1.15) < 4 * 0.3 / np.sqrt(12 * (~low).sum())


def test_paper_extreme_sides_are_equally_likely():
    s = domains.splits("pybullet/ant")["extreme"]
    rng = np.random.default_rng(3)
    force = np.array([s.sample(rng)["force"] for _ in range(20000)])
    assert abs((force < 1).mean() - 0.5) < 4 * np.sqrt(0.25 / force.size)


def test_paper_factor_table():
    sp = domains.splits("pybullet/ant")
    assert sp["random"].intervals["friction"] == ((0.95, 1.05),)
    assert sp["extreme"].intervals["gravity"] == ((0.90, 0.95), (1.05, 1.10))
    assert sp["random"].intervals["force"] == ((0.84, 1.16),)
    assert sp["extreme"].intervals["force"] == ((0.76, 0.84), (1.16, 1.24))
    assert domains.splits("mujoco/ant")["extreme"] == sp["extreme"]
    pend = domains.splits("pybullet/double_pendulum")
    assert pend["random"].intervals["force"] == ((0.95, 1.05),)
    nchain = domains.splits("nchain")
    assert nchain["extreme"].intervals == {"beta_a": ((1.10, 1.25),), "beta_b": ((0.75, 0.90),)}


@pytest.mark.parametrize("bad", [((1.1, 1.0),), ((0.0, 1.0),), ((float("nan"), 1.0),), ()])
def test_malformed_intervals_are_refused(bad):
    with pytest.raises(ValueError, match="x"):
        Split("bad", {"x": bad})


def test_band_splits_json_shape():
    sp = band_splits(["a"])
    assert sp["train"].to_json() == {"a": [[1.0, 1.0]]}
    assert sp["extreme"].to_json() == {"a": [[0.90, 0.95], [1.05, 1.10]]}
