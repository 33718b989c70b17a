"""The agents behave as any stable-baselines3 algorithm: learn, predict, save/load, callbacks, VecEnvs."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import algos
import domains

SMALL = {"policy_kwargs": {"net_arch": [32, 32]}, "batch_size": 32, "learning_starts": 50}
AGENTS = [(name, vn) for name in ("sac", "clac", "mirl") for vn in (False, True)]


def coef_kwargs(name):
    return {"ent_coef": 0.5} if name == "sac" else {"mut_inf_coef": 0.5}


@pytest.mark.parametrize("name, value_network", AGENTS)
def test_save_load_predict_gives_the_same_actions(name, value_network, chain, tmp_path):
    agent = algos.make(name, chain, seed=0, value_network=value_network, **coef_kwargs(name), **SMALL)
    agent.learn(150)
    agent.save(tmp_path / "agent.zip")
    loaded = type(agent).load(tmp_path / "agent.zip", env=chain)
    obs = np.eye(5, dtype=np.float32)
    np.testing.assert_array_equal(agent.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    th.testing.assert_close(agent.coefficient.value, loaded.coefficient.value)
    assert loaded.value_network == value_network
    if value_network:
        for a, b in zip(agent.value_net.parameters(), loaded.value_net.parameters(), strict=True):
            th.testing.assert_close(a, b)
    if name != "sac":
        for field in ("mean", "var", "count"):
            th.testing.assert_close(getattr(agent.marginal, field), getattr(loaded.marginal, field))


def test_a_loaded_clac_continues_with_the_same_marginal(chain, tmp_path):
    agent = algos.CLAC("MlpPolicy", chain, seed=0, **SMALL)
    agent.learn(120)
    agent.save(tmp_path / "clac.zip")
    count = int(agent.marginal.count)
    assert count == 120 - 50  # one update per step after learning_starts
    loaded = algos.CLAC.load(tmp_path / "clac.zip", env=chain)
    saved_mean = loaded.marginal.mean.clone()
    loaded.learn(1, reset_num_timesteps=False)
    assert int(loaded.marginal.count) == count + 1
    # one more step at rate 2e-3 moves the marginal only a little from where it was saved
    assert th.allclose(loaded.marginal.mean, saved_mean, atol=0.01)
    assert loaded.num_timesteps == 121


@pytest.mark.parametrize("name", ["sac", "clac", "mirl"])
def test_callbacks_and_vec_envs(name):
    class Count(BaseCallback):
        steps = 0

        def _on_step(self):
            Count.steps += 1
            return True

    venv = make_vec_env(lambda: domains.make("nchain", seed=0), n_envs=2, seed=0)
    agent = algos.make(name, venv, seed=0, **SMALL)
    agent.learn(200, callback=Count())
    assert Count.steps == 100  # one call per vectorised step of 2 envs
    actions, _ = agent.predict(venv.reset(), deterministic=True)
    assert actions.shape == (2, 1) and np.all(np.abs(actions) <= 1)
    if name != "sac":
        assert int(agent.marginal.count) == 200 - 50  # every environment step after learning_starts


@pytest.mark.parametrize("name", ["clac", "mirl"])
def test_logger_records_the_information_quantities(name, chain):
    agent = algos.make(name, chain, seed=0, **SMALL)
    agent.learn(100)
    logged = agent.logger.name_to_value
    for key in ("train/beta", "train/mutual_information", "train/marginal_mean", "train/marginal_std"):
        assert key in logged and np.isfinite(logged[key])


class NaNReward(domains.ParametrisedEnv.__mro__[1]):  # gymnasium.Wrapper
    """Rewards turn to NaN after ``after`` steps: a broken environment."""

    def __init__(self, env, after):
        super().__init__(env)
        self.after, self.t = after, 0

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        self.t += 1
        return obs, (float("nan") if self.t > self.after else r), terminated, truncated, info


@pytest.mark.parametrize("name", ["sac", "clac"])
def test_non_finite_training_stops_with_a_clear_error(name, chain, tmp_path):
    agent = algos.make(name, NaNReward(chain, after=80), seed=0, **SMALL)
    with pytest.raises(algos.NonFiniteError, match=r"(target_q|critic_loss) is nan at timestep \d+"):
        agent.learn(300)
    assert agent.num_timesteps < 300


def test_non_finite_action_is_refused(chain):
    agent = algos.CLAC("MlpPolicy", chain, seed=0, **SMALL)
    with pytest.raises(algos.NonFiniteError, match="the action is"):
        agent._checked_actions(np.array([[np.nan]]), np.array([[np.nan]]))


def test_list_and_make_builtin_agents(chain):
    assert algos.list_agents()[:3] == ["clac", "sac", "mirl"]
    agent = algos.make("clac", chain, seed=3, mut_inf_coef="auto", target_capacity=0.5)
    assert isinstance(agent, algos.CLAC) and agent.seed == 3 and agent.coefficient.automatic
    assert agent.batch_size == 256 and agent.learning_rate == 3e-4 and agent.gamma == 0.99
    assert agent.policy.net_arch == [256, 256] and agent.tau == 0.005 and agent.learning_starts == 100


def test_unknown_agent_lists_the_known_ones(chain):
    with pytest.raises(ValueError, match="unknown agent 'ppo'; known: clac, sac, mirl"):
        algos.make("ppo", chain)


def test_agent_by_import_path(chain):
    agent = algos.make("tests.algos.plugin_agent:make_agent", chain, seed=0, learning_starts=10)
    agent.learn(20)
    with pytest.raises(ValueError, match="has no attribute 'missing'"):
        algos.make("tests.algos.plugin_agent:missing", chain)
    with pytest.raises(ValueError, match=r"cannot import module 'no_such_pkg\.mod'"):
        algos.make("no_such_pkg.mod:make", chain)
    with pytest.raises(ValueError, match="not a stable-baselines3 BaseAlgorithm"):
        algos.make("tests.algos.plugin_agent:not_an_agent", chain)


def test_agent_by_entry_point(chain, tmp_path, monkeypatch):
    dist = tmp_path / "my_agents-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-agents\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[capbench.agents]\ntd3 = tests.algos.plugin_agent:make_agent\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "td3" in algos.list_agents()
    assert type(algos.make("td3", chain, seed=0)).__name__ == "TD3"


def test_automatic_beta_needs_a_capacity(chain):
    with pytest.raises(ValueError, match="needs a target"):
        algos.CLAC("MlpPolicy", chain, mut_inf_coef="auto")


@pytest.mark.parametrize("capacity, direction", [(0.001, 1), (50.0, -1)])
def test_automatic_beta_tracks_the_capacity_in_training(capacity, direction, chain):
    agent = algos.CLAC("MlpPolicy", chain, seed=0, mut_inf_coef="auto_0.5", target_capacity=capacity, **SMALL)
    agent.learn(250)
    assert np.sign(agent.coefficient.value.item() - 0.5) == direction


@pytest.mark.parametrize("name", ["sac", "clac", "mirl"])
def test_the_value_network_form_trains_on_float64_observations(name):
    """gymnasium's MuJoCo models and dm_control observe float64; SB3's networks cast, the value network must too."""
    env = domains.make("mujoco/double_pendulum", seed=0)
    assert env.observation_space.dtype == np.float64
    agent = algos.make(name, env, seed=0, value_network=True, **SMALL, **coef_kwargs(name))
    agent.learn(80)
    assert agent._n_updates == 80 - SMALL["learning_starts"]


@pytest.mark.parametrize("name", ["sac", "clac", "mirl"])
def test_a_silent_learn_leaves_no_log_folder_and_still_records(name, chain, tmp_path, monkeypatch, capsys):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's configure() makes /tmp/SB3-<time>
    agent = algos.make(name, chain, seed=0, **SMALL)
    agent.learn(80)
    agent.learn(20, reset_num_timesteps=False)
    assert list(tmp_path.glob("SB3-*")) == []  # SB3 alone leaves one empty SB3-<time> folder per learn()
    assert "train/n_updates" in agent.logger.name_to_value  # what training traces read is still recorded
    assert capsys.readouterr().out == ""
    agent.verbose = 1  # a learn() that does write still gets SB3's own logger, printing to stdout
    agent.learn(100, reset_num_timesteps=False, log_interval=1)
    assert "ep_len_mean" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["clac", "mirl"])
def test_sacs_entropy_arguments_are_refused_by_the_information_agents(name, chain):
    """``ent_coef`` is SAC's alpha: CLAC and MIRL say so rather than train with it silently ignored."""
    with pytest.raises(TypeError, match="ent_coef"):
        algos.make(name, chain, seed=0, ent_coef=0.1, **SMALL)


def test_one_agent_is_a_population_of_one(chain):
    """Its marginal and coefficient hold one member, and it is an SB3 algorithm with SAC's policies."""
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
    from stable_baselines3.sac.policies import SACPolicy

    agent = algos.make("clac", chain, seed=0, mut_inf_coef="auto", target_capacity=1.0, **SMALL)
    agent.learn(80)
    assert agent.marginal.mean.shape == (1, 1) and agent.marginal.count.tolist() == [80 - 50]
    assert agent.coefficient.log_value.shape == (1, 1, 1)
    assert isinstance(agent, OffPolicyAlgorithm) and isinstance(agent.policy, SACPolicy)
