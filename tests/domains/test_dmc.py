"""The dm_control domains: what the shared domain tests do not cover (they run on every robot domain)."""

import numpy as np
import pytest

import domains

DMC = ["dmc/ant", "dmc/double_pendulum"]
# (tests parametrised by domain_id are skipped where dm_control is missing by tests/conftest.py)
MISSING = domains.unavailable("dmc/ant")
needs_dm_control = pytest.mark.skipif(MISSING is not None, reason=str(MISSING))


@pytest.mark.parametrize(
    "domain_id, task", [("dmc/ant", ("quadruped", "walk")), ("dmc/double_pendulum", ("cartpole", "two_poles_balance"))]
)
def test_the_adapter_steps_exactly_as_shimmy_does(domain_id, task):
    shimmy = pytest.importorskip("shimmy")
    import gymnasium as gym

    from domains.dmc_tasks import load_task

    ours = domains.make(domain_id)
    theirs = gym.wrappers.FlattenObservation(shimmy.DmControlCompatibilityV0(load_task(*task)))
    assert ours.observation_space.shape == theirs.observation_space.shape
    np.testing.assert_array_equal(ours.action_space.low, theirs.action_space.low)
    np.testing.assert_array_equal(ours.action_space.high, theirs.action_space.high)
    first, _ = ours.reset(seed=3)
    np.testing.assert_array_equal(first, theirs.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        action = rng.uniform(-1, 1, ours.action_space.shape)
        oa, ra, ta, ua, _ = ours.step(action)
        ob, rb, tb, ub, _ = theirs.step(action)
        steps += 1
        np.testing.assert_allclose(oa, ob, rtol=0, atol=0)
        assert (ra, ta, ua) == (float(rb), tb, ub)
        if ta or ua:
            break
    assert steps == 1000 and ua and not ta  # the suite's time limit: truncated, never terminated


@needs_dm_control
def test_the_double_pendulum_balances_two_poles_from_upright_as_the_other_engines_do():
    # the suite's cartpole/two_poles is a swing-up despite its docstring; capbench's domain is the balance task
    from domains.dmc_tasks import load_task

    env = domains.make("dmc/double_pendulum")
    for seed in range(10):
        env.reset(seed=seed)
        physics = env.unwrapped.physics
        assert physics.pole_angle_cosine().min() > 0.997  # each hinge within 0.034 rad: the top pole within 0.068
        _, reward, *_ = env.step(np.zeros(1))
        assert reward > 0.99  # dm_control's balance reward: upright, centred, still, no control
    suite_task = load_task("cartpole", "two_poles")
    suite_task.reset()
    assert suite_task.physics.pole_angle_cosine()[0] < -0.99  # the lower pole hangs down: a swing-up


@needs_dm_control
def test_the_double_pendulum_revision_keeps_runs_of_the_swing_up_apart(monkeypatch):
    import dataclasses

    from bench.boards import schema
    from bench.plan.suite import load_suite, resolve
    from domains import registry

    def plan(domain_id):
        return resolve(load_suite("cross-sim"), domain_ids=[domain_id], precision="fp32", members_per_job=4)

    revised = plan("dmc/double_pendulum")
    assert domains.get("dmc/double_pendulum").revision == 2
    assert revised.resolved["domains"]["dmc/double_pendulum"]["revision"] == 2
    assert "revision" not in plan("mujoco/double_pendulum").resolved["domains"]["mujoco/double_pendulum"]
    first = dataclasses.replace(domains.get("dmc/double_pendulum"), revision=1)
    monkeypatch.setitem(registry._DOMAINS, "dmc/double_pendulum", first)
    before = plan("dmc/double_pendulum")
    assert "revision" not in before.resolved["domains"]["dmc/double_pendulum"]
    assert before.hash != revised.hash  # a run directory of the swing-up never resumes into the balance task

    def protocol(p):
        return schema.suite_hash(schema.restricted(p.resolved, ["dmc/double_pendulum"]))

    assert protocol(before) != protocol(revised)  # nor does an entry of it match the board's protocol


@pytest.mark.parametrize("domain_id, body", [("dmc/ant", "torso"), ("dmc/double_pendulum", "pole_2")])
def test_mass_scales_mass_and_inertia_together(domain_id, body):
    name = "torso_mass" if domain_id == "dmc/ant" else "pole2_mass"
    env = domains.make(domain_id, params={name: 1.1})
    _, info = env.reset(seed=0)
    model = env.unwrapped.model
    b = model.body(body).id
    nominal = domains.make(domain_id)
    nominal.reset(seed=0)
    m0, i0 = nominal.unwrapped.model.body_mass[b], nominal.unwrapped.model.body_inertia[b].copy()
    assert model.body_mass[b] == pytest.approx(1.1 * m0)
    np.testing.assert_allclose(model.body_inertia[b], 1.1 * i0)
    np.testing.assert_allclose(info["physics"][name], np.r_[1.1 * m0, 1.1 * i0])


@needs_dm_control
def test_quadruped_force_scales_the_servo_gain_in_gain_and_bias():
    env = domains.make("dmc/ant", params={"force": 0.9})
    _, info = env.reset(seed=0)
    model = env.unwrapped.model
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], 900.0)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -900.0)
    np.testing.assert_allclose(model.actuator_gear[:, 0], 1.0)  # the servo's set-points stay where they were
    assert info["physics"]["force"] == pytest.approx([900.0] * 12)


