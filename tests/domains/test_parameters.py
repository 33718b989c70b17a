"""Robot parameters reach the engine, change the physics, and never leak into the next episode."""

import dataclasses
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import domains
from domains import ParametrisedEnv

ROBOTS = [d for d in domains.list_domains() if d != "nchain"]
ROBOT_PARAMS = [(d, p) for d in ROBOTS for p in domains.get(d).parameter_names]


def rollout(env, seed, n=60, params=None):
    """Observations and rewards of ``n`` steps of a fixed random action sequence."""
    obs, info = env.reset(seed=seed, options={"params": params} if params else None)
    rng = np.random.default_rng(123)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, r, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        observations.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), info


def same(a, b):
    return a[0].shape == b[0].shape and np.allclose(a[0], b[0]) and np.allclose(a[1], b[1])


@pytest.fixture(scope="module")
def nominal_rollouts():
    return {d: rollout(domains.make(d), seed=0) for d in ROBOTS if domains.unavailable(d) is None}


@pytest.mark.parametrize("domain_id, name", ROBOT_PARAMS)
@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_factor_reaches_the_engine_and_changes_the_trajectory(domain_id, name, factor, nominal_rollouts):
    nominal_physics = nominal_rollouts[domain_id][2]["physics"]
    env = domains.make(domain_id, params={name: factor})
    shifted = rollout(env, seed=0)
    info = shifted[2]
    assert info["params"][name] == factor
    np.testing.assert_allclose(info["physics"][name], np.multiply(nominal_physics[name], factor), rtol=1e-9)
    for other in domains.get(domain_id).parameter_names:
        if other != name:
            assert info["params"][other] == 1.0
            np.testing.assert_allclose(info["physics"][other], nominal_physics[other])
    assert not same(shifted, nominal_rollouts[domain_id]), f"{name}={factor} did not change the trajectory"


@pytest.mark.parametrize("domain_id, name", ROBOT_PARAMS)
def test_nothing_leaks_into_the_next_episode(domain_id, name):
    shifted_first, nominal_first = domains.make(domain_id), domains.make(domain_id)
    rollout(shifted_first, seed=1, params={name: 1.1})
    rollout(nominal_first, seed=1)
    after_shift, after_nominal = rollout(shifted_first, seed=0), rollout(nominal_first, seed=0)
    assert after_shift[2]["params"] == after_nominal[2]["params"]
    assert after_shift[2]["physics"] == after_nominal[2]["physics"]
    assert same(after_shift, after_nominal)


@pytest.mark.parametrize("domain_id", ROBOTS)
def test_nominal_domain_behaves_as_the_environment_it_wraps(domain_id, nominal_rollouts):
    raw_id = domains.get(domain_id).raw_id
    raw = gym.make(raw_id)
    # PyBullet's first episode after loading the robot differs slightly from every later one with
    # the same seed; capbench connects with one reset at build time, so all its episodes are alike.
    raw.reset()
    assert same(rollout(raw, seed=0), nominal_rollouts[domain_id])
    assert raw.observation_space == domains.make(domain_id).observation_space


def test_pybullet_double_pendulum_force_override_matches_the_shipped_literal():
    env = domains.make("pybullet/double_pendulum")
    assert env.unwrapped.robot.cart_force == 200.0
    strong = rollout(domains.make("pybullet/double_pendulum", params={"force": 1.1}), seed=0)
    assert strong[2]["physics"]["force"] == pytest.approx(220.0)


@pytest.mark.parametrize("domain_id", ROBOTS)
def test_same_seed_same_draws_and_observations(domain_id):
    a, b = domains.make(domain_id, split="extreme", seed=7), domains.make(domain_id, split="extreme", seed=7)
    c = domains.make(domain_id, split="extreme", seed=8)
    for _ in range(3):
        ra, rb, rc = rollout(a, seed=None, n=20), rollout(b, seed=None, n=20), rollout(c, seed=None, n=20)
        assert ra[2]["params"] == rb[2]["params"] != rc[2]["params"]
        assert same(ra, rb)
    a.reset(seed=3)
    b.reset(seed=3)
    assert rollout(a, seed=None)[2]["params"] == rollout(b, seed=None)[2]["params"]


