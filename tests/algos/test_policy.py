"""Policies as data: exported from SB3 models and populations, evaluated by one stacked forward, archived.

What a user relies on: a run's stored returns are those of the policies it keeps (the population's
actions are bit-identical to its exported policies' under :class:`PolicyStack`), a member's actions do not
depend on which members are stacked with it, an exported SB3 actor acts as the model's own ``predict``
does (up to float rounding), and an archive is data that refuses to load when damaged.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO, TD3
from stable_baselines3 import SAC as SB3SAC

import algos
import domains
from algos.policy import Policy, PolicyError, PolicyStack, export, from_bytes, to_bytes
from algos.population import Population
from bench.worker import policies


@pytest.fixture(scope="module")
def env():
    e = domains.make("pybullet/double_pendulum", seed=0)
    yield e
    e.close()


def population(env, agent="clac", k=4):
    models = [
        algos.make(agent, env, seed=s, learning_starts=10, batch_size=16, policy_kwargs={"net_arch": [32, 32]})
        for s in range(k)
    ]
    pop = Population(models)
    generator = th.Generator().manual_seed(1)
    with th.no_grad():  # weights unlike a fresh init's, so the comparison is not of near-zero outputs
        for w in pop.actor.weights:
            w.add_(0.3 * th.randn(w.shape, generator=generator))
    return pop


@pytest.mark.parametrize("agent", ["sac", "clac", "mirl"])
def test_the_population_acts_exactly_as_its_exported_policies(env, agent):
    pop = population(env, agent)
    stack = PolicyStack(pop.policies())
    obs = np.random.default_rng(0).normal(size=(pop.K, pop.obs_dim)).astype(np.float32)
    assert np.array_equal(pop.predict(obs, deterministic=True), stack.predict(obs, deterministic=True))
    pop.seed_noise([7, 8, 9, 10])
    stack.seed_noise([7, 8, 9, 10])
    for _ in range(3):  # the noise streams advance alike
        assert np.array_equal(pop.predict(obs, deterministic=False), stack.predict(obs, deterministic=False))


def test_a_members_actions_do_not_depend_on_the_others_in_its_stack(env):
    members = population(env, k=5).policies()
    obs = np.random.default_rng(1).normal(size=(5, members[0].obs_dim)).astype(np.float32)
    together = PolicyStack(members).predict(obs)
    for k in range(5):
        alone = PolicyStack([members[k]]).predict(obs[k : k + 1])
        assert np.array_equal(alone[0], together[k])
    part = PolicyStack([members[1], members[3]]).predict(obs[[1, 3]])
    assert np.array_equal(part, together[[1, 3]])


@pytest.mark.parametrize("make", ["clac", "sac", "td3"])
def test_an_exported_sb3_actor_acts_as_the_models_predict(env, make):
    if make == "td3":
        model = TD3("MlpPolicy", env, seed=0, policy_kwargs={"net_arch": [32, 32]})
    else:
        model = algos.make(make, env, seed=0, policy_kwargs={"net_arch": [32, 32]})
    policy = export(model)
    assert policy.head == ("tanh" if make == "td3" else "squashed_gaussian")
    stack = PolicyStack([policy])
    for obs in np.random.default_rng(2).normal(size=(20, policy.obs_dim)).astype(np.float32):
        mine = stack.predict(obs[None])[0]
        theirs = model.predict(obs, deterministic=True)[0]
        assert np.allclose(mine, theirs, atol=1e-5), (mine, theirs)


def test_what_cannot_be_kept_as_data_is_refused_saying_why(env):
    with pytest.raises(PolicyError, match="has no actor"):
        export(PPO("MlpPolicy", env, seed=0, n_steps=64))
    sde = SB3SAC("MlpPolicy", env, seed=0, use_sde=True)
    with pytest.raises(PolicyError, match="gSDE"):
        export(sde)
    from tests.bench.odd_agents import nan_actions

    with pytest.raises(PolicyError, match="overrides predict, so it is evaluated through its own code"):
        export(nan_actions(env))


def test_a_policy_archive_round_trips_and_a_damaged_one_is_refused(env, tmp_path):
    members = population(env, k=3).policies()
    data = policies.archive({"pybullet/double_pendulum": dict(enumerate(members)), "nchain": {0: members[0]}})
    back = policies.unarchive(data)
    for k, p in enumerate(members):
        q = back["pybullet/double_pendulum"][k]
        assert p.form == q.form and all(np.array_equal(a, b) for a, b in zip(p.weights, q.weights, strict=True))
    with pytest.raises(PolicyError, match="not a policy archive"):
        policies.unarchive(data[: len(data) // 2])  # truncated
    arrays, meta = from_bytes(data)
    arrays["d1.s0.w0"] = arrays["d1.s0.w0"][:, :3]  # a layer that no longer fits its bias
    with pytest.raises(PolicyError, match=re.escape("seed 0: layer 0: weights float32(9, 3) and bias float32(32,)")):
        policies.unarchive(to_bytes(arrays, meta))
    arrays, meta = from_bytes(data)
    arrays["d1.s2.b1"] = np.full_like(arrays["d1.s2.b1"], np.inf)
    with pytest.raises(PolicyError, match="non-finite"):
        policies.unarchive(to_bytes(arrays, meta))


def test_a_policy_file_holds_no_code(env, tmp_path):
    """A pickled object in a policy file is refused (``allow_pickle=False``), never run."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, meta=np.array('{"activation": "relu", "head": "tanh"}'), w0=np.array([object()], dtype=object))
    with pytest.raises(PolicyError, match="not a policy archive"):
        from_bytes(buffer.getvalue())


