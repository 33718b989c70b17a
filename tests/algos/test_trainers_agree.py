"""The two trainers run one agent definition: a population's members do what the SB3 agents do.

Three checks, each of member k of a population against the ``algos.CLAC/SAC/MIRL`` agent built with
the same seed, for every agent, both value-network forms and fixed and automatic coefficients:

1. **Gradients** before the optimiser, update by update, on the same minibatches and noise
   (float64 < 1e-10, float32 < 1e-5), and
2. **parameters after several consecutive updates**, Adam's state carried (the same bounds);
3. **whole training trajectories** in float64: ``learn()`` for 600 steps (500 updates) from the same seeds
   gives the same transitions, losses and final weights; every agent and form on the N-chain and on the
   PyBullet pendulum, each (agent, form, coefficient) case on one of the two.

The trajectories are not equal to the bit: SB3's ``nn.Linear`` and the population's ``baddbmm`` sum
in different orders, Adam at its ``eps`` turns the 1e-17 differences of near-cancelling gradients
into 1e-13 steps, and the float32 cast of the actions flips a last bit now and then, which the
physics carries on (the pendulum is chaotic enough to grow such a flip to 1e-4 within an episode).
And a ReLU unit whose pre-activation sits at zero to within rounding gets a gradient in one trainer
and none in the other, after which Adam moves its weights up to a full step apart: so the final
weights are compared as the fraction of entries more than 1e-6 apart, and the final networks by their
outputs on the states and actions of the buffer. Measured over the 12 cases (docs/agents.md), at 600
steps: transitions within 4.8e-7, losses within 7.3e-8 relative, outputs within 9.7e-9 relative,
coefficients within 1.7e-10, at most 0.04% of the weight entries apart; at the 1,000 steps the test ran
until 2026-12-17 (over 24 cases): 1.7e-4, 1.8e-5, 3.9e-6, 3e-9 and 0.64%. The bounds
(:data:`TRAJECTORY_TOLERANCE`) sit above the worst of either, and each check is shown to fail on a
deliberately broken population (one member's loss scaled by 1.01, MIRL's decay skipped, the marginal
updated one step late) by 25x to 10^5x its bound at 600 steps (:data:`BROKEN`; the trajectory ones
against the SB3 agents of the trajectory test of the same case, trained once for both).
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import stable_baselines3.common.policies as sb3_policies
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples

import algos
import algos.base
import algos.update
import domains
from algos.clac import Information
from algos.mirl import DecayingInformation
from algos.population import Batch, Population
from algos.stacked import linears

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

K, B, UPDATES = 3, 64, 4
COEF = {"sac": "ent_coef", "clac": "mut_inf_coef", "mirl": "mut_inf_coef"}
CASES = [(a, vn, c) for a in ("sac", "clac", "mirl") for vn in (False, True) for c in ("fixed", "auto")]
CASE_IDS = [f"{a}-{'v1' if vn else 'modern'}-{c}" for a, vn, c in CASES]
DTYPES = [(th.float64, 1e-10), (th.float32, 1e-5)]
TRAJECTORY_STEPS = 600
#: transitions: max abs difference; losses, outputs (the final networks on the buffer's states and actions):
#: max difference relative to max(1, |value|); coefficient: max abs difference of log coef; weights_apart:
#: the fraction of weight entries more than 1e-6 apart (see the module docstring on ReLU units)
TRAJECTORY_TOLERANCE = {
    "transitions": 1e-3,
    "losses": 1e-4,
    "outputs": 1e-4,
    "coefficient": 1e-6,
    "weights_apart": 0.01,
}
SMALL = {"policy_kwargs": {"net_arch": [32, 32]}, "batch_size": 32, "learning_starts": 100}


def kwargs(agent, value_network, coef):
    out = {"value_network": value_network, COEF[agent]: 0.3 if coef == "fixed" else "auto_0.7"}
    if coef == "auto" and agent != "sac":
        out["target_capacity"] = 0.5
    return out


def to_dtype(model, dtype):
    if dtype == th.float64:
        model.policy.double()
        if model.value_net is not None:
            model.value_net.double()
            model.value_net_target.double()
        model.coefficient.log_value.data = model.coefficient.log_value.data.double()
        if model.marginal is not None:
            model.marginal.mean, model.marginal.var = model.marginal.mean.double(), model.marginal.var.double()
    return model


@pytest.fixture
def keep_float64(monkeypatch):
    """SB3 casts observations to float32 before its networks; a float64 comparison keeps them float64."""

    def keep(dtype):
        if dtype == th.float64:
            patched = lambda obs, space, normalize_images=True: obs.double()  # noqa: E731
            monkeypatch.setattr(sb3_policies, "preprocess_obs", patched)
            monkeypatch.setattr(algos.base, "preprocess_obs", patched)

    return keep


# --- what is compared --------------------------------------------------------------------------


def layers_of(model):
    """An SB3 agent's networks as ``{name: [(weight [out, in], bias [out]), ...]}``, the actor's head as one layer."""
    actor = [(lin.weight, lin.bias) for lin in linears(model.actor.latent_pi)]
    mu, log_std = model.actor.mu, model.actor.log_std
    actor.append((th.cat([mu.weight, log_std.weight]), th.cat([mu.bias, log_std.bias])))
    nets = {"actor": actor}
    for c, q in enumerate(model.critic.q_networks):
        nets[f"critic{c}"] = [(lin.weight, lin.bias) for lin in linears(q)]
    if model.value_net is not None:
        nets["value"] = [(lin.weight, lin.bias) for lin in linears(model.value_net)]
    return nets


def member_layers(population, k, grad=False):
    """Member k's networks in :func:`layers_of`'s layout, its parameters or their gradients."""

    def take(stack, index):
        pick = (lambda t: t.grad) if grad else (lambda t: t)
        return [(pick(w)[index].T, pick(b)[index, 0]) for w, b in zip(stack.weights, stack.biases, strict=True)]

    nets = {"actor": take(population.actor, k)}
    for c in range(population.n_critics):
        nets[f"critic{c}"] = take(population.critic, k * population.n_critics + c)
    if population.value_net is not None:
        nets["value"] = take(population.value_net, k)
    return nets


def worst(reference, other):
    return max(
        float((a.detach().double() - b.detach().double()).abs().max())
        for name in reference
        for pair_a, pair_b in zip(reference[name], other[name], strict=True)
        for a, b in zip(pair_a, pair_b, strict=True)
    )


def _grad_layers(model):
    """:func:`layers_of` with gradients: the actor's head from its two layers' gradients."""
    actor = [(lin.weight.grad, lin.bias.grad) for lin in linears(model.actor.latent_pi)]
    mu, log_std = model.actor.mu, model.actor.log_std
    actor.append((th.cat([mu.weight.grad, log_std.weight.grad]), th.cat([mu.bias.grad, log_std.bias.grad])))
    nets = {"actor": actor}
    for c, q in enumerate(model.critic.q_networks):
        nets[f"critic{c}"] = [(lin.weight.grad, lin.bias.grad) for lin in linears(q)]
    if model.value_net is not None:
        nets["value"] = [(lin.weight.grad, lin.bias.grad) for lin in linears(model.value_net)]
    return nets


@contextlib.contextmanager
def broken(kind):
    """A deliberately broken population (the SB3 agents are never run inside this)."""
    patch = pytest.MonkeyPatch()
    if kind == "loss_scaled":  # member 1's critic loss scaled by 1.01
        original = algos.update.losses.critic_loss

        def scaled(qs, target):
            loss = original(qs, target)
            if loss.dim() == 1 and len(loss) > 1:
                loss = loss * th.tensor([1.0, 1.01] + [1.0] * (len(loss) - 2), dtype=loss.dtype)
            return loss

        patch.setattr(algos.update.losses, "critic_loss", scaled)
    elif kind == "decay_skipped":
        patch.setattr(DecayingInformation, "after_step", lambda self, *args, **kw: None)
    elif kind == "marginal_late":  # each state's moments folded in one step after it was acted in
        original_observe = Information.observe
        pending: list = []

        def late(self, marginal, mean, var):
            pending.append((mean.clone(), var.clone()))
            if len(pending) > 1:
                original_observe(self, marginal, *pending.pop(0))
            elif not marginal.started:  # the cost needs a started marginal
                original_observe(self, marginal, mean, var)
                pending.clear()

        patch.setattr(Information, "observe", late)
    try:
        yield
    finally:
        patch.undo()


# --- 1 and 2: gradients and consecutive updates --------------------------------------------------


def updates_differences(agent, value_network, coef, dtype, breakage=None):
    """``(worst gradient difference, worst parameter difference after UPDATES updates, how far they moved)``."""
    env = domains.make("pybullet/double_pendulum", split="train", seed=0)
    rng = np.random.default_rng(0)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    models = [
        to_dtype(algos.make(agent, env, seed=10 + k, **kwargs(agent, value_network, coef)), dtype) for k in range(K)
    ]
    for m in models:
        if m.marginal is not None:  # a started marginal, different per member
            for _ in range(2):
                m.marginal.update(
                    th.tensor(rng.normal(size=act_dim), dtype=dtype),
                    th.tensor(rng.uniform(0.2, 2.0, act_dim), dtype=dtype),
                )
    population = Population(models)
    before = [{n: [tuple(t.detach().clone() for t in p) for p in ls] for n, ls in layers_of(m).items()} for m in models]

    def tensor(x):
        return th.tensor(x, dtype=dtype)

    grad_diff = 0.0
    for _ in range(UPDATES):
        batches = [
            {
                "observations": tensor(rng.normal(size=(B, obs_dim))),
                "actions": tensor(rng.uniform(-1, 1, (B, act_dim))),
                "next_observations": tensor(rng.normal(size=(B, obs_dim))),
                "rewards": tensor(rng.normal(size=(B, 1))),
                "dones": tensor((rng.random((B, 1)) < 0.2).astype(float)),
            }
            for _ in range(K)
        ]
        noise = [[tensor(rng.normal(size=(B, act_dim))) for _ in range(2)] for _ in range(K)]
        for k, m in enumerate(models):  # the reference: each SB3 agent's own update on its batch and noise
            queue = list(noise[k])
            m._noise = lambda batch, queue=queue: queue.pop(0)
            m._gradient_step(ReplayBufferSamples(**batches[k], discounts=None), 0)
            assert not queue or value_network  # the modern form draws both, the v1 form only the policy's

        def stack(name, batches=batches):
            return th.stack([b[name] for b in batches])

        batch = Batch(*(stack(n) for n in ("observations", "actions", "next_observations", "rewards", "dones")))
        eps_next = None if value_network else th.stack([n[1] for n in noise])
        with broken(breakage) if breakage else contextlib.nullcontext():
            population.update(batch, (th.stack([n[0] for n in noise]), eps_next))
        for k, m in enumerate(models):
            grad_diff = max(grad_diff, worst(_grad_layers(m), member_layers(population, k, grad=True)))
            if population.coefficient.automatic:
                g = m.coefficient.log_value.grad.reshape(-1)
                grad_diff = max(
                    grad_diff, float((g - population.coefficient.log_value.grad[k].reshape(-1)).abs().max())
                )
    param_diff = max(worst(layers_of(m), member_layers(population, k)) for k, m in enumerate(models))
    coef_diff = max(
        float(
            (m.coefficient.log_value.detach().reshape(-1) - population.coefficient.log_value[k].detach().reshape(-1))
            .abs()
            .max()
        )
        for k, m in enumerate(models)
    )
    moved = min(worst(layers_of(m), before[k]) for k, m in enumerate(models))
    return grad_diff, max(param_diff, coef_diff), moved


@pytest.mark.parametrize("dtype, tolerance", DTYPES, ids=["fp64", "fp32"])
@pytest.mark.parametrize("agent, value_network, coef", CASES, ids=CASE_IDS)
def test_each_members_gradients_and_consecutive_updates_equal_the_sb3_agents(
    agent, value_network, coef, dtype, tolerance, keep_float64
):
    keep_float64(dtype)
    grads, params, moved = updates_differences(agent, value_network, coef, dtype)
    assert grads < tolerance, f"gradients differ by {grads:.3g}"
    assert params < tolerance, f"after {UPDATES} updates the parameters differ by {params:.3g}"
    assert moved > 1e-4  # the updates did change every member: not a comparison of untouched copies


# --- 3: whole trajectories ------------------------------------------------------------------------


def make_env(domain, seed):
    if domain == "nchain":
        return domains.make("nchain", params={"hidden_values": [0.2, 0.3, 0.25, 0.4, 0.35]}, seed=seed)
    return domains.make(domain, split="train", seed=seed)


def trajectory_differences(agent, value_network, coef, domain, breakage=None, seeds=(3, 4)):
    """Train a population of ``len(seeds)`` and the SB3 agents for TRAJECTORY_STEPS steps in float64; return the
    worst difference of transitions, per-update losses and final weights, and whether every ``done`` agrees."""
    return population_differences(train_references(agent, value_network, coef, domain, seeds), breakage)


def train_references(agent, value_network, coef, domain, seeds=(3, 4)):
    """The SB3 agents of :func:`trajectory_differences`, trained, with each one's per-update losses."""
    settings = {**SMALL, **kwargs(agent, value_network, coef)}
    references = [to_dtype(algos.make(agent, make_env(domain, s), seed=s, **settings), th.float64) for s in seeds]
    reference_losses: list[list[dict[str, float]]] = [[] for _ in seeds]
    for k, model in enumerate(references):
        step = model._gradient_step
        model._gradient_step = lambda data, i, step=step, k=k: (
            reference_losses[k].append(step(data, i)) or reference_losses[k][-1]
        )
        model.learn(TRAJECTORY_STEPS)
    case = (agent, value_network, coef, domain)
    return {"case": case, "seeds": seeds, "models": references, "losses": reference_losses}


