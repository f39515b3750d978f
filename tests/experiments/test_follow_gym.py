"""pfmf/ActiveTrack-v0: check_env, a random and the built-in policy, seeded determinism."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from pfmf.experiments.robot_env import run_policy  # noqa: E402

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


def test_random_and_builtin_policies(env):
    from pfmf.experiments.follow.gym_env import TrackerPolicy
    _, r_random, _, trunc, _ = run_policy(env, None, 1)
    assert trunc
    _, r_oracle, term, trunc, _ = run_policy(env, TrackerPolicy(env.unwrapped, "oracle"), 1)
    assert trunc and not term and r_oracle > r_random and r_oracle > 0.8 * 12
    seen, r_mil, term, trunc, _ = run_policy(env, TrackerPolicy(env.unwrapped, "mil"), 1)
    assert (term or trunc) and np.isfinite(r_mil)
    assert env.render().shape == (480, 640, 3)
    assert env.observation_space.contains(seen[-1])


def test_same_seed_same_observations(env):
    a, ra, *_ = run_policy(env, None, 5)
    b, rb, *_ = run_policy(env, None, 5)
    assert ra == rb
    for x, y in zip(a, b, strict=True):
        for k in x:
            assert np.array_equal(x[k], y[k])