def test_policy_shapes_are_checked(env):
    good = population(env, k=1).policies()[0]
    with pytest.raises(PolicyError, match="action bounds"):  # the last hidden layer's 32 outputs: 16 actions
        Policy(good.weights[:-1], good.biases[:-1], "relu", "squashed_gaussian", good.low, good.high)
    odd = (*good.weights[:-1], good.weights[-1][:, :1])
    with pytest.raises(PolicyError, match="1 outputs is odd"):
        Policy(odd, (*good.biases[:-1], good.biases[-1][:1]), "relu", "squashed_gaussian", good.low, good.high)
    with pytest.raises(PolicyError, match="unknown activation"):
        Policy(good.weights, good.biases, "sigmoid", "squashed_gaussian", good.low, good.high)


def _bomb(path, floats=2**28):
    """A 2 GB float32 array of zeros, deflated into about a megabyte, beside a valid meta: a zip bomb."""
    import io
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        with archive.open("meta.npy", "w") as f:
            np.lib.format.write_array(f, np.array(json.dumps({"domains": [], "forms": {}})))
        with archive.open("d0-s0-w0.npy", "w", force_zip64=True) as f:
            header = io.BytesIO()
            np.lib.format.write_array_header_1_0(header, {"descr": "<f4", "fortran_order": False, "shape": (floats,)})
            f.write(header.getvalue())
            chunk = bytes(2**24)
            for _ in range(floats * 4 // len(chunk)):
                f.write(chunk)


def test_a_zip_bomb_is_refused_from_its_headers_with_bounded_memory(tmp_path):
    """A 2 GB array deflated into a small policies.npz once made verify use 2.5 GB before refusing it. Each
    member's .npy header is read before any array: the archive is refused, and the peak memory of the process
    that reads it grows by far less than the array."""
    bomb = tmp_path / "policies.npz"
    _bomb(bomb)
    assert bomb.stat().st_size < 16 * 1024 * 1024
    script = (
        "import resource, sys\n"
        "from bench.worker import policies\n"
        "from algos.policy import PolicyError\n"
        "data = open(sys.argv[1], 'rb').read()\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "try:\n"
        "    policies.unarchive(data)\n"
        "except PolicyError as err:\n"
        "    print('refused:', err)\n"
        "print('grew_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)\n"
    )
    done = subprocess.run([sys.executable, "-c", script, str(bomb)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "refused:" in done.stdout and "expands like a zip bomb" in done.stdout
    grew_kb = int(done.stdout.split("grew_kb")[1])
    assert grew_kb < 64 * 1024, done.stdout  # under 64 MB, against the 2 GB array