def population_differences(trained, breakage=None):
    """A population trained as :func:`train_references`' SB3 agents were (broken by ``breakage``), compared with
    them. The agents are only read, so one training serves several populations."""
    agent, value_network, coef, domain = trained["case"]
    seeds, references, reference_losses = trained["seeds"], trained["models"], trained["losses"]
    settings = {**SMALL, **kwargs(agent, value_network, coef)}
    members = [to_dtype(algos.make(agent, make_env(domain, s), seed=s, **settings), th.float64) for s in seeds]
    population = Population(members)
    envs = [make_env(domain, s) for s in seeds]
    population.start_episodes(envs, list(seeds))  # as SB3's learn() resets its VecEnv: seeded with the seed
    population_losses: list[dict[str, list[float]]] = []

    def on_step(timestep):
        if timestep > population.learning_starts:
            population_losses.append(population.logs())

    with broken(breakage) if breakage else contextlib.nullcontext():
        population.learn(envs, TRAJECTORY_STEPS, on_step=on_step)

    out = {name: 0.0 for name in TRAJECTORY_TOLERANCE} | {"dones_agree": True}
    apart, entries = 0, 0
    for k, model in enumerate(references):
        buffer = model.replay_buffer
        for name in ("observations", "actions", "rewards", "next_observations", "dones"):
            ours = getattr(buffer, name)[:TRAJECTORY_STEPS, 0].reshape(TRAJECTORY_STEPS, -1).astype(np.float64)
            if name == "dones":  # SB3 keeps a time limit's end as a done and a timeout; only termination counts
                ours = ours * (1 - buffer.timeouts[:TRAJECTORY_STEPS, 0].reshape(TRAJECTORY_STEPS, -1))
            theirs = population.replay.arrays[name][k, :TRAJECTORY_STEPS].reshape(TRAJECTORY_STEPS, -1)
            if name == "dones":
                out["dones_agree"] &= bool(np.array_equal(ours, theirs))
            else:
                out["transitions"] = max(out["transitions"], float(np.abs(ours - theirs).max()))
        assert len(reference_losses[k]) == len(population_losses) == TRAJECTORY_STEPS - population.learning_starts
        for theirs, ours in zip(population_losses, reference_losses[k], strict=True):
            for name, value in ours.items():
                out["losses"] = max(out["losses"], relative(value, theirs[k][f"train/{name}"]))
        exported = population.export(
            k, to_dtype(algos.make(agent, make_env(domain, 99), seed=99, **settings), th.float64)
        )
        for name, reference in layers_of(model).items():
            for pair_a, pair_b in zip(reference, layers_of(exported)[name], strict=True):
                for a, b in zip(pair_a, pair_b, strict=True):
                    apart += int(((a.detach() - b.detach()).abs() > 1e-6).sum())
                    entries += a.numel()
        obs = th.as_tensor(buffer.observations[:TRAJECTORY_STEPS, 0]).double()
        actions = th.as_tensor(buffer.actions[:TRAJECTORY_STEPS, 0]).double()
        for ours, theirs in zip(outputs(model, obs, actions), outputs(exported, obs, actions), strict=True):
            out["outputs"] = max(out["outputs"], float(((ours - theirs).abs() / ours.abs().clamp(min=1.0)).max()))
        log_coefs = [float(m.coefficient.log_value.detach().reshape(-1)[0]) for m in (model, exported)]
        out["coefficient"] = max(out["coefficient"], abs(log_coefs[0] - log_coefs[1]))
    out["weights_apart"] = apart / entries
    return out


