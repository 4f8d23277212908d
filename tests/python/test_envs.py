"""The traad Python package's environments: Gymnasium's API, the exact gradients against
central differences, vector environments against single ones, auto-reset, zero-copy views,
and bad input. Run by CTest as python_tests (python/CMakeLists.txt)."""
from functools import partial

import numpy as np
import pytest

import traad

ENVS = [(traad.RingEnv, traad.RingVectorEnv),
        (partial(traad.RingEnv, reward="desired_velocity"), partial(traad.RingVectorEnv, reward="desired_velocity")),
        (traad.FigureEightEnv, traad.FigureEightVectorEnv), (traad.LaneEnv, traad.LaneVectorEnv)]


@pytest.mark.parametrize("single,_", ENVS)
def test_gymnasium_api(single, _):
    env = single(horizon=20, render_mode="rgb_array")
    obs, info = env.reset(seed=5)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float64
    assert env.observation_space.contains(obs)
    assert info["seed"] == 5
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and np.isfinite(reward)
        assert obs.shape == env.observation_space.shape
        for key in ("d_reward_d_action", "d_observation_d_action", "d_position_d_action", "d_speed_d_action",
                    "position", "speed", "applied_action", "gated"):
            assert key in info
        steps += 1
    assert truncated and not terminated and steps == 20
    picture = env.render()
    assert picture.shape == (21, 400, 3) and picture.dtype == np.uint8
    assert (picture != 255).any()  # the vehicles are drawn


@pytest.mark.parametrize("single,_", ENVS)
def test_reset_without_seed_continues_the_seed_sequence(single, _):
    env = single(horizon=3)
    first, _ = env.reset(seed=10)
    _, info = env.reset()
    assert info["seed"] == 11
    again, _ = env.reset(seed=10)
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("single,_", ENVS)
def test_one_step_gradients_match_central_differences(single, _):
    env = single(horizon=50)
    seed, a, h = 7, 0.3, 1e-6
    env.reset(seed=seed)
    for _k in range(10):
        env.step(np.array([0.1]))
    # The same state again (the episode is a function of the seed and the actions), then a ± h.
    def after(action):
        env.reset(seed=seed)
        for _k in range(10):
            env.step(np.array([0.1]))
        return env.step(np.array([action]))

    centre, plus, minus = after(a), after(a + h), after(a - h)
    info = centre[4]
    assert abs((plus[1] - minus[1]) / (2 * h) - info["d_reward_d_action"]) <= 1e-6 * max(1.0, abs(info["d_reward_d_action"]))
    np.testing.assert_allclose((plus[0] - minus[0]) / (2 * h), info["d_observation_d_action"], atol=1e-7)
    np.testing.assert_allclose((plus[4]["speed"] - minus[4]["speed"]) / (2 * h), info["d_speed_d_action"], atol=1e-7)
    assert np.abs(info["d_speed_d_action"]).max() > 0  # the action moved the controlled vehicle


@pytest.mark.parametrize("single,vector", ENVS)
def test_vector_env_equals_single_envs_and_auto_resets(single, vector):
    count, horizon = 3, 8
    envs = vector(num_envs=count, seed=42, threads=2, horizon=horizon)
    obs, _ = envs.reset()
    assert obs.shape == (count, envs.single_observation_space.shape[0])
    singles = [single(horizon=horizon) for _ in range(count)]
    expected = [s.reset(seed=envs.core.episode_seed(b, 0))[0] for b, s in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.array(expected))
    rng = np.random.default_rng(0)
    returns = np.zeros(count)
    for k in range(horizon):
        actions = rng.uniform(-1, 1, count)
        obs, rewards, terminated, truncated, info = envs.step(actions)
        results = [s.step(np.array([actions[b]])) for b, s in enumerate(singles)]
        returns += [r[1] for r in results]
        np.testing.assert_array_equal(rewards, [r[1] for r in results])
        np.testing.assert_array_equal(info["d_reward_d_action"], [r[4]["d_reward_d_action"] for r in results])
        if k < horizon - 1:
            np.testing.assert_array_equal(obs, [r[0] for r in results])
            assert "final_observation" not in info
    # Every episode ended in the last step: the final observations are kept, the rows restarted.
    assert truncated.all() and not terminated.any()
    np.testing.assert_array_equal(info["final_observation"], [r[0] for r in results])
    assert info["_final_observation"].all()
    np.testing.assert_array_equal(info["episode"]["l"], [horizon] * count)
    np.testing.assert_allclose(info["episode"]["r"], returns, rtol=1e-12)
    restarted = [single(horizon=horizon).reset(seed=envs.core.episode_seed(b, 1))[0] for b in range(count)]
    np.testing.assert_array_equal(obs, restarted)


def test_vector_outputs_are_read_only_views_of_the_cpp_buffers():
    envs = traad.RingVectorEnv(num_envs=4, seed=1, horizon=10)
    obs, _ = envs.reset()
    assert not obs.flags.writeable
    with pytest.raises(ValueError):
        obs[0, 0] = 1.0
    after, rewards, *_ = envs.step(np.zeros(4))
    assert np.shares_memory(obs, after)  # one buffer, overwritten by each step
    assert not rewards.flags.writeable


def test_vector_env_reset_with_a_seed_rebuilds_the_episodes():
    envs = traad.RingVectorEnv(num_envs=2, seed=1, horizon=10)
    a = envs.reset(seed=9)[0].copy()
    b = traad.RingVectorEnv(num_envs=2, seed=9, horizon=10).reset()[0]
    np.testing.assert_array_equal(a, b)


def test_options_reach_the_environment():
    env = traad.RingEnv(horizon=4, warmup_steps=0, noise=0.0, gate=0.0, safe_speed=True)
    assert env.core.horizon == 4
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.array([1.0]))
    assert isinstance(info["capped"], bool) and isinstance(info["gated"], bool)


def test_bad_input_raises_with_the_cpp_message():
    env = traad.RingEnv(horizon=5)
    with pytest.raises(RuntimeError, match="no episode is running"):
        env.step(np.array([0.0]))
    env.reset(seed=1)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan]))
    with pytest.raises(ValueError, match="one acceleration"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="horizon"):
        traad.RingEnv(horizon=0)
    envs = traad.RingVectorEnv(num_envs=3, seed=1)
    with pytest.raises(RuntimeError):
        envs.step(np.zeros(3))  # before reset
    envs.reset()
    with pytest.raises(ValueError, match="actions"):
        envs.step(np.zeros(2))
    with pytest.raises(ValueError, match="count"):
        traad.RingVectorEnv(num_envs=0, seed=1)
    with pytest.raises(ValueError, match="render_mode"):
        traad.RingEnv(render_mode="human")
    with pytest.raises(ValueError, match="reward = 'speed'"):
        traad.RingEnv(reward="speed")


def test_gymnasium_registration_when_installed():
    gymnasium = pytest.importorskip("gymnasium")
    env = gymnasium.make("traad/Ring-v0", horizon=5)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (3,)
