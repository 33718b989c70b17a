"""The population trainer: members learn, state round-trips, unsupported settings are refused, bf16 and CUDA.

That its members do exactly what the SB3 agents do (gradients, consecutive updates, whole trajectories)
is tests/algos/test_trainers_agree.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

import algos
import algos.base
import domains
from algos.population import Batch, Population, UnsupportedModel
from tests.algos.test_learning import evaluate

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

K, B = 3, 64
COEF = {"sac": "ent_coef", "clac": "mut_inf_coef", "mirl": "mut_inf_coef"}


def parameters(model):
    """Every tensor one update changes: policy (actor, critics, targets), value networks, coefficient."""
    out = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    if model.value_net is not None:
        out |= {f"value.{k}": v for k, v in model.value_net.state_dict().items()}
        out |= {f"value_target.{k}": v for k, v in model.value_net_target.state_dict().items()}
    out["log_coef"] = model.coefficient.log_value.detach()
    return {k: v.detach().double().clone() for k, v in out.items()}


def chain_population(agent, members=3, **extra):
    envs = [
        domains.make("nchain", params={"hidden_values": [0.2, 0.3, 0.25, 0.4, 0.35]}, seed=k) for k in range(members)
    ]
    small = {"policy_kwargs": {"net_arch": [64, 64]}, "batch_size": 64, COEF[agent]: 0.1, **extra}
    models = [algos.make(agent, envs[k], seed=k, **small) for k in range(members)]
    return envs, models, Population(models)


@pytest.mark.parametrize("agent", ["sac", "clac", "mirl"])
def test_every_member_of_a_population_learns_the_chain(agent):
    """As the SB3 agents do (tests/algos/test_learning.py): deterministic return >= -10 after 3,000 steps."""
    envs, models, population = chain_population(agent, value_network=agent == "clac")
    episodes = [[] for _ in models]
    population.learn(envs, 3000, on_episode=lambda k, t, r, n: episodes[k].append((t, r, n)))
    for k, model in enumerate(models):
        exported = population.export(k, model)
        assert exported.num_timesteps == 3000
        assert evaluate(exported, envs[k], episodes=1) >= -10.0, f"member {k}"  # one greedy episode, seed 1000
        assert episodes[k] and episodes[k][-1][0] <= 3000
    assert len({round(e[-1][1], 6) for e in map(list, episodes)} | {len(e) for e in episodes}) > 1  # members differ


def test_a_restored_population_continues_exactly(tmp_path):
    envs, models, population = chain_population("clac", value_network=True, learning_starts=50)
    population.learn(envs, 200)
    tensors, attributes, arrays, position = population.state()
    th.save(tensors, tmp_path / "state.pt")
    np.savez(tmp_path / "replay.npz", **arrays)
    population.start_episodes(envs, seeds=[7, 8, 9])
    population.learn(envs, 100)
    expected = parameters(population.export(0, models[0]))

    envs2, models2, fresh = chain_population("clac", value_network=True, learning_starts=50)
    with np.load(tmp_path / "replay.npz", allow_pickle=False) as replay:
        saved = {k: replay[k] for k in replay.files}
    fresh.restore(th.load(tmp_path / "state.pt", weights_only=True), attributes, saved, position)
    fresh.start_episodes(envs2, seeds=[7, 8, 9])
    fresh.learn(envs2, 100)
    got = parameters(fresh.export(0, models2[0]))
    assert all(th.equal(expected[n], got[n]) for n in expected)


def test_settings_the_population_does_not_implement_are_refused():
    env = domains.make("nchain", seed=0)
    with pytest.raises(UnsupportedModel, match=r"train_freq.*--trainer sb3"):
        Population([algos.make("sac", env, seed=0, train_freq=4)])
    with pytest.raises(UnsupportedModel, match="share every setting"):
        Population([algos.make("sac", env, seed=0), algos.make("sac", env, seed=1, gamma=0.9)])
    with pytest.raises(ValueError, match="unknown precision 'fp8'"):
        Population([algos.make("sac", env, seed=0)], precision="fp8")


def updated_members(precision, device="cpu", value_network=True):
    """Three CLAC members after one update on the same batch and noise, in the given precision and device."""
    env = domains.make("pybullet/double_pendulum", split="train", seed=0)
    models = [algos.make("clac", env, seed=k, value_network=value_network) for k in range(K)]
    rng = np.random.default_rng(0)
    for m in models:
        m.marginal.update(th.tensor(rng.normal(size=1), dtype=th.float32), th.tensor([0.5]))
    population = Population(models, precision=precision, device=device)
    g = th.Generator().manual_seed(0)

    def randn(*shape):
        return th.randn(*shape, generator=g).to(device)

    batch = Batch(
        randn(K, B, 9), randn(K, B, 1).tanh(), randn(K, B, 9), randn(K, B, 1), th.zeros(K, B, 1, device=device)
    )
    population.update(batch, (randn(K, B, 1), randn(K, B, 1)))
    return population, [parameters(population.export(k, m)) for k, m in enumerate(models)], models


def test_bf16_keeps_master_weights_and_outputs_in_fp32_and_moves_at_most_an_adam_step_from_fp32():
    _, exact, _ = updated_members("fp32")
    bf16, rounded, models = updated_members("bf16")
    assert all(p.dtype == th.float32 for p in bf16.actor.parameters())
    mean, log_std = bf16.policy(th.randn(K, 4, 9))
    assert mean.dtype == log_std.dtype == th.float32  # the output layers run in fp32
    lr = models[0].lr_schedule(1)
    for a, b in zip(exact, rounded, strict=True):
        worst = max(float((a[n] - b[n]).abs().max()) for n in a if n != "log_coef")
        assert 0 < worst <= 2 * lr * 1.001  # bf16 can flip an Adam step's sign, never more
        assert any(not th.equal(a[n], b[n]) for n in a)


@pytest.mark.skipif(not th.cuda.is_available(), reason="needs CUDA")
def test_a_cuda_population_updates_as_the_cpu_one():
    _, cpu, _ = updated_members("fp32")
    _, cuda, _ = updated_members("fp32", device="cuda")
    for a, b in zip(cpu, cuda, strict=True):
        assert max(float((a[n] - b[n].cpu()).abs().max()) for n in a) < 1e-4


def test_native_bf16_reads_the_cpu_flags(tmp_path):
    """AMX-BF16 or AVX512-BF16 among the flags: native; AVX-512 alone (Skylake): emulated; no flags: unknown."""
    from algos.population import native_bf16

    def cpuinfo(text):
        path = tmp_path / "cpuinfo"
        path.write_text(text)
        return path

    skylake = "processor\t: 0\nflags\t\t: fpu sse avx2 avx512f avx512bw avx512vl\n"
    sapphire = "processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16 amx_tile amx_bf16 amx_int8\n"
    cooper = "processor\t: 0\nflags\t\t: avx512f avx512_bf16\n"
    assert native_bf16(cpuinfo(skylake)) is False
    assert native_bf16(cpuinfo(sapphire)) is True
    assert native_bf16(cpuinfo(cooper)) is True
    assert native_bf16(cpuinfo("processor\t: 0\nFeatures\t: fp asimd bf16\n")) is None  # an ARM listing: unknown
    assert native_bf16(tmp_path / "absent") is None