def relative(a, b):
    return abs(a - b) / max(1.0, abs(a))


def outputs(model, obs, actions):
    """The networks of an SB3 agent on given states and actions: policy mean and log std, critics, V."""
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(obs)
        out = [mean, log_std, th.cat(model.critic(obs, actions), dim=1)]
        if model.value_net is not None:
            out.append(model._value(model.value_net, obs))
    return out


#: every agent and value-network form on both domains, the coefficient alternating in opposite ways, so that
#: every (agent, form, coefficient) case runs once, and each on one domain: the update of each case is
#: checked exactly, update by update, by the gradient test above; a trajectory adds the learn() loop
#: (environment steps, buffer, coefficient and marginal updates over time), which one domain per case covers
TRAJECTORIES = [
    (
        a,
        vn,
        ("auto" if vn else "fixed") if domain == "pybullet/double_pendulum" else ("fixed" if vn else "auto"),
        domain,
    )
    for domain in ("nchain", "pybullet/double_pendulum")
    for a in ("sac", "clac", "mirl")
    for vn in (False, True)
]
assert sorted((a, vn, c) for a, vn, c, _ in TRAJECTORIES) == sorted(CASES)

#: the trajectory check on a broken population, run by the trajectory test of the same case (one SB3 training for
#: both): (agent, value_network, coef, domain) -> [(breakage, the differences that must exceed 10x their bound)]
BROKEN = {
    # Adam divides a scale out of the weights' steps: the losses show it
    ("sac", False, "fixed", "pybullet/double_pendulum"): [("loss_scaled", ["losses"])],
    ("mirl", False, "fixed", "pybullet/double_pendulum"): [("decay_skipped", ["losses", "coefficient", "outputs"])],
    ("clac", False, "fixed", "pybullet/double_pendulum"): [("marginal_late", ["losses", "outputs"])],
}
assert set(BROKEN) <= set(TRAJECTORIES)