@pytest.mark.parametrize("domain_id", ROBOTS)
def test_split_draws_are_applied_every_reset(domain_id):
    env = domains.make(domain_id, split="random", seed=0)
    split = domains.splits(domain_id)["random"]
    draws = []
    for _ in range(5):
        _, info = env.reset()
        assert split.contains(info["params"])
        draws.append(tuple(info["params"].values()))
    assert len(set(draws)) == 5


def test_fixed_params_and_reset_options():
    env = domains.make("mujoco/ant", params={"friction": 1.08}, seed=0)
    _, info = env.reset()
    assert info["params"] == {"friction": 1.08, "torso_mass": 1.0, "force": 1.0, "gravity": 1.0}
    np.testing.assert_allclose(info["physics"]["friction"], 1.08)
    _, info = env.reset(options={"params": {"gravity": 1.05}})
    assert info["params"]["gravity"] == 1.05 and info["params"]["friction"] == 1.08
    assert info["physics"]["gravity"] == pytest.approx(9.81 * 1.05)
    _, info = env.reset()  # an option lasts one episode
    assert info["params"]["gravity"] == 1.0


@pytest.mark.parametrize("domain_id", domains.list_domains())
def test_eval_manifest_is_frozen_across_processes(domain_id):
    here = domains.eval_manifest(domain_id, "extreme", n=5, seed=11)
    code = f"import json, domains; print(json.dumps(domains.eval_manifest({domain_id!r}, 'extreme', n=5, seed=11)))"
    there = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert there == here
    assert domains.eval_manifest(domain_id, "extreme", n=5, seed=12) != here
    assert all(domains.splits(domain_id)["extreme"].contains(d) for d in here)


def test_manifest_draws_are_what_the_episode_applies():
    manifest = domains.eval_manifest("pybullet/ant", "extreme", n=3, seed=0)
    env = domains.make("pybullet/ant")
    for draw in manifest:
        _, info = env.reset(options={"params": draw})
        assert info["params"] == draw


@pytest.mark.parametrize("domain_id", ROBOTS)
@pytest.mark.parametrize("split", [None, "random"])
def test_check_env(domain_id, split):
    check_env(domains.make(domain_id, split=split, seed=0), skip_render_check=True)


@pytest.mark.parametrize("domain_id", domains.list_domains())
def test_registered_with_gymnasium(domain_id):
    env = gym.make(domains.gym_id(domain_id), split="random", seed=0)
    _, info = env.reset()
    assert domains.splits(domain_id)["random"].contains(info["params"])
    assert gym.make("capbench/pybullet-ant-v0").spec.id == "capbench/pybullet-ant-v0"


def test_gymnasiums_module_form_makes_a_domain_in_a_fresh_interpreter():
    """``gym.make("domains:capbench/...")`` imports ``domains`` itself (README, docs/domains.md); the bare id
    needs ``domains`` imported first, and says so as gymnasium does."""
    import subprocess
    import sys

    code = (
        "import gymnasium as gym\n"
        "try:\n    gym.make('capbench/pybullet-double-pendulum-v0')\n"
        "except gym.error.NamespaceNotFound:\n    print('bare id: not found')\n"
        "env = gym.make('domains:capbench/pybullet-double-pendulum-v0', split='extreme')\n"
        "obs, info = env.reset(seed=0)\n"
        "import domains\n"
        "extreme = domains.splits('pybullet/double_pendulum')['extreme']\n"
        "print(env.spec.id, obs.shape, extreme.contains(info['params']))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.splitlines()[-2:] == ["bare id: not found", "capbench/pybullet-double-pendulum-v0 (9,) True"]


def test_a_parameter_that_does_not_take_effect_raises():
    domain = domains.get("pybullet/ant")
    broken = tuple(
        dataclasses.replace(p, write=lambda u, v: None) if p.name == "torso_mass" else p for p in domain.parameters
    )
    env = ParametrisedEnv(domain.build(), dataclasses.replace(domain, parameters=broken), params={"torso_mass": 1.1})
    with pytest.raises(RuntimeError, match="'torso_mass' of 'pybullet/ant' did not take effect"):
        env.reset(seed=0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"domain_id": "ant"}, "unknown domain 'ant'; known: nchain, pybullet/ant"),
        ({"domain_id": "mujoco/ant", "split": "hard"}, "unknown split 'hard'.*known: train, random, extreme"),
        ({"domain_id": "mujoco/ant", "params": {"mass": 1.0}}, "unknown parameter 'mass'.*known: friction, torso_mass"),
        ({"domain_id": "mujoco/ant", "params": {"gravity": -1.0}}, "'gravity' must be a finite positive"),
        ({"domain_id": "mujoco/ant", "params": {"gravity": float("nan")}}, "'gravity' must be a finite positive"),
        ({"domain_id": "mujoco/ant", "params": {"gravity": float("inf")}}, "'gravity' must be a finite positive"),
        ({"domain_id": "mujoco/ant", "params": {"force": 0.0}}, "'force' must be a finite positive"),
        # once an OverflowError traceback; the message names the number without printing 400 digits
        ({"domain_id": "mujoco/ant", "params": {"friction": 10**400}}, r"must be a finite .* \(401 characters\)"),
        ({"domain_id": "mujoco/ant", "params": {"force": 1e6}}, r"\[0.01, 10.0\]"),
        ({"domain_id": "mujoco/ant", "params": {"force": "strong"}}, "'force' must be a number; got 'strong'"),
        ({"domain_id": "mujoco/ant", "params": [1.0]}, "must be a mapping"),
    ],
)
def test_bad_input_names_what_was_wrong(kwargs, match):
    with pytest.raises(ValueError, match=match):
        domains.make(**kwargs)


