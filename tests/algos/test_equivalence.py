"""Same seed, same batch: SAC equals SB3's SAC; CLAC at beta 0 equals SAC at alpha 0; they differ otherwise."""

import numpy as np
import stable_baselines3 as sb3
import torch as th

import algos
from tests.algos.conftest import fill_buffer


def one_update(agent, steps=1, seed=0):
    """Train ``steps`` gradient steps on a fixed buffer with fixed sampling noise; return the logged values."""
    fill_buffer(agent)
    np.random.seed(seed)  # the replay buffer samples with numpy's global generator
    th.manual_seed(seed)  # the actor samples with torch's
    return [agent._gradient_step(agent.replay_buffer.sample(64), 0) for _ in range(steps)]


def params(agent):
    return [p.detach().clone() for p in agent.policy.parameters()]


def test_sac_updates_equal_sb3_sac(chain, monkeypatch):
    """Three of our SAC's updates equal SB3's SAC's, SB3's minibatches and noise drawn as ours draws them
    (indices from ``default_rng(seed)``, noise from a torch generator seeded with ``seed``)."""
    import torch.distributions.normal as normal_module

    for ent_coef in (0.5, "auto"):
        ours = algos.SAC("MlpPolicy", chain, seed=3, ent_coef=ent_coef, batch_size=64)
        theirs = sb3.SAC("MlpPolicy", chain, seed=3, ent_coef=ent_coef, batch_size=64)
        rng, generator = np.random.default_rng(0), th.Generator().manual_seed(0)
        buffer = theirs.replay_buffer

        def sample(batch_size, env=None, buffer=buffer, rng=rng):
            return buffer._get_samples(rng.integers(0, buffer.pos, size=batch_size), env=env)

        monkeypatch.setattr(buffer, "sample", sample)
        monkeypatch.setattr(
            normal_module,
            "_standard_normal",
            lambda shape, dtype=None, device=None, g=generator: th.randn(shape, generator=g, dtype=dtype),
        )
        for agent in (ours, theirs):
            fill_buffer(agent)
            agent.set_random_seed(0)
            agent.learning_starts = 0
            agent._setup_learn(10)  # SB3's own logger set-up, as learn() does
            agent.train(gradient_steps=3, batch_size=64)
        for a, b in zip(params(ours), params(theirs), strict=True):
            th.testing.assert_close(a, b)
        if ent_coef == "auto":
            # ours is one member's [1, 1, 1], SB3's alpha a (1,) tensor
            th.testing.assert_close(ours.coefficient.log_value.detach().reshape(1), theirs.log_ent_coef.detach())


def test_clac_at_beta_zero_equals_sac_at_alpha_zero(chain):
    for value_network in (False, True):
        clac = algos.CLAC("MlpPolicy", chain, seed=1, mut_inf_coef=0.0, value_network=value_network)
        sac = algos.SAC("MlpPolicy", chain, seed=1, ent_coef=0.0, value_network=value_network)
        clac.marginal.update(th.tensor([0.3]), th.tensor([0.2]))
        c, s = one_update(clac, steps=2), one_update(sac, steps=2)
        for key in ("target_q", "critic_loss", "actor_loss"):
            assert [x[key] for x in c] == [x[key] for x in s], key
        for a, b in zip(params(clac), params(sac), strict=True):
            th.testing.assert_close(a, b)


def test_clac_and_sac_differ_with_a_positive_coefficient_and_a_non_uniform_marginal(chain):
    clac = algos.CLAC("MlpPolicy", chain, seed=1, mut_inf_coef=0.5)
    sac = algos.SAC("MlpPolicy", chain, seed=1, ent_coef=0.5)
    clac.marginal.update(th.tensor([0.8]), th.tensor([0.05]))
    (c,), (s,) = one_update(clac), one_update(sac)
    assert c["target_q"] != s["target_q"]
    assert c["actor_loss"] != s["actor_loss"]
    assert c["mutual_information"] > 0


def test_clac_information_is_the_kl_term_in_the_target(chain):
    """The soft target subtracts beta * I(s', a'): a larger beta lowers the target by beta * E[I]."""
    targets = {}
    for beta in (0.0, 1.0):
        clac = algos.CLAC("MlpPolicy", chain, seed=2, mut_inf_coef=beta)
        clac.marginal.update(th.tensor([0.8]), th.tensor([0.05]))
        ((targets[beta]),) = one_update(clac)
    assert targets[1.0]["target_q"] < targets[0.0]["target_q"]


def test_value_network_form_regresses_q_on_the_value_target(chain):
    agent = algos.CLAC("MlpPolicy", chain, seed=4, mut_inf_coef=0.5, value_network=True)
    agent.marginal.update(th.tensor([0.0]), th.tensor([0.5]))
    fill_buffer(agent)
    np.random.seed(0)
    batch = agent.replay_buffer.sample(64)
    with th.no_grad():
        expected = batch.rewards + (1 - batch.dones) * agent.gamma * agent.value_net_target(batch.next_observations)
    out = agent._gradient_step(batch, 0)
    assert out["target_q"] == expected.mean().item()
    assert out["value_loss"] > 0
    before = [p.clone() for p in agent.critic_target.parameters()]
    agent._gradient_step(batch, 0)
    # v1 form: the Polyak target is V', the target critics are not used
    assert all(th.equal(a, b) for a, b in zip(before, agent.critic_target.parameters(), strict=True))
