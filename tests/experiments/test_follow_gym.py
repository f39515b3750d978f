"""pfmf/ActiveTrack-v0: check_env, a random and the built-in policy, seeded determinism."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_follow_gym")]


@pytest.fixture(scope="module")
def env():
    import pfmf.experiments.follow.gym_env  # noqa: F401  (registers the id)
    e = gym.make("pfmf/ActiveTrack-v0", render_mode="rgb_array", max_episode_steps=12)
    yield e
    e.close()


def test_check_env_passes(env):
    from gymnasium.utils.env_checker import check_env
    check_env(env.unwrapped, skip_render_check=False)


def _episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(info)
    env.action_space.seed(seed)
    seen, ret = [obs], 0.0
    while True:
        a = env.action_space.sample() if policy is None else policy.act(obs, info)
        obs, r, term, trunc, info = env.step(a)
        seen.append(obs)
        ret += r
        if term or trunc:
            return seen, ret, term, trunc


def test_random_and_builtin_policies(env):
    from pfmf.experiments.follow.gym_env import TrackerPolicy
    _, r_random, _, trunc = _episode(env, None, 1)
    assert trunc
    _, r_oracle, term, trunc = _episode(env, TrackerPolicy(env.unwrapped, "oracle"), 1)
    assert trunc and not term and r_oracle > r_random and r_oracle > 0.8 * 12
    seen, r_mil, term, trunc = _episode(env, TrackerPolicy(env.unwrapped, "mil"), 1)
    assert (term or trunc) and np.isfinite(r_mil)
    assert env.render().shape == (480, 640, 3)
    assert env.observation_space.contains(seen[-1])


def test_same_seed_same_observations(env):
    a, ra, _, _ = _episode(env, None, 5)
    b, rb, _, _ = _episode(env, None, 5)
    assert ra == rb
    for x, y in zip(a, b, strict=True):
        for k in x:
            assert np.array_equal(x[k], y[k])