def test_bad_reset_option_is_refused_and_the_env_still_works():
    env = domains.make("mujoco/double_pendulum", seed=0)
    with pytest.raises(ValueError, match="unknown parameter 'friction'"):
        env.reset(options={"params": {"friction": 1.0}})
    _, info = env.reset()
    assert info["params"]["force"] == 1.0


def test_bad_manifest_requests():
    with pytest.raises(ValueError, match="unknown split"):
        domains.eval_manifest("nchain", "test", n=3)
    with pytest.raises(ValueError, match="positive number of draws"):
        domains.eval_manifest("nchain", "random", n=0)


MASSES = [(d, p) for d, p in ROBOT_PARAMS if p.endswith("_mass")]


@pytest.mark.parametrize("domain_id, name", MASSES)
def test_a_mass_factor_scales_mass_and_inertia_together_in_every_engine(domain_id, name, nominal_rollouts):
    """One meaning in PyBullet, gymnasium MuJoCo and dm_control: a heavier body of the same shape."""
    nominal = np.asarray(nominal_rollouts[domain_id][2]["physics"][name])
    assert nominal.shape == (4,) and (nominal > 0).all()  # [mass, Ixx, Iyy, Izz], read from the engine
    _, info = domains.make(domain_id, params={name: 0.9}).reset(seed=0)
    np.testing.assert_allclose(info["physics"][name], 0.9 * nominal, rtol=1e-9)


@pytest.mark.parametrize("domain_id", [*ROBOTS, "nchain"])
def test_observed_params_are_the_factors_read_back_from_the_engine(domain_id):
    """``observe_params=True``: the observation ends with each factor parameter's factor in force, the engine's
    value read back over its nominal, the same at every step of the episode, and new at the next reset."""
    env = domains.make(domain_id, split="extreme", seed=3, observe_params=True)
    hidden = domains.make(domain_id, split="extreme", seed=3)
    names = domains.observed_names(domain_id)
    assert names == [p.name for p in domains.get(domain_id).parameters if p.kind == "factor"]
    nominal = domains.make(domain_id, seed=0)
    _, base = nominal.reset(seed=0)
    for _ in range(2):
        obs, info = env.reset()
        plain, _ = hidden.reset()
        read_back = []
        for name in names:
            got, ref = np.asarray(info["physics"][name], float), np.asarray(base["physics"][name], float)
            read_back.append(np.mean(got[ref != 0] / ref[ref != 0]))
        np.testing.assert_allclose(obs[-len(names) :], read_back, rtol=1e-6)
        np.testing.assert_allclose(obs[-len(names) :], [info["params"][n] for n in names], rtol=1e-6)
        np.testing.assert_array_equal(obs[: -len(names)], np.asarray(plain).reshape(-1).astype(obs.dtype))
        assert env.observation_space.contains(obs)
        stepped, *_ = env.step(env.action_space.sample())
        np.testing.assert_array_equal(stepped[-len(names) :], obs[-len(names) :])
    check_env(domains.make(domain_id, split="random", seed=0, observe_params=True), skip_render_check=True)