@needs_dm_control
def test_a_half_applied_servo_gain_is_an_error():
    import dataclasses

    from domains import ParametrisedEnv

    domain = domains.get("dmc/ant")

    def gain_only(u, values):
        u.model.actuator_gainprm[:, 0] = values

    broken = tuple(dataclasses.replace(p, write=gain_only) if p.name == "force" else p for p in domain.parameters)
    env = ParametrisedEnv(domain.build(), dataclasses.replace(domain, parameters=broken), params={"force": 1.1})
    with pytest.raises(RuntimeError, match="'force' of 'dmc/ant' did not take effect"):
        env.reset(seed=0)


def test_bench_domains_lists_the_dm_control_domains():
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "from bench.cli import main; main()", "domains", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    described = json.loads(out)
    assert set(DMC) <= set(described)
    assert set(described["dmc/ant"]["params"]) == {"friction", "torso_mass", "force", "gravity"}
    assert set(described["dmc/double_pendulum"]["params"]) == {"pole1_mass", "pole2_mass", "force", "gravity"}
    assert (described["dmc/double_pendulum"]["revision"], described["dmc/ant"]["revision"]) == (2, 1)
    assert described["dmc/ant"]["splits"]["extreme"]["force"] == [[0.76, 0.84], [1.16, 1.24]]


@needs_dm_control
def test_the_pendulum_coefficients_follow_each_engines_reward_scale():
    # a max-entropy agent's optimum is the same for (r, c) and (k r, k c): the suites scale the paper's 2.0
    # by each engine's per-step reward for balancing, so the regularisation means the same on every engine
    from bench.plan.suite import load_suite

    for name in ("cross-sim", "dm-control"):
        suite = load_suite(name)
        ratios = {}
        for domain_id, plan in suite.domains.items():
            if not domain_id.endswith("double_pendulum"):
                continue
            env = domains.make(domain_id)
            env.reset(seed=0)
            upright = np.mean([env.step(np.zeros(env.action_space.shape))[1] for _ in range(5)])
            env.close()
            ratios[domain_id] = plan.coef / upright  # coefficient per unit of reward while balanced
        reference = 2.0 / 9.36  # the paper's, on PyBullet (9,359.8 over 1,000 balanced steps)
        assert ratios and all(r == pytest.approx(reference, rel=0.15) for r in ratios.values()), (name, ratios)
