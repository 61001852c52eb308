"""FormationEnv (dm_env) and its Gymnasium adapter: the interface contracts, the episode
rules, the reward, seeding, and that with sensors on the learner never sees the truth."""

import importlib
import sys
import warnings

import dm_env
import numpy as np
import pytest
import yaml
from absl.testing import absltest
from dm_env import test_utils

from conftest import ROOT
from controllers.agent import resample_prediction
from testbed.envs import FormationEnv, RewardWeights

SHORT = ["timing.duration=3"]          # 6 control periods of 0.5 s


def _check_step(env, ts):
    for key, spec in env.observation_spec().items():
        spec.validate(ts.observation[key])
    assert set(ts.observation) == set(env.observation_spec())
    if ts.first():
        assert ts.reward is None and ts.discount is None
    else:
        env.reward_spec().validate(ts.reward)
        env.discount_spec().validate(ts.discount)
        assert np.isfinite(ts.reward)


def test_specs_follow_the_scenario_and_the_vessel_parameters():
    env = FormationEnv("S1", learner="follower1", overrides=SHORT)
    p = yaml.safe_load((ROOT / "models/roboat/params.yaml").read_text())
    a = env.action_spec()
    assert a.shape == (4,) and a.dtype == np.float64
    assert np.all(a.minimum == p["thrust_min"]) and np.all(a.maximum == p["thrust_max"])
    shapes = {k: s.shape for k, s in env.observation_spec().items()}
    assert shapes == {"eta": (3,), "nu": (3,), "reference": (11, 3), "global_reference": (11, 3),
                      "neighbours": (2, 11, 2), "neighbours_valid": (2,), "neighbours_age": (2,),
                      "last_thrust": (4,), "time": ()}
    assert env.neighbour_names == ["leader", "follower2"]
    assert all(s.dtype == np.float64 for s in env.observation_spec().values())
    env2 = FormationEnv("E3", learner="leader", overrides=SHORT + ["vessels.leader.plant_params.thrust_max=15"],
                        horizon=4)
    assert env2.observation_spec()["neighbours"].shape == (1, 5, 2)
    assert np.all(env2.action_spec().maximum == 15.0)
    ts = env2.reset()
    _check_step(env2, ts)
    with pytest.raises(ValueError, match="not a vessel"):
        FormationEnv("S1", learner="nobody")
    with pytest.raises(ValueError, match="unknown field"):
        FormationEnv("S1", reward_weights={"speed": 1.0})
    with pytest.raises(ValueError, match="terminate_on_contact"):
        FormationEnv("S1", terminate_on_contact="sometimes")


def test_dm_env_contract_over_three_episodes():
    env = FormationEnv("S3", learner="follower1", overrides=SHORT, seed=2)
    rng = np.random.default_rng(0)
    a = env.action_spec()
    for episode in range(3):
        ts = env.reset()
        assert ts.step_type == dm_env.StepType.FIRST
        _check_step(env, ts)
        types = []
        while not ts.last():
            ts = env.step(rng.uniform(a.minimum, a.maximum) * 0.3)
            _check_step(env, ts)
            types.append(ts.step_type)
        assert types[:-1] == [dm_env.StepType.MID] * (len(types) - 1) and types[-1] == dm_env.StepType.LAST
        assert len(types) == env.sim.n_control == 6
        assert ts.discount == 1.0 and env.last_info["end"] == "time_limit"     # truncation
        assert float(ts.observation["time"]) == pytest.approx(3.0)
    assert env.step(np.zeros(4)).first()      # stepping after LAST starts a new episode
    env.close()


class DmEnvTestUtilsTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own contract checks (fresh step, reset, step after LAST, ...)."""

    def make_object_under_test(self):
        return FormationEnv("S1", overrides=SHORT, seed=1)

    def make_action_sequence(self):
        for i in range(16):           # crosses two episode ends
            yield np.full(4, 2.0 if i % 2 else -2.0)


def test_episode_ends_on_contact_with_discount_zero():
    ov = ["timing.duration=10", "vessels.follower1.initial.y=43.0"]   # 1 m in front of the moored boat
    env = FormationEnv("S1", overrides=ov, reward_weights={"contact": 10.0})
    ts = env.reset()
    while not ts.last():
        ts = env.step([10.0, 10.0, 0.0, 0.0])
    assert ts.discount == 0.0 and env.last_info["end"] == "contact"
    assert ("obstacle", "follower1", "moored_boat") in env.last_info["contacts"]
    assert env.last_info["reward_terms"]["contacts"] == 1.0 and ts.reward <= -10.0
    assert env.sim.time < 3.0
    env = FormationEnv("S1", overrides=ov, terminate_on_contact="never")
    ts, n = env.reset(), 0
    while not ts.last():
        ts, n = env.step([10.0, 10.0, 0.0, 0.0]), n + 1
    assert n == 20 and ts.discount == 1.0


def test_reward_is_the_weighted_kpi_terms_on_the_true_state():
    w = RewardWeights(position=1.0, heading=0.5, effort=0.1, change=0.2, contact=10.0, formation=0.01)
    env = FormationEnv("S1", overrides=SHORT, reward_weights=w)
    ts = env.reset()
    u_prev = None
    s = env.thrust_scale
    assert s == 20.0
    for k in range(5):
        ref1 = ts.observation["reference"][1].copy()
        glob1 = ts.observation["global_reference"][1].copy()
        u = np.array([4.0, 3.0, -1.0, 0.5]) * (k + 1) * 3      # the last ones are clipped to 20 N
        ts = env.step(u)
        uc = np.clip(u, -20, 20)
        eta = env.sim.vessel_state("follower1")[0]
        e = np.sum((eta[:2] - ref1[:2]) ** 2)
        h = ((eta[2] - ref1[2] + np.pi) % (2 * np.pi) - np.pi) ** 2
        du = 0.0 if u_prev is None else np.sum(((uc - u_prev) / s) ** 2)
        f = np.sum((eta[:2] - glob1[:2]) ** 2)
        expect = -(e + 0.5 * h + 0.1 * np.sum((uc / s) ** 2) + 0.2 * du + 0.01 * f)
        assert ts.reward == pytest.approx(expect, rel=1e-12, abs=1e-12)
        np.testing.assert_array_equal(ts.observation["last_thrust"], uc)
        u_prev = uc


def test_neighbours_are_the_received_predictions_on_the_learners_grid():
    env = FormationEnv("S1", overrides=SHORT)
    ts = env.reset()
    assert np.all(ts.observation["neighbours_valid"] == 0.0) and np.all(ts.observation["neighbours"] == 0.0)
    for _ in range(3):
        ts = env.step(np.zeros(4))
        o = ts.observation
        assert np.all(o["neighbours_valid"] == 1.0)
        np.testing.assert_allclose(o["neighbours_age"], 0.5)      # ideal channel: sent one period ago
        agent = env.sim.agents["follower1"]
        for j, name in enumerate(env.neighbour_names):
            # what the learner's own agent holds and hands its local planner, on the same grid
            expect = resample_prediction(agent._latest[name], float(o["time"]), 10, 0.5, True)
            np.testing.assert_allclose(o["neighbours"][j], expect, rtol=0, atol=1e-12)
            true = env.sim.vessel_state(name)[0][:2]
            assert np.linalg.norm(o["neighbours"][j, 0] - true) < 1.0     # a prediction, not the truth
        steps = np.linalg.norm(np.diff(o["neighbours"][0], axis=0), axis=1)
        assert env.neighbour_names[0] == "leader" and np.all(steps < 0.3)     # route: 0.5 m/s x 0.5 s
    assert np.allclose(o["reference"][0, :2], o["eta"][:2])         # eq. (9): row 0 is the own pose


@pytest.mark.parametrize("scenario,overrides", [("E3", []), ("S3", ["plant.fidelity=field"])])
def test_with_sensors_the_observation_is_the_estimate_never_the_truth(scenario, overrides):
    env = FormationEnv(scenario, learner="follower1", overrides=overrides + ["timing.duration=6"], seed=4)
    assert env.sim.scenario.plant.fidelity == "field"
    rng = np.random.default_rng(5)
    ts = env.reset()
    assert env.sim.world.has_sensors("follower1")
    n = 0
    while True:
        eta, nu = env.sim.vessel_state("follower1")
        o = ts.observation
        assert not np.array_equal(o["eta"], eta) and not np.array_equal(o["nu"], nu)
        assert np.linalg.norm(o["eta"][:2] - eta[:2]) < 0.5
        assert abs((o["eta"][2] - eta[2] + np.pi) % (2 * np.pi) - np.pi) < 0.2
        assert np.max(np.abs(o["nu"] - nu)) < 0.5
        n += 1
        if ts.last():
            break
        ts = env.step(rng.uniform(-5, 5, 4))
    assert n == 13


def test_without_sensors_the_observation_is_the_true_state():
    env = FormationEnv("S1", overrides=SHORT)
    ts = env.reset()
    assert not env.sim.world.has_sensors("follower1")
    while True:
        eta, nu = env.sim.vessel_state("follower1")
        np.testing.assert_array_equal(ts.observation["eta"], eta)
        np.testing.assert_array_equal(ts.observation["nu"], nu)
        if ts.last():
            break
        ts = env.step(np.ones(4))


def _rollout(env, actions, seed=None):
    ts = env.reset() if seed is None else env.reset(seed=seed)
    out = [(ts.observation, None)]
    for u in actions:
        ts = env.step(u)
        out.append((ts.observation, ts.reward))
        if ts.last():
            break
    return out


def _same(a, b):
    assert len(a) == len(b)
    for (oa, ra), (ob, rb) in zip(a, b):
        assert ra == rb
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])


def test_same_seed_same_episode_and_seed_sequences():
    ov = ["timing.duration=4"]
    actions = np.random.default_rng(7).uniform(-8, 8, (8, 4))
    a = _rollout(FormationEnv("E3", overrides=ov, seed=11), actions)
    env_b = FormationEnv("E3", overrides=ov, seed=11)
    _same(a, _rollout(env_b, actions))
    _same(a, _rollout(env_b, actions))                  # vary_seed=False: every episode the same
    c = _rollout(FormationEnv("E3", overrides=ov, seed=12), actions)
    assert not np.array_equal(a[-1][0]["eta"], c[-1][0]["eta"])     # another seed: other noise
    env_v = FormationEnv("E3", overrides=ov, seed=11, vary_seed=True)
    _same(a, _rollout(env_v, actions))                  # episode 0: seed 11
    assert env_v.seed == 11
    _same(c, _rollout(env_v, actions))                  # episode 1: seed 12
    assert env_v.seed == 12
    _same(a, _rollout(env_v, actions, seed=11))         # reset(seed=) restarts the sequence


def test_random_policy_runs_200_steps():
    env = FormationEnv("S3", overrides=["timing.duration=20"], seed=0, vary_seed=True)
    rng = np.random.default_rng(123)
    a = env.action_spec()
    ts = env.reset()
    episodes, rewards = 1, []
    for _ in range(200):
        if ts.last():
            ts = env.reset()
            episodes += 1
        ts = env.step(rng.uniform(a.minimum, a.maximum))
        rewards.append(ts.reward)
    assert episodes >= 3 and np.all(np.isfinite(rewards))
    env.close()


def test_gym_adapter_passes_gymnasiums_checker():
    import gymnasium as gym                     # in the test environment (the gym extra)
    from gymnasium.utils.env_checker import check_env

    from testbed.envs import GymFormationEnv

    env = GymFormationEnv("S1", overrides=SHORT, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # unbounded boxes, non-normalised action space, no spec
        check_env(env)
    assert isinstance(env.observation_space, gym.spaces.Dict) and env.action_space.shape == (4,)
    assert env.action_space.dtype == np.float64
    assert all(s.dtype == np.float64 for s in env.observation_space.values())
    obs, info = env.reset(seed=5)
    assert obs in env.observation_space and info["seed"] == 5
    n, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        obs, r, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space and isinstance(r, float)
        n += 1
    assert n == 6 and truncated and not terminated and info["end"] == "time_limit"
    env.reset()
    assert env.formation_env.seed == 6                       # the next episode of the sequence
    env.close()
    # normalised actions map [-1, 1] onto the thrust limits; a contact terminates
    env = GymFormationEnv("S1", overrides=["timing.duration=10", "vessels.follower1.initial.y=43.0"],
                          normalize_action=True)
    assert env.action_space.low.tolist() == [-1.0] * 4
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, r, terminated, truncated, info = env.step(np.array([0.5, 0.5, 0.0, 0.0]))
    assert terminated and not truncated and info["end"] == "contact"
    np.testing.assert_array_equal(obs["last_thrust"], [10.0, 10.0, 0.0, 0.0])


def test_gym_adapter_says_which_extra_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    monkeypatch.delitem(sys.modules, "testbed.envs.gym_adapter", raising=False)
    with pytest.raises(ImportError, match=r"\[gym\] extra"):
        importlib.import_module("testbed.envs.gym_adapter")
    import testbed.envs

    with pytest.raises(ImportError, match=r"\[gym\] extra"):
        testbed.envs.GymFormationEnv