@pytest.mark.parametrize(
    "agent, value_network, coef, domain",
    TRAJECTORIES,
    ids=[f"{d.split('/')[-1]}-{a}-{'v1' if vn else 'modern'}-{c}" for a, vn, c, d in TRAJECTORIES],
)
def test_a_population_and_the_sb3_agents_train_the_same_trajectory(agent, value_network, coef, domain, keep_float64):
    """And where the case is one of :data:`BROKEN`'s, the same SB3 agents against the broken population: the check
    that passes the right population fails that one."""
    keep_float64(th.float64)
    trained = train_references(agent, value_network, coef, domain)
    diff = population_differences(trained)
    assert diff["dones_agree"]
    for name, bound in TRAJECTORY_TOLERANCE.items():
        assert diff[name] < bound, f"{name} differ by {diff[name]:.3g} (bound {bound:g}): {diff}"
    for breakage, caught_by in BROKEN.get((agent, value_network, coef, domain), []):
        broken_diff = population_differences(trained, breakage)
        for name in caught_by:
            assert broken_diff[name] > 10 * TRAJECTORY_TOLERANCE[name], (breakage, broken_diff)


# --- each check fails on a broken population ---------------------------------------------------


@pytest.mark.parametrize("dtype, tolerance", DTYPES, ids=["fp64", "fp32"])
def test_the_update_checks_fail_when_a_members_loss_is_scaled(dtype, tolerance, keep_float64):
    """Member 1's critic loss x 1.01. The gradients show it (about 1e-3 apart); the parameters after four
    updates show it in float64 only: Adam divides the scale out of its step, which is why the gradients
    are compared before the optimiser."""
    keep_float64(dtype)
    grads, params, _ = updates_differences("clac", True, "auto", dtype, breakage="loss_scaled")
    assert grads > 10 * tolerance
    if dtype == th.float64:
        assert params > 100 * tolerance


# --- a fourth agent is one definition, and both trainers run it ------------------------------------


def test_a_new_agent_defined_once_trains_alike_in_both_trainers(keep_float64, monkeypatch):
    """A regulariser capbench does not ship (cost: half of SAC's log pi plus a quadratic action cost), written
    outside the package as one Definition and a few-line SB3 class (tests/bench/regularised_agent.py) and named
    by its class as a plug-in is: the population runs it without a change and agrees with it."""
    quadratic = "tests.bench.regularised_agent:QuadraticSAC"
    monkeypatch.setitem(COEF, quadratic, "ent_coef")
    keep_float64(th.float64)
    for value_network in (False, True):  # each form's update, exactly
        grads, params, moved = updates_differences(quadratic, value_network, "fixed", th.float64)
        bound = dict(DTYPES)[th.float64]
        assert grads < bound and params < bound and moved > 1e-4, (value_network, grads, params, moved)
    diff = trajectory_differences(quadratic, False, "fixed", "nchain")  # the learn() loop: one form suffices
    assert diff["dones_agree"]
    for name, bound in TRAJECTORY_TOLERANCE.items():
        assert diff[name] < bound, f"{name} differ by {diff[name]:.3g}: {diff}"
